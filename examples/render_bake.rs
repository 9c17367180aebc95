//! Renders a bake's outputs — `lightmapped.glb`, `manifest.json` and the lightmaps (KTX2, or
//! EXR) — from a pinhole camera on the CPU, shading each visible point as a game would: base colour ×
//! lightmap (bilinear at TEXCOORD_1) + emission, Reinhard-tonemapped, sRGB. It reads only the
//! files a game ships, so the picture checks them, not the baker's memory.
//!
//! `cargo run --release --no-default-features --features baker,scenes --example render_bake -- OUT_DIR IMAGE.png
//!  [eye_x eye_y eye_z target_x target_y target_z vertical_fov_degrees]`
//! (default: Cornell's published camera, in metres).

use bevy_radiosity::core::formfactor::{Receiver, ReceiverSet};
use bevy_radiosity::io::output::{Manifest, read_entry_lightmaps};
use glam::{DVec2, DVec3};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = std::path::PathBuf::from(&args[0]);
    let view: Vec<f64> = args[2..]
        .iter()
        .map(|a| a.parse().expect("a number"))
        .collect();
    let (eye, target, fov) = if view.len() == 7 {
        (
            DVec3::new(view[0], view[1], view[2]),
            DVec3::new(view[3], view[4], view[5]),
            view[6],
        )
    } else {
        (
            DVec3::new(0.278, 0.273, -0.800),
            DVec3::new(0.278, 0.273, 0.0),
            39.3,
        )
    };
    let manifest: Manifest =
        serde_json::from_slice(&std::fs::read(dir.join("manifest.json")).unwrap()).unwrap();
    let scene = bevy_radiosity::io::gltf_import::load(&dir.join(&manifest.scene)).unwrap();
    let files: Vec<String> = manifest.lightmaps.iter().map(|e| e.file.clone()).collect();
    let lightmaps = read_entry_lightmaps(&dir, &manifest.lightmaps, &files).unwrap();
    // Every triangle, with what shading needs.
    let mut receivers = Vec::new();
    let mut shading = Vec::new();
    for (i, instance) in scene.instances.iter().enumerate() {
        let map = manifest
            .lightmaps
            .iter()
            .position(|e| e.node_index == instance.node_index)
            .expect("a lightmap per instance");
        for primitive in &instance.primitives {
            let material = scene.material(primitive.material);
            let uv1 = primitive.uv1.as_ref().expect("TEXCOORD_1");
            for t in primitive.indices.chunks_exact(3) {
                let mut world: Vec<DVec3> = t
                    .iter()
                    .map(|&k| instance.world_position(primitive.positions[k as usize]))
                    .collect();
                let mut uv: Vec<DVec2> = t
                    .iter()
                    .map(|&k| DVec2::from(uv1[k as usize].map(f64::from)))
                    .collect();
                if instance.mirrors() {
                    world.swap(1, 2);
                    uv.swap(1, 2);
                }
                if (world[1] - world[0]).cross(world[2] - world[0]).length() == 0.0 {
                    continue;
                }
                receivers.push(Receiver::new(&world, receivers.len() as u32, i as u32));
                shading.push((world, uv, map, material.clone()));
            }
        }
    }
    let set = ReceiverSet::new(receivers);
    let (width, height) = (512usize, 512usize);
    let forward = (target - eye).normalize();
    let right = forward.cross(DVec3::Y).normalize();
    let up = right.cross(forward);
    let half = (fov.to_radians() / 2.0).tan();
    let mut radiance = vec![DVec3::ZERO; width * height];
    for y in 0..height {
        for x in 0..width {
            let sx = ((x as f64 + 0.5) / width as f64 * 2.0 - 1.0) * half;
            let sy = (1.0 - (y as f64 + 0.5) / height as f64 * 2.0) * half;
            let direction = (forward + right * sx + up * sy).normalize();
            let Some((index, t)) = set.nearest_hit(eye, direction, None) else {
                continue;
            };
            let (world, uv, map, material) = &shading[index];
            let p = eye + direction * t;
            let b = bevy_radiosity::io::gltf_import::barycentric(p, world[0], world[1], world[2]);
            let at = uv[0] * b.x + uv[1] * b.y + uv[2] * b.z;
            let albedo = material.base_colour * (1.0 - material.metallic as f64);
            radiance[y * width + x] = albedo * lightmaps[*map].sample(at) + material.emission;
        }
    }
    let image = bevy_radiosity::bake::lightmap::Lightmap {
        width: width as u32,
        height: height as u32,
        covered: vec![true; radiance.len()],
        texels: radiance,
    };
    let exposure = bevy_radiosity::io::output::preview_exposure([&image]);
    let png = bevy_radiosity::io::output::preview_png_bytes(&image, exposure).unwrap();
    std::fs::write(&args[1], png).unwrap();
    println!("wrote {}", args[1]);
}
