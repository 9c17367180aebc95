//! Per-light layers ([`LightLayers::PerLight`]): each light of the scene — a punctual light, or
//! a mesh instance whose surfaces emit — baked into lightmaps of its own beside the lightmaps of
//! all of them, so a game can dim, recolour or switch off one light at runtime with its bounce
//! light following: the lightmap it shows is Σ_l w_l c_l ⊙ layer_l (weights w, colours c).
//! Lights and emissive nodes a glTF names one group (node extras
//! `{"radiosity": {"layer": NAME}}`) share one layer, NAME: a room's lamps switched as one.
//!
//! Data flow: the scene's sources → [`LayerPlan`] (per emitting surface and punctual light, its
//! layer) → the direct light's per-layer views ([`DirectLight::only_layer`]) → per element and
//! per texel, each layer's direct light → one layered solve ([`crate::core::solver`]: one set of
//! shots, each layer's unshot power moved along the same form factors) → per layer its field,
//! its final gather and its texels → [`BakedLayer`]s; the bake's lightmaps are their sum,
//! texel by texel.
//!
//! Exactness: every choice a texel's light depends on — which texels gather and with how many
//! rays, which rays, which emitter a hit's shadow ray tests, which patch shoots next — is made
//! from all the sources together, never from one layer, and every step after it (the field's
//! interpolation, the gather's mean, dilation) is linear in the light. So the layers at weight 1
//! sum to the single-layer bake to rounding, and weights w give the bake of lights scaled by w
//! up to the form-factor noise of a different order of shots.
//!
//! Cost: one solve (the form factors are shared; each layer adds a multiply-add per receiver a
//! shot reaches); direct light about once in all (each view evaluates its own sources only);
//! the field, the final gather's hemisphere rays and the texels once per layer.
//!
//! Re-bakes by reweighting: a layered bake keeps a [`LayerRecord`] (`light_layers.json`) — a
//! hash of everything in the scene but how bright its lights are, and each layer's sources'
//! brightness. When an edited scene differs only in brightness and colour, each layer by one
//! factor per channel (a lamp dimmed, a window's sky turned orange), [`super::reweigh`] makes
//! its lightmaps as Σ_l k_l ⊙ layer_l with no solve at all (linearity again); anything else —
//! geometry, an albedo, a light moved, a light's colour changed unevenly across the emissive
//! surfaces of one node — needs a bake, and [`scales`] says why.
//!
//! Limits: the irradiance cache ([`GatherScope::Cache`]) places its records where neighbouring
//! gathers agree, and elements that carry direct light ([`DirectLighting::Elements`]) choose
//! their quadrature by the light they receive: both depend on the light, and layers refuse
//! them. A layered bake keeps no solver state (an edit beyond brightness bakes afresh), and its
//! probes and irradiance volumes hold all the lights (a bake with volumes is not reweighed).

use crate::core::image::Wrap;
use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::direct::DirectLight;
use super::irradiance_volume::VolumeBox;
use super::subdivide::Surfaces;
use super::{
    BakeSettings, DirectLighting, GatherScope, InstanceLightmap, LightLayers, lightmap::Lightmap,
};
use crate::io::gltf_import::ImportedScene;
#[cfg(doc)]
use crate::{core::lights::PunctualLight, io::gltf_import::MeshInstance};
use std::collections::HashMap;

/// One layer of a bake: its name, its sources, and per lightmap of the bake (in the order of
/// [`super::Baked::lightmaps`]) the light of those sources alone.
#[derive(Clone, Debug)]
pub struct BakedLayer {
    /// The light's name (a punctual light's, or the emissive node's), unique in the bake.
    pub name: String,
    /// The punctual lights in the layer, by name.
    pub lights: Vec<String>,
    /// The mesh instances whose emission is in the layer, by node name.
    pub emissive_nodes: Vec<String>,
    /// The layer's light as baked; the bake shows it at `scale` (per channel: 1 for a fresh
    /// bake, the brightness change of a reweighed one, [`super::reweigh`]).
    pub lightmaps: Vec<Lightmap>,
    pub scale: DVec3,
}

/// Which layer each source of a bake is in.
pub(crate) struct LayerPlan {
    /// Per layer: name, punctual lights, emissive nodes (the [`BakedLayer`] without lightmaps).
    pub layers: Vec<BakedLayer>,
    /// Per layer, its sources: indices into the scene's lights and instances.
    pub sources: Vec<LayerSources>,
    /// Per radiosity surface, its emission's layer ([`NO_LAYER`] where it emits nothing).
    surface_layer: Vec<u32>,
    /// Per punctual light of the scene, its layer.
    pub light_layers: Vec<u32>,
}

/// The layer of a surface that emits nothing.
const NO_LAYER: u32 = u32::MAX;

impl LayerPlan {
    /// One layer per mesh instance with emitting surfaces (in instance order), then one per
    /// punctual light (in the scene's order), except that the sources of one group
    /// ([`MeshInstance::light_layer`], [`PunctualLight::layer`]: glTF node extras) share the
    /// layer of the first; `None` where `mode` keeps one layer or the scene has no light.
    pub fn new(scene: &ImportedScene, surfaces: &Surfaces, mode: LightLayers) -> Option<Self> {
        if mode == LightLayers::Single {
            return None;
        }
        let mut layers: Vec<BakedLayer> = Vec::new();
        let mut sources: Vec<LayerSources> = Vec::new();
        let mut groups: HashMap<String, u32> = HashMap::new();
        // The layer of a source named `own` in `group`: the group's, or a new one.
        let mut layer_of = |group: Option<&String>, own: &str| -> u32 {
            if let Some(&layer) = group.and_then(|g| groups.get(g)) {
                return layer;
            }
            let layer = layers.len() as u32;
            layers.push(BakedLayer {
                name: group.map_or(own, String::as_str).to_owned(),
                lights: Vec::new(),
                emissive_nodes: Vec::new(),
                lightmaps: Vec::new(),
                scale: DVec3::ONE,
            });
            sources.push(LayerSources {
                lights: Vec::new(),
                instances: Vec::new(),
            });
            if let Some(group) = group {
                groups.insert(group.clone(), layer);
            }
            layer
        };
        let mut emitting: Vec<(usize, u32)> = surfaces
            .scene
            .surfaces
            .iter()
            .zip(&surfaces.sources)
            .enumerate()
            .filter(|(_, (surface, _))| surface.emission != DVec3::ZERO)
            .map(|(index, (_, source))| (source.instance as usize, index as u32))
            .collect();
        emitting.sort_by_key(|&(instance, _)| instance);
        let mut surface_layer = vec![NO_LAYER; surfaces.scene.surfaces.len()];
        let mut instance_layer: HashMap<usize, u32> = HashMap::new();
        let mut members: Vec<(u32, Option<usize>, Option<usize>)> = Vec::new();
        for (instance, surface) in emitting {
            let layer = *instance_layer.entry(instance).or_insert_with(|| {
                let i = &scene.instances[instance];
                let layer = layer_of(i.light_layer.as_ref(), &i.node_name);
                members.push((layer, Some(instance), None));
                layer
            });
            surface_layer[surface as usize] = layer;
        }
        let mut light_layers = Vec::with_capacity(scene.lights.len());
        for (index, light) in scene.lights.iter().enumerate() {
            let layer = layer_of(light.layer.as_ref(), &light.name);
            light_layers.push(layer);
            members.push((layer, None, Some(index)));
        }
        for (layer, instance, light) in members {
            let (l, s) = (&mut layers[layer as usize], &mut sources[layer as usize]);
            if let Some(i) = instance {
                l.emissive_nodes.push(scene.instances[i].node_name.clone());
                s.instances.push(i);
            }
            if let Some(k) = light {
                l.lights.push(scene.lights[k].name.clone());
                s.lights.push(k);
            }
        }
        // Names are the layers' handles in the manifest and the app: one each.
        let mut seen = std::collections::HashSet::new();
        for (index, layer) in layers.iter_mut().enumerate() {
            let mut name = layer.name.clone();
            let mut suffix = index;
            while !seen.insert(name.clone()) {
                name = format!("{}_{suffix}", layer.name);
                suffix += 1;
            }
            layer.name = name;
        }
        (!layers.is_empty()).then_some(Self {
            layers,
            sources,
            surface_layer,
            light_layers,
        })
    }

    /// The layer of surface `surface`'s emission ([`NO_LAYER`] where it emits nothing).
    pub fn surface_layer(&self, surface: u32) -> u32 {
        self.surface_layer[surface as usize]
    }

    /// Puts `direct`'s sources in their layers and returns one view per layer.
    pub fn views<'a>(&self, direct: &mut DirectLight<'a>) -> Vec<DirectLight<'a>> {
        direct.assign_layers(&|s| self.surface_layer(s), self.light_layers.clone());
        (0..self.layers.len() as u32)
            .map(|l| direct.only_layer(l))
            .collect()
    }
}

/// Why `settings` cannot bake layers, if they cannot.
pub(crate) fn refused(settings: &BakeSettings) -> Option<String> {
    if settings.layers == LightLayers::Single {
        return None;
    }
    if settings.final_gather_scope == GatherScope::Cache && settings.final_gather_rays > 0 {
        return Some(
            "per-light layers need a final gather scope other than the irradiance cache: the \
             cache places its records by the light it interpolates, so its layers would not sum \
             to the bake"
                .into(),
        );
    }
    (settings.direct_light == DirectLighting::Elements).then(|| {
        "per-light layers need direct light per texel (direct_light: texels): elements carrying \
         direct light choose their quadrature by the light they receive, so their layers would \
         not sum to the bake"
            .into()
    })
}

/// The bake's lightmaps from its layers' (at scale 1): per lightmap, texel by texel, their sum
/// in layer order.
pub(crate) fn sum_of(layers: &[Vec<InstanceLightmap>]) -> Vec<InstanceLightmap> {
    let mut sum = layers[0].clone();
    for (k, total) in sum.iter_mut().enumerate() {
        total.lightmap.texels = weighted_texels(
            layers.iter().map(|layer| (&layer[k].lightmap, DVec3::ONE)),
            total.lightmap.texels.len(),
        );
    }
    sum
}

/// Per texel, Σ scale ⊙ layer over `parts` (each a layer's lightmap and its factor, in layer
/// order; every lightmap `texels` long).
pub(crate) fn weighted_texels<'a>(
    parts: impl Iterator<Item = (&'a Lightmap, DVec3)>,
    texels: usize,
) -> Vec<DVec3> {
    let mut sum = vec![DVec3::ZERO; texels];
    for (lightmap, scale) in parts {
        for (s, t) in sum.iter_mut().zip(&lightmap.texels) {
            *s += *t * scale;
        }
    }
    sum
}

/// How many layers `mode` makes of `scene` (for the memory estimate, before the scene is cut):
/// its punctual lights and its instances with an emissive material.
pub(crate) fn count(scene: &ImportedScene, mode: LightLayers) -> u64 {
    if mode == LightLayers::Single {
        return 0;
    }
    let emissive = scene
        .instances
        .iter()
        .filter(|i| {
            i.primitives
                .iter()
                .any(|p| scene.material(p.material).emission != DVec3::ZERO)
        })
        .count();
    (emissive + scene.lights.len()) as u64
}

/// One layer's sources: indices into [`ImportedScene::lights`] and [`ImportedScene::instances`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LayerSources {
    pub lights: Vec<usize>,
    pub instances: Vec<usize>,
}

/// What a layered bake keeps to re-bake by reweighting (see the module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LayerRecord {
    /// [`LAYER_RECORD_VERSION`].
    pub version: u32,
    /// The settings the bake was asked for.
    pub settings: BakeSettings,
    /// [`scene_hash`] of the baked scene.
    pub scene_hash: String,
    /// Per layer: its name (the manifest's), its sources and their brightness as baked
    /// ([`brightness`]): a reweigh scales the layers as baked, never an earlier reweigh's.
    pub layers: Vec<RecordedLayer>,
    /// The irradiance volumes the bake baked (they hold all the lights: a bake with any is
    /// baked afresh, with them).
    #[serde(default)]
    pub volumes: Vec<VolumeBox>,
}

/// One layer of a [`LayerRecord`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RecordedLayer {
    pub name: String,
    pub sources: LayerSources,
    pub brightness: Vec<[f64; 3]>,
}

/// The layer record's version: another is not reweighted (a full bake instead).
pub const LAYER_RECORD_VERSION: u32 = 1;

/// Where a layered bake's [`LayerRecord`] is written, beside the manifest.
pub const LAYER_RECORD_FILE: &str = "light_layers.json";

impl LayerRecord {
    /// The record of a bake of `scene` with `settings` whose layers `plan` made.
    pub(crate) fn new(
        scene: &ImportedScene,
        settings: &BakeSettings,
        plan: &LayerPlan,
        volumes: &[VolumeBox],
    ) -> Self {
        Self {
            version: LAYER_RECORD_VERSION,
            volumes: volumes.to_vec(),
            settings: *settings,
            scene_hash: scene_hash(scene),
            layers: plan
                .layers
                .iter()
                .zip(&plan.sources)
                .map(|(layer, sources)| RecordedLayer {
                    name: layer.name.clone(),
                    brightness: brightness(scene, sources),
                    sources: sources.clone(),
                })
                .collect(),
        }
    }
}

/// The brightness of a layer's sources in `scene`, in order: each light's intensity (colour ×
/// intensity), then each instance's emission per primitive that emits.
pub fn brightness(scene: &ImportedScene, sources: &LayerSources) -> Vec<[f64; 3]> {
    let lights = sources
        .lights
        .iter()
        .filter_map(|&l| scene.lights.get(l))
        .map(|l| l.intensity.to_array());
    let emission = sources
        .instances
        .iter()
        .filter_map(|&i| scene.instances.get(i))
        .flat_map(|i| &i.primitives)
        .map(|p| scene.material(p.material).emission)
        .filter(|e| *e != DVec3::ZERO)
        .map(|e| e.to_array());
    lights.chain(emission).collect()
}

/// blake3 (hex) of everything in `scene` a bake depends on but how bright its lights are:
/// every instance's node, transform, geometry, materials and layer group, every texture, and
/// every light but its intensity; of each brightness only which channels are lit.
pub fn scene_hash(scene: &ImportedScene) -> String {
    let mut hasher = blake3::Hasher::new();
    let lit = |v: DVec3| v.to_array().map(|c| c > 0.0);
    for instance in &scene.instances {
        hasher.update(super::geometry_hash(instance).as_bytes());
        hasher.update(instance.node_name.as_bytes());
        for c in instance.world_from_local.to_cols_array() {
            hasher.update(&c.to_le_bytes());
        }
        hasher.update(&[u8::from(instance.occluder_only)]);
        hasher.update(format!("{:?}", instance.light_layer).as_bytes());
        for p in &instance.primitives {
            hasher.update(format!("{:?}", p.material).as_bytes());
            for uvs in [&p.uv0, &p.uv1] {
                hasher.update(&[u8::from(uvs.is_some())]);
                for uv in uvs.iter().flatten().flatten() {
                    hasher.update(&uv.to_le_bytes());
                }
            }
        }
    }
    for m in &scene.materials {
        let unlit = crate::io::gltf_import::Material {
            emission: DVec3::ZERO,
            emissive_factor: [0.0; 3],
            emissive_strength: 0.0,
            ..m.clone()
        };
        hasher.update(format!("{unlit:?}|{:?}", lit(m.emission)).as_bytes());
    }
    for t in &scene.textures {
        hasher.update(&t.width.to_le_bytes());
        hasher.update(&t.height.to_le_bytes());
        for wrap in t.wrap {
            hasher.update(&[wrap.code()]);
            if let Wrap::ClampToBorder(colour) = wrap {
                for c in colour.to_array() {
                    hasher.update(&c.to_le_bytes());
                }
            }
        }
        for texel in &t.texels {
            for c in texel.to_array() {
                hasher.update(&c.to_le_bytes());
            }
        }
    }
    for light in &scene.lights {
        hasher.update(
            format!(
                "{}|{:?}|{:?}|{:?}",
                light.name,
                light.kind,
                lit(light.intensity),
                light.layer
            )
            .as_bytes(),
        );
    }
    hasher.finalize().to_hex().to_string()
}

/// Per layer of `record`, the factor per channel that takes its light to `scene`'s, where
/// `scene` is the recorded one but for brightness and each layer's sources scale by one factor
/// per channel; otherwise why a bake is needed.
pub fn scales(record: &LayerRecord, scene: &ImportedScene) -> Result<Vec<DVec3>, String> {
    if record.version != LAYER_RECORD_VERSION {
        return Err(format!(
            "the layer record is version {}, this baker reads {LAYER_RECORD_VERSION}: a full bake",
            record.version
        ));
    }
    if !record.volumes.is_empty() {
        return Err(
            "the bake has irradiance volumes, which hold all the lights together: a full bake"
                .into(),
        );
    }
    if scene_hash(scene) != record.scene_hash {
        return Err(
            "the scene changed in more than its lights' brightness (geometry, materials, or a \
             light moved or added): a full bake"
                .into(),
        );
    }
    record
        .layers
        .iter()
        .map(|layer| {
            let now = brightness(scene, &layer.sources);
            if now.len() != layer.brightness.len() {
                return Err(format!(
                    "layer {:?} has other sources: a full bake",
                    layer.name
                ));
            }
            let mut scale = DVec3::ONE;
            for c in 0..3 {
                // The channel's factor from its brightest source; every source must agree.
                let (old, new) = layer
                    .brightness
                    .iter()
                    .zip(&now)
                    .map(|(o, n)| (o[c], n[c]))
                    .fold(
                        (0.0f64, 0.0f64),
                        |best, p| if p.0 > best.0 { p } else { best },
                    );
                scale[c] = if old > 0.0 { new / old } else { 1.0 };
                let agree = layer.brightness.iter().zip(&now).all(|(o, n)| {
                    (n[c] - scale[c] * o[c]).abs() <= 1e-9 * n[c].abs().max(scale[c] * o[c])
                });
                if !agree {
                    return Err(format!(
                        "layer {:?}'s sources changed brightness by different factors: a full bake",
                        layer.name
                    ));
                }
            }
            Ok(scale)
        })
        .collect()
}
