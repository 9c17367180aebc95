//! The lightmap bake end to end: glTF in (written with the crate's glb writer), unwrap, texels,
//! values against closed forms, probes against texels, files, determinism, bad input.

mod common;

use bevy_radiosity::bake::lightmap::texel_touches_triangle;
use bevy_radiosity::bake::{
    BakeReport, BakeSettings, Baked, DirectLighting, GatherScope, Probe, bake,
};
use bevy_radiosity::core::scene::{Scene, Surface};
use bevy_radiosity::io::gltf_export::{ExportLight, ExportScene, from_scene, glb_bytes};
use bevy_radiosity::io::gltf_import::{ImportedScene, load};
use common::snapshot;
use glam::{DVec2, DVec3};
use std::ops::ControlFlow;
use std::path::PathBuf;
use std::process::Command;

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("radiosity-bake-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn write_glb(name: &str, scene: &ExportScene) -> PathBuf {
    let path = temp_dir(name).join(format!("{name}.glb"));
    std::fs::write(&path, glb_bytes(scene)).unwrap();
    path
}

fn import(name: &str, scene: &Scene, lights: &[ExportLight]) -> ImportedScene {
    load(&write_glb(name, &from_scene(scene, lights))).unwrap()
}

fn quick_settings() -> BakeSettings {
    let mut settings = BakeSettings::default();
    settings.subdivision.patch_size = 0.5;
    settings
}

fn run(scene: &ImportedScene, settings: &BakeSettings, probes: &[Probe]) -> Baked {
    bake(scene, settings, probes, |_| ControlFlow::Continue(())).unwrap()
}

/// Per instance and covered texel whose centre lies inside a triangle: (texel index, world point).
fn texel_points(scene: &ImportedScene, baked: &Baked, instance: usize) -> Vec<(usize, DVec3)> {
    let lm = &baked.lightmaps[instance];
    let source = &scene.instances[lm.instance];
    let (w, h) = (lm.lightmap.width as usize, lm.lightmap.height as usize);
    let mut out = Vec::new();
    for (p, unwrapped) in lm.primitives.iter().enumerate() {
        let primitive = &source.primitives[p];
        for (t, corners) in unwrapped.indices.chunks_exact(3).enumerate() {
            let uv: Vec<DVec2> = corners
                .iter()
                .map(|&c| {
                    let [u, v] = unwrapped.uv1[c as usize];
                    DVec2::new(u as f64 * w as f64, v as f64 * h as f64)
                })
                .collect();
            let world: Vec<DVec3> = primitive.indices[3 * t..3 * t + 3]
                .iter()
                .map(|&i| source.world_position(primitive.positions[i as usize]))
                .collect();
            for y in 0..h {
                for x in 0..w {
                    let c = DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
                    let area = (uv[1] - uv[0]).perp_dot(uv[2] - uv[0]);
                    let l0 = (uv[2] - uv[1]).perp_dot(c - uv[1]) / area;
                    let l1 = (uv[0] - uv[2]).perp_dot(c - uv[2]) / area;
                    let l2 = 1.0 - l0 - l1;
                    if l0 > 1e-6 && l1 > 1e-6 && l2 > 1e-6 {
                        out.push((y * w + x, world[0] * l0 + world[1] * l1 + world[2] * l2));
                    }
                }
            }
        }
    }
    out
}

fn rect_y(x0: f64, x1: f64, z0: f64, z1: f64, y: f64, up: bool) -> Vec<DVec3> {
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

fn parallel_rectangle_form_factor(p: DVec3, x0: f64, x1: f64, z0: f64, z1: f64, c: f64) -> f64 {
    let f = |x: f64, z: f64| corner_form_factor(x - p.x, z - p.z, c);
    f(x1, z1) - f(x0, z1) - f(x1, z0) + f(x0, z0)
}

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
    settings.texels_per_unit = 16.0;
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
    settings.texels_per_unit = 32.0;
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
    };
    let imported = import("point", &scene, &[light]);
    assert_eq!(imported.lights.len(), 1);
    let mut settings = quick_settings();
    settings.texels_per_unit = 8.0;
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
    settings.texels_per_unit = 16.0;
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

#[test]
fn a_final_gather_of_contacts_gathers_near_them_and_reads_the_field_elsewhere() {
    let imported =
        load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/cornell_box.glb")).unwrap();
    let settings = BakeSettings::default();
    // On the back wall (facing -z): 5 mm above the floor, a contact; and 14 cm from the green
    // wall, 20 cm below the ceiling, farther than its element's size (about 14 cm) from any.
    let probes = [
        DVec3::new(0.28, 0.005, 0.5592),
        DVec3::new(0.14, 0.35, 0.5592),
    ]
    .map(|p| Probe { p, n: DVec3::NEG_Z });
    let bake_with = |rays: usize, scope: GatherScope| {
        let settings = BakeSettings {
            final_gather_rays: rays,
            final_gather_scope: scope,
            ..settings
        };
        run(&imported, &settings, &probes)
    };
    let field = bake_with(0, GatherScope::Everywhere);
    let everywhere = bake_with(16, GatherScope::Everywhere);
    let contacts = bake_with(16, GatherScope::Contacts);
    let at = |baked: &Baked, k: usize| baked.probes[k].irradiance.expect("on the back wall");
    assert_eq!(at(&contacts, 0), at(&everywhere, 0));
    assert_ne!(at(&contacts, 0), at(&field, 0));
    assert_eq!(at(&contacts, 1), at(&field, 1));
    assert_ne!(at(&everywhere, 1), at(&field, 1));
    assert_eq!(field.report.gathered_texels, 0);
    let (some, all) = (
        contacts.report.gathered_texels,
        everywhere.report.gathered_texels,
    );
    assert!(
        0 < some && some < all && all < everywhere.report.covered_texels,
        "{some} of {all}"
    );
}

#[test]
fn a_final_gather_with_direct_light_from_the_elements_is_refused() {
    let scene = bevy_radiosity::scenes::room::closed_box(1.0, DVec3::splat(0.5), DVec3::splat(1.0));
    let imported = import("box", &scene, &[]);
    let settings = BakeSettings {
        final_gather_rays: 16,
        direct_light: bevy_radiosity::bake::DirectLighting::Elements,
        ..quick_settings()
    };
    let result = bake(&imported, &settings, &[], |_| ControlFlow::Continue(()));
    assert!(
        matches!(result, Err(bevy_radiosity::bake::BakeError::Settings(_))),
        "{:?}",
        result.err()
    );
}

/// Unwraps the scene and checks the atlas: UVs inside, every texel a triangle touches is covered
/// (has a value), and no texel is touched by two triangles that share no UV vertex (triangles of
/// different charts never meet within a texel).
fn check_atlas(name: &str, scene: &Scene) {
    let imported = import(name, scene, &[]);
    let baked = run(&imported, &quick_settings(), &[]);
    assert_eq!(baked.lightmaps.len(), imported.instances.len());
    for lm in &baked.lightmaps {
        let map = &lm.lightmap;
        let (w, h) = (map.width as usize, map.height as usize);
        let mut triangles = Vec::new();
        for (p, prim) in lm.primitives.iter().enumerate() {
            for uv in &prim.uv1 {
                assert!(
                    uv.iter().all(|c| (0.0..=1.0).contains(c)),
                    "{name}: uv {uv:?}"
                );
            }
            for corners in prim.indices.chunks_exact(3) {
                let tri: Vec<(usize, u32, DVec2)> = corners
                    .iter()
                    .map(|&c| {
                        let [u, v] = prim.uv1[c as usize];
                        (p, c, DVec2::new(u as f64 * w as f64, v as f64 * h as f64))
                    })
                    .collect();
                triangles.push(tri);
            }
        }
        let mut touching: Vec<Vec<usize>> = vec![Vec::new(); w * h];
        for (k, t) in triangles.iter().enumerate() {
            let uv = [t[0].2, t[1].2, t[2].2];
            for y in 0..h {
                for x in 0..w {
                    if texel_touches_triangle(x as f64, y as f64, &uv) {
                        touching[y * w + x].push(k);
                    }
                }
            }
        }
        for (texel, list) in touching.iter().enumerate() {
            assert_eq!(
                !list.is_empty(),
                map.covered[texel],
                "{name}: texel {texel} coverage"
            );
            if !list.is_empty() {
                let v = map.texels[texel];
                assert!(v.is_finite() && v.min_element() >= 0.0);
            }
            for (i, &a) in list.iter().enumerate() {
                for &b in &list[i + 1..] {
                    // Adjacent in a chart: a corner in common (xatlas may keep duplicate
                    // vertices of one position apart, so compare UVs, not indices).
                    let shares = triangles[a]
                        .iter()
                        .any(|(_, _, ua)| triangles[b].iter().any(|(_, _, ub)| ua == ub));
                    assert!(
                        shares,
                        "{name}: triangles {a} and {b} overlap at texel {texel}"
                    );
                }
            }
        }
    }
}

#[test]
fn cube_plane_and_cornell_box_unwrap_without_overlap_and_cover_every_touched_texel() {
    let light = Surface::new(
        "lamp",
        rect_y(-0.2, 0.2, -0.2, 0.2, 2.0, false),
        DVec3::ZERO,
        DVec3::ONE,
    );
    let plane = Scene::new(vec![
        Surface::new(
            "plane",
            rect_y(-1.0, 1.0, -1.0, 1.0, 0.0, true),
            DVec3::splat(0.5),
            DVec3::ZERO,
        ),
        light.clone(),
    ]);
    check_atlas("plane", &plane);
    let mut cube = bevy_radiosity::scenes::room::closed_box(1.0, DVec3::splat(0.5), DVec3::ZERO);
    for s in &mut cube.surfaces {
        s.name = format!("cube_{}", s.name);
        s.vertices.reverse(); // outward-facing
    }
    cube.surfaces.push(light);
    check_atlas("cube", &cube);
    check_atlas("cornell", &bevy_radiosity::scenes::cornell::cornell_box());
}

#[test]
fn probes_agree_with_the_lightmap() {
    let imported =
        load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/cornell_box.glb")).unwrap();
    let mut settings = quick_settings();
    settings.solver.convergence = 1e-2;
    let floor = imported
        .instances
        .iter()
        .position(|i| i.node_name == "floor")
        .unwrap();
    // First pass: where the floor's texel centres are.
    let baked = run(&imported, &settings, &[]);
    let lm = baked
        .lightmaps
        .iter()
        .position(|l| l.instance == floor)
        .unwrap();
    let points: Vec<(usize, DVec3)> = texel_points(&imported, &baked, lm)
        .into_iter()
        .step_by(7)
        .collect();
    let probes: Vec<Probe> = points
        .iter()
        .map(|(_, p)| Probe { p: *p, n: DVec3::Y })
        .collect();
    let baked = run(&imported, &settings, &probes);
    for ((texel, _), probe) in points.iter().zip(&baked.probes) {
        let e = probe.irradiance.expect("on the floor");
        if e == DVec3::ZERO {
            // Inside a block (they have no bottom): sealed, no light; the texel, never seen,
            // holds its open neighbours' value so that filtering shows no dark fringe.
            continue;
        }
        let texel = baked.lightmaps[lm].lightmap.texels[*texel] * std::f64::consts::PI;
        // The texel samples a hair inside its triangle (see `bake`): 1e-4 of its size.
        assert!(
            (e - texel).abs().max_element() <= 1e-3 * e.max_element(),
            "{e} vs {texel}"
        );
    }
    assert!(points.len() > 50);
    // Between texel centres the lightmap is bilinear: it follows the probes within a few
    // percent on the open floor, away from the blocks' shadows and the walls.
    let lm_map = &baked.lightmaps[lm];
    let source = &imported.instances[floor];
    let primitive = &source.primitives[0];
    let unwrapped = &lm_map.primitives[0];
    let corner = |k: u32| {
        let i = unwrapped.indices[k as usize] as usize;
        (
            source.world_position(primitive.positions[unwrapped.xref[i] as usize]),
            DVec2::from(unwrapped.uv1[i].map(f64::from)),
        )
    };
    let (a, b, c) = (corner(0), corner(1), corner(2));
    let mut open = Vec::new();
    for (s, t) in [
        (0.2, 0.1),
        (0.15, 0.2),
        (0.1, 0.6),
        (0.3, 0.3),
        (0.6, 0.15),
        (0.12, 0.12),
    ] {
        let w = DVec3::new(1.0 - s - t, s, t);
        open.push((
            a.0 * w.x + b.0 * w.y + c.0 * w.z,
            a.1 * w.x + b.1 * w.y + c.1 * w.z,
        ));
    }
    let probes: Vec<Probe> = open
        .iter()
        .map(|(p, _)| Probe { p: *p, n: DVec3::Y })
        .collect();
    let baked = run(&imported, &settings, &probes);
    for ((p, uv), probe) in open.iter().zip(&baked.probes) {
        let e = probe.irradiance.unwrap().element_sum();
        let texel = baked.lightmaps[lm].lightmap.sample(*uv).element_sum() * std::f64::consts::PI;
        if e == 0.0 {
            // Inside the short block, which has no bottom: sealed (see above).
            continue;
        }
        assert!(
            (e - texel).abs() < 0.05 * e,
            "at {p}: probe {e} vs lightmap {texel}"
        );
    }
    // A point in mid-air is an error for that point, not a guess.
    let off = run(
        &imported,
        &settings,
        &[Probe {
            p: DVec3::new(0.2, 0.2, -0.2),
            n: DVec3::Y,
        }],
    );
    assert!(off.probes[0].irradiance.is_none() && off.probes[0].error.is_some());
}

fn radiosity(args: &[&str]) -> (i32, String, String) {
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

#[test]
fn a_broken_gltf_is_a_one_line_error_and_keeps_the_previous_outputs() {
    let dir = temp_dir("broken");
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("manifest.json"), "previous").unwrap();
    let garbage = dir.join("garbage.glb");
    std::fs::write(&garbage, b"glTF\x02\0\0\0 this is not a glb").unwrap();
    let text = dir.join("bad.gltf");
    std::fs::write(&text, "{\"asset\": {\"version\": \"2.0\"}, \"meshes\": [{\"primitives\": [{\"attributes\": {\"POSITION\": 7}}]}]").unwrap();
    for path in [garbage, text, dir.join("missing.glb")] {
        let (code, stdout, stderr) = radiosity(&[
            "bake",
            path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ]);
        assert_ne!(code, 0, "{}", path.display());
        assert!(stdout.is_empty());
        assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
        assert!(stderr.starts_with("error: "), "{stderr}");
    }
    assert_eq!(
        std::fs::read_to_string(out.join("manifest.json")).unwrap(),
        "previous"
    );
}

#[test]
fn the_nodal_rule_flag_is_honoured_and_conserving_is_the_element_lit_default() {
    let scene = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/cornell_box.glb");
    let dir = temp_dir("nodal-rule");
    let bake = |rule: Option<&str>| {
        let out = dir.join(rule.unwrap_or("default"));
        let mut args = vec![
            "bake",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--converge",
            "1e-2",
            "--direct-light",
            "elements",
            "--quiet",
        ];
        if let Some(rule) = rule {
            args.extend(["--nodal-rule", rule]);
        }
        let (code, _, stderr) = radiosity(&args);
        assert_eq!(code, 0, "{stderr}");
        snapshot(&out)
    };
    let default = bake(None);
    assert_eq!(default, bake(Some("conserving")));
    assert_ne!(default, bake(Some("gradient")));
    assert_ne!(default, bake(Some("mean")));
}

#[test]
fn two_bakes_write_byte_identical_files_whatever_the_thread_count() {
    let scene = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/cornell_box.glb");
    let dir = temp_dir("determinism");
    let mut listings = Vec::new();
    let mut adaptive = Vec::new();
    let mut gathered = Vec::new();
    let mut cached = Vec::new();
    for threads in ["1", "2"] {
        for (mode, gather, scope, into) in [
            ("uniform", "0", "everywhere", &mut listings),
            ("adaptive", "0", "everywhere", &mut adaptive),
            ("uniform", "16", "everywhere", &mut gathered),
            ("uniform", "16", "cache", &mut cached),
        ] {
            let out = dir.join(format!("{mode}-{gather}-{scope}-{threads}"));
            let (code, _, stderr) = radiosity(&[
                "bake",
                scene.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--converge",
                "1e-2",
                "--threads",
                threads,
                "--subdivision",
                mode,
                "--final-gather",
                gather,
                "--final-gather-scope",
                scope,
                "--quiet",
            ]);
            assert_eq!(code, 0, "{stderr}");
            into.push(snapshot(&out));
        }
    }
    // Refinement and the final gather too are deterministic, and they change the result.
    assert_eq!(adaptive[0], adaptive[1]);
    assert_ne!(adaptive[0], listings[0]);
    assert_eq!(gathered[0], gathered[1]);
    assert_ne!(gathered[0], listings[0]);
    assert_eq!(cached[0], cached[1]);
    assert_ne!(cached[0], gathered[0]);
    assert!(
        listings[0].len() >= 2 * 8 + 2,
        "{} files",
        listings[0].len()
    );
    assert!(listings[0].iter().all(|(name, _)| !name.contains(".tmp")));
    assert_eq!(listings[0], listings[1]);
    // The manifest names every lightmap, and the glb carries TEXCOORD_1.
    let out = dir.join("uniform-0-everywhere-1");
    let manifest: bevy_radiosity::io::output::Manifest =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest.lightmaps.len(), 8);
    for entry in &manifest.lightmaps {
        let map = bevy_radiosity::io::output::read_exr(&out.join(&entry.file)).unwrap();
        assert_eq!((map.width, map.height), (entry.width, entry.height));
        assert!(out.join(&entry.preview).exists());
    }
    let glb = load(&out.join("lightmapped.glb")).unwrap();
    assert_eq!(glb.instances.len(), 8);
    assert!(
        glb.instances
            .iter()
            .flat_map(|i| &i.primitives)
            .all(|p| p.uv1.is_some())
    );
}

#[test]
fn a_cancelled_bake_writes_nothing_and_leaves_the_previous_files_byte_identical() {
    // What the plugin's CancelBake does: the progress callback breaks, `bake` returns Cancelled,
    // and only a finished bake renders and writes files.
    let imported =
        load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/cornell_box.glb")).unwrap();
    let dir = temp_dir("cancel");
    let mut settings = quick_settings();
    settings.solver.convergence = 1e-2;
    let first = run(&imported, &settings, &[]);
    let files =
        bevy_radiosity::io::output::render_bake_files(&imported, &first, &settings).unwrap();
    bevy_radiosity::io::output::write_bake_files(&dir, &files).unwrap();
    let before = snapshot(&dir);
    let mut shots = 0;
    settings.texels_per_unit = 32.0; // a different bake, so a write would show
    let result = bake(&imported, &settings, &[], |p| {
        if let bevy_radiosity::bake::BakeProgress::Shot(_) = p {
            shots += 1;
        }
        if shots >= 5 {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    });
    assert!(matches!(
        result,
        Err(bevy_radiosity::bake::BakeError::Cancelled)
    ));
    assert_eq!(shots, 5);
    assert_eq!(snapshot(&dir), before);
    // A cancel during the final gather is heard after the batch it arrives in.
    settings.final_gather_rays = 4;
    let mut batches = Vec::new();
    let result = bake(&imported, &settings, &[], |p| {
        if let bevy_radiosity::bake::BakeProgress::Gather { done, total } = p {
            batches.push((done, total));
            return ControlFlow::Break(());
        }
        ControlFlow::Continue(())
    });
    assert!(matches!(
        result,
        Err(bevy_radiosity::bake::BakeError::Cancelled)
    ));
    assert_eq!(batches.len(), 1);
    assert!(
        batches[0].0 > 0 && batches[0].0 < batches[0].1,
        "{batches:?}"
    );
}

#[test]
fn the_bake_command_writes_probes_and_a_report() {
    let scene = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/cornell_box.glb");
    let dir = temp_dir("probes-cli");
    let probes = dir.join("points.json");
    std::fs::write(
        &probes,
        r#"[{"p": [0.28, 0.0, 0.28], "n": [0, 1, 0]}, {"p": [0.28, 0.3, 0.28], "n": [0, 1, 0]}]"#,
    )
    .unwrap();
    let (out, report, probes_out) = (
        dir.join("out"),
        dir.join("report.json"),
        dir.join("probes_out.json"),
    );
    let (code, stdout, stderr) = radiosity(&[
        "bake",
        scene.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--converge",
        "1e-2",
        "--report",
        report.to_str().unwrap(),
        "--probes",
        probes.to_str().unwrap(),
        "--probes-out",
        probes_out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let printed: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let written: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    assert_eq!(printed, written);
    for key in [
        "meshes",
        "triangles",
        "patches",
        "elements",
        "texels",
        "shots",
        "unshot_fraction",
        "stop",
        "energy",
        "seconds",
    ] {
        assert!(!written[key].is_null(), "report lacks {key}");
    }
    assert_eq!(written["stop"], "converged");
    let answers: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&probes_out).unwrap()).unwrap();
    let floor = &answers[0];
    let e: Vec<f64> = floor["irradiance"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(e.len() == 3 && e.iter().all(|c| *c > 0.0), "{floor}");
    assert!(
        answers[1]["irradiance"].is_null() && answers[1]["error"].is_string(),
        "{}",
        answers[1]
    );
}

#[test]
fn previews_show_the_solve_so_far_and_do_not_change_the_result() {
    let imported =
        load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/cornell_box.glb")).unwrap();
    let settings = quick_settings();
    let plain = run(&imported, &settings, &[]);
    let mut with_previews = settings;
    with_previews.preview_every_shots = 10;
    let mut previews: Vec<(usize, f64)> = Vec::new();
    let mut shots = 0;
    let previewed = bake(&imported, &with_previews, &[], |p| {
        match p {
            bevy_radiosity::bake::BakeProgress::Shot(s) => shots = s.shots,
            bevy_radiosity::bake::BakeProgress::Preview(lightmaps) => {
                assert_eq!(lightmaps.len(), plain.lightmaps.len());
                let mut sum = 0.0;
                for (preview, last) in lightmaps.iter().zip(&plain.lightmaps) {
                    assert_eq!(preview.lightmap.width, last.lightmap.width);
                    assert_eq!(preview.lightmap.height, last.lightmap.height);
                    assert_eq!(preview.primitives, last.primitives);
                    assert!(preview.lightmap.texels.iter().all(|t| t.is_finite()));
                    sum += preview
                        .lightmap
                        .texels
                        .iter()
                        .map(|t| t.element_sum())
                        .sum::<f64>();
                }
                previews.push((shots, sum));
            }
            _ => {}
        }
        ControlFlow::Continue(())
    })
    .unwrap();
    // Byte-identical with and without previews.
    for (a, b) in previewed.lightmaps.iter().zip(&plain.lightmaps) {
        assert_eq!(a.lightmap, b.lightmap);
    }
    assert_eq!(previewed.report.shots, plain.report.shots);
    // One preview every 10 shots, at 10, 20, ...
    assert_eq!(previews.len(), (plain.report.shots - 1) / 10);
    assert!(
        previews
            .iter()
            .enumerate()
            .all(|(k, (s, _))| *s == 10 * (k + 1))
    );
    // With the ambient term the first preview is already about as bright as the result (the
    // ambient term is an estimate, not exact: within 25%), and the previews approach the result.
    let total = |b: &Baked| -> f64 {
        b.lightmaps
            .iter()
            .map(|l| {
                l.lightmap
                    .texels
                    .iter()
                    .map(|t| t.element_sum())
                    .sum::<f64>()
            })
            .sum()
    };
    let last = total(&plain);
    let first = previews[0].1;
    assert!((first / last - 1.0).abs() < 0.25, "{first} vs {last}");
    let final_preview = previews.last().unwrap().1;
    assert!(
        (final_preview / last - 1.0).abs() <= (first / last - 1.0).abs() + 1e-3,
        "{final_preview} vs {last}"
    );
}

/// An open room lit by a point bulb: a floor of two surfaces meeting at x = 0.8 (two charts of
/// one mesh), a wall and a 12-sided pillar (each facet its own surface: smooth creases of 30°).
fn room_with_seams() -> (Scene, ExportLight) {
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
    };
    (Scene::new(surfaces), bulb)
}

#[test]
fn adaptive_lightmaps_are_continuous_across_every_smooth_seam() {
    let (scene, bulb) = room_with_seams();
    // The pillar's facets really are 30° apart, within the smoothing angle.
    const { assert!(bevy_radiosity::core::field::SMOOTHING_ANGLE_DEGREES >= 30.0) };
    let imported = import("seams", &scene, &[bulb]);
    let mut settings = quick_settings();
    settings.texels_per_unit = 48.0;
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
    let files =
        bevy_radiosity::io::output::render_bake_files(&flagged, &without, &settings).unwrap();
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
        let mut settings = BakeSettings {
            weak_shots_follow_elements: follow,
            ..BakeSettings::default()
        };
        settings.subdivision.elements_per_patch_edge = per_edge;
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
