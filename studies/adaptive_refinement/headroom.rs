//! The equidistribution bound (`headroom`): what any element mesh could gain on each scene,
//! and the patchwork oracle of what refinement's own steps could.

use crate::measure::{
    CORNELL, Measured, ROOM, contact_distances, elements_for_error, irradiance, relative_rms,
    relative_rms_where, run, run_settings, triangles,
};
use bevy_radiosity::bake::{BakeSettings, DirectLighting, Probe};
use glam::DVec3;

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

pub(crate) fn headroom_table() {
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
    area >= (1.0 / BakeSettings::default().texel_density() as f64).powi(2) * (1.0 - 1e-9)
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
