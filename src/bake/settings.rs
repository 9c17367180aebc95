//! Everything that decides a bake ([`BakeSettings`]), and the quality presets a user picks
//! from instead of its knobs ([`Quality`]).
//!
//! A preset sets the solver, subdivision and gather knobs together; every other field keeps its
//! default, and any knob set after the preset wins (the CLI applies `--quality` first, then the
//! advanced flags). [`Quality::Default`] is [`BakeSettings::default`].

use serde::{Deserialize, Serialize};

use crate::core::field::NodalRule;
use crate::core::patches::{Discretization, SubdivisionSettings};
use crate::core::refine::RefinementSettings;
use crate::core::scene::Scene;
use crate::core::solver::SolverSettings;
use crate::io::manifest::BakeMode;

/// Everything that decides a bake.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BakeSettings {
    /// Lightmap texels per world unit; `None` (the default): [`DEFAULT_TEXELS_PER_METRE`] per
    /// metre in the scene's units ([`Scene::unit_scale`], resolved by [`BakeSettings::for_scene`]).
    #[serde(default)]
    pub texels_per_unit: Option<f32>,
    /// Texels of padding around each chart, filled by dilation.
    pub padding: u32,
    /// Largest lightmap side; a bigger atlas is re-packed at a lower density.
    pub max_atlas_size: u32,
    /// Use the meshes' own TEXCOORD_1 where every primitive of an instance has one in [0, 1] and
    /// no two of its triangles cover one texel centre; other instances are unwrapped, each a
    /// report warning.
    pub keep_uv1: bool,
    pub mode: BakeMode,
    pub subdivision: SubdivisionSettings,
    /// Uniform elements, or adaptive refinement from `subdivision`'s elements ([`crate::core::refine`]).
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
    /// ([`crate::bake::gather`]: one bounce from the solved scene, exact direct light at every hit)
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
    /// many rays ([`crate::bake::gather`]: Lambert's exact direct light at every hit, shadowed by one
    /// ray drawn for all the emitters, the element field only for light reflected more than
    /// once) instead of reading the element field; 0 reads the field. Slower (each ray costs a
    /// shadow ray to the emitters and one per punctual light at its hit), and the lightmap then
    /// hardly depends on the element mesh: what nodal interpolation blurs (contacts, the
    /// reflected light of a penumbra) is resolved per texel. Needs direct light per texel
    /// ([`DirectLighting::Texels`]). The default, [`DEFAULT_GATHER_RAYS`] at the texels beside
    /// contacts ([`GatherScope::Contacts`]), is held to `final_gather_budget`.
    #[serde(default = "default_gather_rays")]
    pub final_gather_rays: usize,
    /// Which texels the final gather gathers (the rest read the field).
    #[serde(default = "default_gather_scope")]
    pub final_gather_scope: GatherScope,
    /// The most ray casts the final gather may make, counted as the texels of its scope × rays
    /// per texel × (1 + the shadow rays each hit casts: one for the emitting surfaces, one per
    /// punctual light); for the cache every open texel counts (an upper bound: it gathers at
    /// fewer). Where that is exceeded the gather casts
    /// fewer rays per texel, and below [`MIN_BUDGET_GATHER_RAYS`] none, each a report warning.
    /// `None`: no limit (an explicit `--final-gather` sets it; so do the `high` and `ultra`
    /// presets, chosen for accuracy). The default,
    /// [`DEFAULT_GATHER_BUDGET`], lets a room-sized scene gather and keeps a level's bake to
    /// its solve: a gather over 16 M texels would take hours on two cores. With
    /// [`DirectLighting::Elements`] a budgeted gather is left out (with a warning) instead of
    /// refused.
    #[serde(default = "default_gather_budget")]
    pub final_gather_budget: Option<u64>,
    /// The final solve's weak-shot floor rises with its finest elements
    /// ([`BakeSettings::solver_for`]: meshes finer than the default's two elements per patch
    /// edge shoot weak shots at more cells, so their form-factor noise does not outgrow what
    /// they resolve; refinement's intermediate passes keep the configured floor); off, every
    /// solve keeps `solver.weak_shot_resolution`, faster and noisier on fine meshes.
    #[serde(default = "crate::core::solver::yes")]
    pub weak_shots_follow_elements: bool,
    /// Where the patch size is left to the scene, a uniform mesh with fewer elements than this
    /// gets finer patches until it has them ([`super::budget`]: a small scene's few elements
    /// would read its light too coarsely); 0 keeps the unit's patch size. Default
    /// [`super::budget::DEFAULT_MIN_ELEMENTS`]; the draft preset, for previews, keeps 0.
    #[serde(default = "default_min_elements")]
    pub min_elements: u64,
    /// The most memory the bake may need, bytes, checked against an estimate from its counts
    /// before the big allocations ([`super::memory`]); `None` (the default): three quarters of
    /// the machine's memory.
    #[serde(default)]
    pub memory_limit: Option<u64>,
    /// Whether the lights are baked together or each into its own layer
    /// ([`super::layers`]), for a game to weigh at runtime.
    #[serde(default, skip_serializing_if = "LightLayers::is_single")]
    pub layers: LightLayers,
}

impl LightLayers {
    /// All lights in one lightmap (settings written without the field read back so).
    pub fn is_single(&self) -> bool {
        *self == LightLayers::Single
    }
}

/// Which lights a bake keeps apart ([`super::layers`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[cfg_attr(feature = "bevy", derive(bevy::reflect::Reflect))]
#[serde(rename_all = "snake_case")]
pub enum LightLayers {
    /// All lights in one lightmap.
    #[default]
    Single,
    /// Each punctual light, and each mesh instance with emissive surfaces, in its own layer;
    /// the lightmaps are their sum.
    PerLight,
}

/// Which texels a final gather ([`BakeSettings::final_gather_rays`]) gathers.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[cfg_attr(feature = "bevy", derive(bevy::reflect::Reflect))]
#[serde(rename_all = "snake_case")]
pub enum GatherScope {
    /// Every open texel.
    #[default]
    Everywhere,
    /// The open texels within their element's size of a contact ([`crate::core::contact`]: a wall at
    /// a corner, a block's side at its foot), where the field's interpolation is least right,
    /// and every texel of a surface smaller than one element (a small prop, a fine mesh's facets,
    /// which a dome cell can miss whole); the others read the field.
    Contacts,
    /// Every open texel, through an irradiance cache ([`crate::bake::irradiance_cache`]): one texel in
    /// 16 gathers, the others interpolate those gathers where they are valid (away from other
    /// surfaces, where neighbouring gathers agree) and gather for themselves where none is
    /// (beside a contact, where light changes).
    Cache,
}

/// The default final gather's rays per texel, at the texels beside contacts: on the bundled
/// Cornell box (where it was chosen: `bake_accuracy -- gathers`, docs/accuracy.md) 256 cut the
/// texel RMS error from 1.70% to 0.97% for 0.27 s more; through the irradiance cache the RMS
/// needs 512 rays to fall as far (0.91%).
pub const DEFAULT_GATHER_RAYS: usize = 256;

/// The default final gather's budget of ray casts ([`BakeSettings::final_gather_budget`]): about
/// half a minute of gathering on two cores at most (the bundled Cornell box casts some 3.9 M a
/// second: 2,051 texels × 256 rays × 2 casts in the 0.27 s the gather adds to its bake,
/// docs/accuracy.md's table of gathers; the furnished room, whose hits also test a point light,
/// some 2 M: 234,109 texels × 256 × 3 in 92 s with `--final-gather 256`).
pub const DEFAULT_GATHER_BUDGET: u64 = 64 << 20;

/// Fewer rays per texel than this leave a noise (falling as 1/√rays) of the order of the field's
/// error they would replace: a budget that leaves fewer turns the gather off.
pub const MIN_BUDGET_GATHER_RAYS: usize = 128;

fn default_min_elements() -> u64 {
    super::budget::DEFAULT_MIN_ELEMENTS
}

fn default_gather_budget() -> Option<u64> {
    Some(DEFAULT_GATHER_BUDGET)
}

fn default_gather_rays() -> usize {
    DEFAULT_GATHER_RAYS
}

fn default_gather_scope() -> GatherScope {
    GatherScope::Contacts
}

/// The lightmaps' texel density of the defaults, per metre ([`BakeSettings::for_scene`]).
pub const DEFAULT_TEXELS_PER_METRE: f32 = 64.0;

impl BakeSettings {
    /// These settings with the sizes left to the scene made concrete: `texels_per_unit` and
    /// the patch size, where not given, become the defaults' metre values in `scene`'s units
    /// ([`Scene::unit_scale`]: a power of a thousand read off its typical surface). Given sizes stay as
    /// they are.
    pub fn for_scene(&self, scene: &Scene) -> BakeSettings {
        self.for_unit(scene.unit_scale())
    }

    /// [`BakeSettings::for_scene`] for a scene whose metre is `unit_scale` units.
    pub fn for_unit(&self, unit_scale: f64) -> BakeSettings {
        let mut settings = *self;
        settings.texels_per_unit = Some(
            self.texels_per_unit
                .unwrap_or((DEFAULT_TEXELS_PER_METRE as f64 / unit_scale) as f32),
        );
        settings.subdivision.patch_size = Some(self.subdivision.patch_size_in(unit_scale));
        settings
    }

    /// The texel density: `texels_per_unit`, or the metre default where not resolved yet.
    pub fn texel_density(&self) -> f32 {
        self.texels_per_unit.unwrap_or(DEFAULT_TEXELS_PER_METRE)
    }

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
    /// finer than the default (both measured in docs/studies/adaptive.md).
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
            texels_per_unit: None,
            padding: 2,
            max_atlas_size: 4096,
            keep_uv1: false,
            mode: BakeMode::Full,
            subdivision: SubdivisionSettings::default(),
            refinement: RefinementSettings::default(),
            // Direct light is exact (see `bake`); reflected light is smooth, and one shooting
            // point with a 16-point near-field correction is the fast setting for it (Cornell
            // box at its 2,060 elements: 1.05% texel RMS in 1.07 s of solve; four points with
            // 64: 0.44% in 3.62 s, docs/lightmaps.md).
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
            final_gather_rays: default_gather_rays(),
            final_gather_scope: default_gather_scope(),
            final_gather_budget: default_gather_budget(),
            weak_shots_follow_elements: true,
            min_elements: default_min_elements(),
            memory_limit: None,
            layers: LightLayers::Single,
        }
    }
}

/// Bake quality: the solver, subdivision and gather knobs set together, the way Godot's and
/// Unity's bakers expose it. Each preset's speed and error on the bundled Cornell box are
/// measured by `radiosity presets` (docs/accuracy.md).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[cfg_attr(feature = "bevy", derive(bevy::reflect::Reflect))]
#[serde(rename_all = "snake_case")]
pub enum Quality {
    /// Previews and iteration: one element per patch, a looser convergence, fewer shadow rays,
    /// and the unit's patches in small scenes too (no floor of elements).
    Draft,
    /// The default bake: surfaces cut along their contacts, two elements per patch edge, exact
    /// direct light per texel, one shooting point per patch with a 16-point near-field
    /// correction, and a 256-ray final gather at the texels beside contacts (within its ray
    /// budget).
    #[default]
    Default,
    /// The accurate solver (four shooting points, 64 near-field points, every shot at full
    /// dome resolution) on four elements per patch edge, with a 256-ray final gather at the
    /// texels beside contacts.
    High,
    /// For references and shipping stills: eight elements per patch edge, the accurate solver
    /// with exact form factors for small receivers, and a 1,024-ray final gather everywhere.
    Ultra,
}

impl Quality {
    /// The settings of this preset.
    pub fn settings(self) -> BakeSettings {
        let base = BakeSettings::default();
        let accurate = SolverSettings {
            shooting_points: 4,
            near_field_points: 64,
            weak_shot_resolution: 1.0,
            ..base.solver
        };
        match self {
            Quality::Draft => BakeSettings {
                subdivision: SubdivisionSettings {
                    elements_per_patch_edge: 1,
                    ..base.subdivision
                },
                solver: SolverSettings {
                    convergence: 1e-2,
                    ..base.solver
                },
                visibility_points: 4,
                final_gather_rays: 0,
                // A preview keeps the unit's patches: the floor's would multiply its shots.
                min_elements: 0,
                ..base
            },
            Quality::Default => base,
            Quality::High => BakeSettings {
                subdivision: SubdivisionSettings {
                    elements_per_patch_edge: 4,
                    ..base.subdivision
                },
                solver: accurate,
                final_gather_rays: 256,
                final_gather_scope: GatherScope::Contacts,
                // Chosen for accuracy: its gather is not budgeted.
                final_gather_budget: None,
                ..base
            },
            Quality::Ultra => {
                let mut solver = SolverSettings {
                    reciprocal_near_field: true,
                    ..accurate
                };
                solver.dome.small_receiver_cells = 4.0;
                BakeSettings {
                    subdivision: SubdivisionSettings {
                        elements_per_patch_edge: 8,
                        ..base.subdivision
                    },
                    solver,
                    visibility_points: 64,
                    final_gather_rays: 1024,
                    final_gather_scope: GatherScope::Everywhere,
                    final_gather_budget: None,
                    ..base
                }
            }
        }
    }

    /// Lower-case name, as `--quality` takes it.
    pub fn name(self) -> &'static str {
        match self {
            Quality::Draft => "draft",
            Quality::Default => "default",
            Quality::High => "high",
            Quality::Ultra => "ultra",
        }
    }

    /// Every preset, fastest first.
    pub const ALL: [Quality; 4] = [
        Quality::Draft,
        Quality::Default,
        Quality::High,
        Quality::Ultra,
    ];
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn presets_order_their_knobs_and_the_default_preset_is_the_default() {
        assert_eq!(Quality::Default.settings(), BakeSettings::default());
        let per_edge = Quality::ALL.map(|q| q.settings().subdivision.elements_per_patch_edge);
        assert_eq!(per_edge, [1, 2, 4, 8]);
        let rays = Quality::ALL.map(|q| q.settings().final_gather_rays);
        assert_eq!(rays, [0, DEFAULT_GATHER_RAYS, 256, 1024]);
        // Every preset is a valid bake: the final gather needs per-texel direct light.
        for q in Quality::ALL {
            assert_eq!(
                q.settings().direct_light,
                DirectLighting::Texels,
                "{}",
                q.name()
            );
        }
    }
}
