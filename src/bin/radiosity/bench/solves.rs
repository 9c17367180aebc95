//! Whole solves for the speed-vs-error report: the Cornell box's irradiance error per
//! method, and the furnished room's time and memory against its element count.
use glam::DVec3;
use serde::Serialize;
use std::time::Instant;

use bevy_radiosity::core::patches::{Discretization, SubdivisionSettings};

/// Irradiance error of whole solves on the Cornell box, against a converged reference solved with
/// the most accurate setting; the probes are the elements' centroids (each element's irradiance).
#[derive(Clone, Debug, Serialize)]
pub struct SolveError {
    pub method: &'static str,
    pub setting: u32,
    pub shots: usize,
    pub seconds: f64,
    /// RMS over elements of |H − H_ref| (channels summed), over the mean of H_ref.
    pub rms_irradiance_error: f64,
}

/// The reference's settings and the solves compared with it.
#[derive(Clone, Debug, Serialize)]
pub struct CornellSolves {
    pub elements: usize,
    pub reference: String,
    pub reference_seconds: f64,
    pub solves: Vec<SolveError>,
}

/// Solves the Cornell box with each (method, setting) and compares irradiance with the reference.
pub fn cornell_solves(
    settings: &[(bevy_radiosity::core::formfactor::Method, u32)],
    quick: bool,
) -> CornellSolves {
    use bevy_radiosity::core::formfactor::Method;
    use bevy_radiosity::core::solver::{Solver, SolverSettings};
    let scene = bevy_radiosity::scenes::cornell::cornell_box();
    // Uncut at contacts: the report compares form-factor methods on a fixed element mesh, the
    // one it has always timed.
    let subdivision = SubdivisionSettings {
        cut_at_contacts: false,
        ..SubdivisionSettings::default()
    };
    let solve = |settings: SolverSettings| {
        let d = Discretization::uniform(&scene, &subdivision).expect("the Cornell box is valid");
        let start = Instant::now();
        let solution =
            Solver::new(&scene, d, settings).solve(|_| std::ops::ControlFlow::Continue(()));
        (solution, start.elapsed().as_secs_f64())
    };
    let mut reference_settings = SolverSettings {
        convergence: 1e-4,
        shooting_points: 16,
        ..Default::default()
    };
    reference_settings.dome.frequency = if quick { 16 } else { 64 };
    let (reference, reference_seconds) = solve(reference_settings);
    let sum = |h: &DVec3| h.element_sum();
    let mean_reference =
        reference.irradiance.iter().map(sum).sum::<f64>() / reference.irradiance.len() as f64;
    let solves = settings
        .iter()
        .map(|&(method, setting)| {
            let mut s = SolverSettings {
                method,
                ..Default::default()
            };
            match method {
                Method::Dome => s.dome.frequency = setting,
                Method::Hemicube => s.hemicube.resolution = setting,
                Method::Raycast => s.raycast.rays = setting,
            }
            let (solution, seconds) = solve(s);
            let squares: f64 = solution
                .irradiance
                .iter()
                .zip(&reference.irradiance)
                .map(|(h, r)| (sum(h) - sum(r)).powi(2))
                .sum();
            let rms = (squares / solution.irradiance.len() as f64).sqrt() / mean_reference;
            let name = match method {
                Method::Dome => "dome",
                Method::Hemicube => "hemicube",
                Method::Raycast => "raycast",
            };
            SolveError {
                method: name,
                setting,
                shots: solution.shots,
                seconds,
                rms_irradiance_error: rms,
            }
        })
        .collect();
    CornellSolves {
        elements: reference.irradiance.len(),
        reference: format!(
            "dome f={}, 16 shooting points, 64 near-field points, converged to 1e-4 unshot",
            reference_settings.dome.frequency
        ),
        reference_seconds,
        solves,
    }
}

/// Time and memory against element count on the furnished room.
#[derive(Clone, Debug, Serialize)]
pub struct ScalingPoint {
    pub elements: usize,
    pub patches: usize,
    pub shots: usize,
    pub seconds: f64,
    pub seconds_per_shot: f64,
    /// The process's peak resident memory after this solve (sizes run in increasing order, so it
    /// is this solve's peak), from /proc/self/status; `None` where that is unavailable.
    pub peak_resident_bytes: Option<u64>,
}

/// Solves the furnished room of boxes only (20 books a shelf, patch size 0.5 m) for a fixed number of shots at
/// each number of elements per patch edge; the log-log slope of seconds per shot is returned too.
pub fn room_scaling(elements_per_patch_edge: &[usize], shots: usize) -> (Vec<ScalingPoint>, f64) {
    use bevy_radiosity::core::solver::{Solver, SolverSettings};
    let scene = bevy_radiosity::scenes::room::furnished_room(20, None);
    let points: Vec<ScalingPoint> = elements_per_patch_edge
        .iter()
        .map(|&per_edge| {
            let d = Discretization::uniform(
                &scene,
                &SubdivisionSettings {
                    patch_size: Some(0.5),
                    elements_per_patch_edge: per_edge,
                    cut_at_contacts: false,
                    ..Default::default()
                },
            )
            .expect("the room is valid");
            let (elements, patches) = (d.elements.len(), d.patches.len());
            let settings = SolverSettings {
                max_shots: shots,
                ..Default::default()
            };
            let start = Instant::now();
            let solution =
                Solver::new(&scene, d, settings).solve(|_| std::ops::ControlFlow::Continue(()));
            let seconds = start.elapsed().as_secs_f64();
            ScalingPoint {
                elements,
                patches,
                shots: solution.shots,
                seconds,
                seconds_per_shot: seconds / solution.shots.max(1) as f64,
                peak_resident_bytes: peak_resident_bytes(),
            }
        })
        .collect();
    // Least-squares slope of ln(seconds per shot) against ln(elements).
    let slope = super::levels::exponent(
        points
            .iter()
            .map(|p| (p.elements as f64, p.seconds_per_shot)),
    );
    (points, slope)
}

/// VmHWM from /proc/self/status, in bytes.
fn peak_resident_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

impl CornellSolves {
    pub fn markdown(&self) -> String {
        let mut out = format!(
            "\n## Whole solves: irradiance error on the Cornell box\n\n{} elements (default subdivision, uncut at contacts), default \
             solver settings except the method's; the probes are the elements (their irradiance), compared with a \
             reference solved by {} ({:.1} s). Error: RMS over elements of the irradiance difference (channels \
             summed) over the reference's mean.\n\n| method | setting | shots | seconds | RMS irradiance error |\n|---|---|---|---|---|\n",
            self.elements, self.reference, self.reference_seconds
        );
        for s in &self.solves {
            out.push_str(&format!(
                "| {} | {} | {} | {:.2} | {:.2}% |\n",
                s.method,
                s.setting,
                s.shots,
                s.seconds,
                s.rms_irradiance_error * 100.0
            ));
        }
        out
    }
}

/// The scaling table as Markdown.
pub fn scaling_markdown(points: &[ScalingPoint], slope: f64) -> String {
    let mut out = format!(
        "\n## Scaling on the furnished room\n\nThe furnished room of boxes only (no round pieces; 20 books a shelf, patch size 0.5 m) with more and more \
         elements per patch, each solve capped at the same number of shots (the patches, hence the shots needed to \
         converge, stay the same). Log-log slope of seconds per shot against elements: **{slope:.2}**.\n\n\
         | elements | patches | shots | seconds | seconds/shot | peak resident memory |\n|---|---|---|---|---|---|\n"
    );
    for p in points {
        let memory = p.peak_resident_bytes.map_or("—".to_string(), |b| {
            format!("{:.0} MiB", b as f64 / (1 << 20) as f64)
        });
        out.push_str(&format!(
            "| {} | {} | {} | {:.2} | {:.3e} | {} |\n",
            p.elements, p.patches, p.shots, p.seconds, p.seconds_per_shot, memory
        ));
    }
    out
}
