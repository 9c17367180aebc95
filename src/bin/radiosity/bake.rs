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
    let formats = bevy_radiosity::io::output::OutputFormats {
        exr: args.exr,
        pages: args.lightmap_pages,
    };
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
        Start::Fresh,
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

/// How the bake in `dir` laid its lightmaps out ([`LightmapPages::of`]; shared pages where
/// there is no manifest to read).
///
/// [`LightmapPages::of`]: bevy_radiosity::io::output::LightmapPages::of
pub fn pages_of(dir: &Path) -> bevy_radiosity::io::output::LightmapPages {
    use bevy_radiosity::io::output::{LightmapPages, Manifest};
    Manifest::read(&dir.join("manifest.json"))
        .map_or(LightmapPages::Shared, |m| LightmapPages::of(&m))
}

/// What `radiosity rebake` was given.
pub struct Rebake<'a> {
    pub dir: &'a Path,
    pub scene: &'a Path,
    pub out: &'a Path,
    pub report: Option<&'a Path>,
    pub formats: bevy_radiosity::io::output::OutputFormats,
    pub quiet: bool,
}

/// Runs `radiosity rebake`: a layered bake's layers reweighed where only its lights'
/// brightness changed (`bake::reweigh`), otherwise the kept state of `dir`'s bake resumed
/// with the first bake's settings and volumes; its report as JSON.
pub fn rebake(args: &Rebake) -> Result<String, String> {
    use bevy_radiosity::io::output::{
        LAYER_RECORD_FILE, Manifest, STATE_FILE, read_entry_lightmaps,
    };
    let formats = args.formats;
    let record_path = args.dir.join(LAYER_RECORD_FILE);
    let result = if record_path.exists() {
        let read =
            |path: &Path| std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()));
        let record: bevy_radiosity::bake::layers::LayerRecord =
            serde_json::from_slice(&read(&record_path)?).map_err(|e| {
                format!(
                    "{}: {e} (a layer record this baker cannot read: bake the scene afresh with \
                     `radiosity bake`)",
                    record_path.display()
                )
            })?;
        // The layers as the manifest lists them; where they cannot be read, or are not the
        // record's, the re-bake is a full one (and says why).
        let manifest_path = args.dir.join("manifest.json");
        let layers = Manifest::read(&manifest_path)
            .and_then(|manifest| {
                let names = manifest.layers.iter().map(|l| &l.name);
                if !names.eq(record.layers.iter().map(|l| &l.name)) {
                    return Err(format!(
                        "{}'s layers are not those of {LAYER_RECORD_FILE}",
                        manifest_path.display()
                    ));
                }
                manifest
                    .layers
                    .iter()
                    .map(|layer| {
                        read_entry_lightmaps(args.dir, &manifest.lightmaps, &layer.files)
                            .map_err(|e| format!("layer {:?}: {e}", layer.name))
                    })
                    .collect::<Result<Vec<_>, _>>()
            })
            .map_err(|e| format!("the kept layers cannot be read ({e}): a full bake"));
        let read_outs = bevy_radiosity::bake::ReadOuts {
            probes: &[],
            volumes: &record.volumes,
        };
        bake_command(
            args.scene,
            args.out,
            &record.settings,
            formats,
            read_outs,
            Start::Layers(&record, layers),
            args.quiet,
        )?
    } else {
        let path = args.dir.join(STATE_FILE);
        let bytes = std::fs::read(&path).map_err(|e| {
            format!(
                "{}: {e} (a bake written by `radiosity bake` keeps its state there, or with \
                 --layers per-light its layers' record in {LAYER_RECORD_FILE})",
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
        bake_command(
            args.scene,
            args.out,
            &settings,
            formats,
            read_outs,
            Start::State(&state),
            args.quiet,
        )?
    };
    let json = serde_json::to_string_pretty(&result.report).map_err(|e| e.to_string())?;
    if let Some(path) = args.report {
        write_atomically(path, json.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(json)
}

/// What a bake starts from: nothing, an earlier bake's kept state, or a layered bake's record
/// and layers (per layer, per lightmap; or why they could not be read).
enum Start<'a> {
    Fresh,
    State(&'a bevy_radiosity::bake::BakeState),
    Layers(
        &'a bevy_radiosity::bake::layers::LayerRecord,
        Result<Vec<Vec<bevy_radiosity::bake::lightmap::Lightmap>>, String>,
    ),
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
    start_from: Start,
    quiet: bool,
) -> Result<BakeCommandResult, String> {
    let start = Instant::now();
    let scene = bevy_radiosity::io::gltf_import::load(scene_path).map_err(|e| e.to_string())?;
    let load_seconds = start.elapsed().as_secs_f64();
    let bar = progress_bar(quiet);
    let convergence = settings.solver.convergence.max(1e-300);
    // A layered bake whose lights changed only in brightness is reweighed; anything else bakes.
    let (previous, full_bake_reason, reweighable) = match start_from {
        Start::Fresh => (None, None, None),
        Start::State(state) => (Some(state), None, None),
        Start::Layers(record, layers) => {
            match layers
                .and_then(|l| Ok((bevy_radiosity::bake::layers::scales(record, &scene)?, l)))
            {
                Ok((scales, layers)) => (None, None, Some((record, scales, layers))),
                Err(reason) => (None, Some(reason), None),
            }
        }
    };
    let baked = match reweighable {
        Some((record, scales, layers)) => {
            bevy_radiosity::bake::reweigh(&scene, record, &scales, &layers)
        }
        None => {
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
        }
    };
    let mut baked = baked.map_err(|e| format!("{}: {e}", scene_path.display()))?;
    if full_bake_reason.is_some() {
        baked.report.full_bake_reason = full_bake_reason;
    }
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
