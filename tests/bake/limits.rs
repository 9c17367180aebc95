//! Sizes checked before they are allocated: the memory limit, a scene in the wrong units, the
//! atlas size.

use bevy_radiosity::bake::budget::DEFAULT_MIN_ELEMENTS;
use bevy_radiosity::bake::{BakeError, BakeSettings, Probe, bake};
use bevy_radiosity::io::gltf_import::load;
use glam::{DMat4, DVec3};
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

/// The bundled box with every instance under a node scaled by `scale`.
fn scaled_cornell_box(scale: f64) -> bevy_radiosity::io::gltf_import::ImportedScene {
    let mut scene = cornell_box();
    for instance in &mut scene.instances {
        instance.world_from_local =
            DMat4::from_scale(DVec3::splat(scale)) * instance.world_from_local;
    }
    scene
}

#[test]
fn a_patch_size_given_in_the_wrong_units_is_refused_by_its_estimate_not_by_the_kernel() {
    // The bundled box ×1000 (a millimetre scene) with a patch size given in metres: its walls
    // would be cut into some 10^8 elements.
    let scene = scaled_cornell_box(1000.0);
    let mut settings = BakeSettings {
        memory_limit: Some(16 << 30),
        ..BakeSettings::default()
    };
    settings.subdivision.patch_size = Some(0.25);
    match bake(&scene, &settings, &[], |_| ControlFlow::Continue(())) {
        Err(BakeError::Memory { elements, .. }) => assert!(elements > 10_000_000, "{elements}"),
        Err(other) => panic!("{other}"),
        Ok(_) => panic!("a bake of 10^8 elements fit in 16 GiB"),
    }
}

#[test]
fn the_box_in_millimetres_or_kilometres_bakes_by_default_as_it_does_in_metres() {
    // Probes on the floor, the ceiling and the side walls, in metres.
    let mut probes = Vec::new();
    for i in 1..6 {
        for j in 1..6 {
            let (u, w) = (0.09 * i as f64, 0.09 * j as f64);
            probes.push((DVec3::new(u, 0.0, w), DVec3::Y));
            probes.push((DVec3::new(u, 0.5488, w), -DVec3::Y));
            probes.push((DVec3::new(0.0, u, w), DVec3::X));
        }
    }
    let bake_at = |scale: f64, min_elements: u64| {
        let points: Vec<Probe> = probes
            .iter()
            .map(|&(p, n)| Probe { p: p * scale, n })
            .collect();
        // The field alone: the default gather's noise is seeded by position, and positions
        // differ with the units.
        run(
            &scaled_cornell_box(scale),
            &BakeSettings {
                final_gather_rays: 0,
                min_elements,
                ..BakeSettings::default()
            },
            &points,
        )
    };
    // At the unit's patches (648 elements) and at the default floor of elements (2,060).
    for (min_elements, rms_bound, largest_bound) in
        [(0, 0.01, 0.05), (DEFAULT_MIN_ELEMENTS, 0.02, 0.15)]
    {
        let metres = bake_at(1.0, min_elements);
        let values: Vec<f64> = metres
            .probes
            .iter()
            .map(|p| p.irradiance.map_or(0.0, |e| e.element_sum()))
            .collect();
        let mean = values.iter().sum::<f64>() / values.len() as f64;
        assert!(mean > 0.0);
        for scale in [1e3, 1e-3] {
            let scaled = bake_at(scale, min_elements);
            let (a, b) = (&scaled.report, &metres.report);
            assert_eq!(a.unit_scale, scale);
            assert!(
                (a.texels_per_unit as f64 * scale / b.texels_per_unit as f64 - 1.0).abs() < 1e-6
            );
            assert_eq!((a.texels, a.elements), (b.texels, b.elements), "{scale}");
            // The same bake up to rounding; what rounding can still change is the default solver's
            // noise (a weak shot one resolution level up or down, a near tie between two patches'
            // power broken the other way, and every later shot with it), about 1–2% at a probe and
            // 4.7% at one a centimetre from a block's foot, on the narrow pieces the contact cuts
            // leave there: at the unit's patches the probes' RMS difference stays within 1% and the
            // largest within 5%. The floor's finer mesh shoots 2,216 weak shots where the unit's
            // shoots 690, and its sequence parts sooner: 0.45% and 1.17% RMS, 3.1% and 9.6% at
            // most, for ×1000 and ×0.001 (two seeds of the box with a bulb at the floor are 0.71–0.79% apart on
            // the mean texel, tests/bake/rebake.rs).
            let (mut square, mut largest) = (0.0f64, 0.0f64);
            for ((p, q), v) in scaled.probes.iter().zip(&metres.probes).zip(&values) {
                assert_eq!(p.surface, q.surface, "{scale}: {:?}", q.p);
                // Irradiance is per unit area of the scene's units: the same radiance over a
                // millimetre's area is the same irradiance.
                let e = p.irradiance.map_or(0.0, |e| e.element_sum());
                let difference = (e - v).abs() / v.max(mean);
                square += difference * difference;
                largest = largest.max(difference);
            }
            let rms = (square / values.len() as f64).sqrt();
            eprintln!(
                "floor {min_elements}, ×{scale}: probes apart by {rms:.4} RMS, {largest:.4} at most"
            );
            assert!(
                rms <= rms_bound && largest <= largest_bound,
                "{scale}: RMS {rms:.4}, largest {largest:.4}"
            );
        }
    }
}

#[test]
fn every_atlas_stays_within_the_largest_size_and_the_report_says_where_density_fell() {
    // Ten times the box at 64 texels a unit: more texels than 128² a side hold.
    let scene = scaled_cornell_box(10.0);
    let settings = BakeSettings {
        texels_per_unit: Some(64.0),
        max_atlas_size: 128,
        ..BakeSettings::default()
    };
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
