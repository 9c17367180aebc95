//! glTF 2.0 binary (`.glb`) out: meshes with TEXCOORD_1, materials, embedded PNG textures and
//! KHR_lights_punctual lights — the unwrapped scene a bake writes for Blender or any engine, and
//! the bundled assets.
//!
//! The writer is small on purpose: it writes the glTF JSON with `serde_json` and one binary
//! chunk (every buffer view 4-byte aligned, POSITION accessors with min/max as the spec
//! requires), and every attribute as float32, indices as uint32.
//!
//! Limits: one node per mesh instance (flat hierarchy: each node carries its world matrix), no
//! skins, animations, cameras or material extensions other than KHR_materials_emissive_strength.

use glam::{DMat4, DVec3, Quat, Vec3};
use serde_json::{Value, json};

use crate::core::image::Wrap;

/// A scene to write.
#[derive(Clone, Debug, Default)]
pub struct ExportScene {
    pub meshes: Vec<ExportMesh>,
    pub materials: Vec<ExportMaterial>,
    /// The textures' images, one texture each.
    pub images: Vec<ExportImage>,
    pub lights: Vec<ExportLight>,
}

/// A PNG-encoded image and how its texture's sampler wraps it along u and v.
#[derive(Clone, Debug)]
pub struct ExportImage {
    pub png: Vec<u8>,
    pub wrap: [Wrap; 2],
}

impl ExportImage {
    /// An image whose texture repeats (glTF's default sampler).
    pub fn repeating(png: Vec<u8>) -> Self {
        Self {
            png,
            wrap: [Wrap::Repeat; 2],
        }
    }
}

/// glTF's code for a wrap mode; a border, which glTF lacks, is written as its nearest, the edge.
fn gltf_wrap(wrap: Wrap) -> u32 {
    match wrap {
        Wrap::ClampToEdge | Wrap::ClampToBorder(_) => 33071,
        Wrap::MirroredRepeat => 33648,
        Wrap::Repeat => 10497,
    }
}

/// A node with a mesh.
#[derive(Clone, Debug)]
pub struct ExportMesh {
    pub node_name: String,
    pub mesh_name: String,
    pub world_from_local: DMat4,
    pub primitives: Vec<ExportPrimitive>,
    /// Written as the node extras `{"radiosity": {"occluder_only": true}}`.
    pub occluder_only: bool,
    /// Written as the node extras `{"radiosity": {"layer": NAME}}`.
    pub light_layer: Option<String>,
}

/// A primitive to write: the same data [`crate::io::gltf_import`] reads (local space, triangle list).
pub type ExportPrimitive = crate::io::gltf_import::Primitive;

#[derive(Clone, Debug)]
pub struct ExportMaterial {
    pub name: String,
    pub base_colour_factor: [f32; 4],
    /// (image index, TEXCOORD set).
    pub base_colour_texture: Option<(usize, u32)>,
    pub emissive_factor: [f32; 3],
    /// (image index, TEXCOORD set).
    pub emissive_texture: Option<(usize, u32)>,
    pub emissive_strength: f32,
    pub metallic: f32,
    pub roughness: f32,
}

/// A KHR_lights_punctual light on its own node.
#[derive(Clone, Debug)]
pub struct ExportLight {
    pub name: String,
    /// "point", "spot" or "directional".
    pub kind: &'static str,
    /// sRGB colour (glTF / Bevy read it as sRGB).
    pub colour: [f32; 3],
    /// Candela (point, spot) or lux (directional).
    pub intensity: f32,
    pub range: Option<f32>,
    /// Spot cone half-angles, radians.
    pub cone: Option<(f32, f32)>,
    pub position: DVec3,
    /// Where the light shines (its node's −Z).
    pub direction: DVec3,
    /// Its light layer group, written as its node's extras `{"radiosity": {"layer": NAME}}`.
    pub layer: Option<String>,
}

struct Binary {
    data: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Binary {
    fn view(&mut self, bytes: &[u8], target: Option<u32>) -> usize {
        while !self.data.len().is_multiple_of(4) {
            self.data.push(0);
        }
        let mut view =
            json!({"buffer": 0, "byteOffset": self.data.len(), "byteLength": bytes.len()});
        if let Some(t) = target {
            view["target"] = json!(t);
        }
        self.data.extend_from_slice(bytes);
        self.views.push(view);
        self.views.len() - 1
    }

    fn floats<const N: usize>(&mut self, values: &[[f32; N]], bounds: bool) -> usize {
        let bytes: Vec<u8> = values
            .iter()
            .flatten()
            .flat_map(|f| f.to_le_bytes())
            .collect();
        let view = self.view(&bytes, Some(34962));
        let kind = match N {
            2 => "VEC2",
            3 => "VEC3",
            _ => "VEC4",
        };
        let mut accessor =
            json!({"bufferView": view, "componentType": 5126, "count": values.len(), "type": kind});
        if bounds {
            let mut lo = [f32::INFINITY; N];
            let mut hi = [f32::NEG_INFINITY; N];
            for v in values {
                for k in 0..N {
                    lo[k] = lo[k].min(v[k]);
                    hi[k] = hi[k].max(v[k]);
                }
            }
            accessor["min"] = json!(lo.to_vec());
            accessor["max"] = json!(hi.to_vec());
        }
        self.accessors.push(accessor);
        self.accessors.len() - 1
    }

    fn indices(&mut self, indices: &[u32]) -> usize {
        let bytes: Vec<u8> = indices.iter().flat_map(|i| i.to_le_bytes()).collect();
        let view = self.view(&bytes, Some(34963));
        self.accessors.push(json!({"bufferView": view, "componentType": 5125, "count": indices.len(), "type": "SCALAR"}));
        self.accessors.len() - 1
    }
}

/// The scene as `.glb` bytes (deterministic: same scene, same bytes).
///
/// One function, long: it writes the document in glTF's order (buffers, views, accessors,
/// meshes, materials, images, nodes), each section's indices depending on the ones before.
pub fn glb_bytes(scene: &ExportScene) -> Vec<u8> {
    let mut bin = Binary {
        data: Vec::new(),
        views: Vec::new(),
        accessors: Vec::new(),
    };
    let mut nodes = Vec::new();
    let mut meshes = Vec::new();
    for mesh in &scene.meshes {
        let primitives: Vec<Value> = mesh
            .primitives
            .iter()
            .map(|p| {
                let mut attributes = serde_json::Map::new();
                attributes.insert("POSITION".into(), json!(bin.floats(&p.positions, true)));
                if let Some(n) = &p.normals {
                    attributes.insert("NORMAL".into(), json!(bin.floats(n, false)));
                }
                if let Some(uv) = &p.uv0 {
                    attributes.insert("TEXCOORD_0".into(), json!(bin.floats(uv, false)));
                }
                if let Some(uv) = &p.uv1 {
                    attributes.insert("TEXCOORD_1".into(), json!(bin.floats(uv, false)));
                }
                let mut primitive = json!({"attributes": attributes, "indices": bin.indices(&p.indices), "mode": 4});
                if let Some(m) = p.material {
                    primitive["material"] = json!(m);
                }
                primitive
            })
            .collect();
        meshes.push(json!({"name": mesh.mesh_name, "primitives": primitives}));
        let matrix: Vec<f64> = mesh.world_from_local.to_cols_array().to_vec();
        let mut node = json!({"name": mesh.node_name, "mesh": meshes.len() - 1});
        if mesh.world_from_local != DMat4::IDENTITY {
            node["matrix"] = json!(matrix);
        }
        let mut radiosity = serde_json::Map::new();
        if mesh.occluder_only {
            radiosity.insert("occluder_only".into(), json!(true));
        }
        if let Some(layer) = &mesh.light_layer {
            radiosity.insert("layer".into(), json!(layer));
        }
        if !radiosity.is_empty() {
            node["extras"] = json!({ "radiosity": radiosity });
        }
        nodes.push(node);
    }
    let mut lights = Vec::new();
    for light in &scene.lights {
        let mut l = json!({"name": light.name, "type": light.kind, "color": light.colour, "intensity": light.intensity});
        if let Some(r) = light.range {
            l["range"] = json!(r);
        }
        if let Some((inner, outer)) = light.cone {
            l["spot"] = json!({"innerConeAngle": inner, "outerConeAngle": outer});
        }
        lights.push(l);
        let d = light.direction.as_vec3().normalize_or(Vec3::NEG_Z);
        let rotation = Quat::from_rotation_arc(Vec3::NEG_Z, d);
        let mut node = json!({
            "name": light.name,
            "translation": light.position.as_vec3().to_array(),
            "rotation": rotation.to_array(),
            "extensions": {"KHR_lights_punctual": {"light": lights.len() - 1}},
        });
        if let Some(layer) = &light.layer {
            node["extras"] = json!({"radiosity": {"layer": layer}});
        }
        nodes.push(node);
    }
    let images: Vec<Value> = scene
        .images
        .iter()
        .map(|image| json!({"bufferView": bin.view(&image.png, None), "mimeType": "image/png"}))
        .collect();
    // One sampler per pair of wrap modes in use, in order of first use.
    let mut samplers: Vec<[u32; 2]> = Vec::new();
    let textures: Vec<Value> = scene
        .images
        .iter()
        .enumerate()
        .map(|(i, image)| {
            let wrap = image.wrap.map(gltf_wrap);
            let sampler = samplers.iter().position(|s| *s == wrap).unwrap_or_else(|| {
                samplers.push(wrap);
                samplers.len() - 1
            });
            json!({"source": i, "sampler": sampler})
        })
        .collect();
    let materials: Vec<Value> = scene
        .materials
        .iter()
        .map(|m| {
            let mut pbr = json!({"baseColorFactor": m.base_colour_factor, "metallicFactor": m.metallic, "roughnessFactor": m.roughness});
            if let Some((image, set)) = m.base_colour_texture {
                pbr["baseColorTexture"] = json!({"index": image, "texCoord": set});
            }
            let mut material = json!({"name": m.name, "pbrMetallicRoughness": pbr, "emissiveFactor": m.emissive_factor});
            if let Some((image, set)) = m.emissive_texture {
                material["emissiveTexture"] = json!({"index": image, "texCoord": set});
            }
            if m.emissive_strength != 1.0 {
                material["extensions"] = json!({"KHR_materials_emissive_strength": {"emissiveStrength": m.emissive_strength}});
            }
            material
        })
        .collect();
    let mut used = Vec::new();
    if !lights.is_empty() {
        used.push("KHR_lights_punctual");
    }
    if scene.materials.iter().any(|m| m.emissive_strength != 1.0) {
        used.push("KHR_materials_emissive_strength");
    }
    while !bin.data.len().is_multiple_of(4) {
        bin.data.push(0);
    }
    let mut root = json!({
        "asset": {"version": "2.0", "generator": concat!("bevy_radiosity ", env!("CARGO_PKG_VERSION"))},
        "scene": 0,
        "scenes": [{"nodes": (0..nodes.len()).collect::<Vec<_>>()}],
        "nodes": nodes,
        "meshes": meshes,
        "accessors": bin.accessors,
        "bufferViews": bin.views,
        "buffers": [{"byteLength": bin.data.len()}],
    });
    if !materials.is_empty() {
        root["materials"] = json!(materials);
    }
    if !images.is_empty() {
        root["images"] = json!(images);
        root["textures"] = json!(textures);
        // Linear filtering with mipmaps, and each texture's wrap modes.
        root["samplers"] = json!(
            samplers
                .iter()
                .map(|[s, t]| json!({"magFilter": 9729, "minFilter": 9987, "wrapS": s, "wrapT": t}))
                .collect::<Vec<_>>()
        );
    }
    if !lights.is_empty() {
        root["extensions"] = json!({"KHR_lights_punctual": {"lights": lights}});
    }
    if !used.is_empty() {
        root["extensionsUsed"] = json!(used);
    }
    let mut text = serde_json::to_vec(&root).expect("JSON of plain values");
    while !text.len().is_multiple_of(4) {
        text.push(b' ');
    }
    let total = 12 + 8 + text.len() + 8 + bin.data.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(text.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&text);
    out.extend_from_slice(&(bin.data.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin.data);
    out
}

/// The mesh a scene surface belongs to, from its name: without a trailing box-side (`_x+`) or
/// split-half (`_a`, `_b`) suffix and without digits, so `book3_17_x+` joins `book` and
/// `red_wall_a` joins `red_wall`.
pub fn mesh_group(surface_name: &str) -> String {
    let mut name = surface_name;
    for suffix in ["_x+", "_x-", "_y+", "_y-", "_z+", "_z-", "_a", "_b"] {
        if let Some(stripped) = name.strip_suffix(suffix) {
            name = stripped;
            break;
        }
    }
    let without_digits: String = name.chars().filter(|c| !c.is_ascii_digit()).collect();
    let mut out = String::new();
    for part in without_digits.split('_').filter(|p| !p.is_empty()) {
        if !out.is_empty() {
            out.push('_');
        }
        out.push_str(part);
    }
    if out.is_empty() { "mesh".into() } else { out }
}

/// A radiosity scene as glTF: one mesh per [`mesh_group`] (in first-seen order), one material
/// per distinct albedo and emission (albedo as linear baseColorFactor, not metallic, rough;
/// emission as emissiveFactor × KHR_materials_emissive_strength), flat normals, world space.
pub fn from_scene(scene: &crate::core::scene::Scene, lights: &[ExportLight]) -> ExportScene {
    let mut out = ExportScene {
        lights: lights.to_vec(),
        ..Default::default()
    };
    let mut material_keys: Vec<(DVec3, DVec3)> = Vec::new();
    let mut group_index: Vec<String> = Vec::new();
    for surface in &scene.surfaces {
        let key = (surface.albedo, surface.emission);
        let material = match material_keys.iter().position(|k| *k == key) {
            Some(m) => m,
            None => {
                material_keys.push(key);
                let peak = surface.emission.max_element();
                let (factor, strength) = if peak > 1.0 {
                    (surface.emission / peak, peak)
                } else {
                    (surface.emission, 1.0)
                };
                out.materials.push(ExportMaterial {
                    name: if peak > 0.0 {
                        format!("emitter{}", out.materials.len())
                    } else {
                        format!("diffuse{}", out.materials.len())
                    },
                    base_colour_factor: [
                        surface.albedo.x as f32,
                        surface.albedo.y as f32,
                        surface.albedo.z as f32,
                        1.0,
                    ],
                    base_colour_texture: None,
                    emissive_texture: None,
                    emissive_factor: factor.as_vec3().to_array(),
                    emissive_strength: strength as f32,
                    metallic: 0.0,
                    roughness: 1.0,
                });
                out.materials.len() - 1
            }
        };
        let group = mesh_group(&surface.name);
        let mesh = match group_index.iter().position(|g| *g == group) {
            Some(m) => m,
            None => {
                group_index.push(group.clone());
                out.meshes.push(ExportMesh {
                    node_name: group.clone(),
                    mesh_name: group,
                    world_from_local: DMat4::IDENTITY,
                    primitives: Vec::new(),
                    occluder_only: false,
                    light_layer: None,
                });
                out.meshes.len() - 1
            }
        };
        let primitives = &mut out.meshes[mesh].primitives;
        let primitive = match primitives.iter().position(|p| p.material == Some(material)) {
            Some(p) => &mut primitives[p],
            None => {
                primitives.push(ExportPrimitive {
                    normals: Some(Vec::new()),
                    material: Some(material),
                    ..Default::default()
                });
                primitives.last_mut().expect("just pushed")
            }
        };
        let first = primitive.positions.len() as u32;
        let normal = surface.normal().as_vec3().to_array();
        for v in &surface.vertices {
            primitive.positions.push(v.as_vec3().to_array());
            primitive
                .normals
                .as_mut()
                .expect("made with normals")
                .push(normal);
        }
        for k in 1..surface.vertices.len() as u32 - 1 {
            primitive.indices.extend([first, first + k, first + k + 1]);
        }
    }
    out
}
