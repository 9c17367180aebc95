//! The defaults judged on a scene they were not chosen on: the held-out box
//! (`bevy_radiosity::scenes::held_out`), baked through glTF at every `--quality` preset, its
//! probes against a Monte Carlo reference that shares nothing with the radiosity solver but the
//! scene's polygons and the ray-casting BVH: path tracing with next-event estimation of the
//! light, cosine-sampled bounces and Russian roulette, every probe seeded by its index.
//!
//! `cargo run --release --no-default-features --features baker,scenes --example held_out`
//! (about two minutes on 2 cores) prints the two tables in docs/accuracy.md: every preset, and
//! uniform elements against adaptive refinement at the same budgets. Nothing is tuned on it:
//! the presets' settings come from the bundled scenes.

use std::ops::ControlFlow;
use std::time::Instant;

use bevy_radiosity::bake::{BakeSettings, Probe, Quality, bake};
use bevy_radiosity::core::refine::SubdivisionMode;
use bevy_radiosity::core::scene::Scene;
use bevy_radiosity::io::gltf_export::{from_scene, glb_bytes};
use bevy_radiosity::scenes::held_out::{self, BLOCKS, DEPTH, HEIGHT, WIDTH};
use bevy_radiosity::scenes::reference::{PathTracer, surface_of};
use glam::{DQuat, DVec3};
use rayon::prelude::*;

/// Paths per probe: a standard error of about half a percent at worst.
const PATHS: usize = 262_144;

/// Probes on every wall, the floor before and beside the blocks (contacts among them), the
/// ceiling away from the light and the blocks' tops and fronts, each with its surface.
fn probes(scene: &Scene) -> Vec<(String, DVec3, DVec3)> {
    let mut out = Vec::new();
    let mut add = |name: String, p: DVec3, n: DVec3| out.push((name, p, n));
    for (i, x) in [0.1, 0.4, 0.7].into_iter().enumerate() {
        for (j, y) in [0.08, 0.3, 0.52].into_iter().enumerate() {
            add(format!("back {i}{j}"), DVec3::new(x, y, 0.0), DVec3::Z);
        }
    }
    for (i, y) in [0.08, 0.3, 0.52].into_iter().enumerate() {
        for (j, z) in [0.12, 0.4, 0.66].into_iter().enumerate() {
            add(format!("blue {i}{j}"), DVec3::new(0.0, y, z), DVec3::X);
            add(format!("orange {i}{j}"), DVec3::new(WIDTH, y, z), -DVec3::X);
        }
    }
    for (i, x) in [0.08, 0.72].into_iter().enumerate() {
        for (j, z) in [0.08, 0.62].into_iter().enumerate() {
            add(
                format!("ceiling {i}{j}"),
                DVec3::new(x, HEIGHT, z),
                -DVec3::Y,
            );
        }
    }
    for (i, x) in [0.06, 0.4, 0.74].into_iter().enumerate() {
        add(
            format!("floor front {i}"),
            DVec3::new(x, 0.0, DEPTH - 0.03),
            DVec3::Y,
        );
    }
    add("floor corner".into(), DVec3::new(0.03, 0.0, 0.03), DVec3::Y);
    for block in &BLOCKS {
        let turn = DQuat::from_rotation_y(block.turn);
        let [bx, bz] = block.centre;
        let [sx, sy, sz] = block.size;
        let foot = DVec3::new(bx, 0.0, bz);
        let at = |dx: f64, dy: f64, dz: f64| foot + turn * DVec3::new(dx * sx, dy * sy, dz * sz);
        let front = turn * DVec3::Z;
        add(format!("{} top", block.name), at(0.0, 1.0, 0.0), DVec3::Y);
        add(format!("{} front", block.name), at(0.0, 0.5, 0.5), front);
        // On the floor 1.5 cm and 6 cm in front of the block: its contact umbra and beyond.
        for gap in [0.015, 0.06] {
            add(
                format!("{} foot +{gap}", block.name),
                at(0.0, 0.0, 0.5) + front * gap,
                DVec3::Y,
            );
        }
    }
    // Each on a surface, as the bake finds it.
    out.retain(|(_, p, n)| surface_of(scene, *p, *n).is_some());
    out
}

fn main() {
    let scene = held_out::held_out_box();
    scene.validate().expect("a valid scene");
    let probes = probes(&scene);
    let tracer = PathTracer::new(&scene);
    let clock = Instant::now();
    let reference: Vec<(DVec3, f64)> = probes
        .par_iter()
        .enumerate()
        .map(|(k, (_, p, n))| {
            let surface = surface_of(&scene, *p, *n).expect("kept probes lie on a surface");
            tracer.irradiance(*p, *n, surface, PATHS, k as u64)
        })
        .collect();
    let worst_se = reference
        .iter()
        .map(|(e, se)| se / e.element_sum().max(1e-12))
        .fold(0.0, f64::max);
    eprintln!(
        "reference: {} probes, {PATHS} paths each, {:.1} s, largest standard error {:.2}%",
        probes.len(),
        clock.elapsed().as_secs_f64(),
        100.0 * worst_se
    );

    let dir = std::env::temp_dir().join(format!("radiosity-held-out-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temporary folder");
    let path = dir.join("held_out.glb");
    std::fs::write(&path, glb_bytes(&from_scene(&scene, &[]))).expect("the glb written");
    let imported = bevy_radiosity::io::gltf_import::load(&path).expect("the glb read back");
    let points: Vec<Probe> = probes
        .iter()
        .map(|(_, p, n)| Probe { p: *p, n: *n })
        .collect();

    // One bake's row: its elements, seconds, probe RMS error, the same away from contacts (the
    // floor before a block's foot and the corner), and its largest error and where.
    let measure = |settings: &BakeSettings| -> (usize, f64, f64, f64, f64, String) {
        let clock = Instant::now();
        let baked = bake(&imported, settings, &points, |_| ControlFlow::Continue(()))
            .expect("the held-out box bakes");
        let seconds = clock.elapsed().as_secs_f64();
        let (mut square, mut largest, mut at) = (0.0, 0.0f64, String::new());
        let (mut open_square, mut open_count) = (0.0, 0usize);
        for ((result, (e, _)), (name, _, _)) in baked.probes.iter().zip(&reference).zip(&probes) {
            let truth = e.element_sum();
            let got = result.irradiance.map_or(0.0, |e| e.element_sum());
            let error = (got - truth) / truth;
            square += error * error;
            if !(name.contains("foot") || name.contains("corner")) {
                open_square += error * error;
                open_count += 1;
            }
            if error.abs() > largest.abs() {
                (largest, at) = (error, name.clone());
            }
        }
        (
            baked.report.elements,
            seconds,
            100.0 * (square / probes.len() as f64).sqrt(),
            100.0 * (open_square / open_count.max(1) as f64).sqrt(),
            100.0 * largest,
            at,
        )
    };
    println!(
        "| preset | elements | bake s (total) | probe RMS error | away from contacts | largest | at |"
    );
    println!("|---|---|---|---|---|---|---|");
    // The default at the metre's patch size: what the small-scene floor of elements changes.
    let mut metre = Quality::Default.settings();
    metre.subdivision.patch_size = Some(0.25);
    let rows = Quality::ALL
        .iter()
        .map(|quality| (quality.name().to_string(), quality.settings()))
        .chain([("default, metre patches (0.25 m)".to_string(), metre)]);
    for (name, settings) in rows {
        let (elements, seconds, rms, open, largest, at) = measure(&settings);
        println!(
            "| {name} | {elements} | {seconds:.2} | {rms:.2}% | {open:.2}% | {largest:+.1}% | {at} |"
        );
    }

    // Uniform elements against adaptive refinement from the default two per patch edge, with the
    // budget of each uniform mesh: does refinement earn its place at equal count?
    println!();
    println!(
        "| mesh | elements | bake s (total) | probe RMS error | away from contacts | largest | at |"
    );
    println!("|---|---|---|---|---|---|---|");
    for per_edge in [2, 3, 4, 6] {
        let mut uniform = BakeSettings::default();
        uniform.subdivision.elements_per_patch_edge = per_edge;
        let row = measure(&uniform);
        let budget = row.0;
        let (elements, seconds, rms, open, largest, at) = row;
        println!(
            "| uniform {per_edge} per patch edge | {elements} | {seconds:.2} | {rms:.2}% | {open:.2}% | {largest:+.1}% | {at} |"
        );
        if per_edge == 2 {
            continue;
        }
        let mut adaptive = BakeSettings::default();
        adaptive.refinement.mode = SubdivisionMode::Adaptive;
        adaptive.refinement.max_elements = budget;
        let (elements, seconds, rms, open, largest, at) = measure(&adaptive);
        println!(
            "| adaptive, budget {budget} | {elements} | {seconds:.2} | {rms:.2}% | {open:.2}% | {largest:+.1}% | {at} |"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
