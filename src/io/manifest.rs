//! The manifest a bake writes beside its lightmaps, and what reads it back.
//!
//! This is the one part of the crate a shipped game needs besides the runtime plugin
//! (`runtime::BakedLightmapsPlugin`), so it compiles without the baker (feature `baker` off):
//! plain serde types, no solver, no image codecs.
//!
//! Data flow: the baker fills a [`Manifest`] (`output::render_bake_files`) → `manifest.json` →
//! the runtime plugin applies each [`ManifestEntry`] to the entity with its node's name, and
//! spawns each [`ManifestVolume`] as a light probe under the scene's root; with
//! [`ManifestLayer`]s it recombines the lightmaps when a light's layer weight changes.

use serde::{Deserialize, Serialize};

/// What goes into the lightmaps.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "baker", derive(clap::ValueEnum))]
#[cfg_attr(feature = "bevy", derive(bevy::reflect::Reflect))]
#[serde(rename_all = "snake_case")]
pub enum BakeMode {
    /// Direct and indirect light.
    #[default]
    Full,
    /// Everything but punctual lights' direct light (Bevy's realtime lights add that).
    Indirect,
}

/// One entry of the manifest: which lightmap belongs to which mesh instance.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ManifestEntry {
    /// glTF node name (Bevy names the node's entity so) and index.
    pub node: String,
    pub node_index: usize,
    pub mesh: String,
    pub mesh_index: usize,
    /// The lightmap the game loads, relative to the manifest: a KTX2 (RGB9E5, zstd; 4 bytes a
    /// texel on the GPU, filterable everywhere), by default an atlas page that other entries
    /// share (see `offset`). Manifests written before KTX2 was the game's format name an EXR
    /// here and the KTX2 in `ktx2`.
    pub file: String,
    /// The same lightmap as a half-float EXR, where the bake was asked for one (`--exr`): for
    /// Blender and inspection.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exr: Option<String>,
    /// Older manifests only (see `file`): the KTX2 beside the EXR in `file`. The runtime loads
    /// it where given, else `file`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ktx2: Option<String>,
    pub preview: String,
    /// Bevy's `Lightmap::uv_rect`: the part of the image this mesh's TEXCOORD_1 spans.
    pub uv_rect: [f32; 4],
    /// The instance's own lightmap: `width` × `height` texels of `file` from texel `offset`
    /// (x, y; [0, 0] where it has the file to itself), the rectangle `uv_rect` names.
    pub width: u32,
    pub height: u32,
    #[serde(default)]
    pub offset: [u32; 2],
    /// blake3 over the instance's local-space triangle corners, in triangle order (the
    /// baker's `bake::geometry_hash`, the runtime's `runtime::mesh_geometry_hash`).
    pub geometry_hash: String,
}

/// The manifest a bake writes beside its lightmaps.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Manifest {
    pub generator: String,
    /// "irradiance / pi": what Bevy's `Lightmap` multiplies by the diffuse colour.
    pub convention: String,
    pub mode: BakeMode,
    /// The texel density the bake used, per scene unit (given, or the defaults' metre value in
    /// the scene's units).
    pub texels_per_unit: f32,
    /// What a metre of the defaults was in the scene's units, and the patch size used.
    #[serde(default)]
    pub unit_scale: f64,
    #[serde(default)]
    pub patch_size: f64,
    /// The unwrapped scene with TEXCOORD_1, relative to the manifest.
    pub scene: String,
    pub lightmaps: Vec<ManifestEntry>,
    /// The irradiance volumes baked with the lightmaps, for objects that move.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub irradiance_volumes: Vec<ManifestVolume>,
    /// With per-light layers, each light's share of the lightmaps: `lightmaps` is their sum,
    /// and a game shows Σ weight × colour × layer.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub layers: Vec<ManifestLayer>,
}

/// One light layer of the manifest: the light of its sources alone, for every lightmap.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ManifestLayer {
    /// Unique in the manifest.
    pub name: String,
    /// Its punctual lights' names (the glTF nodes Bevy names their entities after).
    pub lights: Vec<String>,
    /// The nodes whose emissive surfaces are in it.
    pub emissive_nodes: Vec<String>,
    /// Per entry of [`Manifest::lightmaps`], in its order, the layer's lightmap (KTX2 like the
    /// entry's, in the same place of a page laid out like the entry's), relative to the
    /// manifest.
    pub files: Vec<String>,
    /// Linear RGB: the lightmaps hold the layer times this (1 as baked; a re-bake that
    /// reweighed the layers for an edit of brightness keeps the files and changes this).
    #[serde(default = "unit_scale")]
    pub scale: [f32; 3],
}

impl Manifest {
    /// The manifest at `path`; the error names the path.
    pub fn read(path: &std::path::Path) -> Result<Self, String> {
        std::fs::read(path)
            .map_err(|e| e.to_string())
            .and_then(|bytes| serde_json::from_slice(&bytes).map_err(|e| e.to_string()))
            .map_err(|e| format!("{}: {e}", path.display()))
    }
}

fn unit_scale() -> [f32; 3] {
    [1.0; 3]
}

/// One irradiance volume of the manifest: a Bevy `IrradianceVolume` light probe, its box the
/// unit cube under `translation`, `rotation` and `scale` (a Bevy `Transform`, in the glTF's world
/// coordinates: the scene root's space).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ManifestVolume {
    pub name: String,
    /// The voxels as the 3D texture Bevy's shader reads (Rx × 2Ry × 3Rz, RGB9E5, zstd KTX2),
    /// relative to the manifest.
    pub file: String,
    pub translation: [f32; 3],
    /// A unit quaternion, x, y, z, w.
    pub rotation: [f32; 4],
    pub scale: [f32; 3],
    /// Voxels along the box's x, y and z.
    pub resolution: [u32; 3],
    /// The volume's `IrradianceVolume::intensity`: 1 puts its light in the lightmaps' units.
    pub intensity: f32,
}
