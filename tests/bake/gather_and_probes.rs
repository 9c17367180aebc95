//! The final gather (its scope, what it refuses) and probes against the lightmap.

use crate::helpers::*;
use bevy_radiosity::bake::{BakeSettings, Baked, GatherScope, Probe, bake};
use bevy_radiosity::io::gltf_import::load;
use glam::{DVec2, DVec3};
use std::ops::ControlFlow;
use std::path::PathBuf;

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
        // Asked for (no budget): a default gather would give way instead.
        final_gather_budget: None,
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

#[test]
fn the_gather_budget_counts_the_scopes_texels_and_each_hits_shadow_rays() {
    use bevy_radiosity::io::gltf_export::ExportLight;
    use bevy_radiosity::scenes::hard_cases::lit_room;
    let room = lit_room(vec![]);
    let imported = import("budget-room", &room, &[]);
    let baked = run(&imported, &BakeSettings::default(), &[]);
    let scope = baked.report.gathered_texels as u64;
    assert!(scope > 1000, "{scope} texels gathered");
    assert!(
        baked.report.warnings.is_empty(),
        "{:?}",
        baked.report.warnings
    );
    let with_budget = |imported: &bevy_radiosity::io::gltf_import::ImportedScene, budget: u64| {
        let settings = BakeSettings {
            final_gather_budget: Some(budget),
            ..BakeSettings::default()
        };
        run(imported, &settings, &[]).report
    };
    // The panel alone: a gather ray and its hit's shadow ray, 2 casts.
    let exact = with_budget(&imported, scope * 256 * 2);
    assert!(exact.warnings.is_empty(), "{:?}", exact.warnings);
    assert_eq!(exact.gathered_texels as u64, scope);
    let under = with_budget(&imported, scope * 256 * 2 - 1);
    assert_eq!(under.warnings.len(), 1);
    assert!(
        under.warnings[0].contains("casts 128 rays a texel"),
        "{:?}",
        under.warnings
    );
    let off = with_budget(&imported, scope * 128 * 2 - 1);
    assert!(
        off.warnings[0].contains("the final gather is off"),
        "{:?}",
        off.warnings
    );
    assert_eq!(off.gathered_texels, 0);
    // A point light adds a shadow ray to every hit: the same budget no longer holds 256 rays.
    let bulb = ExportLight {
        name: "bulb".into(),
        kind: "point",
        colour: [1.0, 1.0, 1.0],
        intensity: 1.0,
        range: Some(10.0),
        cone: None,
        position: DVec3::new(0.5, 0.7, 0.5),
        direction: DVec3::NEG_Y,
        layer: None,
    };
    let lit = import("budget-room-bulb", &room, &[bulb]);
    let bulb_scope = run(&lit, &BakeSettings::default(), &[])
        .report
        .gathered_texels as u64;
    assert_eq!(bulb_scope, scope);
    let three_casts = with_budget(&lit, scope * 256 * 2);
    assert!(
        three_casts.warnings[0].contains("casts 128 rays a texel"),
        "{:?}",
        three_casts.warnings
    );
}
