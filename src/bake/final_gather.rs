//! The gather phase (optional, `final_gather_rays` > 0): every open texel of the gather's scope
//! gathers its reflected light over its hemisphere ([`super::gather`]: Lambert's exact direct
//! light at every hit, the element field only for light reflected more than once) instead of
//! reading the element field.
//!
//! Data flow: the solved scene and the element field → [`FinalGather`] → with
//! [`GatherScope::Cache`], the irradiance cache's records first (the open texels of a lattice
//! every [`CACHE_SPACING`] texels of each atlas), then per texel its reflected light: gathered,
//! interpolated from the cache, or outside the scope the field's. Work runs in batches of
//! [`GATHER_BATCH`] texels so that a cancel is heard.
//!
//! Determinism: each gather is seeded by its point alone ([`point_seed`]), so a texel's value
//! does not depend on the others, nor on the thread, and a probe at a texel's point reads what
//! the texel stored.

use glam::DVec3;
use rayon::prelude::*;

use super::gather::{GatherScene, HitVisibility};
use super::irradiance_cache::{CACHE_SPACING, CacheRecord, IrradianceCache};
use super::settings::MIN_BUDGET_GATHER_RAYS;
use super::solve::{OnProgress, SolvedPass};
use super::texels::{PlannedTexel, TexelPlans};
use super::{
    BakeContext, BakeError, BakeProgress, BakeReport, BakeSettings, DirectLighting, GatherScope,
    Phase,
};
use crate::core::contact::nearest_contacts;
use crate::core::field::ElementField;
use crate::core::formfactor::mix_seed;
use crate::core::patches::Discretization;

/// Texels the final gather computes between two looks at the progress callback (a cancel waits
/// for at most one batch: about 4 s at 1,024 rays on two cores, from the Cornell box's 34 s for
/// 8,599 texels, docs/studies/adaptive.md).
pub const GATHER_BATCH: usize = 1024;

/// A seed decided by a point alone (and the solver's seed): gathers at a point answer the same
/// whatever else is gathered, on whatever thread.
pub fn point_seed(seed: u64, point: DVec3) -> u64 {
    point
        .to_array()
        .iter()
        .fold(seed, |s, c| mix_seed(s, c.to_bits()))
}

/// The final gather over a solved scene.
pub(crate) struct FinalGather<'a> {
    ctx: &'a BakeContext<'a>,
    /// What a gather reads (hits shadowed by one sampled ray).
    pub scene: GatherScene<'a>,
    field: &'a ElementField,
    discretization: &'a Discretization,
    /// Rays per gather; 0: no final gather.
    pub rays: usize,
    cache: Option<IrradianceCache>,
}

impl<'a> FinalGather<'a> {
    pub fn new(ctx: &'a BakeContext<'a>, solved: &'a SolvedPass, field: &'a ElementField) -> Self {
        let s = ctx.surfaces;
        Self {
            ctx,
            scene: GatherScene {
                geometry: &s.geometry,
                field,
                albedo: solved.solver.element_albedo(),
                direct: ctx.direct,
                normals: &s.normals,
                hit_visibility: HitVisibility::Sampled,
            },
            field,
            discretization: solved.solver.discretization(),
            rays: ctx.settings.final_gather_rays,
            cache: None,
        }
    }

    /// The reflected light at an open point: gathered, or outside the gather's scope the
    /// field's (or the cache's); and whether it gathered.
    pub fn at(&self, point: DVec3, normal: DVec3, surface: u32) -> (DVec3, bool) {
        let settings = self.ctx.settings;
        match (&self.cache, settings.final_gather_scope) {
            (Some(cache), _) => {
                if let Some(value) = cache.interpolate(point, normal) {
                    return (value, false);
                }
            }
            (None, GatherScope::Contacts) => {
                let Some((value, j)) = self.field.sample_with_element(surface as usize, point)
                else {
                    return (DVec3::ZERO, false);
                };
                let size = self.discretization.elements[j].area.sqrt();
                let s = self.ctx.surfaces;
                let contacts = nearest_contacts(&s.geometry, point, normal, surface, size, s.gap);
                if contacts.corner.is_none() {
                    return (value, false);
                }
            }
            (None, _) => {}
        }
        let seed = point_seed(settings.solver.seed, point);
        let g = self.scene.gather(point, normal, surface, self.rays, seed);
        (g.irradiance, true)
    }

    /// Lowers the rays per texel to what `settings.final_gather_budget` allows over
    /// `open_texels` (none below [`MIN_BUDGET_GATHER_RAYS`], and none for a budgeted gather with
    /// direct light on the elements); the report's warning where it did.
    fn hold_to_budget(&mut self, settings: &BakeSettings, open_texels: usize) -> Option<String> {
        let budget = settings.final_gather_budget?;
        if settings.direct_light == DirectLighting::Elements {
            self.rays = 0;
            return Some(
                "the final gather is off: with direct light on the elements it would count \
                 direct light twice; --final-gather R with --direct-light texels gathers"
                    .into(),
            );
        }
        let fits = (budget / open_texels.max(1) as u64).min(usize::MAX as u64) as usize;
        if fits >= self.rays {
            return None;
        }
        let requested = self.rays;
        // A power of two, so that nearby budgets give the same bake.
        self.rays = if fits >= MIN_BUDGET_GATHER_RAYS {
            1 << fits.ilog2()
        } else {
            0
        };
        Some(if self.rays == 0 {
            format!(
                "the final gather is off: {open_texels} open texels × {requested} rays is over \
                 its budget of {budget} rays, which leaves fewer than {MIN_BUDGET_GATHER_RAYS} \
                 a texel; --final-gather R gathers anyway"
            )
        } else {
            format!(
                "the final gather casts {} rays a texel, not {requested}, to keep {open_texels} \
                 open texels within its budget of {budget} rays; --final-gather R sets them",
                self.rays
            )
        })
    }

    /// Gathers every open texel (the cache's records first where the scope is
    /// [`GatherScope::Cache`]): per plan, per texel, its reflected light (sealed texels and those
    /// of no triangle: none); `None` without a final gather. Counts go to `report`.
    pub fn gather_texels(
        &mut self,
        texels: &TexelPlans,
        on_progress: &mut OnProgress,
        report: &mut BakeReport,
    ) -> Result<Option<Vec<Option<Vec<DVec3>>>>, BakeError> {
        if self.rays == 0 {
            return Ok(None);
        }
        let open = |t: &Option<PlannedTexel>| t.as_ref().is_some_and(|t| !t.sealed);
        let open_texels: usize = texels
            .plans
            .iter()
            .flatten()
            .map(|plan| plan.texels.iter().filter(|t| open(t)).count())
            .sum();
        let settings = self.ctx.settings;
        if let Some(warning) = self.hold_to_budget(settings, open_texels) {
            report.warnings.push(warning);
        }
        if self.rays == 0 {
            return Ok(None);
        }
        let _ = on_progress(BakeProgress::Phase(Phase::Gather));
        let cache_scope = self.ctx.settings.final_gather_scope == GatherScope::Cache;
        let lattice = if cache_scope {
            cache_lattice(texels)
        } else {
            Vec::new()
        };
        let total = lattice.len() + open_texels;
        let records = self.gather_records(&lattice, total, on_progress)?;
        report.gather_records = records.len();
        self.cache = cache_scope.then(|| IrradianceCache::new(records));

        let mut done = report.gather_records;
        report.gathered_texels = report.gather_records;
        let normals = &self.ctx.surfaces.normals;
        let mut out = Vec::with_capacity(texels.plans.len());
        for plan in &texels.plans {
            let Some(plan) = plan else {
                out.push(None);
                continue;
            };
            let mut values = vec![DVec3::ZERO; plan.texels.len()];
            for (chunk, batch) in values
                .chunks_mut(GATHER_BATCH)
                .zip(plan.texels.chunks(GATHER_BATCH))
            {
                report.gathered_texels += chunk
                    .par_iter_mut()
                    .zip(batch)
                    .map(|(value, t)| {
                        let Some(t) = t.as_ref().filter(|t| !t.sealed) else {
                            return 0;
                        };
                        let gathered;
                        (*value, gathered) =
                            self.at(t.point, normals[t.surface as usize], t.surface);
                        usize::from(gathered)
                    })
                    .sum::<usize>();
                done += batch.iter().filter(|t| open(t)).count();
                if on_progress(BakeProgress::Gather { done, total }).is_break() {
                    return Err(BakeError::Cancelled);
                }
            }
            out.push(Some(values));
        }
        Ok(Some(out))
    }

    /// The irradiance cache's records, gathered in batches so that a cancel is heard.
    fn gather_records(
        &self,
        lattice: &[(f64, &PlannedTexel)],
        total: usize,
        on_progress: &mut OnProgress,
    ) -> Result<Vec<CacheRecord>, BakeError> {
        let (settings, normals) = (self.ctx.settings, &self.ctx.surfaces.normals);
        let mut records = Vec::with_capacity(lattice.len());
        for batch in lattice.chunks(GATHER_BATCH) {
            records.par_extend(batch.par_iter().map(|&(texel, t)| {
                let normal = normals[t.surface as usize];
                let seed = point_seed(settings.solver.seed, t.point);
                let g = self
                    .scene
                    .gather(t.point, normal, t.surface, self.rays, seed);
                CacheRecord {
                    point: t.point,
                    normal,
                    irradiance: g.irradiance,
                    harmonic_distance: g.harmonic_distance,
                    standard_error: g.standard_error,
                    texel,
                }
            }));
            let done = records.len();
            if on_progress(BakeProgress::Gather { done, total }).is_break() {
                return Err(BakeError::Cancelled);
            }
        }
        Ok(records)
    }
}

/// The irradiance cache's record texels: the open texels of a lattice every [`CACHE_SPACING`]
/// texels of each atlas, each with its atlas's texel size, which sets its lattice spacing in
/// the world.
fn cache_lattice(texels: &TexelPlans) -> Vec<(f64, &PlannedTexel)> {
    texels
        .plans
        .iter()
        .flatten()
        .flat_map(|plan| {
            plan.texels.iter().enumerate().filter_map(|(index, t)| {
                let (x, y) = (index as u32 % plan.width, index as u32 / plan.width);
                let on_lattice = x % CACHE_SPACING == 0 && y % CACHE_SPACING == 0;
                t.as_ref()
                    .filter(|t| on_lattice && !t.sealed)
                    .map(|t| (plan.texel, t))
            })
        })
        .collect()
}
