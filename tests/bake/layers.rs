//! Per-light layers: the Cornell box's ceiling panel and a point light in front of the tall
//! block, each baked into its own layer on one element mesh and one set of shots.

use super::rebake::{BULB_AT, bulb};
use crate::helpers::*;
use bevy_radiosity::bake::{BakeSettings, Baked, LightLayers, bake, layers, reweigh};
use bevy_radiosity::io::gltf_import::ImportedScene;
use glam::DVec3;
use std::ops::ControlFlow;

fn bake_it(imported: &ImportedScene, settings: &BakeSettings) -> Baked {
    bake(imported, settings, &[], |_| ControlFlow::Continue(())).unwrap()
}

fn per_light() -> BakeSettings {
    BakeSettings {
        layers: LightLayers::PerLight,
        ..BakeSettings::default()
    }
}

#[test]
fn the_layers_at_weight_one_sum_to_the_single_layer_bake() {
    let scene = bevy_radiosity::scenes::cornell::cornell_box();
    let imported = import("layers-sum", &scene, &[bulb(0.5, [1.0, 0.9, 0.8], BULB_AT)]);
    let single = bake_it(&imported, &BakeSettings::default());
    let layered = bake_it(&imported, &per_light());
    let names: Vec<&str> = layered.layers.iter().map(|l| l.name.as_str()).collect();
    assert_eq!(layered.layers.len(), 2, "{names:?}");
    assert_eq!(layered.layers[1].lights, ["bulb"]);
    assert_eq!(layered.report.shots, single.report.shots);
    // The bake's own lightmaps, and the layers summed, against the bake without layers.
    let (mean, worst) = single.texel_difference(&layered);
    let (sum_mean, sum_worst) =
        single.texel_difference(&layered.at_layer_weights(&[DVec3::ONE; 2]));
    eprintln!(
        "single vs layered: mean {mean:e} worst {worst:e}; summed {sum_mean:e} {sum_worst:e}"
    );
    assert!(worst < 1e-4 && sum_worst < 1e-4, "{worst} {sum_worst}");
    // Each layer holds light of its own: the bulb's is a real share, and no texel is negative.
    for layer in &layered.layers {
        let total: f64 = layer
            .lightmaps
            .iter()
            .flat_map(|l| &l.texels)
            .map(|t| t.element_sum())
            .sum();
        assert!(total > 0.0, "{}", layer.name);
        assert!(
            layer
                .lightmaps
                .iter()
                .flat_map(|l| &l.texels)
                .all(|t| t.min_element() >= 0.0)
        );
    }
}

/// Per layer, its lightmaps (what a re-bake reads back from the layer files).
fn layer_maps(baked: &Baked) -> Vec<Vec<bevy_radiosity::bake::lightmap::Lightmap>> {
    baked.layers.iter().map(|l| l.lightmaps.clone()).collect()
}

#[test]
fn a_change_of_brightness_reweighs_the_layers_to_a_fresh_bake_of_the_lights_so_scaled() {
    let scene = bevy_radiosity::scenes::cornell::cornell_box();
    let colour = [1.0, 0.9, 0.8];
    let original = import("layers-weights", &scene, &[bulb(0.5, colour, BULB_AT)]);
    // The unit's patches (no floor of elements): at the floor's 2,060 elements two fresh bakes
    // of the box with a bulb are 0.71–0.79% apart on the mean texel (tests/bake/rebake.rs
    // prints them), more than the 0.5% asked of the reweighing, which is exact.
    let metre = |settings: BakeSettings| BakeSettings {
        min_elements: 0,
        ..settings
    };
    let layered = bake_it(&original, &metre(per_light()));
    let record = layered
        .layer_record
        .clone()
        .expect("a layered bake keeps its record");
    // The panel at half its radiance and the bulb twice as bright (and a little bluer).
    let mut dimmed = scene.clone();
    for s in &mut dimmed.surfaces {
        s.emission *= 0.5;
    }
    let edited = import(
        "layers-weights-fresh",
        &dimmed,
        &[bulb(1.0, [1.0, 0.9, 1.0], BULB_AT)],
    );
    let scales = layers::scales(&record, &edited).unwrap();
    let close = |a: DVec3, b: DVec3| (a - b).abs().max_element() < 1e-6;
    assert!(close(scales[0], DVec3::splat(0.5)), "{scales:?}");
    // glTF colours are sRGB: the bulb's factor is its linear intensity's.
    let bulb_scale = edited.lights[0].intensity / original.lights[0].intensity;
    assert!(
        close(scales[1], bulb_scale) && bulb_scale.x == 2.0,
        "{scales:?}"
    );
    let reweighed = reweigh(&edited, &record, &scales, &layer_maps(&layered)).unwrap();
    assert!(reweighed.report.reweighed_layers);
    // The reweighed lightmaps are the layers so weighted, texel for texel; its layers are the
    // baked ones, shown at those scales, and its record keeps the brightness as baked (a
    // second reweigh scales the layers as baked, not the first reweigh's).
    for (k, lightmap) in reweighed.lightmaps.iter().enumerate() {
        for (t, texel) in lightmap.lightmap.texels.iter().enumerate() {
            let want = layered.layers[0].lightmaps[k].texels[t] * scales[0]
                + layered.layers[1].lightmaps[k].texels[t] * scales[1];
            assert!((*texel - want).abs().max_element() <= 1e-12 * want.max_element().max(1.0));
        }
    }
    for (layer, baked) in reweighed.layers.iter().zip(&layered.layers) {
        assert_eq!(layer.lightmaps, baked.lightmaps);
    }
    assert_eq!(reweighed.layers[1].scale, scales[1]);
    let again = reweighed.layer_record.as_ref().unwrap();
    assert_eq!(layers::scales(again, &edited).unwrap(), scales);
    assert_eq!(
        reweighed.report.covered_texels,
        layered.report.covered_texels
    );
    // Against a fresh bake of the edited scene: within the noise of two fresh bakes.
    let fresh = bake_it(&edited, &metre(BakeSettings::default()));
    let (mean, worst) = fresh.texel_difference(&reweighed);
    let mut other_seed = metre(BakeSettings::default());
    other_seed.solver.seed ^= 0x5eed;
    let reseeded = bake_it(&edited, &other_seed);
    let (seed_mean, seed_worst) = fresh.texel_difference(&reseeded);
    eprintln!(
        "reweighed (0.5, 2): mean {:.3}% worst {:.2}% (another seed: {:.3}%, {:.2}%)",
        100.0 * mean,
        100.0 * worst,
        100.0 * seed_mean,
        100.0 * seed_worst
    );
    assert!(
        mean < 0.005 && worst < 2.0 * seed_worst,
        "{mean} {worst} {seed_worst}"
    );
    // A moved light, or a wall of another colour, is no change of brightness.
    let moved = import(
        "layers-moved",
        &scene,
        &[bulb(0.5, colour, BULB_AT + DVec3::X * 0.1)],
    );
    assert!(
        layers::scales(&record, &moved)
            .unwrap_err()
            .contains("moved")
    );
    let mut blue = scene.clone();
    for s in &mut blue.surfaces {
        if s.name.starts_with("red_wall") {
            s.albedo = DVec3::new(0.05, 0.1, 0.6);
        }
    }
    let recoloured = import("layers-albedo", &blue, &[bulb(0.5, colour, BULB_AT)]);
    assert!(layers::scales(&record, &recoloured).is_err());
}

#[test]
fn the_cli_writes_the_layers_and_rebakes_a_brighter_light_by_reweighing_them() {
    let scene = bevy_radiosity::scenes::cornell::cornell_box();
    let dir = temp_dir("layers-cli");
    let write = |name: &str, intensity: f32| {
        let path = dir.join(format!("{name}.glb"));
        let export = bevy_radiosity::io::gltf_export::from_scene(
            &scene,
            &[bulb(intensity, [1.0, 0.9, 0.8], BULB_AT)],
        );
        std::fs::write(&path, bevy_radiosity::io::gltf_export::glb_bytes(&export)).unwrap();
        path
    };
    let (before, after) = (write("before", 0.5), write("after", 1.5));
    let out = dir.join("out");
    let out_s = out.to_str().unwrap();
    let (code, _, stderr) = radiosity(&[
        "bake",
        before.to_str().unwrap(),
        "--out",
        out_s,
        "--quiet",
        "--layers",
        "per-light",
        "--converge",
        "1e-2",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let manifest: bevy_radiosity::io::output::Manifest =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest.layers.len(), 2);
    assert_eq!(manifest.layers[1].lights, ["bulb"]);
    assert!(!out.join("bake_state.bin").exists());
    assert!(out.join(layers::LAYER_RECORD_FILE).exists());
    // Each layer has one file per lightmap (a page laid out like the lightmaps'), and the
    // lightmaps are their sum (to RGB9E5's step).
    let read = |manifest: &bevy_radiosity::io::output::Manifest, files: Vec<String>| {
        bevy_radiosity::io::output::read_entry_lightmaps(&out, &manifest.lightmaps, &files).unwrap()
    };
    let lightmaps = |m: &bevy_radiosity::io::output::Manifest| {
        read(m, m.lightmaps.iter().map(|e| e.file.clone()).collect())
    };
    let layer =
        |m: &bevy_radiosity::io::output::Manifest, l: usize| read(m, m.layers[l].files.clone());
    let parts: Vec<_> = (0..2).map(|l| layer(&manifest, l)).collect();
    for (k, whole) in lightmaps(&manifest).iter().enumerate() {
        for (t, texel) in whole.texels.iter().enumerate() {
            let sum: DVec3 = parts.iter().map(|p| p[k].texels[t]).sum();
            let step = bevy_radiosity::io::rgb9e5::rgb9e5_tolerance(*texel);
            assert!(
                (*texel - sum).abs().max_element() <= 4.0 * step,
                "{texel} {sum}"
            );
        }
    }
    let bulb_layer = || -> Vec<DVec3> {
        let bulb = std::fs::read(out.join(&manifest.layers[1].files[0])).unwrap();
        bevy_radiosity::io::ktx2::read_ktx2(&bulb).unwrap().texels
    };
    let bulb_before = bulb_layer();
    let (code, stdout, stderr) = radiosity(&[
        "rebake",
        out_s,
        "--scene",
        after.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let report: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(report["reweighed_layers"], true, "{stdout}");
    assert_eq!(report["seconds"]["solve"], 0.0, "{stdout}");
    // The bulb's layer file is as baked, shown at three times (the manifest's scale); the
    // lightmaps hold the panel's layer and three times the bulb's.
    assert_eq!(bulb_layer(), bulb_before);
    let rebaked: bevy_radiosity::io::output::Manifest =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(rebaked.layers[0].scale, [1.0; 3]);
    for c in rebaked.layers[1].scale {
        assert!((c - 3.0).abs() < 1e-5, "{:?}", rebaked.layers[1].scale);
    }
    let (panel, bulb) = (layer(&rebaked, 0), layer(&rebaked, 1));
    for (k, whole) in lightmaps(&rebaked).iter().enumerate() {
        for t in 0..whole.texels.len() {
            let want = panel[k].texels[t] + bulb[k].texels[t] * 3.0;
            let step = bevy_radiosity::io::rgb9e5::rgb9e5_tolerance(want);
            assert!((whole.texels[t] - want).abs().max_element() <= 8.0 * step);
        }
    }
    // A bake without layers into the same folder leaves no layer behind to ship.
    let (code, _, stderr) = radiosity(&[
        "bake",
        before.to_str().unwrap(),
        "--out",
        out_s,
        "--quiet",
        "--converge",
        "1e-2",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(!out.join("layers").exists());
    assert!(!out.join(layers::LAYER_RECORD_FILE).exists());
}

#[test]
fn a_scene_lit_by_one_panel_has_one_layer_equal_to_the_bake_and_the_cache_is_refused() {
    let scene = bevy_radiosity::scenes::cornell::cornell_box();
    let imported = import("layers-one", &scene, &[]);
    let layered = bake_it(&imported, &per_light());
    assert_eq!(layered.layers.len(), 1);
    for (whole, layer) in layered.lightmaps.iter().zip(&layered.layers[0].lightmaps) {
        assert_eq!(whole.lightmap.texels, layer.texels);
    }
    let mut cache = per_light();
    cache.final_gather_scope = bevy_radiosity::bake::GatherScope::Cache;
    let refused = bake(&imported, &cache, &[], |_| ControlFlow::Continue(()));
    assert!(
        refused
            .err()
            .unwrap()
            .to_string()
            .contains("irradiance cache")
    );
}

#[test]
fn sources_of_one_group_share_a_layer_named_after_it() {
    // Two bulbs and the ceiling panel, all in the group "room", each through its node's glTF
    // extras.
    let scene = bevy_radiosity::scenes::cornell::cornell_box();
    let lights = [
        bevy_radiosity::io::gltf_export::ExportLight {
            layer: Some("room".into()),
            ..bulb(0.5, [1.0, 0.9, 0.8], BULB_AT)
        },
        bevy_radiosity::io::gltf_export::ExportLight {
            name: "bulb_b".into(),
            layer: Some("room".into()),
            ..bulb(0.3, [0.3, 0.5, 1.0], BULB_AT + DVec3::X * 0.2)
        },
    ];
    let mut export = bevy_radiosity::io::gltf_export::from_scene(&scene, &lights);
    for mesh in &mut export.meshes {
        if mesh.node_name.starts_with("light") {
            mesh.light_layer = Some("room".into());
        }
    }
    let mut imported =
        bevy_radiosity::io::gltf_import::load(&write_glb("layers-group", &export)).unwrap();
    let panel = imported
        .instances
        .iter()
        .find(|i| i.node_name.starts_with("light"))
        .unwrap();
    assert_eq!(
        panel.light_layer.as_deref(),
        Some("room"),
        "read from the extras"
    );
    assert!(
        imported
            .lights
            .iter()
            .all(|l| l.layer.as_deref() == Some("room"))
    );
    let single = bake_it(&imported, &BakeSettings::default());
    let grouped = bake_it(&imported, &per_light());
    assert_eq!(grouped.layers.len(), 1);
    let room = &grouped.layers[0];
    assert_eq!(room.name, "room");
    assert_eq!(room.lights, ["bulb", "bulb_b"]);
    assert_eq!(room.emissive_nodes.len(), 1);
    let (_, worst) = single.texel_difference(&grouped);
    assert!(worst < 1e-4, "{worst}");
    // The lightmapped scene a bake writes keeps the groups, of lights and of meshes.
    let written = bevy_radiosity::io::output::export_scene(&imported, &grouped).unwrap();
    let back =
        bevy_radiosity::io::gltf_import::load(&write_glb("layers-group-back", &written)).unwrap();
    assert!(
        back.lights
            .iter()
            .all(|l| l.layer.as_deref() == Some("room"))
    );
    assert!(
        back.instances
            .iter()
            .filter(|i| i.node_name.starts_with("light"))
            .all(|i| i.light_layer.as_deref() == Some("room"))
    );
    // Without the bulbs' group: the room (the panel), then each bulb; a regrouped scene is
    // no change of brightness.
    for light in &mut imported.lights {
        light.layer = None;
    }
    let record = grouped.layer_record.as_ref().unwrap();
    assert!(layers::scales(record, &imported).is_err());
    let apart = bake_it(&imported, &per_light());
    let names: Vec<&str> = apart.layers.iter().map(|l| l.name.as_str()).collect();
    assert_eq!(names, ["room", "bulb", "bulb_b"]);
}
