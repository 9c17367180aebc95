//! The lightmap bake: a glTF scene in, one lightmap per mesh instance out.
//!
//! Data flow, one phase after another ([`Phase`]):
//! 1. **unwrap** — each mesh instance's primitives go into one xatlas atlas in world space at
//!    `texels_per_unit` (or keep their TEXCOORD_1 with `keep_uv1`), shrunk if the atlas would
//!    exceed `max_atlas_size`;
//! 2. **subdivide** — triangles become radiosity surfaces (pairs of coplanar triangles that form
//!    a convex quad are merged, so a wall is one quad, not two slivers), cut into patches and
//!    elements ([`crate::patches`]); albedo = baseColor × (1 − metallic), the texture averaged
//!    over each element's footprint, capped at `max_albedo`;
//! 3. **solve** — punctual lights' direct irradiance is added to the elements
//!    ([`Solver::add_direct_irradiance`]), then progressive refinement runs to convergence; with
//!    `refinement.mode` adaptive, solve → mark → split repeats ([`crate::refine`]) and the last
//!    solve, finished to the final tolerance, is the result;
//! 4. **texels** — every covered texel ([`crate::lightmap::cover`]) gets E / π at the surface
//!    point it stands for ([`crate::reconstruct`]: direct light computed at the point +
//!    interpolated indirect, none where the point is sealed; with [`DirectLighting::Elements`]
//!    the interpolated field carries the direct light too), then the padding and the sealed
//!    texels (never seen) are filled by dilation. Occluder-only instances get no
//!    atlas and no lightmap.
//!
//! Modes: `full` bakes all light; `indirect` leaves out the direct light of punctual lights,
//! which Bevy's realtime lights draw at runtime (emissive surfaces have no realtime counterpart:
//! their direct light stays baked). Probes follow the same mode.
//!
//! Determinism: every phase is a pure function of the scene and the settings; parallel loops
//! (rayon) write by index and every reduction runs in a fixed order.

use glam::{DVec2, DVec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::ops::ControlFlow;
use std::time::Instant;

use crate::contact::nearest_contacts;
use crate::formfactor::{ReceiverSet, mix_seed};
use crate::gather::{GatherScene, HitVisibility};
use crate::geometry::{Placement, stratified_points};
use crate::gltf_import::{ImportedScene, barycentric};
use crate::irradiance_cache::{CACHE_SPACING, CacheRecord, IrradianceCache};
use crate::lightmap::{Lightmap, cover, dilate};
use crate::patches::{Discretization, SubdivisionSettings};
use crate::reconstruct::{DirectLight, ElementField, NodalRule};
use crate::refine::{
    AdaptiveMesh, DirectCheck, Reason, RefinementSettings, Skipped, SubdivisionMode,
};
use crate::scene::{Scene, SceneError, Surface};
use crate::sealing::{point_is_sealed, sealed_fractions, sealing_gap};
use crate::solver::{EnergyBalance, Progress, Solver, SolverSettings, StopReason};
use crate::xatlas::{MeshInput, UnwrapSettings, unwrap};

pub use crate::manifest::BakeMode;

/// Everything that decides a bake.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BakeSettings {
    /// Lightmap texels per world unit (metres in glTF).
    pub texels_per_unit: f32,
    /// Texels of padding around each chart, filled by dilation.
    pub padding: u32,
    /// Largest lightmap side; a bigger atlas is re-packed at a lower density.
    pub max_atlas_size: u32,
    /// Use the meshes' own TEXCOORD_1 where every primitive of an instance has one in [0, 1].
    pub keep_uv1: bool,
    pub mode: BakeMode,
    pub subdivision: SubdivisionSettings,
    /// Uniform elements, or adaptive refinement from `subdivision`'s elements ([`crate::refine`]).
    #[serde(default)]
    pub refinement: RefinementSettings,
    pub solver: SolverSettings,
    /// Shadow-ray targets per emitting patch for the texels' exact direct light.
    pub visibility_points: usize,
    /// Albedo is capped here: an albedo of 1 (a common glTF white) would never converge.
    pub max_albedo: f64,
    /// Hand a [`BakeProgress::Preview`] to the progress callback every this many shots; 0: never.
    /// Previews do not change the result.
    pub preview_every_shots: usize,
    /// Probes gather their reflected light over their hemisphere with this many rays
    /// ([`crate::gather`]: one bounce from the solved scene, exact direct light at every hit)
    /// instead of reading the elements' field; 0 reads the field, as the texels do. For
    /// references: far slower, and independent of the element mesh at the probe.
    #[serde(default)]
    pub probe_gather_rays: usize,
    /// Where the direct light of emitters and punctual lights is resolved: exactly per texel
    /// (the default), or by the elements like the reflected light (classical radiosity).
    #[serde(default)]
    pub direct_light: DirectLighting,
    /// How the element field gets its nodal values ([`NodalRule`]); `None` (the default) lets
    /// the bake choose by what the elements carry ([`BakeSettings::field_rule`]).
    #[serde(default)]
    pub nodal_rule: Option<NodalRule>,
    /// Final gather: every open texel gathers its reflected light over its hemisphere with this
    /// many rays ([`crate::gather`]: Lambert's exact direct light at every hit, shadowed by one
    /// ray drawn for all the emitters, the element field only for light reflected more than
    /// once) instead of reading the element field; 0 (the default) reads the field. Far slower
    /// (each ray costs a shadow ray to the emitters and one per punctual light at its hit), and
    /// the lightmap then hardly depends on the element mesh: what nodal
    /// interpolation blurs (contacts, the reflected light of a penumbra) is resolved per texel.
    /// Needs direct light per texel ([`DirectLighting::Texels`]).
    #[serde(default)]
    pub final_gather_rays: usize,
    /// Which texels the final gather gathers (the rest read the field).
    #[serde(default)]
    pub final_gather_scope: GatherScope,
    /// The final solve's weak-shot floor rises with its finest elements
    /// ([`BakeSettings::solver_for`]: meshes finer than the default's two elements per patch
    /// edge shoot weak shots at more cells, so their form-factor noise does not outgrow what
    /// they resolve; refinement's intermediate passes keep the configured floor); off, every
    /// solve keeps `solver.weak_shot_resolution`, faster and noisier on fine meshes.
    #[serde(default = "crate::solver::yes")]
    pub weak_shots_follow_elements: bool,
}

/// Which texels a final gather ([`BakeSettings::final_gather_rays`]) gathers.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum GatherScope {
    /// Every open texel.
    #[default]
    Everywhere,
    /// The open texels within their element's size of a contact ([`crate::contact`]: a wall at
    /// a corner, a block's side at its foot), where the field's interpolation is least right;
    /// the others read the field.
    Contacts,
    /// Every open texel, through an irradiance cache ([`crate::irradiance_cache`]): one texel in
    /// 16 gathers, the others interpolate those gathers where they are valid (away from other
    /// surfaces, where neighbouring gathers agree) and gather for themselves where none is
    /// (beside a contact, where light changes).
    Cache,
}

impl BakeSettings {
    /// The solver settings for a solve on `discretization`: `solver`, with its weak-shot floor
    /// raised for the finest elements where [`BakeSettings::weak_shots_follow_elements`] (an
    /// element split k times is 2^k times finer than its initial one).
    pub fn solver_for(&self, discretization: &Discretization) -> SolverSettings {
        if !self.weak_shots_follow_elements {
            return self.solver;
        }
        let depth = discretization.elements.iter().map(|e| e.level).max();
        let per_patch_edge =
            self.subdivision.elements_per_patch_edge as f64 * 2f64.powi(depth.unwrap_or(0).into());
        self.solver.for_receivers(per_patch_edge)
    }

    /// The nodal rule of the fields texels read: `nodal_rule` where set, otherwise by what the
    /// elements carry. Reflected light alone: [`NodalRule::Gradient`] (exact for linearly
    /// varying light out to outlines and on graded meshes). Direct light too
    /// ([`DirectLighting::Elements`]): [`NodalRule::Conserving`] — the elements' values are
    /// then accurate means of light that bends inside them (a penumbra, averaged over 64 points
    /// where it varies), and the gradient rule's nodes, pulled toward an umbra's lit side, lose
    /// those means. Reflected light alone is smooth, and with the default solver its elements'
    /// form-factor noise, which conserving their means sharpens, outweighs the gain on meshes
    /// finer than the default (both measured in docs/adaptive.md).
    pub fn field_rule(&self) -> NodalRule {
        self.nodal_rule.unwrap_or(match self.direct_light {
            DirectLighting::Texels => NodalRule::Gradient,
            DirectLighting::Elements => NodalRule::Conserving,
        })
    }
}

/// Where a bake resolves direct light.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum DirectLighting {
    /// Every texel computes its direct light exactly (Lambert × shadow rays for emitting
    /// patches, the falloffs for punctual lights); the elements carry only reflected light.
    /// Shadows are as sharp as the texels whatever the element mesh.
    #[default]
    Texels,
    /// The elements carry direct light too (each the mean over its stratified points) and the
    /// texels interpolate all of it, as in classical radiosity: no shadow rays per texel, and
    /// shadows only as sharp as the elements — where adaptive refinement earns its keep.
    Elements,
}

impl Default for BakeSettings {
    fn default() -> Self {
        Self {
            texels_per_unit: 64.0,
            padding: 2,
            max_atlas_size: 4096,
            keep_uv1: false,
            mode: BakeMode::Full,
            subdivision: SubdivisionSettings::default(),
            refinement: RefinementSettings::default(),
            // Direct light is exact (see `bake`); reflected light is smooth, and one shooting
            // point with a 16-point near-field correction is the fast setting for it (Cornell
            // box: 1.48% texel RMS in 0.16 s of solve; four points with 64: 0.56% in 0.34 s,
            // docs/lightmaps.md).
            // Reflected shots weaken fast, and each needs cells only in proportion to its power
            // (the solver's resolution by power): down to an eighth of the frequency (furnished room:
            // 0.125 and 0.25 are equally far from a full-resolution reference, 0.125 solves in 37%
            // less time; docs/lightmaps.md). That floor is for these two elements per patch
            // edge: finer meshes raise it (`weak_shots_follow_elements`).
            solver: SolverSettings {
                shooting_points: 1,
                near_field_points: 16,
                weak_shot_resolution: 0.125,
                ..SolverSettings::default()
            },
            visibility_points: 16,
            max_albedo: 0.95,
            preview_every_shots: 0,
            probe_gather_rays: 0,
            direct_light: DirectLighting::Texels,
            nodal_rule: None,
            final_gather_rays: 0,
            final_gather_scope: GatherScope::Everywhere,
            weak_shots_follow_elements: true,
        }
    }
}

/// The bake's phases, in order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    Unwrap,
    Subdivide,
    /// Exact direct light at every element and texel.
    Direct,
    Solve,
    /// Reflected light gathered per texel ([`BakeSettings::final_gather_rays`]).
    Gather,
    /// Indirect light interpolated into the texels, dilation.
    Texels,
}

impl Phase {
    /// Lower-case name for progress bars and status lines.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Unwrap => "unwrap",
            Phase::Subdivide => "subdivide",
            Phase::Direct => "direct",
            Phase::Solve => "solve",
            Phase::Gather => "gather",
            Phase::Texels => "texels",
        }
    }
}

/// What a progress callback sees.
#[derive(Clone, Copy, Debug)]
pub enum BakeProgress<'a> {
    /// A phase begins.
    Phase(Phase),
    /// A shot of the solve finished.
    Shot(&'a Progress),
    /// Every [`BakeSettings::preview_every_shots`] shots: the lightmaps of the solution so far,
    /// with the ambient term for what is still unshot (display only; the bake goes on unchanged).
    Preview(&'a [InstanceLightmap]),
    /// The final gather has gathered `done` of its `total` texels (after each batch).
    Gather { done: usize, total: usize },
}

/// A probe point: position and unit normal, in the glTF's world coordinates.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Probe {
    pub p: DVec3,
    pub n: DVec3,
}

/// A probe's answer: incident irradiance (glTF emission units × sr), or why there is none.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProbeResult {
    pub p: DVec3,
    pub n: DVec3,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub irradiance: Option<DVec3>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub surface: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// One mesh instance's lightmap and the UVs that address it.
#[derive(Clone, Debug)]
pub struct InstanceLightmap {
    /// Index into [`ImportedScene::instances`].
    pub instance: usize,
    pub lightmap: Lightmap,
    /// Per primitive: the unwrapped vertices (each refers to an input vertex) and triangles.
    pub primitives: Vec<UnwrappedPrimitive>,
    /// blake3 of the instance's local-space triangle corners (see [`geometry_hash`]).
    pub geometry_hash: String,
}

/// A primitive after unwrapping: xatlas splits vertices along chart seams.
#[derive(Clone, Debug, PartialEq)]
pub struct UnwrappedPrimitive {
    /// Input vertex of each output vertex.
    pub xref: Vec<u32>,
    /// TEXCOORD_1, normalized to [0, 1] (v down, as glTF).
    pub uv1: Vec<[f32; 2]>,
    pub indices: Vec<u32>,
}

/// Counts and times of a bake.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BakeReport {
    pub meshes: usize,
    pub triangles: usize,
    pub degenerate_triangles: usize,
    pub surfaces: usize,
    pub patches: usize,
    pub elements: usize,
    pub texels: usize,
    pub covered_texels: usize,
    /// Texels the final gather gathered (the others of its scope read the field, or the
    /// irradiance cache's records); 0 without one.
    #[serde(default)]
    pub gathered_texels: usize,
    /// Of those, the irradiance cache's records (`GatherScope::Cache`: the lattice texels, the
    /// rest are the texels no record served); 0 without one.
    #[serde(default)]
    pub gather_records: usize,
    pub lights: usize,
    pub shots: usize,
    /// Shots per resolution level: level k at 2^(−k/2) of the configured frequency per side
    /// (resolution by power, see [`crate::solver`]).
    pub shots_by_resolution: Vec<usize>,
    /// The weak-shot floor the final solve used ([`BakeSettings::solver_for`]).
    #[serde(default)]
    pub weak_shot_resolution: f64,
    pub unshot_fraction: f64,
    pub stop: Option<StopReason>,
    pub energy: EnergyBalance,
    pub energy_relative_error: f64,
    pub albedo_capped_surfaces: usize,
    /// `uniform` or `adaptive`.
    #[serde(default)]
    pub subdivision: SubdivisionMode,
    /// Elements before refinement (uniform: = `elements`).
    #[serde(default)]
    pub initial_elements: usize,
    /// Adaptive: the elements a uniform subdivision as fine as the finest element would need.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub uniform_equivalent_elements: Option<usize>,
    /// Adaptive: the contact pass, then one entry per solve that was refined.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub refinement: Vec<RefinementPass>,
    /// Adaptive: what refinement skipped.
    #[serde(default)]
    pub skipped: Skipped,
    /// Seconds per phase.
    pub seconds: PhaseSeconds,
}

/// One refinement step of an adaptive bake.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RefinementPass {
    /// Elements of the mesh that was marked.
    pub elements: usize,
    /// Shots of its solve (0 for the contact pass, which needs none).
    pub shots: usize,
    pub contact: usize,
    pub gradient: usize,
    pub visibility: usize,
    /// Marked because the field's direct light departs from the exact one (direct light from
    /// the elements only).
    #[serde(default)]
    pub direct: usize,
    /// Elements split (within the budget and the minimum size).
    pub split: usize,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PhaseSeconds {
    pub unwrap: f64,
    pub subdivide: f64,
    #[serde(default)]
    pub direct: f64,
    pub solve: f64,
    /// The final gather ([`BakeSettings::final_gather_rays`]); 0 without one.
    #[serde(default)]
    pub gather: f64,
    pub texels: f64,
}

/// The bake's result, in memory.
pub struct Baked {
    pub lightmaps: Vec<InstanceLightmap>,
    pub probes: Vec<ProbeResult>,
    pub report: BakeReport,
}

/// Why a bake failed.
#[derive(Debug, thiserror::Error)]
pub enum BakeError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error("unwrapping {instance}: {error}")]
    Unwrap { instance: String, error: String },
    #[error("the scene has no light: no emissive material and no KHR_lights_punctual light")]
    NoLight,
    #[error("the bake was cancelled")]
    Cancelled,
    #[error("invalid bake settings: {0}")]
    Settings(String),
}

/// Where each radiosity surface came from.
#[derive(Clone, Copy, Debug)]
struct SurfaceSource {
    instance: u32,
    primitive: u32,
    /// One or two triangles (a merged quad).
    triangles: [u32; 2],
    count: u8,
}

/// blake3 over an instance's triangles' corner positions (local space, f32 little-endian, in
/// triangle order), hex: unchanged by re-indexing or seam splitting, changed by any edit of
/// the geometry.
pub fn geometry_hash(instance: &crate::gltf_import::MeshInstance) -> String {
    let mut hasher = blake3::Hasher::new();
    for primitive in &instance.primitives {
        for &i in &primitive.indices {
            for c in primitive.positions[i as usize] {
                hasher.update(&c.to_le_bytes());
            }
        }
    }
    hasher.finalize().to_hex().to_string()
}

/// Bakes `scene`; `on_progress` may cancel during the solve by returning `Break`.
pub fn bake(
    scene: &ImportedScene,
    settings: &BakeSettings,
    probes: &[Probe],
    mut on_progress: impl FnMut(BakeProgress) -> ControlFlow<()>,
) -> Result<Baked, BakeError> {
    let mut report = BakeReport {
        meshes: scene.instances.len(),
        triangles: scene.triangle_count(),
        lights: scene.lights.len(),
        ..Default::default()
    };

    if settings.final_gather_rays > 0 && settings.direct_light == DirectLighting::Elements {
        return Err(BakeError::Settings(
            "the final gather needs direct light per texel (direct_light: texels): it adds the \
             exact direct light at every hit, which elements carrying direct light would count twice"
                .into(),
        ));
    }
    let _ = on_progress(BakeProgress::Phase(Phase::Unwrap));
    let clock = Instant::now();
    // Occluder-only instances block and reflect light but get no lightmap: no atlas.
    let atlases = scene
        .instances
        .iter()
        .map(|instance| {
            (!instance.occluder_only)
                .then(|| unwrap_instance(instance, settings))
                .transpose()
        })
        .collect::<Result<Vec<_>, _>>()?;
    report.seconds.unwrap = clock.elapsed().as_secs_f64();

    let _ = on_progress(BakeProgress::Phase(Phase::Subdivide));
    let clock = Instant::now();
    let (radiosity_scene, sources, triangle_surface, stats) = build_surfaces(scene, settings);
    report.degenerate_triangles = stats.degenerate;
    report.albedo_capped_surfaces = stats.capped;
    report.surfaces = radiosity_scene.surfaces.len();
    if radiosity_scene.emitted_power() == DVec3::ZERO && scene.lights.is_empty() {
        return Err(BakeError::NoLight);
    }
    let initial = Discretization::uniform(&radiosity_scene, &settings.subdivision)?;
    report.patches = initial.patches.len();
    report.subdivision = settings.refinement.mode;
    report.initial_elements = initial.elements.len();
    // One BVH over the surfaces for every ray outside the solver (direct light at texels,
    // elements and probes; refinement's tests): refinement changes elements, not surfaces.
    let geometry = ReceiverSet::from_elements(&initial.elements);
    let gap = sealing_gap(&radiosity_scene);
    // Once per surface, not per texel.
    let normals: Vec<DVec3> = radiosity_scene
        .surfaces
        .iter()
        .map(Surface::normal)
        .collect();
    // Uniform mode solves this mesh; adaptive mode refines it.
    let mut initial = Some(initial);
    let mut mesh = (settings.refinement.mode == SubdivisionMode::Adaptive).then(|| {
        let occluder_only: Vec<bool> = sources
            .iter()
            .map(|s| scene.instances[s.instance as usize].occluder_only)
            .collect();
        // Never finer than a texel: an element smaller holds less than one texel's worth.
        let refinement = RefinementSettings {
            min_element_size: settings
                .refinement
                .min_element_size
                .max(1.0 / settings.texels_per_unit.max(1e-6) as f64),
            ..settings.refinement
        };
        AdaptiveMesh::new(
            &radiosity_scene,
            initial.take().expect("not taken yet"),
            &occluder_only,
            &scene.lights,
            &geometry,
            refinement,
        )
    });
    if let Some(mesh) = &mut mesh {
        // Outlines of sealed regions are certain jumps: split them down to the minimum size
        // before any solve, with at most half of the budget.
        let budget = settings
            .refinement
            .max_elements
            .saturating_sub(mesh.element_count())
            / 2;
        let limit = mesh.element_count() + budget;
        loop {
            let elements = mesh.element_count();
            let marks = mesh.mark_contacts();
            let split = mesh.split(&marks, limit.saturating_sub(elements));
            report.refinement.push(RefinementPass {
                elements,
                shots: 0,
                contact: marks.count(Reason::Contact),
                split,
                ..Default::default()
            });
            if split == 0 {
                break;
            }
        }
    }
    report.seconds.subdivide = clock.elapsed().as_secs_f64();

    let _ = on_progress(BakeProgress::Phase(Phase::Direct));
    let clock = Instant::now();
    // Direct light is computed exactly at each element's stratified points (Lambert × shadow
    // rays for emitting patches, Bevy's falloffs for punctual lights) instead of being shot
    // through the dome: it is the least smooth part of the solution, and the texels get the same
    // exact values, so elements and texels agree. The solver then shoots reflected light only.
    // The texels' direct light depends neither on the solve nor on refinement (emitting patches
    // are never refined): it is computed here, once, so that a preview during the solve only
    // adds the indirect field.
    // Only the patches are read, and refinement leaves them as they are.
    let patches = match (&initial, &mesh) {
        (Some(initial), _) => initial,
        (None, Some(mesh)) => &mesh.discretization,
        (None, None) => unreachable!("one of the two holds the mesh"),
    };
    let direct = DirectLight::new(
        &radiosity_scene,
        patches,
        &scene.lights,
        &geometry,
        settings.visibility_points,
    );
    // The direct light the mode bakes: punctual lights' only in full mode.
    let direct_in_mode = |point: DVec3, normal: DVec3, surface: u32| {
        let d = direct.at(point, normal, surface);
        match settings.mode {
            BakeMode::Full => d.emitters + d.lights,
            BakeMode::Indirect => d.emitters,
        }
    };
    let plans: Vec<Option<TexelPlan>> = atlases
        .iter()
        .enumerate()
        .map(|(index, atlas)| {
            let atlas = atlas.as_ref()?;
            Some(plan_texels(
                &scene.instances[index],
                atlas,
                &triangle_surface[index],
                &normals,
                &|point, normal, surface| match settings.direct_light {
                    // The field carries it (see `field_values`).
                    DirectLighting::Elements => DVec3::ZERO,
                    DirectLighting::Texels => direct_in_mode(point, normal, surface),
                },
                &|point, normal, surface| point_is_sealed(point, normal, surface, &geometry, gap),
            ))
        })
        .collect();
    report.seconds.direct = clock.elapsed().as_secs_f64();

    let surface_count = radiosity_scene.surfaces.len();
    let nodal_rule = settings.field_rule();
    // Once per instance, not per preview.
    let hashes: Vec<String> = scene.instances.iter().map(geometry_hash).collect();
    // The lightmaps, given each open texel's reflected light `indirect(instance, texel, t)`.
    type Indirect<'a> = dyn Fn(usize, usize, &PlannedTexel) -> DVec3 + Sync + 'a;
    let lightmaps_of =
        |indirect: &Indirect, plans: &[Option<TexelPlan>]| -> Vec<InstanceLightmap> {
            plans
                .iter()
                .zip(&atlases)
                .enumerate()
                .filter_map(|(index, (plan, atlas))| {
                    Some(InstanceLightmap {
                        instance: index,
                        lightmap: plan
                            .as_ref()?
                            .lightmap(&|texel, t| indirect(index, texel, t), settings.padding),
                        primitives: atlas.as_ref()?.primitives.clone(),
                        geometry_hash: hashes[index].clone(),
                    })
                })
                .collect()
        };
    let (mut direct_seconds, mut solve_seconds) = (0.0, 0.0);
    // One solve on one element mesh: per-element direct light, then progressive refinement
    // with previews.
    let mut solve_pass = |start: PassStart,
                          solver_settings: SolverSettings|
     -> Result<SolvedPass, BakeError> {
        let (mut solver, sealed, from_lights) = match start {
            PassStart::Mesh(discretization) => {
                let clock = Instant::now();
                let element_albedo =
                    element_albedo(scene, &radiosity_scene, &sources, &discretization, settings);
                let mut solver = Solver::new(&radiosity_scene, discretization, solver_settings);
                solver.set_element_albedo(element_albedo);
                let points = settings.solver.shooting_points.max(4);
                // Sealed fractions first where the elements carry direct light: the field
                // shows an element's value / (1 − sealed fraction), so its direct light must be
                // the mean over the same open part (kept for the previews' and the result's
                // fields).
                let sealed = (settings.preview_every_shots > 0
                    || settings.direct_light == DirectLighting::Elements)
                    .then(|| sealed_fractions(&solver.discretization().elements, &geometry, gap));
                let (from_emitters, from_lights): (Vec<DVec3>, Vec<DVec3>) = solver
                    .discretization()
                    .elements
                    .par_iter()
                    .enumerate()
                    .map(|(j, e)| {
                        let at = |point: DVec3| {
                            let d = direct.at(point, e.normal, e.surface);
                            (d.emitters, d.lights)
                        };
                        match (&sealed, settings.direct_light) {
                            (Some(sealed), DirectLighting::Elements) => element_direct_mean(
                                e.vertices(),
                                points,
                                sealed[j],
                                &at,
                                &|point| {
                                    point_is_sealed(point, e.normal, e.surface, &geometry, gap)
                                },
                            ),
                            // Per-texel direct light: the elements' own only feeds the light they
                            // reflect, where the coarse quadrature's error is second order.
                            _ => stratified_points(e.vertices(), points, Placement::Centroid)
                                .iter()
                                .fold((DVec3::ZERO, DVec3::ZERO), |sum, w| {
                                    let (emitters, lights) = at(w.position);
                                    (sum.0 + emitters * w.weight, sum.1 + lights * w.weight)
                                }),
                        }
                    })
                    .unzip();
                solver.replace_emission_with(&from_emitters);
                solver.add_direct_irradiance(&from_lights);
                direct_seconds += clock.elapsed().as_secs_f64();
                (solver, sealed, from_lights)
            }
            PassStart::Resume(pass) => {
                let SolvedPass {
                    mut solver,
                    sealed,
                    from_lights,
                    ..
                } = *pass;
                solver.set_convergence(solver_settings.convergence);
                (solver, sealed, from_lights)
            }
        };

        let _ = on_progress(BakeProgress::Phase(Phase::Solve));
        let clock = Instant::now();
        let solution = loop {
            let (mut cancelled, mut preview_due, mut shots_since) = (false, false, 0usize);
            let solution = solver.solve(|progress| {
                if on_progress(BakeProgress::Shot(progress)).is_break() {
                    cancelled = true;
                    return ControlFlow::Break(());
                }
                shots_since += 1;
                if settings.preview_every_shots > 0 && shots_since >= settings.preview_every_shots {
                    preview_due = true;
                    return ControlFlow::Break(());
                }
                ControlFlow::Continue(())
            });
            if cancelled {
                return Err(BakeError::Cancelled);
            }
            if !preview_due || solution.stop != StopReason::Cancelled {
                break solution;
            }
            // A preview: the indirect light so far plus the ambient term (what is still unshot,
            // spread evenly), so the picture starts about as bright as it ends. Reading the
            // state changes nothing: the solve resumes where it stopped, with the same shots.
            let ambient = solver.ambient_irradiance();
            let values: Vec<DVec3> = field_values(&solution, &from_lights, settings)
                .into_iter()
                .map(|h| h + ambient)
                .collect();
            let field = ElementField::new(
                solver.discretization(),
                surface_count,
                &values,
                sealed.as_deref().unwrap_or_default(),
                nodal_rule,
            );
            let from_field = |_, _, t: &PlannedTexel| field.sample(t.surface as usize, t.point);
            let _ = on_progress(BakeProgress::Preview(&lightmaps_of(&from_field, &plans)));
        };
        solve_seconds += clock.elapsed().as_secs_f64();
        Ok(SolvedPass {
            solver,
            solution,
            sealed,
            from_lights,
        })
    };

    // Adaptive: solve, mark, split, until nothing is marked or the budget or the passes run
    // out. A pass that will be refined again only needs the solution well enough to see where
    // light changes: it converges to ten times the final tolerance, at the configured weak-shot
    // floor; only the final mesh's solve takes the floor its finest elements ask for (raised
    // in every pass, commit cd25c8b, the room's adaptive bakes solved twice as long and were
    // no more accurate on the whole; docs/adaptive.md).
    let mut passes = 0;
    let SolvedPass {
        solver,
        solution,
        sealed,
        from_lights,
    } = loop {
        let refining = mesh
            .as_ref()
            .is_some_and(|_| passes < settings.refinement.passes);
        let discretization = match &mesh {
            Some(mesh) => mesh.discretization.clone(),
            None => initial.take().expect("uniform mode solves once"),
        };
        let solver_settings = if refining {
            SolverSettings {
                convergence: (settings.solver.convergence * 10.0).min(0.05),
                ..settings.solver
            }
        } else {
            settings.solver_for(&discretization)
        };
        let pass = solve_pass(PassStart::Mesh(discretization), solver_settings)?;
        if let (true, Some(mesh)) = (refining, &mut mesh) {
            let solution = &pass.solution;
            // Refinement follows what the texels will interpolate; with exact per-texel direct
            // light an emitter's own light is no visibility source either.
            let direct_field = (settings.direct_light == DirectLighting::Elements).then(|| {
                let direct_part: Vec<DVec3> = solution
                    .direct_irradiance
                    .iter()
                    .zip(&pass.from_lights)
                    .map(|(d, l)| match settings.mode {
                        BakeMode::Full => *d,
                        BakeMode::Indirect => (*d - *l).max(DVec3::ZERO),
                    })
                    .collect();
                ElementField::new(
                    pass.solver.discretization(),
                    surface_count,
                    &direct_part,
                    &[],
                    nodal_rule,
                )
            });
            let marks = mesh.mark(
                &radiosity_scene,
                &field_values(solution, &pass.from_lights, settings),
                &solution.radiosity,
                direct_field.as_ref().map(|field| DirectCheck {
                    field,
                    exact: &direct_in_mode,
                }),
            );
            // Spread what is left of the budget over the passes left, so refinement can go
            // deep where it matters instead of one level everywhere.
            let left = settings.refinement.passes - passes;
            let pass_limit = settings
                .refinement
                .max_elements
                .saturating_sub(mesh.element_count())
                .div_ceil(left as usize);
            let split = mesh.split(&marks, pass_limit);
            report.refinement.push(RefinementPass {
                elements: solution.radiosity.len(),
                shots: solution.shots,
                gradient: marks.count(Reason::Gradient),
                visibility: marks.count(Reason::Visibility),
                direct: marks.count(Reason::Direct),
                split,
                ..Default::default()
            });
            passes += 1;
            if split > 0 {
                continue;
            }
            // Nothing left to split: this mesh is the result, but its solve stopped at the
            // looser tolerance of a pass meant to be refined (ending there left early-stopping
            // adaptive bakes about 1% too dark), and at the configured weak-shot floor. It
            // resumes to the final tolerance, or solves again where its elements raise the
            // floor: the weak shots already shot would keep their noise.
            let final_settings = settings.solver_for(pass.solver.discretization());
            if final_settings.weak_shot_resolution == pass.solver.settings().weak_shot_resolution {
                break solve_pass(PassStart::Resume(Box::new(pass)), final_settings)?;
            }
            let discretization = pass.solver.discretization().clone();
            break solve_pass(PassStart::Mesh(discretization), final_settings)?;
        }
        break pass;
    };
    report.elements = solution.radiosity.len();
    report.uniform_equivalent_elements = mesh.as_ref().map(AdaptiveMesh::uniform_equivalent);
    if let Some(mesh) = &mesh {
        report.skipped = mesh.skipped;
    }
    drop(mesh);
    report.seconds.direct += direct_seconds;
    report.seconds.solve = solve_seconds;
    report.shots = solution.shots;
    report.shots_by_resolution = solver.shots_by_level().to_vec();
    report.weak_shot_resolution = solver.settings().weak_shot_resolution;
    report.stop = Some(solution.stop);
    report.energy = solution.energy;
    report.energy_relative_error = solution.energy.relative_error();
    let emitted = solution.energy.emitted.element_sum();
    report.unshot_fraction = if emitted > 0.0 {
        solution.energy.unshot.element_sum() / emitted
    } else {
        0.0
    };

    // The texels' phase: the field, then (after the final gather, timed apart) the lightmaps.
    let field_clock = Instant::now();
    let discretization = solver.discretization();
    let sealed =
        sealed.unwrap_or_else(|| sealed_fractions(&discretization.elements, &geometry, gap));
    let field = ElementField::new(
        discretization,
        surface_count,
        &field_values(&solution, &from_lights, settings),
        &sealed,
        nodal_rule,
    );
    let field_seconds = field_clock.elapsed().as_secs_f64();
    let gather = GatherScene {
        geometry: &geometry,
        field: &field,
        albedo: solver.element_albedo(),
        direct: &direct,
        normals: &normals,
        hit_visibility: HitVisibility::Sampled,
    };
    let rays = settings.final_gather_rays;
    let clock = Instant::now();
    let open = |t: &Option<PlannedTexel>| t.as_ref().is_some_and(|t| !t.sealed);
    let open_texels: usize = if rays > 0 {
        plans
            .iter()
            .flatten()
            .map(|plan| plan.texels.iter().filter(|t| open(t)).count())
            .sum()
    } else {
        0
    };
    // The irradiance cache's records: the open texels of a lattice every CACHE_SPACING texels
    // of each atlas, gathered first, in batches so that a cancel is heard.
    let cache_scope = rays > 0 && settings.final_gather_scope == GatherScope::Cache;
    // Each with its atlas's texel size, which sets its lattice spacing in the world.
    let lattice: Vec<(f64, &PlannedTexel)> = if cache_scope {
        plans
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
    } else {
        Vec::new()
    };
    let gather_total = lattice.len() + open_texels;
    if rays > 0 {
        let _ = on_progress(BakeProgress::Phase(Phase::Gather));
    }
    let mut records = Vec::with_capacity(lattice.len());
    for batch in lattice.chunks(GATHER_BATCH) {
        records.par_extend(batch.par_iter().map(|&(texel, t)| {
            let normal = normals[t.surface as usize];
            let seed = point_seed(settings.solver.seed, t.point);
            let g = gather.gather(t.point, normal, t.surface, rays, seed);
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
        if on_progress(BakeProgress::Gather {
            done,
            total: gather_total,
        })
        .is_break()
        {
            return Err(BakeError::Cancelled);
        }
    }
    report.gather_records = records.len();
    let cache = cache_scope.then(|| IrradianceCache::new(records));
    // The final gather's reflected light at an open point: gathered, or outside the gather's
    // scope the field's (or the cache's); and whether it gathered.
    let final_gather_at = |point: DVec3, normal: DVec3, surface: u32| -> (DVec3, bool) {
        match (&cache, settings.final_gather_scope) {
            (Some(cache), _) => {
                if let Some(value) = cache.interpolate(point, normal) {
                    return (value, false);
                }
            }
            (None, GatherScope::Contacts) => {
                let Some((value, j)) = field.sample_with_element(surface as usize, point) else {
                    return (DVec3::ZERO, false);
                };
                let size = discretization.elements[j].area.sqrt();
                let contacts = nearest_contacts(&geometry, point, normal, surface, size, gap);
                if contacts.corner.is_none() {
                    return (value, false);
                }
            }
            (None, _) => {}
        }
        // Seeded by the point: a texel's gather does not depend on the others, nor on the
        // thread, and a probe at a texel's point reads what the texel stored.
        let seed = point_seed(settings.solver.seed, point);
        (
            gather.gather(point, normal, surface, rays, seed).irradiance,
            true,
        )
    };
    // The final gather, in batches so that a cancel is heard: per plan, per texel, its
    // reflected light; sealed texels and those of no triangle: none.
    let gathered: Vec<Option<Vec<DVec3>>> = if rays > 0 {
        let mut done = report.gather_records;
        report.gathered_texels = report.gather_records;
        let mut out = Vec::with_capacity(plans.len());
        for plan in &plans {
            let Some(plan) = plan else {
                out.push(None);
                continue;
            };
            let mut values = vec![DVec3::ZERO; plan.texels.len()];
            for (chunk, texels) in values
                .chunks_mut(GATHER_BATCH)
                .zip(plan.texels.chunks(GATHER_BATCH))
            {
                report.gathered_texels += chunk
                    .par_iter_mut()
                    .zip(texels)
                    .map(|(value, t)| {
                        let Some(t) = t.as_ref().filter(|t| !t.sealed) else {
                            return 0;
                        };
                        let gathered;
                        (*value, gathered) =
                            final_gather_at(t.point, normals[t.surface as usize], t.surface);
                        usize::from(gathered)
                    })
                    .sum::<usize>();
                done += texels.iter().filter(|t| open(t)).count();
                if on_progress(BakeProgress::Gather {
                    done,
                    total: gather_total,
                })
                .is_break()
                {
                    return Err(BakeError::Cancelled);
                }
            }
            out.push(Some(values));
        }
        out
    } else {
        Vec::new()
    };
    report.seconds.gather = clock.elapsed().as_secs_f64();

    let _ = on_progress(BakeProgress::Phase(Phase::Texels));
    let clock = Instant::now();
    let lightmaps = if rays > 0 {
        // Every plan that has a lightmap was gathered.
        lightmaps_of(
            &|instance, texel, _| {
                gathered[instance]
                    .as_ref()
                    .map_or(DVec3::ZERO, |g| g[texel])
            },
            &plans,
        )
    } else {
        lightmaps_of(&|_, _, t| field.sample(t.surface as usize, t.point), &plans)
    };
    for lightmap in &lightmaps {
        report.covered_texels += lightmap.lightmap.covered.iter().filter(|c| **c).count();
        report.texels += lightmap.lightmap.texels.len();
    }
    drop(plans);

    // Gathering probes add the exact direct light at each hit to the field's light reflected
    // more than once, so they read an indirect-only field whatever `direct_light` is, built by
    // the rule for reflected light alone.
    let indirect_field = (settings.probe_gather_rays > 0
        && settings.direct_light == DirectLighting::Elements)
        .then(|| {
            ElementField::new(
                discretization,
                surface_count,
                &indirect_part(&solution),
                &sealed,
                BakeSettings {
                    direct_light: DirectLighting::Texels,
                    ..*settings
                }
                .field_rule(),
            )
        });
    let probe_gather = GatherScene {
        field: indirect_field.as_ref().unwrap_or(&field),
        hit_visibility: HitVisibility::Resolved,
        ..gather
    };
    let irradiance_at = |point: DVec3, surface: u32| -> DVec3 {
        let normal = normals[surface as usize];
        let gathering = settings.probe_gather_rays > 0;
        if settings.direct_light == DirectLighting::Elements && !gathering {
            // What the texels store: the field alone carries direct light.
            return if point_is_sealed(point, normal, surface, &geometry, gap) {
                DVec3::ZERO
            } else {
                field.sample(surface as usize, point)
            };
        }
        let d = direct.at(point, normal, surface);
        let mut e = d.emitters;
        if !point_is_sealed(point, normal, surface, &geometry, gap) {
            e += if gathering {
                // Seeded by the point, so a probe's answer does not depend on the others.
                let seed = point_seed(settings.solver.seed, point);
                probe_gather
                    .gather(point, normal, surface, settings.probe_gather_rays, seed)
                    .irradiance
            } else if rays > 0 {
                final_gather_at(point, normal, surface).0
            } else {
                field.sample(surface as usize, point)
            };
        }
        if settings.mode == BakeMode::Full {
            e += d.lights;
        }
        e
    };

    // A probe may sit this far off its surface: 1e-4 of the scene's extent.
    let tolerance = 1e-4
        * radiosity_scene
            .surfaces
            .iter()
            .flat_map(|s| &s.vertices)
            .fold(0.0f64, |m, v| m.max(v.abs().max_element()))
            .max(1e-9);
    let probes = probes
        .par_iter()
        .map(|probe| evaluate_probe(probe, &radiosity_scene, &normals, tolerance, &irradiance_at))
        .collect();
    report.seconds.texels = field_seconds + clock.elapsed().as_secs_f64();
    Ok(Baked {
        lightmaps,
        probes,
        report,
    })
}

/// Texels the final gather computes between two looks at the progress callback (a cancel waits
/// for at most one batch: about 4 s at 1,024 rays on two cores, from the Cornell box's 34 s for
/// 8,599 texels, docs/adaptive.md).
const GATHER_BATCH: usize = 1024;

/// A seed decided by a point alone (and the solver's seed): gathers at a point answer the same
/// whatever else is gathered, on whatever thread.
fn point_seed(seed: u64, point: DVec3) -> u64 {
    point
        .to_array()
        .iter()
        .fold(seed, |s, c| mix_seed(s, c.to_bits()))
}

/// Points a partly sealed element or one a shadow's outline crosses averages its direct light
/// over (an 8 × 8 grid): four points misjudge a sealed share or a penumbra by up to a quarter of
/// the element, and where the elements carry direct light the lightmap shows that error.
const FINE_DIRECT_POINTS: usize = 64;

/// The direct light an element carries when the lightmap shows it (`DirectLighting::Elements`):
/// its mean over the element, the sealed part dark, as `(emitters, lights)`. `at` is the direct
/// light at a point, `sealed_fraction` the element's ([`crate::sealing::sealed_fraction`]).
///
/// The field shows value / (1 − f) on the open part, so the value is (1 − f) × the mean over
/// the open part, both from the same f: with f taken from 4 points instead, an element a
/// block's outline crosses came out up to a third too bright or too dark. `coarse_points`
/// stratified points decide where light is even; where they differ by more than a tenth of the
/// largest, or the element is partly sealed, [`FINE_DIRECT_POINTS`] do, the sealed ones left
/// out.
fn element_direct_mean(
    vertices: &[DVec3],
    coarse_points: usize,
    sealed_fraction: f64,
    at: &dyn Fn(DVec3) -> (DVec3, DVec3),
    is_sealed: &dyn Fn(DVec3) -> bool,
) -> (DVec3, DVec3) {
    let open = (1.0 - sealed_fraction).clamp(0.0, 1.0);
    if open <= 0.0 {
        return (DVec3::ZERO, DVec3::ZERO);
    }
    let partly_sealed = sealed_fraction > 1e-9;
    let mean = |points: &[(f64, (DVec3, DVec3))]| {
        let weight: f64 = points.iter().map(|(w, _)| w).sum();
        let sum = points.iter().fold((DVec3::ZERO, DVec3::ZERO), |s, (w, v)| {
            (s.0 + v.0 * *w, s.1 + v.1 * *w)
        });
        (weight > 0.0).then(|| (sum.0 / weight, sum.1 / weight))
    };
    let coarse_at = stratified_points(vertices, coarse_points, Placement::Centroid);
    let coarse: Vec<(f64, (DVec3, DVec3))> = coarse_at
        .iter()
        .map(|w| (w.weight, at(w.position)))
        .collect();
    let level: Vec<f64> = coarse
        .iter()
        .map(|(_, (e, l))| (*e + *l).element_sum())
        .collect();
    let (low, high) = level
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
    if !partly_sealed && high - low <= 0.1 * high {
        return mean(&coarse).unwrap_or_default();
    }
    let fine: Vec<(f64, (DVec3, DVec3))> =
        stratified_points(vertices, FINE_DIRECT_POINTS, Placement::Centroid)
            .iter()
            .filter(|w| !partly_sealed || !is_sealed(w.position))
            .map(|w| (w.weight, at(w.position)))
            .collect();
    // No fine point open (a sliver of open part): the coarse open points, else nothing.
    let open_mean = mean(&fine).or_else(|| {
        let open_coarse: Vec<_> = coarse_at
            .iter()
            .zip(&coarse)
            .filter(|(w, _)| !is_sealed(w.position))
            .map(|(_, c)| *c)
            .collect();
        mean(&open_coarse)
    });
    open_mean.map_or((DVec3::ZERO, DVec3::ZERO), |(e, l)| (e * open, l * open))
}

/// What a solve starts from: a new element mesh, or a solve to finish at another tolerance.
enum PassStart {
    Mesh(Discretization),
    Resume(Box<SolvedPass>),
}

/// One solve's outcome: the solver, its solution, the elements' sealed fractions when a
/// preview or element-borne direct light needed them, and each element's direct irradiance
/// from punctual lights.
struct SolvedPass {
    solver: Solver,
    solution: crate::solver::Solution,
    sealed: Option<Vec<f64>>,
    from_lights: Vec<DVec3>,
}

/// Per element, what the texels interpolate: the reflected light when direct light is exact
/// per texel; with [`DirectLighting::Elements`] all of it, less the punctual lights' direct
/// light in [`BakeMode::Indirect`] (Bevy draws that at runtime).
fn field_values(
    solution: &crate::solver::Solution,
    from_lights: &[DVec3],
    settings: &BakeSettings,
) -> Vec<DVec3> {
    match (settings.direct_light, settings.mode) {
        (DirectLighting::Texels, _) => indirect_part(solution),
        (DirectLighting::Elements, BakeMode::Full) => solution.irradiance.clone(),
        (DirectLighting::Elements, BakeMode::Indirect) => solution
            .irradiance
            .iter()
            .zip(from_lights)
            .map(|(h, l)| (*h - *l).max(DVec3::ZERO))
            .collect(),
    }
}

/// Per element, the irradiance that did not come straight from a light: what the field
/// interpolates when direct light is exact per texel.
fn indirect_part(solution: &crate::solver::Solution) -> Vec<DVec3> {
    solution
        .irradiance
        .iter()
        .zip(&solution.direct_irradiance)
        .map(|(h, d)| (*h - *d).max(DVec3::ZERO))
        .collect()
}

/// One covered texel: the surface and world point it samples, its exact direct irradiance,
/// and whether another surface lies against it (then it gets no indirect light either).
struct PlannedTexel {
    surface: u32,
    point: DVec3,
    direct: DVec3,
    sealed: bool,
}

/// An instance's atlas, texel by texel, before the solve: everything a lightmap needs but the
/// indirect field.
struct TexelPlan {
    width: u32,
    height: u32,
    /// The world size of one of its texels ([`Atlas::texel`]).
    texel: f64,
    texels: Vec<Option<PlannedTexel>>,
}

impl TexelPlan {
    /// The lightmap: per covered texel (direct + indirect) / π — Bevy's `Lightmap` holds E/π —
    /// then dilation into the padding and the sealed texels. `indirect(index, texel)` is an open
    /// texel's reflected light (the field's, or the final gather's).
    fn lightmap(
        &self,
        indirect: &(dyn Fn(usize, &PlannedTexel) -> DVec3 + Sync),
        padding: u32,
    ) -> Lightmap {
        let texels: Vec<DVec3> = self
            .texels
            .par_iter()
            .enumerate()
            .map(|(index, t)| {
                t.as_ref().map_or(DVec3::ZERO, |t| {
                    let indirect = if t.sealed {
                        DVec3::ZERO
                    } else {
                        indirect(index, t)
                    };
                    (t.direct + indirect) / std::f64::consts::PI
                })
            })
            .collect();
        // Sealed texels are never seen (something lies on them or encloses them), but a
        // bilinear sampler blends them into their open neighbours: they are dilated like the
        // padding, so the open floor next to a box reads its own light, not a dark fringe.
        let mut lightmap = Lightmap {
            width: self.width,
            height: self.height,
            texels,
            covered: self
                .texels
                .iter()
                .map(|t| t.as_ref().is_some_and(|t| !t.sealed))
                .collect(),
        };
        dilate(&mut lightmap, padding.max(1));
        lightmap.covered = self.texels.iter().map(Option::is_some).collect();
        lightmap
    }
}

/// Which texels of `atlas` the instance's triangles cover, where they land in the world, and
/// their direct irradiance `direct(point, normal, surface)`.
fn plan_texels(
    instance: &crate::gltf_import::MeshInstance,
    atlas: &Atlas,
    triangle_surface: &[Vec<Option<u32>>],
    normals: &[DVec3],
    direct: &(dyn Fn(DVec3, DVec3, u32) -> DVec3 + Sync),
    sealed: &(dyn Fn(DVec3, DVec3, u32) -> bool + Sync),
) -> TexelPlan {
    let mut triangles = Vec::new();
    let mut owners = Vec::new();
    for (p, primitive) in atlas.primitives.iter().enumerate() {
        for (t, corners) in primitive.indices.chunks_exact(3).enumerate() {
            let uv = |k: usize| {
                let [u, v] = primitive.uv1[corners[k] as usize];
                DVec2::new(
                    u as f64 * atlas.width as f64,
                    v as f64 * atlas.height as f64,
                )
            };
            triangles.push([uv(0), uv(1), uv(2)]);
            owners.push((p, t));
        }
    }
    let samples = cover(atlas.width, atlas.height, &triangles);
    let texels = samples
        .par_iter()
        .map(|sample| {
            let sample = (*sample)?;
            let (p, t) = owners[sample.triangle as usize];
            let surface = triangle_surface[p][t]?;
            let source = &instance.primitives[p];
            let corners = &source.indices[3 * t..3 * t + 3];
            let world = |k: usize| instance.world_position(source.positions[corners[k] as usize]);
            // A hair inside the triangle: a point exactly on an edge lies in the plane of the
            // neighbouring face, which Lambert's formula then sees edge-on (zero), while every
            // point near the edge sees it at full size.
            let inset = 1e-4;
            let b = sample.barycentric * (1.0 - inset) + DVec3::splat(inset / 3.0);
            let point = world(0) * b.x + world(1) * b.y + world(2) * b.z;
            let normal = normals[surface as usize];
            Some(PlannedTexel {
                surface,
                point,
                direct: direct(point, normal, surface),
                sealed: sealed(point, normal, surface),
            })
        })
        .collect();
    TexelPlan {
        width: atlas.width,
        height: atlas.height,
        texel: atlas.texel,
        texels,
    }
}

/// The probe's surface: the nearest plane within a small distance whose polygon holds the point
/// and whose normal agrees with the probe's.
fn evaluate_probe(
    probe: &Probe,
    scene: &Scene,
    normals: &[DVec3],
    tolerance: f64,
    irradiance_at: &impl Fn(DVec3, u32) -> DVec3,
) -> ProbeResult {
    let mut out = ProbeResult {
        p: probe.p,
        n: probe.n,
        irradiance: None,
        surface: None,
        error: None,
    };
    let n = probe.n.normalize_or_zero();
    if !probe.p.is_finite() || n == DVec3::ZERO || !n.is_finite() {
        out.error = Some("the point or normal is not finite, or the normal is zero".into());
        return out;
    }
    let mut best: Option<(f64, usize)> = None;
    for (index, (surface, &normal)) in scene.surfaces.iter().zip(normals).enumerate() {
        if normal.dot(n) < 0.9 {
            continue;
        }
        let height = normal.dot(probe.p - surface.vertices[0]);
        if height.abs() > tolerance {
            continue;
        }
        let v = &surface.vertices;
        let inside = (0..v.len()).all(|k| {
            let (a, b) = (v[k], v[(k + 1) % v.len()]);
            let edge = b - a;
            edge.cross(probe.p - a).dot(normal) >= -tolerance * edge.length()
        });
        if inside && best.is_none_or(|(h, _)| height.abs() < h) {
            best = Some((height.abs(), index));
        }
    }
    match best {
        Some((_, index)) => {
            let (surface, normal) = (&scene.surfaces[index], normals[index]);
            let on_plane = probe.p - normal * normal.dot(probe.p - surface.vertices[0]);
            out.irradiance = Some(irradiance_at(on_plane, index as u32));
            out.surface = Some(surface.name.clone());
        }
        None => {
            out.error = Some(format!(
                "no surface facing {:?} within {tolerance:.2e} of the point",
                n.to_array()
            ));
        }
    }
    out
}

struct Atlas {
    width: u32,
    height: u32,
    /// The world size of one texel: 1 / `texels_per_unit`, or more where the atlas was shrunk
    /// to fit `max_atlas_size` (or, kept from TEXCOORD_1, its UV area's share of the world's).
    texel: f64,
    primitives: Vec<UnwrappedPrimitive>,
}

fn unwrap_instance(
    instance: &crate::gltf_import::MeshInstance,
    settings: &BakeSettings,
) -> Result<Atlas, BakeError> {
    let fail = |error: String| BakeError::Unwrap {
        instance: instance.node_name.clone(),
        error,
    };
    if settings.keep_uv1
        && instance.primitives.iter().all(|p| {
            p.uv1.as_ref().is_some_and(|uv| {
                uv.iter()
                    .flatten()
                    .all(|c| c.is_finite() && (0.0..=1.0).contains(c))
            })
        })
    {
        // Size the existing atlas for the density: side = √(world area / UV area) × density.
        let (mut world_area, mut uv_area) = (0.0, 0.0);
        for p in &instance.primitives {
            let uv = p.uv1.as_ref().expect("checked above");
            for t in p.indices.chunks_exact(3) {
                let w = |k: usize| instance.world_position(p.positions[t[k] as usize]);
                world_area += 0.5 * (w(1) - w(0)).cross(w(2) - w(0)).length();
                let u = |k: usize| DVec2::from(uv[t[k] as usize].map(f64::from));
                uv_area += 0.5 * (u(1) - u(0)).perp_dot(u(2) - u(0)).abs();
            }
        }
        let side = if uv_area > 0.0 {
            ((world_area / uv_area).sqrt() * settings.texels_per_unit as f64).ceil() as u32
        } else {
            1
        };
        let side = side.clamp(1, settings.max_atlas_size);
        // A texel covers 1 / side² of UV space: (world area / UV area) / side² of the world.
        let texel = if uv_area > 0.0 {
            (world_area / uv_area).sqrt() / side as f64
        } else {
            1.0 / settings.texels_per_unit.max(1e-6) as f64
        };
        return Ok(Atlas {
            width: side,
            height: side,
            texel,
            primitives: instance
                .primitives
                .iter()
                .map(|p| UnwrappedPrimitive {
                    xref: (0..p.positions.len() as u32).collect(),
                    uv1: p.uv1.clone().expect("checked above"),
                    indices: p.indices.clone(),
                })
                .collect(),
        });
    }
    let world: Vec<Vec<[f32; 3]>> = instance
        .primitives
        .iter()
        .map(|p| {
            p.positions
                .iter()
                .map(|v| instance.world_position(*v).as_vec3().to_array())
                .collect()
        })
        .collect();
    let inputs: Vec<MeshInput> = world
        .iter()
        .zip(&instance.primitives)
        .map(|(positions, p)| MeshInput {
            positions,
            indices: &p.indices,
        })
        .collect();
    let mut density = settings.texels_per_unit;
    for _ in 0..8 {
        let atlas = unwrap(
            &inputs,
            &UnwrapSettings {
                texels_per_unit: density,
                padding: settings.padding,
                max_chart_size: settings
                    .max_atlas_size
                    .saturating_sub(2 * settings.padding)
                    .max(1),
            },
        )
        .map_err(|e| fail(e.to_string()))?;
        let side = atlas.width.max(atlas.height);
        if side > settings.max_atlas_size {
            density *= settings.max_atlas_size as f32 / side as f32 * 0.95;
            continue;
        }
        let (w, h) = (atlas.width.max(1) as f32, atlas.height.max(1) as f32);
        return Ok(Atlas {
            width: atlas.width.max(1),
            height: atlas.height.max(1),
            texel: 1.0 / density.max(1e-6) as f64,
            primitives: atlas
                .meshes
                .into_iter()
                .map(|m| UnwrappedPrimitive {
                    xref: m.vertices.iter().map(|v| v.xref).collect(),
                    uv1: m
                        .vertices
                        .iter()
                        .map(|v| [v.uv[0] / w, v.uv[1] / h])
                        .collect(),
                    indices: m.indices,
                })
                .collect(),
        });
    }
    Err(fail(format!(
        "no packing fits in {0}×{0} texels",
        settings.max_atlas_size
    )))
}

struct SurfaceStats {
    degenerate: usize,
    capped: usize,
}

type TriangleSurfaces = Vec<Vec<Vec<Option<u32>>>>;

/// The radiosity scene a bake of `scene` cuts its patches and elements from: its triangles as
/// surfaces, each merged with the next one of its primitive where the two form a planar convex
/// quad, albedos capped at `settings.max_albedo` (for tools that measure a bake's mesh).
pub fn radiosity_scene(scene: &ImportedScene, settings: &BakeSettings) -> Scene {
    build_surfaces(scene, settings).0
}

/// Triangles → surfaces, merging each triangle with the next one of its primitive when the two
/// share an edge and form a planar convex quad.
fn build_surfaces(
    scene: &ImportedScene,
    settings: &BakeSettings,
) -> (Scene, Vec<SurfaceSource>, TriangleSurfaces, SurfaceStats) {
    let mut surfaces = Vec::new();
    let mut sources = Vec::new();
    let mut stats = SurfaceStats {
        degenerate: 0,
        capped: 0,
    };
    let mut map: TriangleSurfaces = Vec::new();
    for (i, instance) in scene.instances.iter().enumerate() {
        let mut per_primitive = Vec::new();
        for (p, primitive) in instance.primitives.iter().enumerate() {
            let material = scene.material(primitive.material);
            let albedo_raw =
                material.base_colour * (1.0 - material.metallic as f64).clamp(0.0, 1.0);
            let albedo = albedo_raw.clamp(DVec3::ZERO, DVec3::splat(settings.max_albedo));
            let triangle = |t: usize| -> [DVec3; 3] {
                let c = &primitive.indices[3 * t..3 * t + 3];
                let mut v =
                    [0, 1, 2].map(|k| instance.world_position(primitive.positions[c[k] as usize]));
                if instance.mirrors() {
                    v.swap(1, 2);
                }
                v
            };
            let count = primitive.indices.len() / 3;
            let mut assigned = vec![None; count];
            let mut t = 0;
            while t < count {
                let a = triangle(t);
                if !is_proper_triangle(&a) {
                    stats.degenerate += 1;
                    t += 1;
                    continue;
                }
                let merged = (t + 1 < count)
                    .then(|| merge_quad(&a, &triangle(t + 1)))
                    .flatten();
                let name = format!("{}/{}#{}", instance.node_name, p, t);
                let index = surfaces.len() as u32;
                if albedo != albedo_raw {
                    stats.capped += 1;
                }
                match merged {
                    Some(quad) => {
                        surfaces.push(Surface::new(name, quad.to_vec(), albedo, material.emission));
                        sources.push(SurfaceSource {
                            instance: i as u32,
                            primitive: p as u32,
                            triangles: [t as u32, t as u32 + 1],
                            count: 2,
                        });
                        assigned[t] = Some(index);
                        assigned[t + 1] = Some(index);
                        t += 2;
                    }
                    None => {
                        surfaces.push(Surface::new(name, a.to_vec(), albedo, material.emission));
                        sources.push(SurfaceSource {
                            instance: i as u32,
                            primitive: p as u32,
                            triangles: [t as u32, t as u32],
                            count: 1,
                        });
                        assigned[t] = Some(index);
                        t += 1;
                    }
                }
            }
            per_primitive.push(assigned);
        }
        map.push(per_primitive);
    }
    (Scene::new(surfaces), sources, map, stats)
}

/// Not too thin to have a normal: area above 1e-12 of its longest edge squared.
fn is_proper_triangle(t: &[DVec3; 3]) -> bool {
    let longest = (0..3)
        .map(|k| (t[(k + 1) % 3] - t[k]).length_squared())
        .fold(0.0, f64::max);
    let doubled_area = (t[1] - t[0]).cross(t[2] - t[0]).length();
    t.iter().all(|v| v.is_finite()) && doubled_area > 1e-12 * longest && longest > 0.0
}

/// The convex quad of two triangles sharing an edge (traversed in opposite directions), if the
/// four points are coplanar and the quad is strictly convex.
fn merge_quad(a: &[DVec3; 3], b: &[DVec3; 3]) -> Option<[DVec3; 4]> {
    if !is_proper_triangle(b) {
        return None;
    }
    for i in 0..3 {
        let (x, y) = (a[i], a[(i + 1) % 3]);
        for j in 0..3 {
            if b[j] == y && b[(j + 1) % 3] == x {
                let normal = (a[1] - a[0]).cross(a[2] - a[0]).normalize();
                let other = (b[1] - b[0]).cross(b[2] - b[0]).normalize();
                if normal.dot(other) < 1.0 - 1e-9 {
                    return None;
                }
                // glTF stores f32 positions, so an exactly planar quad comes back up to a few f32
                // ulps of its coordinates off its plane — more than `Scene::validate`'s 1e-6 of
                // the polygon's size when the quad is small and far from the origin. Within that
                // rounding, snap the fourth vertex onto the first triangle's plane.
                let q = b[(j + 2) % 3];
                let off_plane = (q - x).dot(normal);
                let size = a
                    .iter()
                    .chain(b)
                    .map(|v| (*v - x).length())
                    .fold(0.0, f64::max);
                let magnitude = a
                    .iter()
                    .chain(b)
                    .map(|v| v.abs().max_element())
                    .fold(0.0, f64::max);
                if off_plane.abs() > (1e-7 * size).max(4.0 * f32::EPSILON as f64 * magnitude) {
                    return None;
                }
                let q = q - normal * off_plane;
                let quad = [x, q, y, a[(i + 2) % 3]];
                let convex = (0..4).all(|k| {
                    let (p0, p1, p2) = (quad[k], quad[(k + 1) % 4], quad[(k + 2) % 4]);
                    (p1 - p0).cross(p2 - p1).dot(normal)
                        > 1e-9 * (p1 - p0).length() * (p2 - p1).length()
                });
                return convex.then_some(quad);
            }
        }
    }
    None
}

/// Per element: the surface's albedo, or with a base colour texture, factor × the texture's mean
/// over 16 stratified points of the element, × (1 − metallic), capped.
fn element_albedo(
    scene: &ImportedScene,
    radiosity_scene: &Scene,
    sources: &[SurfaceSource],
    discretization: &Discretization,
    settings: &BakeSettings,
) -> Vec<DVec3> {
    discretization
        .elements
        .par_iter()
        .map(|element| {
            let surface = &radiosity_scene.surfaces[element.surface as usize];
            let source = sources[element.surface as usize];
            let instance = &scene.instances[source.instance as usize];
            let primitive = &instance.primitives[source.primitive as usize];
            let material = scene.material(primitive.material);
            let Some((texture, set)) = material.base_colour_texture else {
                return surface.albedo;
            };
            let uvs = match set {
                0 => primitive.uv0.as_ref(),
                1 => primitive.uv1.as_ref(),
                _ => None,
            };
            let (Some(uvs), Some(texture)) = (uvs, scene.textures.get(texture)) else {
                return surface.albedo;
            };
            let corners = |t: u32| {
                let c: [u32; 3] = primitive.indices[3 * t as usize..3 * t as usize + 3]
                    .try_into()
                    .expect("three corners");
                let world = c.map(|k| instance.world_position(primitive.positions[k as usize]));
                let uv = c.map(|k| DVec2::from(uvs[k as usize].map(f64::from)));
                (world, uv)
            };
            let points = stratified_points(element.vertices(), 16, Placement::Centroid);
            let mut sum = DVec3::ZERO;
            for w in &points {
                // The source triangle holding the point (of a merged quad's two).
                let mut best: Option<(f64, DVec2)> = None;
                for &t in &source.triangles[..source.count as usize] {
                    let (world, uv) = corners(t);
                    let b = barycentric(w.position, world[0], world[1], world[2]);
                    let outside = (-b.min_element()).max(0.0);
                    if best.is_none_or(|(o, _)| outside < o) {
                        best = Some((outside, uv[0] * b.x + uv[1] * b.y + uv[2] * b.z));
                    }
                }
                let uv = best.expect("one triangle at least").1;
                sum += texture.sample(uv) * w.weight;
            }
            let base = material.base_colour * (1.0 - material.metallic as f64).clamp(0.0, 1.0);
            (base * sum).clamp(DVec3::ZERO, DVec3::splat(settings.max_albedo))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    const SQUARE: [DVec3; 4] = [
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(1.0, 0.0, 0.0),
        DVec3::new(1.0, 1.0, 0.0),
        DVec3::new(0.0, 1.0, 0.0),
    ];

    #[test]
    fn the_field_conserves_element_means_only_where_they_carry_direct_light_unless_told() {
        let texels = BakeSettings::default();
        assert_eq!(texels.field_rule(), NodalRule::Gradient);
        let elements = BakeSettings {
            direct_light: DirectLighting::Elements,
            ..texels
        };
        assert_eq!(elements.field_rule(), NodalRule::Conserving);
        for rule in [NodalRule::Mean, NodalRule::Gradient, NodalRule::Conserving] {
            for base in [texels, elements] {
                let told = BakeSettings {
                    nodal_rule: Some(rule),
                    ..base
                };
                assert_eq!(told.field_rule(), rule);
            }
        }
    }

    #[test]
    fn a_partly_sealed_element_carries_its_open_parts_light_times_the_open_fraction() {
        // x < 0.3 sealed (a block's foot), even light E = 1 elsewhere: the field shows
        // value / (1 − f), which must be E. Four points would find two of them sealed and give
        // 0.5 / 0.7 = 0.71 E.
        let light = DVec3::new(1.0, 2.0, 3.0);
        let at = |p: DVec3| (if p.x < 0.3 { DVec3::ZERO } else { light }, DVec3::ZERO);
        let (emitters, lights) = element_direct_mean(&SQUARE, 4, 0.3, &at, &|p| p.x < 0.3);
        assert!(
            (emitters / 0.7 - light).abs().max_element() < 1e-12,
            "{emitters}"
        );
        assert_eq!(lights, DVec3::ZERO);
        // Wholly sealed: nothing, whatever `at` says.
        let (emitters, _) = element_direct_mean(&SQUARE, 4, 1.0, &|_| (light, light), &|_| true);
        assert_eq!(emitters, DVec3::ZERO);
    }

    #[test]
    fn a_penumbra_is_averaged_finely_and_even_light_from_the_coarse_points() {
        let calls = AtomicUsize::new(0);
        let count = |value: DVec3| {
            calls.fetch_add(1, Ordering::Relaxed);
            (value, DVec3::ZERO)
        };
        // A shadow's outline at x = 0.3 (lit beyond): the mean is 0.7 to within half a column of
        // the 8 × 8 grid (0.3 falls between the columns at 0.1875 and 0.3125; 0.75 here).
        let (mean, _) = element_direct_mean(
            &SQUARE,
            4,
            0.0,
            &|p| count(DVec3::splat(if p.x < 0.3 { 0.0 } else { 1.0 })),
            &|_| unreachable!("nothing is sealed"),
        );
        assert!((mean.x - 0.7).abs() <= 1.0 / 16.0, "{mean}");
        assert_eq!(calls.swap(0, Ordering::Relaxed), 4 + FINE_DIRECT_POINTS);
        // Light that varies by less than a tenth across the element: the four points serve, and
        // a linear ramp's mean is exact on them.
        let (mean, _) = element_direct_mean(
            &SQUARE,
            4,
            0.0,
            &|p| count(DVec3::splat(1.0 + 0.05 * p.x)),
            &|_| unreachable!("nothing is sealed"),
        );
        assert!((mean.x - 1.025).abs() < 1e-12, "{mean}");
        assert_eq!(calls.load(Ordering::Relaxed), 4);
    }
}
