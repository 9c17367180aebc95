//! Lightmap texels and probes against closed forms: direct light, penumbra, point light, a box.

use crate::helpers::*;
use bevy_radiosity::bake::{BakeReport, BakeSettings, Baked, DirectLighting, GatherScope, Probe};
use bevy_radiosity::core::scene::{Scene, Surface};
use bevy_radiosity::io::gltf_export::ExportLight;
use bevy_radiosity::io::gltf_import::ImportedScene;
use glam::DVec3;

#[test]
fn a_plane_under_one_emitter_matches_lamberts_direct_irradiance() {
    // Black floor 2 × 2 at y = 0, black emitter 0.5 × 0.5 at y = 1 facing down: all light is
    // direct, and E(p) = π L F_dA→rect.
    let radiance = 3.0;
    let scene = Scene::new(vec![
        Surface::new(
            "floor",
            rect_y(-1.0, 1.0, -1.0, 1.0, 0.0, true),
            DVec3::ZERO,
            DVec3::ZERO,
        ),
        Surface::new(
            "lamp",
            rect_y(-0.25, 0.25, -0.25, 0.25, 1.0, false),
            DVec3::ZERO,
            DVec3::splat(radiance),
        ),
    ]);
    let imported = import("plane", &scene, &[]);
    let mut settings = quick_settings();
    settings.texels_per_unit = Some(16.0);
    let baked = run(&imported, &settings, &[]);
    let floor = baked
        .lightmaps
        .iter()
        .position(|l| imported.instances[l.instance].node_name == "floor")
        .unwrap();
    let mut checked = 0;
    let mut worst: f64 = 0.0;
    for (texel, p) in texel_points(&imported, &baked, floor) {
        if p.x.abs() > 0.9 || p.z.abs() > 0.9 {
            continue;
        }
        let truth = std::f64::consts::PI
            * radiance
            * parallel_rectangle_form_factor(p, -0.25, 0.25, -0.25, 0.25, 1.0);
        let value = baked.lightmaps[floor].lightmap.texels[texel].x * std::f64::consts::PI;
        worst = worst.max((value - truth).abs() / truth);
        checked += 1;
    }
    assert!(checked > 500, "{checked} texels checked");
    assert!(worst < 0.01, "worst relative error {worst}");
}

/// A black floor 2 × 2 at y = 0 under a black emitter 0.5 × 0.5 at y = 1 facing down, and a
/// black plate 0.3 × 0.3 at y = 0.5 between them: the plate's penumbra on the floor in closed
/// form. Seen from a floor point p, the plate covers the lamp's plane over the rectangle the
/// plate's edges project to through p (scaled by 1 / 0.5 about p), so
/// E(p) = π L (F(p → lamp) − F(p → lamp ∩ that rectangle)), both parallel-rectangle factors.
fn penumbra_scene() -> (Scene, impl Fn(DVec3) -> f64) {
    let radiance = 3.0;
    let (lamp, plate, height) = (0.25, 0.15, 0.5);
    let scene = Scene::new(vec![
        Surface::new(
            "floor",
            rect_y(-1.0, 1.0, -1.0, 1.0, 0.0, true),
            DVec3::ZERO,
            DVec3::ZERO,
        ),
        Surface::new(
            "lamp",
            rect_y(-lamp, lamp, -lamp, lamp, 1.0, false),
            DVec3::ZERO,
            DVec3::splat(radiance),
        ),
        Surface::new(
            "plate",
            rect_y(-plate + 0.1, plate + 0.1, -plate, plate, height, true),
            DVec3::ZERO,
            DVec3::ZERO,
        ),
    ]);
    let truth = move |p: DVec3| {
        let shadow = |a: f64, b: f64, centre: f64| {
            let project = |x: f64| centre + (x - centre) / height;
            (project(a).max(-lamp), project(b).min(lamp))
        };
        let (x0, x1) = shadow(-plate + 0.1, plate + 0.1, p.x);
        let (z0, z1) = shadow(-plate, plate, p.z);
        let mut f = parallel_rectangle_form_factor(p, -lamp, lamp, -lamp, lamp, 1.0);
        if x0 < x1 && z0 < z1 {
            f -= parallel_rectangle_form_factor(p, x0, x1, z0, z1, 1.0);
        }
        std::f64::consts::PI * radiance * f
    };
    (scene, truth)
}

/// √(Σ (E − E_true)² / Σ E_true²) over the floor's texels, and how many there were.
fn floor_error(imported: &ImportedScene, baked: &Baked, truth: &impl Fn(DVec3) -> f64) -> f64 {
    let floor = baked
        .lightmaps
        .iter()
        .position(|l| imported.instances[l.instance].node_name == "floor")
        .unwrap();
    let (mut error, mut norm) = (0.0, 0.0);
    let points = texel_points(imported, baked, floor);
    assert!(points.len() > 1000, "{} texels", points.len());
    for (texel, p) in points {
        let t = truth(p);
        let value = baked.lightmaps[floor].lightmap.texels[texel].x * std::f64::consts::PI;
        error += (value - t).powi(2);
        norm += t * t;
    }
    (error / norm).sqrt()
}

#[test]
fn a_plates_penumbra_matches_its_closed_form_per_texel_and_from_refined_elements() {
    let (scene, truth) = penumbra_scene();
    let imported = import("penumbra", &scene, &[]);
    let mut settings = quick_settings();
    settings.texels_per_unit = Some(32.0);
    // Per texel, the direct light matches the closed form however coarse the elements, as
    // finely as its shadow rays sample the lamp.
    let per_texel = |targets: usize| {
        let mut s = settings;
        s.visibility_points = targets;
        floor_error(&imported, &run(&imported, &s, &[]), &truth)
    };
    let texels = (per_texel(16), per_texel(256));
    assert!(
        texels.0 < 0.015 && texels.1 < 0.002,
        "per-texel direct light, 16 and 256 targets: {texels:?}"
    );

    // From the elements: interpolated element means converge on the closed form, and
    // refinement puts its elements where the light bends.
    settings.direct_light = DirectLighting::Elements;
    let uniform = |per_edge: usize| {
        let mut s = settings;
        s.subdivision.elements_per_patch_edge = per_edge;
        let baked = run(&imported, &s, &[]);
        (
            baked.report.elements,
            floor_error(&imported, &baked, &truth),
        )
    };
    let coarse = uniform(3);
    let fine = uniform(8);
    assert!(fine.1 < 0.01, "{fine:?}");
    let mut adaptive = settings;
    adaptive.subdivision.elements_per_patch_edge = 1;
    adaptive.refinement.mode = bevy_radiosity::core::refine::SubdivisionMode::Adaptive;
    adaptive.refinement.max_elements = coarse.0;
    let baked = run(&imported, &adaptive, &[]);
    let refined = (
        baked.report.elements,
        floor_error(&imported, &baked, &truth),
    );
    eprintln!("per texel {texels:?}; elements: uniform {coarse:?} {fine:?}, adaptive {refined:?}");
    assert!(refined.0 <= coarse.0);
    assert!(
        refined.1 < 0.6 * coarse.1,
        "adaptive {refined:?} vs uniform {coarse:?}"
    );
}

#[test]
fn a_point_light_bakes_bevys_inverse_square_law() {
    // KHR point light of I cd at height 1 over a black floor: E = I cosθ / d² × Bevy's range
    // window (range 100 → factor within 1e-8 of 1 here).
    let scene = Scene::new(vec![Surface::new(
        "floor",
        rect_y(-1.0, 1.0, -1.0, 1.0, 0.0, true),
        DVec3::ZERO,
        DVec3::ZERO,
    )]);
    let light = ExportLight {
        name: "bulb".into(),
        kind: "point",
        colour: [1.0, 1.0, 1.0],
        intensity: 5.0,
        range: Some(100.0),
        cone: None,
        position: DVec3::new(0.0, 1.0, 0.0),
        direction: DVec3::NEG_Y,
        layer: None,
    };
    let imported = import("point", &scene, &[light]);
    assert_eq!(imported.lights.len(), 1);
    let mut settings = quick_settings();
    settings.texels_per_unit = Some(8.0);
    let probes = [Probe {
        p: DVec3::new(0.3, 0.0, -0.4),
        n: DVec3::Y,
    }];
    let baked = run(&imported, &settings, &probes);
    let mut checked = 0;
    for (texel, p) in texel_points(&imported, &baked, 0) {
        let d2 = 1.0 + p.x * p.x + p.z * p.z;
        let truth = 5.0 / d2 * (1.0 / d2.sqrt());
        let value = baked.lightmaps[0].lightmap.texels[texel].x * std::f64::consts::PI;
        assert!(
            (value - truth).abs() < 2e-3 * truth,
            "{value} vs {truth} at {p}"
        );
        checked += 1;
    }
    assert!(checked > 100);
    let e = baked.probes[0].irradiance.unwrap().x;
    let d2: f64 = 1.0 + 0.09 + 0.16;
    assert!((e - 5.0 / d2.powf(1.5)).abs() < 1e-6);
    // Indirect mode leaves the punctual light's direct light to Bevy's realtime light.
    settings.mode = bevy_radiosity::bake::BakeMode::Indirect;
    let indirect = run(&imported, &settings, &probes);
    assert!(
        indirect.lightmaps[0]
            .lightmap
            .texels
            .iter()
            .all(|t| *t == DVec3::ZERO)
    );
    // So does it when the elements carry direct light; in full mode they carry the falloff.
    settings.direct_light = DirectLighting::Elements;
    let from_elements = run(&imported, &settings, &probes);
    assert!(
        from_elements.lightmaps[0]
            .lightmap
            .texels
            .iter()
            .all(|t| *t == DVec3::ZERO)
    );
    settings.mode = bevy_radiosity::bake::BakeMode::Full;
    let from_elements = run(&imported, &settings, &probes);
    let e = from_elements.probes[0].irradiance.unwrap().x;
    let truth = 5.0 / d2.powf(1.5);
    assert!((e - truth).abs() < 0.02 * truth, "{e} vs {truth}");
}

#[test]
fn every_texel_of_a_closed_box_holds_the_closed_form() {
    // Uniform emission L and albedo ρ: H = πL / (1 − ρ) everywhere, so every texel is L/(1 − ρ).
    let (radiance, albedo) = (1.0, 0.5);
    let scene =
        bevy_radiosity::scenes::room::closed_box(1.0, DVec3::splat(albedo), DVec3::splat(radiance));
    let imported = import("box", &scene, &[]);
    let mut settings = quick_settings();
    settings.texels_per_unit = Some(16.0);
    let truth = radiance / (1.0 - albedo);
    // The worst texel's relative error, after checking the ledger; and the report.
    let worst_texel = |settings: &BakeSettings| -> (f64, BakeReport) {
        let baked = run(&imported, settings, &[]);
        // Exact direct light replaced the emitters' first shots; the ledger still balances.
        assert!(
            baked.report.energy_relative_error < 1e-9,
            "{:?}",
            baked.report.energy
        );
        let mut worst = 0.0f64;
        for lm in &baked.lightmaps {
            let map = &lm.lightmap;
            let covered = map.covered.iter().filter(|c| **c).count();
            assert!(covered > 200);
            for (t, c) in map.texels.iter().zip(&map.covered) {
                if *c {
                    worst = worst.max((t.x - truth).abs() / truth);
                }
            }
        }
        (worst, baked.report)
    };
    // The default solver's 16 near-field points leave a bias in the elements along the box's
    // edges (the contact's logarithmic ridge), which the gradient nodal rule carries out to
    // the outline: 1.45% at worst. With 64 points the bias goes, and 0.66% is left.
    let (default, _) = worst_texel(&settings);
    assert!(default < 0.02, "default solver: worst texel {default}");
    let mut fine = settings;
    fine.solver.near_field_points = 64;
    let (fine, _) = worst_texel(&fine);
    assert!(fine < 0.01, "64 near-field points: worst texel {fine}");
    // Gathered probes hold it too: exact direct light πL from the five other faces, and ρ ×
    // (direct + indirect) gathered from every hit, ρ πL / (1 − ρ): E = πL / (1 − ρ).
    settings.probe_gather_rays = 256;
    let probes = [
        (DVec3::new(0.5, 0.5, 0.0), DVec3::Z),
        (DVec3::new(0.1, 0.0, 0.8), DVec3::Y),
        (DVec3::new(1.0, 0.3, 0.6), DVec3::NEG_X),
    ]
    .map(|(p, n)| Probe { p, n });
    let gathered = run(&imported, &settings, &probes);
    for probe in &gathered.probes {
        let e = probe.irradiance.expect("on a face").x / std::f64::consts::PI;
        assert!(
            (e - truth).abs() < 0.01 * truth,
            "{e} vs {truth} at {:?}",
            probe.p
        );
    }
    // So do the texels of a final gather: the field's bias along the edges reaches them only
    // as ρ × its mean over the hemisphere (the worst texel measures 0.50%).
    settings.probe_gather_rays = 0;
    settings.final_gather_rays = 64;
    settings.final_gather_scope = GatherScope::Everywhere;
    let (gathered, everywhere) = worst_texel(&settings);
    assert!(gathered < 0.0075, "final gather: worst texel {gathered}");
    // Through the irradiance cache: the records hold the same values, and what interpolates
    // them is their weighted mean.
    settings.final_gather_scope = GatherScope::Cache;
    let (cached, cache) = worst_texel(&settings);
    assert!(cached < 0.0075, "cached final gather: worst texel {cached}");
    assert_eq!(cache.covered_texels, everywhere.covered_texels);
    assert!(
        cache.gather_records > 0 && cache.gathered_texels < everywhere.gathered_texels,
        "{} records, {} of {} texels gathered",
        cache.gather_records,
        cache.gathered_texels,
        cache.covered_texels
    );
}
