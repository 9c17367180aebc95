//! `radiosity bench`: speed against error of every form-factor method in one run (the dome,
//! the hemicube baseline and ray casting), whole solves of the Cornell box, and the furnished
//! room's scaling; a Markdown report, its JSON and a plot.

pub mod levels;
mod report;
mod solves;
mod sweep;

use std::path::Path;

use solves::{cornell_solves, room_scaling, scaling_markdown};
use sweep::{Sweep, measure};

use crate::write_atomically;

/// Runs `radiosity bench`, writing the report to `out`; a JSON summary.
pub fn run(out: &Path, quick: bool) -> Result<String, String> {
    let mut sweep = Sweep::default();
    if quick {
        sweep.dome_frequencies = vec![8, 16];
        sweep.hemicube_resolutions = vec![16, 32];
        sweep.ray_counts = vec![64];
        sweep.shooting_points = 4;
        sweep.repetitions = 1;
        sweep.timing_seconds = 0.01;
        sweep.workload_patch_sizes = vec![0.25];
    }
    let result = measure(&sweep, |m| {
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
        "cargo run --release --no-default-features --features baker,scenes -- bench"
    };
    let machine = format!(
        "{} cores ({})",
        std::thread::available_parallelism().map_or(1, |n| n.get()),
        std::env::consts::ARCH
    );
    let mut markdown = result.markdown(command, &machine);
    use bevy_radiosity::core::formfactor::Method;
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
    markdown += &cornell_solves(&solve_settings, quick).markdown();
    let (per_edge, shots): (Vec<usize>, usize) = if quick {
        (vec![1, 2], 5)
    } else {
        (vec![1, 2, 3, 5, 7, 10], 300)
    };
    eprintln!("scaling on the furnished room");
    let (points, slope) = room_scaling(&per_edge, shots);
    markdown += &scaling_markdown(&points, slope);
    if let Some(parent) = out.parent() {
        std::fs::create_dir_all(parent).map_err(|e| format!("{}: {e}", parent.display()))?;
    }
    write_atomically(out, markdown.as_bytes()).map_err(|e| format!("{}: {e}", out.display()))?;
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
