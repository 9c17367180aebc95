//! Form factors against closed forms and hard cases, for the dome AND the hemicube at default
//! settings. Every reference is a formula evaluated here (Howell's catalog, Lambert's formula).

mod common;

use bevy_radiosity::core::formfactor::analytic::{
    area_to_polygon_form_factor, point_to_polygon_form_factor,
};
use bevy_radiosity::core::formfactor::area::area_form_factors;
use bevy_radiosity::core::formfactor::closed_form::*;
use bevy_radiosity::core::formfactor::{
    DomeProjector, DomeSettings, RayCastProjector, RayCastSettings,
};
use bevy_radiosity::core::pair::{PairMethod, PairSettings};
use common::*;
use glam::DVec3;

const TOLERANCE: f64 = 0.01;

/// Mean of the point form factor from the origin (facing +z) to receiver 0 over `seeds` shots.
fn mean_over_seeds(
    projector: &dyn bevy_radiosity::core::formfactor::Projector,
    set: &bevy_radiosity::core::formfactor::ReceiverSet,
    seeds: u64,
) -> f64 {
    (0..seeds)
        .map(|seed| point_form_factors(projector, DVec3::ZERO, DVec3::Z, set, seed).0[0])
        .sum::<f64>()
        / seeds as f64
}

fn evaluate(pair: &bevy_radiosity::core::pair::Pair, method: PairMethod) -> f64 {
    let result = pair
        .evaluate(&PairSettings {
            method,
            ..Default::default()
        })
        .unwrap();
    assert!(result.value.is_finite());
    result.value
}

#[test]
fn parallel_unit_squares_at_distance_one_c11() {
    let truth = parallel_rectangles(1.0, 1.0, 1.0);
    assert!((truth - 0.199825).abs() < 1e-6);
    let pair = pair(
        rect_z(0.0, 1.0, 0.0, 1.0, 0.0, true),
        rect_z(0.0, 1.0, 0.0, 1.0, 1.0, false),
        vec![],
    );
    for method in [PairMethod::Dome, PairMethod::Hemicube, PairMethod::Analytic] {
        let f = evaluate(&pair, method);
        assert!(
            relative_error(f, truth) < TOLERANCE,
            "{method:?}: {f} vs {truth}"
        );
    }
}

#[test]
fn perpendicular_unit_squares_sharing_an_edge_c14() {
    let truth = perpendicular_rectangles_common_edge(1.0, 1.0, 1.0);
    assert!((truth - 0.200044).abs() < 1e-6);
    let (floor, wall) = floor_and_wall(1.0, 1.0);
    let pair = pair(floor, wall, vec![]);
    for method in [PairMethod::Dome, PairMethod::Hemicube, PairMethod::Analytic] {
        let f = evaluate(&pair, method);
        assert!(
            relative_error(f, truth) < TOLERANCE,
            "{method:?}: {f} vs {truth}"
        );
    }
}

/// Point estimates vary from shot to shot with the dome's random rotation (that is what makes
/// them unbiased): over 16 seeded shots — the number of shooting points a patch uses by default —
/// the mean must be within 1%, and a single shot within 1% RMS.
fn check_point_estimates(
    set: &bevy_radiosity::core::formfactor::ReceiverSet,
    truth: f64,
    label: &str,
) {
    for projector in default_projectors() {
        let errors: Vec<f64> = (0..16)
            .map(|seed| {
                point_form_factors(projector.as_ref(), DVec3::ZERO, DVec3::Z, set, seed).0[0]
                    / truth
                    - 1.0
            })
            .collect();
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
        assert!(
            mean.abs() < TOLERANCE,
            "{} {label}: mean error {mean}",
            projector.name()
        );
        assert!(
            rms < TOLERANCE,
            "{} {label}: single-shot RMS error {rms}",
            projector.name()
        );
    }
}

#[test]
fn differential_element_to_coaxial_disk() {
    for (r, h) in [(1.0, 1.0), (0.5, 2.0), (3.0, 1.0)] {
        let truth = differential_to_coaxial_disk(r, h);
        check_point_estimates(
            &receivers(&[disk_facing_down(r, h, 512)]),
            truth,
            &format!("r={r} h={h}"),
        );
    }
}

#[test]
fn differential_element_to_parallel_rectangle_at_its_corner_b3() {
    let truth = differential_to_parallel_rectangle_corner(1.0, 1.0, 1.0);
    assert!((truth - 0.138532).abs() < 1e-6);
    check_point_estimates(
        &receivers(&[points(&rect_z(0.0, 1.0, 0.0, 1.0, 1.0, false))]),
        truth,
        "B-3",
    );
    // Lambert's formula is exact here.
    let exact = point_to_polygon_form_factor(
        DVec3::ZERO,
        DVec3::Z,
        &points(&rect_z(0.0, 1.0, 0.0, 1.0, 1.0, false)),
    );
    assert!((exact - truth).abs() < 1e-12);
}

#[test]
fn a_receiver_straddling_the_horizon_counts_only_above_it() {
    // A wall x = 1 facing −x, y ∈ [−0.5, 0.5], z ∈ [−1, 1]: only z ≥ 0 is visible from the origin.
    let wall = vec![
        DVec3::new(1.0, -0.5, -1.0),
        DVec3::new(1.0, -0.5, 1.0),
        DVec3::new(1.0, 0.5, 1.0),
        DVec3::new(1.0, 0.5, -1.0),
    ];
    let upper_half = vec![
        DVec3::new(1.0, -0.5, 0.0),
        DVec3::new(1.0, -0.5, 1.0),
        DVec3::new(1.0, 0.5, 1.0),
        DVec3::new(1.0, 0.5, 0.0),
    ];
    let truth = point_to_polygon_form_factor(DVec3::ZERO, DVec3::Z, &upper_half);
    assert!((point_to_polygon_form_factor(DVec3::ZERO, DVec3::Z, &wall) - truth).abs() < 1e-12);
    let set = receivers(&[wall]);
    for projector in default_projectors() {
        let mean = mean_over_seeds(projector.as_ref(), &set, 8);
        assert!(
            relative_error(mean, truth) < TOLERANCE,
            "{}: {mean} vs {truth}",
            projector.name()
        );
    }
}

#[test]
fn a_receiver_entirely_behind_gets_exactly_zero_and_a_back_face_gets_nothing() {
    let behind = points(&rect_z(-1.0, 1.0, -1.0, 1.0, -1.0, true));
    let facing_away = points(&rect_z(-1.0, 1.0, -1.0, 1.0, 1.0, true));
    let set = receivers(&[behind, facing_away]);
    for projector in default_projectors() {
        let (f, loss) = point_form_factors(projector.as_ref(), DVec3::ZERO, DVec3::Z, &set, 3);
        assert_eq!(f[0], 0.0, "{}", projector.name());
        assert_eq!(f[1], 0.0, "{}", projector.name());
        // The back face still occludes: what it blocks is booked, not lost.
        let truth = point_to_polygon_form_factor(
            DVec3::ZERO,
            DVec3::Z,
            &points(&rect_z(-1.0, 1.0, -1.0, 1.0, 1.0, false)),
        );
        assert!(relative_error(loss.back_face, truth) < TOLERANCE);
        assert!((loss.back_face + loss.escaped - 1.0).abs() < 1e-12);
    }
}

#[test]
fn an_occluder_hiding_half_the_receiver() {
    // From the origin, an occluder at z = 1 over x ∈ [0, 0.6] casts its shadow exactly on the half
    // x ≥ 0 of the receiver [−1, 1]² at z = 2: what remains is the other half, by Lambert.
    let receiver = points(&rect_z(-1.0, 1.0, -1.0, 1.0, 2.0, false));
    let occluder = points(&rect_z(0.0, 0.6, -0.6, 0.6, 1.0, false));
    let truth = point_to_polygon_form_factor(
        DVec3::ZERO,
        DVec3::Z,
        &points(&rect_z(-1.0, 0.0, -1.0, 1.0, 2.0, false)),
    );
    let set = receivers(&[receiver, occluder]);
    let mut projectors = default_projectors();
    projectors.push(Box::new(RayCastProjector::new(RayCastSettings {
        rays: 1 << 16,
    })));
    for projector in projectors {
        let mean = mean_over_seeds(projector.as_ref(), &set, 8);
        assert!(
            relative_error(mean, truth) < TOLERANCE,
            "{}: {mean} vs {truth}",
            projector.name()
        );
    }
}

#[test]
fn partial_occlusion_between_areas_agrees_with_monte_carlo() {
    let pair = pair(
        rect_z(0.0, 1.0, 0.0, 1.0, 0.0, true),
        rect_z(0.0, 1.0, 0.0, 1.0, 1.0, false),
        vec![rect_z(0.0, 0.5, -0.5, 1.5, 0.5, false)],
    );
    let reference = pair
        .evaluate(&PairSettings {
            method: PairMethod::Raycast,
            samples: Some(1024),
            rays: Some(4096),
            ..Default::default()
        })
        .unwrap()
        .value;
    let unoccluded = parallel_rectangles(1.0, 1.0, 1.0);
    assert!(
        reference < 0.75 * unoccluded && reference > 0.25 * unoccluded,
        "{reference}"
    );
    for method in [PairMethod::Dome, PairMethod::Hemicube] {
        let f = evaluate(&pair, method);
        assert!(
            relative_error(f, reference) < TOLERANCE,
            "{method:?}: {f} vs {reference}"
        );
    }
}

#[test]
fn grazing_receivers_stay_finite_and_close() {
    // A far strip barely above the shooter's plane, and one exactly in it (F = 0 edge-on).
    let low = points(&rect_z(5.0, 6.0, -0.5, 0.5, 1e-3, false));
    let edge_on = points(&rect_z(5.0, 6.0, 1.0, 2.0, 0.0, false));
    let truth = point_to_polygon_form_factor(DVec3::ZERO, DVec3::Z, &low);
    let set = receivers(&[low, edge_on]);
    for projector in default_projectors() {
        let (f, loss) = point_form_factors(projector.as_ref(), DVec3::ZERO, DVec3::Z, &set, 1);
        assert!(f.iter().all(|v| v.is_finite() && *v >= 0.0));
        assert!(loss.escaped.is_finite());
        assert!(
            (f[0] - truth).abs() < 1e-5,
            "{}: {} vs {truth}",
            projector.name(),
            f[0]
        );
        assert_eq!(f[1], 0.0);
    }
}

#[test]
fn a_receiver_much_smaller_than_a_cell_is_unbiased_over_rotations() {
    // Frequency 8: 656 cells of about 9.6e-3 sr; the receiver subtends about 1e-3 sr (a tenth of a
    // cell), so a fixed dome would see it in whole cells or not at all.
    let dome = DomeProjector::new(DomeSettings {
        frequency: 8,
        ..Default::default()
    });
    let cell = 2.0 * std::f64::consts::PI / dome.cells_per_shot() as f64;
    let centre = DVec3::new(3.0, 1.5, 4.0);
    let towards = -centre.normalize();
    let frame = bevy_radiosity::core::geometry::Frame::from_normal(towards);
    let half = 0.5 * (1e-3f64).sqrt() * centre.length();
    let receiver: Vec<DVec3> = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
        .iter()
        .map(|(a, b)| centre + frame.tangent * (a * half) + frame.bitangent * (b * half))
        .collect();
    let omega = bevy_radiosity::core::geometry::polygon_solid_angle(&receiver);
    assert!(omega < 0.15 * cell, "receiver {omega} sr vs cell {cell} sr");
    let truth = point_to_polygon_form_factor(DVec3::ZERO, DVec3::Z, &receiver);
    let set = receivers(&[receiver]);
    let shots = 400_000;
    let mut sum = 0.0;
    let mut hits = 0;
    for seed in 0..shots {
        let (f, _) = point_form_factors(&dome, DVec3::ZERO, DVec3::Z, &set, seed);
        sum += f[0];
        hits += (f[0] > 0.0) as usize;
    }
    let mean = sum / shots as f64;
    assert!(hits > 0 && hits < shots as usize);
    assert!(
        relative_error(mean, truth) < 0.02,
        "mean {mean} vs {truth} ({hits} hits)"
    );
}

#[test]
fn from_the_centre_of_a_closed_cube_face_the_form_factors_sum_to_one() {
    let cube = closed_unit_cube();
    let set = receivers(&cube[1..]);
    for projector in default_projectors() {
        for seed in 0..3 {
            let (f, loss) = point_form_factors(
                projector.as_ref(),
                DVec3::new(0.5, 0.5, 0.0),
                DVec3::Z,
                &set,
                seed,
            );
            let sum: f64 = f.iter().sum();
            assert!(
                (sum - 1.0).abs() < 1e-3,
                "{}: Σ F = {sum}",
                projector.name()
            );
            assert!(loss.escaped < 1e-3 && loss.back_face == 0.0);
            // And each face against Lambert: the opposite face is C-11's point version.
            let top = point_to_polygon_form_factor(DVec3::new(0.5, 0.5, 0.0), DVec3::Z, &cube[5]);
            assert!(
                relative_error(f[4], top) < TOLERANCE,
                "{}: {} vs {top}",
                projector.name(),
                f[4]
            );
        }
    }
}

/// The six inward faces of [0,1]³: bottom, four sides, top.
fn closed_unit_cube() -> Vec<Vec<DVec3>> {
    bevy_radiosity::scenes::room::closed_box(1.0, DVec3::ZERO, DVec3::ZERO)
        .surfaces
        .into_iter()
        .map(|s| s.vertices)
        .collect()
}

#[test]
fn closed_cube_faces_sum_to_one_as_areas_too() {
    let cube = closed_unit_cube();
    let set = receivers(&cube[1..]);
    for projector in default_projectors() {
        let (f, _) = area_form_factors(
            projector.as_ref(),
            &cube[0],
            None,
            &set,
            &bevy_radiosity::core::formfactor::area::AreaSampling {
                points: 16,
                near_field_points: 0,
                reciprocal_near_field: false,
            },
            bevy_radiosity::core::geometry::Placement::Centroid,
            None,
            9,
        );
        let sum = f.sum();
        assert!(
            (sum - 1.0).abs() < 1e-3,
            "{}: Σ F = {sum}",
            projector.name()
        );
    }
}

#[test]
fn reciprocity_on_the_perpendicular_pair() {
    // Floor 1 × 2 (area 2) and wall 1 × 1 (area 1) sharing the unit edge: A_i F_ij = A_j F_ji.
    let (floor, wall) = floor_and_wall(2.0, 1.0);
    let truth = perpendicular_rectangles_common_edge(2.0, 1.0, 1.0);
    for method in [PairMethod::Dome, PairMethod::Hemicube] {
        let forward = evaluate(&pair(floor.clone(), wall.clone(), vec![]), method);
        let backward = evaluate(&pair(wall.clone(), floor.clone(), vec![]), method);
        assert!(
            relative_error(2.0 * forward, backward) < TOLERANCE,
            "{method:?}: 2·{forward} vs {backward}"
        );
        assert!(
            relative_error(forward, truth) < TOLERANCE,
            "{method:?}: {forward} vs {truth}"
        );
    }
    let exact = area_to_polygon_form_factor(&points(&floor), &points(&wall), 4096);
    assert!(relative_error(exact, truth) < 1e-3);
}

#[test]
fn centre_only_shooting_shows_the_proximity_error() {
    // The reason patches shoot from several points: from the centre alone, F is 20% high.
    let from = points(&rect_z(0.0, 1.0, 0.0, 1.0, 0.0, true));
    let to = points(&rect_z(0.0, 1.0, 0.0, 1.0, 1.0, false));
    let centre_only = area_to_polygon_form_factor(&from, &to, 1);
    let truth = parallel_rectangles(1.0, 1.0, 1.0);
    assert!(relative_error(centre_only, truth) > 0.19);
    assert!(relative_error(area_to_polygon_form_factor(&from, &to, 256), truth) < 1e-3);
}

/// The dome's item buffer filled by projection (the paper) and by one ray per cell (large
/// scenes) is the same buffer: on the Cornell box, blocks occluding, every element's form factor
/// agrees from the light, the floor and a block's side, over several rotations. A cell centre
/// lying exactly on an edge shared by two elements could go either way; allow one cell's delta.
#[test]
fn traced_and_projected_dome_item_buffers_agree() {
    use bevy_radiosity::core::formfactor::{DomeVisibility, Projector, ReceiverSet, Shooter};
    use bevy_radiosity::core::patches::{Discretization, SubdivisionSettings};
    let scene = bevy_radiosity::scenes::cornell::cornell_box();
    let d = Discretization::uniform(&scene, &SubdivisionSettings::default()).unwrap();
    let set = ReceiverSet::from_elements(&d.elements);
    let dome = |visibility| {
        DomeProjector::new(DomeSettings {
            frequency: 16,
            visibility,
            ..Default::default()
        })
    };
    let (project, trace) = (dome(DomeVisibility::Project), dome(DomeVisibility::Trace));
    let largest_delta = 4.0 / project.cells_per_shot() as f64;
    let shooters: Vec<&bevy_radiosity::core::patches::Patch> = ["light", "floor", "short_block"]
        .iter()
        .map(|name| {
            d.patches
                .iter()
                .find(|p| scene.surfaces[p.surface as usize].name.starts_with(name))
                .unwrap_or_else(|| panic!("no {name} patch"))
        })
        .collect();
    for patch in shooters {
        for seed in 0..4 {
            let shooter = Shooter {
                origin: bevy_radiosity::core::geometry::centroid(&patch.vertices),
                normal: patch.normal,
                surface: Some(patch.surface),
                seed,
            };
            let mut a = vec![0.0f64; set.id_count()];
            let mut b = vec![0.0f64; set.id_count()];
            let loss_a = project.shoot(&shooter, &set, &mut a);
            let loss_b = trace.shoot(&shooter, &set, &mut b);
            let difference: f64 = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).sum();
            assert!(
                difference <= 2.0 * largest_delta,
                "{}: Σ|ΔF| = {difference}",
                scene.surfaces[patch.surface as usize].name
            );
            assert!((loss_a.escaped - loss_b.escaped).abs() <= largest_delta);
            let total: f64 = b.iter().sum::<f64>() + loss_b.escaped + loss_b.back_face;
            assert!((total - 1.0).abs() < 1e-9, "traced deltas sum to {total}");
        }
    }
}

#[test]
fn a_shooter_lit_on_one_half_shoots_as_that_half() {
    // A 1 × 2 floor against a unit wall on its short edge, bright only on the half that touches
    // the wall: it shoots as that unit square would (C-14, 0.2000), not as the whole floor (a
    // uniform 1 × 2 shooter, 0.1494). 512 points stratify it as 16 × 32 squares, so no stratum
    // straddles the lit half's edge (a straddling one counts as wholly lit or wholly dark).
    let (floor, wall) = floor_and_wall(2.0, 1.0);
    let set = receivers(&[points(&wall)]);
    let near_half = |p: DVec3| if p.y < 1.0 { 1.0 } else { 0.0 };
    let half = perpendicular_rectangles_common_edge(1.0, 1.0, 1.0);
    let whole = perpendicular_rectangles_common_edge(2.0, 1.0, 1.0);
    for projector in default_projectors() {
        let shoot = |density: Option<&(dyn Fn(DVec3) -> f64 + Sync)>| {
            area_form_factors(
                projector.as_ref(),
                &points(&floor),
                None,
                &set,
                &bevy_radiosity::core::formfactor::area::AreaSampling {
                    points: 4,
                    near_field_points: 512,
                    reciprocal_near_field: false,
                },
                bevy_radiosity::core::geometry::Placement::Centroid,
                density,
                3,
            )
            .0
            .get(0)
        };
        let (lit, uniform) = (shoot(Some(&near_half)), shoot(None));
        assert!(
            relative_error(lit, half) < TOLERANCE,
            "{}: {lit} vs {half}",
            projector.name()
        );
        assert!(
            relative_error(uniform, whole) < TOLERANCE,
            "{}: {uniform} vs {whole}",
            projector.name()
        );
    }
}

#[test]
fn a_receiver_smaller_than_a_near_field_stratum_takes_its_value_by_reciprocity() {
    // A wall strip 1 cm high standing on the edge of a unit floor (C-14): its light comes from
    // the floor's first centimetres, which the 64 strata of the near-field correction (1/8 wide)
    // sample only at their centres 1/16 away. By reciprocity, from points on the strip, the
    // value is within a percent of the closed form; from the strata it is not.
    let (floor, _) = floor_and_wall(1.0, 1.0);
    let strip = vec![
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(0.0, 0.0, 0.01),
        DVec3::new(1.0, 0.0, 0.01),
        DVec3::new(1.0, 0.0, 0.0),
    ];
    let set = receivers(&[strip]);
    let exact = perpendicular_rectangles_common_edge(1.0, 0.01, 1.0);
    for projector in default_projectors() {
        let shoot = |reciprocal_near_field| {
            area_form_factors(
                projector.as_ref(),
                &points(&floor),
                None,
                &set,
                &bevy_radiosity::core::formfactor::area::AreaSampling {
                    points: 4,
                    near_field_points: 64,
                    reciprocal_near_field,
                },
                bevy_radiosity::core::geometry::Placement::Centroid,
                None,
                3,
            )
            .0
            .get(0)
        };
        let (strata, reciprocal) = (shoot(false), shoot(true));
        println!(
            "{}: exact {exact:.5}, strata {strata:.5} ({:+.1}%), reciprocity {reciprocal:.5} ({:+.2}%)",
            projector.name(),
            100.0 * (strata / exact - 1.0),
            100.0 * (reciprocal / exact - 1.0)
        );
        assert!(relative_error(reciprocal, exact) < TOLERANCE);
        assert!(relative_error(strata, exact) > 5.0 * relative_error(reciprocal, exact));
    }
}

#[test]
fn a_receiver_smaller_than_a_dome_cell_is_unbiased_by_default() {
    // A unit square and a 4 cm square 3 m above it, facing it off its axis: 1.6e-4 sr, a
    // quarter of a dome cell at the default frequency 32 (10,240 cells, 6.1e-4 sr each).
    let pair = bevy_radiosity::core::pair::Pair {
        from: vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ],
        to: vec![
            [0.7, 0.8, 3.0],
            [0.7, 0.84, 3.0],
            [0.74, 0.84, 3.0],
            [0.74, 0.8, 3.0],
        ],
        occluders: vec![],
    };
    let truth = evaluate(&pair, PairMethod::Analytic);
    let at = |seed: u64, small_receiver_cells: Option<f64>| {
        pair.evaluate(&PairSettings {
            method: PairMethod::Dome,
            seed,
            small_receiver_cells,
            ..Default::default()
        })
        .unwrap()
        .value
    };
    let (mut worst, mut worst_cells) = (0.0f64, 0.0f64);
    for seed in 0..20 {
        worst = worst.max((at(seed, None) / truth - 1.0).abs());
        worst_cells = worst_cells.max((at(seed, Some(0.0)) / truth - 1.0).abs());
    }
    eprintln!("worst of 20 seeds: {worst:.4} by default, {worst_cells:.4} from the cells alone");
    // Lambert's value at each of the 64 shooting points, unoccluded: the midpoint rule's error.
    assert!(worst < 0.02, "default: worst seed {worst:.4} off");
    // The cells alone: whatever cells a quarter-cell receiver happens to catch.
    assert!(
        worst_cells > 0.05,
        "cells alone: worst seed {worst_cells:.4} off"
    );
}
