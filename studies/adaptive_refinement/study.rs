//! One scene's comparison of uniform and adaptive meshes (`Study`, [`study`]), its presets and
//! the ratio table at equal count and equal error.

use crate::measure::{
    CORNELL, Measured, ROOM, accurate, elements_for_error, error_share, irradiance, near_contact,
    relative_rms, relative_rms_where, rms_apart, run, triangles,
};
use bevy_radiosity::bake::{BakeSettings, DirectLighting};
use bevy_radiosity::core::field::NodalRule;
use bevy_radiosity::core::refine::SubdivisionMode;

/// One scene's comparison.
pub(crate) struct Study<'a> {
    pub(crate) name: &'a str,
    /// The scene, its probes and their reference.
    pub(crate) scene: Measured,
    /// Uniform runs, elements per patch edge.
    pub(crate) per_edge: &'a [usize],
    /// Both modes run the accurate solver settings too (at the default dome), so that the
    /// comparison sees the element mesh rather than the default solver's form-factor noise.
    pub(crate) hq_runs: bool,
    /// Adaptive runs, at the first this many uniform runs' element counts.
    pub(crate) adaptive_runs: usize,
    /// Elements per patch edge the adaptive runs start from (each one a series; a budget not
    /// above the start's own count is left out).
    pub(crate) adaptive_starts: &'a [usize],
    /// Also the uniform runs with patches shooting uniformly over their area, and with the
    /// mean nodal rule.
    pub(crate) shooting_ablation: bool,
    /// Where the runs resolve direct light (the reference always computes it exactly).
    pub(crate) direct_light: DirectLighting,
    /// Also tables of where the error lies: the share of its square within 1 cm of a contact,
    /// and per surface (glTF node) its relative RMS error and share.
    pub(crate) error_breakdown: bool,
    /// Only a table of uniform runs at other patch sizes: (patch size, elements per edge).
    pub(crate) patch_sizes: &'a [(f64, usize)],
    /// The adaptive runs' solve-and-refine passes and mark threshold, where not the bake's
    /// (`RefinementSettings::passes`, `gradient_threshold`).
    pub(crate) refine: Option<(u32, f64)>,
    /// Also the uniform runs with this nodal rule instead of the bake's choice
    /// (`BakeSettings::field_rule`).
    pub(crate) rule_ablation: Option<NodalRule>,
    /// Also a table of the finest uniform run's form-factor noise: its error at three dome
    /// frequencies, and how far two solver seeds land apart (per run: that / √2).
    pub(crate) noise_table: bool,
    /// The runs' patch size and `--patch-splits`, where not the bake's (0.25 m, 0).
    pub(crate) shooters: Option<(f64, u32)>,
    /// Any other change to both modes' settings (a lightmap density, a dome frequency, a
    /// criterion's weight); the study's name says which.
    pub(crate) adjust: fn(&mut BakeSettings),
}

pub(crate) fn study(study: &Study) {
    let &Study {
        name,
        scene: measured,
        per_edge,
        hq_runs,
        adaptive_runs,
        adaptive_starts,
        shooting_ablation,
        direct_light,
        error_breakdown,
        patch_sizes,
        refine,
        rule_ablation,
        noise_table,
        shooters,
        adjust,
    } = study;
    let (scene, probes, probe_instances, truth_values) = measured.load();
    println!("\n### {name}\n");
    if !patch_sizes.is_empty() {
        println!("| patch size | elements per patch edge | elements | probe RMS error | solve s |");
        println!("|---|---|---|---|---|");
        for &(patch, n) in patch_sizes {
            let mut settings = accurate(BakeSettings {
                direct_light,
                ..Default::default()
            });
            settings.subdivision.patch_size = Some(patch);
            settings.subdivision.elements_per_patch_edge = n;
            let (baked, _) = run(&scene, &settings, &probes);
            let error = relative_rms(&irradiance(&baked), &truth_values);
            println!(
                "| {patch} | {n} | {} | {:.2}% | {:.2} |",
                baked.report.elements,
                100.0 * error,
                baked.report.seconds.solve
            );
        }
        return;
    }
    println!(
        "| mode | elements per patch edge | max elements | elements | probe RMS error | solve s | total s |"
    );
    println!("|---|---|---|---|---|---|---|");
    let mut uniform_curve = Vec::new();
    let base = || {
        let mut settings = BakeSettings {
            direct_light,
            ..Default::default()
        };
        if hq_runs {
            settings = accurate(settings);
        }
        if let Some((patch_size, patch_splits)) = shooters {
            settings.subdivision.patch_size = Some(patch_size);
            settings.refinement.patch_splits = patch_splits;
        }
        adjust(&mut settings);
        measured.runs(settings)
    };
    // One table row; the (elements, error) point.
    // Per run (mode, per edge, elements, error, irradiance): for the error breakdown.
    let runs = std::cell::RefCell::new(Vec::new());
    let measure = |settings: &BakeSettings, mode: &str, per_edge: usize, budget: &str| {
        let (baked, total) = run(&scene, settings, &probes);
        let values = irradiance(&baked);
        let error = relative_rms(&values, &truth_values);
        runs.borrow_mut().push((
            mode.to_string(),
            per_edge,
            baked.report.elements,
            error,
            values,
        ));
        println!(
            "| {mode} | {per_edge} | {budget} | {} | {:.2}% | {:.2} | {:.2} |",
            baked.report.elements,
            100.0 * error,
            baked.report.seconds.solve,
            total
        );
        (baked.report.elements as f64, error)
    };
    for &n in per_edge {
        let mut settings = base();
        settings.subdivision.elements_per_patch_edge = n;
        uniform_curve.push(measure(&settings, "uniform", n, "–"));
    }
    // Per start: its adaptive curve.
    let mut adaptive_curves = Vec::new();
    for &start in adaptive_starts {
        let initial = per_edge
            .iter()
            .position(|&n| n == start)
            .map_or(0.0, |i| uniform_curve[i].0);
        let mut curve = Vec::new();
        for &(budget, _) in uniform_curve.iter().take(adaptive_runs) {
            if budget <= initial {
                continue;
            }
            let mut settings = base();
            settings.subdivision.elements_per_patch_edge = start;
            settings.refinement.mode = SubdivisionMode::Adaptive;
            settings.refinement.max_elements = budget as usize;
            if let Some((passes, threshold)) = refine {
                settings.refinement.passes = passes;
                settings.refinement.gradient_threshold = threshold;
            }
            curve.push((
                budget,
                measure(&settings, "adaptive", start, &budget.to_string()),
            ));
        }
        adaptive_curves.push((start, curve));
    }

    if error_breakdown {
        let near = near_contact(&triangles(&scene), &probes, 0.01);
        let count = near.iter().filter(|n| **n).count();
        println!(
            "\n| mode | elements per patch edge | elements | probe RMS error | share of its square at the {count} probes within 1 cm of another surface |"
        );
        println!("|---|---|---|---|---|");
        for (mode, per_edge, elements, error, values) in runs.borrow().iter() {
            println!(
                "| {mode} | {per_edge} | {elements} | {:.2}% | {:.0}% |",
                100.0 * error,
                100.0 * error_share(values, &truth_values, &near)
            );
        }
        // Per surface: its probes' error relative to their own reference, and its share of
        // the squared error of all probes.
        let names: Vec<&str> = scene
            .instances
            .iter()
            .map(|i| i.node_name.as_str())
            .collect();
        let header: String = names
            .iter()
            .enumerate()
            .map(|(k, name)| {
                let count = probe_instances.iter().filter(|&&o| o == k).count();
                format!(" {name} ({count}) |")
            })
            .collect();
        println!(
            "\n| mode | elements per patch edge | elements |{header}\n|---|---|---|{}",
            "---|".repeat(names.len())
        );
        let on_surface: Vec<Vec<bool>> = (0..names.len())
            .map(|k| probe_instances.iter().map(|&o| o == k).collect())
            .collect();
        for (mode, per_edge, elements, _, values) in runs.borrow().iter() {
            let cells: String = on_surface
                .iter()
                .map(|on| {
                    format!(
                        " {:.2}% · {:.0}% |",
                        100.0 * relative_rms_where(values, &truth_values, |i| on[i]),
                        100.0 * error_share(values, &truth_values, on)
                    )
                })
                .collect();
            println!("| {mode} | {per_edge} | {elements} |{cells}");
        }
    }

    // The error of uniform `n` per patch edge with `change` made to the study's settings.
    let uniform_error_with = |n: usize, change: &dyn Fn(&mut BakeSettings)| {
        let mut settings = base();
        settings.subdivision.elements_per_patch_edge = n;
        change(&mut settings);
        relative_rms(
            &irradiance(&run(&scene, &settings, &probes).0),
            &truth_values,
        )
    };

    if shooting_ablation {
        // What two of the bake's choices buy: the same uniform runs with patches shooting
        // uniformly over their area, and with the field's nodes taking their elements' mean.
        println!(
            "\n| elements per patch edge | elements | probe RMS error, patches shoot uniformly | probe RMS error, mean nodal rule | probe RMS error, as built (rows above) |"
        );
        println!("|---|---|---|---|---|");
        // The as-built column is the uniform rows above (same settings): only the others run.
        for (&n, &(elements, built)) in per_edge.iter().zip(&uniform_curve) {
            let uniform_shooting =
                uniform_error_with(n, &|s| s.solver.shoot_element_distribution = false);
            let mean_rule = uniform_error_with(n, &|s| s.nodal_rule = Some(NodalRule::Mean));
            println!(
                "| {n} | {elements} | {:.2}% | {:.2}% | {:.2}% |",
                100.0 * uniform_shooting,
                100.0 * mean_rule,
                100.0 * built
            );
        }
    }

    // What the weak-shot floor following the elements buys, and what the finer mesh buys at
    // equal shot resolution: the same uniform runs with the floor fixed at the solver's
    // (`--fixed-weak-shots`) and with every shot at full resolution (the floor an adaptive run's
    // final solve reaches once its finest elements are six or more to a patch edge).
    let mut full_resolution_curve = Vec::new();
    if base().weak_shots_follow_elements && base().solver.weak_shot_resolution < 1.0 {
        println!(
            "\n| elements per patch edge | elements | probe RMS error, weak-shot floor fixed | probe RMS error, every shot at full resolution | probe RMS error, as built (rows above) |"
        );
        println!("|---|---|---|---|---|");
        for (&n, &(elements, built)) in per_edge.iter().zip(&uniform_curve) {
            let fixed = uniform_error_with(n, &|s| s.weak_shots_follow_elements = false);
            let full = uniform_error_with(n, &|s| s.solver.weak_shot_resolution = 1.0);
            full_resolution_curve.push((elements, full));
            println!(
                "| {n} | {elements} | {:.2}% | {:.2}% | {:.2}% |",
                100.0 * fixed,
                100.0 * full,
                100.0 * built
            );
        }
    }

    if let Some(rule) = rule_ablation {
        let built_rule = base().field_rule();
        println!(
            "\n| elements per patch edge | elements | probe RMS error, {rule:?} nodal rule | probe RMS error, as built ({built_rule:?}, rows above) |"
        );
        println!("|---|---|---|---|");
        for (&n, &(elements, built)) in per_edge.iter().zip(&uniform_curve) {
            println!(
                "| {n} | {elements} | {:.2}% | {:.2}% |",
                100.0 * uniform_error_with(n, &|s| s.nodal_rule = Some(rule)),
                100.0 * built
            );
        }
    }

    if noise_table {
        // The finest uniform mesh at three dome frequencies; every mesh with two solver seeds.
        let &n = per_edge.last().expect("uniform runs");
        let finest = |frequency: u32| {
            let mut settings = base();
            settings.subdivision.elements_per_patch_edge = n;
            settings.solver.dome.frequency = frequency;
            irradiance(&run(&scene, &settings, &probes).0)
        };
        let default_frequency = base().solver.dome.frequency;
        println!(
            "\n| {n} elements per patch edge | dome frequency 16 | {default_frequency} (as built) | 64 |"
        );
        println!("|---|---|---|---|");
        // As built: the uniform run above, not run again.
        let as_built = uniform_curve.last().expect("uniform runs").1;
        println!(
            "| probe RMS error | {:.2}% | {:.2}% | {:.2}% |",
            100.0 * relative_rms(&finest(16), &truth_values),
            100.0 * as_built,
            100.0 * relative_rms(&finest(64), &truth_values)
        );
        println!(
            "\n| elements per patch edge | elements | two solver seeds apart (RMS, relative to the reference) | form-factor noise of one run (÷ √2) |"
        );
        println!("|---|---|---|---|");
        for (&n, &(elements, _)) in per_edge.iter().zip(&uniform_curve) {
            let run_with = |seed: u64| {
                let mut settings = base();
                settings.subdivision.elements_per_patch_edge = n;
                settings.solver.seed = seed;
                irradiance(&run(&scene, &settings, &probes).0)
            };
            let (a, b) = (run_with(1), run_with(2));
            let apart = rms_apart(&a, &b, &truth_values);
            println!(
                "| {n} | {elements} | {:.2}% | {:.2}% |",
                100.0 * apart,
                100.0 * apart / 2f64.sqrt()
            );
        }
    }

    // Equal count: the error ratio at each budget. Equal error: the uniform element count
    // that reaches each adaptive error, interpolated on log–log axes. Against the uniform runs
    // as built, and (where the floor follows the elements) against them with every shot at full
    // resolution, as the adaptive runs' final solves are.
    let against = [
        ("", &uniform_curve),
        (
            ", against uniform with every shot at full resolution",
            &full_resolution_curve,
        ),
    ];
    for (label, uniform) in against {
        if uniform.is_empty() {
            continue;
        }
        for (start, curve) in &adaptive_curves {
            if !curve.is_empty() {
                ratio_table(
                    &format!("adaptive from {start} per patch edge{label}"),
                    uniform,
                    curve,
                );
            }
        }
    }
}

/// Per adaptive run (budget, (elements, error)): the error ratio to the uniform run whose count
/// is its budget, the uniform element count that reaches its error (log–log along `uniform`,
/// decreasing) and that count over its own.
pub(crate) fn ratio_table(name: &str, uniform: &[(f64, f64)], adaptive: &[(f64, (f64, f64))]) {
    println!(
        "\n| {name}: elements (uniform) | error ratio uniform / adaptive at equal count | uniform elements for the adaptive error | element ratio |"
    );
    println!("|---|---|---|---|");
    let finest = uniform.last().expect("uniform runs").0;
    for &(budget, (elements, error)) in adaptive {
        let u = uniform
            .iter()
            .find(|u| u.0 == budget)
            .expect("budgets are uniform counts");
        let needed = elements_for_error(uniform, error);
        println!(
            "| {} | {:.2}× | {} | {} |",
            u.0,
            u.1 / error,
            needed.map_or("beyond the finest uniform mesh".into(), |n| format!(
                "{n:.0}"
            )),
            needed.map_or(format!("> {:.1}×", finest / elements), |n| format!(
                "{:.1}×",
                n / elements
            )),
        );
    }
}

/// `DomeSettings::small_receiver_cells` where the example turns it on.
pub(crate) const SMALL_RECEIVER_CELLS: f64 = 4.0;

/// The `cornell-small-receivers` runs' solver: receivers expected to cover fewer than four of a
/// shot's dome cells get Lambert's value times a shadow ray (`DomeSettings::small_receiver_cells`),
/// and near receivers smaller than a near-field stratum their value by reciprocity
/// (`SolverSettings::reciprocal_near_field`).
pub(crate) fn small_receivers_exact(settings: &mut BakeSettings) {
    settings.solver.dome.small_receiver_cells = SMALL_RECEIVER_CELLS;
    settings.solver.reciprocal_near_field = true;
}

impl Study<'static> {
    /// The Cornell box against its gathered reference, both modes with the accurate solver and
    /// direct light per texel: uniform 1 to 6 elements per patch edge, adaptive from 1 and from
    /// 2 at each of their counts, no ablation or breakdown. Each study names what it changes.
    pub(crate) const CORNELL_ACCURATE: Study<'static> = Study {
        name: "",
        scene: CORNELL,
        per_edge: &[1, 2, 3, 4, 6],
        hq_runs: true,
        adaptive_runs: 5,
        adaptive_starts: &[1, 2],
        shooting_ablation: false,
        direct_light: DirectLighting::Texels,
        error_breakdown: false,
        patch_sizes: &[],
        refine: None,
        rule_ablation: None,
        noise_table: false,
        shooters: None,
        adjust: |_| {},
    };

    /// The furnished room against its gathered reference, both modes with the bake's default
    /// solver and direct light per texel.
    pub(crate) const ROOM_DEFAULT: Study<'static> = Study {
        name: "",
        scene: ROOM,
        hq_runs: false,
        ..Study::CORNELL_ACCURATE
    };
}
