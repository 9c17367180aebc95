//! The gather phase (optional, `final_gather_rays` > 0): every open texel of the gather's scope
//! gathers its reflected light over its hemisphere ([`super::gather`]: Lambert's exact direct
//! light at every hit, the element field only for light reflected more than once) instead of
//! reading the element field.
//!
//! Data flow: the solved scene and the element field → [`FinalGather`] → which texels the scope
//! holds (for [`GatherScope::Contacts`], those beside a contact and those of surfaces smaller
//! than an element), counted against the budget of ray casts → with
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

/// Texels the scope pass tests between two looks at the budget: once more texels than it holds
/// are in the scope, the rest are not tested (the gather is off).
const SCOPE_BATCH: usize = 16 * 1024;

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
    /// Per surface, whether it is smaller than one element: the Contacts scope gathers it whole.
    small_surface: Vec<bool>,
}

/// Per surface, whether its area is below one element's at the bake's patch size and elements
/// per patch edge.
fn small_surfaces(s: &super::subdivide::Surfaces, settings: &BakeSettings) -> Vec<bool> {
    let element = settings.subdivision.patch_size_for(&s.scene)
        / settings.subdivision.elements_per_patch_edge.max(1) as f64;
    s.scene
        .surfaces
        .iter()
        .map(|surface| surface.area() < element * element)
        .collect()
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
            small_surface: small_surfaces(s, ctx.settings),
        }
    }

    /// The reflected light at an open point: gathered, or outside the gather's scope the
    /// field's (or the cache's); and whether it gathered.
    pub fn at(&self, point: DVec3, normal: DVec3, surface: u32) -> (DVec3, bool) {
        if let Some(value) = self.outside_scope(point, normal, surface) {
            return (value, false);
        }
        self.inside_scope(point, normal, surface)
    }

    /// The field's value at a point the scope leaves to the field; `None` where the point is
    /// gathered (or read from the cache). [`GatherScope::Contacts`] gathers the points within
    /// their element's size of a contact, and every point of a surface smaller than one element
    /// (a small prop, a high-poly mesh's facets: a dome cell can miss all of such a surface, so
    /// its elements' values are the noisiest, [`crate::core::formfactor::small_receivers`]).
    fn outside_scope(&self, point: DVec3, normal: DVec3, surface: u32) -> Option<DVec3> {
        if self.cache.is_some() || self.ctx.settings.final_gather_scope != GatherScope::Contacts {
            return None;
        }
        let Some((value, j)) = self.field.sample_with_element(surface as usize, point) else {
            return Some(DVec3::ZERO);
        };
        if self.small_surface[surface as usize] {
            return None;
        }
        let size = self.discretization.elements[j].area.sqrt();
        let s = self.ctx.surfaces;
        let contacts = nearest_contacts(&s.geometry, point, normal, surface, size, s.gap);
        contacts.corner.is_none().then_some(value)
    }

    /// The reflected light at an open point inside the scope: the cache's where it is valid,
    /// else gathered; and whether it gathered.
    fn inside_scope(&self, point: DVec3, normal: DVec3, surface: u32) -> (DVec3, bool) {
        if let Some(value) = self
            .cache
            .as_ref()
            .and_then(|cache| cache.interpolate(point, normal))
        {
            return (value, false);
        }
        let seed = point_seed(self.ctx.settings.solver.seed, point);
        let g = self.scene.gather(point, normal, surface, self.rays, seed);
        (g.irradiance, true)
    }

    /// The most texels in the scope for which the budget leaves each the rays asked for, or
    /// [`MIN_BUDGET_GATHER_RAYS`] where more are asked (none: unbudgeted): beyond it the budget
    /// turns the gather off.
    fn most_texels(&self, settings: &BakeSettings) -> Option<usize> {
        let casts = 1 + self.scene.direct.sampled_shadow_rays() as u64;
        let rays = self.rays.clamp(1, MIN_BUDGET_GATHER_RAYS) as u64;
        settings
            .final_gather_budget
            .map(|budget| (budget / (casts * rays)).min(usize::MAX as u64) as usize)
    }

    /// Lowers the rays per texel to what `settings.final_gather_budget` allows over the
    /// `texels` the gather's scope holds (none below [`MIN_BUDGET_GATHER_RAYS`], and none for a
    /// budgeted gather with direct light on the elements); the report's warning where it did.
    /// The budget counts ray casts: each gather ray's own and its hit's shadow rays
    /// ([`super::direct::DirectLight::sampled_shadow_rays`]), so a scene with punctual lights
    /// gathers fewer rays for the same time.
    fn hold_to_budget(&mut self, settings: &BakeSettings, texels: usize) -> Option<String> {
        let budget = settings.final_gather_budget?;
        if settings.direct_light == DirectLighting::Elements {
            self.rays = 0;
            return Some(
                "the final gather is off: with direct light on the elements it would count \
                 direct light twice; --final-gather R with --direct-light texels gathers"
                    .into(),
            );
        }
        let casts = 1 + self.scene.direct.sampled_shadow_rays() as u64;
        let cost = (texels as u64).max(1).saturating_mul(casts);
        let fits = (budget / cost).min(usize::MAX as u64) as usize;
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
                "the final gather is off: {texels} or more texels in its scope × {requested} rays × \
                 {casts} ray casts each is over its budget of {budget} casts, which leaves \
                 fewer than {MIN_BUDGET_GATHER_RAYS} rays a texel; --final-gather R gathers anyway"
            )
        } else {
            format!(
                "the final gather casts {} rays a texel, not {requested}, to keep {texels} \
                 texels in its scope ({casts} ray casts a ray) within its budget of {budget} \
                 casts; --final-gather R sets them",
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
        let normals = &self.ctx.surfaces.normals;
        let settings = self.ctx.settings;
        let _ = on_progress(BakeProgress::Phase(Phase::Gather));
        if settings.final_gather_budget.is_some()
            && settings.direct_light == DirectLighting::Elements
        {
            report.warnings.extend(self.hold_to_budget(settings, 0));
            return Ok(None);
        }
        // Per plan and texel, the field's value where the scope leaves the texel to the field
        // (and for sealed texels and those of no triangle, nothing); `None` where it gathers.
        // The budget counts what gathers; once more texels than it can hold are found, the
        // rest need not be looked at (the gather is off).
        let most = self.most_texels(settings);
        let over = |in_scope: usize| most.is_some_and(|most| in_scope > most);
        let mut scoped: Vec<Option<Vec<Option<DVec3>>>> = Vec::with_capacity(texels.plans.len());
        let mut in_scope = 0;
        'plans: for plan in &texels.plans {
            let Some(plan) = plan else {
                scoped.push(None);
                continue;
            };
            let mut values = Vec::with_capacity(plan.texels.len());
            for batch in plan.texels.chunks(SCOPE_BATCH) {
                if over(in_scope) {
                    break 'plans;
                }
                let start = values.len();
                values.par_extend(batch.par_iter().map(
                    |t| match t.as_ref().filter(|t| !t.sealed) {
                        None => Some(DVec3::ZERO),
                        Some(t) => {
                            self.outside_scope(t.point, normals[t.surface as usize], t.surface)
                        }
                    },
                ));
                in_scope += values[start..].iter().filter(|v| v.is_none()).count();
            }
            scoped.push(Some(values));
        }
        if let Some(warning) = self.hold_to_budget(settings, in_scope) {
            report.warnings.push(warning);
        }
        // A scope pass stopped early found more texels than the budget holds at the fewest
        // rays allowed: the budget has turned the gather off.
        if self.rays == 0 || scoped.len() < texels.plans.len() {
            self.rays = 0;
            return Ok(None);
        }
        let cache_scope = self.ctx.settings.final_gather_scope == GatherScope::Cache;
        let lattice = if cache_scope {
            cache_lattice(texels)
        } else {
            Vec::new()
        };
        let total = lattice.len() + in_scope;
        let records = self.gather_records(&lattice, total, on_progress)?;
        report.gather_records = records.len();
        self.cache = cache_scope.then(|| IrradianceCache::new(records));

        let mut done = report.gather_records;
        report.gathered_texels = report.gather_records;
        let mut out = Vec::with_capacity(texels.plans.len());
        for (plan, scoped) in texels.plans.iter().zip(scoped) {
            let (Some(plan), Some(mut values)) = (plan, scoped) else {
                out.push(None);
                continue;
            };
            for (chunk, batch) in values
                .chunks_mut(GATHER_BATCH)
                .zip(plan.texels.chunks(GATHER_BATCH))
            {
                let in_batch = chunk.iter().filter(|v| v.is_none()).count();
                let gathered: usize = chunk
                    .par_iter_mut()
                    .zip(batch)
                    .map(
                        |(value, t)| match (&value, t.as_ref().filter(|t| !t.sealed)) {
                            (None, Some(t)) => {
                                let (e, gathered) = self.inside_scope(
                                    t.point,
                                    normals[t.surface as usize],
                                    t.surface,
                                );
                                *value = Some(e);
                                usize::from(gathered)
                            }
                            _ => 0,
                        },
                    )
                    .sum();
                report.gathered_texels += gathered;
                done += in_batch;
                if on_progress(BakeProgress::Gather { done, total }).is_break() {
                    return Err(BakeError::Cancelled);
                }
            }
            out.push(Some(
                values.into_iter().map(Option::unwrap_or_default).collect(),
            ));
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
