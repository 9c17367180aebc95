//! Shipping baked lightmaps: [`BakedLightmapsPlugin`] applies a bake's `manifest.json` to a
//! spawned glTF scene at runtime, with no baking in the loop.
//!
//! Data flow: a scene root entity carries [`ApplyBakedLightmaps`] (the bake's folder, as an asset
//! path) and a `WorldAssetRoot` of the bake's `lightmapped.glb` (which has TEXCOORD_1) → when the
//! scene instance is ready, every manifest entry is matched to the scene's entity of the same
//! `Name` (Bevy names glTF node entities after their nodes), and each mesh entity at or under it
//! gets a `Lightmap` whose image is the entry's KTX2, loaded through the `AssetServer` by Bevy's
//! own KTX2 loader (so with `file_watcher` a rewritten file reloads in place) → lights stop
//! lighting lightmapped diffuse when the manifest's mode baked direct light. Manifests of older
//! bakes (an EXR in `file`, the KTX2 beside it) load the same way.
//!
//! Irradiance volumes: each of the manifest's volumes is spawned under the scene root as a
//! `LightProbe` with an `IrradianceVolume` whose 3D image is the volume's KTX2 (loaded the same
//! way, so it hot-reloads too), at the manifest's transform (the glTF's world space, the root's),
//! lighting what moves through it and not the lightmapped meshes.
//!
//! Light layers: a manifest with per-light layers gives each light it names a
//! [`super::light_layers::BakedLightLayer`], whose weight and colour the lightmaps follow.
//!
//! Checks: an entry whose node is missing, or whose geometry hash differs from the mesh the app
//! loaded (the bake is stale), is reported with a warning; the lightmap is still applied.
//!
//! Hot reload: with `file_watcher`, a rewritten lightmap reloads into the same image; a rewritten
//! manifest (a re-bake whose atlas pages were packed anew, a mesh's lightmap having changed
//! size) moves each entity's `uv_rect` to its entry's new rectangle (the bake writes the
//! manifest last, so for the frames between the pages' reload and the manifest's the meshes
//! show the new pages through the old rectangles). Of the same size,
//! Bevy updates the GPU texture in place and the lightmap shows it. Of a new size it would not:
//! the lightmap slab keeps the texture view it took when the entity was first extracted
//! (extraction skips entities already extracted, bevy#20299). So a reload that changes the size
//! takes the entity's `Lightmap` off for a frame (the entity hidden: drawn without it, Bevy 0.19
//! pairs a stale lightmapped pipeline with the plain bind group, a validation error), puts it back
//! (the renderer allocates it afresh, possibly in another slot), and a frame later re-inserts the
//! `Mesh3d` so the mesh's instance data picks up that slot (without it the mesh sampled another
//! mesh's lightmap — seen in the hot-reload render test).
//!
//! Limits: the manifest is read from the file system under `assets/` (the default asset root).

use bevy::light::{DirectionalLight, PointLight, SpotLight};
use bevy::math::Rect;
use bevy::mesh::{Mesh, Mesh3d, VertexAttributeValues};
use bevy::pbr::Lightmap;
use bevy::prelude::*;
use bevy::world_serialization::WorldInstanceReady;

use crate::io::manifest::{BakeMode, Manifest};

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
    /// Irradiance volumes spawned.
    pub volumes: usize,
    pub missing_nodes: Vec<String>,
    pub stale: Vec<String>,
}

/// On a scene root a manifest was applied to: where the manifest is, when it was last read, and
/// the entities each entry's lightmap went onto (by the entry's node), so a re-bake that moves
/// the entries' rectangles on their pages (a mesh's lightmap changed size, and the pages were
/// packed anew) moves the entities' `uv_rect`s with them.
#[derive(Component, Clone, Debug)]
pub struct AppliedManifest {
    path: std::path::PathBuf,
    folder: String,
    stamp: Option<(std::time::SystemTime, u64, u64)>,
    targets: Vec<(String, Vec<Entity>)>,
}

/// On an entity whose `Lightmap` came from a manifest: the image's size when last seen, to tell a
/// reload that resized it (see the module docs).
#[derive(Component, Clone, Copy, Debug, Default, PartialEq)]
pub struct BakedLightmapSize(pub Option<UVec2>);

/// An entity's `Lightmap` being replaced so the renderer takes the new one (bevy#20299; the
/// baking plugin's re-bakes of a new size use it too). Frame 0: the `Lightmap` comes off and the
/// entity is hidden — drawn without it, Bevy 0.19 pairs the lightmapped pipeline it specialized
/// before with the plain mesh bind group, a wgpu validation error that ends the app. Frame 1:
/// `lightmap` goes on (`None`: none), which the renderer allocates afresh, possibly in another
/// slot. Frame 2: the `Mesh3d` is re-inserted, so the mesh's instance data takes that slot (without
/// it the mesh sampled another mesh's lightmap), and `visibility` comes back.
#[derive(Component)]
pub(crate) struct LightmapSwap {
    lightmap: Option<Lightmap>,
    pub(crate) visibility: Visibility,
    lightmap_inserted: bool,
}

/// Runs the later frames of every [`LightmapSwap`]; the systems that start swaps run after it.
#[derive(SystemSet, Clone, Debug, PartialEq, Eq, Hash)]
pub(crate) struct LightmapSwaps;

/// Registers [`LightmapSwaps`] once, whichever of the two plugins comes first.
pub(crate) struct LightmapSwapPlugin;

impl Plugin for LightmapSwapPlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(Update, advance_lightmap_swaps.in_set(LightmapSwaps));
    }
}

/// Starts replacing the entity's lightmap with `lightmap` (see [`LightmapSwap`]); `visibility` is
/// what the entity shows once done.
pub(crate) fn swap_lightmap(
    entity: &mut EntityCommands,
    lightmap: Option<Lightmap>,
    visibility: Visibility,
) {
    entity.remove::<Lightmap>().insert((
        LightmapSwap {
            lightmap,
            visibility,
            lightmap_inserted: false,
        },
        Visibility::Hidden,
    ));
}

fn advance_lightmap_swaps(
    mut commands: Commands,
    mut swaps: Query<(Entity, &mut LightmapSwap, Option<&Mesh3d>)>,
) {
    for (entity, mut swap, mesh) in &mut swaps {
        let mut e = commands.entity(entity);
        if !swap.lightmap_inserted {
            if let Some(lightmap) = &swap.lightmap {
                e.insert(lightmap.clone());
            }
            swap.lightmap_inserted = true;
        } else {
            if let Some(mesh) = mesh {
                e.insert(mesh.clone());
            }
            e.remove::<LightmapSwap>().insert(swap.visibility);
        }
    }
}

impl Plugin for BakedLightmapsPlugin {
    fn build(&self, app: &mut App) {
        if !app.is_plugin_added::<LightmapSwapPlugin>() {
            app.add_plugins(LightmapSwapPlugin);
        }
        app.register_type::<ApplyBakedLightmaps>()
            .register_type::<AppliedBakedLightmaps>()
            .register_type::<super::light_layers::BakedLightLayer>()
            .add_observer(apply_on_ready)
            .add_systems(
                Update,
                (
                    follow_resizes.after(LightmapSwaps),
                    follow_manifests.after(follow_resizes),
                    super::light_layers::recombine_light_layers,
                ),
            );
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
    names: Query<&Name>,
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
    // Before the read: a rewrite between the two is then seen as a change.
    let stamp = manifest_stamp(&path);
    let manifest = match Manifest::read(&path) {
        Ok(m) => m,
        Err(e) => {
            error!("baked lightmaps: {e}");
            return;
        }
    };
    let descendants: Vec<Entity> = children.iter_descendants(ready.entity).collect();
    let named = |name: &str| named_among(&descendants, &names, name);
    let mut report = AppliedBakedLightmaps::default();
    let mut applied_targets = Vec::with_capacity(manifest.lightmaps.len());
    // Per entry, the image it applied: what a layered bake's weights rewrite.
    let mut applied_images = Vec::with_capacity(manifest.lightmaps.len());
    for entry in &manifest.lightmaps {
        let Some(node) = named(&entry.node) else {
            warn!(
                "baked lightmaps: no node named {:?} in the scene",
                entry.node
            );
            report.missing_nodes.push(entry.node.clone());
            applied_images.push(None);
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
        let (image, uv_rect) = entry_lightmap(&asset_server, &apply.folder, entry);
        applied_images.push(Some(image.clone()));
        applied_targets.push((entry.node.clone(), targets.clone()));
        for target in targets {
            commands.entity(target).insert((
                Lightmap {
                    image: image.clone(),
                    uv_rect,
                    bicubic_sampling: false,
                },
                BakedLightmapSize::default(),
            ));
            report.applied += 1;
        }
    }
    for volume in &manifest.irradiance_volumes {
        // Trilinear between voxels, whatever the app's default sampler (a pixel-art app's
        // nearest one would show the voxels as blocks).
        let voxels = asset_server
            .load_builder()
            .with_settings(|settings: &mut bevy::image::ImageLoaderSettings| {
                settings.sampler = bevy::image::ImageSampler::linear();
            })
            .load(format!("{}/{}", apply.folder, volume.file));
        let transform = Transform {
            translation: Vec3::from_array(volume.translation),
            rotation: Quat::from_array(volume.rotation),
            scale: Vec3::from_array(volume.scale),
        };
        commands.entity(ready.entity).with_child((
            Name::new(volume.name.clone()),
            transform,
            bevy::light::IrradianceVolume {
                voxels,
                intensity: volume.intensity,
                affects_lightmapped_meshes: false,
            },
        ));
        report.volumes += 1;
    }
    super::light_layers::set_up(
        &mut commands,
        ready.entity,
        &manifest,
        &apply.folder,
        applied_images,
        &asset_server,
        &named,
    );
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
    commands.entity(ready.entity).insert((
        report,
        AppliedManifest {
            stamp,
            path,
            folder: apply.folder.clone(),
            targets: applied_targets,
        },
    ));
}

/// The first of `entities` named `name`.
fn named_among(entities: &[Entity], names: &Query<&Name>, name: &str) -> Option<Entity> {
    entities
        .iter()
        .copied()
        .find(|e| names.get(*e).is_ok_and(|n| n.as_str() == name))
}

/// A manifest entry's lightmap image, loaded from the bake's `folder`, and its rectangle. The
/// image is the KTX2 (RGB9E5: a quarter of an EXR's GPU memory): `file`, or in an older
/// manifest `ktx2` beside the EXR in `file`.
fn entry_lightmap(
    asset_server: &AssetServer,
    folder: &str,
    entry: &crate::io::manifest::ManifestEntry,
) -> (Handle<Image>, Rect) {
    let file = entry.ktx2.as_ref().unwrap_or(&entry.file);
    let [x0, y0, x1, y1] = entry.uv_rect;
    (
        asset_server.load(format!("{folder}/{file}")),
        Rect::new(x0, y0, x1, y1),
    )
}

/// What tells one write of a manifest from the next: its modification time, its length and
/// (on Unix) its inode, which each atomic rename of a bake changes even within one clock tick.
fn manifest_stamp(path: &std::path::Path) -> Option<(std::time::SystemTime, u64, u64)> {
    let metadata = std::fs::metadata(path).ok()?;
    #[cfg(unix)]
    let inode = std::os::unix::fs::MetadataExt::ino(&metadata);
    #[cfg(not(unix))]
    let inode = 0;
    Some((metadata.modified().ok()?, metadata.len(), inode))
}

/// The visibility an entity returns to once the swap it may be in is done.
pub(crate) fn visibility_to_keep(
    visibility: Option<&Visibility>,
    swap: Option<&LightmapSwap>,
) -> Visibility {
    swap.map_or_else(|| visibility.copied().unwrap_or_default(), |s| s.visibility)
}

/// A manifest rewritten since it was applied (a re-bake), where the asset server watches files
/// (without `file_watcher` the pages never reload, and moving the rectangles would show other
/// meshes' light): each entity whose entry now names another rectangle or file gets its
/// `Lightmap` anew (the renderer keeps the first one it extracted, bevy#20299), and a layered
/// bake's layers are set up again from the new manifest. Checked once a frame by the file's
/// [`manifest_stamp`].
#[allow(clippy::too_many_arguments)]
fn follow_manifests(
    mut commands: Commands,
    mut roots: Query<(
        Entity,
        &mut AppliedManifest,
        Has<super::light_layers::BakedLayerSet>,
    )>,
    mut lightmaps: Query<(
        Option<&Lightmap>,
        Option<&mut LightmapSwap>,
        Option<&Visibility>,
    )>,
    children: Query<&Children>,
    names: Query<&Name>,
    asset_server: Res<AssetServer>,
) {
    if !asset_server.watching_for_changes() {
        return;
    }
    for (root, mut applied, layered) in &mut roots {
        let stamp = manifest_stamp(&applied.path);
        if stamp.is_none() || stamp == applied.stamp {
            continue;
        }
        applied.stamp = stamp;
        let manifest = match Manifest::read(&applied.path) {
            Ok(m) => m,
            // Half written or broken: tried again when it changes.
            Err(e) => {
                warn!("baked lightmaps: {e}");
                continue;
            }
        };
        let mut images = Vec::with_capacity(manifest.lightmaps.len());
        for entry in &manifest.lightmaps {
            let Some((_, targets)) = applied.targets.iter().find(|(n, _)| *n == entry.node) else {
                images.push(None);
                continue;
            };
            let (image, uv_rect) = entry_lightmap(&asset_server, &applied.folder, entry);
            images.push(Some(image.clone()));
            for &target in targets {
                let Ok((current, swap, visibility)) = lightmaps.get_mut(target) else {
                    continue;
                };
                let new = |bicubic_sampling| Lightmap {
                    image: image.clone(),
                    uv_rect,
                    bicubic_sampling,
                };
                match (current, swap) {
                    // A swap that has not put its lightmap on yet puts the new one on instead.
                    (_, Some(mut swap)) if !swap.lightmap_inserted => {
                        if let Some(pending) = &mut swap.lightmap {
                            *pending = new(pending.bicubic_sampling);
                        }
                    }
                    (Some(current), swap) => {
                        if current.uv_rect == uv_rect && current.image == image {
                            continue;
                        }
                        let keep = visibility_to_keep(visibility, swap.as_deref());
                        let lightmap = new(current.bicubic_sampling);
                        swap_lightmap(&mut commands.entity(target), Some(lightmap), keep);
                    }
                    (None, _) => {}
                }
            }
        }
        // The layers' texels were read from the pages as packed before: read them again.
        if layered {
            commands
                .entity(root)
                .remove::<super::light_layers::BakedLayerSet>();
            let descendants: Vec<Entity> = children.iter_descendants(root).collect();
            let named = |name: &str| named_among(&descendants, &names, name);
            super::light_layers::set_up(
                &mut commands,
                root,
                &manifest,
                &applied.folder,
                images,
                &asset_server,
                &named,
            );
        }
    }
}

/// An entity showing a shipped lightmap, as [`follow_resizes`] reads it.
type ShippedLightmap = (
    Entity,
    &'static Lightmap,
    &'static mut BakedLightmapSize,
    Option<&'static Visibility>,
    Option<&'static LightmapSwap>,
);

/// A reloaded lightmap image of a new size: take the `Lightmap` off for this frame.
fn follow_resizes(
    mut commands: Commands,
    mut events: MessageReader<AssetEvent<Image>>,
    images: Res<Assets<Image>>,
    mut lightmaps: Query<ShippedLightmap>,
) {
    let changed: Vec<AssetId<Image>> = events
        .read()
        .filter_map(|event| match event {
            AssetEvent::Modified { id } | AssetEvent::LoadedWithDependencies { id } => Some(*id),
            _ => None,
        })
        .collect();
    if changed.is_empty() {
        return;
    }
    for (entity, lightmap, mut size, visibility, swap) in &mut lightmaps {
        if !changed.contains(&lightmap.image.id()) {
            continue;
        }
        let Some(image) = images.get(&lightmap.image) else {
            continue;
        };
        let now = image.size();
        if size.0.is_some_and(|before| before != now) {
            swap_lightmap(
                &mut commands.entity(entity),
                Some(lightmap.clone()),
                visibility_to_keep(visibility, swap),
            );
        }
        size.0 = Some(now);
    }
}
