//! The tables outside the `Study` harness: the small-receiver options' cost, the room's
//! weak-shot floor, the final gather and the references' own noise.

use crate::measure::{
    CORNELL, Measured, ROOM, accurate, cached_reference, irradiance, probes, reference_irradiance,
    reference_key, reference_settings, relative_rms, rms_apart, run, run_settings,
};
use crate::study::{SMALL_RECEIVER_CELLS, ratio_table};
use bevy_radiosity::bake::{BakeSettings, DirectLighting, GatherScope};
use bevy_radiosity::core::refine::SubdivisionMode;
use glam::DVec3;

/// The Cornell box with each small-receiver option alone and both, against neither, in one run:
/// probe error and solve time of two uniform meshes and of the deep adaptive run at 5,953.
pub(crate) fn small_receivers_cost_table() {
    let (scene, probes, _, truth) = CORNELL.load();
    println!("\n### Cornell box, the small-receiver options one by one (the accurate solver)\n");
    let options = ["neither", "dome cells only", "reciprocity only", "both"];
    let columns: String = options
        .iter()
        .map(|o| format!(" {o}: probe RMS error | solve s |"))
        .collect();
    println!("| mesh | elements |{columns}");
    println!("|---|---|{}", "---|".repeat(2 * options.len()));
    let meshes = [
        ("uniform 6 per patch edge", 6, None),
        ("uniform 12 per patch edge", 12, None),
        (
            "adaptive from 2, at most 5953, 256 texels per metre, 5 passes, marks above 1%",
            2,
            Some(5953),
        ),
    ];
    for (label, per_edge, budget) in meshes {
        let mut row = String::new();
        let mut elements = 0;
        for k in 0..options.len() {
            let mut settings =
                CORNELL.runs(run_settings(DirectLighting::Texels, true, per_edge, budget));
            if budget.is_some() {
                settings.texels_per_unit = Some(256.0);
                settings.refinement.passes = 5;
                settings.refinement.gradient_threshold = 0.01;
            }
            if k & 1 == 1 {
                settings.solver.dome.small_receiver_cells = SMALL_RECEIVER_CELLS;
            }
            if k >= 2 {
                settings.solver.reciprocal_near_field = true;
            }
            let (baked, _) = run(&scene, &settings, &probes);
            elements = baked.report.elements;
            row += &format!(
                " {:.2}% | {:.2} |",
                100.0 * relative_rms(&irradiance(&baked), &truth),
                baked.report.seconds.solve
            );
        }
        println!("| {label} | {elements} |{row}");
    }
}

/// The furnished room's runs with the weak-shot floor fixed (as its other tables), following
/// the elements (`BakeSettings::weak_shots_follow_elements`, the bake's default) and, for the
/// uniform runs, at full resolution (every shot, as the adaptive runs' final solves are):
/// uniform 1 to 6 elements per patch edge, and adaptive from 1 and from 2 at the budgets of the
/// room's main table; then each start's adaptive runs against the uniform runs with the floor
/// fixed, following, and at full resolution.
pub(crate) fn weak_shots_table() {
    let (scene, probes, _, truth) = ROOM.load();
    println!(
        "\n### Furnished room, the weak-shot floor fixed, following the elements and at full resolution\n"
    );
    let floors = ["fixed", "following the elements", "full resolution"];
    let columns: String = floors
        .iter()
        .map(|f| format!(" {f}: weak-shot floor | probe RMS error | solve s | total s |"))
        .collect();
    println!("| mesh | elements |{columns}");
    println!("|---|---|{}", "---|".repeat(4 * floors.len()));
    let meshes = [
        ("uniform 1 per patch edge", 1, None),
        ("uniform 2 per patch edge", 2, None),
        ("uniform 3 per patch edge", 3, None),
        ("uniform 4 per patch edge", 4, None),
        ("uniform 5 per patch edge", 5, None),
        ("uniform 6 per patch edge", 6, None),
        ("adaptive from 1, at most 43648", 1, Some(43648)),
        ("adaptive from 1, at most 66369", 1, Some(66369)),
        ("adaptive from 1, at most 112580", 1, Some(112580)),
        ("adaptive from 2, at most 66369", 2, Some(66369)),
        ("adaptive from 2, at most 112580", 2, Some(112580)),
    ];
    // Per floor: the uniform curve (elements, error), and per start (1, 2) the adaptive runs
    // (budget, (elements, error)).
    let mut uniform_curves = [Vec::new(), Vec::new(), Vec::new()];
    let mut adaptive_runs = [[Vec::new(), Vec::new()], [Vec::new(), Vec::new()]];
    for (label, per_edge, budget) in meshes {
        let mut row = String::new();
        let mut elements = 0;
        // (floor, error, solve s, total s) following the elements: a uniform run whose floor
        // following its elements is already full resolution is not run again at it.
        let mut following: Option<(f64, f64, f64, f64)> = None;
        for (k, _) in floors.iter().enumerate() {
            if k == 2 && budget.is_some() {
                row += " – | – | – | – |";
                continue;
            }
            let mut settings = BakeSettings {
                weak_shots_follow_elements: k == 1,
                ..run_settings(DirectLighting::Texels, false, per_edge, budget)
            };
            if k == 2 {
                settings.solver.weak_shot_resolution = 1.0;
            }
            let measured = match following {
                Some(p) if k == 2 && p.0 == 1.0 => p,
                _ => {
                    let (baked, total) = run(&scene, &settings, &probes);
                    elements = baked.report.elements;
                    (
                        baked.report.weak_shot_resolution,
                        relative_rms(&irradiance(&baked), &truth),
                        baked.report.seconds.solve,
                        total,
                    )
                }
            };
            let (floor, error, solve, total) = measured;
            if k == 1 {
                following = Some(measured);
            }
            match budget {
                None => uniform_curves[k].push((elements as f64, error)),
                Some(budget) => {
                    adaptive_runs[k][per_edge - 1].push((budget as f64, (elements as f64, error)))
                }
            }
            row += &format!(
                " {floor} | {:.2}% | {solve:.1} | {total:.1} |",
                100.0 * error
            );
        }
        println!("| {label} | {elements} |{row}");
    }
    for start in [1, 2] {
        for (name, uniform, adaptive) in [
            ("weak-shot floor fixed", 0, 0),
            ("weak-shot floor following the elements", 1, 1),
            (
                "weak-shot floor following the elements, against uniform at full resolution",
                2,
                1,
            ),
        ] {
            ratio_table(
                &format!("{name}, adaptive from {start} per patch edge"),
                &uniform_curves[uniform],
                &adaptive_runs[adaptive][start - 1],
            );
        }
    }
}

/// The final gather ([`BakeSettings::final_gather_rays`]): the same probes and gathered
/// reference as the other tables. On the Cornell box uniform and adaptive meshes with the bake's
/// default solver and the accurate one, each read from the field, gathered everywhere at 256 and
/// 1,024 rays and at contacts at 1,024; with `cache`, three of those meshes gathered at 1,024
/// rays everywhere and through the irradiance cache (`GatherScope::Cache`). On the furnished
/// room (`room`) the default bake read from the field and gathered at 256 rays through the
/// cache (everywhere it ran past 49 minutes). Probes read what the texels store (with a final
/// gather: the gather, or the cache, at the probe).
pub(crate) fn final_gather_table(room: bool, cache: bool) {
    let (name, file, reference, hq, reference_rays) = if room {
        (
            "Furnished room",
            "assets/furnished_room.glb",
            (0.25, 4),
            false,
            1024,
        )
    } else {
        (
            "Cornell box",
            "assets/cornell_box.glb",
            (0.0625, 2),
            true,
            4096,
        )
    };
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(file);
    let scene = bevy_radiosity::io::gltf_import::load(&path).expect("a bundled scene");
    let (probes, _) = probes(&scene, 4000);
    let truth = reference_irradiance(name, &scene, file, &probes, reference, hq, reference_rays);
    println!(
        "\n### {name}, final gather{}\n",
        if cache { ", irradiance cache" } else { "" }
    );
    println!(
        "| solver | mesh | elements | final gather rays | scope | gathered texels | probe RMS error | solve s | gather s | total s |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let uniform = |per_edge: usize| {
        let mut s = BakeSettings::default();
        s.subdivision.elements_per_patch_edge = per_edge;
        (format!("uniform {per_edge} per patch edge"), s)
    };
    let adaptive = |budget: usize| {
        let mut s = BakeSettings::default();
        s.refinement.mode = SubdivisionMode::Adaptive;
        s.refinement.max_elements = budget;
        (format!("adaptive from 2, at most {budget}"), s)
    };
    let rows = if room {
        vec![("default", uniform(2))]
    } else if cache {
        vec![
            ("default", uniform(2)),
            ("accurate", uniform(6)),
            ("accurate", adaptive(1851)),
        ]
    } else {
        vec![
            ("default", uniform(1)),
            ("default", uniform(2)),
            ("default", uniform(3)),
            ("accurate", uniform(2)),
            ("accurate", uniform(6)),
            ("accurate", adaptive(1851)),
        ]
    };
    let gathers: &[(usize, GatherScope)] = if room {
        // Everywhere, 256 rays did not finish in 49 minutes (docs/studies/adaptive.md).
        &[(0, GatherScope::Everywhere), (256, GatherScope::Cache)]
    } else if cache {
        &[(1024, GatherScope::Everywhere), (1024, GatherScope::Cache)]
    } else {
        &[
            (0, GatherScope::Everywhere),
            (256, GatherScope::Everywhere),
            (1024, GatherScope::Everywhere),
            (1024, GatherScope::Contacts),
        ]
    };
    for (solver, (mesh, settings)) in rows {
        let settings = if solver == "accurate" {
            accurate(settings)
        } else {
            settings
        };
        for &(rays, scope) in gathers {
            let settings = BakeSettings {
                final_gather_rays: rays,
                final_gather_scope: scope,
                ..settings
            };
            let (baked, total) = run(&scene, &settings, &probes);
            let error = relative_rms(&irradiance(&baked), &truth);
            println!(
                "| {solver} | {mesh} | {} | {} | {} | {} of {} | {:.2}% | {:.2} | {:.2} | {total:.2} |",
                baked.report.elements,
                if rays == 0 {
                    "– (field)".to_string()
                } else {
                    rays.to_string()
                },
                match (rays, scope) {
                    (0, _) => "–",
                    (_, GatherScope::Everywhere) => "everywhere",
                    (_, GatherScope::Contacts) => "contacts",
                    (_, GatherScope::Cache) => "cache",
                },
                baked.report.gathered_texels,
                baked.report.covered_texels,
                100.0 * error,
                baked.report.seconds.solve,
                baked.report.seconds.gather,
            );
        }
    }
}

/// The references' own noise (`reference-noise`). Each scene's reference again with another
/// solver seed, which reseeds its fine solve and its probes' gathers (kept in target/ like the
/// first): two independent estimates r₁, r₂ of the same irradiance t, each with noise of
/// variance σ², land √2 σ apart. A run x measured against r₁ carries σ² on top of its own
/// error, E[(x − r₁)²] = (x − t)² + σ², while E[(x − r₁)(x − r₂)] = (x − t)²: the second
/// table's third error column is each run's error with the references' noise removed,
/// √(Σ (x − r₁)(x − r₂) / Σ r₁ r₂), and what that does to the ratio at equal count; the last,
/// the run's own form-factor noise (the run again with the second seed).
pub(crate) fn reference_noise_table() {
    println!("\n### The references' own noise\n");
    println!(
        "| scene | probe gather rays | two solver seeds apart (RMS, relative to the reference) | one reference's noise (÷ √2) |"
    );
    println!("|---|---|---|---|");
    // Per scene: uniform, then adaptive at its count (label, the accurate solver, per edge,
    // budget).
    type Runs<'a> = [(&'a str, bool, usize, Option<usize>); 2];
    let scenes: [(Measured, Runs); 2] = [
        (
            CORNELL,
            [
                ("uniform 4 per patch edge, accurate solver", true, 4, None),
                (
                    "adaptive from 2, at most 1851, accurate solver",
                    true,
                    2,
                    Some(1851),
                ),
            ],
        ),
        (
            ROOM,
            [
                ("uniform 2 per patch edge", false, 2, None),
                ("adaptive from 1, at most 43648", false, 1, Some(43648)),
            ],
        ),
    ];
    let mut rows = Vec::new();
    for (measured, runs) in scenes {
        let Measured {
            name,
            file,
            reference,
            hq,
            rays,
            ..
        } = measured;
        let (scene, probes, _, first) = measured.load();
        let mut settings = reference_settings(reference, hq, rays);
        settings.solver.seed = SECOND_REFERENCE_SEED;
        let key = format!(
            "{}-seed{SECOND_REFERENCE_SEED}",
            reference_key(file, &probes, reference, hq, rays)
        );
        let second = cached_reference(name, &scene, &probes, &settings, &key);
        let apart = relative_rms(&second, &first);
        println!(
            "| {name} | {rays} | {:.3}% | {:.3}% |",
            100.0 * apart,
            100.0 * apart / 2f64.sqrt()
        );
        let mut errors = Vec::new();
        for (label, accurate_solver, per_edge, budget) in runs {
            let settings = measured.runs(run_settings(
                DirectLighting::Texels,
                accurate_solver,
                per_edge,
                budget,
            ));
            let (baked, _) = run(&scene, &settings, &probes);
            let values = irradiance(&baked);
            let errors_now = (
                relative_rms(&values, &first),
                relative_rms(&values, &second),
                noise_free_rms(&values, &first, &second),
            );
            // The run's own form-factor noise: the same run with the second seed, ÷ √2.
            let mut reseeded = settings;
            reseeded.solver.seed = SECOND_REFERENCE_SEED;
            let (again, _) = run(&scene, &reseeded, &probes);
            let run_noise = rms_apart(&irradiance(&again), &values, &first) / 2f64.sqrt();
            rows.push(format!(
                "| {name} | {label} | {} | {:.3}% | {:.3}% | {:.3}% | {:.3}% |",
                baked.report.elements,
                100.0 * errors_now.0,
                100.0 * errors_now.1,
                100.0 * errors_now.2,
                100.0 * run_noise
            ));
            errors.push(errors_now);
        }
        rows.push(format!(
            "| {name} | uniform / adaptive at equal count | | {:.3}× | {:.3}× | {:.3}× | |",
            errors[0].0 / errors[1].0,
            errors[0].1 / errors[1].1,
            errors[0].2 / errors[1].2
        ));
    }
    println!(
        "\n| scene | run | elements | probe RMS error (the tables' reference) | against the second reference | the references' noise removed | the run's own form-factor noise (two seeds apart ÷ √2) |"
    );
    println!("|---|---|---|---|---|---|---|");
    for row in rows {
        println!("{row}");
    }
}

/// The second reference's solver seed (the first is the bake's default).
const SECOND_REFERENCE_SEED: u64 = 1;

/// √(Σ (x − r₁)(x − r₂) / Σ r₁ r₂) over probes all three answered, channels summed: the RMS
/// error of `a` relative to the truth two independent references estimate, their noise removed
/// (0 where the noise exceeds what the run's error can be told from).
fn noise_free_rms(a: &[Option<DVec3>], first: &[Option<DVec3>], second: &[Option<DVec3>]) -> f64 {
    let (mut error, mut norm) = (0.0, 0.0);
    for ((x, r), q) in a.iter().zip(first).zip(second) {
        if let (Some(x), Some(r), Some(q)) = (x, r, q) {
            let (x, r, q) = (x.element_sum(), r.element_sum(), q.element_sum());
            error += (x - r) * (x - q);
            norm += r * q;
        }
    }
    (error.max(0.0) / norm).sqrt()
}
