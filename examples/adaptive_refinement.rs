//! Adaptive against uniform elements at equal element counts: probe RMS error against a
//! converged fine reference, on the bundled Cornell box and furnished room, all in one run.
//!
//! Probes are points spread uniformly by area over every triangle (seeded, so every run uses
//! the same ones); each reads the irradiance the lightmap stores there (exact direct light plus
//! the element field's indirect light, [`bevy_radiosity::core::field`]). The error is
//! √(Σ (E − E_ref)² / Σ E_ref²), channels summed. Both modes run the bake's default solver
//! settings (and, on the Cornell box, once more with the reference's solver, so that the element
//! mesh is all that differs), with direct light per texel (the default) and again with direct
//! light carried by the elements (`DirectLighting::Elements`, where refinement has the lights'
//! shadows to find). Adaptive runs start from 1 and from 2 (the bake's default) elements per
//! patch edge and get the uniform runs' element counts as budgets. On the Cornell box the
//! uniform runs also run with patches shooting uniformly, with the mean nodal rule and with the
//! conserving one (those whose elements carry direct light: with the gradient rule), to show
//! what those choices buy; the runs with the accurate solver are split by where their
//! error lies (near contacts, and per surface).
//!
//! The reference gathers each probe's reflected light over its hemisphere
//! ([`bevy_radiosity::bake::gather`]: exact direct light at every ray's hit, the fine solve's field for
//! the light reflected more than once) instead of interpolating it from an element mesh, so its
//! error does not follow any mesh's pattern, and the solve under it averages out its elements'
//! form-factor noise. On the Cornell box: patches of 1/16 m with 2 elements per edge, a dome of
//! frequency 64, 4 shooting points and 64 near-field points, unshot 1e-4, 4,096 rays a probe; on
//! the furnished room: the default patches with 4 elements per edge, the default solver, unshot
//! 1e-4, 1,024 rays a probe. References are kept in target/ between runs.
//!
//! `cargo run --release --no-default-features --features baker,scenes --example adaptive_refinement -- cornell`
//! (or `room`, or both when no argument; `cornell-elements` / `room-elements` for the runs
//! whose elements carry direct light alone, `cornell-patches` for uniform runs at smaller
//! patches, `cornell-shooters` for both modes with smaller patches and with shooters that split
//! with their elements, `room-patches` for both modes on the room with patches of 0.5 m,
//! `cornell-floor` for finer uniform meshes, deeper refinement, the finest mesh's
//! form-factor noise and a second reference, the same method's own finest mesh,
//! `cornell-texels` for refinement allowed down to a quarter of the bake's texel (also at a
//! finer dome) and the contact criterion's weight, `cornell-small-receivers` for both modes
//! with the small receivers' form factors exact (`DomeSettings::small_receiver_cells`,
//! `SolverSettings::reciprocal_near_field`) at the bake's texel and below it, and
//! `cornell-small-receivers-cost` for each of those options alone,
//! `cornell-gather` and `room-gather` for the final gather, `BakeSettings::final_gather_rays`,
//! `cornell-cache` for its irradiance cache beside the gather everywhere, the room's only
//! gathered run, `headroom` for the equidistribution bound, what any element mesh could gain
//! on each scene, `reference-noise` for the references' own noise, each computed again with
//! another seed, and `room-weak-shots` for the room's runs with the weak-shot floor fixed, as
//! its other tables keep it, following the elements, as the bake does, and at full resolution;
//! the Cornell box's default-solver study runs its uniform meshes with the floor fixed and at
//! full resolution too, and sets the adaptive runs against the latter as well) prints the Markdown
//! tables in docs/adaptive.md.

use bevy_radiosity::bake::{BakeSettings, Baked, DirectLighting, GatherScope, Probe, bake};
use bevy_radiosity::core::field::NodalRule;
use bevy_radiosity::core::refine::SubdivisionMode;
use bevy_radiosity::io::gltf_import::ImportedScene;
use glam::DVec3;
use rand::{Rng, SeedableRng};
use std::ops::ControlFlow;
use std::time::Instant;

fn run(scene: &ImportedScene, settings: &BakeSettings, probes: &[Probe]) -> (Baked, f64) {
    let start = Instant::now();
    let baked = bake(scene, settings, probes, |_| ControlFlow::Continue(())).expect("bakes");
    (baked, start.elapsed().as_secs_f64())
}

/// The scene's world-space triangles (counter-clockwise from the front) with their areas and
/// the index of the instance (glTF node) they belong to.
fn triangles(scene: &ImportedScene) -> Vec<([DVec3; 3], f64, usize)> {
    let mut triangles = Vec::new();
    for (k, instance) in scene.instances.iter().enumerate() {
        for primitive in &instance.primitives {
            for c in primitive.indices.chunks_exact(3) {
                let mut v =
                    [0, 1, 2].map(|k| instance.world_position(primitive.positions[c[k] as usize]));
                if instance.mirrors() {
                    v.swap(1, 2);
                }
                let area = 0.5 * (v[1] - v[0]).cross(v[2] - v[0]).length();
                if area > 0.0 {
                    triangles.push((v, area, k));
                }
            }
        }
    }
    triangles
}

/// Distance from `p` to the triangle `t` (its closest point: inside, on an edge or a corner).
fn distance_to_triangle(p: DVec3, [a, b, c]: [DVec3; 3]) -> f64 {
    let n = (b - a).cross(c - a).normalize();
    let on_plane = p - n * n.dot(p - a);
    let inside = [(a, b), (b, c), (c, a)]
        .iter()
        .all(|&(u, v)| (v - u).cross(on_plane - u).dot(n) >= 0.0);
    if inside {
        return n.dot(p - a).abs();
    }
    [(a, b), (b, c), (c, a)]
        .iter()
        .map(|&(u, v)| {
            let t = ((p - u).dot(v - u) / (v - u).length_squared()).clamp(0.0, 1.0);
            (p - (u + (v - u) * t)).length()
        })
        .fold(f64::INFINITY, f64::min)
}

/// Per probe: the distance to the nearest other surface — a triangle not in the probe's own
/// plane (a corner, a block's foot).
fn contact_distances(triangles: &[([DVec3; 3], f64, usize)], probes: &[Probe]) -> Vec<f64> {
    probes
        .iter()
        .map(|probe| {
            triangles
                .iter()
                .filter(|&&(t, _, _)| {
                    let n = (t[1] - t[0]).cross(t[2] - t[0]).normalize();
                    !(n.dot(probe.n) > 0.999 && n.dot(probe.p - t[0]).abs() < 1e-6)
                })
                .map(|&(t, _, _)| distance_to_triangle(probe.p, t))
                .fold(f64::INFINITY, f64::min)
        })
        .collect()
}

/// Per probe: whether another surface comes within `radius` of it.
fn near_contact(
    triangles: &[([DVec3; 3], f64, usize)],
    probes: &[Probe],
    radius: f64,
) -> Vec<bool> {
    contact_distances(triangles, probes)
        .into_iter()
        .map(|d| d < radius)
        .collect()
}

/// The share of Σ (E − E_ref)² that the `marked` probes hold.
fn error_share(a: &[Option<DVec3>], reference: &[Option<DVec3>], marked: &[bool]) -> f64 {
    let (mut part, mut all) = (0.0, 0.0);
    for ((x, y), m) in a.iter().zip(reference).zip(marked) {
        if let (Some(x), Some(y)) = (x, y) {
            let e = (x.element_sum() - y.element_sum()).powi(2);
            all += e;
            if *m {
                part += e;
            }
        }
    }
    if all > 0.0 { part / all } else { 0.0 }
}

/// `count` points uniform by area over the scene's triangles, with their triangles' normals;
/// and per point, the instance (glTF node) of the triangle it was drawn on.
fn probes(scene: &ImportedScene, count: usize) -> (Vec<Probe>, Vec<usize>) {
    let triangles = triangles(scene);
    let total: f64 = triangles.iter().map(|t| t.1).sum();
    let mut cumulative = Vec::with_capacity(triangles.len());
    let mut sum = 0.0;
    for t in &triangles {
        sum += t.1;
        cumulative.push(sum / total);
    }
    let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
    (0..count)
        .map(|_| {
            let pick: f64 = rng.random();
            let index = cumulative
                .partition_point(|c| *c < pick)
                .min(triangles.len() - 1);
            let ([a, b, c], _, instance) = triangles[index];
            let (mut s, mut t): (f64, f64) = (rng.random(), rng.random());
            if s + t > 1.0 {
                (s, t) = (1.0 - s, 1.0 - t);
            }
            // A hair inside, as the texels are.
            let (s, t) = (0.002 + 0.996 * s, 0.002 + 0.996 * t);
            let p = a + (b - a) * s * (1.0 - 0.002) + (c - a) * t * (1.0 - 0.002);
            let probe = Probe {
                p,
                n: (b - a).cross(c - a).normalize(),
            };
            (probe, instance)
        })
        .unzip()
}

fn irradiance(baked: &Baked) -> Vec<Option<DVec3>> {
    baked.probes.iter().map(|p| p.irradiance).collect()
}

/// √(Σ (a − b)² / Σ b²) over probes both answered, channels summed.
fn relative_rms(a: &[Option<DVec3>], reference: &[Option<DVec3>]) -> f64 {
    relative_rms_where(a, reference, |_| true)
}

/// [`relative_rms`] over the probes `keep` accepts (by index).
fn relative_rms_where(
    a: &[Option<DVec3>],
    reference: &[Option<DVec3>],
    keep: impl Fn(usize) -> bool,
) -> f64 {
    let (mut error, mut norm) = (0.0, 0.0);
    for (i, (x, y)) in a.iter().zip(reference).enumerate() {
        if let (Some(x), Some(y), true) = (x, y, keep(i)) {
            error += (x.element_sum() - y.element_sum()).powi(2);
            norm += y.element_sum().powi(2);
        }
    }
    (error / norm).sqrt()
}

/// How far two runs land apart against the reference's norm, √(Σ (a − b)² / Σ ref²): the
/// spread of a run's form-factor noise when `a` and `b` differ only by the solver's seed.
fn rms_apart(a: &[Option<DVec3>], b: &[Option<DVec3>], reference: &[Option<DVec3>]) -> f64 {
    relative_rms(a, b) * norm_ratio(b, reference)
}

/// √(Σ a² / Σ b²) over probes both answered: turns an RMS relative to `a` into one relative to `b`.
fn norm_ratio(a: &[Option<DVec3>], b: &[Option<DVec3>]) -> f64 {
    let (mut x, mut y) = (0.0, 0.0);
    for (p, q) in a.iter().zip(b) {
        if let (Some(p), Some(q)) = (p, q) {
            x += p.element_sum().powi(2);
            y += q.element_sum().powi(2);
        }
    }
    (x / y).sqrt()
}

/// The scene's reference irradiance at `probes` (see the module docs), computed once and kept
/// in target/, keyed by what decides it: `reference` is (patch size, elements per patch edge),
/// `hq` the accurate solver at dome f = 64, `gather_rays` the probes' gather (0: the field).
fn reference_irradiance(
    name: &str,
    scene: &ImportedScene,
    file: &str,
    probes: &[Probe],
    reference: (f64, usize),
    hq_reference: bool,
    reference_gather_rays: usize,
) -> Vec<Option<DVec3>> {
    let settings = reference_settings(reference, hq_reference, reference_gather_rays);
    let key = reference_key(file, probes, reference, hq_reference, reference_gather_rays);
    cached_reference(name, scene, probes, &settings, &key)
}

/// What a cached reference's file is named by: the scene and what decides its reference.
fn reference_key(
    file: &str,
    probes: &[Probe],
    (reference_patch_size, reference_per_edge): (f64, usize),
    hq_reference: bool,
    reference_gather_rays: usize,
) -> String {
    format!(
        "{}-{reference_patch_size}-{reference_per_edge}-{}-{hq_reference}-gather{reference_gather_rays}",
        file.replace(['/', '.'], "_"),
        probes.len(),
    )
}

/// What a reference bake runs: the accurate solver at dome f = 64 where `hq_reference`, unshot
/// 1e-4, its probes gathering `reference_gather_rays` rays (0: read from the field).
fn reference_settings(
    (reference_patch_size, reference_per_edge): (f64, usize),
    hq_reference: bool,
    reference_gather_rays: usize,
) -> BakeSettings {
    let mut reference = BakeSettings::default();
    reference.subdivision.patch_size = reference_patch_size;
    reference.subdivision.elements_per_patch_edge = reference_per_edge;
    if hq_reference {
        reference = accurate(reference);
        reference.solver.dome.frequency = 64;
    }
    reference.solver.convergence = 1e-4;
    reference.probe_gather_rays = reference_gather_rays;
    // The references keep the weak-shot floor they were computed with: the room's fine solve
    // (4 elements per patch edge, the default solver) predates the floor following the
    // elements; the Cornell box's shoots everything at full resolution anyway.
    reference.weak_shots_follow_elements = false;
    reference
}

/// The probes' irradiance baked with `reference`, kept in target/ between runs (it is the slow
/// part) under `key`, which must name what decides it.
fn cached_reference(
    name: &str,
    scene: &ImportedScene,
    probes: &[Probe],
    reference: &BakeSettings,
    key: &str,
) -> Vec<Option<DVec3>> {
    let cache = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("target")
        .join(format!("adaptive-reference-{key}.json"));
    match std::fs::read(&cache)
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok())
    {
        Some(values) => values,
        None => {
            let (truth, seconds) = run(scene, reference, probes);
            eprintln!(
                "{name}: reference {} elements, {seconds:.1} s",
                truth.report.elements
            );
            let values = irradiance(&truth);
            std::fs::write(&cache, serde_json::to_vec(&values).unwrap()).unwrap();
            values
        }
    }
}

/// A bundled scene and the reference its probes are measured against (the module docs).
#[derive(Clone, Copy)]
struct Measured {
    name: &'static str,
    file: &'static str,
    /// (patch size, elements per patch edge) of the reference's fine solve.
    reference: (f64, usize),
    /// The reference's solve runs the accurate solver at dome f = 64.
    hq: bool,
    /// Rays each reference probe gathers.
    rays: usize,
    /// The runs' weak-shot floor follows their elements (`BakeSettings::weak_shots_follow_elements`,
    /// the bake's default). The room's tables were measured before it did, and rerunning them
    /// all takes hours on this machine: its runs keep the floor fixed, and `-- room-weak-shots`
    /// measures what following it changes there.
    weak_shots_follow_elements: bool,
}

const CORNELL: Measured = Measured {
    name: "Cornell box",
    file: "assets/cornell_box.glb",
    reference: (0.0625, 2),
    hq: true,
    rays: 4096,
    weak_shots_follow_elements: true,
};

const ROOM: Measured = Measured {
    name: "Furnished room",
    file: "assets/furnished_room.glb",
    reference: (0.25, 4),
    hq: false,
    rays: 1024,
    weak_shots_follow_elements: false,
};

impl Measured {
    /// `settings` as this scene's runs are measured (`weak_shots_follow_elements`).
    fn runs(&self, settings: BakeSettings) -> BakeSettings {
        BakeSettings {
            weak_shots_follow_elements: self.weak_shots_follow_elements,
            ..settings
        }
    }

    /// The scene, its 4,000 probes with the glTF node each lies on, and their reference.
    fn load(&self) -> (ImportedScene, Vec<Probe>, Vec<usize>, Vec<Option<DVec3>>) {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(self.file);
        let scene = bevy_radiosity::io::gltf_import::load(&path).expect("a bundled scene");
        let (probes, instances) = probes(&scene, 4000);
        let truth = reference_irradiance(
            self.name,
            &scene,
            self.file,
            &probes,
            self.reference,
            self.hq,
            self.rays,
        );
        (scene, probes, instances, truth)
    }
}

/// A run's settings: uniform elements, `per_edge` per patch edge, or adaptive from them up to
/// `budget` elements; the accurate solver where `hq`.
fn run_settings(
    direct_light: DirectLighting,
    hq: bool,
    per_edge: usize,
    budget: Option<usize>,
) -> BakeSettings {
    let mut settings = BakeSettings {
        direct_light,
        ..Default::default()
    };
    if hq {
        settings = accurate(settings);
    }
    settings.subdivision.elements_per_patch_edge = per_edge;
    if let Some(budget) = budget {
        settings.refinement.mode = SubdivisionMode::Adaptive;
        settings.refinement.max_elements = budget;
    }
    settings
}

/// The accurate solver: 4 shooting points, 64 near-field points, every shot at full resolution.
fn accurate(mut s: BakeSettings) -> BakeSettings {
    s.solver.shooting_points = 4;
    s.solver.near_field_points = 64;
    s.solver.weak_shot_resolution = 1.0;
    s
}

/// One scene's comparison.
struct Study<'a> {
    name: &'a str,
    /// The scene, its probes and their reference.
    scene: Measured,
    /// Uniform runs, elements per patch edge.
    per_edge: &'a [usize],
    /// Both modes run the accurate solver settings too (at the default dome), so that the
    /// comparison sees the element mesh rather than the default solver's form-factor noise.
    hq_runs: bool,
    /// Adaptive runs, at the first this many uniform runs' element counts.
    adaptive_runs: usize,
    /// Elements per patch edge the adaptive runs start from (each one a series; a budget not
    /// above the start's own count is left out).
    adaptive_starts: &'a [usize],
    /// Also the uniform runs with patches shooting uniformly over their area, and with the
    /// mean nodal rule.
    shooting_ablation: bool,
    /// Where the runs resolve direct light (the reference always computes it exactly).
    direct_light: DirectLighting,
    /// Also tables of where the error lies: the share of its square within 1 cm of a contact,
    /// and per surface (glTF node) its relative RMS error and share.
    error_breakdown: bool,
    /// Only a table of uniform runs at other patch sizes: (patch size, elements per edge).
    patch_sizes: &'a [(f64, usize)],
    /// The adaptive runs' solve-and-refine passes and mark threshold, where not the bake's
    /// (`RefinementSettings::passes`, `gradient_threshold`).
    refine: Option<(u32, f64)>,
    /// Also the uniform runs with this nodal rule instead of the bake's choice
    /// (`BakeSettings::field_rule`).
    rule_ablation: Option<NodalRule>,
    /// Also a table of the finest uniform run's form-factor noise: its error at three dome
    /// frequencies, and how far two solver seeds land apart (per run: that / √2).
    noise_table: bool,
    /// The runs' patch size and `--patch-splits`, where not the bake's (0.25 m, 0).
    shooters: Option<(f64, u32)>,
    /// Any other change to both modes' settings (a lightmap density, a dome frequency, a
    /// criterion's weight); the study's name says which.
    adjust: fn(&mut BakeSettings),
}

fn study(study: &Study) {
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
            settings.subdivision.patch_size = patch;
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
            settings.subdivision.patch_size = patch_size;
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
fn ratio_table(name: &str, uniform: &[(f64, f64)], adaptive: &[(f64, (f64, f64))]) {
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

/// The Cornell box with each small-receiver option alone and both, against neither, in one run:
/// probe error and solve time of two uniform meshes and of the deep adaptive run at 5,953.
fn small_receivers_cost_table() {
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
                settings.texels_per_unit = 256.0;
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
fn weak_shots_table() {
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
fn final_gather_table(room: bool, cache: bool) {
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
        // Everywhere, 256 rays did not finish in 49 minutes (docs/adaptive.md).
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

/// How much any element mesh could gain on a scene, from a uniform run's own errors.
///
/// Refinement moves elements from where a uniform mesh's error is small to where it is large.
/// With a local error density ε(x) at the uniform density n₀ that falls as (n₀ / n)^q where the
/// density is n (elements per area; q = 2 for linear elements on smooth light, error ∝ h²), the
/// squared error ∫ ε (n₀/n)^q subject to ∫ n = N is least for n ∝ ε^(1/(q+1)) (Lagrange), and
/// at equal count the uniform error over the best mesh's is
///   G = √( mean(ε) / mean(ε^(1/(q+1)))^(q+1) )
/// (means by area; G = 1 when ε is even). By the same model equal error needs G^(2/q) times
/// fewer elements. ε comes from the probes' squared errors, averaged over cells of a given size
/// on each surface (a probe by itself also counts the error's swing inside an element, which no
/// mesh redistributes), so G is an upper estimate: it also counts as movable the error that
/// no mesh at the texel limit removes (sub-texel contacts, the reference's own noise).
/// Beside it, per run: the share of the squared error the worst 1% of probes hold, and the
/// error of the probes farther than a texel (1/64 m) from any other surface.
/// The equidistribution bound's cells (m): about a uniform-2 and a uniform-4 element on the
/// Cornell box's walls.
const BOUND_COARSE_CELL: f64 = 0.092;
const BOUND_FINE_CELL: f64 = 0.046;

fn headroom_table() {
    println!("\n### What any mesh could gain: the equidistribution bound\n");
    println!(
        "| scene | direct light | mesh | elements | probe RMS error | worst 1% of probes' share | RMS beyond a texel from contacts | G, probes alone | G, 4.6 cm cells | G, 9.2 cm cells | G, 4.6 cm cells, beyond a texel from contacts |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    struct Scene {
        measured: Measured,
        /// (direct light, the accurate solver, elements per patch edge, adaptive budget)
        runs: Vec<(DirectLighting, bool, usize, Option<usize>)>,
        /// The run whose worst probes are listed after the table.
        listed: usize,
        patchwork: Patchwork,
    }
    let cornell_runs = |direct| {
        vec![
            (direct, true, 2, None),
            (direct, true, 3, None),
            (direct, true, 4, None),
            (direct, true, 6, None),
            (direct, true, 8, None),
            (direct, true, 2, Some(1851)),
        ]
    };
    let mut cornell = cornell_runs(DirectLighting::Texels);
    cornell.extend(cornell_runs(DirectLighting::Elements));
    let scenes = [
        Scene {
            measured: CORNELL,
            runs: cornell,
            listed: 2,
            patchwork: Patchwork {
                level_sets: &[&[2, 4, 8], &[2, 3, 4, 6, 8]],
                budget_levels: &[3, 4, 6],
                // The bound's own cells.
                cell_sizes: [BOUND_COARSE_CELL, BOUND_FINE_CELL],
            },
        },
        Scene {
            measured: ROOM,
            runs: vec![
                (DirectLighting::Texels, false, 1, None),
                (DirectLighting::Texels, false, 2, None),
                (DirectLighting::Texels, false, 3, None),
                (DirectLighting::Texels, false, 4, None),
                (DirectLighting::Texels, false, 1, Some(43648)),
            ],
            listed: 1,
            patchwork: Patchwork {
                // The room's adaptive runs start from one element per patch edge.
                level_sets: &[&[1, 2, 4], &[1, 2, 3, 4]],
                budget_levels: &[2, 3],
                // Cells of two patches and of one: the room's probes are far sparser (the
                // table of probes per cell after the patchwork's).
                cell_sizes: [0.5, 0.25],
            },
        },
    ];
    // The listed runs' worst probes and the patchwork oracle's rows, printed after the table.
    let (mut listing, mut patchwork, mut under_a_texel, mut per_cell) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for scene_runs in &scenes {
        let (scene, probes, instances, truth) = scene_runs.measured.load();
        let distances = contact_distances(&triangles(&scene), &probes);
        let far: Vec<bool> = distances.iter().map(|&d| d > 1.0 / 64.0).collect();
        // Uniform runs: (direct light, per edge) → (elements, per probe its squared error).
        let mut uniform_errors = Vec::new();
        for (run_index, &(direct_light, hq, per_edge, budget)) in scene_runs.runs.iter().enumerate()
        {
            let settings =
                scene_runs
                    .measured
                    .runs(run_settings(direct_light, hq, per_edge, budget));
            let (baked, _) = run(&scene, &settings, &probes);
            let values = irradiance(&baked);
            // Per probe both answered: its squared error.
            let squared: Vec<(usize, f64)> = values
                .iter()
                .zip(&truth)
                .enumerate()
                .filter_map(|(i, (a, t))| {
                    Some((
                        i,
                        (a.as_ref()?.element_sum() - t.as_ref()?.element_sum()).powi(2),
                    ))
                })
                .collect();
            if budget.is_none() {
                let mut per_probe = vec![None; probes.len()];
                for &(i, e) in &squared {
                    per_probe[i] = Some(e);
                }
                uniform_errors.push((direct_light, per_edge, baked.report.elements, per_probe));
            }
            let mut sorted = squared.clone();
            sorted.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
            let total: f64 = sorted.iter().map(|s| s.1).sum();
            let worst = sorted[..sorted.len() / 100]
                .iter()
                .map(|s| s.1)
                .sum::<f64>()
                / total;
            if run_index == scene_runs.listed {
                for &(i, e) in &sorted[..8] {
                    let (p, t, a) = (probes[i].p, truth[i].unwrap(), values[i].unwrap());
                    listing.push(format!(
                        "| {} | {} | ({:.3}, {:.3}, {:.3}) | {:.1} mm | {:.3} | {:.3} | {:.1}% |",
                        scene_runs.measured.name,
                        scene.instances[instances[i]].node_name,
                        p.x,
                        p.y,
                        p.z,
                        1000.0 * distances[i],
                        t.element_sum(),
                        a.element_sum(),
                        100.0 * e / total
                    ));
                }
            }
            // G for q = 2 from ε averaged per cell (0: per probe); each probe weighs its
            // cell's mean, so cells weigh by their probes, i.e. by area.
            let bound = |cell: f64, beyond_contacts: bool| {
                let mut cells: std::collections::BTreeMap<(usize, [i64; 3]), (f64, usize)> =
                    Default::default();
                for &(i, e) in squared.iter().filter(|(i, _)| far[*i] || !beyond_contacts) {
                    let key = if cell > 0.0 {
                        cell_of(instances[i], probes[i].p, cell)
                    } else {
                        (i, [0; 3])
                    };
                    let c = cells.entry(key).or_default();
                    c.0 += e;
                    c.1 += 1;
                }
                let (mut mean, mut mean_root, mut n) = (0.0, 0.0, 0.0);
                for &(sum, count) in cells.values() {
                    let eps = sum / count as f64;
                    mean += sum;
                    mean_root += eps.cbrt() * count as f64;
                    n += count as f64;
                }
                ((mean / n) / (mean_root / n).powi(3)).sqrt()
            };
            let mesh = match budget {
                None => format!("uniform {per_edge} per patch edge"),
                Some(b) => format!("adaptive from {per_edge}, at most {b}"),
            };
            let bounds = if budget.is_none() {
                format!(
                    "{:.2}× | {:.2}× | {:.2}× | {:.2}×",
                    bound(0.0, false),
                    bound(BOUND_FINE_CELL, false),
                    bound(BOUND_COARSE_CELL, false),
                    bound(BOUND_FINE_CELL, true)
                )
            } else {
                // The model assumes the run's density is even: not for an adaptive mesh.
                "– | – | – | –".to_string()
            };
            println!(
                "| {} | {} | {mesh} | {} | {:.2}% | {:.0}% | {:.2}% | {bounds} |",
                scene_runs.measured.name,
                match (direct_light, hq) {
                    (DirectLighting::Texels, true) => "per texel, accurate solver",
                    (DirectLighting::Texels, false) => "per texel, default solver",
                    (DirectLighting::Elements, _) => "elements, accurate solver",
                },
                baked.report.elements,
                100.0 * relative_rms(&values, &truth),
                100.0 * worst,
                100.0 * relative_rms_where(&values, &truth, |i| far[i]),
            );
        }
        // The uniform meshes, cut as the bake cuts them: per level, per probe the area of the
        // element it lies on.
        let source = bevy_radiosity::bake::radiosity_scene(&scene, &BakeSettings::default());
        let element_areas = uniform_errors
            .iter()
            .map(|u| (u.1, u.2))
            .collect::<std::collections::BTreeMap<_, _>>()
            .into_iter()
            .map(|(per_edge, elements)| {
                (
                    per_edge,
                    probe_element_areas(&source, &probes, per_edge, elements),
                )
            })
            .collect::<std::collections::BTreeMap<_, _>>();
        // Where a uniform level's elements cover less than a texel: per level, per surface the
        // smallest element its probes lie on.
        for (per_edge, areas) in &element_areas {
            let mut smallest: std::collections::BTreeMap<&str, f64> = Default::default();
            for (i, &area) in areas.iter().enumerate() {
                if !covers_a_texel(area) {
                    let name = scene.instances[instances[i]].node_name.as_str();
                    let s = smallest.entry(name).or_insert(area);
                    *s = s.min(area);
                }
            }
            under_a_texel.push(format!(
                "| {} | {per_edge} | {} |",
                scene_runs.measured.name,
                if smallest.is_empty() {
                    "none".to_string()
                } else {
                    smallest
                        .iter()
                        .map(|(name, a)| format!("{name} ({:.2} cm²)", 1e4 * a))
                        .collect::<Vec<_>>()
                        .join(", ")
                }
            ));
        }
        // The bound's cells and the patchwork's.
        let mut sizes = vec![BOUND_COARSE_CELL, BOUND_FINE_CELL];
        sizes.extend(scene_runs.patchwork.cell_sizes);
        sizes.sort_by(|a, b| b.total_cmp(a));
        sizes.dedup();
        for size in sizes {
            let cells: std::collections::BTreeSet<_> = (0..probes.len())
                .map(|i| cell_of(instances[i], probes[i].p, size))
                .collect();
            per_cell.push(format!(
                "| {} | {:.1} cm | {} | {:.1} |",
                scene_runs.measured.name,
                100.0 * size,
                cells.len(),
                probes.len() as f64 / cells.len() as f64
            ));
        }
        patchwork.push((
            scene_runs.patchwork.budget_levels,
            patchwork_rows(
                scene_runs.measured.name,
                &probes,
                &instances,
                &truth,
                &uniform_errors,
                &element_areas,
                scene_runs.patchwork,
            ),
        ));
    }
    // One patchwork table per scene: their columns are the scenes' own budgets.
    for (budget_levels, rows) in patchwork {
        let columns: Vec<String> = budget_levels
            .iter()
            .enumerate()
            .map(|(k, n)| match k {
                0 => format!(
                    "at uniform {n}'s count: error · ratio to uniform · element ratio at equal error"
                ),
                _ => format!("at uniform {n}'s"),
            })
            .collect();
        println!(
            "\n| scene | direct light | levels (uniform elements per patch edge) | finest element | cells | probes scored by the levels chosen by | {} |",
            columns.join(" | ")
        );
        println!("|---|---|---|---|---|---|{}", "---|".repeat(columns.len()));
        for line in rows {
            println!("{line}");
        }
    }
    println!("\n| scene | cells | cells holding probes | probes per cell, mean |");
    println!("|---|---|---|---|");
    for line in per_cell {
        println!("{line}");
    }
    println!(
        "\n| scene | uniform elements per patch edge | surfaces whose probes lie on elements under a texel (the smallest) |"
    );
    println!("|---|---|---|");
    for line in under_a_texel {
        println!("{line}");
    }
    println!(
        "\n| scene | surface (glTF node) | probe | to the nearest other surface | reference | uniform run | share of its squared error |"
    );
    println!("|---|---|---|---|---|---|---|");
    for line in listing {
        println!("{line}");
    }
}

/// The cube of side `size` (world grid) holding `p`, on the surface (glTF node) `instance`.
fn cell_of(instance: usize, p: DVec3, size: f64) -> (usize, [i64; 3]) {
    let q = (p / size).floor();
    (instance, [q.x as i64, q.y as i64, q.z as i64])
}

/// Whether an element of `area` covers a texel of the bake's default density, the least a
/// refinement split may leave (`RefinementSettings::min_element_size`, raised to a texel).
fn covers_a_texel(area: f64) -> bool {
    area >= (1.0 / BakeSettings::default().texels_per_unit as f64).powi(2) * (1.0 - 1e-9)
}

/// Per probe, the area of the element it lies on in the uniform mesh of `per_edge` elements per
/// patch edge cut from `source`, the bake's radiosity scene (`elements` is the bake's count,
/// checked).
fn probe_element_areas(
    source: &bevy_radiosity::core::scene::Scene,
    probes: &[Probe],
    per_edge: usize,
    elements: usize,
) -> Vec<f64> {
    let settings = bevy_radiosity::core::patches::SubdivisionSettings {
        elements_per_patch_edge: per_edge,
        ..BakeSettings::default().subdivision
    };
    let mesh = bevy_radiosity::core::patches::Discretization::uniform(source, &settings)
        .expect("the bundled scene cuts");
    assert_eq!(mesh.elements.len(), elements, "the bake's mesh");
    probes
        .iter()
        .map(|probe| {
            mesh.elements
                .iter()
                .find(|e| {
                    let v = e.vertices();
                    e.normal.dot(probe.n) > 0.999
                        && e.normal.dot(probe.p - v[0]).abs() < 1e-5
                        && (0..v.len()).all(|k| {
                            let (a, b) = (v[k], v[(k + 1) % v.len()]);
                            (b - a).cross(probe.p - a).dot(e.normal) >= -1e-12
                        })
                })
                .expect("every probe lies on an element")
                .area
        })
        .collect()
}

/// A scene's patchwork oracle ([`patchwork_rows`]).
#[derive(Clone, Copy)]
struct Patchwork {
    /// Its level sets: uniform elements per patch edge, the adaptive runs' start first.
    level_sets: &'static [&'static [usize]],
    /// The uniform levels at whose element counts it runs.
    budget_levels: &'static [usize],
    /// Its cells' sizes, coarse first.
    cell_sizes: [f64; 2],
}

/// The best that refinement's own steps could do with a perfect error estimate: each cell of
/// each surface takes the error its probes have in one of the uniform runs `levels` (elements
/// per patch edge) at that run's element density, and the levels are chosen to least total
/// squared error within a budget (Lagrange: per cell the level least in error + λ · elements, λ
/// bisected to the budget). Each of `level_sets` starts from the adaptive runs' start: on the
/// Cornell box 2, 4 and 8 are the levels an element of the default start reaches (a split
/// leaves four), and 2, 3, 4, 6 and 8 step the edge by about √2, as splits into two would; on
/// the room, whose adaptive runs start from 1, 1, 2 and 4, and 1, 2, 3 and 4. Each set runs
/// with every level in every cell, and (`element_areas`: per level per probe its element's
/// area) with a level finer than the start only where its elements cover at least a texel —
/// refinement's own limit; over cells of both `cell_sizes`; and with the levels chosen by the
/// probes that then score them (optimistic: a choice among levels picks their noise too), or
/// cross-validated, each half of the probes (even and odd indices) scored by the choice the
/// other half made. It leaves out how a level's elements change the light shot onto the others,
/// and it costs a cell its share of the area (of the probes) × the level's element count, as if
/// each uniform mesh were equally dense everywhere. One row per variant, at the counts of the
/// uniform levels `budget_levels`: the error, the ratio to uniform at that count, and the
/// element ratio at equal error along the uniform curve.
fn patchwork_rows(
    scene: &str,
    probes: &[Probe],
    instances: &[usize],
    truth: &[Option<DVec3>],
    uniform_errors: &[(DirectLighting, usize, usize, Vec<Option<f64>>)],
    element_areas: &std::collections::BTreeMap<usize, Vec<f64>>,
    Patchwork {
        level_sets,
        budget_levels,
        cell_sizes,
    }: Patchwork,
) -> Vec<String> {
    type Run = (DirectLighting, usize, usize, Vec<Option<f64>>);
    /// A cell: its probe count; per level the squared error of its even- and odd-indexed
    /// probes; per level whether its elements all cover a texel there (the start's always may).
    struct Cell {
        count: f64,
        error: [Vec<f64>; 2],
        covers: Vec<bool>,
    }
    let mut rows = Vec::new();
    for direct_light in [DirectLighting::Texels, DirectLighting::Elements] {
        let name = match direct_light {
            DirectLighting::Texels => "per texel",
            DirectLighting::Elements => "elements",
        };
        let runs: Vec<&Run> = uniform_errors
            .iter()
            .filter(|u| u.0 == direct_light)
            .collect();
        let level = |n: usize| runs.iter().copied().find(|u| u.1 == n);
        let budgets: Vec<&Run> = budget_levels.iter().filter_map(|&n| level(n)).collect();
        // The probes every run answered, and their reference's squared norm.
        let used: Vec<usize> = (0..probes.len())
            .filter(|&i| truth[i].is_some() && runs.iter().all(|u| u.3[i].is_some()))
            .collect();
        let norm: f64 = used
            .iter()
            .map(|&i| truth[i].unwrap().element_sum().powi(2))
            .sum();
        let relative =
            |run: &Run| (used.iter().map(|&i| run.3[i].unwrap()).sum::<f64>() / norm).sqrt();
        // The uniform curve of this table (elements, error over the same probes), by count.
        let mut curve: Vec<(f64, f64)> = runs.iter().map(|u| (u.2 as f64, relative(u))).collect();
        curve.sort_by(|a, b| a.0.total_cmp(&b.0));
        let Some(least) = curve.iter().copied().min_by(|a, b| a.1.total_cmp(&b.1)) else {
            continue;
        };
        if budgets.is_empty() {
            continue;
        }
        rows.push(format!(
            "| {scene} | {name} | uniform | – | – | – | {} |",
            budgets
                .iter()
                .map(|u| format!("{:.2}% ({})", 100.0 * relative(u), u.2))
                .collect::<Vec<_>>()
                .join(" | ")
        ));
        for &level_set in level_sets {
            let Some(levels) = level_set
                .iter()
                .map(|&n| level(n))
                .collect::<Option<Vec<_>>>()
            else {
                continue;
            };
            for (limited, cell_size, cross) in [false, true].into_iter().flat_map(|l| {
                cell_sizes
                    .into_iter()
                    .flat_map(move |c| [false, true].map(|x| (l, c, x)))
            }) {
                let mut cells: std::collections::BTreeMap<(usize, [i64; 3]), Cell> =
                    Default::default();
                for &i in &used {
                    let c = cells
                        .entry(cell_of(instances[i], probes[i].p, cell_size))
                        .or_insert_with(|| Cell {
                            count: 0.0,
                            error: [vec![0.0; levels.len()], vec![0.0; levels.len()]],
                            covers: vec![true; levels.len()],
                        });
                    c.count += 1.0;
                    for (k, run) in levels.iter().enumerate() {
                        c.error[i % 2][k] += run.3[i].unwrap();
                        c.covers[k] &= k == 0 || covers_a_texel(element_areas[&run.1][i]);
                    }
                }
                let probe_count = used.len() as f64;
                // A cell's elements at level k: its share of the area × that run's count.
                let cost = |c: &Cell, k: usize| c.count / probe_count * levels[k].2 as f64;
                // Per cell the level least in `judged` error + λ · elements; the elements.
                let choose = |lambda: f64, judged: &dyn Fn(&Cell, usize) -> f64| {
                    let mut elements = 0.0;
                    let chosen: Vec<usize> = cells
                        .values()
                        .map(|c| {
                            let k = (0..levels.len())
                                .filter(|&k| !limited || c.covers[k])
                                .min_by(|&a, &b| {
                                    (judged(c, a) + lambda * cost(c, a))
                                        .total_cmp(&(judged(c, b) + lambda * cost(c, b)))
                                })
                                .expect("a level");
                            elements += cost(c, k);
                            k
                        })
                        .collect();
                    (chosen, elements)
                };
                // λ bisected until the choice fits the budget.
                let best = |budget: f64, judged: &dyn Fn(&Cell, usize) -> f64| {
                    let (mut lo, mut hi) = (0.0f64, 1.0f64);
                    while choose(hi, judged).1 > budget {
                        hi *= 2.0;
                    }
                    for _ in 0..100 {
                        let mid = 0.5 * (lo + hi);
                        if choose(mid, judged).1 > budget {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                    }
                    choose(hi, judged).0
                };
                // The squared error of `half` (or of all probes) under a choice.
                let scored = |chosen: &[usize], half: Option<usize>| -> f64 {
                    cells
                        .values()
                        .zip(chosen)
                        .map(|(c, &k)| {
                            half.map_or(c.error[0][k] + c.error[1][k], |h| c.error[h][k])
                        })
                        .sum()
                };
                let columns: Vec<String> = budgets
                    .iter()
                    .map(|at_count| {
                        let budget = at_count.2 as f64;
                        let squared = if cross {
                            let by_even = best(budget, &|c, k| c.error[0][k]);
                            let by_odd = best(budget, &|c, k| c.error[1][k]);
                            scored(&by_even, Some(1)) + scored(&by_odd, Some(0))
                        } else {
                            scored(&best(budget, &|c, k| c.error[0][k] + c.error[1][k]), None)
                        };
                        let patchwork = (squared / norm).sqrt();
                        // Below the uniform curve's least error, the element ratio is at
                        // least that run's count over the budget.
                        let elements = match elements_for_error(&curve, patchwork) {
                            Some(n) => format!("{:.1}×", n / budget),
                            None => format!("> {:.1}×", least.0 / budget),
                        };
                        format!(
                            "{:.2}% · {:.2}× · {elements}",
                            100.0 * patchwork,
                            relative(at_count) / patchwork
                        )
                    })
                    .collect();
                rows.push(format!(
                    "| {scene} | {name} | {} | {} | {:.1} cm | {} | {} |",
                    level_set
                        .iter()
                        .map(|n| n.to_string())
                        .collect::<Vec<_>>()
                        .join(", "),
                    if limited { "a texel" } else { "any" },
                    100.0 * cell_size,
                    if cross {
                        "the other half"
                    } else {
                        "themselves"
                    },
                    columns.join(" | ")
                ));
            }
        }
    }
    rows
}

/// The references' own noise (`reference-noise`). Each scene's reference again with another
/// solver seed, which reseeds its fine solve and its probes' gathers (kept in target/ like the
/// first): two independent estimates r₁, r₂ of the same irradiance t, each with noise of
/// variance σ², land √2 σ apart. A run x measured against r₁ carries σ² on top of its own
/// error, E[(x − r₁)²] = (x − t)² + σ², while E[(x − r₁)(x − r₂)] = (x − t)²: the second
/// table's third error column is each run's error with the references' noise removed,
/// √(Σ (x − r₁)(x − r₂) / Σ r₁ r₂), and what that does to the ratio at equal count; the last,
/// the run's own form-factor noise (the run again with the second seed).
fn reference_noise_table() {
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

/// The element count at which the uniform curve (decreasing error) reaches `error`.
fn elements_for_error(curve: &[(f64, f64)], error: f64) -> Option<f64> {
    curve
        .windows(2)
        .find_map(|w| {
            let ((n0, e0), (n1, e1)) = (w[0], w[1]);
            if e0 >= error && error >= e1 && e0 > e1 {
                let t = (e0.ln() - error.ln()) / (e0.ln() - e1.ln());
                Some((n0.ln() + t * (n1.ln() - n0.ln())).exp())
            } else {
                None
            }
        })
        .or_else(|| (curve.first()?.1 <= error).then(|| curve[0].0))
}

/// `DomeSettings::small_receiver_cells` where the example turns it on.
const SMALL_RECEIVER_CELLS: f64 = 4.0;

/// The `cornell-small-receivers` runs' solver: receivers expected to cover fewer than four of a
/// shot's dome cells get Lambert's value times a shadow ray (`DomeSettings::small_receiver_cells`),
/// and near receivers smaller than a near-field stratum their value by reciprocity
/// (`SolverSettings::reciprocal_near_field`).
fn small_receivers_exact(settings: &mut BakeSettings) {
    settings.solver.dome.small_receiver_cells = SMALL_RECEIVER_CELLS;
    settings.solver.reciprocal_near_field = true;
}

impl Study<'static> {
    /// The Cornell box against its gathered reference, both modes with the accurate solver and
    /// direct light per texel: uniform 1 to 6 elements per patch edge, adaptive from 1 and from
    /// 2 at each of their counts, no ablation or breakdown. Each study names what it changes.
    const CORNELL_ACCURATE: Study<'static> = Study {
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
    const ROOM_DEFAULT: Study<'static> = Study {
        name: "",
        scene: ROOM,
        hq_runs: false,
        ..Study::CORNELL_ACCURATE
    };
}

fn main() {
    let which = std::env::args().nth(1);
    if which.as_deref().is_none_or(|w| w == "cornell") {
        study(&Study {
            name: "Cornell box, the bake's default solver",
            hq_runs: false,
            shooting_ablation: true,
            rule_ablation: Some(NodalRule::Conserving),
            ..Study::CORNELL_ACCURATE
        });
        study(&Study {
            name: "Cornell box, the accurate solver (4 shooting points, 64 near-field points, every shot at full resolution)",
            shooting_ablation: true,
            error_breakdown: true,
            rule_ablation: Some(NodalRule::Conserving),
            ..Study::CORNELL_ACCURATE
        });
    }
    if which
        .as_deref()
        .is_none_or(|w| w == "cornell" || w == "cornell-elements")
    {
        study(&Study {
            name: "Cornell box, direct light from the elements (the accurate solver)",
            direct_light: DirectLighting::Elements,
            error_breakdown: true,
            rule_ablation: Some(NodalRule::Gradient),
            ..Study::CORNELL_ACCURATE
        });
    }
    if which.as_deref() == Some("cornell-floor") {
        // Where the Cornell box's error stops falling: uniform meshes twice as fine as the
        // other tables', adaptive runs allowed to refine deeper (4 passes, every mark above 1%
        // of the mean), the finest mesh's form-factor noise; then the same runs against the
        // same method's own finest mesh instead of the gathered reference.
        let finer = Study {
            per_edge: &[2, 3, 4, 6, 8, 12],
            adaptive_runs: 6,
            adaptive_starts: &[2],
            refine: Some((4, 0.01)),
            ..Study::CORNELL_ACCURATE
        };
        study(&Study {
            name: "Cornell box, finer meshes and deeper refinement (the accurate solver)",
            noise_table: true,
            ..finer
        });
        study(&Study {
            name: "Cornell box, the same runs against the same method's finest mesh (16 elements per patch edge, dome f = 64)",
            scene: Measured {
                reference: (0.25, 16),
                rays: 0,
                ..CORNELL
            },
            ..finer
        });
    }
    if which.as_deref() == Some("cornell-shooters") {
        // Finer shooters for both modes (patches of 0.125 m instead of 0.25 m; adaptive runs
        // also refined deeper), and shooters that refine with their elements.
        let shooters = Study {
            per_edge: &[1, 2, 3, 4],
            adaptive_runs: 4,
            ..Study::CORNELL_ACCURATE
        };
        let small_patches = Study {
            shooters: Some((0.125, 0)),
            ..shooters
        };
        study(&Study {
            name: "Cornell box, patches of 0.125 m (the accurate solver)",
            ..small_patches
        });
        study(&Study {
            name: "Cornell box, patches of 0.125 m, deeper refinement (4 passes, marks above 1% of the mean; the accurate solver)",
            adaptive_starts: &[2],
            refine: Some((4, 0.01)),
            ..small_patches
        });
        study(&Study {
            name: "Cornell box, single-element patches split with their elements (`--patch-splits 2`, the accurate solver)",
            adaptive_starts: &[1],
            shooters: Some((0.25, 2)),
            ..shooters
        });
    }
    if which.as_deref() == Some("cornell-texels") {
        // Elements allowed down to a quarter of the bake's texel, and refinement allowed to take
        // them there: at the dome as built, at f = 64 (less form-factor noise on small
        // elements), and the contact criterion's weight at the bake's texel and refinement.
        let deep = Study {
            per_edge: &[2, 3, 4, 6, 8, 12, 16],
            adaptive_runs: 7,
            adaptive_starts: &[2],
            refine: Some((5, 0.01)),
            adjust: |s| s.texels_per_unit = 256.0,
            ..Study::CORNELL_ACCURATE
        };
        study(&Study {
            name: "Cornell box, 256 texels per metre, deeper refinement (5 passes, marks above 1% of the mean; the accurate solver)",
            error_breakdown: true,
            ..deep
        });
        study(&Study {
            name: "Cornell box, 256 texels per metre, deeper refinement, dome f = 64 (the accurate solver)",
            per_edge: &[2, 3, 4, 6, 8],
            adaptive_runs: 5,
            adjust: |s| {
                s.texels_per_unit = 256.0;
                s.solver.dome.frequency = 64;
            },
            ..deep
        });
        let contacts = Study {
            per_edge: &[2, 3, 4, 6],
            adaptive_runs: 4,
            adaptive_starts: &[2],
            ..Study::CORNELL_ACCURATE
        };
        study(&Study {
            name: "Cornell box, no contact criterion (weight 0 instead of 0.5; the accurate solver)",
            adjust: |s| s.refinement.contact_weight = 0.0,
            ..contacts
        });
        study(&Study {
            name: "Cornell box, contacts weighed 2 instead of 0.5 (the accurate solver)",
            adjust: |s| s.refinement.contact_weight = 2.0,
            ..contacts
        });
    }
    if which.as_deref() == Some("cornell-small-receivers") {
        // Receivers smaller than what the solver samples them with, given their exact values
        // (`small_receivers_exact`), in both modes: the accurate solver's table, the finer
        // meshes and deeper refinement of `-- cornell-floor`, and the elements below the bake's
        // texel of `-- cornell-texels`.
        study(&Study {
            name: "Cornell box, small receivers exact (the accurate solver)",
            error_breakdown: true,
            adjust: small_receivers_exact,
            ..Study::CORNELL_ACCURATE
        });
        study(&Study {
            name: "Cornell box, small receivers exact, finer meshes and deeper refinement (the accurate solver)",
            per_edge: &[2, 3, 4, 6, 8, 12],
            adaptive_runs: 6,
            adaptive_starts: &[2],
            refine: Some((4, 0.01)),
            adjust: small_receivers_exact,
            ..Study::CORNELL_ACCURATE
        });
        study(&Study {
            name: "Cornell box, small receivers exact, 256 texels per metre, deeper refinement (5 passes; the accurate solver)",
            per_edge: &[2, 3, 4, 6, 8, 12, 16, 24],
            adaptive_runs: 6,
            adaptive_starts: &[2],
            refine: Some((5, 0.01)),
            error_breakdown: true,
            adjust: |s| {
                small_receivers_exact(s);
                s.texels_per_unit = 256.0;
            },
            ..Study::CORNELL_ACCURATE
        });
    }
    if which.as_deref() == Some("cornell-small-receivers-cost") {
        small_receivers_cost_table();
    }
    if which.as_deref() == Some("room-patches") {
        // Coarser shooters and receivers on the room: patches of 0.5 m instead of 0.25 m, so
        // that adaptive runs start below the coarsest uniform mesh of the room's main table.
        study(&Study {
            name: "Furnished room, patches of 0.5 m (the bake's default solver)",
            per_edge: &[1, 2, 3, 4],
            adaptive_runs: 4,
            adaptive_starts: &[1],
            shooters: Some((0.5, 0)),
            ..Study::ROOM_DEFAULT
        });
    }
    if which.as_deref() == Some("room-weak-shots") {
        weak_shots_table();
    }
    if which.as_deref() == Some("headroom") {
        headroom_table();
    }
    if which.as_deref() == Some("reference-noise") {
        reference_noise_table();
    }
    if which.as_deref() == Some("cornell-gather") {
        final_gather_table(false, false);
    }
    if which.as_deref() == Some("cornell-cache") {
        final_gather_table(false, true);
    }
    if which.as_deref() == Some("room-gather") {
        final_gather_table(true, true);
    }
    if which.as_deref() == Some("cornell-patches") {
        study(&Study {
            name: "Cornell box, smaller patches (the accurate solver, uniform elements)",
            per_edge: &[],
            adaptive_runs: 0,
            adaptive_starts: &[],
            patch_sizes: &[(0.25, 3), (0.25, 6), (0.125, 2), (0.125, 3)],
            ..Study::CORNELL_ACCURATE
        });
    }
    // Uniform goes two steps further than adaptive on the room, to see how many elements it
    // needs for adaptive's error. (`room-uniform-5-6`: those two rows alone.)
    let (room_edges, room_adaptive): (&[usize], usize) = match which.as_deref() {
        Some("room-uniform-5-6") => (&[5, 6], 0),
        _ => (&[1, 2, 3, 4, 5, 6], 4),
    };
    if which
        .as_deref()
        .is_none_or(|w| w == "room" || w == "room-uniform-5-6")
    {
        study(&Study {
            name: "Furnished room",
            per_edge: room_edges,
            adaptive_runs: room_adaptive,
            ..Study::ROOM_DEFAULT
        });
    }
    if which
        .as_deref()
        .is_none_or(|w| w == "room" || w == "room-elements")
    {
        study(&Study {
            name: "Furnished room, direct light from the elements",
            per_edge: &[1, 2, 3, 4],
            adaptive_runs: 4,
            adaptive_starts: &[1],
            direct_light: DirectLighting::Elements,
            ..Study::ROOM_DEFAULT
        });
    }
}
