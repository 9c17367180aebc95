//! Speed against error of the lightmap bake on the bundled Cornell box: bakes it at several
//! solver settings and compares every covered texel with a converged fine reference (dome
//! f = 64, 16 shooting points, 64 near-field points, unshot 1e-5), all in one run.
//!
//! `cargo run --release --no-default-features --features baker,scenes --example bake_accuracy` (about 2 minutes on 2
//! cores) prints the Markdown table in docs/lightmaps.md: the default bake without its final
//! gather, so that the texels read the solver's elements.
//!
//! `... -- gathers` bakes the default with a final gather beside contacts or through the cache
//! at several ray counts, against the presets' reference (the table in docs/accuracy.md that
//! chose the default gather).
//!
//! `... --example bake_accuracy -- presets` bakes the box at every `--quality` preset instead and
//! compares each with a reference that hardly depends on any preset's element mesh or solver: 8
//! elements per patch edge, the accurate solver at dome f = 64 converged to 1e-5, and a
//! 4,096-ray final gather at every texel (about 2 minutes on 2 cores; the table in
//! docs/accuracy.md).

use bevy_radiosity::bake::{BakeSettings, Baked, GatherScope, Quality, bake};
use bevy_radiosity::core::formfactor::Method;
use std::ops::ControlFlow;
use std::time::Instant;

fn run(
    scene: &bevy_radiosity::io::gltf_import::ImportedScene,
    settings: &BakeSettings,
) -> (Baked, f64) {
    let start = Instant::now();
    let baked = bake(scene, settings, &[], |_| ControlFlow::Continue(())).expect("bakes");
    (baked, start.elapsed().as_secs_f64())
}

/// √(Σ (a − b)² / Σ b²) over covered texels, channels summed.
fn relative_rms(a: &Baked, reference: &Baked) -> f64 {
    let (mut error, mut norm) = (0.0, 0.0);
    for (x, y) in a.lightmaps.iter().zip(&reference.lightmaps) {
        for ((p, q), covered) in x
            .lightmap
            .texels
            .iter()
            .zip(&y.lightmap.texels)
            .zip(&y.lightmap.covered)
        {
            if *covered {
                error += (p.element_sum() - q.element_sum()).powi(2);
                norm += q.element_sum().powi(2);
            }
        }
    }
    (error / norm).sqrt()
}

/// The largest relative texel error, over covered texels holding at least a tenth of the mean
/// (darker ones, inside the blocks' shadows, would rank by noise): where contacts go wrong.
fn largest_error(a: &Baked, reference: &Baked) -> f64 {
    let values: Vec<(f64, f64)> = a
        .lightmaps
        .iter()
        .zip(&reference.lightmaps)
        .flat_map(|(x, y)| {
            x.lightmap
                .texels
                .iter()
                .zip(&y.lightmap.texels)
                .zip(&y.lightmap.covered)
                .filter(|(_, covered)| **covered)
                .map(|((p, q), _)| (p.element_sum(), q.element_sum()))
        })
        .collect();
    let mean = values.iter().map(|v| v.1).sum::<f64>() / values.len().max(1) as f64;
    values
        .iter()
        .filter(|v| v.1 >= 0.1 * mean)
        .map(|(p, q)| (p - q).abs() / q)
        .fold(0.0, f64::max)
}

/// The presets' reference: `ultra`'s mesh, the accurate solver at f = 64 converged to 1e-5, a
/// 4,096-ray final gather at every texel.
fn gathered_reference(scene: &bevy_radiosity::io::gltf_import::ImportedScene) -> Baked {
    let mut reference = Quality::Ultra.settings();
    reference.solver.dome.frequency = 64;
    reference.solver.convergence = 1e-5;
    reference.final_gather_rays = 4096;
    reference.final_gather_scope = GatherScope::Everywhere;
    let (truth, seconds) = run(scene, &reference);
    eprintln!("reference: {seconds:.1} s, {} shots", truth.report.shots);
    truth
}

/// Every preset's time and texel error against a gathered reference.
fn presets(scene: &bevy_radiosity::io::gltf_import::ImportedScene) {
    let truth = gathered_reference(scene);
    println!("| preset | elements | shots | gathered texels | bake s (total) | texel RMS error |");
    println!("|---|---|---|---|---|---|");
    // The default at the metre's patch size: what the small-scene floor of elements changes.
    let mut metre = Quality::Default.settings();
    metre.subdivision.patch_size = Some(0.25);
    let rows = Quality::ALL
        .iter()
        .map(|quality| (quality.name().to_string(), quality.settings()))
        .chain([("default, metre patches (0.25 m)".to_string(), metre)]);
    for (name, settings) in rows {
        let (baked, seconds) = run(scene, &settings);
        let r = &baked.report;
        println!(
            "| {} | {} | {} | {} | {seconds:.2} | {:.2}% |",
            name,
            r.elements,
            r.shots,
            r.gathered_texels,
            100.0 * relative_rms(&baked, &truth),
        );
    }
}

/// The default bake with a final gather at contacts or through the cache, against the presets'
/// reference: what a default gather would cost and buy.
fn gathers(scene: &bevy_radiosity::io::gltf_import::ImportedScene) {
    let truth = gathered_reference(scene);
    println!(
        "| elements per patch edge | gather | rays | elements | gathered texels | bake s (total) | texel RMS error | largest |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let mut configurations = vec![(2, GatherScope::Contacts, 0)];
    for per_edge in [2, 3] {
        for scope in [GatherScope::Contacts, GatherScope::Cache] {
            for rays in [128, 256, 512] {
                configurations.push((per_edge, scope, rays));
            }
        }
    }
    for (per_edge, scope, rays) in configurations {
        let mut settings = BakeSettings::default();
        settings.subdivision.elements_per_patch_edge = per_edge;
        settings.final_gather_rays = rays;
        settings.final_gather_scope = scope;
        let (baked, seconds) = run(scene, &settings);
        let r = &baked.report;
        let scope = if rays == 0 {
            "none".to_string()
        } else {
            format!("{scope:?}")
        };
        println!(
            "| {per_edge} | {scope} | {rays} | {} | {} | {seconds:.2} | {:.2}% | {:.1}% |",
            r.elements,
            r.gathered_texels,
            100.0 * relative_rms(&baked, &truth),
            100.0 * largest_error(&baked, &truth),
        );
    }
}

/// The default bake reading the element field at every texel (no final gather): the solver's
/// settings are what the main table compares.
fn field_only() -> BakeSettings {
    BakeSettings {
        final_gather_rays: 0,
        ..BakeSettings::default()
    }
}

fn main() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/cornell_box.glb");
    let scene = bevy_radiosity::io::gltf_import::load(&path).expect("the bundled Cornell box");
    if std::env::args().nth(1).as_deref() == Some("presets") {
        presets(&scene);
        return;
    }
    if std::env::args().nth(1).as_deref() == Some("gathers") {
        gathers(&scene);
        return;
    }
    let mut reference = field_only();
    reference.solver.dome.frequency = 64;
    reference.solver.shooting_points = 16;
    reference.solver.near_field_points = 64;
    reference.solver.convergence = 1e-5;
    reference.solver.weak_shot_resolution = 1.0;
    let (truth, seconds) = run(&scene, &reference);
    eprintln!("reference: {seconds:.1} s, {} shots", truth.report.shots);

    println!(
        "| method | setting | weak-shot resolution (set → used) | shooting points | near-field points | shots | bake s (total) | solve s | texel RMS error |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    let mut configurations = Vec::new();
    for (points, near) in [(1, 16), (1, 0), (1, 64), (4, 64)] {
        let mut s = field_only();
        s.solver.shooting_points = points;
        s.solver.near_field_points = near;
        configurations.push((format!("f = {}", s.solver.dome.frequency), s));
    }
    for weak in [1.0, 0.25] {
        let mut s = field_only();
        s.solver.weak_shot_resolution = weak;
        configurations.push((format!("f = {}", s.solver.dome.frequency), s));
    }
    for frequency in [16, 24] {
        let mut s = field_only();
        s.solver.dome.frequency = frequency;
        configurations.push((format!("f = {frequency}"), s));
    }
    for resolution in [64, 128] {
        let mut s = field_only();
        s.solver.method = Method::Hemicube;
        s.solver.hemicube.resolution = resolution;
        configurations.push((format!("N = {resolution}"), s));
    }
    for (label, settings) in configurations {
        let (baked, seconds) = run(&scene, &settings);
        println!(
            "| {:?} | {label} | {} → {:.3} | {} | {} | {} | {seconds:.2} | {:.2} | {:.2}% |",
            settings.solver.method,
            settings.solver.weak_shot_resolution,
            baked.report.weak_shot_resolution,
            settings.solver.shooting_points,
            settings.solver.near_field_points,
            baked.report.shots,
            baked.report.seconds.solve,
            100.0 * relative_rms(&baked, &truth),
        );
    }
}
