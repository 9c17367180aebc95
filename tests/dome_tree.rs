//! The 2D tree selects exactly what a brute-force test selects, and that selection is exactly the
//! set of cell directions whose ray from the centre hits the receiver above the horizon.

use bevy_radiosity::core::dome::{DeltaRule, Dome, SphericalRegion};
use bevy_radiosity::core::formfactor::Receiver;
use bevy_radiosity::core::geometry::SmallPolygon;
use glam::{DQuat, DVec3};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// A random convex triangle or quad somewhere around the origin, not through it.
fn random_polygon(rng: &mut Pcg64) -> Vec<DVec3> {
    let centre = DVec3::new(
        rng.random_range(-2.0..2.0),
        rng.random_range(-2.0..2.0),
        rng.random_range(-1.0..2.0),
    );
    let normal = DVec3::new(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    )
    .normalize_or(DVec3::Z);
    let frame = bevy_radiosity::core::geometry::Frame::from_normal(normal);
    let size = rng.random_range(0.01..1.5);
    let sides = if rng.random_bool(0.5) { 3 } else { 4 };
    let phase = rng.random_range(0.0..1.0);
    (0..sides)
        .map(|k| {
            let a = (k as f64 + phase) * std::f64::consts::TAU / sides as f64;
            centre + (frame.tangent * a.cos() + frame.bitangent * a.sin()) * size
        })
        .collect()
}

fn check_dome(dome: &Dome, rng: &mut Pcg64, polygons: usize) -> (usize, usize) {
    let (mut tested, mut crossing) = (0, 0);
    let mut selected_total = 0;
    while tested < polygons {
        let polygon = random_polygon(rng);
        if polygon.iter().any(|v| v.z > 0.0) && polygon.iter().any(|v| v.z < 0.0) {
            crossing += 1;
        }
        let above = SmallPolygon::from_slice(&polygon).clip_through_origin(DVec3::Z);
        let Some(region) = SphericalRegion::new(&above) else {
            continue;
        };
        tested += 1;
        let mut by_tree = Vec::new();
        dome.covered_cells(&region, |slot| by_tree.push(slot));
        let mut by_brute = Vec::new();
        dome.covered_cells_brute_force(&region, |slot| by_brute.push(slot));
        by_tree.sort();
        assert_eq!(by_tree, by_brute, "polygon {polygon:?}");
        selected_total += by_tree.len();
        // Exactness: a cell is selected iff its centre ray hits the polygon, away from borders.
        let receiver = Receiver::new(&polygon, 0, 0);
        let selected: std::collections::HashSet<usize> = by_tree.into_iter().collect();
        for (slot, d) in dome
            .directions
            .iter()
            .enumerate()
            .filter(|(_, d)| d.z >= 0.0)
        {
            let hit = receiver.intersect(DVec3::ZERO, *d).is_some();
            if hit != selected.contains(&slot) {
                let near_border = distance_to_border(&polygon, *d) < 1e-9;
                assert!(
                    near_border,
                    "cell {slot} ({d:?}): hit {hit}, selected {}",
                    !hit
                );
            }
        }
    }
    assert!(selected_total > 0);
    (tested, crossing)
}

/// Smallest |sin| angle between `d` and the planes through the origin and each edge, or the horizon.
fn distance_to_border(polygon: &[DVec3], d: DVec3) -> f64 {
    let n = polygon.len();
    let edges = (0..n).map(|k| {
        polygon[k]
            .cross(polygon[(k + 1) % n])
            .normalize()
            .dot(d)
            .abs()
    });
    edges.fold(d.z.abs(), f64::min)
}

#[test]
fn the_tree_matches_brute_force_on_random_polygons_crossing_the_horizon() {
    let mut rng = Pcg64::seed_from_u64(2024);
    for (frequency, orientation) in [
        (7, DQuat::IDENTITY),
        (
            16,
            bevy_radiosity::core::dome::uniform_rotation(0.1, 0.5, 0.8),
        ),
    ] {
        let dome = Dome::hemisphere(frequency, orientation, DeltaRule::Exact);
        let (tested, crossing) = check_dome(&dome, &mut rng, 1000);
        assert_eq!(tested, 1000);
        assert!(
            crossing > 200,
            "only {crossing} polygons crossed the horizon"
        );
    }
}

#[test]
fn both_halves_of_the_sphere_select_like_brute_force() {
    let mut rng = Pcg64::seed_from_u64(99);
    let sphere = Dome::sphere(12);
    let offset = sphere.directions.iter().filter(|d| d.z >= 0.0).count();
    let mut checked = 0;
    while checked < 1000 {
        let polygon = random_polygon(&mut rng);
        // Below the equator, mirrored, as the projector queries the lower half.
        let below = SmallPolygon::from_slice(&polygon).clip_through_origin(-DVec3::Z);
        if below.is_empty() {
            continue;
        }
        let mirrored: Vec<DVec3> = below
            .vertices()
            .iter()
            .map(|v| DVec3::new(v.x, v.y, -v.z))
            .collect();
        let Some(region) = SphericalRegion::new(&SmallPolygon::from_slice(&mirrored)) else {
            continue;
        };
        checked += 1;
        let mut by_tree = Vec::new();
        sphere.covered_cells_lower(&region, |slot| by_tree.push(slot));
        by_tree.sort();
        let by_brute: Vec<usize> = (offset..sphere.len())
            .filter(|&slot| {
                let d = sphere.directions[slot];
                region.contains(DVec3::new(d.x, d.y, -d.z))
            })
            .collect();
        assert_eq!(by_tree, by_brute);
    }
}
