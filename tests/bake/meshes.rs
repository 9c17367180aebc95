//! What a bake meshes: occluder-only meshes, the scene it cuts, element size and weak shots.

use crate::helpers::*;
use bevy_radiosity::bake::{BakeSettings, Baked};
use bevy_radiosity::io::gltf_export::from_scene;
use bevy_radiosity::io::gltf_import::load;
use std::path::PathBuf;

#[test]
fn an_occluder_only_mesh_blocks_light_but_gets_no_lightmap() {
    // The seams room; its pillar marked occluder-only in the glTF node's extras.
    let (scene, bulb) = room_with_seams();
    let mut export = from_scene(&scene, &[bulb]);
    let plain = load(&write_glb("occluder-plain", &export)).unwrap();
    let pillar = export
        .meshes
        .iter()
        .position(|m| m.node_name == "pillar")
        .unwrap();
    export.meshes[pillar].occluder_only = true;
    let flagged = load(&write_glb("occluder-flagged", &export)).unwrap();
    assert!(flagged.instances[pillar].occluder_only);
    assert!(!plain.instances[pillar].occluder_only);

    let settings = quick_settings();
    let (with, without) = (run(&plain, &settings, &[]), run(&flagged, &settings, &[]));
    assert_eq!(with.lightmaps.len(), without.lightmaps.len() + 1);
    assert!(without.lightmaps.iter().all(|l| l.instance != pillar));
    // The light is solved the same: the pillar still shadows and reflects, so every other
    // lightmap is identical.
    for lightmap in &without.lightmaps {
        let twin = with
            .lightmaps
            .iter()
            .find(|l| l.instance == lightmap.instance)
            .unwrap();
        assert_eq!(lightmap.lightmap.texels, twin.lightmap.texels);
    }
    // And the shipped glb keeps the pillar, flagged, without TEXCOORD_1.
    let files = bevy_radiosity::io::output::render_bake_files(
        &flagged,
        &without,
        &settings,
        Default::default(),
    )
    .unwrap();
    let dir = temp_dir("occluder-out");
    bevy_radiosity::io::output::write_bake_files(&dir, &files).unwrap();
    let shipped = load(&dir.join("lightmapped.glb")).unwrap();
    let kept = shipped
        .instances
        .iter()
        .find(|i| i.node_name == "pillar")
        .unwrap();
    assert!(kept.occluder_only && kept.primitives.iter().all(|p| p.uv1.is_none()));
}

#[test]
fn the_radiosity_scene_a_bake_reports_cuts_into_that_bakes_own_mesh() {
    // Tools that measure a bake's mesh (the adaptive_refinement example's per-probe element
    // areas) cut `radiosity_scene` themselves: it must be the scene the bake cut.
    let scene = import(
        "radiosity-scene",
        &bevy_radiosity::scenes::cornell::cornell_box(),
        &[],
    );
    for per_edge in [1, 3] {
        let mut settings = quick_settings();
        settings.subdivision.elements_per_patch_edge = per_edge;
        let baked = run(&scene, &settings, &[]);
        let surfaces = bevy_radiosity::bake::radiosity_scene(&scene, &settings);
        let mesh = bevy_radiosity::core::patches::Discretization::uniform(
            &surfaces,
            &settings.subdivision,
        )
        .unwrap();
        assert_eq!(surfaces.surfaces.len(), baked.report.surfaces);
        assert_eq!(mesh.patches.len(), baked.report.patches);
        assert_eq!(mesh.elements.len(), baked.report.elements);
        // The triangles of the box's quads merge back into quads: fewer surfaces than triangles.
        let triangles: usize = scene
            .instances
            .iter()
            .flat_map(|i| &i.primitives)
            .map(|p| p.indices.len() / 3)
            .sum();
        assert!(surfaces.surfaces.len() < triangles, "{triangles} triangles");
    }
}

/// √(Σ (a − b)² / Σ b²) over the texels both bakes cover, channels summed.
fn lightmaps_apart(a: &Baked, b: &Baked) -> f64 {
    let (mut apart, mut norm) = (0.0, 0.0);
    for (x, y) in a.lightmaps.iter().zip(&b.lightmaps) {
        for (((p, q), cp), cq) in x
            .lightmap
            .texels
            .iter()
            .zip(&y.lightmap.texels)
            .zip(&x.lightmap.covered)
            .zip(&y.lightmap.covered)
        {
            if *cp && *cq {
                apart += (p.element_sum() - q.element_sum()).powi(2);
                norm += q.element_sum().powi(2);
            }
        }
    }
    (apart / norm).sqrt()
}

#[test]
fn finer_elements_raise_the_weak_shot_floor_so_their_noise_falls() {
    // Four elements per patch edge, the default solver: two solver seeds land apart by the
    // form-factor noise of each. Weak shots at the default floor (an eighth of the frequency)
    // leave the finer elements noisier than the default mesh; the floor raised by (4/2)² cuts
    // that noise.
    let scene =
        load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/cornell_box.glb")).unwrap();
    let spread = |per_edge: usize, follow: bool| {
        // The field alone: the solver's noise is what is measured.
        let mut settings = BakeSettings {
            weak_shots_follow_elements: follow,
            final_gather_rays: 0,
            ..BakeSettings::default()
        };
        settings.subdivision.elements_per_patch_edge = per_edge;
        // The metre's patches: the small-scene floor of elements would shrink them and raise
        // the weak-shot floor on its own ([`bevy_radiosity::bake::budget`]).
        settings.subdivision.patch_size = Some(0.25);
        let first = run(&scene, &settings, &[]);
        settings.solver.seed += 1;
        let second = run(&scene, &settings, &[]);
        (
            first.report.weak_shot_resolution,
            lightmaps_apart(&first, &second) / 2f64.sqrt(),
        )
    };
    let (default_floor, default_noise) = spread(2, true);
    let (fixed_floor, fixed_noise) = spread(4, false);
    let (raised_floor, raised_noise) = spread(4, true);
    println!(
        "noise per bake: 2 per edge {:.3}% (floor {default_floor}), 4 per edge {:.3}% (floor \
         {fixed_floor}), raised {:.3}% (floor {raised_floor})",
        100.0 * default_noise,
        100.0 * fixed_noise,
        100.0 * raised_noise
    );
    assert_eq!(default_floor, 0.125);
    assert_eq!(fixed_floor, 0.125);
    assert_eq!(raised_floor, 0.5);
    assert!(fixed_noise > default_noise);
    assert!(raised_noise < 0.6 * fixed_noise);
    assert!(raised_noise < default_noise);
}
