//! Hard cases for the default bake: geometry built the way levels are built, with an exact
//! answer to hold each to.

use crate::helpers::*;
use bevy_radiosity::bake::BakeSettings;
use bevy_radiosity::core::scene::{Scene, Surface};
use glam::DVec3;

/// A parallelogram origin, origin + u, origin + u + v, origin + v: its front faces u × v.
fn face(name: &str, origin: DVec3, u: DVec3, v: DVec3, emission: f64) -> Surface {
    Surface::new(
        name,
        vec![origin, origin + u, origin + u + v, origin + v],
        DVec3::splat(0.6),
        DVec3::splat(emission),
    )
}

/// Two closed rooms side by side, 1 × 1 × 1 m each, split by a 2 cm wall built as a slab (six
/// faces) at 1 < x < 1.02. The floor, the ceiling and the front and back walls are single quads
/// spanning both rooms, passing under, over and beside the slab, as a level's are. A light
/// panel lies a millimetre under room A's ceiling; room B is closed, so its light is exactly 0.
fn two_rooms() -> Scene {
    let (wall, thickness) = (1.0, 0.02);
    let (w, h, d) = (2.0 + thickness, 1.0, 1.0);
    let (x, y, z) = (DVec3::X, DVec3::Y, DVec3::Z);
    let o = DVec3::ZERO;
    let slab = DVec3::new(wall, 0.0, 0.0);
    Scene::new(vec![
        face("floor", o, z * d, x * w, 0.0),
        face("ceiling", y * h, x * w, z * d, 0.0),
        face("left", o, y * h, z * d, 0.0),
        face("right", x * w, z * d, y * h, 0.0),
        face("back", o, x * w, y * h, 0.0),
        face("front", z * d, y * h, x * w, 0.0),
        face("slab_a", slab, z * d, y * h, 0.0),
        face("slab_b", slab + x * thickness, y * h, z * d, 0.0),
        face("slab_bottom", slab, x * thickness, z * d, 0.0),
        face("slab_top", slab + y * h, z * d, x * thickness, 0.0),
        face("slab_back", slab, y * h, x * thickness, 0.0),
        face("slab_front", slab + z * d, x * thickness, y * h, 0.0),
        face(
            "panel",
            DVec3::new(0.3, h - 1e-3, 0.3),
            x * 0.4,
            z * 0.4,
            5.0,
        ),
    ])
}

/// The brightest texel of room A's floor and the brightest texel anywhere in room B (texel
/// centres beyond the slab), of a bake of the two rooms.
fn room_a_floor_and_room_b(settings: &BakeSettings) -> (f64, f64, usize) {
    let scene = two_rooms();
    let imported = import("two-rooms", &scene, &[]);
    let baked = run(&imported, settings, &[]);
    let (mut room_a_floor, mut room_b, mut room_b_texels) = (0.0f64, 0.0f64, 0);
    for (index, lm) in baked.lightmaps.iter().enumerate() {
        let name = &imported.instances[lm.instance].node_name;
        for (texel, p) in texel_points(&imported, &baked, index) {
            let value = lm.lightmap.texels[texel].element_sum();
            if name == "floor" && p.x < 1.0 {
                room_a_floor = room_a_floor.max(value);
            }
            if p.x > 1.02 + 1e-9 {
                room_b = room_b.max(value);
                room_b_texels += 1;
            }
        }
    }
    (room_a_floor, room_b, room_b_texels)
}

#[test]
fn no_light_reaches_a_closed_room_under_over_or_beside_a_thin_wall() {
    let (room_a, room_b, texels) = room_a_floor_and_room_b(&BakeSettings::default());
    eprintln!("room A's floor up to {room_a}, room B up to {room_b} ({texels} texels)");
    assert!(texels > 10_000, "{texels} texels in room B");
    assert!(room_a > 0.1, "room A's floor: {room_a}");
    assert!(
        room_b <= 1e-4 * room_a,
        "room B's brightest texel {room_b} against room A's floor {room_a}"
    );
    // Uncut, the elements that straddle the slab's feet carry room A's light into room B:
    // the test sees what it guards against.
    let mut uncut = BakeSettings::default();
    uncut.subdivision.cut_at_contacts = false;
    let (room_a, room_b, _) = room_a_floor_and_room_b(&uncut);
    eprintln!("uncut: room A's floor up to {room_a}, room B up to {room_b}");
    assert!(room_b > 1e-2 * room_a, "uncut: {room_b} against {room_a}");
}

/// A closed 1 m room (inward faces) lit by a panel a millimetre under its ceiling, with a
/// 0.3 m cube standing in the middle of its floor (no bottom: the floor under it is enclosed).
fn room_with_a_cube() -> Scene {
    let (x, y, z) = (DVec3::X, DVec3::Y, DVec3::Z);
    let o = DVec3::ZERO;
    let (lo, side) = (0.35, 0.3);
    let corner = DVec3::new(lo, 0.0, lo);
    Scene::new(vec![
        face("floor", o, z, x, 0.0),
        face("ceiling", y, x, z, 0.0),
        face("left", o, y, z, 0.0),
        face("right", x, z, y, 0.0),
        face("back", o, x, y, 0.0),
        face("front", z, y, x, 0.0),
        face(
            "panel",
            DVec3::new(0.4, 1.0 - 1e-3, 0.4),
            x * 0.2,
            z * 0.2,
            10.0,
        ),
        face("cube_top", corner + y * side, z * side, x * side, 0.0),
        face("cube_left", corner, z * side, y * side, 0.0),
        face("cube_right", corner + x * side, y * side, z * side, 0.0),
        face("cube_back", corner, y * side, x * side, 0.0),
        face("cube_front", corner + z * side, x * side, y * side, 0.0),
    ])
}

#[test]
fn a_cube_on_a_floor_casts_its_contact_shadow() {
    use bevy_radiosity::bake::Probe;
    use bevy_radiosity::scenes::reference::{PathTracer, surface_of};
    let scene = room_with_a_cube();
    // The floor 1.5 cm, 5 cm and 20 cm in front of the cube's front face, and that face 1.5 cm
    // above the floor.
    let probes: Vec<(DVec3, DVec3)> = vec![
        (DVec3::new(0.5, 0.0, 0.665), DVec3::Y),
        (DVec3::new(0.5, 0.0, 0.7), DVec3::Y),
        (DVec3::new(0.5, 0.0, 0.85), DVec3::Y),
        (DVec3::new(0.5, 0.015, 0.65), DVec3::Z),
    ];
    let tracer = PathTracer::new(&scene);
    let reference: Vec<f64> = probes
        .iter()
        .enumerate()
        .map(|(k, &(p, n))| {
            let surface = surface_of(&scene, p, n).expect("on a surface");
            let (e, error) = tracer.irradiance(p, n, surface, 1 << 17, k as u64);
            assert!(error < 0.01 * e.element_sum(), "{error} of {e}");
            e.element_sum()
        })
        .collect();
    let imported = import("room-with-a-cube", &scene, &[]);
    let points: Vec<Probe> = probes.iter().map(|&(p, n)| Probe { p, n }).collect();
    let bake_at = |settings: &BakeSettings| -> Vec<f64> {
        run(&imported, settings, &points)
            .probes
            .iter()
            .map(|p| p.irradiance.expect("on a surface").element_sum())
            .collect()
    };
    let baked = bake_at(&BakeSettings::default());
    let mut uncut = BakeSettings::default();
    uncut.subdivision.cut_at_contacts = false;
    uncut.final_gather_rays = 0;
    let before = bake_at(&uncut);
    let relative = |values: &[f64]| -> Vec<f64> {
        values
            .iter()
            .zip(&reference)
            .map(|(v, r)| v / r - 1.0)
            .collect()
    };
    let (errors, errors_before) = (relative(&baked), relative(&before));
    eprintln!("reference {reference:?}");
    eprintln!("default {baked:?}: {errors:?}");
    eprintln!("uncut, ungathered {before:?}: {errors_before:?}");
    // The default bake within 3% of the reference at every probe (it measures 1.2% at worst,
    // +0.9% at the foot; the reference's standard error is under 1%), the shadow deepening
    // toward the foot as the reference's does.
    for (k, error) in errors.iter().enumerate() {
        assert!(error.abs() <= 0.03, "probe {k}: {error:+.4} ({errors:?})");
    }
    assert!(baked[0] < 0.5 * baked[2] && baked[0] < baked[1] && baked[1] < baked[2]);
    // Uncut and read from the field, the foot's elements straddle it: more than 5% off there.
    assert!(
        errors_before.iter().any(|e| e.abs() > 0.05),
        "{errors_before:?}"
    );
}
