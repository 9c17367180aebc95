//! Light layers at runtime: a bake with per-light layers (`radiosity bake --layers per-light`)
//! ships each light's share of every lightmap beside the lightmaps themselves, and the game
//! shows Σ_l weight_l × colour_l ⊙ layer_l — dim a lamp, flicker a torch, switch a room's
//! lights off, and its baked bounce light follows.
//!
//! Data flow: [`super::runtime::BakedLightmapsPlugin`] applies a layered manifest → every
//! light (by its `Name`, the glTF node's) and emissive node a layer names gets a
//! [`BakedLightLayer`] (weight 1, white: the shipped lightmaps as baked), and the scene root a
//! [`BakedLayerSet`] with the layers' KTX2 images, loaded for the CPU only → when a weight or
//! colour changes, each lightmap image (an atlas page, once however many meshes share it) is
//! rewritten in place with the weighted sum
//! ([`crate::io::rgb9e5::weighted_sum`]), which Bevy uploads as it does a hot reload of the
//! same size.
//!
//! Cost: one pass over the layers' texels per change, on the CPU (the furnished room's 26
//! lightmaps and three layers: see docs/bevy.md); nothing while the weights hold.
//!
//! Limits: a layer of several sources (a glTF group) has its [`BakedLightLayer`] on the first
//! of them, in the manifest's order; the realtime light itself is the game's to change (in `full` mode it does not light
//! lightmapped surfaces; moving objects still see it); two scene roots of one bake share its
//! lightmap images, and so their weights.

use bevy::prelude::*;

use crate::io::manifest::Manifest;
use crate::io::rgb9e5::weighted_sum;

/// On a light or emissive node whose light a layered bake keeps in its own layer (on the first
/// of a group's): how much of that layer the lightmaps show, `weight` × `colour` per channel.
#[derive(Component, Reflect, Clone, Copy, Debug, PartialEq)]
#[reflect(Component)]
pub struct BakedLightLayer {
    pub weight: f32,
    pub colour: LinearRgba,
}

impl Default for BakedLightLayer {
    /// The layer as baked.
    fn default() -> Self {
        Self {
            weight: 1.0,
            colour: LinearRgba::WHITE,
        }
    }
}

impl BakedLightLayer {
    /// The per-channel factor the layer is shown at.
    pub fn scale(&self) -> [f32; 3] {
        let c = self.colour;
        [c.red, c.green, c.blue].map(|c| c * self.weight)
    }
}

/// On a scene root whose manifest has light layers: each layer's sources and images, the
/// lightmap images they sum into, and the factors last shown.
#[derive(Component, Debug)]
pub struct BakedLayerSet {
    layers: Vec<LayerImages>,
    /// The lightmap images the manifest's entries applied, each once (entries share an atlas
    /// page's).
    targets: Vec<Handle<Image>>,
    /// Per layer and target, its texels (RGB9E5), once every layer image has loaded.
    texels: Option<Vec<Vec<Vec<u32>>>>,
    shown: Vec<[f32; 3]>,
}

#[derive(Debug)]
struct LayerImages {
    name: String,
    /// The entities that carry its [`BakedLightLayer`].
    entities: Vec<Entity>,
    images: Vec<Handle<Image>>,
    /// What the bake's lightmaps hold of it ([`crate::io::manifest::ManifestLayer::scale`]).
    scale: [f32; 3],
}

impl BakedLayerSet {
    /// The layers' names, in the manifest's order.
    pub fn layer_names(&self) -> impl Iterator<Item = &str> {
        self.layers.iter().map(|l| l.name.as_str())
    }
}

/// Sets up `manifest`'s layers on `root` (see the module docs): `targets` are the images the
/// manifest's entries applied, `named` finds an entity under the root by name.
pub(crate) fn set_up(
    commands: &mut Commands,
    root: Entity,
    manifest: &Manifest,
    folder: &str,
    targets: Vec<Option<Handle<Image>>>,
    asset_server: &AssetServer,
    named: &dyn Fn(&str) -> Option<Entity>,
) {
    if manifest.layers.is_empty() {
        return;
    }
    if let Some(layer) = manifest
        .layers
        .iter()
        .find(|l| l.files.len() != manifest.lightmaps.len())
    {
        warn!(
            "baked lightmaps: layer {:?} has {} files for {} lightmaps: layers not shown",
            layer.name,
            layer.files.len(),
            manifest.lightmaps.len()
        );
        return;
    }
    // Each applied image once, with the first entry that applied it: its layer files are the
    // layers' pages of that image.
    let mut images_of: Vec<(usize, Handle<Image>)> = Vec::new();
    for (k, target) in targets.into_iter().enumerate() {
        if let Some(target) = target
            && !images_of.iter().any(|(_, h)| *h == target)
        {
            images_of.push((k, target));
        }
    }
    let layers: Vec<LayerImages> = manifest
        .layers
        .iter()
        .map(|layer| {
            let entities: Vec<Entity> = layer
                .lights
                .iter()
                .chain(&layer.emissive_nodes)
                .filter_map(|name| {
                    let found = named(name);
                    if found.is_none() {
                        warn!(
                            "baked lightmaps: layer {:?}'s source {name:?} is not in the scene: \
                             the layer keeps weight 1",
                            layer.name
                        );
                    }
                    found
                })
                .collect();
            // One handle per layer: a group's weight is on its first source.
            if let Some(first) = entities.first() {
                commands
                    .entity(*first)
                    .insert_if_new(BakedLightLayer::default());
            }
            // For the CPU only: the GPU never samples a layer.
            let images = images_of
                .iter()
                .map(|(k, _)| &layer.files[*k])
                .map(|file| {
                    asset_server
                        .load_builder()
                        .with_settings(|settings: &mut bevy::image::ImageLoaderSettings| {
                            settings.asset_usage = bevy::asset::RenderAssetUsages::MAIN_WORLD;
                        })
                        .load(format!("{folder}/{file}"))
                })
                .collect();
            LayerImages {
                name: layer.name.clone(),
                entities,
                images,
                scale: layer.scale,
            }
        })
        .collect();
    let shown = layers.iter().map(|l| l.scale).collect();
    commands.entity(root).insert(BakedLayerSet {
        layers,
        targets: images_of.into_iter().map(|(_, h)| h).collect(),
        texels: None,
        shown,
    });
}

/// The RGB9E5 texels of a loaded layer image.
fn rgb9e5_texels(image: &Image) -> Option<Vec<u32>> {
    if image.texture_descriptor.format != bevy::render::render_resource::TextureFormat::Rgb9e5Ufloat
    {
        return None;
    }
    let data = image.data.as_ref()?;
    Some(
        data.chunks_exact(4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect(),
    )
}

/// Rewrites a layered bake's lightmaps where a layer's weight or colour changed.
pub(crate) fn recombine_light_layers(
    mut sets: Query<&mut BakedLayerSet>,
    weights: Query<&BakedLightLayer>,
    mut images: ResMut<Assets<Image>>,
    asset_server: Res<AssetServer>,
) {
    let failed = |id: AssetId<Image>| {
        matches!(
            asset_server.load_state(id),
            bevy::asset::LoadState::Failed(_)
        )
    };
    for mut set in &mut sets {
        let wanted: Vec<[f32; 3]> = set
            .layers
            .iter()
            .map(|layer| {
                let weight = layer
                    .entities
                    .first()
                    .and_then(|e| weights.get(*e).ok())
                    .map_or([1.0; 3], BakedLightLayer::scale);
                [0, 1, 2].map(|c| weight[c] * layer.scale[c])
            })
            .collect();
        if wanted == set.shown {
            continue;
        }
        if set.texels.is_none() {
            if set
                .layers
                .iter()
                .flat_map(|l| &l.images)
                .any(|h| failed(h.id()))
            {
                warn!("baked lightmaps: a light layer's image failed to load: weights not shown");
                set.shown = wanted;
                continue;
            }
            let loaded: Option<Vec<Vec<Vec<u32>>>> = set
                .layers
                .iter()
                .map(|layer| {
                    layer
                        .images
                        .iter()
                        .map(|h| images.get(h).and_then(rgb9e5_texels))
                        .collect()
                })
                .collect();
            let Some(loaded) = loaded else {
                // Still loading; or loaded in another format than the bake writes.
                let foreign = set.layers.iter().flat_map(|l| &l.images).any(|h| {
                    images
                        .get(h)
                        .is_some_and(|image| rgb9e5_texels(image).is_none())
                });
                if foreign {
                    warn!(
                        "baked lightmaps: a light layer's image is not RGB9E5: weights not shown"
                    );
                    set.shown = wanted;
                }
                continue;
            };
            set.texels = Some(loaded);
            // The texels are kept; the images need not be.
            for layer in &mut set.layers {
                layer.images.clear();
            }
        }
        let texels = set.texels.as_ref().expect("loaded above");
        let mut done = true;
        for (k, target) in set.targets.iter().enumerate() {
            let Some(parts) = texels
                .iter()
                .map(|layer| layer.get(k).map(Vec::as_slice))
                .collect::<Option<Vec<&[u32]>>>()
            else {
                warn!("baked lightmaps: a light layer has no file for lightmap {k}: not shown");
                continue;
            };
            // A lightmap that failed to load is not waited for.
            if failed(target.id()) {
                continue;
            }
            let Some(mut image) = images.get_mut(target) else {
                done = false;
                continue;
            };
            let Some(data) = image.data.as_mut() else {
                done = false;
                continue;
            };
            if parts.iter().any(|p| p.len() * 4 != data.len()) {
                warn!("baked lightmaps: a layer's size differs from its lightmap's: not shown");
                continue;
            }
            weighted_sum(&parts, &wanted, data);
        }
        if done {
            set.shown = wanted;
        }
    }
}
