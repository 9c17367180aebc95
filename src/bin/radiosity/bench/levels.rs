//! `radiosity bench-levels`: the default bake's time and peak memory against the scene's size, on
//! the generated level family ([`bevy_radiosity::scenes::level`]).
//!
//! Each level is written as a `.glb` and baked by this same executable in a child process
//! (`radiosity bake LEVEL --out DIR --report R`, with any extra bake flags), so each bake's peak
//! resident memory is its own and the bake is the one a user runs. The report: per level its
//! counts and per-phase seconds, the least-squares exponents of total time and peak memory
//! against triangles (log-log), and a plot of both.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use bevy_radiosity::io::gltf_export::glb_bytes;
use bevy_radiosity::scenes::level::{grid_for, level};
use serde::Serialize;
use serde_json::Value;

use super::report::register_plot_font;
use crate::write_atomically;

/// One level's bake.
#[derive(Clone, Debug, Serialize)]
pub struct LevelBake {
    pub rooms: usize,
    pub triangles: u64,
    pub meshes: u64,
    pub texels: u64,
    /// The lightmap textures the bake shipped (atlas pages).
    pub lightmap_files: u64,
    pub elements: u64,
    pub shots: u64,
    pub stop: String,
    /// (phase, seconds) in the bake's order.
    pub phases: Vec<(String, f64)>,
    pub total_seconds: f64,
    pub peak_memory_mib: f64,
    /// Where the bake was stopped for taking longer than the level's time limit.
    pub timed_out: bool,
}

/// The phases of the bake report's `seconds`, in the order they run.
const PHASES: [&str; 6] = ["unwrap", "subdivide", "direct", "solve", "gather", "texels"];

/// Bakes a level of at least each of `triangles` (smallest first) in `work`, each within
/// `limit`, with `bake_args` added to `radiosity bake`'s; writes the Markdown report to `out`
/// (and its plot beside it, `.png`); returns the results as JSON.
pub fn run(
    out: &Path,
    triangles: &[usize],
    work: &Path,
    limit: Duration,
    bake_args: &[String],
) -> Result<String, String> {
    std::fs::create_dir_all(work).map_err(|e| format!("{}: {e}", work.display()))?;
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let mut bakes = Vec::new();
    let mut sorted = triangles.to_vec();
    sorted.sort_unstable();
    for &target in &sorted {
        let (x, z) = grid_for(target);
        let scene_path = work.join(format!("level_{target}.glb"));
        write_atomically(&scene_path, &glb_bytes(&level(x, z)))
            .map_err(|e| format!("{}: {e}", scene_path.display()))?;
        let bake_dir = work.join(format!("level_{target}"));
        let report_path = work.join(format!("level_{target}.json"));
        let _ = std::fs::remove_file(&report_path);
        eprintln!(
            "baking a level of {x} × {z} rooms ({})",
            scene_path.display()
        );
        let timed_out =
            bake_with_limit(&exe, &scene_path, &bake_dir, &report_path, limit, bake_args)?;
        let bake = if timed_out {
            LevelBake::timed_out(x * z, limit)
        } else {
            LevelBake::from_report(x * z, &report_path, &bake_dir)?
        };
        eprintln!(
            "  {} triangles: {:.1} s, {:.0} MiB peak{}",
            bake.triangles,
            bake.total_seconds,
            bake.peak_memory_mib,
            if timed_out {
                " (stopped at the limit)"
            } else {
                ""
            }
        );
        bakes.push(bake);
    }
    let finished: Vec<&LevelBake> = bakes.iter().filter(|b| !b.timed_out).collect();
    let time_exponent = exponent(
        finished
            .iter()
            .map(|b| (b.triangles as f64, b.total_seconds)),
    );
    let memory_exponent = exponent(
        finished
            .iter()
            .map(|b| (b.triangles as f64, b.peak_memory_mib)),
    );
    let markdown = markdown(&bakes, time_exponent, memory_exponent, limit, bake_args);
    if let Some(parent) = out.parent() {
        std::fs::create_dir_all(parent).map_err(|e| format!("{}: {e}", parent.display()))?;
    }
    write_atomically(out, markdown.as_bytes()).map_err(|e| format!("{}: {e}", out.display()))?;
    plot(&finished, &out.with_extension("png"))?;
    serde_json::to_string_pretty(&serde_json::json!({
        "levels": bakes,
        "time_exponent": time_exponent,
        "memory_exponent": memory_exponent,
    }))
    .map_err(|e| e.to_string())
}

/// Runs the bake; `true` where it was killed at `limit`.
fn bake_with_limit(
    exe: &Path,
    scene: &Path,
    out: &Path,
    report: &Path,
    limit: Duration,
    bake_args: &[String],
) -> Result<bool, String> {
    let mut child = Command::new(exe)
        .arg("bake")
        .arg(scene)
        .arg("--out")
        .arg(out)
        .arg("--report")
        .arg(report)
        .arg("--quiet")
        .args(bake_args)
        .stdout(std::process::Stdio::null())
        .spawn()
        .map_err(|e| format!("{}: {e}", exe.display()))?;
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().map_err(|e| e.to_string())? {
            return if status.success() {
                Ok(false)
            } else {
                Err(format!("the bake of {} failed: {status}", scene.display()))
            };
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            return Ok(true);
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}

impl LevelBake {
    fn from_report(rooms: usize, path: &Path, bake_dir: &Path) -> Result<Self, String> {
        let manifest = bake_dir.join("manifest.json");
        let manifest: bevy_radiosity::io::manifest::Manifest = serde_json::from_slice(
            &std::fs::read(&manifest).map_err(|e| format!("{}: {e}", manifest.display()))?,
        )
        .map_err(|e| e.to_string())?;
        let mut files: Vec<&str> = manifest.lightmaps.iter().map(|e| e.file.as_str()).collect();
        files.sort_unstable();
        files.dedup();
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let report: Value = serde_json::from_str(&text).map_err(|e| e.to_string())?;
        let count = |key: &str| report[key].as_u64().unwrap_or(0);
        let seconds = |key: &str| report["seconds"][key].as_f64().unwrap_or(0.0);
        Ok(Self {
            rooms,
            triangles: count("triangles"),
            meshes: count("meshes"),
            texels: count("texels"),
            lightmap_files: files.len() as u64,
            elements: count("elements"),
            shots: count("shots"),
            stop: report["stop"].as_str().unwrap_or("").to_string(),
            phases: PHASES.iter().map(|p| (p.to_string(), seconds(p))).collect(),
            total_seconds: report["total_seconds"].as_f64().unwrap_or(0.0),
            peak_memory_mib: report["peak_memory_mib"].as_f64().unwrap_or(0.0),
            timed_out: false,
        })
    }

    fn timed_out(rooms: usize, limit: Duration) -> Self {
        Self {
            rooms,
            triangles: 0,
            meshes: 0,
            texels: 0,
            lightmap_files: 0,
            elements: 0,
            shots: 0,
            stop: "time limit".into(),
            phases: Vec::new(),
            total_seconds: limit.as_secs_f64(),
            peak_memory_mib: 0.0,
            timed_out: true,
        }
    }
}

/// The least-squares slope of ln y against ln x (points with x, y > 0); NaN with fewer than two.
pub fn exponent(points: impl Iterator<Item = (f64, f64)>) -> f64 {
    let xy: Vec<(f64, f64)> = points
        .filter(|(x, y)| *x > 0.0 && *y > 0.0)
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    if xy.len() < 2 {
        return f64::NAN;
    }
    let n = xy.len() as f64;
    let (mx, my) = (
        xy.iter().map(|p| p.0).sum::<f64>() / n,
        xy.iter().map(|p| p.1).sum::<f64>() / n,
    );
    xy.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
        / xy.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>()
}

fn markdown(
    bakes: &[LevelBake],
    time_exponent: f64,
    memory_exponent: f64,
    limit: Duration,
    bake_args: &[String],
) -> String {
    let targets: Vec<String> = bakes.iter().map(|b| b.rooms.to_string()).collect();
    let flags = if bake_args.is_empty() {
        "no flags (the defaults)".to_string()
    } else {
        format!("`{}`", bake_args.join(" "))
    };
    let machine = format!(
        "{} cores ({})",
        std::thread::available_parallelism().map_or(1, |n| n.get()),
        std::env::consts::ARCH
    );
    let finished: Vec<&LevelBake> = bakes.iter().filter(|b| !b.timed_out).collect();
    let phase_exponents: Vec<String> = PHASES
        .iter()
        .enumerate()
        .map(|(k, phase)| {
            let e = exponent(
                finished
                    .iter()
                    .map(|b| (b.triangles as f64, b.phases.get(k).map_or(0.0, |p| p.1))),
            );
            format!("{phase} {e:.2}")
        })
        .collect();
    let phase_exponents = phase_exponents.join(", ");
    let mut out = format!(
        "# Bake cost against level size\n\n\
         Generated by `cargo run --release --no-default-features --features baker,scenes -- bench-levels` \
         on {machine}. Each level is a grid of identical rooms ({} rooms here; `bevy_radiosity::scenes::level`: \
         8 m rooms with arched doorways, four columns each, a skylight, a checkerboard-textured floor and a sun), \
         baked by `radiosity bake` with {flags}, each bake in its own process (its peak resident memory is its \
         own) and stopped after {} s.\n\n\
         Fitted exponents (least squares on log-log, finished bakes): total time ∝ triangles^**{time_exponent:.2}**, \
         peak memory ∝ triangles^**{memory_exponent:.2}**; per phase: {phase_exponents}.\n\n\
         Where a level outgrows the default sizes' budgets (about 16 M texels and 250,000 elements, \
         `src/bake/budget.rs`; the report's `warnings` say when), its texel density falls and its patches grow, so \
         the texels, elements and shots — the direct light's, the solve's and the texels' work — stop growing with \
         the triangles; what still grows is what every triangle costs (unwrap, subdivide). The element count moves \
         in steps as the patch size grows, and the solve's time with it. By default the solve shoots in \
         batches whose form factors are computed in parallel, one shot per 256 patches, up to 16 \
         (docs/design.md §1). \
         The meshes' lightmaps ship \
         packed into atlas pages (`src/io/pages.rs`): the lightmap files are the pages.\n\n\
         | triangles | meshes | texels | lightmap files | elements | shots | stop |",
        targets.join(", "),
        limit.as_secs()
    );
    for phase in PHASES {
        out.push_str(&format!(" {phase} s |"));
    }
    out.push_str(" total s | peak MiB |\n|");
    for _ in 0..(7 + PHASES.len() + 2) {
        out.push_str("---|");
    }
    out.push('\n');
    for b in bakes {
        if b.timed_out {
            out.push_str(&format!(
                "| {} rooms | | | | | | not finished in {:.0} s |",
                b.rooms, b.total_seconds
            ));
            for _ in PHASES {
                out.push_str(" |");
            }
            out.push_str(" | |\n");
            continue;
        }
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} |",
            b.triangles, b.meshes, b.texels, b.lightmap_files, b.elements, b.shots, b.stop
        ));
        for (_, seconds) in &b.phases {
            out.push_str(&format!(" {seconds:.1} |"));
        }
        out.push_str(&format!(
            " {:.1} | {:.0} |\n",
            b.total_seconds, b.peak_memory_mib
        ));
    }
    out
}

/// A panel's caption, its unit and the value it plots.
type PlotSeries = (&'static str, &'static str, fn(&LevelBake) -> f64);

/// Time and peak memory against triangles, log-log, side by side.
fn plot(bakes: &[&LevelBake], path: &PathBuf) -> Result<(), String> {
    use plotters::prelude::*;
    if bakes.len() < 2 {
        return Ok(());
    }
    register_plot_font()?;
    let root = BitMapBackend::new(path, (1280, 480)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let panels = root.split_evenly((1, 2));
    let series: [PlotSeries; 2] = [
        ("total time", "seconds", |b| b.total_seconds),
        ("peak memory", "MiB", |b| b.peak_memory_mib),
    ];
    for (panel, (caption, unit, value)) in panels.iter().zip(series) {
        let points: Vec<(f64, f64)> = bakes
            .iter()
            .map(|b| (b.triangles as f64, value(b)))
            .collect();
        let (x_min, x_max) = points.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| {
            (a.min(p.0), b.max(p.0))
        });
        let (y_min, y_max) = points.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| {
            (a.min(p.1), b.max(p.1))
        });
        let mut chart = ChartBuilder::on(panel)
            .caption(caption, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(
                (x_min * 0.8..x_max * 1.25).log_scale(),
                (y_min * 0.8..y_max * 1.25).log_scale(),
            )
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("triangles")
            .y_desc(unit)
            .x_label_formatter(&|x| format!("{x:.0e}"))
            .draw()
            .map_err(|e| e.to_string())?;
        let colour = RGBColor(200, 40, 40);
        chart
            .draw_series(LineSeries::new(points.clone(), colour.stroke_width(2)))
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(points.iter().map(|p| Circle::new(*p, 4, colour.filled())))
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_exponent_of_a_power_law_is_its_power() {
        let points = [1e4, 3e4, 1e5, 3e5].map(|x: f64| (x, 2.0 * x.powf(1.15)));
        assert!((exponent(points.into_iter()) - 1.15).abs() < 1e-9);
        assert!(exponent(std::iter::once((1.0, 1.0))).is_nan());
    }
}
