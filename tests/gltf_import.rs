//! glTF input read as Bevy 0.19's loader reads it: light units and colours, emissive strength,
//! base colour textures (sRGB-decoded), node transforms (mirroring included), bad files.

use bevy_radiosity::core::image::Wrap;
use bevy_radiosity::core::lights::LightKind;
use bevy_radiosity::io::gltf_export::{
    ExportImage, ExportLight, ExportMaterial, ExportMesh, ExportPrimitive, ExportScene, glb_bytes,
};
use bevy_radiosity::io::gltf_import::load;
use glam::{DMat4, DVec2, DVec3};

fn write(name: &str, scene: &ExportScene) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("radiosity-import-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, glb_bytes(scene)).unwrap();
    path
}

fn quad(material: Option<usize>) -> ExportPrimitive {
    ExportPrimitive {
        positions: vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 0.0, -1.0],
            [0.0, 0.0, -1.0],
        ],
        normals: Some(vec![[0.0, 1.0, 0.0]; 4]),
        uv0: Some(vec![[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]]),
        uv1: None,
        indices: vec![0, 1, 2, 0, 2, 3],
        material,
    }
}

fn png(width: u32, height: u32, rgb: &[[u8; 3]]) -> Vec<u8> {
    let pixels: Vec<u8> = rgb.iter().flatten().copied().collect();
    let image = image::RgbImage::from_raw(width, height, pixels).unwrap();
    let mut bytes = Vec::new();
    image
        .write_to(
            &mut std::io::Cursor::new(&mut bytes),
            image::ImageFormat::Png,
        )
        .unwrap();
    bytes
}

#[test]
fn lights_materials_and_transforms_come_in_as_bevy_reads_them() {
    let scene = ExportScene {
        meshes: vec![
            ExportMesh {
                occluder_only: false,
                light_layer: None,
                node_name: "floor".into(),
                mesh_name: "floor_mesh".into(),
                world_from_local: DMat4::from_translation(DVec3::new(0.0, 2.0, 0.0)),
                primitives: vec![quad(Some(0))],
            },
            ExportMesh {
                occluder_only: false,
                light_layer: None,
                node_name: "mirrored".into(),
                mesh_name: "m".into(),
                world_from_local: DMat4::from_scale(DVec3::new(-1.0, 1.0, 1.0)),
                primitives: vec![quad(None)],
            },
        ],
        materials: vec![ExportMaterial {
            name: "lamp".into(),
            base_colour_factor: [0.5, 0.5, 0.5, 1.0],
            base_colour_texture: Some((0, 0)),
            emissive_factor: [1.0, 0.5, 0.25],
            emissive_texture: None,
            emissive_strength: 8.0,
            metallic: 0.0,
            roughness: 1.0,
        }],
        images: vec![ExportImage::repeating(png(
            2,
            1,
            &[[255, 255, 255], [128, 0, 0]],
        ))],
        lights: vec![
            ExportLight {
                name: "sun".into(),
                kind: "directional",
                colour: [1.0, 0.5, 1.0],
                intensity: 1000.0,
                range: None,
                cone: None,
                position: DVec3::ZERO,
                direction: DVec3::new(0.0, -1.0, 0.0),
                layer: None,
            },
            ExportLight {
                name: "spot".into(),
                kind: "spot",
                colour: [1.0, 1.0, 1.0],
                intensity: 50.0,
                range: None,
                cone: Some((0.2, 0.4)),
                position: DVec3::new(1.0, 3.0, 0.0),
                direction: DVec3::new(0.0, 0.0, 1.0),
                layer: None,
            },
        ],
    };
    let imported = load(&write("scene.glb", &scene)).unwrap();
    assert_eq!(imported.instances.len(), 2);
    let floor = &imported.instances[0];
    assert_eq!(
        (floor.node_name.as_str(), floor.mesh_name.as_str()),
        ("floor", "floor_mesh")
    );
    assert_eq!(
        floor.world_position([1.0, 0.0, 0.0]),
        DVec3::new(1.0, 2.0, 0.0)
    );
    assert!(!floor.mirrors() && imported.instances[1].mirrors());

    let material = imported.material(Some(0));
    // emissiveFactor × KHR_materials_emissive_strength, as Bevy's loader.
    assert_eq!(material.emission, DVec3::new(8.0, 4.0, 2.0));
    // The texture is sRGB: 128 decodes to 0.2158; texel centres read exactly.
    let texture = &imported.textures[0];
    assert_eq!(texture.sample(DVec2::new(0.25, 0.5)), DVec3::ONE);
    let red = texture.sample(DVec2::new(0.75, 0.5));
    assert!((red.x - 0.215_861).abs() < 1e-5 && red.y == 0.0);
    // No material: glTF's default, metallic 1, which Bevy's loader also loads (so no diffuse).
    assert_eq!(imported.material(None).metallic, 1.0);

    // Light colours are sRGB (Color::srgb_from_array), intensities in lux / candela.
    let sun = &imported.lights[0];
    assert!(
        (sun.intensity - DVec3::new(1000.0, 214.041, 1000.0))
            .abs()
            .max_element()
            < 0.01
    );
    let LightKind::Directional { direction } = sun.kind else {
        panic!("directional")
    };
    assert!((direction - DVec3::NEG_Y).length() < 1e-6);
    let LightKind::Spot {
        position,
        direction,
        range,
        inner_angle,
        outer_angle,
    } = imported.lights[1].kind
    else {
        panic!("spot")
    };
    assert!((position - DVec3::new(1.0, 3.0, 0.0)).length() < 1e-6);
    assert!((direction - DVec3::Z).length() < 1e-6);
    // Bevy's default range when the glTF gives none.
    assert_eq!(range, 20.0);
    assert!((inner_angle - 0.2).abs() < 1e-6 && (outer_angle - 0.4).abs() < 1e-6);
}

#[test]
fn a_mirrored_instance_keeps_its_front_face() {
    // A lamp facing down over a floor; the floor's node mirrors x. Mirroring turns triangles
    // clockwise; the importer must reverse them, or the floor would face down and stay dark.
    use bevy_radiosity::bake::{BakeSettings, bake};
    let mut floor = quad(None);
    floor.positions = vec![
        [-1.0, 0.0, 1.0],
        [1.0, 0.0, 1.0],
        [1.0, 0.0, -1.0],
        [-1.0, 0.0, -1.0],
    ];
    let lamp = ExportPrimitive {
        positions: vec![
            [-0.2, 1.0, -0.2],
            [0.2, 1.0, -0.2],
            [0.2, 1.0, 0.2],
            [-0.2, 1.0, 0.2],
        ],
        normals: Some(vec![[0.0, -1.0, 0.0]; 4]),
        uv0: None,
        uv1: None,
        indices: vec![0, 1, 2, 0, 2, 3],
        material: Some(0),
    };
    let scene = ExportScene {
        meshes: vec![
            ExportMesh {
                occluder_only: false,
                light_layer: None,
                node_name: "floor".into(),
                mesh_name: "floor".into(),
                world_from_local: DMat4::from_scale(DVec3::new(-1.0, 1.0, 1.0)),
                primitives: vec![floor],
            },
            ExportMesh {
                occluder_only: false,
                light_layer: None,
                node_name: "lamp".into(),
                mesh_name: "lamp".into(),
                world_from_local: DMat4::IDENTITY,
                primitives: vec![lamp],
            },
        ],
        materials: vec![ExportMaterial {
            name: "lamp".into(),
            base_colour_factor: [0.0, 0.0, 0.0, 1.0],
            base_colour_texture: None,
            emissive_factor: [1.0, 1.0, 1.0],
            emissive_texture: None,
            emissive_strength: 1.0,
            metallic: 0.0,
            roughness: 1.0,
        }],
        ..Default::default()
    };
    let imported = load(&write("mirrored.glb", &scene)).unwrap();
    let baked = bake(&imported, &BakeSettings::default(), &[], |_| {
        std::ops::ControlFlow::Continue(())
    })
    .unwrap();
    let floor = &baked.lightmaps[0].lightmap;
    let lit = floor
        .texels
        .iter()
        .zip(&floor.covered)
        .filter(|(t, c)| **c && t.x > 0.0)
        .count();
    let covered = floor.covered.iter().filter(|c| **c).count();
    assert_eq!(lit, covered);
}

#[test]
fn an_emissive_texture_is_a_light_source_where_it_is_bright() {
    // One mesh of two quads side by side (x from 0 to 1 and 1 to 2), u = x / 2: the left half of
    // a 64 × 64 texture, white in every third column (11 of its 32: a period no sampling grid
    // of the quad lines up with), covers the first; its black right half the second.
    let x_and_z = [
        [0.0, 0.0],
        [1.0, 0.0],
        [1.0, -1.0],
        [0.0, -1.0],
        [1.0, 0.0],
        [2.0, 0.0],
        [2.0, -1.0],
        [1.0, -1.0],
    ];
    let panel = ExportPrimitive {
        positions: x_and_z.map(|[x, z]| [x, 0.0, z]).to_vec(),
        normals: Some(vec![[0.0, 1.0, 0.0]; 8]),
        uv0: Some(x_and_z.map(|[x, z]| [x / 2.0, -z]).to_vec()),
        uv1: None,
        indices: vec![0, 1, 2, 0, 2, 3, 4, 5, 6, 4, 6, 7],
        material: Some(0),
    };
    let halves: Vec<[u8; 3]> = (0..64 * 64)
        .map(|i| {
            let x = i % 64;
            if x < 32 && x % 3 == 0 {
                [255; 3]
            } else {
                [0; 3]
            }
        })
        .collect();
    let scene = ExportScene {
        meshes: vec![ExportMesh {
            occluder_only: false,
            light_layer: None,
            node_name: "sign".into(),
            mesh_name: "sign".into(),
            world_from_local: DMat4::IDENTITY,
            primitives: vec![panel],
        }],
        materials: vec![ExportMaterial {
            name: "sign".into(),
            base_colour_factor: [0.5, 0.5, 0.5, 1.0],
            base_colour_texture: None,
            emissive_factor: [1.0, 0.5, 0.25],
            emissive_texture: Some((0, 0)),
            emissive_strength: 4.0,
            metallic: 0.0,
            roughness: 1.0,
        }],
        images: vec![ExportImage::repeating(png(64, 64, &halves))],
        ..Default::default()
    };
    let imported = load(&write("emissive_texture.glb", &scene)).unwrap();
    assert_eq!(imported.materials[0].emissive_texture, Some((0, 0)));
    let settings = bevy_radiosity::bake::BakeSettings::default();
    let surfaces = bevy_radiosity::bake::radiosity_scene(&imported, &settings).surfaces;
    assert_eq!(surfaces.len(), 2);
    // The factor × strength × the texture's mean over each quad: 11/32 of it white on the
    // first, none on the second.
    let full = DVec3::new(4.0, 2.0, 1.0) * (11.0 / 32.0);
    let lit = surfaces[0].emission;
    assert!(
        (lit - full).abs().max_element() < 0.02 * full.x,
        "{lit} against {full}"
    );
    assert!(
        surfaces[1].emission.max_element() < 0.02 * 4.0,
        "{}",
        surfaces[1].emission
    );
    // The lightmapped scene a bake writes keeps the texture on its material.
    let baked = bevy_radiosity::bake::bake(&imported, &settings, &[], |_| {
        std::ops::ControlFlow::Continue(())
    })
    .unwrap();
    let exported = bevy_radiosity::io::output::export_scene(&imported, &baked).unwrap();
    let back = load(&write("emissive_texture_back.glb", &exported)).unwrap();
    assert_eq!(back.materials[0].emissive_texture, Some((0, 0)));
    assert_eq!(back.textures.len(), 1);
}

#[test]
fn each_texture_keeps_its_wrap_modes_through_import_and_the_written_scene() {
    // A white and a black texel in a row; three textures over it: repeat (glTF's default),
    // mirrored along u and clamped along v, clamped along both.
    let white_black = png(2, 1, &[[255, 255, 255], [0, 0, 0]]);
    let wraps = [
        [Wrap::Repeat; 2],
        [Wrap::MirroredRepeat, Wrap::ClampToEdge],
        [Wrap::ClampToEdge; 2],
    ];
    let material = |k: usize| ExportMaterial {
        name: format!("m{k}"),
        base_colour_factor: [1.0; 4],
        base_colour_texture: Some((k, 0)),
        emissive_factor: [0.0; 3],
        emissive_texture: None,
        emissive_strength: 1.0,
        metallic: 0.0,
        roughness: 1.0,
    };
    let scene = ExportScene {
        meshes: (0..3)
            .map(|k| ExportMesh {
                occluder_only: false,
                light_layer: None,
                node_name: format!("quad{k}"),
                mesh_name: format!("quad{k}"),
                world_from_local: DMat4::from_translation(DVec3::new(2.0 * k as f64, 0.0, 0.0)),
                primitives: vec![quad(Some(k))],
            })
            .collect(),
        materials: (0..3).map(material).collect(),
        images: wraps
            .iter()
            .map(|&wrap| ExportImage {
                png: white_black.clone(),
                wrap,
            })
            .collect(),
        lights: vec![ExportLight {
            name: "sun".into(),
            kind: "directional",
            colour: [1.0; 3],
            intensity: 10.0,
            range: None,
            cone: None,
            position: DVec3::ZERO,
            direction: DVec3::new(0.0, -1.0, 0.0),
            layer: None,
        }],
    };
    let imported = load(&write("wraps.glb", &scene)).unwrap();
    let wraps_read: Vec<[Wrap; 2]> = imported.textures.iter().map(|t| t.wrap).collect();
    assert_eq!(wraps_read, wraps);
    // u = 1.25 is the third texel's centre from the left: texel 0 again when repeating, texel 1
    // (black) mirrored, the last (black) clamped.
    let at = |k: usize, u: f64, v: f64| imported.textures[k].sample(DVec2::new(u, v)).x;
    assert_eq!(at(0, 1.25, 0.5), 1.0);
    assert_eq!(at(1, 1.25, 0.5), 0.0);
    assert_eq!(at(1, -0.25, 0.5), 1.0);
    assert_eq!(at(1, 1.75, 0.5), 1.0);
    assert_eq!(at(2, 1.75, 0.5), 0.0);
    assert_eq!(at(2, -0.75, 0.5), 1.0);
    // Along v a one-row image reads its row, whatever the wrap.
    assert_eq!(at(1, 0.25, 7.5), 1.0);

    // The lightmapped scene a bake writes gives each texture its sampler back.
    let settings = bevy_radiosity::bake::BakeSettings {
        texels_per_unit: Some(8.0),
        ..Default::default()
    };
    let baked = bevy_radiosity::bake::bake(&imported, &settings, &[], |_| {
        std::ops::ControlFlow::Continue(())
    })
    .unwrap();
    let exported = bevy_radiosity::io::output::export_scene(&imported, &baked).unwrap();
    let back = load(&write("wraps_back.glb", &exported)).unwrap();
    let wraps_back: Vec<[Wrap; 2]> = back.textures.iter().map(|t| t.wrap).collect();
    assert_eq!(wraps_back, wraps);
}
