//! Per-light layers measured: per scene, a default bake and a bake with `--layers per-light`
//! (whole-bake seconds, shipped bytes), the layers summed at weight 1 against the bake without
//! layers; then an edit of the lights' brightness re-baked by reweighing the layers
//! (`bake::reweigh`, what `radiosity rebake` does for such an edit) against a fresh bake of the
//! edited scene (time, and texels; as the yardstick, that fresh bake against one with another
//! seed); and what showing new weights costs at runtime: the runtime's weighted sum of the
//! shipped RGB9E5 layers over every lightmap.
//!
//! `cargo run --release --no-default-features --features baker,scenes --example light_layers`
//! (about three minutes on 2 cores) writes docs/light_layers.md and prints it.

use std::fmt::Write as _;
use std::time::Instant;

use bevy_radiosity::bake::{BakeSettings, Baked, LightLayers, layers, reweigh};
use bevy_radiosity::core::scene::Scene;
use bevy_radiosity::io::gltf_export::ExportLight;
use bevy_radiosity::io::ktx2::ktx2_bytes;
use bevy_radiosity::io::rgb9e5::{encode_rgb9e5, weighted_sum};
use glam::DVec3;

#[path = "common/lit_scenes.rs"]
mod lit_scenes;
use lit_scenes::{import, light, timed};

/// Seconds the runtime takes to show `weights`: the weighted sum of the shipped (RGB9E5)
/// layers into every lightmap, the best of five.
fn recombine_seconds(baked: &Baked, weights: &[f64]) -> f64 {
    let layers: Vec<Vec<Vec<u32>>> = baked
        .layers
        .iter()
        .map(|layer| {
            layer
                .lightmaps
                .iter()
                .map(|l| l.texels.iter().map(|t| encode_rgb9e5(*t)).collect())
                .collect()
        })
        .collect();
    let weights: Vec<[f32; 3]> = weights.iter().map(|w| [*w as f32; 3]).collect();
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let clock = Instant::now();
        for k in 0..baked.lightmaps.len() {
            let parts: Vec<&[u32]> = layers.iter().map(|l| l[k].as_slice()).collect();
            let mut out = vec![0u8; parts[0].len() * 4];
            weighted_sum(&parts, &weights, &mut out);
            std::hint::black_box(&out);
        }
        best = best.min(clock.elapsed().as_secs_f64());
    }
    best
}

fn mib(bytes: usize) -> f64 {
    bytes as f64 / (1024.0 * 1024.0)
}

fn main() {
    let dir = std::env::temp_dir().join(format!("radiosity-layers-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temporary folder");
    let single = BakeSettings::default();
    let layered = BakeSettings {
        layers: LightLayers::PerLight,
        ..single
    };
    let mut other_seed = single;
    other_seed.solver.seed ^= 0x5eed;
    let warm = [1.0, 0.85, 0.6];
    let cornell = bevy_radiosity::scenes::cornell::cornell_box();
    let room = bevy_radiosity::scenes::room::furnished_room(
        60,
        Some(bevy_radiosity::scenes::room::ROUND_DETAIL),
    );
    // Per case: the scene, its light, the weights (one per layer: emissive nodes in scene
    // order, then the lights), and the scene and light those weights stand for.
    let bulb = DVec3::new(0.15, 0.4, 0.15);
    let lamp = DVec3::new(4.2, 1.4, 2.9);
    let mut dim_panel = cornell.clone();
    for s in &mut dim_panel.surfaces {
        s.emission *= 0.5;
    }
    struct Case<'a> {
        name: &'a str,
        scene: &'a Scene,
        light: ExportLight,
        weights: Vec<f64>,
        scaled_scene: &'a Scene,
        scaled_light: ExportLight,
    }
    let cases = [
        Case {
            name: "Cornell box + a bulb: panel ×0.5, bulb ×2",
            scene: &cornell,
            light: light("bulb", 0.5, warm, bulb),
            weights: vec![0.5, 2.0],
            scaled_scene: &dim_panel,
            scaled_light: light("bulb", 1.0, warm, bulb),
        },
        Case {
            name: "furnished room: the reading lamp ×2",
            scene: &room,
            light: light("reading_lamp", 15.0, warm, lamp),
            weights: vec![],
            scaled_scene: &room,
            scaled_light: light("reading_lamp", 30.0, warm, lamp),
        },
    ];
    let mut table = String::new();
    let _ = writeln!(
        table,
        "| scene, edit | layers (weight) | bake s | layered bake s (÷ bake) | Σ layers vs bake: \
         worst texel | re-bake by reweighing s (÷ fresh bake s) | reweighed vs fresh: mean, \
         worst | another seed vs fresh: mean, worst | showing new weights (runtime, all \
         lightmaps) | lightmaps, layers MiB (KTX2) |"
    );
    let _ = writeln!(table, "|---|---|---|---|---|---|---|---|---|---|");
    for (k, case) in cases.iter().enumerate() {
        eprintln!("{} …", case.name);
        let scene = import(
            &dir,
            &format!("{k}"),
            case.scene,
            std::slice::from_ref(&case.light),
        );
        let (plain, plain_seconds) = timed(&scene, &single, None);
        let (layers, layered_seconds) = timed(&scene, &layered, None);
        // The lamp is the last layer; every emissive node keeps weight 1.
        let weights = if case.weights.is_empty() {
            let mut w = vec![1.0; layers.layers.len()];
            *w.last_mut().expect("a layer") = 2.0;
            w
        } else {
            case.weights.clone()
        };
        let names: Vec<String> = layers
            .layers
            .iter()
            .zip(&weights)
            .map(|(l, w)| format!("{} ({w})", l.name))
            .collect();
        let (_, summed_worst) =
            plain.texel_difference(&layers.at_layer_weights(&vec![DVec3::ONE; weights.len()]));
        let scaled = import(
            &dir,
            &format!("{k}-scaled"),
            case.scaled_scene,
            std::slice::from_ref(&case.scaled_light),
        );
        let (fresh, fresh_seconds) = timed(&scaled, &single, None);
        let (reseeded, _) = timed(&scaled, &other_seed, None);
        let clock = Instant::now();
        let record = layers
            .layer_record
            .as_ref()
            .expect("a layered bake's record");
        let scales = layers::scales(record, &scaled).expect("an edit of brightness only");
        let kept: Vec<_> = layers.layers.iter().map(|l| l.lightmaps.clone()).collect();
        let reweighed = reweigh(&scaled, record, &scales, &kept).expect("the reweighed bake");
        let reweigh_seconds = clock.elapsed().as_secs_f64();
        for (scale, weight) in scales.iter().zip(&weights) {
            assert!((*scale - DVec3::splat(*weight)).abs().max_element() < 1e-9);
        }
        let (mean, worst) = fresh.texel_difference(&reweighed);
        let (seed_mean, seed_worst) = fresh.texel_difference(&reseeded);
        let recombine = recombine_seconds(&layers, &weights);
        let bytes = |maps: &mut dyn Iterator<Item = &bevy_radiosity::bake::lightmap::Lightmap>| {
            maps.map(|l| ktx2_bytes(l).expect("encode").len())
                .sum::<usize>()
        };
        let lightmap_bytes = bytes(&mut layers.lightmaps.iter().map(|l| &l.lightmap));
        let layer_bytes = bytes(&mut layers.layers.iter().flat_map(|l| &l.lightmaps));
        let _ = writeln!(
            table,
            "| {} | {} | {:.2} | {:.2} ({:.2}) | {:.1e} | {:.2} ({:.3} of {:.2}) | {:.2}%, {:.1}% \
             | {:.2}%, {:.1}% | {:.1} ms | {:.2}, {:.2} |",
            case.name,
            names.join(", "),
            plain_seconds,
            layered_seconds,
            layered_seconds / plain_seconds,
            summed_worst,
            reweigh_seconds,
            reweigh_seconds / fresh_seconds,
            fresh_seconds,
            100.0 * mean,
            100.0 * worst,
            100.0 * seed_mean,
            100.0 * seed_worst,
            1e3 * recombine,
            mib(lightmap_bytes),
            mib(layer_bytes),
        );
    }
    let doc = format!(
        "# Per-light layers, measured\n\n\
         *Generated by `cargo run --release --no-default-features --features baker,scenes \
         --example light_layers` ({} threads); do not edit by hand.*\n\n\
         Per scene: a default bake, and one with `--layers per-light` (one layer per emissive \
         node, then per punctual light; `bake::layers`). \"Σ layers vs bake\" is the layers at \
         weight 1 against the bake without layers (they share its shots, so rounding is all \
         that parts them). The edit scales the lights by the weights shown; its re-bake \
         reweighs the layers (`bake::reweigh`: the unwrap again for the UVs, no solve), timed \
         against a fresh default bake of the edited scene; \"another seed\" is that fresh \
         bake against one with another seed: the form-factor noise two bakes differ by, which \
         reweighed layers cannot be expected to beat. Texel differences are relative to the \
         larger of the two texels and the mean covered texel. \"Showing new weights\" is what \
         the runtime plugin does when a weight changes (`bevy::light_layers`): the weighted \
         sum of the shipped RGB9E5 layers into every lightmap, on one thread, best of five.\n\n{table}",
        rayon::current_num_threads()
    );
    std::fs::write("docs/light_layers.md", &doc).expect("write docs/light_layers.md");
    print!("{doc}");
}
