//! glTF 2.0 scenes in (`.gltf` and `.glb`, through the `gltf` crate): every mesh instance of the
//! default scene in world space, its materials and the KHR_lights_punctual lights, read the way
//! Bevy 0.19's glTF loader reads them (`bevy_gltf/src/loader/mod.rs`).
//!
//! Data flow: file → [`ImportedScene`] (instances with local-space triangles and their world
//! transform, materials, linear-RGB base-colour textures, lights) → [`crate::bake`], which turns
//! triangles into radiosity surfaces and samples albedo per element.
//!
//! Material conventions, as Bevy's loader:
//! - albedo = baseColorFactor (linear) × base colour texture (sRGB-decoded) × (1 − metallic),
//!   alpha ignored;
//! - emitted radiance = emissiveFactor × KHR_materials_emissive_strength (default 1), in the
//!   same units as the lights' candela / lux (Bevy's emissive is nits = cd/m²);
//! - light colours are sRGB (`Color::srgb_from_array`), made linear; point and spot intensity in
//!   candela, directional in lux; a light shines down its node's −Z axis; range defaults to 20.
//!
//! Limits (each a clear [`ImportError`] or documented behaviour): only triangle lists (other
//! primitive modes are an error); non-indexed primitives get sequential indices; skinned and
//! morphing meshes are read in their rest pose; `doubleSided` is ignored (a radiosity surface has
//! one side: its front, counter-clockwise); textures other than 8- or 16-bit integer are an error.

use crate::core::image::Wrap;
use glam::{DMat4, DVec2, DVec3, DVec4};
use std::path::Path;

use crate::core::lights::{LightKind, PunctualLight, srgb_to_linear};

/// Why a glTF file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    #[error("{path}: {source}")]
    Gltf {
        path: String,
        #[source]
        source: gltf::Error,
    },
    #[error("{path}: {what}")]
    Unsupported { path: String, what: String },
}

/// A base colour texture, decoded to linear RGB.
#[derive(Clone, Debug)]
pub struct Texture {
    pub width: u32,
    pub height: u32,
    /// Row-major, top row first (glTF's UV origin is the image's top-left corner).
    pub texels: Vec<DVec3>,
    /// How lookups past the image's edges read it, along u and along v.
    pub wrap: [Wrap; 2],
}

impl Texture {
    /// Bilinear lookup at glTF UV (u right, v down), with the sampler's wrap modes.
    pub fn sample(&self, uv: DVec2) -> DVec3 {
        crate::core::image::bilinear(&self.texels, self.width, self.height, uv, self.wrap)
    }
}

/// A material, reduced to what diffuse radiosity needs.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    pub name: String,
    /// Linear RGB baseColorFactor.
    pub base_colour: DVec3,
    /// Index into [`ImportedScene::textures`], with the UV set it reads.
    pub base_colour_texture: Option<(usize, u32)>,
    /// Emitted radiance: emissiveFactor × emissive strength (the bake multiplies in the emissive
    /// texture, per surface).
    pub emission: DVec3,
    /// Index into [`ImportedScene::textures`], with the UV set it reads.
    pub emissive_texture: Option<(usize, u32)>,
    /// The glTF's own values, kept for writing the scene back out.
    pub emissive_factor: [f32; 3],
    pub emissive_strength: f32,
    pub base_colour_factor: [f32; 4],
    pub metallic: f32,
    pub roughness: f32,
}

impl Default for Material {
    /// glTF's default material (which Bevy's loader loads too, as `DefaultMaterial`): white,
    /// fully metallic and rough, not emissive — so no diffuse albedo.
    fn default() -> Self {
        Self {
            name: "default".into(),
            base_colour: DVec3::ONE,
            base_colour_texture: None,
            emission: DVec3::ZERO,
            emissive_texture: None,
            emissive_factor: [0.0; 3],
            emissive_strength: 1.0,
            base_colour_factor: [1.0; 4],
            metallic: 1.0,
            roughness: 1.0,
        }
    }
}

/// One primitive (triangle list) of a mesh, in the mesh's local space.
#[derive(Clone, Debug, Default)]
pub struct Primitive {
    pub positions: Vec<[f32; 3]>,
    pub normals: Option<Vec<[f32; 3]>>,
    pub uv0: Option<Vec<[f32; 2]>>,
    pub uv1: Option<Vec<[f32; 2]>>,
    pub indices: Vec<u32>,
    /// Index into [`ImportedScene::materials`]; `None` is glTF's default material.
    pub material: Option<usize>,
}

/// A node that draws a mesh.
#[derive(Clone, Debug)]
pub struct MeshInstance {
    pub node_index: usize,
    /// The node's name, or `node<index>`.
    pub node_name: String,
    pub mesh_index: usize,
    /// The mesh's name, or `mesh<index>`.
    pub mesh_name: String,
    pub world_from_local: DMat4,
    pub primitives: Vec<Primitive>,
    /// The node's extras say `{"radiosity": {"occluder_only": true}}`: it blocks and reflects
    /// light in the bake but gets no lightmap (a dynamic prop's stand-in, a hidden blocker).
    pub occluder_only: bool,
    /// The node's extras say `{"radiosity": {"layer": NAME}}`: with per-light layers its
    /// emissive surfaces' light goes into the layer NAME, with every light and node so named
    /// (a room's lamps switched as one); otherwise the instance's light is a layer of its own.
    pub light_layer: Option<String>,
}

/// Whether a node's glTF extras mark it occluder-only (see [`MeshInstance::occluder_only`]).
pub fn is_occluder_only(extras: &gltf::json::Extras) -> bool {
    radiosity_extra(extras, "occluder_only")
        .and_then(|v| v.as_bool())
        .unwrap_or(false)
}

/// The light layer group a node's glTF extras name: `{"radiosity": {"layer": NAME}}` (see
/// [`MeshInstance::light_layer`]).
pub fn light_layer(extras: &gltf::json::Extras) -> Option<String> {
    radiosity_extra(extras, "layer").and_then(|v| v.as_str().map(str::to_owned))
}

/// `key` of the `radiosity` object of a node's glTF extras.
fn radiosity_extra(extras: &gltf::json::Extras, key: &str) -> Option<serde_json::Value> {
    let raw = extras.as_ref()?;
    let value = serde_json::from_str::<serde_json::Value>(raw.get()).ok()?;
    value.get("radiosity")?.get(key).cloned()
}

impl MeshInstance {
    /// Whether the transform mirrors (its determinant is negative): triangles then turn clockwise
    /// in world space and must be reversed to keep their front.
    pub fn mirrors(&self) -> bool {
        self.world_from_local.determinant() < 0.0
    }

    /// World-space position of a local vertex.
    pub fn world_position(&self, p: [f32; 3]) -> DVec3 {
        self.world_from_local
            .transform_point3(DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64))
    }
}

/// Everything of a glTF file the baker uses.
#[derive(Clone, Debug, Default)]
pub struct ImportedScene {
    pub instances: Vec<MeshInstance>,
    pub materials: Vec<Material>,
    pub textures: Vec<Texture>,
    pub lights: Vec<PunctualLight>,
}

impl ImportedScene {
    pub fn material(&self, index: Option<usize>) -> Material {
        index
            .and_then(|i| self.materials.get(i).cloned())
            .unwrap_or_default()
    }

    pub fn triangle_count(&self) -> usize {
        self.instances
            .iter()
            .flat_map(|i| &i.primitives)
            .map(|p| p.indices.len() / 3)
            .sum()
    }
}

/// Reads a `.gltf` (with its buffers and images) or `.glb` file.
///
/// One function, long: it validates as it reads, in glTF's order (materials, textures, lights,
/// then nodes and their meshes), so each error names the part it was reading.
pub fn load(path: &Path) -> Result<ImportedScene, ImportError> {
    let name = path.display().to_string();
    let (document, buffers, images) = gltf::import(path).map_err(|source| ImportError::Gltf {
        path: name.clone(),
        source,
    })?;
    let unsupported = |what: String| ImportError::Unsupported {
        path: name.clone(),
        what,
    };

    let textures = document
        .textures()
        .map(|texture| {
            let image = &images[texture.source().index()];
            let sampler = texture.sampler();
            decode_texture(image, sampler.wrap_s(), sampler.wrap_t())
                .map_err(|format| unsupported(format!("texture {}: {format}", texture.index())))
        })
        .collect::<Result<Vec<_>, _>>()?;

    let materials = document
        .materials()
        .map(|m| {
            let pbr = m.pbr_metallic_roughness();
            let factor = pbr.base_color_factor();
            let emissive = m.emissive_factor();
            let strength = m.emissive_strength().unwrap_or(1.0);
            Material {
                name: m
                    .name()
                    .map(str::to_owned)
                    .unwrap_or_else(|| format!("material{}", m.index().unwrap_or(0))),
                base_colour: DVec3::new(factor[0] as f64, factor[1] as f64, factor[2] as f64),
                base_colour_texture: pbr
                    .base_color_texture()
                    .map(|info| (info.texture().index(), info.tex_coord())),
                emission: DVec3::new(emissive[0] as f64, emissive[1] as f64, emissive[2] as f64)
                    * strength as f64,
                emissive_texture: m
                    .emissive_texture()
                    .map(|info| (info.texture().index(), info.tex_coord())),
                emissive_factor: emissive,
                emissive_strength: strength,
                base_colour_factor: factor,
                metallic: pbr.metallic_factor(),
                roughness: pbr.roughness_factor(),
            }
        })
        .collect();

    let mut scene = ImportedScene {
        textures,
        materials,
        ..Default::default()
    };
    let root = document
        .default_scene()
        .or_else(|| document.scenes().next())
        .ok_or_else(|| unsupported("the file has no scene".into()))?;
    let mut stack: Vec<(gltf::Node, DMat4)> =
        root.nodes().map(|node| (node, DMat4::IDENTITY)).collect();
    stack.reverse();
    while let Some((node, parent)) = stack.pop() {
        let local = DMat4::from_cols_array_2d(&node.transform().matrix().map(|c| c.map(f64::from)));
        let world = parent * local;
        if let Some(mesh) = node.mesh() {
            let mut primitives = Vec::new();
            for primitive in mesh.primitives() {
                if primitive.mode() != gltf::mesh::Mode::Triangles {
                    return Err(unsupported(format!(
                        "mesh {:?} has a {:?} primitive; only triangle lists are supported",
                        mesh.name().unwrap_or(""),
                        primitive.mode()
                    )));
                }
                let reader = primitive.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
                let positions: Vec<[f32; 3]> = reader
                    .read_positions()
                    .ok_or_else(|| unsupported("a primitive has no POSITION".into()))?
                    .collect();
                let indices: Vec<u32> = match reader.read_indices() {
                    Some(i) => i.into_u32().collect(),
                    None => (0..positions.len() as u32).collect(),
                };
                if !indices.len().is_multiple_of(3)
                    || indices.iter().any(|&i| i as usize >= positions.len())
                {
                    return Err(unsupported(format!(
                        "mesh {:?}: indices out of range or not a multiple of 3",
                        mesh.name().unwrap_or("")
                    )));
                }
                if positions.iter().flatten().any(|c| !c.is_finite()) {
                    return Err(unsupported(format!(
                        "mesh {:?}: a position is NaN or infinite",
                        mesh.name().unwrap_or("")
                    )));
                }
                primitives.push(Primitive {
                    normals: reader.read_normals().map(|n| n.collect()),
                    uv0: reader.read_tex_coords(0).map(|t| t.into_f32().collect()),
                    uv1: reader.read_tex_coords(1).map(|t| t.into_f32().collect()),
                    positions,
                    indices,
                    material: primitive.material().index(),
                });
            }
            scene.instances.push(MeshInstance {
                node_index: node.index(),
                node_name: node
                    .name()
                    .map(str::to_owned)
                    .unwrap_or_else(|| format!("node{}", node.index())),
                mesh_index: mesh.index(),
                mesh_name: mesh
                    .name()
                    .map(str::to_owned)
                    .unwrap_or_else(|| format!("mesh{}", mesh.index())),
                world_from_local: world,
                primitives,
                occluder_only: is_occluder_only(node.extras()),
                light_layer: light_layer(node.extras()),
            });
        }
        if let Some(light) = node.light() {
            scene.lights.push(convert_light(&light, &node, world));
        }
        let children: Vec<_> = node.children().map(|c| (c, world)).collect();
        stack.extend(children.into_iter().rev());
    }
    Ok(scene)
}

/// A KHR_lights_punctual light at its node, as Bevy's loader spawns it.
fn convert_light(
    light: &gltf::khr_lights_punctual::Light,
    node: &gltf::Node,
    world: DMat4,
) -> PunctualLight {
    let colour = light.color().map(|c| srgb_to_linear(c as f64));
    let intensity = DVec3::from(colour) * light.intensity() as f64;
    let position = world.transform_point3(DVec3::ZERO);
    let direction = world.transform_vector3(DVec3::NEG_Z).normalize();
    let range = light.range().map_or(20.0, f64::from);
    let kind = match light.kind() {
        gltf::khr_lights_punctual::Kind::Directional => LightKind::Directional { direction },
        gltf::khr_lights_punctual::Kind::Point => LightKind::Point { position, range },
        gltf::khr_lights_punctual::Kind::Spot {
            inner_cone_angle,
            outer_cone_angle,
        } => LightKind::Spot {
            position,
            direction,
            range,
            inner_angle: inner_cone_angle as f64,
            outer_angle: outer_cone_angle as f64,
        },
    };
    PunctualLight {
        name: light
            .name()
            .or(node.name())
            .map(str::to_owned)
            .unwrap_or_else(|| format!("light{}", light.index())),
        kind,
        intensity,
        layer: light_layer(node.extras()),
    }
}

fn decode_texture(
    image: &gltf::image::Data,
    wrap_s: gltf::texture::WrappingMode,
    wrap_t: gltf::texture::WrappingMode,
) -> Result<Texture, String> {
    use gltf::image::Format;
    let (channels, bytes) = match image.format {
        Format::R8 => (1, 1),
        Format::R8G8 => (2, 1),
        Format::R8G8B8 => (3, 1),
        Format::R8G8B8A8 => (4, 1),
        Format::R16 => (1, 2),
        Format::R16G16 => (2, 2),
        Format::R16G16B16 => (3, 2),
        Format::R16G16B16A16 => (4, 2),
        other => return Err(format!("unsupported pixel format {other:?}")),
    };
    let count = (image.width * image.height) as usize;
    if image.pixels.len() < count * channels * bytes {
        return Err("pixel data shorter than the image".into());
    }
    let value = |texel: usize, channel: usize| -> f64 {
        let at = (texel * channels + channel.min(channels - 1)) * bytes;
        let encoded = if bytes == 1 {
            image.pixels[at] as f64 / 255.0
        } else {
            u16::from_le_bytes([image.pixels[at], image.pixels[at + 1]]) as f64 / 65535.0
        };
        srgb_to_linear(encoded)
    };
    // Grey + alpha (R8G8) is luminance in R: read R for every colour channel.
    let colour_channels = if channels == 2 { [0, 0, 0] } else { [0, 1, 2] };
    let texels = (0..count)
        .map(|t| {
            DVec3::new(
                value(t, colour_channels[0]),
                value(t, colour_channels[1]),
                value(t, colour_channels[2]),
            )
        })
        .collect();
    let wrap = |m: gltf::texture::WrappingMode| match m {
        gltf::texture::WrappingMode::ClampToEdge => Wrap::ClampToEdge,
        gltf::texture::WrappingMode::MirroredRepeat => Wrap::MirroredRepeat,
        gltf::texture::WrappingMode::Repeat => Wrap::Repeat,
    };
    Ok(Texture {
        width: image.width,
        height: image.height,
        texels,
        wrap: [wrap(wrap_s), wrap(wrap_t)],
    })
}

/// Barycentric coordinates of `p` in triangle (a, b, c), projected onto its plane.
pub fn barycentric(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> DVec3 {
    let (v0, v1, v2) = (b - a, c - a, p - a);
    let (d00, d01, d11) = (v0.dot(v0), v0.dot(v1), v1.dot(v1));
    let (d20, d21) = (v2.dot(v0), v2.dot(v1));
    let denominator = d00 * d11 - d01 * d01;
    if denominator == 0.0 {
        return DVec3::new(1.0, 0.0, 0.0);
    }
    let v = (d11 * d20 - d01 * d21) / denominator;
    let w = (d00 * d21 - d01 * d20) / denominator;
    DVec3::new(1.0 - v - w, v, w)
}

/// `DVec4` from glTF's four floats.
pub fn vec4(v: [f32; 4]) -> DVec4 {
    DVec4::new(v[0] as f64, v[1] as f64, v[2] as f64, v[3] as f64)
}
