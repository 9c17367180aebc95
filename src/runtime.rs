//! Shipping baked lightmaps: [`BakedLightmapsPlugin`] applies a bake's `manifest.json` to a
//! spawned glTF scene at runtime, with no baking in the loop.
//!
//! Data flow: a scene root entity carries [`ApplyBakedLightmaps`] (the bake's folder, as an asset
//! path) and a `WorldAssetRoot` of the bake's `lightmapped.glb` (which has TEXCOORD_1) → when the
//! scene instance is ready, every manifest entry is matched to the scene's entity of the same
//! `Name` (Bevy names glTF node entities after their nodes), and each mesh entity at or under it
//! gets a `Lightmap` whose image is the entry's EXR, loaded through the `AssetServer` (so with
//! `file_watcher` a rewritten EXR reloads in place) → lights stop lighting lightmapped diffuse
//! when the manifest's mode baked direct light.
//!
//! Checks: an entry whose node is missing, or whose geometry hash differs from the mesh the app
//! loaded (the bake is stale), is reported with a warning; the lightmap is still applied.
//!
//! Limits: the manifest is read from the file system under `assets/` (the default asset root).

use bevy::light::{DirectionalLight, PointLight, SpotLight};
use bevy::math::Rect;
use bevy::mesh::{Mesh, Mesh3d, VertexAttributeValues};
use bevy::pbr::Lightmap;
use bevy::prelude::*;
use bevy::world_serialization::WorldInstanceReady;

use crate::manifest::{BakeMode, Manifest};

/// Applies bakes' manifests to scenes; see the module docs.
pub struct BakedLightmapsPlugin;

/// On a scene root: apply the bake in this folder (asset path, e.g. `baked/cornell_box`).
#[derive(Component, Reflect, Clone, Debug, PartialEq)]
#[reflect(Component)]
pub struct ApplyBakedLightmaps {
    pub folder: String,
}

/// What applying a manifest found.
#[derive(Component, Reflect, Clone, Debug, Default, PartialEq)]
#[reflect(Component)]
pub struct AppliedBakedLightmaps {
    pub applied: usize,
    pub missing_nodes: Vec<String>,
    pub stale: Vec<String>,
}

impl Plugin for BakedLightmapsPlugin {
    fn build(&self, app: &mut App) {
        app.register_type::<ApplyBakedLightmaps>()
            .register_type::<AppliedBakedLightmaps>()
            .add_observer(apply_on_ready);
    }
}

/// The blake3 geometry hash of meshes, as the baker's `bake::geometry_hash` computes it for a glTF
/// mesh instance: the local-space corner positions of every triangle, primitives in order.
pub fn mesh_geometry_hash<'a>(meshes: impl IntoIterator<Item = &'a Mesh>) -> Option<String> {
    let mut hasher = blake3::Hasher::new();
    for mesh in meshes {
        let Some(VertexAttributeValues::Float32x3(positions)) =
            mesh.attribute(Mesh::ATTRIBUTE_POSITION)
        else {
            return None;
        };
        let corners: Vec<usize> = match mesh.indices() {
            Some(indices) => indices.iter().collect(),
            None => (0..positions.len()).collect(),
        };
        for i in corners {
            for c in positions.get(i)? {
                hasher.update(&c.to_le_bytes());
            }
        }
    }
    Some(hasher.finalize().to_hex().to_string())
}

#[allow(clippy::too_many_arguments)]
fn apply_on_ready(
    ready: On<WorldInstanceReady>,
    mut commands: Commands,
    roots: Query<&ApplyBakedLightmaps>,
    children: Query<&Children>,
    names: Query<(Entity, &Name)>,
    mesh_entities: Query<&Mesh3d>,
    meshes: Res<Assets<Mesh>>,
    asset_server: Res<AssetServer>,
    mut points: Query<&mut PointLight>,
    mut spots: Query<&mut SpotLight>,
    mut suns: Query<&mut DirectionalLight>,
) {
    let Ok(apply) = roots.get(ready.entity) else {
        return;
    };
    let path = std::path::Path::new("assets")
        .join(&apply.folder)
        .join("manifest.json");
    let manifest: Manifest = match std::fs::read(&path)
        .map_err(|e| e.to_string())
        .and_then(|bytes| serde_json::from_slice(&bytes).map_err(|e| e.to_string()))
    {
        Ok(m) => m,
        Err(e) => {
            error!("baked lightmaps: {}: {e}", path.display());
            return;
        }
    };
    let descendants: Vec<Entity> = children.iter_descendants(ready.entity).collect();
    let mut report = AppliedBakedLightmaps::default();
    for entry in &manifest.lightmaps {
        let Some(node) = descendants
            .iter()
            .copied()
            .find(|e| names.get(*e).is_ok_and(|(_, n)| n.as_str() == entry.node))
        else {
            warn!(
                "baked lightmaps: no node named {:?} in the scene",
                entry.node
            );
            report.missing_nodes.push(entry.node.clone());
            continue;
        };
        let targets: Vec<Entity> = std::iter::once(node)
            .chain(children.iter_descendants(node))
            .filter(|e| mesh_entities.contains(*e))
            .collect();
        let hash = mesh_geometry_hash(
            targets
                .iter()
                .filter_map(|e| meshes.get(&mesh_entities.get(*e).ok()?.0)),
        );
        if hash.as_deref() != Some(entry.geometry_hash.as_str()) {
            warn!(
                "baked lightmaps: {:?} changed since it was baked (geometry hash differs): the bake is stale",
                entry.node
            );
            report.stale.push(entry.node.clone());
        }
        let image = asset_server.load(format!("{}/{}", apply.folder, entry.file));
        let [x0, y0, x1, y1] = entry.uv_rect;
        for target in targets {
            commands.entity(target).insert(Lightmap {
                image: image.clone(),
                uv_rect: Rect::new(x0, y0, x1, y1),
                bicubic_sampling: false,
            });
            report.applied += 1;
        }
    }
    let realtime_diffuse = manifest.mode == BakeMode::Indirect;
    for mut l in &mut points {
        l.affects_lightmapped_mesh_diffuse = realtime_diffuse;
    }
    for mut l in &mut spots {
        l.affects_lightmapped_mesh_diffuse = realtime_diffuse;
    }
    for mut l in &mut suns {
        l.affects_lightmapped_mesh_diffuse = realtime_diffuse;
    }
    info!(
        "baked lightmaps: {} applied from {}",
        report.applied,
        path.display()
    );
    commands.entity(ready.entity).insert(report);
}
