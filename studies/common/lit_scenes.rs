//! What the studies of edited lights share: a scene with its lights written as glb and read
//! back (the path a user's file takes), a timed bake, and a point light.

use std::ops::ControlFlow;
use std::time::Instant;

use bevy_radiosity::bake::{BakeSettings, BakeState, Baked, ReadOuts, bake_from};
use bevy_radiosity::core::scene::Scene;
use bevy_radiosity::io::gltf_export::{ExportLight, from_scene, glb_bytes};
use bevy_radiosity::io::gltf_import::{ImportedScene, load};
use glam::DVec3;

/// `scene` with `lights`, written to `dir/name.glb` and imported from it.
pub fn import(
    dir: &std::path::Path,
    name: &str,
    scene: &Scene,
    lights: &[ExportLight],
) -> ImportedScene {
    let path = dir.join(format!("{name}.glb"));
    std::fs::write(&path, glb_bytes(&from_scene(scene, lights))).expect("write the glb");
    load(&path).expect("read the glb back")
}

/// A bake of `scene` (resumed from `previous` where given) and its seconds, end to end.
pub fn timed(
    scene: &ImportedScene,
    settings: &BakeSettings,
    previous: Option<&BakeState>,
) -> (Baked, f64) {
    let clock = Instant::now();
    let baked = bake_from(scene, settings, ReadOuts::default(), previous, |_| {
        ControlFlow::Continue(())
    })
    .expect("the bake");
    (baked, clock.elapsed().as_secs_f64())
}

/// A point light of range 20 at `position`.
pub fn light(name: &str, intensity: f32, colour: [f32; 3], position: DVec3) -> ExportLight {
    ExportLight {
        name: name.into(),
        kind: "point",
        colour,
        intensity,
        range: Some(20.0),
        cone: None,
        position,
        direction: DVec3::NEG_Y,
        layer: None,
    }
}
