//! Sizes checked before they are allocated: the memory limit, a scene in the wrong units, the
//! atlas size.

use bevy_radiosity::bake::{BakeError, BakeSettings, bake};
use bevy_radiosity::io::gltf_import::load;
use glam::DMat4;
use std::ops::ControlFlow;

use crate::helpers::*;

fn cornell_box() -> bevy_radiosity::io::gltf_import::ImportedScene {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/cornell_box.glb");
    load(&path).unwrap()
}

#[test]
fn a_memory_limit_far_below_the_bakes_need_fails_fast_naming_the_counts_and_writes_nothing() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/cornell_box.glb");
    let out = temp_dir("memory-limit").join("out");
    let (code, stdout, stderr) = radiosity(&[
        "bake",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--memory-limit",
        "1MiB",
        "--quiet",
    ]);
    assert_ne!(code, 0);
    assert!(stdout.is_empty(), "{stdout}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    for part in [
        "memory limit of 1.0 MiB",
        "elements",
        "texels",
        "nothing was written",
    ] {
        assert!(stderr.contains(part), "{part}: {stderr}");
    }
    assert!(!out.exists(), "the bake wrote {}", out.display());
    // A bad size is refused by the parser, with the form it wants.
    let (code, _, stderr) = radiosity(&[
        "bake",
        path.to_str().unwrap(),
        "--out",
        "x",
        "--memory-limit",
        "lots",
    ]);
    assert_ne!(code, 0);
    assert!(stderr.contains("512MiB"), "{stderr}");
}

#[test]
fn a_scene_in_the_wrong_units_is_refused_by_its_estimate_not_by_the_kernel() {
    // The bundled box under one node scaled ×1000 (a millimetre scene): at the defaults' 0.25
    // unit patches its walls would be cut into some 10^8 elements.
    let mut scene = cornell_box();
    for instance in &mut scene.instances {
        instance.world_from_local =
            DMat4::from_scale(glam::DVec3::splat(1000.0)) * instance.world_from_local;
    }
    let settings = BakeSettings {
        memory_limit: Some(16 << 30),
        ..BakeSettings::default()
    };
    match bake(&scene, &settings, &[], |_| ControlFlow::Continue(())) {
        Err(BakeError::Memory { elements, .. }) => assert!(elements > 10_000_000, "{elements}"),
        Err(other) => panic!("{other}"),
        Ok(_) => panic!("a bake of 10^8 elements fit in 16 GiB"),
    }
}

#[test]
fn every_atlas_stays_within_the_largest_size_and_the_report_says_where_density_fell() {
    let mut scene = cornell_box();
    for instance in &mut scene.instances {
        instance.world_from_local =
            DMat4::from_scale(glam::DVec3::splat(10.0)) * instance.world_from_local;
    }
    let mut settings = BakeSettings {
        max_atlas_size: 128,
        ..BakeSettings::default()
    };
    // Patches to match the scale, so that only the texels are too many.
    settings.subdivision.patch_size = 2.5;
    let baked = run(&scene, &settings, &[]);
    for lightmap in &baked.lightmaps {
        assert!(lightmap.lightmap.width <= 128 && lightmap.lightmap.height <= 128);
    }
    assert!(!baked.report.warnings.is_empty());
    assert!(
        baked
            .report
            .warnings
            .iter()
            .all(|w| w.contains("--max-atlas-size 128"))
    );
    assert!(baked.report.memory_estimate_bytes > 0);
    assert!(baked.report.memory_estimate_bytes <= baked.report.memory_limit_bytes);
}
