//! `radiosity solve`: a JSON scene solved by progressive refinement, its per-surface means
//! and its books reported.

use std::ops::ControlFlow;
use std::path::PathBuf;
use std::time::Instant;

use bevy_radiosity::core::patches::{Discretization, SubdivisionSettings};
use bevy_radiosity::core::scene::Scene;
use bevy_radiosity::core::solver::{Solver, SolverSettings, surface_means};
use serde::Serialize;

use crate::args::SolverArgs;
use crate::progress::{progress_bar, solve_position};

#[derive(Serialize)]
pub struct SolveReport {
    scene: String,
    surfaces: usize,
    patches: usize,
    elements: usize,
    shots: usize,
    stop: bevy_radiosity::core::solver::StopReason,
    unshot_fraction: f64,
    seconds: Seconds,
    energy: bevy_radiosity::core::solver::EnergyBalance,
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

pub fn solve(path: &PathBuf, args: &SolverArgs, quiet: bool) -> Result<SolveReport, String> {
    let start = Instant::now();
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let scene: Scene =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let discretization = Discretization::uniform(
        &scene,
        &args.subdivision_over(SubdivisionSettings::default()),
    )
    .map_err(|e| format!("{}: {e}", path.display()))?;
    let discretized = start.elapsed().as_secs_f64();
    let (patches, elements) = (discretization.patches.len(), discretization.elements.len());
    let mut solver = Solver::new(
        &scene,
        discretization,
        args.settings_over({
            // A quick Monte Carlo baseline for JSON scenes: 1,024 rays a shooting point.
            let mut base = SolverSettings::default();
            base.raycast.rays = 1024;
            base
        }),
    );
    let bar = progress_bar(quiet);
    bar.set_prefix("solve");
    let solve_start = Instant::now();
    let convergence = solver.settings().convergence.max(1e-300);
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
