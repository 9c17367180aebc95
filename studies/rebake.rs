//! Energy-delta re-bakes measured: a default bake of a scene, an edit of its lights, then the
//! edited scene baked twice — resumed from the first bake's kept state, and fresh — and once
//! more fresh with another seed (how far apart two fresh bakes are: the yardstick for how close
//! a re-bake can be). Per edit: whole-bake and solve seconds, shots, and the re-bake's mean and
//! worst texel difference from the fresh bake.
//!
//! `cargo run --release --no-default-features --features baker,scenes --example rebake` (about
//! ten minutes on 2 cores) writes docs/rebake.md and prints it.

use std::fmt::Write as _;
use std::ops::ControlFlow;
use std::time::Instant;

use bevy_radiosity::bake::{BakeSettings, BakeState, Baked, ReadOuts, bake_from};
use bevy_radiosity::core::scene::Scene;
use bevy_radiosity::io::gltf_export::{ExportLight, from_scene, glb_bytes};
use bevy_radiosity::io::gltf_import::{ImportedScene, load};
use glam::DVec3;

fn import(
    dir: &std::path::Path,
    name: &str,
    scene: &Scene,
    lights: &[ExportLight],
) -> ImportedScene {
    let path = dir.join(format!("{name}.glb"));
    std::fs::write(&path, glb_bytes(&from_scene(scene, lights))).expect("write the glb");
    load(&path).expect("read the glb back")
}

fn timed(
    scene: &ImportedScene,
    settings: &BakeSettings,
    previous: Option<&BakeState>,
) -> (Baked, f64) {
    let clock = Instant::now();
    let baked = bake_from(scene, settings, ReadOuts::default(), previous, |_| {
        ControlFlow::Continue(())
    })
    .expect("the bake");
    (baked, clock.elapsed().as_secs_f64())
}

fn light(name: &str, intensity: f32, colour: [f32; 3], position: DVec3) -> ExportLight {
    ExportLight {
        name: name.into(),
        kind: "point",
        colour,
        intensity,
        range: Some(20.0),
        cone: None,
        position,
        direction: DVec3::NEG_Y,
    }
}

fn main() {
    let dir = std::env::temp_dir().join(format!("radiosity-rebake-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temporary folder");
    let settings = BakeSettings::default();
    let mut other_seed = settings;
    other_seed.solver.seed ^= 0x5eed;
    let cornell = bevy_radiosity::scenes::cornell::cornell_box();
    let room = bevy_radiosity::scenes::room::furnished_room(
        60,
        Some(bevy_radiosity::scenes::room::ROUND_DETAIL),
    );
    let bulb = DVec3::new(0.15, 0.4, 0.15);
    // The furnished room's reading lamp, as assets/furnished_room.glb has it.
    let lamp = DVec3::new(4.2, 1.4, 2.9);
    let warm = [1.0, 0.85, 0.6];
    let cases: Vec<(&str, &Scene, ExportLight, ExportLight)> = vec![
        (
            "Cornell box + a bulb: the bulb ×2",
            &cornell,
            light("bulb", 0.5, warm, bulb),
            light("bulb", 1.0, warm, bulb),
        ),
        (
            "Cornell box + a bulb: the bulb recoloured",
            &cornell,
            light("bulb", 0.5, warm, bulb),
            light("bulb", 0.5, [0.3, 0.6, 1.0], bulb),
        ),
        (
            "Cornell box + a bulb: the bulb moved 0.3 m",
            &cornell,
            light("bulb", 0.5, warm, bulb),
            light("bulb", 0.5, warm, DVec3::new(0.42, 0.25, 0.12)),
        ),
        (
            "furnished room: the reading lamp ×2",
            &room,
            light("reading_lamp", 15.0, warm, lamp),
            light("reading_lamp", 30.0, warm, lamp),
        ),
        (
            "furnished room: the reading lamp moved 1 m",
            &room,
            light("reading_lamp", 15.0, warm, lamp),
            light(
                "reading_lamp",
                15.0,
                warm,
                lamp + DVec3::new(-1.0, 0.0, 0.0),
            ),
        ),
    ];
    let mut table = String::new();
    let _ = writeln!(
        table,
        "| edit | fresh bake s (solve s, shots) | re-bake s (solve s, shots) | re-bake ÷ fresh | \
         re-bake vs fresh: mean, worst texel | another seed vs fresh: mean, worst |"
    );
    let _ = writeln!(table, "|---|---|---|---|---|---|");
    for (k, (name, scene, before, after)) in cases.iter().enumerate() {
        eprintln!("{name} …");
        let first = timed(
            &import(
                &dir,
                &format!("{k}-before"),
                scene,
                std::slice::from_ref(before),
            ),
            &settings,
            None,
        )
        .0;
        let state = first.state.clone().expect("a uniform mesh keeps its state");
        let edited = import(
            &dir,
            &format!("{k}-after"),
            scene,
            std::slice::from_ref(after),
        );
        let (resumed, resumed_seconds) = timed(&edited, &settings, Some(&state));
        assert!(resumed.report.resumed_from_state);
        let (fresh, fresh_seconds) = timed(&edited, &settings, None);
        let (reseeded, _) = timed(&edited, &other_seed, None);
        let (mean, worst) = fresh.texel_difference(&resumed);
        let (seed_mean, seed_worst) = fresh.texel_difference(&reseeded);
        let _ = writeln!(
            table,
            "| {name} | {:.2} ({:.2}, {}) | {:.2} ({:.2}, {}) | {:.2} | {:.2}%, {:.1}% | {:.2}%, {:.1}% |",
            fresh_seconds,
            fresh.report.seconds.solve,
            fresh.report.shots,
            resumed_seconds,
            resumed.report.seconds.solve,
            resumed.report.shots,
            resumed_seconds / fresh_seconds,
            100.0 * mean,
            100.0 * worst,
            100.0 * seed_mean,
            100.0 * seed_worst,
        );
    }
    let doc = format!(
        "# Energy-delta re-bakes, measured\n\n\
         *Generated by `cargo run --release --no-default-features --features baker,scenes \
         --example rebake` ({} threads); do not edit by hand.*\n\n\
         Each edit: a default bake of the scene before it, then the edited scene baked resumed \
         from that bake's kept state (`bake::bake_from`, `radiosity rebake`), fresh, and fresh \
         with another seed. Texel differences are relative to the larger of the two texels and \
         the mean covered texel; \"another seed\" is how far two fresh bakes are apart, the \
         noise a re-bake cannot be expected to beat. Shots of the re-bake are those it added.\n\n{table}",
        rayon::current_num_threads()
    );
    std::fs::write("docs/rebake.md", &doc).expect("write docs/rebake.md");
    print!("{doc}");
}
