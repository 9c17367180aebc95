//! The hard cases' heavy versions (`bevy_radiosity::scenes::hard_cases`), baked with the
//! defaults through glTF, each against its exact or independently computed answer: what
//! `tests/bake/hard_cases.rs` checks on small scenes, at sizes a test should not wait for.
//!
//! `cargo run --release --no-default-features --features baker,scenes --example hard_cases`
//! (about three minutes on 2 cores) writes docs/hard_cases.md and prints it. Nothing is tuned on
//! these scenes: each row is the default bake, measured.

use std::fmt::Write as _;
use std::ops::ControlFlow;
use std::time::Instant;

use bevy_radiosity::bake::{BakeSettings, Baked, Probe, Quality, bake};
use bevy_radiosity::core::scene::Scene;
use bevy_radiosity::io::gltf_export::{ExportLight, from_scene, glb_bytes};
use bevy_radiosity::io::gltf_import::{ImportedScene, load};
use bevy_radiosity::scenes::hard_cases::*;
use bevy_radiosity::scenes::reference::{PathTracer, surface_of};
use glam::DVec3;
use rayon::prelude::*;

/// Paths per reference probe: a standard error under half a percent.
const PATHS: usize = 1 << 18;

/// One row of the table.
struct Row {
    case: String,
    answer: &'static str,
    error: String,
    texels: usize,
    seconds: f64,
}

struct Study {
    dir: std::path::PathBuf,
    rows: Vec<Row>,
}

impl Study {
    fn import(&self, name: &str, scene: &Scene, lights: &[ExportLight]) -> ImportedScene {
        let path = self.dir.join(format!("{name}.glb"));
        std::fs::write(&path, glb_bytes(&from_scene(scene, lights))).expect("the glb written");
        load(&path).expect("the glb read back")
    }

    /// The bake of `scene` with `settings` at `probes`, and its seconds.
    fn bake(
        &self,
        scene: &ImportedScene,
        settings: &BakeSettings,
        probes: &[Probe],
    ) -> (Baked, f64) {
        let clock = Instant::now();
        let baked = bake(scene, settings, probes, |_| ControlFlow::Continue(())).expect("it bakes");
        (baked, clock.elapsed().as_secs_f64())
    }

    fn row(
        &mut self,
        case: String,
        answer: &'static str,
        error: String,
        baked: &Baked,
        seconds: f64,
    ) {
        eprintln!(
            "{case}: {error} ({seconds:.2} s: {:?})",
            baked.report.seconds
        );
        self.rows.push(Row {
            case,
            answer,
            error,
            texels: baked.report.covered_texels,
            seconds,
        });
    }
}

/// Per covered texel of the instances whose node name passes `keep`: its world point and value
/// (channels summed).
fn texels(scene: &ImportedScene, baked: &Baked, keep: impl Fn(&str) -> bool) -> Vec<(DVec3, f64)> {
    baked
        .lightmaps
        .iter()
        .filter(|lm| keep(&scene.instances[lm.instance].node_name))
        .flat_map(|lm| {
            lm.texel_points(&scene.instances[lm.instance])
                .into_iter()
                .map(|(t, p)| (p, lm.lightmap.texels[t].element_sum()))
        })
        .collect()
}

/// The mean of the values within `radius` of `centre`.
fn mean_near(values: &[(DVec3, f64)], centre: DVec3, radius: f64) -> f64 {
    let near: Vec<f64> = values
        .iter()
        .filter(|(p, _)| p.distance(centre) <= radius)
        .map(|v| v.1)
        .collect();
    near.iter().sum::<f64>() / near.len().max(1) as f64
}

/// Path-traced irradiance (channels summed) at each probe of `scene`.
fn reference(scene: &Scene, probes: &[Probe]) -> Vec<f64> {
    let tracer = PathTracer::new(scene);
    probes
        .par_iter()
        .enumerate()
        .map(|(k, probe)| {
            let surface = surface_of(scene, probe.p, probe.n).expect("on a surface");
            tracer
                .irradiance(probe.p, probe.n, surface, PATHS, k as u64)
                .0
                .element_sum()
        })
        .collect()
}

/// The largest relative error of the probes against `truth`.
fn largest_error(baked: &Baked, truth: &[f64]) -> f64 {
    baked
        .probes
        .iter()
        .zip(truth)
        .map(|(p, t)| p.irradiance.map_or(0.0, |e| e.element_sum()) / t - 1.0)
        .fold(0.0f64, |m, e| if e.abs() > m.abs() { e } else { m })
}

fn main() {
    let dir = std::env::temp_dir().join(format!("radiosity-hard-cases-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temporary folder");
    let mut study = Study {
        dir,
        rows: Vec::new(),
    };
    let defaults = BakeSettings::default();

    // Closed rooms beside a lit one, under one floor and one ceiling quad.
    for rooms in [2, 8] {
        let scene = study.import(&format!("rooms-{rooms}"), &rooms_in_a_row(rooms), &[]);
        for (label, cut) in [("default", true), ("uncut", false)] {
            let mut settings = defaults;
            settings.subdivision.cut_at_contacts = cut;
            let (baked, seconds) = study.bake(&scene, &settings, &[]);
            let values = texels(&scene, &baked, |_| true);
            let lit = values
                .iter()
                .filter(|(p, _)| room_of(*p) == Some(0))
                .map(|v| v.1)
                .fold(0.0, f64::max);
            let dark = values
                .iter()
                .filter(|(p, _)| room_of(*p).is_some_and(|k| k > 0))
                .map(|v| v.1)
                .fold(0.0, f64::max);
            study.row(
                format!("{rooms} rooms in a row, {label}"),
                "closed rooms: 0",
                format!(
                    "brightest closed-room texel {:.2e} of the lit room's",
                    dark / lit
                ),
                &baked,
                seconds,
            );
        }
    }

    // A cube on a floor: its contact umbra against the path tracer.
    for side in [0.1, 0.3, 0.6] {
        let scene_polygons = room_with_a_cube(side);
        let front = 0.5 + 0.5 * side;
        let probes: Vec<Probe> = [0.015, 0.05, 0.2]
            .iter()
            .map(|d| Probe {
                p: DVec3::new(0.5, 0.0, front + d),
                n: DVec3::Y,
            })
            .chain([Probe {
                p: DVec3::new(0.5, 0.015, front),
                n: DVec3::Z,
            }])
            .collect();
        let truth = reference(&scene_polygons, &probes);
        let scene = study.import(&format!("cube-{side}"), &scene_polygons, &[]);
        for quality in [Quality::Default, Quality::High] {
            let (baked, seconds) = study.bake(&scene, &quality.settings(), &probes);
            study.row(
                format!("{side} m cube on a floor, {}", quality.name()),
                "path tracer",
                format!(
                    "largest probe error {:+.1}% (1.5, 5, 20 cm before it; 1.5 cm up its face)",
                    100.0 * largest_error(&baked, &truth)
                ),
                &baked,
                seconds,
            );
        }
    }

    // Faces on faces, and slivers: each reads the single floor's light.
    let single = study.import("single-floor", &lit_room(vec![]), &[]);
    let (single_baked, _) = study.bake(&single, &defaults, &[]);
    let single_values = texels(&single, &single_baked, |n| n == "floor");
    let points = [
        DVec3::new(0.5, 0.0, 0.5),
        DVec3::new(0.3, 0.0, 0.7),
        DVec3::new(0.1, 0.0, 0.1),
        DVec3::new(0.9, 0.0, 0.4),
    ];
    let compare = |values: &[(DVec3, f64)], inside: &dyn Fn(DVec3) -> bool| -> f64 {
        points
            .iter()
            .filter(|p| inside(**p))
            .map(|&p| mean_near(values, p, 0.05) / mean_near(&single_values, p, 0.05) - 1.0)
            .fold(0.0f64, |m, e| if e.abs() > m.abs() { e } else { m })
    };
    let scene = study.import("decal", &lit_room(decal_and_duplicate()), &[]);
    let (baked, seconds) = study.bake(&scene, &defaults, &[]);
    let decal = |p: DVec3| (0.2..=0.8).contains(&p.x) && (0.2..=0.8).contains(&p.z);
    let worst = ["floor", "decal", "floor again"]
        .iter()
        .map(|name| {
            let values = texels(&scene, &baked, |n| n == *name);
            let inside: &dyn Fn(DVec3) -> bool = if *name == "decal" { &decal } else { &|_| true };
            compare(&values, inside)
        })
        .fold(0.0f64, |m, e| if e.abs() > m.abs() { e } else { m });
    study.row(
        "a decal and a duplicate floor on the floor".into(),
        "the single floor's bake",
        format!(
            "largest difference of a face's light {:+.2}%",
            100.0 * worst
        ),
        &baked,
        seconds,
    );
    let scene = study.import("tiles", &overlapping_tiles(), &[]);
    let (baked, seconds) = study.bake(&scene, &defaults, &[]);
    let worst = [("floor a", 0.0..=0.6), ("floor b", 0.4..=1.0)]
        .into_iter()
        .map(|(name, span)| {
            let values = texels(&scene, &baked, |n| n == name);
            compare(&values, &|p: DVec3| span.contains(&p.x))
        })
        .fold(0.0f64, |m, e| if e.abs() > m.abs() { e } else { m });
    study.row(
        "two floor tiles that overlap by 0.2 m".into(),
        "the single floor's bake",
        format!(
            "largest difference of a tile's light {:+.2}%",
            100.0 * worst
        ),
        &baked,
        seconds,
    );
    let scene = study.import("slivers", &slivered_floor(1000), &[]);
    let (baked, seconds) = study.bake(&scene, &defaults, &[]);
    let values = texels(&scene, &baked, |n| n.starts_with("floor strip"));
    study.row(
        "a floor of 1,000 slivers (1000:1)".into(),
        "the single floor's bake",
        format!(
            "largest difference of the floor's light {:+.2}%",
            100.0 * compare(&values, &|_| true)
        ),
        &baked,
        seconds,
    );

    // One-sided geometry seen from behind.
    let shelf = one_sided_shelf();
    let probes = vec![
        Probe {
            p: DVec3::new(0.5, 0.0, 0.5),
            n: DVec3::Y,
        },
        Probe {
            p: DVec3::new(0.35, 0.0, 0.5),
            n: DVec3::Y,
        },
        Probe {
            p: DVec3::new(0.5, 0.5, 0.5),
            n: DVec3::NEG_Y,
        },
        Probe {
            p: DVec3::new(0.5, 0.0, 0.9),
            n: DVec3::Y,
        },
    ];
    let truth = reference(&shelf, &probes);
    let scene = study.import("shelf", &shelf, &[]);
    let (baked, seconds) = study.bake(&scene, &defaults, &probes);
    study.row(
        "a one-sided shelf seen from behind".into(),
        "path tracer",
        format!(
            "largest probe error {:+.1}% (under it, beside it, its front, the floor away)",
            100.0 * largest_error(&baked, &truth)
        ),
        &baked,
        seconds,
    );

    // A closed box: what escapes is what the solver loses.
    let scene = study.import("closed", &lit_room(vec![]), &[]);
    let (baked, seconds) = study.bake(&scene, &defaults, &[]);
    let energy = &baked.report.energy;
    study.row(
        "a closed box with a light inside".into(),
        "energy balance",
        format!(
            "escaped {:.2e} of the emitted power (with what the elements' quadrature of the \
             exact direct light misses, booked as escaped), books off by {:.1e}",
            energy.escaped.element_sum() / energy.emitted.element_sum(),
            baked.report.energy_relative_error
        ),
        &baked,
        seconds,
    );

    // Millimetre triangles on a large ground in a sun.
    for half in [5.0, 20.0] {
        let (polygons, sun, answers) = huge_and_tiny(half);
        let scene = study.import(&format!("huge-{half}"), &polygons, &[sun.light()]);
        let (baked, seconds) = study.bake(&scene, &defaults, &[]);
        let worst = answers
            .iter()
            .map(|(name, truth)| {
                texels(&scene, &baked, |n| n == *name)
                    .iter()
                    // Grey: a channel is a third of the sum.
                    .map(|(_, v)| v / 3.0 * std::f64::consts::PI / truth - 1.0)
                    .chain(
                        // The tiny triangles' texels (their centres may all miss them).
                        baked
                            .lightmaps
                            .iter()
                            .filter(|lm| scene.instances[lm.instance].node_name == *name)
                            .flat_map(|lm| &lm.lightmap.texels)
                            .filter(|t| t.x > 0.0)
                            .map(|t| t.x * std::f64::consts::PI / truth - 1.0),
                    )
                    .fold(0.0f64, |m, e| if e.abs() > m.abs() { e } else { m })
            })
            .collect::<Vec<_>>();
        study.row(
            format!("1 mm triangles on a {} m ground in a sun", 2.0 * half),
            "closed forms",
            format!(
                "largest texel error: ground {:+.1e}, lying {:+.1e}, standing {:+.2}%",
                worst[0],
                worst[1],
                100.0 * worst[2]
            ),
            &baked,
            seconds,
        );
    }
    let _ = std::fs::remove_dir_all(&study.dir);

    let mut doc = String::new();
    let _ = writeln!(
        doc,
        "# Hard cases\n\n\
         Written by `cargo run --release --no-default-features --features baker,scenes --example \
         hard_cases` (studies/hard_cases.rs) on this project's 2-core machine: the heavy versions \
         of the hard cases `cargo test` checks (tests/bake/hard_cases.rs), each baked with the \
         defaults through glTF and held to its exact or independently computed answer. The \
         scenes are `bevy_radiosity::scenes::hard_cases`. Texels: covered texels of the bake.\n"
    );
    let _ = writeln!(doc, "| case | answer | error | texels | bake s (total) |");
    let _ = writeln!(doc, "|---|---|---|---|---|");
    for row in &study.rows {
        let _ = writeln!(
            doc,
            "| {} | {} | {} | {} | {:.2} |",
            row.case, row.answer, row.error, row.texels, row.seconds
        );
    }
    print!("{doc}");
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/hard_cases.md");
    let temporary = path.with_extension("md.partial");
    std::fs::write(&temporary, &doc).expect("docs/hard_cases.md written");
    std::fs::rename(&temporary, &path).expect("docs/hard_cases.md in place");
}
