//! Progressive refinement against closed forms and conservation laws.

use bevy_radiosity::core::formfactor::Method;
use bevy_radiosity::core::patches::{Discretization, SubdivisionSettings};
use bevy_radiosity::core::scene::{Scene, Surface};
use bevy_radiosity::core::solver::{Solution, Solver, SolverSettings, SourceChange, StopReason};
use bevy_radiosity::scenes::room::closed_box;
use glam::DVec3;
use std::f64::consts::PI;
use std::ops::ControlFlow;

fn solve(scene: &Scene, subdivision: SubdivisionSettings, settings: SolverSettings) -> Solution {
    let discretization = Discretization::uniform(scene, &subdivision).unwrap();
    Solver::new(scene, discretization, settings).solve(|_| ControlFlow::Continue(()))
}

#[test]
fn a_closed_uniform_box_reaches_e_over_one_minus_rho_everywhere() {
    let (rho, emission) = (0.5, 1.0);
    let scene = closed_box(1.0, DVec3::splat(rho), DVec3::splat(emission));
    // Radiosity B = π L_e / (1 − ρ) for Lambertian emission of radiance L_e.
    let truth = PI * emission / (1.0 - rho);
    let subdivision = SubdivisionSettings {
        patch_size: Some(0.34),
        elements_per_patch_edge: 2,
        ..Default::default()
    };
    // Resolution by power (weak shots at down to 1/8 of the frequency, as the bake runs) must
    // keep the closed form too: weak shots are noisier, not biased.
    // And shots in batches: a batch's shots book the light their form factors were computed
    // for; what the batch gives a later shot's patch stays unshot.
    for (method, weak_shot_resolution, batch_shots) in [
        (Method::Dome, 1.0, 1),
        (Method::Hemicube, 1.0, 1),
        (Method::Dome, 0.125, 1),
        (Method::Dome, 0.125, 8),
    ] {
        let settings = SolverSettings {
            method,
            convergence: 1e-6,
            weak_shot_resolution,
            batch_shots,
            ..Default::default()
        };
        let solution = solve(&scene, subdivision, settings);
        assert_eq!(solution.stop, StopReason::Converged);
        let largest = solution
            .radiosity
            .iter()
            .flat_map(|b| b.to_array())
            .fold(0.0f64, |m, b| m.max((b - truth).abs() / truth));
        eprintln!(
            "{method:?}, weak shots {weak_shot_resolution}, batches of {batch_shots}: largest \
             element error {:.2}%",
            100.0 * largest
        );
        for (j, b) in solution.radiosity.iter().enumerate() {
            for c in 0..3 {
                assert!(
                    (b[c] - truth).abs() / truth < 5e-3,
                    "{method:?} element {j}: {} vs {truth}",
                    b[c]
                );
            }
        }
        // What a near-field correction takes away is booked as escaped (src/core/formfactor/area.rs);
        // with patches shooting their elements' slightly unequal shares it nets about 1e-8 of
        // the power here, where uniform shooting netted none. Batches leave what a batch's
        // shots give each other for weak shots later, whose coarser corrections net about 1e-7.
        let leak = solution.energy.escaped.max_element() / solution.energy.emitted.max_element();
        let bound = if batch_shots > 1 { 3e-7 } else { 1e-7 };
        assert!(leak < bound, "{method:?}: {leak} escaped");
    }
}

#[test]
fn exact_small_receivers_bring_the_closed_box_nearer_its_closed_form_and_keep_its_books() {
    // Both small-receiver options on a mesh where they act everywhere: 6.25 cm elements cover
    // about 20 cells of a shot at f = 32 (all below 64: Lambert times a shadow ray), and with 16
    // near-field points a stratum is 12.5 cm wide, larger than an element (reciprocity near
    // every shooter). The strata miss the light the elements along the box's edges draw from
    // their neighbour walls; reciprocity gets it.
    let (rho, emission) = (0.5, 1.0);
    let scene = closed_box(1.0, DVec3::splat(rho), DVec3::splat(emission));
    let truth = PI * emission / (1.0 - rho);
    let subdivision = SubdivisionSettings {
        patch_size: Some(0.5),
        elements_per_patch_edge: 8,
        ..Default::default()
    };
    let worst_and_leak = |exact: bool| {
        let mut settings = SolverSettings {
            near_field_points: 16,
            reciprocal_near_field: exact,
            convergence: 1e-6,
            ..Default::default()
        };
        if exact {
            settings.dome.small_receiver_cells = 64.0;
        }
        let solution = solve(&scene, subdivision, settings);
        assert_eq!(solution.stop, StopReason::Converged);
        let worst = solution
            .radiosity
            .iter()
            .flat_map(|b| b.to_array())
            .map(|b| (b - truth).abs() / truth)
            .fold(0.0, f64::max);
        let leak = solution.energy.escaped.max_element() / solution.energy.emitted.max_element();
        (worst, leak)
    };
    let ((strata, _), (exact, leak)) = (worst_and_leak(false), worst_and_leak(true));
    println!(
        "worst element error: {:.2}% as built, {:.2}% with both options",
        100.0 * strata,
        100.0 * exact
    );
    assert!(
        exact < 0.025 && exact < strata / 3.0,
        "{exact} against {strata}"
    );
    assert!(leak < 1e-7, "{leak} escaped");
}

/// A unit emitter facing a unit grey receiver at distance 1, both open to the sky.
fn open_pair() -> Scene {
    let v = DVec3::new;
    Scene::new(vec![
        Surface::new(
            "light",
            vec![v(0., 0., 0.), v(1., 0., 0.), v(1., 1., 0.), v(0., 1., 0.)],
            DVec3::new(0.2, 0.3, 0.4),
            DVec3::new(1.0, 2.0, 0.5),
        ),
        Surface::new(
            "floor",
            vec![v(0., 0., 1.), v(0., 1., 1.), v(1., 1., 1.), v(1., 0., 1.)],
            DVec3::new(0.7, 0.5, 0.1),
            DVec3::ZERO,
        ),
    ])
}

#[test]
fn in_an_open_scene_absorbed_plus_escaped_is_emitted() {
    let scene = open_pair();
    let settings = SolverSettings {
        convergence: 1e-9,
        ..Default::default()
    };
    let solution = solve(
        &scene,
        SubdivisionSettings {
            patch_size: Some(0.25),
            elements_per_patch_edge: 2,
            ..Default::default()
        },
        settings,
    );
    assert_eq!(solution.stop, StopReason::Converged);
    let e = solution.energy;
    for c in 0..3 {
        let balance = (e.absorbed[c] + e.escaped[c] + e.back_face[c]) / e.emitted[c];
        assert!((balance - 1.0).abs() < 1e-3, "channel {c}: {balance}");
        assert!(e.escaped[c] > 0.5 * e.emitted[c]);
    }
    assert!(e.relative_error() < 1e-12);
    // First bounce agrees with C-11: the floor receives F·emitted from the light.
    let f = bevy_radiosity::core::formfactor::closed_form::parallel_rectangles(1.0, 1.0, 1.0);
    let floor_irradiance: f64 = solution
        .irradiance
        .iter()
        .skip(solution.irradiance.len() / 2)
        .map(|h| h.x)
        .sum::<f64>()
        / (solution.irradiance.len() / 2) as f64;
    let direct = PI * 1.0 * f; // B_light F A_light / A_floor with equal areas
    assert!(
        (floor_irradiance - direct).abs() / direct < 0.02,
        "{floor_irradiance} vs {direct}"
    );
}

#[test]
fn one_and_two_threads_give_byte_identical_solutions() {
    let scene = closed_box(2.0, DVec3::new(0.6, 0.5, 0.4), DVec3::ZERO);
    let mut scene = scene;
    scene.surfaces[5].emission = DVec3::new(5.0, 4.0, 3.0);
    let subdivision = SubdivisionSettings {
        patch_size: Some(0.5),
        elements_per_patch_edge: 4,
        ..Default::default()
    };
    // The dome also with both small-receiver options, whose passes run in parallel too, and
    // with shots in batches, whose form factors are computed in parallel.
    for (method, small_receivers, batch_shots) in [
        (Method::Dome, false, 1),
        (Method::Dome, true, 1),
        (Method::Hemicube, false, 1),
        (Method::Raycast, false, 1),
        (Method::Dome, false, 7),
    ] {
        let mut settings = SolverSettings {
            method,
            max_shots: 60,
            batch_shots,
            raycast: bevy_radiosity::core::formfactor::RayCastSettings { rays: 256 },
            reciprocal_near_field: small_receivers,
            ..Default::default()
        };
        if small_receivers {
            settings.dome.small_receiver_cells = 64.0;
        }
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| solve(&scene, subdivision, settings))
        };
        let (one, two) = (run(1), run(2));
        assert_eq!(one.shots, 60);
        assert_eq!(one.stop, StopReason::ShotCap);
        assert_eq!(
            bits(&one),
            bits(&two),
            "{method:?} in batches of {batch_shots}"
        );
        assert!(one.radiosity.iter().all(|b| b.is_finite()));
    }
}

#[test]
fn the_callback_sees_every_shot_and_can_cancel() {
    let scene = open_pair();
    let discretization = Discretization::uniform(&scene, &SubdivisionSettings::default()).unwrap();
    let mut solver = Solver::new(&scene, discretization, SolverSettings::default());
    let mut seen = Vec::new();
    let solution = solver.solve(|p| {
        seen.push(p.unshot_fraction);
        if p.shots == 5 {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    });
    assert_eq!(solution.stop, StopReason::Cancelled);
    assert_eq!(seen.len(), 5);
    assert!(seen.windows(2).all(|w| w[1] <= w[0] + 1e-12));
    // The ambient term is positive while light is unshot, and the run can resume to convergence.
    assert!(solution.ambient.iter().any(|a| a.max_element() > 0.0));
    let resumed = solver.solve(|_| ControlFlow::Continue(()));
    assert_eq!(resumed.stop, StopReason::Converged);
    assert!(resumed.shots > 5);
}

#[test]
fn shots_in_batches_stop_cancel_and_balance_as_shots_one_at_a_time_do() {
    let (scene, subdivision) = lit_box();
    let settings = |batch_shots, max_shots| SolverSettings {
        batch_shots,
        max_shots,
        convergence: 1e-5,
        ..Default::default()
    };
    // A cap that is not a whole number of batches stops at the cap, and the callback sees
    // every booked shot.
    let discretization = Discretization::uniform(&scene, &subdivision).unwrap();
    let mut solver = Solver::new(&scene, discretization.clone(), settings(4, 10));
    let mut seen = 0;
    let capped = solver.solve(|_| {
        seen += 1;
        ControlFlow::Continue(())
    });
    assert_eq!(
        (capped.stop, capped.shots, seen),
        (StopReason::ShotCap, 10, 10)
    );
    // A cancel inside a batch books nothing after it, and resuming books the rest of the
    // batch first: stopped every 3 shots (as previews stop a bake), the solve shoots what it
    // shoots straight through, to the bit.
    let straight = Solver::new(&scene, discretization.clone(), settings(4, 200))
        .solve(|_| ControlFlow::Continue(()));
    let mut solver = Solver::new(&scene, discretization, settings(4, 200));
    let cancelled = solver.solve(|p| {
        if p.shots == 6 {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    });
    assert_eq!(
        (cancelled.stop, cancelled.shots),
        (StopReason::Cancelled, 6)
    );
    let resumed = loop {
        let solution = solver.solve(|p| {
            if p.shots % 3 == 0 {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        });
        if solution.stop != StopReason::Cancelled {
            break solution;
        }
    };
    assert_eq!((resumed.stop, resumed.shots), (StopReason::ShotCap, 200));
    assert_eq!(bits(&resumed), bits(&straight));
    // Converged in batches and one at a time: the books balance, and each unlit wall's mean
    // radiosity agrees to within the form factors' noise (the shots differ in order, hence in
    // seed) and what the convergence leaves unshot. What a batch's shots give each other waits
    // for a later batch, so batches take more shots.
    let one = solve(&scene, subdivision, settings(1, 100_000));
    let batched = solve(&scene, subdivision, settings(8, 100_000));
    assert!(batched.shots > one.shots);
    for s in [&one, &batched] {
        assert_converged_and_balanced(s);
    }
    for wall in 0..5 {
        let (a, b) = (
            wall_mean(&one.radiosity, wall),
            wall_mean(&batched.radiosity, wall),
        );
        let difference = ((a - b) / a).abs().max_element();
        assert!(difference < 1e-3, "wall {wall}: {a} against {b}");
    }
}

/// A 1 m closed box lit by its top, in 0.25 m patches.
fn lit_box() -> (Scene, SubdivisionSettings) {
    let mut scene = closed_box(1.0, DVec3::new(0.6, 0.5, 0.4), DVec3::ZERO);
    scene.surfaces[5].emission = DVec3::new(5.0, 4.0, 3.0);
    let subdivision = SubdivisionSettings {
        patch_size: Some(0.25),
        ..Default::default()
    };
    (scene, subdivision)
}

/// A solution's radiosity, bit for bit.
fn bits(solution: &Solution) -> Vec<u64> {
    solution
        .radiosity
        .iter()
        .flat_map(|b| b.to_array())
        .map(f64::to_bits)
        .collect()
}

/// Converged, with emitted = absorbed + escaped + back-face + unshot to rounding.
fn assert_converged_and_balanced(solution: &Solution) {
    assert_eq!(solution.stop, StopReason::Converged);
    let e = solution.energy;
    let balance = (e.emitted - e.absorbed - e.escaped - e.back_face - e.unshot).abs();
    assert!(balance.max_element() < 1e-9 * e.emitted.max_element());
}

/// The mean of `per_element` over the elements of `closed_box`'s wall `wall` (each wall has
/// as many, in wall order).
fn wall_mean(per_element: &[DVec3], wall: usize) -> DVec3 {
    let per_wall = per_element.len() / 6;
    per_element[wall * per_wall..(wall + 1) * per_wall]
        .iter()
        .sum::<DVec3>()
        / per_wall as f64
}

#[test]
fn a_dark_scene_converges_at_once_and_a_bright_one_stops_at_the_cap() {
    let dark = closed_box(1.0, DVec3::splat(0.5), DVec3::ZERO);
    let solution = solve(
        &dark,
        SubdivisionSettings::default(),
        SolverSettings::default(),
    );
    assert_eq!((solution.stop, solution.shots), (StopReason::Converged, 0));
    let bright = closed_box(1.0, DVec3::splat(0.999), DVec3::splat(1.0));
    let settings = SolverSettings {
        max_shots: 50,
        ..Default::default()
    };
    let solution = solve(
        &bright,
        SubdivisionSettings {
            patch_size: Some(0.5),
            elements_per_patch_edge: 1,
            ..Default::default()
        },
        settings,
    );
    assert_eq!((solution.stop, solution.shots), (StopReason::ShotCap, 50));
    assert!(solution.radiosity.iter().all(|b| b.is_finite()));
}

#[test]
fn the_cornell_box_converges_with_colour_bleeding_and_shadows() {
    let scene = bevy_radiosity::scenes::cornell::cornell_box();
    let discretization = Discretization::uniform(&scene, &SubdivisionSettings::default()).unwrap();
    let mut solver = Solver::new(&scene, discretization, SolverSettings::default());
    let solution = solver.solve(|_| ControlFlow::Continue(()));
    assert_eq!(solution.stop, StopReason::Converged);
    assert!(solution.energy.relative_error() < 1e-9);
    // Light escapes only through the open front (z = 0).
    let escaped = solution.energy.escaped.element_sum() / solution.energy.emitted.element_sum();
    assert!(escaped > 0.05 && escaped < 0.6, "{escaped}");
    let d = solver.discretization();
    let floor = scene
        .surfaces
        .iter()
        .position(|s| s.name == "floor")
        .unwrap() as u32;
    // Floor elements near the red wall (x > 0.45) against those near the green wall (x < 0.1).
    let mean_over = |keep: &dyn Fn(DVec3) -> bool| {
        let (mut sum, mut area) = (DVec3::ZERO, 0.0);
        for (e, h) in d.elements.iter().zip(&solution.irradiance) {
            if e.surface == floor && keep(e.centroid) {
                sum += *h * e.area;
                area += e.area;
            }
        }
        sum / area
    };
    let near_red = mean_over(&|c| c.x > 0.45);
    let near_green = mean_over(&|c| c.x < 0.1);
    assert!(
        near_red.x / near_red.y > 1.1 * near_green.x / near_green.y,
        "{near_red} vs {near_green}"
    );
    assert!(
        near_green.y / near_green.x > 1.1 * near_red.y / near_red.x,
        "{near_red} vs {near_green}"
    );
    assert!(
        solution
            .radiosity
            .iter()
            .all(|b| b.is_finite() && b.min_element() >= 0.0)
    );
}

#[test]
fn no_power_is_shot_from_where_a_patch_is_sealed() {
    // The Cornell box's blocks have no bottoms, and its light panel hangs half a millimetre under
    // the ceiling: floor patches reach inside the blocks and ceiling patches above the panel.
    // Their open parts receive light, but shooting points inside a block or above the panel see
    // only the backs of the surfaces that seal them. Nothing else in the box shows a back face
    // to an open point, so nearly no power may end on one: rays grazing an edge leave 4e-6
    // (shooting from the sealed points, a bake at these patches lost 1.3% of the emitted power).
    let scene = bevy_radiosity::scenes::cornell::cornell_box();
    let subdivision = SubdivisionSettings {
        patch_size: Some(0.25),
        elements_per_patch_edge: 3,
        ..Default::default()
    };
    for shooting_points in [1, 4] {
        let settings = SolverSettings {
            shooting_points,
            ..Default::default()
        };
        let solution = solve(&scene, subdivision, settings);
        let emitted = solution.energy.emitted.element_sum();
        let lost = solution.energy.back_face.element_sum() / emitted;
        assert!(
            lost < 1e-4,
            "{shooting_points} points: {lost} on back faces"
        );
        assert!(solution.energy.relative_error() < 1e-9);
    }
}

#[test]
fn the_weak_shot_floor_rises_with_the_square_of_the_receivers_fineness() {
    let floor = |m: f64, per_edge: f64| {
        SolverSettings {
            weak_shot_resolution: m,
            ..Default::default()
        }
        .for_receivers(per_edge)
        .weak_shot_resolution
    };
    // The default subdivision (two per patch edge) and coarser keep the floor.
    assert_eq!(floor(0.125, 2.0), 0.125);
    assert_eq!(floor(0.125, 1.0), 0.125);
    // n per edge: m (n/2)², at most full resolution.
    assert_eq!(floor(0.125, 4.0), 0.5);
    assert_eq!(floor(0.125, 3.0), 0.125 * 2.25);
    assert_eq!(floor(0.125, 6.0), 1.0);
    assert_eq!(floor(0.125, 64.0), 1.0);
    // Full resolution, or no floor at all, stays as it is.
    assert_eq!(floor(1.0, 8.0), 1.0);
    assert_eq!(floor(0.0, 8.0), 0.0);
}

#[test]
fn a_dimmed_light_resumed_in_batches_reaches_the_fresh_solve_of_the_dimmed_light() {
    // A resumed solve shoots signed power (the light taken away is negative): in batches its
    // patches are ranked, resolved and converged by the magnitude of that power.
    let (scene, subdivision) = lit_box();
    let settings = SolverSettings {
        batch_shots: 4,
        convergence: 1e-5,
        ..Default::default()
    };
    let discretization = Discretization::uniform(&scene, &subdivision).unwrap();
    let elements = discretization.elements.len();
    // A punctual light's irradiance on the floor (surface 0), then half of it.
    let lamp = |scale: f64| -> Vec<DVec3> {
        discretization
            .elements
            .iter()
            .map(|e| DVec3::splat(if e.surface == 0 { 2.0 * scale } else { 0.0 }))
            .collect()
    };
    let solved_with = |scale: f64| {
        let mut solver = Solver::new(&scene, discretization.clone(), settings);
        solver.add_direct_irradiance(&lamp(scale));
        let solution = solver.solve(|_| ControlFlow::Continue(()));
        (solver, solution)
    };
    let (first, _) = solved_with(1.0);
    let state = first.state(&scene).expect("the emitters have shot");
    let mut resumed = Solver::from_state(
        &scene,
        discretization.clone(),
        settings,
        &state,
        first.element_albedo().to_vec(),
    )
    .unwrap();
    let none = vec![DVec3::ZERO; elements];
    let emission: Vec<DVec3> = scene.surfaces.iter().map(|s| s.emission).collect();
    resumed.change_sources(
        &scene,
        &SourceChange {
            old_surface_emission: &emission,
            old_emitters: &none,
            new_emitters: &none,
            old_lights: &lamp(1.0),
            new_lights: &lamp(0.5),
        },
    );
    let resumed = resumed.solve(|_| ControlFlow::Continue(()));
    let (_, fresh) = solved_with(0.5);
    assert_converged_and_balanced(&resumed);
    for wall in 0..6 {
        let (a, b) = (
            wall_mean(&fresh.irradiance, wall),
            wall_mean(&resumed.irradiance, wall),
        );
        let difference = ((a - b) / a).abs().max_element();
        assert!(
            difference < 1e-3,
            "wall {wall}: {a} fresh against {b} resumed"
        );
    }
}
