//! Every number in docs/design.md, measured: `cargo run --release --example design_measurements`.
//!
//! Prints Markdown tables: dome statistics per frequency; the bias of each dome rotation mode on a
//! receiver smaller than a cell; single-shot error per frequency; the effect of shooting points,
//! jitter and the near-field correction on a closed uniform box (B = E/(1−ρ) exactly).

use bevy_radiosity::core::dome::{DeltaRule, Dome};
use bevy_radiosity::core::formfactor::closed_form::{
    differential_to_coaxial_disk, differential_to_parallel_rectangle_corner,
};
use bevy_radiosity::core::formfactor::{
    DomeProjector, DomeRotation, DomeSettings, HemicubeProjector, HemicubeSettings, Method,
    Projector, Receiver, ReceiverSet, Shooter,
};
use bevy_radiosity::core::geometry::{Frame, point_to_polygon_form_factor};
use bevy_radiosity::core::patches::{Discretization, SubdivisionSettings};
use bevy_radiosity::core::solver::{Solver, SolverSettings};
use glam::{DQuat, DVec3};
use std::f64::consts::PI;
use std::ops::ControlFlow;

fn shoot(projector: &dyn Projector, set: &ReceiverSet, seed: u64) -> f64 {
    let mut f = vec![0.0; set.id_count()];
    projector.shoot(
        &Shooter {
            origin: DVec3::ZERO,
            normal: DVec3::Z,
            surface: None,
            seed,
        },
        set,
        &mut f,
    );
    f[0]
}

fn fan(polygon: &[DVec3]) -> ReceiverSet {
    ReceiverSet::new(
        (1..polygon.len() - 1)
            .map(|k| Receiver::new(&[polygon[0], polygon[k], polygon[k + 1]], 0, 1))
            .collect(),
    )
}

fn main() {
    println!("## Dome statistics (`radiosity dome --frequency N`)\n");
    println!(
        "| frequency | cells above horizon | clipped | raw Σ cosθ·Ω/π | max/min cell area |\n|---|---|---|---|---|"
    );
    for f in [4, 8, 16, 32, 64] {
        let s = Dome::hemisphere(f, DQuat::IDENTITY, DeltaRule::Exact).stats;
        println!(
            "| {f} | {} | {} | {:.7} | {:.3} |",
            s.cells, s.clipped_cells, s.raw_centre_rule_sum, s.max_min_area_ratio
        );
    }

    println!("\n## Rotation: a receiver of 0.1 cell (frequency 8), mean of 400 000 seeded shots\n");
    println!("| rotation | mean / exact − 1 | shots that see it |\n|---|---|---|");
    let centre = DVec3::new(3.0, 1.5, 4.0);
    let frame = Frame::from_normal(-centre.normalize());
    let half = 0.5 * 1e-3f64.sqrt() * centre.length();
    let tiny: Vec<DVec3> = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
        .iter()
        .map(|(a, b)| centre + frame.tangent * (a * half) + frame.bitangent * (b * half))
        .collect();
    let truth = point_to_polygon_form_factor(DVec3::ZERO, DVec3::Z, &tiny);
    let set = ReceiverSet::new(vec![Receiver::new(&tiny, 0, 1)]);
    for rotation in [
        DomeRotation::Fixed,
        DomeRotation::Azimuth,
        DomeRotation::Full,
    ] {
        let dome = DomeProjector::new(DomeSettings {
            frequency: 8,
            rotation,
            ..Default::default()
        });
        let shots = 400_000u64;
        let (mut sum, mut hits) = (0.0, 0);
        for seed in 0..shots {
            let f = shoot(&dome, &set, seed);
            sum += f;
            hits += (f > 0.0) as u64;
        }
        println!(
            "| {rotation:?} | {:+.2}% | {:.1}% |",
            (sum / shots as f64 / truth - 1.0) * 100.0,
            hits as f64 / shots as f64 * 100.0
        );
    }

    println!("\n## One shot from a point: error over 64 seeds\n");
    println!(
        "| method | setting | disk r=0.5 h=2: mean | RMS | B-3: mean | RMS |\n|---|---|---|---|---|---|"
    );
    let disk: Vec<DVec3> = (0..512)
        .rev()
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / 512.0;
            DVec3::new(0.5 * a.cos(), 0.5 * a.sin(), 2.0)
        })
        .collect();
    let rect = vec![
        DVec3::new(0.0, 0.0, 1.0),
        DVec3::new(0.0, 1.0, 1.0),
        DVec3::new(1.0, 1.0, 1.0),
        DVec3::new(1.0, 0.0, 1.0),
    ];
    let cases = [
        (fan(&disk), differential_to_coaxial_disk(0.5, 2.0)),
        (
            fan(&rect),
            differential_to_parallel_rectangle_corner(1.0, 1.0, 1.0),
        ),
    ];
    let mut projectors: Vec<(String, Box<dyn Projector>)> = Vec::new();
    for f in [16, 32, 48, 64] {
        projectors.push((
            format!("dome full f={f}"),
            Box::new(DomeProjector::new(DomeSettings {
                frequency: f,
                ..Default::default()
            })),
        ));
    }
    projectors.push((
        "dome azimuth f=32".into(),
        Box::new(DomeProjector::new(DomeSettings {
            rotation: DomeRotation::Azimuth,
            ..Default::default()
        })),
    ));
    for n in [64, 128, 256] {
        projectors.push((
            format!("hemicube N={n}"),
            Box::new(HemicubeProjector::new(HemicubeSettings {
                resolution: n,
                ..Default::default()
            })),
        ));
    }
    for (name, projector) in &projectors {
        let (method, setting) = name.rsplit_once(' ').expect("a method and a setting");
        let mut row = format!("| {method} | {setting} |");
        for (set, truth) in &cases {
            let errors: Vec<f64> = (0..64)
                .map(|s| shoot(projector.as_ref(), set, s) / truth - 1.0)
                .collect();
            let mean = errors.iter().sum::<f64>() / 64.0;
            let rms = (errors.iter().map(|e| e * e).sum::<f64>() / 64.0).sqrt();
            row += &format!(" {:+.2}% | {:.2}% |", mean * 100.0, rms * 100.0);
        }
        println!("{row}");
    }

    println!(
        "\n## Closed uniform box (ρ = 0.5, 3×3 patches, 6×6 elements a face): worst element error\n"
    );
    println!(
        "| method | shooting points | jitter | near-field points | worst relative error | seconds |\n|---|---|---|---|---|---|"
    );
    let scene = bevy_radiosity::scenes::room::closed_box(1.0, DVec3::splat(0.5), DVec3::ONE);
    let truth = PI / 0.5;
    let subdivision = SubdivisionSettings {
        patch_size: Some(0.34),
        elements_per_patch_edge: 2,
        ..Default::default()
    };
    for method in [Method::Dome, Method::Hemicube] {
        for (points, jitter, near) in [
            (1, false, 0),
            (4, false, 0),
            (4, true, 0),
            (16, false, 0),
            (4, false, 64),
            (9, false, 64),
            (16, false, 64),
        ] {
            let settings = SolverSettings {
                method,
                shooting_points: points,
                jitter,
                near_field_points: near,
                convergence: 1e-6,
                ..Default::default()
            };
            let start = std::time::Instant::now();
            let d = Discretization::uniform(&scene, &subdivision).unwrap();
            let solution = Solver::new(&scene, d, settings).solve(|_| ControlFlow::Continue(()));
            let worst = solution
                .radiosity
                .iter()
                .map(|b| (b.x - truth).abs() / truth)
                .fold(0.0, f64::max);
            println!(
                "| {method:?} | {points} | {jitter} | {near} | {:.2}% | {:.2} |",
                worst * 100.0,
                start.elapsed().as_secs_f64()
            );
        }
    }
}
