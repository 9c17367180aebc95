//! Seeded mutations of a real scene and of the sizes the bake is given: whatever comes in, the
//! import and the bake end in an error or in finite lightmaps — never a panic, a crash or a NaN.

use bevy_radiosity::bake::{BakeSettings, bake};
use bevy_radiosity::io::gltf_import::load;
use glam::{DMat4, DVec3};
use rand::{Rng, SeedableRng};
use std::ops::ControlFlow;
use std::panic::AssertUnwindSafe;

use crate::helpers::*;

#[test]
fn mutated_scenes_and_sizes_end_in_an_error_or_finite_lightmaps() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/cornell_box.glb");
    let original = std::fs::read(&path).unwrap();
    let dir = temp_dir("robustness");
    let mut rng = rand_pcg::Pcg64::seed_from_u64(0x5ca1e);
    // The glb's binary chunk (positions, normals, indices) starts after the 12-byte header,
    // the JSON chunk's 8-byte header and its JSON.
    let json_length = u32::from_le_bytes(original[12..16].try_into().unwrap()) as usize;
    let binary = 20 + json_length + 8..original.len();
    let (mut refused, mut baked) = (0, 0);
    for case in 0..48 {
        // A few bits flipped anywhere in the glb every third case, in its binary buffer
        // otherwise (garbage positions and indices the import may accept), none every fourth.
        let mut bytes = original.clone();
        let flips = if case % 4 == 0 {
            0
        } else {
            rng.random_range(1..=6)
        };
        let range = if case % 3 == 0 {
            0..bytes.len()
        } else {
            binary.clone()
        };
        for _ in 0..flips {
            let at = rng.random_range(range.clone());
            bytes[at] ^= 1 << rng.random_range(0..8);
        }
        let file = dir.join(format!("case{case}.glb"));
        std::fs::write(&file, &bytes).unwrap();
        let Ok(mut scene) = load(&file) else {
            refused += 1;
            continue;
        };
        // Any unit from micrometres to kilometres, any density and atlas size.
        let scale = 10f64.powf(rng.random_range(-6.0..3.0));
        for instance in &mut scene.instances {
            instance.world_from_local =
                DMat4::from_scale(DVec3::splat(scale)) * instance.world_from_local;
        }
        let mut settings = BakeSettings {
            texels_per_unit: Some(10f32.powf(rng.random_range(-2.0..4.0))),
            max_atlas_size: [1, 16, 64, 256][rng.random_range(0..4)],
            // Small enough that no case takes long: the large ones are refused by their estimate.
            memory_limit: Some(64 << 20),
            ..BakeSettings::default()
        };
        settings.solver.max_shots = 40;
        let what = format!(
            "case {case}: {flips} flips, scale {scale:.3e}, {} texels per unit, atlas {}",
            settings.texel_density(),
            settings.max_atlas_size
        );
        let clock = std::time::Instant::now();
        let result = std::panic::catch_unwind(AssertUnwindSafe(|| {
            bake(&scene, &settings, &[], |_| ControlFlow::Continue(()))
        }));
        eprintln!("{what}: {:.2} s", clock.elapsed().as_secs_f64());
        let Ok(result) = result else {
            panic!("{what}: the bake panicked");
        };
        let Ok(result) = result else {
            refused += 1;
            continue;
        };
        baked += 1;
        for lightmap in &result.lightmaps {
            let m = &lightmap.lightmap;
            assert!(
                m.width <= settings.max_atlas_size && m.height <= settings.max_atlas_size,
                "{what}"
            );
            assert!(
                m.texels
                    .iter()
                    .all(|t| t.is_finite() && t.min_element() >= 0.0),
                "{what}: a texel is not a finite irradiance"
            );
        }
        assert!(result.report.energy_relative_error.is_finite(), "{what}");
    }
    // The seed makes both outcomes happen: errors are tested as much as bakes.
    assert!(refused > 0 && baked > 0, "{refused} refused, {baked} baked");
}
