//! Shared helpers: scenes through glb and back, quick bakes, texel points, closed forms, the CLI.

use bevy_radiosity::bake::{BakeSettings, Baked, Probe, bake};
use bevy_radiosity::core::scene::{Scene, Surface};
use bevy_radiosity::io::gltf_export::{ExportLight, ExportScene, from_scene, glb_bytes};
use bevy_radiosity::io::gltf_import::{ImportedScene, load};
use glam::DVec3;
use std::ops::ControlFlow;
use std::path::PathBuf;
use std::process::Command;

pub(crate) fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("radiosity-bake-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

pub(crate) fn write_glb(name: &str, scene: &ExportScene) -> PathBuf {
    let path = temp_dir(name).join(format!("{name}.glb"));
    std::fs::write(&path, glb_bytes(scene)).unwrap();
    path
}

pub(crate) fn import(name: &str, scene: &Scene, lights: &[ExportLight]) -> ImportedScene {
    load(&write_glb(name, &from_scene(scene, lights))).unwrap()
}

pub(crate) fn quick_settings() -> BakeSettings {
    let mut settings = BakeSettings::default();
    settings.subdivision.patch_size = Some(0.5);
    // The element field alone: these tests check it (and set a gather where they test one).
    settings.final_gather_rays = 0;
    settings
}

pub(crate) fn run(scene: &ImportedScene, settings: &BakeSettings, probes: &[Probe]) -> Baked {
    bake(scene, settings, probes, |_| ControlFlow::Continue(())).unwrap()
}

/// Per instance and covered texel whose centre lies inside a triangle: (texel index, world point).
pub(crate) fn texel_points(
    scene: &ImportedScene,
    baked: &Baked,
    instance: usize,
) -> Vec<(usize, DVec3)> {
    let lm = &baked.lightmaps[instance];
    lm.texel_points(&scene.instances[lm.instance])
}

pub(crate) fn rect_y(x0: f64, x1: f64, z0: f64, z1: f64, y: f64, up: bool) -> Vec<DVec3> {
    // Counter-clockwise seen from +y: (x0,z1) → (x1,z1) → (x1,z0) → (x0,z0).
    let v = vec![
        DVec3::new(x0, y, z1),
        DVec3::new(x1, y, z1),
        DVec3::new(x1, y, z0),
        DVec3::new(x0, y, z0),
    ];
    if up { v } else { v.into_iter().rev().collect() }
}

/// Howell B-3 corner formula: form factor from a differential area to a parallel rectangle
/// a × b at distance c with the normal through one corner; odd in a and in b, so rectangles
/// anywhere follow by superposition.
fn corner_form_factor(a: f64, b: f64, c: f64) -> f64 {
    let (x, y) = (a / c, b / c);
    let (sx, sy) = ((1.0 + x * x).sqrt(), (1.0 + y * y).sqrt());
    (x / sx * (y / sx).atan() + y / sy * (x / sy).atan()) / (2.0 * std::f64::consts::PI)
}

pub(crate) fn parallel_rectangle_form_factor(
    p: DVec3,
    x0: f64,
    x1: f64,
    z0: f64,
    z1: f64,
    c: f64,
) -> f64 {
    let f = |x: f64, z: f64| corner_form_factor(x - p.x, z - p.z, c);
    f(x1, z1) - f(x0, z1) - f(x1, z0) + f(x0, z0)
}

pub(crate) fn radiosity(args: &[&str]) -> (i32, String, String) {
    let output = Command::new(env!("CARGO_BIN_EXE_radiosity"))
        .args(args)
        .output()
        .unwrap();
    (
        output.status.code().unwrap_or(-1),
        String::from_utf8(output.stdout).unwrap(),
        String::from_utf8(output.stderr).unwrap(),
    )
}

/// An open room lit by a point bulb: a floor of two surfaces meeting at x = 0.8 (two charts of
/// one mesh), a wall and a 12-sided pillar (each facet its own surface: smooth creases of 30°).
pub(crate) fn room_with_seams() -> (Scene, ExportLight) {
    let grey = DVec3::splat(0.6);
    let mut surfaces = vec![
        Surface::new(
            "floor_a",
            rect_y(0.0, 0.8, 0.0, 2.0, 0.0, true),
            grey,
            DVec3::ZERO,
        ),
        Surface::new(
            "floor_b",
            rect_y(0.8, 2.0, 0.0, 2.0, 0.0, true),
            // Another material, so another primitive and another chart: a seam at x = 0.8.
            DVec3::splat(0.62),
            DVec3::ZERO,
        ),
        Surface::new(
            "wall",
            vec![
                DVec3::new(0.0, 0.0, 0.0),
                DVec3::new(0.0, 0.0, 2.0),
                DVec3::new(0.0, 1.5, 2.0),
                DVec3::new(0.0, 1.5, 0.0),
            ],
            DVec3::new(0.8, 0.3, 0.2),
            DVec3::ZERO,
        ),
    ];
    let (centre, radius, sides) = (DVec3::new(1.3, 0.0, 1.1), 0.25, 12);
    for k in 0..sides {
        let angle = |k: usize| std::f64::consts::TAU * k as f64 / sides as f64;
        let at = |k: usize, y: f64| {
            centre + DVec3::new(radius * angle(k).cos(), y, radius * -angle(k).sin())
        };
        surfaces.push(Surface::new(
            format!("pillar_{k}"),
            vec![at(k, 0.0), at(k + 1, 0.0), at(k + 1, 1.0), at(k, 1.0)],
            grey,
            DVec3::ZERO,
        ));
    }
    let bulb = ExportLight {
        name: "bulb".into(),
        kind: "point",
        colour: [1.0, 1.0, 1.0],
        intensity: 20.0,
        range: Some(100.0),
        cone: None,
        position: DVec3::new(0.9, 1.4, 0.6),
        direction: DVec3::NEG_Y,
        layer: None,
    };
    (Scene::new(surfaces), bulb)
}
