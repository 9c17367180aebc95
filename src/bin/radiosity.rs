//! `radiosity`: the command-line front of the radiosity core.
//!
//! - `radiosity form-factor PAIR.json [--method …]` prints one JSON object with the form factor.
//! - `radiosity solve SCENE.json [...]` solves a scene by progressive refinement and prints a
//!   JSON report (counts, seconds, stop reason, energy balance, per-surface radiosity).
//! - `radiosity dome [--frequency N]` prints the geodesic dome's statistics.
//!
//! Errors print one line on stderr and exit with status 1 (2 for bad arguments, from clap).

use std::path::PathBuf;
use std::process::ExitCode;

use bevy_radiosity::bake::{BakeMode, BakeSettings, DirectLighting, GatherScope, Probe};
use bevy_radiosity::dome::{DeltaRule, Dome};
use bevy_radiosity::formfactor::{
    DomeRotation, DomeSettings, DomeVisibility, HemicubeSettings, Method,
};
use bevy_radiosity::pair::{Pair, PairMethod, PairSettings};
use bevy_radiosity::patches::{Discretization, SubdivisionSettings};
use bevy_radiosity::reconstruct::NodalRule;
use bevy_radiosity::refine::{RefinementSettings, SubdivisionMode};
use bevy_radiosity::scene::Scene;
use bevy_radiosity::solver::{Solver, SolverSettings, surface_means};
use clap::{Args, Parser, Subcommand};
use serde::Serialize;
use std::ops::ControlFlow;
use std::time::Instant;

#[derive(Parser)]
#[command(
    name = "radiosity",
    version,
    about = "Radiosity by progressive refinement with geodesic-dome form factors"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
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
    /// Bake lightmaps for a glTF scene (.gltf or .glb) into DIR: one half-float EXR and a PNG
    /// preview per mesh instance, manifest.json, and the unwrapped scene lightmapped.glb.
    Bake {
        scene: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Lightmap texels per world unit (metres).
        #[arg(long, default_value_t = BakeSettings::default().texels_per_unit)]
        texels_per_unit: f32,
        /// Texels of padding around each chart.
        #[arg(long, default_value_t = BakeSettings::default().padding)]
        padding: u32,
        /// Largest lightmap side, texels.
        #[arg(long, default_value_t = BakeSettings::default().max_atlas_size)]
        max_atlas_size: u32,
        /// Keep the meshes' own TEXCOORD_1 where valid instead of unwrapping.
        #[arg(long)]
        keep_uv1: bool,
        /// full: direct + indirect; indirect: without punctual lights' direct light.
        #[arg(long, value_enum, default_value_t = BakeMode::Full)]
        mode: BakeMode,
        #[command(flatten)]
        solver: SolverArgs,
        /// uniform: every patch cut into the same elements; adaptive: start from those elements
        /// and refine where light changes (gradient, shadows of reflected light, contacts).
        #[arg(long, value_enum, default_value_t = SubdivisionMode::Uniform)]
        subdivision: SubdivisionMode,
        /// Adaptive: the element budget.
        #[arg(long, default_value_t = RefinementSettings::default().max_elements)]
        max_elements: usize,
        /// Adaptive: solve-and-refine passes.
        #[arg(long, default_value_t = RefinementSettings::default().passes)]
        refine_passes: u32,
        /// Adaptive: refine where the light departs from a linear model by more than this × its
        /// mean.
        #[arg(long, default_value_t = RefinementSettings::default().gradient_threshold)]
        refine_threshold: f64,
        /// Adaptive: how many times a patch that is one element splits with it (finer shooters
        /// where the receivers refine); 0 refines receivers only.
        #[arg(long, default_value_t = RefinementSettings::default().patch_splits)]
        patch_splits: u32,
        /// Keep --weak-shot-resolution whatever the elements (by default meshes finer than two
        /// elements per patch edge raise it by (n/2)², so that weak shots' noise does not
        /// outgrow what the finer elements resolve): faster, noisier on fine meshes.
        #[arg(long)]
        fixed_weak_shots: bool,
        /// Also write the report to this file.
        #[arg(long)]
        report: Option<PathBuf>,
        /// Probe points: `[{"p": [x,y,z], "n": [x,y,z]}, ...]` in the glTF's coordinates.
        #[arg(long, requires = "probes_out")]
        probes: Option<PathBuf>,
        /// Where the probes' irradiance goes.
        #[arg(long, requires = "probes")]
        probes_out: Option<PathBuf>,
        /// Probes gather their reflected light with this many hemisphere rays (exact direct
        /// light at each hit) instead of reading the lightmap's field: slower, for references.
        #[arg(long, default_value_t = 0, requires = "probes")]
        probe_gather_rays: usize,
        /// texels: direct light exact per texel (shadows as sharp as the lightmap); elements:
        /// the elements carry it like reflected light (classical radiosity, no shadow rays per
        /// texel; pair with --subdivision adaptive).
        #[arg(long, value_enum, default_value_t = DirectLighting::Texels)]
        direct_light: DirectLighting,
        /// How the field's nodes take their elements' values: gradient (each element carried
        /// along its fitted gradient), conserving (gradient, then relaxed until every element
        /// keeps its mean), or mean. Default: conserving with --direct-light elements, gradient
        /// otherwise (docs/lightmaps.md).
        #[arg(long, value_enum)]
        nodal_rule: Option<NodalRule>,
        /// Final gather: each texel gathers its reflected light with this many hemisphere rays
        /// (exact direct light at each hit) instead of reading the element field; 0: off.
        /// Far slower, and more accurate on any element mesh (docs/lightmaps.md). Needs
        /// --direct-light texels.
        #[arg(long, default_value_t = 0)]
        final_gather: usize,
        /// Which texels the final gather gathers: every open one; those within their element's
        /// size of a contact (a corner, an object's foot; the others read the field); or every
        /// open one through an irradiance cache (one texel in 16 gathers, the others
        /// interpolate those gathers where valid and gather for themselves beside contacts).
        #[arg(long, value_enum, default_value_t = GatherScope::Everywhere)]
        final_gather_scope: GatherScope,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Speed against error of every method in one run; writes a Markdown report (and JSON).
    Bench {
        /// Where the report goes.
        #[arg(long, default_value = "docs/speed-vs-error.md")]
        out: PathBuf,
        /// Fewer settings and shorter timings (for a smoke test).
        #[arg(long)]
        quick: bool,
    },
    /// Statistics of a geodesic dome: cells, clipped cells, raw delta sum, area ratio.
    Dome {
        #[arg(long, default_value_t = 32)]
        frequency: u32,
    },
}

/// Discretization and solver settings shared by the commands that solve scenes.
#[derive(Args, Clone, Debug)]
struct SolverArgs {
    #[arg(long, value_enum, default_value_t = Method::Dome)]
    method: Method,
    #[arg(long, default_value_t = DomeSettings::default().frequency)]
    dome_frequency: u32,
    #[arg(long, value_enum, default_value_t = DomeRotation::Full)]
    dome_rotation: DomeRotation,
    /// How the dome finds what each cell sees: project every element (the paper's 2D tree),
    /// trace one ray per cell, or auto (trace above one element per cell).
    #[arg(long, value_enum, default_value_t = DomeVisibility::Auto)]
    dome_visibility: DomeVisibility,
    /// Elements expected to cover fewer than this many of a shot's dome cells get Lambert's
    /// exact form factor times a shadow ray instead of the cells they catch (0: off).
    #[arg(long, default_value_t = 0.0, value_parser = non_negative)]
    small_receiver_cells: f64,
    /// Near elements smaller than a near-field stratum (at contacts) get the strata's error
    /// removed from the near-field correction by reciprocity, from points on the element.
    #[arg(long)]
    reciprocal_near_field: bool,
    #[arg(long, default_value_t = HemicubeSettings::default().resolution)]
    hemicube_resolution: u32,
    /// Rays per shooting point (raycast).
    #[arg(long, default_value_t = 1024)]
    rays: u32,
    /// Target patch edge length, scene units.
    #[arg(long, default_value_t = SubdivisionSettings::default().patch_size)]
    patch_size: f64,
    /// Element edges per patch edge.
    #[arg(long, default_value_t = SubdivisionSettings::default().elements_per_patch_edge)]
    elements_per_patch: usize,
    /// Facets smaller than a patch whose normals lie within this many degrees are shot as one
    /// patch (0: every facet on its own).
    #[arg(long, default_value_t = SubdivisionSettings::default().cluster_angle_degrees)]
    cluster_angle: f64,
    /// Stratified shooting points per patch and shot [default: 4 for solve; 1 for bake, which
    /// computes direct light exactly and shoots only reflected light].
    #[arg(long)]
    shooting_points: Option<usize>,
    /// Lambert points of the near-field correction, 0: off [default: 64 for solve, 16 for bake].
    #[arg(long)]
    near_field_points: Option<usize>,
    /// Smallest fraction of the resolution a weak shot uses (cells ∝ the shot's power, at least
    /// this squared; 1: every shot at full resolution) [default: 1 for solve, 0.125 for bake;
    /// a bake's elements finer than two per patch edge raise it, see --fixed-weak-shots].
    #[arg(long)]
    weak_shot_resolution: Option<f64>,
    /// Stop when unshot power ≤ this × emitted power.
    #[arg(long, default_value_t = SolverSettings::default().convergence)]
    converge: f64,
    #[arg(long, default_value_t = SolverSettings::default().max_shots)]
    max_shots: usize,
    /// Worker threads (default: all cores). The result does not depend on it.
    #[arg(long)]
    threads: Option<usize>,
}

impl SolverArgs {
    fn subdivision(&self) -> SubdivisionSettings {
        SubdivisionSettings {
            patch_size: self.patch_size,
            elements_per_patch_edge: self.elements_per_patch,
            cluster_angle_degrees: self.cluster_angle,
        }
    }

    fn settings(&self) -> SolverSettings {
        self.settings_over(SolverSettings::default())
    }

    /// These arguments over `base` (whose shooting and near-field points apply when not given).
    fn settings_over(&self, base: SolverSettings) -> SolverSettings {
        let mut settings = SolverSettings {
            method: self.method,
            shooting_points: self.shooting_points.unwrap_or(base.shooting_points),
            near_field_points: self.near_field_points.unwrap_or(base.near_field_points),
            weak_shot_resolution: self
                .weak_shot_resolution
                .unwrap_or(base.weak_shot_resolution),
            convergence: self.converge,
            max_shots: self.max_shots,
            reciprocal_near_field: self.reciprocal_near_field,
            ..Default::default()
        };
        settings.dome.frequency = self.dome_frequency;
        settings.dome.small_receiver_cells = self.small_receiver_cells;
        settings.dome.rotation = self.dome_rotation;
        settings.dome.visibility = self.dome_visibility;
        settings.hemicube.resolution = self.hemicube_resolution;
        settings.raycast.rays = self.rays;
        settings
    }
}

#[derive(Serialize)]
struct SolveReport {
    scene: String,
    surfaces: usize,
    patches: usize,
    elements: usize,
    shots: usize,
    stop: bevy_radiosity::solver::StopReason,
    unshot_fraction: f64,
    seconds: Seconds,
    energy: bevy_radiosity::solver::EnergyBalance,
    energy_relative_error: f64,
    settings: SolverSettings,
    /// Per surface: name, area-weighted mean radiosity and irradiance (W/m² per channel).
    surface_radiosity: Vec<SurfaceResult>,
}

#[derive(Serialize)]
struct Seconds {
    discretize: f64,
    solve: f64,
    total: f64,
}

#[derive(Serialize)]
struct SurfaceResult {
    name: String,
    radiosity: [f64; 3],
    irradiance: [f64; 3],
}

/// A finite number ≥ 0, for clap.
fn non_negative(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(value) if value.is_finite() && value >= 0.0 => Ok(value),
        _ => Err(format!("{text:?} is not a finite number ≥ 0")),
    }
}

/// `--threads N`: rayon's global pool gets N workers (the results do not depend on it).
fn use_threads(threads: Option<usize>) -> Result<(), String> {
    match threads {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .map_err(|e| e.to_string()),
        None => Ok(()),
    }
}

/// The stderr progress bar of `solve` and `bake` (hidden with `--quiet`): 1000 steps, see
/// [`solve_position`].
fn progress_bar(quiet: bool) -> indicatif::ProgressBar {
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(1000)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{prefix:>9} [{bar:30}] {msg} ETA {eta}")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    bar
}

/// Progress on a log scale from 1 (nothing shot) to the convergence threshold, in 1000 steps.
fn solve_position(unshot_fraction: f64, convergence: f64) -> u64 {
    let done = (unshot_fraction.max(convergence).ln() / convergence.ln()).clamp(0.0, 1.0);
    (done * 1000.0) as u64
}

fn solve(path: &PathBuf, args: &SolverArgs, quiet: bool) -> Result<SolveReport, String> {
    let start = Instant::now();
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let scene: Scene =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let discretization = Discretization::uniform(&scene, &args.subdivision())
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let discretized = start.elapsed().as_secs_f64();
    let (patches, elements) = (discretization.patches.len(), discretization.elements.len());
    let mut solver = Solver::new(&scene, discretization, args.settings());
    let bar = progress_bar(quiet);
    bar.set_prefix("solve");
    let solve_start = Instant::now();
    let convergence = args.converge.max(1e-300);
    let solution = solver.solve(|p| {
        bar.set_position(solve_position(p.unshot_fraction, convergence));
        bar.set_message(format!(
            "{} shots, unshot {:.2e}",
            p.shots, p.unshot_fraction
        ));
        ControlFlow::Continue(())
    });
    bar.finish_and_clear();
    let solved = solve_start.elapsed().as_secs_f64();
    let radiosity = surface_means(
        solver.discretization(),
        scene.surfaces.len(),
        &solution.radiosity,
    );
    let irradiance = surface_means(
        solver.discretization(),
        scene.surfaces.len(),
        &solution.irradiance,
    );
    let emitted = solution.energy.emitted.element_sum();
    Ok(SolveReport {
        scene: path.display().to_string(),
        surfaces: scene.surfaces.len(),
        patches,
        elements,
        shots: solution.shots,
        stop: solution.stop,
        unshot_fraction: if emitted > 0.0 {
            solution.energy.unshot.element_sum() / emitted
        } else {
            0.0
        },
        seconds: Seconds {
            discretize: discretized,
            solve: solved,
            total: start.elapsed().as_secs_f64(),
        },
        energy: solution.energy,
        energy_relative_error: solution.energy.relative_error(),
        settings: *solver.settings(),
        surface_radiosity: scene
            .surfaces
            .iter()
            .zip(radiosity.iter().zip(&irradiance))
            .map(|(s, (b, h))| SurfaceResult {
                name: s.name.clone(),
                radiosity: b.to_array(),
                irradiance: h.to_array(),
            })
            .collect(),
    })
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli.command) {
        Ok(json) => {
            println!("{json}");
            ExitCode::SUCCESS
        }
        Err(message) => {
            eprintln!("error: {}", message.replace('\n', " "));
            ExitCode::FAILURE
        }
    }
}

fn run(command: Command) -> Result<String, String> {
    match command {
        Command::FormFactor {
            pair,
            method,
            dome_frequency,
            hemicube_resolution,
            samples,
            rays,
            delta_rule,
            seed,
        } => {
            let text =
                std::fs::read_to_string(&pair).map_err(|e| format!("{}: {e}", pair.display()))?;
            let parsed: Pair =
                serde_json::from_str(&text).map_err(|e| format!("{}: {e}", pair.display()))?;
            let settings = PairSettings {
                method,
                dome_frequency: Some(dome_frequency),
                hemicube_resolution: Some(hemicube_resolution),
                samples,
                rays: Some(rays),
                delta_rule,
                seed,
            };
            let result = parsed
                .evaluate(&settings)
                .map_err(|e| format!("{}: {e}", pair.display()))?;
            serde_json::to_string(&result).map_err(|e| e.to_string())
        }
        Command::Solve {
            scene,
            solver,
            report,
            quiet,
        } => {
            use_threads(solver.threads)?;
            let result = solve(&scene, &solver, quiet)?;
            let json = serde_json::to_string_pretty(&result).map_err(|e| e.to_string())?;
            if let Some(path) = report {
                write_atomically(&path, json.as_bytes())
                    .map_err(|e| format!("{}: {e}", path.display()))?;
            }
            Ok(json)
        }
        Command::Bake {
            scene,
            out,
            texels_per_unit,
            padding,
            max_atlas_size,
            keep_uv1,
            mode,
            solver,
            subdivision,
            max_elements,
            refine_passes,
            refine_threshold,
            patch_splits,
            fixed_weak_shots,
            report,
            probes,
            probes_out,
            probe_gather_rays,
            direct_light,
            nodal_rule,
            final_gather,
            final_gather_scope,
            quiet,
        } => {
            use_threads(solver.threads)?;
            let settings = BakeSettings {
                texels_per_unit,
                padding,
                max_atlas_size,
                keep_uv1,
                mode,
                subdivision: solver.subdivision(),
                refinement: RefinementSettings {
                    mode: subdivision,
                    max_elements,
                    passes: refine_passes,
                    gradient_threshold: refine_threshold,
                    patch_splits,
                    ..RefinementSettings::default()
                },
                solver: solver.settings_over(BakeSettings::default().solver),
                probe_gather_rays,
                direct_light,
                nodal_rule,
                final_gather_rays: final_gather,
                final_gather_scope,
                weak_shots_follow_elements: !fixed_weak_shots,
                ..Default::default()
            };
            let probes: Vec<Probe> = match &probes {
                Some(path) => {
                    let text = std::fs::read_to_string(path)
                        .map_err(|e| format!("{}: {e}", path.display()))?;
                    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?
                }
                None => Vec::new(),
            };
            let result = bake_command(&scene, &out, &settings, &probes, quiet)?;
            if let Some(path) = probes_out {
                let json =
                    serde_json::to_string_pretty(&result.probes).map_err(|e| e.to_string())?;
                write_atomically(&path, json.as_bytes())
                    .map_err(|e| format!("{}: {e}", path.display()))?;
            }
            let json = serde_json::to_string_pretty(&result.report).map_err(|e| e.to_string())?;
            if let Some(path) = report {
                write_atomically(&path, json.as_bytes())
                    .map_err(|e| format!("{}: {e}", path.display()))?;
            }
            Ok(json)
        }
        Command::Bench { out, quick } => {
            let mut sweep = bevy_radiosity::benchmark::Sweep::default();
            if quick {
                sweep.dome_frequencies = vec![8, 16];
                sweep.hemicube_resolutions = vec![16, 32];
                sweep.ray_counts = vec![64];
                sweep.shooting_points = 4;
                sweep.repetitions = 1;
                sweep.timing_seconds = 0.01;
                sweep.workload_patch_sizes = vec![0.25];
            }
            let result = bevy_radiosity::benchmark::measure(&sweep, |m| {
                eprintln!(
                    "{} {}: RMS error {:.3}%, s/shot {:?}",
                    m.method,
                    m.setting,
                    m.rms_error * 100.0,
                    m.shot_seconds
                )
            });
            let command = if quick {
                "radiosity bench --quick"
            } else {
                "cargo run --release --no-default-features --features baker -- bench"
            };
            let machine = format!(
                "{} cores ({})",
                std::thread::available_parallelism().map_or(1, |n| n.get()),
                std::env::consts::ARCH
            );
            let mut markdown = result.markdown(command, &machine);
            use bevy_radiosity::formfactor::Method;
            let solve_settings: Vec<(Method, u32)> = if quick {
                vec![(Method::Dome, 8), (Method::Hemicube, 16)]
            } else {
                vec![
                    (Method::Dome, 8),
                    (Method::Dome, 16),
                    (Method::Dome, 32),
                    (Method::Hemicube, 32),
                    (Method::Hemicube, 64),
                    (Method::Hemicube, 128),
                    (Method::Raycast, 256),
                    (Method::Raycast, 1024),
                ]
            };
            eprintln!(
                "solving the Cornell box with {} settings",
                solve_settings.len()
            );
            markdown +=
                &bevy_radiosity::benchmark::cornell_solves(&solve_settings, quick).markdown();
            let (per_edge, shots): (Vec<usize>, usize) = if quick {
                (vec![1, 2], 5)
            } else {
                (vec![1, 2, 3, 5, 7, 10], 300)
            };
            eprintln!("scaling on the furnished room");
            let (points, slope) = bevy_radiosity::benchmark::room_scaling(&per_edge, shots);
            markdown += &bevy_radiosity::benchmark::scaling_markdown(&points, slope);
            if let Some(parent) = out.parent() {
                std::fs::create_dir_all(parent)
                    .map_err(|e| format!("{}: {e}", parent.display()))?;
            }
            write_atomically(&out, markdown.as_bytes())
                .map_err(|e| format!("{}: {e}", out.display()))?;
            let plot = out.with_extension("png");
            if let Err(message) = result.plot(&plot) {
                eprintln!("warning: no plot written: {message}");
            }
            let json = serde_json::to_string_pretty(&result).map_err(|e| e.to_string())?;
            write_atomically(&out.with_extension("json"), json.as_bytes())
                .map_err(|e| format!("{}: {e}", out.display()))?;
            let ratios = |dome: &str| -> Vec<Option<f64>> {
                (0..result.workloads.len())
                    .map(|w| result.hemicube_over_dome(dome, 0.001, w))
                    .collect()
            };
            Ok(serde_json::json!({
                "report": out,
                "hemicube_over_dome_at_0.1_percent": ratios("dome"),
                "hemicube_over_traced_dome_at_0.1_percent": ratios("dome-traced"),
            })
            .to_string())
        }
        Command::Dome { frequency } => {
            let dome = Dome::hemisphere(frequency, glam::DQuat::IDENTITY, DeltaRule::Exact);
            serde_json::to_string(&dome.stats).map_err(|e| e.to_string())
        }
    }
}

/// Writes to a temporary file beside `path`, then renames it over `path`: a reader sees the old
/// file or the new one, never half of one.
fn write_atomically(path: &std::path::Path, bytes: &[u8]) -> std::io::Result<()> {
    bevy_radiosity::output::write_atomic(path, bytes)
}

#[derive(Serialize)]
struct BakeCommandReport {
    scene: String,
    out: String,
    #[serde(flatten)]
    bake: bevy_radiosity::bake::BakeReport,
    /// Seconds to read the glTF, to render and write the files, and end to end.
    load_seconds: f64,
    write_seconds: f64,
    total_seconds: f64,
    /// Peak resident memory of the process (Linux VmHWM), MiB.
    peak_memory_mib: Option<f64>,
    files: Vec<String>,
    settings: BakeSettings,
}

struct BakeCommandResult {
    report: BakeCommandReport,
    probes: Vec<bevy_radiosity::bake::ProbeResult>,
}

fn peak_memory_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

fn bake_command(
    scene_path: &std::path::Path,
    out: &std::path::Path,
    settings: &BakeSettings,
    probes: &[Probe],
    quiet: bool,
) -> Result<BakeCommandResult, String> {
    use bevy_radiosity::bake::BakeProgress;
    let start = Instant::now();
    let scene = bevy_radiosity::gltf_import::load(scene_path).map_err(|e| e.to_string())?;
    let load_seconds = start.elapsed().as_secs_f64();
    let bar = progress_bar(quiet);
    let convergence = settings.solver.convergence.max(1e-300);
    let baked = bevy_radiosity::bake::bake(&scene, settings, probes, |progress| {
        match progress {
            BakeProgress::Phase(phase) => {
                bar.set_prefix(phase.name());
                bar.set_message("");
            }
            BakeProgress::Shot(p) => {
                bar.set_position(solve_position(p.unshot_fraction, convergence));
                bar.set_message(format!(
                    "{} shots, unshot {:.2e}",
                    p.shots, p.unshot_fraction
                ));
            }
            BakeProgress::Preview(_) => {}
            BakeProgress::Gather { done, total } => {
                bar.set_position((1000 * done / total.max(1)) as u64);
                bar.set_message(format!("{done} of {total} texels"));
            }
        }
        ControlFlow::Continue(())
    })
    .map_err(|e| format!("{}: {e}", scene_path.display()))?;
    bar.set_prefix("write");
    let write_start = Instant::now();
    let files = bevy_radiosity::output::render_bake_files(&scene, &baked, settings)?;
    let written = bevy_radiosity::output::write_bake_files(out, &files)
        .map_err(|e| format!("{}: {e}", out.display()))?;
    bar.finish_and_clear();
    let write_seconds = write_start.elapsed().as_secs_f64();
    Ok(BakeCommandResult {
        report: BakeCommandReport {
            scene: scene_path.display().to_string(),
            out: out.display().to_string(),
            bake: baked.report,
            load_seconds,
            write_seconds,
            total_seconds: start.elapsed().as_secs_f64(),
            peak_memory_mib: peak_memory_mib(),
            files: written.iter().map(|p| p.display().to_string()).collect(),
            settings: *settings,
        },
        probes: baked.probes,
    })
}
