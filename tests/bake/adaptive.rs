//! Adaptive refinement: continuity across seams, element budgets and reports, the final tolerance.

use crate::helpers::*;
use bevy_radiosity::bake::{BakeSettings, Probe};
use bevy_radiosity::io::gltf_import::load;
use glam::{DVec2, DVec3};
use std::path::PathBuf;

#[test]
fn adaptive_lightmaps_are_continuous_across_every_smooth_seam() {
    let (scene, bulb) = room_with_seams();
    // The pillar's facets really are 30° apart, within the smoothing angle.
    const { assert!(bevy_radiosity::core::field::SMOOTHING_ANGLE_DEGREES >= 30.0) };
    let imported = import("seams", &scene, &[bulb]);
    let mut settings = quick_settings();
    settings.texels_per_unit = Some(48.0);
    // Indirect mode: the bulb's direct light is left to the renderer, so the lightmap is the
    // element field alone (it is flat-shaded per facet in direct light, by design).
    settings.mode = bevy_radiosity::bake::BakeMode::Indirect;
    settings.refinement.mode = bevy_radiosity::core::refine::SubdivisionMode::Adaptive;
    settings.subdivision.elements_per_patch_edge = 1;
    // Probes on both sides of every crease of the pillar, a hair inside each facet.
    let mut probes = Vec::new();
    for surface in scene
        .surfaces
        .iter()
        .filter(|s| s.name.starts_with("pillar"))
    {
        let v = &surface.vertices;
        let n = surface.normal();
        for y in [0.1, 0.3, 0.5, 0.7, 0.9] {
            // The facet's start edge (k) and end edge (k + 1), at height y.
            let start = v[0] + (v[3] - v[0]) * y;
            let end = v[1] + (v[2] - v[1]) * y;
            let along = (end - start).normalize();
            probes.push(Probe {
                p: start + along * 1e-5,
                n,
            });
            probes.push(Probe {
                p: end - along * 1e-5,
                n,
            });
        }
    }
    let baked = run(&imported, &settings, &probes);
    // The irradiance the lightmap stores, read exactly at both sides of every crease.
    let sides = 12;
    for k in 0..sides {
        for j in 0..5 {
            let end = &baked.probes[(k * 5 + j) * 2 + 1];
            let next = &baked.probes[(((k + 1) % sides) * 5 + j) * 2];
            assert_ne!(end.surface, next.surface);
            let (a, b) = (
                end.irradiance.unwrap().element_sum(),
                next.irradiance.unwrap().element_sum(),
            );
            assert!((a - b).abs() <= 0.005 * a.max(b), "crease {k}: {a} vs {b}");
        }
    }
    let refined: usize = baked.report.refinement.iter().map(|p| p.split).sum();
    assert!(refined > 0, "{:?}", baked.report.refinement);
    assert!(baked.report.elements > baked.report.initial_elements);

    let (mut seams, mut floor_seams) = (0, 0);
    let mut worst = 0.0f64;
    for lm in &baked.lightmaps {
        let source = &imported.instances[lm.instance];
        // Every triangle edge by its world-space ends (either order), with its triangle's UVs
        // and normal.
        type Side = (DVec2, DVec2, DVec3);
        let mut edges: std::collections::HashMap<[[i64; 3]; 2], Vec<Side>> = Default::default();
        for (p, unwrapped) in lm.primitives.iter().enumerate() {
            let primitive = &source.primitives[p];
            for corners in unwrapped.indices.chunks_exact(3) {
                let world = |c: u32| {
                    source.world_position(primitive.positions[unwrapped.xref[c as usize] as usize])
                };
                let uv = |c: u32| DVec2::from(unwrapped.uv1[c as usize].map(f64::from));
                let normal = (world(corners[1]) - world(corners[0]))
                    .cross(world(corners[2]) - world(corners[0]))
                    .normalize();
                for k in 0..3 {
                    let (a, b) = (corners[k], corners[(k + 1) % 3]);
                    let key = |p: DVec3| (p * 1e5).round().as_i64vec3().to_array();
                    let (ka, kb) = (key(world(a)), key(world(b)));
                    let (entry, side) = if ka < kb {
                        ([ka, kb], (uv(a), uv(b), normal))
                    } else {
                        ([kb, ka], (uv(b), uv(a), normal))
                    };
                    edges.entry(entry).or_default().push(side);
                }
            }
        }
        for sides in edges.values() {
            let [(a1, b1, n1), (a2, b2, n2)] = sides[..] else {
                continue;
            };
            let seam = (a1 - a2).length() > 1e-6 || (b1 - b2).length() > 1e-6;
            let smooth = bevy_radiosity::core::field::SMOOTHING_ANGLE_DEGREES
                .to_radians()
                .cos();
            if !seam || n1.dot(n2) < smooth {
                continue;
            }
            seams += 1;
            if source.node_name == "floor" {
                floor_seams += 1;
            }
            for t in [0.2, 0.35, 0.5, 0.65, 0.8] {
                let one = lm.lightmap.sample(a1.lerp(b1, t)).element_sum();
                let two = lm.lightmap.sample(a2.lerp(b2, t)).element_sum();
                let jump = (one - two).abs() / one.max(two).max(1e-12);
                worst = worst.max(jump);
            }
        }
    }
    // The floor's seam and the pillar's creases between charts (xatlas keeps some facets
    // together in one chart: those edges are no seam).
    assert!(seams >= 3, "{seams} seams");
    assert!(floor_seams >= 1, "the floor's two surfaces meet at a seam");
    // Both sides read texels half a texel or so inside their own chart: what differs is the
    // field's change over about a texel, not a step (a smoothing angle of exactly 30° missed
    // some of the pillar's 30° creases through f32 rounding, and those jumped by most of their
    // value).
    eprintln!("{seams} seams, largest relative jump {worst:.4}");
    assert!(
        worst < 0.01,
        "largest relative jump across a seam: {worst:.4}"
    );
}

#[test]
fn an_adaptive_bake_reports_both_element_counts_and_keeps_its_budget() {
    let scene = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/cornell_box.glb");
    let dir = temp_dir("adaptive-cli");
    let report = dir.join("report.json");
    let (code, _, stderr) = radiosity(&[
        "bake",
        scene.to_str().unwrap(),
        "--out",
        dir.join("out").to_str().unwrap(),
        "--converge",
        "1e-2",
        "--elements-per-patch",
        "1",
        "--subdivision",
        "adaptive",
        "--max-elements",
        "600",
        // Uncut, so that elements straddle the blocks' feet and the contact pass has work.
        "--no-contact-cuts",
        "--report",
        report.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    assert_eq!(r["subdivision"], "adaptive");
    let (elements, initial) = (
        r["elements"].as_u64().unwrap(),
        r["initial_elements"].as_u64().unwrap(),
    );
    assert!(
        initial < elements && elements <= 600,
        "{initial} → {elements}"
    );
    // A uniform mesh as fine as the finest element would need more.
    assert!(r["uniform_equivalent_elements"].as_u64().unwrap() > elements);
    let passes = r["refinement"].as_array().unwrap();
    assert!(passes.iter().any(|p| p["contact"].as_u64().unwrap() > 0));
    assert!(passes.iter().any(|p| p["gradient"].as_u64().unwrap() > 0));
    // The floor inside each block (the blocks have no bottom) is sealed.
    assert!(r["skipped"]["sealed_elements"].as_u64().unwrap() > 0);
    // The weak-shot floor follows the finest elements: 1 · 2^depth to a patch edge, depth
    // from the uniform equivalent (initial · 4^depth), floor min(1, 0.125 (n/2)²).
    let depth = (r["uniform_equivalent_elements"].as_u64().unwrap() / initial).ilog(4);
    let per_edge = 2f64.powi(depth as i32);
    assert_eq!(
        r["weak_shot_resolution"].as_f64().unwrap(),
        (0.125 * (per_edge / 2.0).powi(2)).clamp(0.125, 1.0),
        "depth {depth}"
    );

    // Direct light from the elements, shooters refined with them: the direct criterion marks,
    // and the books still balance with patches split mid-bake. The floor kept as given.
    let (code, _, stderr) = radiosity(&[
        "bake",
        scene.to_str().unwrap(),
        "--out",
        dir.join("out-elements").to_str().unwrap(),
        "--converge",
        "1e-2",
        "--elements-per-patch",
        "1",
        "--subdivision",
        "adaptive",
        "--max-elements",
        "600",
        "--patch-splits",
        "1",
        "--direct-light",
        "elements",
        "--fixed-weak-shots",
        "--report",
        report.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    assert!(r["elements"].as_u64().unwrap() <= 600);
    assert_eq!(r["weak_shot_resolution"].as_f64().unwrap(), 0.125);
    let passes = r["refinement"].as_array().unwrap();
    assert!(passes.iter().any(|p| p["direct"].as_u64().unwrap() > 0));
    assert!(
        r["energy_relative_error"].as_f64().unwrap() < 1e-9,
        "{}",
        r["energy"]
    );
}

#[test]
fn an_adaptive_bake_that_stops_refining_early_converges_to_the_final_tolerance() {
    // Passes that will be refined again solve to ten times the tolerance. With a threshold only
    // the first marks pass, refinement stops with passes to spare: that loose solve must be
    // finished, not returned (it left such bakes about 1% too dark).
    let scene =
        load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/cornell_box.glb")).unwrap();
    let mut settings = BakeSettings::default();
    settings.refinement.mode = bevy_radiosity::core::refine::SubdivisionMode::Adaptive;
    settings.refinement.passes = 4;
    settings.refinement.gradient_threshold = 0.5;
    // Uncut at contacts: the elements this threshold stops refining were chosen on that mesh.
    settings.subdivision.cut_at_contacts = false;
    let baked = run(&scene, &settings, &[]);
    let solves = baked
        .report
        .refinement
        .iter()
        .filter(|p| p.shots > 0)
        .count();
    assert!(
        solves < settings.refinement.passes as usize,
        "refinement ran every pass ({solves}): the test needs it to stop early"
    );
    assert!(
        baked.report.unshot_fraction <= settings.solver.convergence,
        "unshot {} of the emitted power, tolerance {}",
        baked.report.unshot_fraction,
        settings.solver.convergence
    );
}
