//! What a bake tells while it runs ([`Phase`], [`BakeProgress`]) and when it ends
//! ([`BakeReport`], or a [`BakeError`]): counts, the solve's books and seconds per phase, written
//! beside the lightmaps as `report.json`.

use serde::{Deserialize, Serialize};

use super::InstanceLightmap;
use crate::core::refine::{Skipped, SubdivisionMode};
use crate::core::scene::SceneError;
use crate::core::solver::{EnergyBalance, Progress, StopReason};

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
    /// Irradiance volumes' voxels gathered ([`crate::bake::irradiance_volume`]).
    Volumes,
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
            Phase::Volumes => "volumes",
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

/// Counts and times of a bake.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BakeReport {
    pub meshes: usize,
    pub triangles: usize,
    pub degenerate_triangles: usize,
    pub surfaces: usize,
    /// Surfaces cut along their contacts before patches were cut ([`crate::core::cuts`]).
    #[serde(default)]
    pub cut_surfaces: usize,
    /// Surfaces lying wholly on a coincident face of the same facing (a decal, a duplicate), lit
    /// as that face rather than modelled on their own ([`crate::core::coincident`]); not counted
    /// in `surfaces`.
    #[serde(default)]
    pub coincident_surfaces: usize,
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
    /// Whether the solve resumed from a kept state (an energy-delta re-bake, [`crate::bake::state`]),
    /// and where a state was given but could not be used, why.
    #[serde(default)]
    pub resumed_from_state: bool,
    /// Whether this re-bake reweighed a layered bake's layers instead of solving
    /// ([`crate::bake::reweigh`]).
    #[serde(default)]
    pub reweighed_layers: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub full_bake_reason: Option<String>,
    /// Voxels of the irradiance volumes baked, and of them those found inside a solid (filled
    /// from their neighbours).
    #[serde(default)]
    pub volume_voxels: usize,
    #[serde(default)]
    pub volume_voxels_inside_solids: usize,
    pub lights: usize,
    pub shots: usize,
    /// Shots per resolution level: level k at 2^(−k/2) of the configured frequency per side
    /// (resolution by power, see [`crate::core::solver`]).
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
    /// What a metre of the defaults is in the scene's units (a power of a thousand,
    /// [`crate::core::scene::Scene::unit_scale`]), and the texel density and patch size the bake
    /// used: given, or the defaults' metre values in those units.
    #[serde(default)]
    pub unit_scale: f64,
    #[serde(default)]
    pub texels_per_unit: f32,
    #[serde(default)]
    pub patch_size: f64,
    /// The peak memory estimated from the counts before the big allocations, bytes
    /// ([`super::memory`]), and the limit it was checked against.
    #[serde(default)]
    pub memory_estimate_bytes: u64,
    #[serde(default)]
    pub memory_limit_bytes: u64,
    /// What the bake changed on its own to stay within its limits (a density lowered to fit
    /// `max_atlas_size`, say).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
    /// What the bake chose from the scene where the user left it open, and why (a small
    /// scene's finer patches, say): not a problem, but a size the user may want to set.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
    /// Seconds per phase.
    pub seconds: PhaseSeconds,
}

impl BakeReport {
    /// A report of a bake of `scene` before any phase: its meshes, triangles and lights.
    pub fn of_scene(scene: &crate::io::gltf_import::ImportedScene) -> Self {
        Self {
            meshes: scene.instances.len(),
            triangles: scene.triangle_count(),
            lights: scene.lights.len(),
            ..Default::default()
        }
    }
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
    /// The irradiance volumes; 0 without any.
    #[serde(default)]
    pub volumes: f64,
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
    #[error(
        "the bake would need about {estimate} ({elements} elements, {texels} texels), over its \
         memory limit of {limit}: fewer elements with a larger --patch-size or a smaller \
         --elements-per-patch (or --max-elements when adaptive), fewer texels with a smaller \
         --texels-per-unit or --max-atlas-size, or a larger --memory-limit; nothing was written"
    )]
    Memory {
        elements: u64,
        texels: u64,
        estimate: String,
        limit: String,
    },
}
