//! The command line: every command's arguments, and how the bake's flags go over a preset.
//!
//! `bake` takes `--quality` first: it sets the solver, subdivision and gather knobs together
//! ([`Quality`]); each advanced flag given then wins over its preset's value. The advanced flags
//! are grouped under their own headings in `--help`, after the few that matter to most bakes.

use std::path::PathBuf;

use bevy_radiosity::bake::{
    BakeMode, BakeSettings, DirectLighting, GatherScope, LightLayers, Quality,
};
use bevy_radiosity::core::dome::DeltaRule;
use bevy_radiosity::core::field::NodalRule;
use bevy_radiosity::core::formfactor::{DomeRotation, DomeVisibility, Method};
use bevy_radiosity::core::pair::PairMethod;
use bevy_radiosity::core::patches::SubdivisionSettings;
use bevy_radiosity::core::refine::SubdivisionMode;
use bevy_radiosity::core::solver::SolverSettings;
use clap::{Args, Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "radiosity",
    version,
    about = "Radiosity by progressive refinement with geodesic-dome form factors"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
    /// Area-averaged form factor F(from → to) between two polygons, with occluders.
    FormFactor {
        /// JSON: `{"from": [[x,y,z],…], "to": [[x,y,z],…], "occluders": [[[x,y,z],…],…]}`
        pair: PathBuf,
        #[arg(long, value_enum, default_value_t = PairMethod::Dome)]
        method: PairMethod,
        /// Icosahedron subdivision frequency (about 10·N² cells above the horizon).
        #[arg(long, default_value_t = 32)]
        dome_frequency: u32,
        /// Hemicube top-face resolution N (side faces N × N/2).
        #[arg(long, default_value_t = 128)]
        hemicube_resolution: u32,
        /// Stratified shooting points over `from` [default: 64 dome/hemicube, 256 raycast,
        /// 4096 quadrature points analytic].
        #[arg(long)]
        samples: Option<usize>,
        /// Rays per shooting point (raycast).
        #[arg(long, default_value_t = 4096)]
        rays: u32,
        /// Delta form factors of dome cells / hemicube pixels.
        #[arg(long, value_enum, default_value_t = DeltaRule::Exact)]
        delta_rule: DeltaRule,
        /// Seed of the per-point dome rotations and ray directions.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Dome: a receiver expected to cover fewer cells than this gets Lambert's exact value
        /// times a shadow ray instead of the cells it catches; 0: the cells alone [default: 4].
        #[arg(long, value_parser = non_negative)]
        small_receiver_cells: Option<f64>,
    },
    /// Solve a scene (JSON: {"surfaces": [{"name", "vertices", "albedo", "emission"}, ...]}).
    Solve {
        scene: PathBuf,
        #[command(flatten)]
        solver: SolverArgs,
        /// Also write the report to this file.
        #[arg(long)]
        report: Option<PathBuf>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Bake lightmaps for a glTF scene (.gltf or .glb) into DIR: the mesh instances' lightmaps
    /// packed into atlas pages, each page an RGB9E5 KTX2 (for the game) and a PNG preview (and
    /// with --exr a half-float EXR); manifest.json, and the unwrapped scene lightmapped.glb.
    Bake(Box<BakeArgs>),
    /// Re-bake DIR (a folder `radiosity bake` wrote) for an edited scene, starting from the
    /// solve it kept (DIR/bake_state.bin): where only lights, emission or albedos changed,
    /// only the change of light is shot (an energy-delta re-bake); otherwise a full bake, with
    /// the reason in the report. The settings are the first bake's.
    Rebake {
        /// The folder of the earlier bake.
        dir: PathBuf,
        /// The edited glTF scene.
        #[arg(long)]
        scene: PathBuf,
        /// Where the new bake goes [default: DIR, replaced file by file, atomically].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also write the report to this file.
        #[arg(long)]
        report: Option<PathBuf>,
        /// Also write each lightmap as a half-float EXR.
        #[arg(long)]
        exr: bool,
        /// Lightmaps packed into shared atlas pages, or one file per mesh instance [default: as
        /// DIR's bake wrote them].
        #[arg(long, value_enum)]
        lightmap_pages: Option<bevy_radiosity::io::output::LightmapPages>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Speed against error of every method in one run; writes a Markdown report (and JSON).
    #[cfg(feature = "scenes")]
    Bench {
        /// Where the report goes.
        #[arg(long, default_value = "docs/speed-vs-error.md")]
        out: PathBuf,
        /// Fewer settings and shorter timings (for a smoke test).
        #[arg(long)]
        quick: bool,
    },
    /// The default bake's time and peak memory against triangles on generated levels; writes
    /// a Markdown table (and a plot) with the fitted exponents.
    #[cfg(feature = "scenes")]
    BenchLevels {
        /// Where the report goes (its plot beside it, .png).
        #[arg(long, default_value = "docs/scaling.md")]
        out: PathBuf,
        /// Levels of at least these many triangles.
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "10000,30000,100000,300000"
        )]
        triangles: Vec<usize>,
        /// Where the levels and their bakes are written.
        #[arg(long, default_value = "target/bench-levels")]
        work: PathBuf,
        /// Each bake is stopped after this many seconds.
        #[arg(long, default_value_t = 1800)]
        limit_seconds: u64,
        /// Flags added to each `radiosity bake` (after `--`).
        #[arg(last = true)]
        bake_args: Vec<String>,
    },
    /// Statistics of a geodesic dome: cells, clipped cells, raw delta sum, area ratio.
    Dome {
        #[arg(long, default_value_t = 32)]
        frequency: u32,
    },
}

/// `radiosity bake`'s arguments.
#[derive(Args)]
pub struct BakeArgs {
    pub scene: PathBuf,
    #[arg(long)]
    pub out: PathBuf,
    /// The bake's quality: draft (previews), default, high (accurate solver, finer elements, a
    /// final gather at contacts) or ultra (references). Advanced flags given win over it.
    #[arg(long, value_enum, default_value_t = Quality::Default)]
    pub quality: Quality,
    /// full: direct + indirect; indirect: without punctual lights' direct light.
    #[arg(long, value_enum, default_value_t = BakeMode::Full)]
    pub mode: BakeMode,
    /// single: all lights in one lightmap; per-light: also each light (a punctual light, or
    /// a node with emissive surfaces) in its own layer under `layers/`, named in the manifest,
    /// for the game to dim, recolour or switch off at runtime with its bounce light.
    #[arg(long, value_enum, default_value_t = LightLayers::Single)]
    pub layers: LightLayers,
    /// Also write the report to this file.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Probe points: `[{"p": [x,y,z], "n": [x,y,z]}, ...]` in the glTF's coordinates.
    #[arg(long, requires = "probes_out")]
    pub probes: Option<PathBuf>,
    /// Where the probes' irradiance goes.
    #[arg(long, requires = "probes")]
    pub probes_out: Option<PathBuf>,
    /// The most memory the bake may need, e.g. 512MiB or 4GiB: it stops with an error before
    /// allocating more, and writes nothing [default: three quarters of the machine's memory].
    #[arg(long, value_parser = bevy_radiosity::bake::memory::parse_size)]
    pub memory_limit: Option<u64>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Also write each lightmap as a half-float EXR (for Blender and inspection); the game
    /// loads the KTX2.
    #[arg(long)]
    pub exr: bool,
    /// shared: the instances' lightmaps packed into atlas pages (sides up to --max-atlas-size),
    /// each instance through its uv_rect, so a level ships a few textures; per-instance: one
    /// file per mesh instance.
    #[arg(long, value_enum, default_value = "shared")]
    pub lightmap_pages: bevy_radiosity::io::output::LightmapPages,
    /// Also bake an irradiance volume (Bevy's `IrradianceVolume`, for objects that move) over
    /// the axis-aligned box MIN_X,MIN_Y,MIN_Z,MAX_X,MAX_Y,MAX_Z in the glTF's world
    /// coordinates; repeat for more boxes. Written under `volumes/` and named in the manifest.
    #[arg(long, value_parser = parse_box, value_name = "MIN_X,MIN_Y,MIN_Z,MAX_X,MAX_Y,MAX_Z")]
    pub irradiance_volume: Vec<[f64; 6]>,
    /// Voxels along x, y and z of every irradiance volume [default: about one an element size,
    /// at least 2 a side and at most 4,096 voxels].
    #[arg(long, value_parser = parse_resolution, value_name = "X,Y,Z")]
    pub irradiance_volume_resolution: Option<[u32; 3]>,
    /// Rays each voxel face gathers [default: 1024].
    #[arg(long)]
    pub irradiance_volume_rays: Option<usize>,
    #[command(flatten)]
    pub lightmap: LightmapArgs,
    #[command(flatten)]
    pub solver: SolverArgs,
    #[command(flatten)]
    pub bake: BakeKnobs,
}

/// The lightmaps' own knobs.
#[derive(Args, Clone, Debug)]
#[command(next_help_heading = "Advanced: lightmaps")]
pub struct LightmapArgs {
    /// Lightmap texels per world unit [default: 64 per metre, in the scene's units read off its
    /// typical surface].
    #[arg(long)]
    pub texels_per_unit: Option<f32>,
    /// Texels of padding around each chart [default: 2].
    #[arg(long)]
    pub padding: Option<u32>,
    /// Largest lightmap side, texels [default: 4096].
    #[arg(long)]
    pub max_atlas_size: Option<u32>,
    /// Keep the meshes' own TEXCOORD_1 instead of unwrapping, where it lies in [0, 1] and its
    /// charts do not overlap (otherwise the mesh is unwrapped, with a report warning).
    #[arg(long)]
    pub keep_uv1: bool,
}

/// The bake's subdivision, refinement and gather knobs.
#[derive(Args, Clone, Debug)]
#[command(next_help_heading = "Advanced: refinement and gather")]
pub struct BakeKnobs {
    /// uniform: every patch cut into the same elements; adaptive: start from those elements
    /// and refine where light changes (gradient, shadows of reflected light, contacts).
    #[arg(long, value_enum)]
    pub subdivision: Option<SubdivisionMode>,
    /// Adaptive: the element budget.
    #[arg(long)]
    pub max_elements: Option<usize>,
    /// A uniform mesh with fewer elements than this gets finer patches (down to a quarter of
    /// the unit's) until it has them, where --patch-size is not given; 0 keeps the unit's
    /// patches [default: 2000; draft: 0].
    #[arg(long)]
    pub min_elements: Option<u64>,
    /// Adaptive: solve-and-refine passes.
    #[arg(long)]
    pub refine_passes: Option<u32>,
    /// Adaptive: refine where the light departs from a linear model by more than this × its
    /// mean.
    #[arg(long)]
    pub refine_threshold: Option<f64>,
    /// Adaptive: how many times a patch that is one element splits with it (finer shooters
    /// where the receivers refine); 0 refines receivers only.
    #[arg(long)]
    pub patch_splits: Option<u32>,
    /// Keep --weak-shot-resolution whatever the elements (by default meshes finer than two
    /// elements per patch edge raise it by (n/2)², and a small scene's patches made k times
    /// finer by --min-elements by k, so that weak shots' noise does not outgrow what the finer
    /// elements resolve): faster, noisier on fine meshes.
    #[arg(long)]
    pub fixed_weak_shots: bool,
    /// Probes gather their reflected light with this many hemisphere rays (exact direct
    /// light at each hit) instead of reading the lightmap's field: slower, for references.
    #[arg(long, requires = "probes")]
    pub probe_gather_rays: Option<usize>,
    /// texels: direct light exact per texel (shadows as sharp as the lightmap); elements:
    /// the elements carry it like reflected light (classical radiosity, no shadow rays per
    /// texel; pair with --subdivision adaptive).
    #[arg(long, value_enum)]
    pub direct_light: Option<DirectLighting>,
    /// How the field's nodes take their elements' values: gradient (each element carried
    /// along its fitted gradient), conserving (gradient, then relaxed until every element
    /// keeps its mean), or mean. Default: conserving with --direct-light elements, gradient
    /// otherwise (docs/lightmaps.md).
    #[arg(long, value_enum)]
    pub nodal_rule: Option<NodalRule>,
    /// Final gather: each texel gathers its reflected light with this many hemisphere rays
    /// (exact direct light at each hit) instead of reading the element field; 0: off.
    /// Slower, and more accurate on any element mesh (docs/lightmaps.md). Needs
    /// --direct-light texels. [default: 256 at the texels beside contacts and on surfaces
    /// smaller than an element, held to a budget of 64 Mi ray casts (the scope's texels × rays
    /// × 1 + each hit's shadow rays: fewer rays a texel, or none below 128, with a report
    /// warning); given, no budget]
    #[arg(long)]
    pub final_gather: Option<usize>,
    /// Which texels the final gather gathers: every open one; those within their element's
    /// size of a contact (a corner, an object's foot) and those of surfaces smaller than an
    /// element (the others read the field); or every
    /// open one through an irradiance cache (one texel in 16 gathers, the others
    /// interpolate those gathers where valid and gather for themselves beside contacts)
    /// [default: contacts].
    #[arg(long, value_enum)]
    pub final_gather_scope: Option<GatherScope>,
}

/// Discretization and solver settings shared by the commands that solve scenes; each one not
/// given keeps the base's (the solver's defaults for `solve`, the preset's for `bake`).
#[derive(Args, Clone, Debug)]
#[command(next_help_heading = "Advanced: solver")]
pub struct SolverArgs {
    /// Form factors: dome (the paper's), hemicube (the baseline) or raycast [default: dome].
    #[arg(long, value_enum)]
    pub method: Option<Method>,
    /// Icosahedron subdivision frequency of the dome [default: 32].
    #[arg(long)]
    pub dome_frequency: Option<u32>,
    /// Rotation of the dome per shooting point [default: full].
    #[arg(long, value_enum)]
    pub dome_rotation: Option<DomeRotation>,
    /// How the dome finds what each cell sees: project every element (the paper's 2D tree),
    /// trace one ray per cell, or auto (trace above one element per cell) [default: auto].
    #[arg(long, value_enum)]
    pub dome_visibility: Option<DomeVisibility>,
    /// Elements expected to cover fewer than this many of a shot's dome cells get Lambert's
    /// exact form factor times a shadow ray instead of the cells they catch (0: off)
    /// [default: 0].
    #[arg(long, value_parser = non_negative)]
    pub small_receiver_cells: Option<f64>,
    /// Near elements smaller than a near-field stratum (at contacts) get the strata's error
    /// removed from the near-field correction by reciprocity, from points on the element.
    #[arg(long)]
    pub reciprocal_near_field: bool,
    /// Hemicube top-face resolution [default: 128].
    #[arg(long)]
    pub hemicube_resolution: Option<u32>,
    /// Rays per shooting point (raycast) [default: 1024 for `solve`, the library's 4096 for
    /// `bake`].
    #[arg(long)]
    pub rays: Option<u32>,
    /// Target patch edge length, scene units [default: 0.25 m, in the scene's units read off its
    /// typical surface; smaller in a scene that would get fewer than --min-elements elements,
    /// larger in one that would get more than 250,000].
    #[arg(long)]
    pub patch_size: Option<f64>,
    /// Element edges per patch edge [default: 2].
    #[arg(long)]
    pub elements_per_patch: Option<usize>,
    /// Facets smaller than a patch, and pieces of surfaces thinner than an element, whose
    /// normals lie within this many degrees are shot as one patch (0: each on its own)
    /// [default: 25].
    #[arg(long)]
    pub cluster_angle: Option<f64>,
    /// Do not cut surfaces along their contacts (walls standing on them, panels against them)
    /// before cutting patches and elements; elements may then straddle a wall's foot.
    #[arg(long)]
    pub no_contact_cuts: bool,
    /// Stratified shooting points per patch and shot [default: 4 for solve; 1 for bake, which
    /// computes direct light exactly and shoots only reflected light].
    #[arg(long)]
    pub shooting_points: Option<usize>,
    /// Lambert points of the near-field correction, 0: off [default: 64 for solve, 16 for bake].
    #[arg(long)]
    pub near_field_points: Option<usize>,
    /// Smallest fraction of the resolution a weak shot uses (cells ∝ the shot's power, at least
    /// this squared; 1: every shot at full resolution) [default: 1 for solve, 0.125 for bake;
    /// a bake's elements finer than two per patch edge raise it, see --fixed-weak-shots].
    #[arg(long)]
    pub weak_shot_resolution: Option<f64>,
    /// Stop when unshot power ≤ this × emitted power [default: 0.001].
    #[arg(long)]
    pub converge: Option<f64>,
    /// Most shots [default: 1000000].
    #[arg(long)]
    pub max_shots: Option<usize>,
    /// Shots whose form factors are computed together, in parallel (1: one at a time; 0: by the
    /// patch count) [default: 0, one shot per 256 patches, 1 to 16]. The result depends on it,
    /// not on the thread count.
    #[arg(long)]
    pub batch_shots: Option<usize>,
    /// Worker threads (default: all cores). The result does not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
}

impl SolverArgs {
    /// These arguments over `base`.
    pub fn subdivision_over(&self, base: SubdivisionSettings) -> SubdivisionSettings {
        SubdivisionSettings {
            patch_size: self.patch_size.or(base.patch_size),
            elements_per_patch_edge: self
                .elements_per_patch
                .unwrap_or(base.elements_per_patch_edge),
            cluster_angle_degrees: self.cluster_angle.unwrap_or(base.cluster_angle_degrees),
            cut_at_contacts: base.cut_at_contacts && !self.no_contact_cuts,
        }
    }

    /// These arguments over `base`.
    pub fn settings_over(&self, base: SolverSettings) -> SolverSettings {
        let mut settings = SolverSettings {
            method: self.method.unwrap_or(base.method),
            shooting_points: self.shooting_points.unwrap_or(base.shooting_points),
            near_field_points: self.near_field_points.unwrap_or(base.near_field_points),
            weak_shot_resolution: self
                .weak_shot_resolution
                .unwrap_or(base.weak_shot_resolution),
            convergence: self.converge.unwrap_or(base.convergence),
            max_shots: self.max_shots.unwrap_or(base.max_shots),
            batch_shots: self.batch_shots.unwrap_or(base.batch_shots),
            reciprocal_near_field: self.reciprocal_near_field || base.reciprocal_near_field,
            ..base
        };
        let dome = &mut settings.dome;
        dome.frequency = self.dome_frequency.unwrap_or(dome.frequency);
        dome.small_receiver_cells = self
            .small_receiver_cells
            .unwrap_or(dome.small_receiver_cells);
        dome.rotation = self.dome_rotation.unwrap_or(dome.rotation);
        dome.visibility = self.dome_visibility.unwrap_or(dome.visibility);
        let hemicube = &mut settings.hemicube;
        hemicube.resolution = self.hemicube_resolution.unwrap_or(hemicube.resolution);
        settings.raycast.rays = self.rays.unwrap_or(base.raycast.rays);
        settings
    }
}

impl BakeArgs {
    /// The preset, with every advanced flag given over it.
    pub fn settings(&self) -> BakeSettings {
        let base = self.quality.settings();
        let (l, k) = (&self.lightmap, &self.bake);
        let r = base.refinement;
        BakeSettings {
            texels_per_unit: l.texels_per_unit.or(base.texels_per_unit),
            padding: l.padding.unwrap_or(base.padding),
            max_atlas_size: l.max_atlas_size.unwrap_or(base.max_atlas_size),
            keep_uv1: l.keep_uv1 || base.keep_uv1,
            mode: self.mode,
            subdivision: self.solver.subdivision_over(base.subdivision),
            refinement: bevy_radiosity::core::refine::RefinementSettings {
                mode: k.subdivision.unwrap_or(r.mode),
                max_elements: k.max_elements.unwrap_or(r.max_elements),
                passes: k.refine_passes.unwrap_or(r.passes),
                gradient_threshold: k.refine_threshold.unwrap_or(r.gradient_threshold),
                patch_splits: k.patch_splits.unwrap_or(r.patch_splits),
                ..r
            },
            solver: self.solver.settings_over(base.solver),
            probe_gather_rays: k.probe_gather_rays.unwrap_or(base.probe_gather_rays),
            direct_light: k.direct_light.unwrap_or(base.direct_light),
            nodal_rule: k.nodal_rule.or(base.nodal_rule),
            final_gather_rays: k.final_gather.unwrap_or(base.final_gather_rays),
            final_gather_scope: k.final_gather_scope.unwrap_or(base.final_gather_scope),
            // An explicit gather is the user's: no budget holds it.
            final_gather_budget: if k.final_gather.is_some() {
                None
            } else {
                base.final_gather_budget
            },
            weak_shots_follow_elements: !k.fixed_weak_shots && base.weak_shots_follow_elements,
            min_elements: k.min_elements.unwrap_or(base.min_elements),
            memory_limit: self.memory_limit.or(base.memory_limit),
            layers: self.layers,
            ..base
        }
    }
}

/// A finite number ≥ 0, for clap.
fn non_negative(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(value) if value.is_finite() && value >= 0.0 => Ok(value),
        _ => Err(format!("{text:?} is not a finite number ≥ 0")),
    }
}

/// `--threads N`: rayon's global pool gets N workers (the results do not depend on it).
pub fn use_threads(threads: Option<usize>) -> Result<(), String> {
    match threads {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .map_err(|e| e.to_string()),
        None => Ok(()),
    }
}

/// Six comma-separated finite numbers, a box's min corner then its max corner, min below max.
fn parse_box(text: &str) -> Result<[f64; 6], String> {
    let values: Vec<f64> = text
        .split(',')
        .map(|v| v.trim().parse::<f64>().map_err(|e| format!("{v:?}: {e}")))
        .collect::<Result<_, _>>()?;
    let values: [f64; 6] = values.try_into().map_err(|v: Vec<f64>| {
        format!("six numbers, min x,y,z then max x,y,z (got {})", v.len())
    })?;
    if values.iter().any(|v| !v.is_finite()) || (0..3).any(|k| values[k] >= values[k + 3]) {
        return Err("finite numbers, each min below its max".into());
    }
    Ok(values)
}

/// Three comma-separated voxel counts, 1 or more.
fn parse_resolution(text: &str) -> Result<[u32; 3], String> {
    let values: Vec<u32> = text
        .split(',')
        .map(|v| v.trim().parse::<u32>().map_err(|e| format!("{v:?}: {e}")))
        .collect::<Result<_, _>>()?;
    let values: [u32; 3] = values
        .try_into()
        .map_err(|v: Vec<u32>| format!("three counts, x,y,z (got {})", v.len()))?;
    if values.contains(&0) {
        return Err("each count 1 or more".into());
    }
    Ok(values)
}

impl BakeArgs {
    /// The irradiance volumes asked for, named `volume_0`, `volume_1`, … in the order given.
    pub fn volume_boxes(&self) -> Vec<bevy_radiosity::bake::VolumeBox> {
        self.irradiance_volume
            .iter()
            .enumerate()
            .map(|(k, b)| bevy_radiosity::bake::VolumeBox {
                resolution: self
                    .irradiance_volume_resolution
                    .map(glam::UVec3::from_array),
                rays: self.irradiance_volume_rays,
                ..bevy_radiosity::bake::VolumeBox::axis_aligned(
                    format!("volume_{k}"),
                    glam::DVec3::new(b[0], b[1], b[2]),
                    glam::DVec3::new(b[3], b[4], b[5]),
                )
            })
            .collect()
    }
}
