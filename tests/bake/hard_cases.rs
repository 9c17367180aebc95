//! Hard cases for the default bake: geometry built the way levels are built, with an exact
//! answer to hold each to.

use crate::helpers::*;
use bevy_radiosity::bake::BakeSettings;
use bevy_radiosity::scenes::hard_cases::*;
use glam::DVec3;

/// The brightest texel of room A's floor and the brightest texel anywhere in room B (texel
/// centres beyond the slab), of a bake of the two rooms.
fn room_a_floor_and_room_b(settings: &BakeSettings) -> (f64, f64, usize) {
    room_a_floor_and_room_b_of("two-rooms", &rooms_in_a_row(2), settings)
}

/// [`room_a_floor_and_room_b`] of `scene`, a version of the two rooms (its floor's instances
/// named `floor…`), imported as `name`.
fn room_a_floor_and_room_b_of(
    name: &str,
    scene: &bevy_radiosity::core::scene::Scene,
    settings: &BakeSettings,
) -> (f64, f64, usize) {
    let imported = import(name, scene, &[]);
    let baked = run(&imported, settings, &[]);
    let (mut room_a_floor, mut room_b, mut room_b_texels) = (0.0f64, 0.0f64, 0);
    for (index, lm) in baked.lightmaps.iter().enumerate() {
        let name = &imported.instances[lm.instance].node_name;
        for (texel, p) in texel_points(&imported, &baked, index) {
            let value = lm.lightmap.texels[texel].element_sum();
            if name.starts_with("floor") && room_of(p) == Some(0) {
                room_a_floor = room_a_floor.max(value);
            }
            if room_of(p) == Some(1) && p.x > 1.0 + WALL + 1e-9 {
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

#[test]
fn no_light_reaches_a_closed_room_over_floor_strips_whose_seams_meet_the_wall() {
    // Strips 1 cm wide: seams on both feet of the slab, where no contact cuts a strip, and
    // strips on both sides touch it. Clusters of strips must not grow across it, or a patch
    // shoots room A's light from room B. Uniform shots (no density to hide it) too.
    let scene = rooms_in_a_row_on_strips(2, WALL / 2.0);
    // No patch has elements on both sides of the slab (clusters 13 strips wide would).
    use bevy_radiosity::core::patches::{Discretization, SubdivisionSettings};
    let d = Discretization::uniform(&scene, &SubdivisionSettings::default()).unwrap();
    let clustered = d.patches.iter().filter(|p| p.element_count > 4).count();
    assert!(clustered > 50, "{clustered} clusters of strips");
    for (p, patch) in d.patches.iter().enumerate() {
        let members = &d.elements
            [patch.first_element as usize..(patch.first_element + patch.element_count) as usize];
        let in_a = members.iter().any(|e| e.centroid.x < 1.0);
        let in_b = members.iter().any(|e| e.centroid.x > 1.0 + WALL);
        assert!(!(in_a && in_b), "patch {p} shoots from both rooms");
    }
    for by_element in [true, false] {
        let mut settings = BakeSettings::default();
        settings.solver.shoot_element_distribution = by_element;
        let (room_a, room_b, texels) =
            room_a_floor_and_room_b_of("two-rooms-strips", &scene, &settings);
        eprintln!(
            "shots by element {by_element}: room A's floor up to {room_a}, room B up to \
             {room_b} ({texels} texels)"
        );
        assert!(texels > 10_000, "{texels} texels in room B");
        assert!(room_a > 0.1, "room A's floor: {room_a}");
        assert!(
            room_b <= 1e-4 * room_a,
            "shots by element {by_element}: room B's brightest texel {room_b} against room \
             A's floor {room_a}"
        );
    }
}

/// Path-traced irradiance (channels summed) at each (point, normal) of `scene`, 2¹⁷ paths each,
/// every one within 1% standard error.
fn path_traced(scene: &bevy_radiosity::core::scene::Scene, probes: &[(DVec3, DVec3)]) -> Vec<f64> {
    use bevy_radiosity::scenes::reference::{PathTracer, surface_of};
    let tracer = PathTracer::new(scene);
    probes
        .iter()
        .enumerate()
        .map(|(k, &(p, n))| {
            let surface = surface_of(scene, p, n).expect("on a surface");
            let (e, error) = tracer.irradiance(p, n, surface, 1 << 17, k as u64);
            assert!(error < 0.01 * e.element_sum(), "{error} of {e}");
            e.element_sum()
        })
        .collect()
}

#[test]
fn a_cube_on_a_floor_casts_its_contact_shadow() {
    use bevy_radiosity::bake::Probe;
    let scene = room_with_a_cube(0.3);
    // The floor 1.5 cm, 5 cm and 20 cm in front of the cube's front face, and that face 1.5 cm
    // above the floor.
    let probes: Vec<(DVec3, DVec3)> = vec![
        (DVec3::new(0.5, 0.0, 0.665), DVec3::Y),
        (DVec3::new(0.5, 0.0, 0.7), DVec3::Y),
        (DVec3::new(0.5, 0.0, 0.85), DVec3::Y),
        (DVec3::new(0.5, 0.015, 0.65), DVec3::Z),
    ];
    let reference = path_traced(&scene, &probes);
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

/// Per named instance, the mean texel value (channels summed) over the texels within `radius`
/// of `centre`, and how many there were.
fn mean_near(
    imported: &bevy_radiosity::io::gltf_import::ImportedScene,
    baked: &bevy_radiosity::bake::Baked,
    name: &str,
    centre: DVec3,
    radius: f64,
) -> (f64, usize) {
    mean_near_where(imported, baked, |n| n == name, centre, radius)
}

/// [`mean_near`] over the instances whose name `keep` accepts, together.
fn mean_near_where(
    imported: &bevy_radiosity::io::gltf_import::ImportedScene,
    baked: &bevy_radiosity::bake::Baked,
    keep: impl Fn(&str) -> bool,
    centre: DVec3,
    radius: f64,
) -> (f64, usize) {
    let (mut sum, mut count) = (0.0, 0);
    for (index, lm) in baked.lightmaps.iter().enumerate() {
        if !keep(&imported.instances[lm.instance].node_name) {
            continue;
        }
        for (texel, p) in texel_points(imported, baked, index) {
            if p.distance(centre) <= radius {
                sum += lm.lightmap.texels[texel].element_sum();
                count += 1;
            }
        }
    }
    (sum / count.max(1) as f64, count)
}

#[test]
fn coplanar_overlapping_faces_both_read_the_single_faces_light() {
    let settings = BakeSettings::default();
    let single = import("single-floor", &lit_room(vec![]), &[]);
    let single_baked = run(&single, &settings, &[]);
    let doubled = import("doubled-floor", &lit_room(decal_and_duplicate()), &[]);
    let doubled_baked = run(&doubled, &settings, &[]);
    assert_eq!(doubled_baked.report.coincident_surfaces, 2);
    assert!(doubled_baked.report.energy_relative_error < 1e-9);
    // Each face reads the single floor's light, under the decal and beside it (texels within
    // 5 cm of each point, averaged).
    for (centre, faces) in [
        (
            DVec3::new(0.5, 0.0, 0.5),
            &["floor", "decal", "floor again"][..],
        ),
        (
            DVec3::new(0.3, 0.0, 0.7),
            &["floor", "decal", "floor again"][..],
        ),
        (DVec3::new(0.1, 0.0, 0.1), &["floor", "floor again"][..]),
    ] {
        let (truth, n) = mean_near(&single, &single_baked, "floor", centre, 0.05);
        assert!(n > 10 && truth > 0.1, "{n} texels, {truth}");
        for name in faces {
            let (value, n) = mean_near(&doubled, &doubled_baked, name, centre, 0.05);
            eprintln!("{name} at {centre}: {value} against {truth} ({n} texels)");
            assert!(n > 10, "{name}: {n} texels");
            assert!(
                (value / truth - 1.0).abs() < 0.02,
                "{name} at {centre}: {value} against the single floor's {truth}"
            );
        }
    }
}

#[test]
fn a_floor_of_slivers_reads_the_single_floors_light_shot_from_few_patches() {
    let settings = BakeSettings::default();
    let single = import("single-floor-slivers", &lit_room(vec![]), &[]);
    let single_baked = run(&single, &settings, &[]);
    // 1,000 strips 1 m by 1 mm: cut alone, 4,000 patches far thinner than an element.
    let slivers = import("slivered-floor", &slivered_floor(1000), &[]);
    let slivers_baked = run(&slivers, &settings, &[]);
    let (single_patches, sliver_patches) =
        (single_baked.report.patches, slivers_baked.report.patches);
    use bevy_radiosity::core::patches::{Discretization, SubdivisionSettings};
    let unclustered = SubdivisionSettings {
        cluster_angle_degrees: 0.0,
        ..SubdivisionSettings::default()
    };
    let alone = Discretization::uniform(&slivered_floor(1000), &unclustered)
        .unwrap()
        .patches
        .len();
    eprintln!(
        "patches: single floor {single_patches}, slivers {sliver_patches}, slivers unclustered \
         {alone}"
    );
    assert!(alone > 10 * sliver_patches, "{alone} patches unclustered");
    assert!(
        sliver_patches <= 2 * single_patches,
        "{sliver_patches} patches against the single floor's {single_patches}"
    );
    assert!(slivers_baked.report.energy_relative_error < 1e-9);
    let strip = |n: &str| n.starts_with("floor strip");
    for centre in [
        DVec3::new(0.5, 0.0, 0.5),
        DVec3::new(0.3, 0.0, 0.7),
        DVec3::new(0.1, 0.0, 0.1),
        DVec3::new(0.9, 0.0, 0.4),
    ] {
        let (truth, n) = mean_near(&single, &single_baked, "floor", centre, 0.05);
        assert!(n > 10 && truth > 0.1, "{n} texels, {truth}");
        let (value, n) = mean_near_where(&slivers, &slivers_baked, strip, centre, 0.05);
        eprintln!("strips at {centre}: {value} against {truth} ({n} texels)");
        assert!(n > 10, "{n} texels");
        assert!(
            (value / truth - 1.0).abs() < 0.02,
            "strips at {centre}: {value} against the single floor's {truth}"
        );
    }
}

#[test]
fn floor_tiles_that_overlap_both_read_the_single_floors_light() {
    let settings = BakeSettings::default();
    let single = import("single-floor-tiles", &lit_room(vec![]), &[]);
    let single_baked = run(&single, &settings, &[]);
    let tiles = import("overlapping-tiles", &overlapping_tiles(), &[]);
    let tiles_baked = run(&tiles, &settings, &[]);
    assert_eq!(tiles_baked.report.coincident_surfaces, 0);
    assert!(tiles_baked.report.energy_relative_error < 1e-9);
    // In the overlap (x = 0.5) both tiles, beside it each alone.
    for (centre, faces) in [
        (DVec3::new(0.5, 0.0, 0.5), &["floor a", "floor b"][..]),
        (DVec3::new(0.5, 0.0, 0.15), &["floor a", "floor b"][..]),
        (DVec3::new(0.2, 0.0, 0.5), &["floor a"][..]),
        (DVec3::new(0.8, 0.0, 0.3), &["floor b"][..]),
    ] {
        let (truth, n) = mean_near(&single, &single_baked, "floor", centre, 0.05);
        assert!(n > 10 && truth > 0.1, "{n} texels, {truth}");
        for name in faces {
            let (value, n) = mean_near(&tiles, &tiles_baked, name, centre, 0.05);
            eprintln!("{name} at {centre}: {value} against {truth} ({n} texels)");
            assert!(n > 10, "{name}: {n} texels");
            assert!(
                (value / truth - 1.0).abs() < 0.02,
                "{name} at {centre}: {value} against the single floor's {truth}"
            );
        }
    }
    // Uncut, both tiles are modelled over the overlap, where each seals the other: the test
    // sees what it guards against.
    let mut uncut = settings;
    uncut.subdivision.cut_at_contacts = false;
    let uncut_baked = run(&tiles, &uncut, &[]);
    let centre = DVec3::new(0.5, 0.0, 0.5);
    let (truth, _) = mean_near(&single, &single_baked, "floor", centre, 0.05);
    let (value, _) = mean_near(&tiles, &uncut_baked, "floor a", centre, 0.05);
    eprintln!("uncut: floor a at {centre}: {value} against {truth}");
    assert!(value < 0.8 * truth, "uncut: {value} against {truth}");
}

#[test]
fn one_sided_geometry_seen_from_behind_blocks_and_its_front_is_lit() {
    use bevy_radiosity::bake::Probe;
    let scene = one_sided_shelf();
    let probes: Vec<(DVec3, DVec3)> = vec![
        (DVec3::new(0.5, 0.0, 0.5), DVec3::Y),
        (DVec3::new(0.35, 0.0, 0.5), DVec3::Y),
        (DVec3::new(0.5, 0.5, 0.5), DVec3::NEG_Y),
        (DVec3::new(0.5, 0.0, 0.9), DVec3::Y),
    ];
    let reference = path_traced(&scene, &probes);
    let imported = import("one-sided-shelf", &scene, &[]);
    let points: Vec<Probe> = probes.iter().map(|&(p, n)| Probe { p, n }).collect();
    let baked = run(&imported, &BakeSettings::default(), &points);
    let values: Vec<f64> = baked
        .probes
        .iter()
        .map(|p| p.irradiance.expect("on a surface").element_sum())
        .collect();
    eprintln!("reference {reference:?}\nbaked {values:?}");
    // Within 3% of the reference at every probe (it measures 0.6% at worst; the reference's
    // standard error is under 1%); the shelf's shadow on the floor as deep as the reference's.
    for (k, (value, truth)) in values.iter().zip(&reference).enumerate() {
        assert!(
            (value / truth - 1.0).abs() < 0.03,
            "probe {k}: {value} against {truth}"
        );
    }
    assert!(values[0] < 0.7 * values[3]);
    // The light the shelf's back stops is absorbed, and the books say so.
    let energy = &baked.report.energy;
    assert!(energy.back_face.x > 1e-3 * energy.emitted.x, "{energy:?}");
    assert!(baked.report.energy_relative_error < 1e-9);
}

/// Millimetre triangles on a 10 m ground in a sun, against their closed forms
/// ([`huge_and_tiny`]).
#[test]
fn huge_and_tiny_triangles_in_one_scene_read_the_closed_form() {
    use bevy_radiosity::bake::Probe;
    let (scene, sun, answers) = huge_and_tiny(5.0);
    let mm = TINY;
    let imported = import("huge-and-tiny", &scene, &[sun.light()]);
    let probes = [
        Probe {
            p: DVec3::new(4.0, 0.0, -3.0),
            n: DVec3::Y,
        },
        Probe {
            p: DVec3::new(3.0003, 1e-4, 3.0003),
            n: DVec3::Y,
        },
        Probe {
            p: DVec3::new(-2.0, 5e-4 + 0.3 * mm, -2.0 - 0.5 * mm),
            n: DVec3::X,
        },
    ];
    let baked = run(&imported, &BakeSettings::default(), &probes);
    assert!(
        baked.report.warnings.is_empty(),
        "{:?}",
        baked.report.warnings
    );
    assert_eq!(baked.report.unit_scale, 1.0);
    let truth = answers.map(|(_, e)| e);
    // Direct light is exact at every point, the standing triangle's reflected light gathered
    // (a surface smaller than one element is in the default gather's scope).
    let bound = [1e-6, 1e-6, 0.02];
    for (k, probe) in baked.probes.iter().enumerate() {
        let e = probe.irradiance.expect("on a surface").x;
        eprintln!("probe {k}: {e} against {}", truth[k]);
        assert!(
            (e / truth[k] - 1.0).abs() < bound[k],
            "probe {k}: {e} against {}",
            truth[k]
        );
    }
    // Every texel of each lightmap, the dilated ones around the tiny triangles' included.
    for lm in &baked.lightmaps {
        let name = imported.instances[lm.instance].node_name.as_str();
        let k = answers.iter().position(|(n, _)| *n == name).unwrap();
        let covered = lm.lightmap.texels.iter().filter(|t| t.x > 0.0);
        for t in covered {
            let e = t.x * std::f64::consts::PI;
            assert!(
                (e / truth[k] - 1.0).abs() < bound[k],
                "{name}: {e} against {}",
                truth[k]
            );
        }
    }
}
