//! Energy-delta re-bakes: a bake of an edited scene that resumes from the kept state of the
//! first bake, shooting only the change of light, against a fresh bake of the edited scene.

use crate::helpers::*;
use bevy_radiosity::bake::{BakeSettings, BakeState, Baked, ReadOuts, bake_from};
use bevy_radiosity::core::scene::Scene;
use bevy_radiosity::io::gltf_export::ExportLight;
use bevy_radiosity::io::gltf_import::ImportedScene;
use glam::DVec3;
use std::ops::ControlFlow;

/// The Cornell box (its ceiling panel one light) with a point light in front of the tall block,
/// a second light of another colour.
fn scene() -> Scene {
    bevy_radiosity::scenes::cornell::cornell_box()
}

pub(crate) fn bulb(intensity: f32, colour: [f32; 3], position: DVec3) -> ExportLight {
    ExportLight {
        name: "bulb".into(),
        kind: "point",
        colour,
        intensity,
        range: Some(10.0),
        cone: None,
        position,
        direction: DVec3::NEG_Y,
        layer: None,
    }
}

pub(crate) const BULB_AT: DVec3 = DVec3::new(0.15, 0.4, 0.15);

fn bake_it(imported: &ImportedScene, previous: Option<&BakeState>) -> Baked {
    bake_from(
        imported,
        &BakeSettings::default(),
        ReadOuts::default(),
        previous,
        |_| ControlFlow::Continue(()),
    )
    .unwrap()
}

/// A re-bake against a fresh bake of the edited scene (see [`difference`]), and the worst
/// texel between the fresh bake and one with another seed.
struct Difference {
    mean: f64,
    worst: f64,
    seed_worst: f64,
}

/// Bakes `before`, then `after` twice: resumed from the first bake's state, and fresh. Returns
/// how the resumed bake differs from the fresh one.
fn rebake_against_fresh(name: &str, before: &[ExportLight], after: &[ExportLight]) -> Difference {
    let scene = scene();
    let first = bake_it(&import(&format!("{name}-before"), &scene, before), None);
    let state = first.state.clone().expect("a uniform mesh keeps its state");
    let edited = import(&format!("{name}-after"), &scene, after);
    let resumed = bake_it(&edited, Some(&state));
    assert!(
        resumed.report.resumed_from_state,
        "{:?}",
        resumed.report.full_bake_reason
    );
    assert!(
        resumed.report.energy_relative_error < 1e-9,
        "{:?}",
        resumed.report.energy
    );
    let fresh = bake_it(&edited, None);
    assert!(!fresh.report.resumed_from_state);
    let (mean, worst) = fresh.texel_difference(&resumed);
    // Two fresh bakes differ too, by their form factors' noise: another seed's bake is the
    // yardstick for the worst texel.
    let mut other_seed = BakeSettings::default();
    other_seed.solver.seed ^= 0x5eed;
    let reseeded =
        bevy_radiosity::bake::bake(&edited, &other_seed, &[], |_| ControlFlow::Continue(()))
            .unwrap();
    let (seed_mean, seed_worst) = fresh.texel_difference(&reseeded);
    eprintln!(
        "{name}: against a fresh bake, mean {:.3}% worst {:.2}% (another seed's fresh bake: \
         {:.3}%, {:.2}%); shots {} resumed against {} fresh",
        100.0 * mean,
        100.0 * worst,
        100.0 * seed_mean,
        100.0 * seed_worst,
        resumed.report.shots,
        fresh.report.shots
    );
    Difference {
        mean,
        worst,
        seed_worst,
    }
}

#[test]
fn a_light_made_twice_as_bright_rebakes_to_the_fresh_bake_within_half_a_percent() {
    let before = [bulb(0.5, [1.0, 0.9, 0.8], BULB_AT)];
    let after = [bulb(1.0, [1.0, 0.9, 0.8], BULB_AT)];
    let d = rebake_against_fresh("twice", &before, &after);
    assert!(
        d.mean < 0.005 && d.worst < 2.0 * d.seed_worst,
        "{:?}",
        (d.mean, d.worst, d.seed_worst)
    );
}

#[test]
fn a_recoloured_and_a_moved_light_rebake_to_the_fresh_bake_within_one_percent() {
    let before = [bulb(0.5, [1.0, 0.9, 0.8], BULB_AT)];
    let recoloured = [bulb(0.5, [0.3, 0.6, 1.0], BULB_AT)];
    let d = rebake_against_fresh("recoloured", &before, &recoloured);
    assert!(
        d.mean < 0.01 && d.worst < 2.0 * d.seed_worst,
        "{:?}",
        (d.mean, d.worst, d.seed_worst)
    );
    // Moved: the old light's contribution is taken back (negative power), the new one's added.
    let moved = [bulb(0.5, [1.0, 0.9, 0.8], DVec3::new(0.42, 0.25, 0.12))];
    let d = rebake_against_fresh("moved", &before, &moved);
    assert!(
        d.mean < 0.01 && d.worst < 2.0 * d.seed_worst,
        "{:?}",
        (d.mean, d.worst, d.seed_worst)
    );
}

#[test]
fn a_wall_of_another_colour_rebakes_to_the_fresh_bake() {
    // The red wall made blue: its reflected light, (ρ' − ρ) H, becomes unshot, signed per
    // channel.
    let lights = [bulb(0.5, [1.0, 0.9, 0.8], BULB_AT)];
    let scene = scene();
    let first = bake_it(&import("albedo-before", &scene, &lights), None);
    let mut blue = scene.clone();
    for s in &mut blue.surfaces {
        if s.name.starts_with("red_wall") {
            s.albedo = DVec3::new(0.05, 0.1, 0.6);
        }
    }
    let edited = import("albedo-after", &blue, &lights);
    let resumed = bake_it(&edited, first.state.as_ref());
    assert!(
        resumed.report.resumed_from_state,
        "{:?}",
        resumed.report.full_bake_reason
    );
    assert!(resumed.report.energy_relative_error < 1e-9);
    let fresh = bake_it(&edited, None);
    let (mean, worst) = fresh.texel_difference(&resumed);
    eprintln!(
        "albedo: mean {:.3}%, worst {:.2}%",
        100.0 * mean,
        100.0 * worst
    );
    assert!(mean < 0.01, "{mean}");
}

#[test]
fn a_light_switched_off_or_a_long_chain_of_resumes_bakes_afresh_and_says_why() {
    let scene = scene();
    let lit = import("off-before", &scene, &[bulb(0.5, [1.0; 3], BULB_AT)]);
    let first = bake_it(&lit, None);
    let mut dark = scene.clone();
    for s in &mut dark.surfaces {
        s.emission = DVec3::ZERO;
    }
    let off = import("off-after", &dark, &[bulb(0.0, [1.0; 3], BULB_AT)]);
    let baked = bake_it(&off, first.state.as_ref());
    assert!(!baked.report.resumed_from_state);
    let reason = baked.report.full_bake_reason.clone().unwrap();
    assert!(reason.contains("emitted power fell"), "{reason}");
    // A state resumed many times in a row: its noise piles up, so the next bake is fresh.
    let mut tired = first.state.clone().unwrap();
    tired.resumes = 8;
    let baked = bake_it(&lit, Some(&tired));
    assert!(!baked.report.resumed_from_state);
    assert!(
        baked
            .report
            .full_bake_reason
            .unwrap()
            .contains("resumed 8 times")
    );
    // And a resumed bake's state counts one more resume.
    let resumed = bake_it(&lit, first.state.as_ref());
    assert!(resumed.report.resumed_from_state);
    assert_eq!(resumed.state.unwrap().resumes, 1);
}

#[test]
fn an_edited_mesh_bakes_afresh_and_says_why() {
    let scene = scene();
    let first = bake_it(&import("mesh-before", &scene, &[]), None);
    let state = first.state.clone().unwrap();
    let mut moved = scene.clone();
    for v in &mut moved.surfaces[0].vertices {
        v.y -= 0.01;
    }
    let edited = import("mesh-after", &moved, &[]);
    let baked = bake_it(&edited, Some(&state));
    assert!(!baked.report.resumed_from_state);
    let reason = baked.report.full_bake_reason.clone().unwrap();
    assert!(reason.contains("element mesh differs"), "{reason}");
    // A full bake: the same files as without a state.
    let fresh = bake_it(&edited, None);
    assert_eq!(fresh.texel_difference(&baked), (0.0, 0.0));
}

#[test]
fn the_cli_rebakes_a_folder_from_its_kept_state() {
    let scene = scene();
    let dir = temp_dir("rebake-cli");
    let write = |name: &str, lights: &[ExportLight]| {
        let path = dir.join(format!("{name}.glb"));
        std::fs::write(
            &path,
            bevy_radiosity::io::gltf_export::glb_bytes(
                &bevy_radiosity::io::gltf_export::from_scene(&scene, lights),
            ),
        )
        .unwrap();
        path
    };
    let before = write("before", &[bulb(0.5, [1.0, 1.0, 1.0], BULB_AT)]);
    let after = write("after", &[bulb(1.0, [1.0, 1.0, 1.0], BULB_AT)]);
    let out = dir.join("out");
    let (out_s, before_s, after_s) = (
        out.to_str().unwrap(),
        before.to_str().unwrap(),
        after.to_str().unwrap(),
    );
    let (code, _, stderr) = radiosity(&[
        "bake",
        before_s,
        "--out",
        out_s,
        "--quiet",
        "--final-gather",
        "0",
        "--lightmap-pages",
        "per-instance",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(out.join("bake_state.bin").exists());
    let (code, stdout, stderr) = radiosity(&["rebake", out_s, "--scene", after_s, "--quiet"]);
    assert_eq!(code, 0, "{stderr}");
    let report: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(report["resumed_from_state"], true, "{stdout}");
    // The first bake's settings: no final gather; its layout: a file per instance.
    assert_eq!(report["settings"]["final_gather_rays"], 0);
    let manifest: bevy_radiosity::io::output::Manifest =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    assert!(manifest.lightmaps.len() > 1);
    assert!(
        manifest
            .lightmaps
            .iter()
            .all(|e| e.uv_rect == [0.0, 0.0, 1.0, 1.0] && !e.file.contains("page_"))
    );
    // No state: a clear error, nothing written.
    let (code, _, stderr) = radiosity(&["rebake", dir.to_str().unwrap(), "--scene", after_s]);
    assert_ne!(code, 0);
    assert!(stderr.contains("bake_state.bin"), "{stderr}");
}
