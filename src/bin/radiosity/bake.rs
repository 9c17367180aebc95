//! `radiosity bake`: a glTF scene baked into a folder of lightmaps, a manifest and the
//! lightmapped glTF, with a report of what it did.

use std::ops::ControlFlow;
use std::path::Path;
use std::time::Instant;

use bevy_radiosity::bake::{BakeProgress, BakeReport, BakeSettings, Probe, ProbeResult};
use serde::Serialize;

use crate::args::{BakeArgs, use_threads};
use crate::progress::{progress_bar, solve_position};
use crate::write_atomically;

/// Runs `radiosity bake`; its report as JSON.
pub fn run(args: &BakeArgs) -> Result<String, String> {
    use_threads(args.solver.threads)?;
    let settings = args.settings();
    let probes: Vec<Probe> = match &args.probes {
        Some(path) => {
            let text =
                std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?
        }
        None => Vec::new(),
    };
    let formats = bevy_radiosity::io::output::OutputFormats { exr: args.exr };
    let volumes = args.volume_boxes();
    let read_outs = bevy_radiosity::bake::ReadOuts {
        probes: &probes,
        volumes: &volumes,
    };
    let result = bake_command(
        &args.scene,
        &args.out,
        &settings,
        formats,
        read_outs,
        None,
        args.quiet,
    )?;
    if let Some(path) = &args.probes_out {
        let json = serde_json::to_string_pretty(&result.probes).map_err(|e| e.to_string())?;
        write_atomically(path, json.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    let json = serde_json::to_string_pretty(&result.report).map_err(|e| e.to_string())?;
    if let Some(path) = &args.report {
        write_atomically(path, json.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(json)
}

/// What `radiosity rebake` was given.
pub struct Rebake<'a> {
    pub dir: &'a Path,
    pub scene: &'a Path,
    pub out: &'a Path,
    pub report: Option<&'a Path>,
    pub exr: bool,
    pub quiet: bool,
}

/// Runs `radiosity rebake`: the kept state of `dir`'s bake, the edited scene, the first bake's
/// settings and volumes; its report as JSON.
pub fn rebake(args: &Rebake) -> Result<String, String> {
    let path = args.dir.join(bevy_radiosity::io::output::STATE_FILE);
    let bytes = std::fs::read(&path).map_err(|e| {
        format!(
            "{}: {e} (a bake written by `radiosity bake` keeps its state there)",
            path.display()
        )
    })?;
    let state = bevy_radiosity::bake::BakeState::from_bytes(&bytes)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let settings = state.settings;
    let volumes = state.volumes.clone();
    let read_outs = bevy_radiosity::bake::ReadOuts {
        probes: &[],
        volumes: &volumes,
    };
    let formats = bevy_radiosity::io::output::OutputFormats { exr: args.exr };
    let result = bake_command(
        args.scene,
        args.out,
        &settings,
        formats,
        read_outs,
        Some(&state),
        args.quiet,
    )?;
    let json = serde_json::to_string_pretty(&result.report).map_err(|e| e.to_string())?;
    if let Some(path) = args.report {
        write_atomically(path, json.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(json)
}

#[derive(Serialize)]
struct BakeCommandReport {
    scene: String,
    out: String,
    #[serde(flatten)]
    bake: BakeReport,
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
    probes: Vec<ProbeResult>,
}

fn peak_memory_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

fn bake_command(
    scene_path: &Path,
    out: &Path,
    settings: &BakeSettings,
    formats: bevy_radiosity::io::output::OutputFormats,
    read_outs: bevy_radiosity::bake::ReadOuts,
    previous: Option<&bevy_radiosity::bake::BakeState>,
    quiet: bool,
) -> Result<BakeCommandResult, String> {
    let start = Instant::now();
    let scene = bevy_radiosity::io::gltf_import::load(scene_path).map_err(|e| e.to_string())?;
    let load_seconds = start.elapsed().as_secs_f64();
    let bar = progress_bar(quiet);
    let convergence = settings.solver.convergence.max(1e-300);
    let baked =
        bevy_radiosity::bake::bake_from(&scene, settings, read_outs, previous, |progress| {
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
    let files = bevy_radiosity::io::output::render_bake_files(&scene, &baked, settings, formats)?;
    let written = bevy_radiosity::io::output::write_bake_files(out, &files)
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
