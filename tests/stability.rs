//! Numerical stability on hard input: no panic, no NaN out, the outcome reported.

use bevy_radiosity::core::formfactor::closed_form::parallel_rectangles;
use bevy_radiosity::core::pair::{Pair, PairMethod, PairSettings};
use bevy_radiosity::core::patches::{Discretization, SubdivisionSettings};
use bevy_radiosity::core::scene::{Problem, Scene, Surface};
use bevy_radiosity::core::solver::{Solution, Solver, SolverSettings, StopReason};
use glam::DVec3;
use std::ops::ControlFlow;

fn scaled_pair(scale: f64, offset: f64) -> Pair {
    let p = |x: f64, y: f64, z: f64| [x * scale + offset, y * scale + offset, z * scale + offset];
    Pair {
        from: vec![p(0., 0., 0.), p(1., 0., 0.), p(1., 1., 0.), p(0., 1., 0.)],
        to: vec![p(0., 0., 1.), p(0., 1., 1.), p(1., 1., 1.), p(1., 0., 1.)],
        occluders: vec![],
    }
}

fn all_methods() -> [PairMethod; 4] {
    [
        PairMethod::Dome,
        PairMethod::Hemicube,
        PairMethod::Raycast,
        PairMethod::Analytic,
    ]
}

#[test]
fn form_factors_do_not_depend_on_scale_or_position() {
    let truth = parallel_rectangles(1.0, 1.0, 1.0);
    for (scale, offset) in [(1e-6, 0.0), (1e6, 0.0), (1e-3, 1e3), (1.0, 1e5)] {
        for method in all_methods() {
            let value = scaled_pair(scale, offset)
                .evaluate(&PairSettings {
                    method,
                    ..Default::default()
                })
                .unwrap()
                .value;
            assert!(value.is_finite());
            assert!(
                (value - truth).abs() / truth < 0.01,
                "scale {scale} offset {offset} {method:?}: {value}"
            );
        }
    }
}

#[test]
fn extreme_slivers_stay_finite_and_accurate() {
    // A 1 × 1e-4 sliver receiver over a unit shooter, and the reverse.
    let sliver = |z: f64, up: bool| {
        let v = vec![
            [0.0, 0.5, z],
            [1.0, 0.5, z],
            [1.0, 0.5001, z],
            [0.0, 0.5001, z],
        ];
        if up {
            v
        } else {
            v.into_iter().rev().collect::<Vec<_>>()
        }
    };
    let unit = |z: f64, up: bool| {
        let v = vec![[0.0, 0.0, z], [1.0, 0.0, z], [1.0, 1.0, z], [0.0, 1.0, z]];
        if up {
            v
        } else {
            v.into_iter().rev().collect::<Vec<_>>()
        }
    };
    for (from, to) in [
        (unit(0.0, true), sliver(1.0, false)),
        (sliver(0.0, true), unit(1.0, false)),
    ] {
        let pair = Pair {
            from,
            to,
            occluders: vec![],
        };
        let exact = pair
            .evaluate(&PairSettings {
                method: PairMethod::Analytic,
                ..Default::default()
            })
            .unwrap()
            .value;
        assert!(exact > 0.0);
        for method in [PairMethod::Dome, PairMethod::Hemicube, PairMethod::Raycast] {
            // A sliver 1e-4 wide is far thinner than a cell: one evaluation's error is hit-or-miss
            // noise (about 30% RMS for one evaluation of 64 points), so the check is on the mean of
            // 128 seeded evaluations.
            let values: Vec<f64> = (0..128)
                .map(|seed| {
                    pair.evaluate(&PairSettings {
                        method,
                        seed,
                        ..Default::default()
                    })
                    .unwrap()
                    .value
                })
                .collect();
            assert!(values.iter().all(|v| v.is_finite() && *v >= 0.0));
            let mean = values.iter().sum::<f64>() / values.len() as f64;
            assert!(
                (mean - exact).abs() / exact < 0.10,
                "{method:?}: {mean} vs {exact}"
            );
        }
    }
}

fn solve(scene: &Scene, settings: SolverSettings, subdivision: SubdivisionSettings) -> Solution {
    let d = Discretization::uniform(scene, &subdivision).unwrap();
    let solution = Solver::new(scene, d, settings).solve(|_| ControlFlow::Continue(()));
    assert!(
        solution
            .radiosity
            .iter()
            .chain(&solution.irradiance)
            .all(|b| b.is_finite() && b.min_element() >= 0.0)
    );
    assert!(
        solution.energy.relative_error() < 1e-9,
        "{:?}",
        solution.energy
    );
    solution
}

/// The closed box of `bevy_radiosity::scenes::room::closed_box` lit by its top face alone.
fn closed_box(size: f64, albedo: f64, emission: f64) -> Scene {
    let mut scene =
        bevy_radiosity::scenes::room::closed_box(size, DVec3::splat(albedo), DVec3::ZERO);
    scene.surfaces[5].emission = DVec3::splat(emission);
    scene
}

#[test]
fn albedo_zero_is_one_bounce_and_albedo_0999_ends_at_the_cap() {
    let coarse = SubdivisionSettings {
        patch_size: Some(0.5),
        elements_per_patch_edge: 1,
        ..Default::default()
    };
    let black = solve(
        &closed_box(1.0, 0.0, 1.0),
        SolverSettings::default(),
        coarse,
    );
    assert_eq!(black.stop, StopReason::Converged);
    assert_eq!(black.shots, 4, "only the emitter's 4 patches shoot");
    let settings = SolverSettings {
        max_shots: 300,
        ..Default::default()
    };
    let white = solve(&closed_box(1.0, 0.999, 1.0), settings, coarse);
    assert_eq!(white.stop, StopReason::ShotCap);
    assert_eq!(white.shots, 300);
    assert!(white.energy.unshot.element_sum() > 0.5 * white.energy.emitted.element_sum());
}

#[test]
fn results_scale_linearly_with_emission_from_1e_minus_6_to_1e6() {
    let coarse = SubdivisionSettings {
        patch_size: Some(0.5),
        elements_per_patch_edge: 2,
        ..Default::default()
    };
    let reference = solve(
        &closed_box(1.0, 0.5, 1.0),
        SolverSettings::default(),
        coarse,
    );
    for emission in [1e-6, 1e6] {
        let scaled = solve(
            &closed_box(1.0, 0.5, emission),
            SolverSettings::default(),
            coarse,
        );
        assert_eq!(scaled.shots, reference.shots);
        for (a, b) in scaled.radiosity.iter().zip(&reference.radiosity) {
            assert!(
                (*a / emission - *b).abs().max_element() <= 1e-9 * b.max_element(),
                "{emission}: {a} vs {b}"
            );
        }
    }
}

#[test]
fn scenes_a_millimetre_and_ten_kilometres_across_give_the_same_radiosity() {
    let reference = bevy_radiosity::scenes::cornell::cornell_box();
    let run = |scale: f64| {
        let mut scene = reference.clone();
        for s in &mut scene.surfaces {
            s.vertices.iter_mut().for_each(|v| *v *= scale);
        }
        let subdivision = SubdivisionSettings {
            patch_size: Some(0.25 * scale),
            elements_per_patch_edge: 2,
            ..Default::default()
        };
        solve(
            &scene,
            SolverSettings {
                max_shots: 200,
                ..Default::default()
            },
            subdivision,
        )
    };
    let unit = run(1.0);
    let areas: Vec<f64> = Discretization::uniform(
        &reference,
        &SubdivisionSettings {
            patch_size: Some(0.25),
            elements_per_patch_edge: 2,
            ..Default::default()
        },
    )
    .unwrap()
    .elements
    .iter()
    .map(|e| e.area)
    .collect();
    let mean_area = areas.iter().sum::<f64>() / areas.len() as f64;
    for scale in [1e-3 / 0.56, 1e4 / 0.56] {
        let scaled = run(scale);
        assert_eq!(scaled.shots, unit.shots);
        assert_eq!(scaled.radiosity.len(), unit.radiosity.len());
        // Radiosity is scale-invariant (form factors are); rounding differs, and may flip which of
        // two elements sharing an edge wins a cell whose centre lies on that edge — one cell is
        // about 1e-4 of the hemisphere, so the power a flip moves is within 1e-3 of an element's
        // of mean size (on the narrow pieces beside the blocks' feet that is more radiosity).
        for ((a, b), area) in scaled.radiosity.iter().zip(&unit.radiosity).zip(&areas) {
            assert!(
                (*a - *b).abs().max_element() * area <= 1e-3 * b.max_element().max(1.0) * mean_area,
                "{scale}: {a} vs {b} on an element of {area} m²"
            );
        }
    }
}

#[test]
fn coplanar_touching_surfaces_exchange_nothing() {
    let v = DVec3::new;
    let mut scene = Scene::new(vec![
        Surface::new(
            "left",
            vec![v(0., 0., 0.), v(1., 0., 0.), v(1., 1., 0.), v(0., 1., 0.)],
            DVec3::splat(0.5),
            DVec3::ONE,
        ),
        Surface::new(
            "right",
            vec![v(1., 0., 0.), v(2., 0., 0.), v(2., 1., 0.), v(1., 1., 0.)],
            DVec3::splat(0.5),
            DVec3::ZERO,
        ),
    ]);
    let solution = solve(
        &scene,
        SolverSettings::default(),
        SubdivisionSettings::default(),
    );
    assert_eq!(solution.stop, StopReason::Converged);
    let d = Discretization::uniform(&scene, &SubdivisionSettings::default()).unwrap();
    for (e, h) in d.elements.iter().zip(&solution.irradiance) {
        assert_eq!(*h, DVec3::ZERO, "surface {} got light", e.surface);
    }
    // Everything escapes.
    assert!(
        (solution.energy.escaped - solution.energy.emitted)
            .abs()
            .max_element()
            < 1e-9
    );
    scene.surfaces[1].vertices.reverse();
    assert!(scene.validate().is_ok());
}

#[test]
fn degenerate_triangles_mixed_in_are_dropped_and_counted_and_nan_is_an_error() {
    let mut scene = closed_box(1.0, 0.5, 1.0);
    let degenerate = [
        vec![DVec3::ZERO, DVec3::X, DVec3::X * 2.0],
        vec![DVec3::ONE, DVec3::ONE, DVec3::ONE],
        vec![DVec3::ZERO, DVec3::new(1.0, 1e-14, 0.0), DVec3::X * 2.0],
    ];
    for (k, vertices) in degenerate.iter().enumerate() {
        scene.surfaces.insert(
            2 * k,
            Surface::new(
                format!("degenerate {k}"),
                vertices.clone(),
                DVec3::splat(0.5),
                DVec3::ZERO,
            ),
        );
    }
    let error = scene.validate().unwrap_err();
    assert!(
        matches!(error.problem, Problem::Degenerate { .. }),
        "{error}"
    );
    assert_eq!(scene.drop_degenerate(), 3);
    let solution = solve(
        &scene,
        SolverSettings::default(),
        SubdivisionSettings {
            patch_size: Some(0.5),
            elements_per_patch_edge: 2,
            ..Default::default()
        },
    );
    assert_eq!(solution.stop, StopReason::Converged);

    let mut nan = closed_box(1.0, 0.5, 1.0);
    nan.surfaces[3].vertices[1].y = f64::NAN;
    let error = Discretization::uniform(&nan, &SubdivisionSettings::default()).unwrap_err();
    assert_eq!(
        error.to_string(),
        "surface 3 (\"left\"): vertex 1 is NaN or infinite"
    );
    let mut bad_albedo = closed_box(1.0, 0.5, 1.0);
    bad_albedo.surfaces[0].albedo.x = f64::NAN;
    assert!(matches!(
        bad_albedo.validate().unwrap_err().problem,
        Problem::AlbedoOutOfRange(_)
    ));
}

#[test]
fn unit_receivers_a_micrometre_and_a_thousand_kilometres_away() {
    let unit = |z: f64, up: bool| {
        let v = vec![[0.0, 0.0, z], [1.0, 0.0, z], [1.0, 1.0, z], [0.0, 1.0, z]];
        if up {
            v
        } else {
            v.into_iter().rev().collect::<Vec<_>>()
        }
    };
    for distance in [1e-6, 1e6] {
        let pair = Pair {
            from: unit(0.0, true),
            to: unit(distance, false),
            occluders: vec![],
        };
        // Howell's C-11 cancels catastrophically when X = Y = 1e-6 (it returns 0); there the
        // far-field limit A / (π d²) is exact to 1e-12.
        let truth = if distance > 1e3 {
            1.0 / (std::f64::consts::PI * distance * distance)
        } else {
            parallel_rectangles(1.0, 1.0, distance)
        };
        let exact = pair
            .evaluate(&PairSettings {
                method: PairMethod::Analytic,
                ..Default::default()
            })
            .unwrap()
            .value;
        assert!(
            (exact - truth).abs() / truth < 1e-3,
            "{distance}: {exact} vs {truth}"
        );
        for method in [PairMethod::Dome, PairMethod::Hemicube, PairMethod::Raycast] {
            let result = pair
                .evaluate(&PairSettings {
                    method,
                    ..Default::default()
                })
                .unwrap();
            assert!(
                result.value.is_finite() && result.value >= 0.0 && result.value <= 1.0 + 1e-12,
                "{method:?} {distance}: {result:?}"
            );
            assert!((result.value + result.escaped.unwrap() - 1.0).abs() < 1e-9);
            if distance < 1.0 {
                // Almost the whole hemisphere: every method resolves it.
                assert!(
                    (result.value - truth).abs() / truth < 0.01,
                    "{method:?} {distance}: {}",
                    result.value
                );
            } else {
                // 3e-13, a trillionth of a cell: hit-or-miss, bounded by one cell's delta.
                assert!(
                    result.value < 1e-3,
                    "{method:?} {distance}: {}",
                    result.value
                );
            }
        }
    }
}
