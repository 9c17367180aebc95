//! The bake's lightmaps into Bevy: each entity gets a mesh with `ATTRIBUTE_UV_1` and a
//! `Lightmap` whose image holds irradiance / π, previews are written into those images in place,
//! and what the app showed before is kept to put back when a bake fails or is cancelled; a
//! finished bake's irradiance volumes go onto their entities as `IrradianceVolume`s.

use super::*;

/// The lightmap as an `Rgba16Float` image (filterable everywhere), values clamped to half range.
pub fn lightmap_image(lightmap: &crate::bake::lightmap::Lightmap) -> Image {
    let mut data = Vec::with_capacity(lightmap.texels.len() * 8);
    for t in &lightmap.texels {
        for c in [t.x, t.y, t.z, 1.0] {
            data.extend_from_slice(&crate::io::output::half_clamped(c).to_le_bytes());
        }
    }
    Image::new(
        Extent3d {
            width: lightmap.width,
            height: lightmap.height,
            depth_or_array_layers: 1,
        },
        TextureDimension::D2,
        data,
        TextureFormat::Rgba16Float,
        RenderAssetUsages::default(),
    )
}

/// An irradiance volume's voxels as the 3D `Rgb9e5Ufloat` image Bevy's `IrradianceVolume`
/// samples (Rx × 2Ry × 3Rz, [`crate::bake::BakedVolume::texture`]): the format of the KTX2
/// files a bake writes, filterable everywhere.
pub fn volume_image(volume: &crate::bake::BakedVolume) -> Image {
    let (size, texels) = volume.texture();
    let mut data = Vec::with_capacity(texels.len() * 4);
    for t in &texels {
        data.extend_from_slice(&crate::io::ktx2::encode_rgb9e5(*t).to_le_bytes());
    }
    let mut image = Image::new(
        Extent3d {
            width: size.x,
            height: size.y,
            depth_or_array_layers: size.z,
        },
        TextureDimension::D3,
        data,
        TextureFormat::Rgb9e5Ufloat,
        RenderAssetUsages::default(),
    );
    // Trilinear between voxels, whatever the app's default sampler.
    image.sampler = bevy::image::ImageSampler::linear();
    image
}

/// The mesh re-indexed by the unwrap (vertices split along chart seams: each output vertex
/// copies input vertex `xref`), with `ATTRIBUTE_UV_1`.
pub fn mesh_with_uv1(mesh: &Mesh, unwrapped: &crate::bake::UnwrappedPrimitive) -> Mesh {
    let mut out = Mesh::new(mesh.primitive_topology(), mesh.asset_usage);
    for (attribute, values) in mesh.attributes() {
        if attribute.id == Mesh::ATTRIBUTE_UV_1.id {
            continue;
        }
        out.insert_attribute(*attribute, remap(values, &unwrapped.xref));
    }
    // Bevy 0.19's pbr_fragment.wgsl reads `uv` whenever the mesh has UV_1 (VERTEX_UVS_B) but
    // declares it only with UV_0: a mesh with UV_1 and no UV_0 fails to compile its shader.
    if mesh.attribute(Mesh::ATTRIBUTE_UV_0).is_none() {
        out.insert_attribute(Mesh::ATTRIBUTE_UV_0, unwrapped.uv1.clone());
    }
    out.insert_attribute(Mesh::ATTRIBUTE_UV_1, unwrapped.uv1.clone());
    out.insert_indices(Indices::U32(unwrapped.indices.clone()));
    out
}

fn remap(values: &VertexAttributeValues, xref: &[u32]) -> VertexAttributeValues {
    use VertexAttributeValues as V;
    macro_rules! pick {
        ($($variant:ident),*) => {
            match values {
                $(V::$variant(v) => V::$variant(xref.iter().map(|&i| v[i as usize]).collect()),)*
            }
        };
    }
    pick!(
        Float32,
        Sint32,
        Uint32,
        Float32x2,
        Sint32x2,
        Uint32x2,
        Float32x3,
        Sint32x3,
        Uint32x3,
        Float32x4,
        Sint32x4,
        Uint32x4,
        Sint16x2,
        Snorm16x2,
        Uint16x2,
        Unorm16x2,
        Sint16x4,
        Snorm16x4,
        Uint16x4,
        Unorm16x4,
        Sint8x2,
        Snorm8x2,
        Uint8x2,
        Unorm8x2,
        Sint8x4,
        Snorm8x4,
        Uint8x4,
        Unorm8x4,
        Uint8,
        Sint8,
        Unorm8,
        Snorm8,
        Uint16,
        Sint16,
        Unorm16,
        Snorm16,
        Float16,
        Float16x2,
        Float16x4,
        Float64,
        Float64x2,
        Float64x3,
        Float64x4,
        Unorm10_10_10_2,
        Unorm8x4Bgra
    )
}

/// A baked entity as `poll_bake` sees it: mesh, lightmap, visibility, pending lightmap change.
type ShowTarget = (
    &'static Mesh3d,
    Option<&'static Lightmap>,
    Option<&'static Visibility>,
    Option<&'static LightmapSwap>,
);

/// What `poll_bake` changes in the world.
#[derive(bevy::ecs::system::SystemParam)]
pub(super) struct Shows<'w, 's> {
    commands: Commands<'w, 's>,
    images: ResMut<'w, Assets<Image>>,
    meshes: ResMut<'w, Assets<Mesh>>,
    targets: Query<'w, 's, ShowTarget>,
    points: Query<'w, 's, (Entity, &'static mut PointLight)>,
    spots: Query<'w, 's, (Entity, &'static mut SpotLight)>,
    suns: Query<'w, 's, (Entity, &'static mut DirectionalLight)>,
}

impl Shows<'_, '_> {
    /// What the app shows now for `entities`, with copies of the lightmaps' images.
    fn snapshot(&self, entities: &[Entity]) -> Shown {
        let meshes = entities
            .iter()
            .filter_map(|&entity| {
                let (mesh, lightmap, _, _) = self.targets.get(entity).ok()?;
                let lightmap = lightmap.map(|l| (l.clone(), self.images.get(&l.image).cloned()));
                Some(ShownMesh {
                    entity,
                    mesh: mesh.0.clone(),
                    lightmap,
                })
            })
            .collect();
        let lights = self
            .points
            .iter()
            .map(|(e, l)| (e, l.affects_lightmapped_mesh_diffuse))
            .chain(
                self.spots
                    .iter()
                    .map(|(e, l)| (e, l.affects_lightmapped_mesh_diffuse)),
            )
            .chain(
                self.suns
                    .iter()
                    .map(|(e, l)| (e, l.affects_lightmapped_mesh_diffuse)),
            )
            .collect();
        Shown { meshes, lights }
    }

    /// Shows `lightmaps` on `entities`: with `new_meshes`, each gets a mesh with UV_1 made from
    /// its current mesh (only once per bake: the unwrap refers to the mesh the bake read), then
    /// the lightmap, in place when an image of the same size is there (see the module docs on
    /// bevy#20299). Per lightmap, the image it went into (`None`: its entity is gone, or its
    /// mesh not loaded).
    fn show(
        &mut self,
        entities: &[Entity],
        lightmaps: &[InstanceLightmap],
        new_meshes: bool,
    ) -> Vec<Option<Handle<Image>>> {
        let mut shown = Vec::with_capacity(lightmaps.len());
        for lm in lightmaps {
            shown.push(None);
            let entity = entities[lm.instance];
            let Ok((mesh3d, existing, visibility, pending)) = self.targets.get(entity) else {
                continue;
            };
            let visible = visibility_to_keep(visibility, pending);
            let image = lightmap_image(&lm.lightmap);
            // In place only into an image of its own (not a shipped atlas page another
            // plugin put on it, which other meshes share).
            let same_size = existing
                .filter(|l| l.uv_rect == Rect::new(0.0, 0.0, 1.0, 1.0))
                .and_then(|l| self.images.get(&l.image))
                .is_some_and(|i| i.width() == image.width() && i.height() == image.height());
            if new_meshes {
                let Some(source) = self.meshes.get(&mesh3d.0) else {
                    continue;
                };
                let mesh = mesh_with_uv1(source, &lm.primitives[0]);
                let handle = self.meshes.add(mesh);
                self.commands.entity(entity).insert(Mesh3d(handle));
            }
            if same_size {
                let existing = existing.expect("checked above");
                let _ = self.images.insert(existing.image.id(), image);
                *shown.last_mut().expect("pushed above") = Some(existing.image.clone());
            } else {
                let lightmap = Lightmap {
                    image: self.images.add(image),
                    uv_rect: Rect::new(0.0, 0.0, 1.0, 1.0),
                    bicubic_sampling: false,
                };
                *shown.last_mut().expect("pushed above") = Some(lightmap.image.clone());
                let mut e = self.commands.entity(entity);
                if existing.is_some() {
                    swap_lightmap(&mut e, Some(lightmap), visible);
                } else {
                    // A preview's lightmap may still be swapping in: this one supersedes it.
                    e.remove::<LightmapSwap>().insert((lightmap, visible));
                }
            }
        }
        shown
    }

    /// With direct light baked in, realtime lights must not add it again to lightmapped diffuse.
    fn set_realtime_diffuse(&mut self, mode: BakeMode) {
        let realtime_diffuse = mode == BakeMode::Indirect;
        for (_, mut l) in &mut self.points {
            l.affects_lightmapped_mesh_diffuse = realtime_diffuse;
        }
        for (_, mut l) in &mut self.spots {
            l.affects_lightmapped_mesh_diffuse = realtime_diffuse;
        }
        for (_, mut l) in &mut self.suns {
            l.affects_lightmapped_mesh_diffuse = realtime_diffuse;
        }
    }

    /// Puts back what a snapshot holds.
    fn restore(&mut self, shown: Shown) {
        for ShownMesh {
            entity,
            mesh,
            lightmap,
        } in shown.meshes
        {
            let (current, visible) = match self.targets.get(entity) {
                Ok((_, l, visibility, swap)) => (l.cloned(), visibility_to_keep(visibility, swap)),
                Err(_) => (None, Visibility::default()),
            };
            let mut e = self.commands.entity(entity);
            e.insert(Mesh3d(mesh));
            match (lightmap, current) {
                (Some((lightmap, image)), Some(current)) if current.image == lightmap.image => {
                    if let Some(image) = image {
                        let _ = self.images.insert(lightmap.image.id(), image);
                    }
                }
                (Some((lightmap, image)), _) => {
                    if let Some(image) = image {
                        let _ = self.images.insert(lightmap.image.id(), image);
                    }
                    swap_lightmap(&mut e, Some(lightmap), visible);
                }
                (None, Some(_)) => swap_lightmap(&mut e, None, visible),
                (None, None) => {}
            }
        }
        for (entity, flag) in shown.lights {
            if let Ok((_, mut l)) = self.points.get_mut(entity) {
                l.affects_lightmapped_mesh_diffuse = flag;
            } else if let Ok((_, mut l)) = self.spots.get_mut(entity) {
                l.affects_lightmapped_mesh_diffuse = flag;
            } else if let Ok((_, mut l)) = self.suns.get_mut(entity) {
                l.affects_lightmapped_mesh_diffuse = flag;
            }
        }
    }
}

pub(super) fn poll_bake(
    running: Option<ResMut<RunningBake>>,
    mut status: ResMut<BakeStatus>,
    mut last: ResMut<LastBake>,
    mut shows: Shows,
) {
    let Some(mut running) = running else {
        return;
    };
    {
        let progress = running.progress.lock().expect("progress lock");
        status.phase = progress.0.clone();
        status.shots = progress.1;
        status.unshot_fraction = progress.2;
    }
    let preview = running.preview.lock().expect("preview lock").take();
    if let Some(lightmaps) = preview {
        let first = running.before.is_none();
        if first {
            running.before = Some(shows.snapshot(&running.entities));
        }
        shows.show(&running.entities, &lightmaps, first);
        shows.set_realtime_diffuse(running.mode);
        status.previews += 1;
    }
    if !running.task.as_ref().is_some_and(|t| t.is_finished()) {
        return;
    }
    let result = match running.task.take().map(std::thread::JoinHandle::join) {
        Some(Ok(result)) => result,
        _ => Err("the bake thread panicked".to_string()),
    };
    let entities = std::mem::take(&mut running.entities);
    let volume_entities = std::mem::take(&mut running.volume_entities);
    let (mode, before) = (running.mode, running.before.take());
    let sources = std::mem::take(&mut running.sources);
    let light_entities = std::mem::take(&mut running.light_entities);
    shows.commands.remove_resource::<RunningBake>();
    status.running = false;
    status.phase.clear();
    let (_, mut baked) = match result {
        Ok(done) => done,
        Err(message) => {
            if let Some(before) = before {
                shows.restore(before);
            }
            warn!("radiosity: bake failed or cancelled ({message}); previous lightmaps kept");
            status.message = message;
            return;
        }
    };
    let images = shows.show(&entities, &baked.lightmaps, before.is_none());
    shows.set_realtime_diffuse(mode);
    match InAppLightLayers::of(&baked, images, &entities, &light_entities) {
        Some((layers, sources)) => {
            for source in sources {
                if let Ok(mut e) = shows.commands.get_entity(source) {
                    e.insert_if_new(crate::bevy::light_layers::BakedLightLayer::default());
                }
            }
            shows.commands.insert_resource(layers);
        }
        None => shows.commands.remove_resource::<InAppLightLayers>(),
    }
    for (entity, volume) in volume_entities.iter().zip(&baked.volumes) {
        let voxels = shows.images.add(volume_image(volume));
        if let Ok(mut e) = shows.commands.get_entity(*entity) {
            e.insert(bevy::light::IrradianceVolume {
                voxels,
                intensity: 1.0,
                affects_lightmapped_meshes: false,
            });
        }
    }
    status.completed += 1;
    status.resumed = baked.report.resumed_from_state;
    status.message = format!(
        "baked {} lightmaps: {} shots, unshot {:.1e}, {:.2} s solve{}",
        baked.lightmaps.len(),
        baked.report.shots,
        baked.report.unshot_fraction,
        baked.report.seconds.solve,
        if status.resumed {
            " (resumed from the last bake)"
        } else {
            ""
        }
    );
    *last = LastBake {
        state: baked.state.take(),
        sources: Some(sources),
        entities: entities.clone(),
    };
    info!("radiosity: {}", status.message);
}

/// One layer's linear RGB texels, per lightmap.
type LayerTexels = Vec<Vec<[f32; 3]>>;

/// The last in-app bake's light layers (with [`RadiositySettings::layers`] per light): each
/// layer's lightmaps, kept on the CPU, and the images the app shows, which
/// [`recombine_in_app_layers`] rewrites as Σ weight × colour ⊙ layer when a
/// [`BakedLightLayer`](crate::bevy::light_layers::BakedLightLayer) changes.
#[derive(Resource)]
pub struct InAppLightLayers {
    /// Per layer: the entity whose `BakedLightLayer` weighs it (its first light, else its first
    /// emissive mesh; `None`: its sources are gone) and its linear RGB texels per lightmap.
    layers: Vec<(Option<Entity>, LayerTexels)>,
    /// Per layer, what the bake's lightmaps hold of it ([`crate::bake::layers::BakedLayer::scale`]).
    scales: Vec<[f32; 3]>,
    /// Per lightmap, the image the app shows it in.
    targets: Vec<Option<Handle<Image>>>,
    /// The factors last shown, per layer.
    shown: Vec<[f32; 3]>,
}

impl InAppLightLayers {
    /// The layers of `baked` (none without), shown in `targets`, with the entities that weigh
    /// them (the bake's instances are `entities`, its lights `lights`, in the bake's order).
    fn of(
        baked: &Baked,
        targets: Vec<Option<Handle<Image>>>,
        entities: &[Entity],
        lights: &[Entity],
    ) -> Option<(Self, Vec<Entity>)> {
        let record = baked.layer_record.as_ref()?;
        if baked.layers.is_empty() || record.layers.len() != baked.layers.len() {
            return None;
        }
        let mut sources = Vec::new();
        let layers = baked
            .layers
            .iter()
            .zip(&record.layers)
            .map(|(layer, recorded)| {
                // As the shipping runtime: the first light, else the first emissive mesh.
                let source = recorded
                    .sources
                    .lights
                    .iter()
                    .filter_map(|&i| lights.get(i))
                    .chain(
                        recorded
                            .sources
                            .instances
                            .iter()
                            .filter_map(|&i| entities.get(i)),
                    )
                    .next()
                    .copied();
                sources.extend(source);
                let texels = layer
                    .lightmaps
                    .iter()
                    .map(|m| m.texels.iter().map(|t| t.as_vec3().to_array()).collect())
                    .collect();
                (source, texels)
            })
            .collect();
        let scales: Vec<[f32; 3]> = baked
            .layers
            .iter()
            .map(|l| l.scale.as_vec3().to_array())
            .collect();
        Some((
            Self {
                layers,
                targets,
                shown: scales.clone(),
                scales,
            },
            sources,
        ))
    }

    /// The layers' count.
    pub fn len(&self) -> usize {
        self.layers.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.layers.is_empty()
    }
}

/// Rewrites the in-app lightmaps where a layer's weight or colour changed (not while a bake
/// runs: its previews own the images then).
pub(super) fn recombine_in_app_layers(
    layers: Option<ResMut<InAppLightLayers>>,
    running: Option<Res<RunningBake>>,
    weights: Query<&crate::bevy::light_layers::BakedLightLayer>,
    mut images: ResMut<Assets<Image>>,
) {
    let (Some(mut layers), None) = (layers, running) else {
        return;
    };
    let wanted: Vec<[f32; 3]> = layers
        .layers
        .iter()
        .zip(&layers.scales)
        .map(|((source, _), scale)| {
            let weight = source
                .and_then(|e| weights.get(e).ok())
                .map_or([1.0; 3], |w| w.scale());
            [0, 1, 2].map(|c| weight[c] * scale[c])
        })
        .collect();
    if wanted == layers.shown {
        return;
    }
    for (k, target) in layers.targets.iter().enumerate() {
        let Some(mut image) = target.as_ref().and_then(|t| images.get_mut(t)) else {
            continue;
        };
        let Some(data) = image.data.as_mut() else {
            continue;
        };
        let parts: Vec<&[[f32; 3]]> = layers
            .layers
            .iter()
            .filter_map(|(_, maps)| maps.get(k).map(Vec::as_slice))
            .collect();
        if parts.len() != wanted.len() || parts.iter().any(|p| p.len() * 8 != data.len()) {
            continue;
        }
        weighted_sum_rgba16f(&parts, &wanted, data);
    }
    layers.shown = wanted;
}

/// `out` (`Rgba16Float` texels, little-endian) = Σ_l weights_l ⊙ parts_l per texel, alpha 1:
/// the in-app bake's lightmap images, which hold half floats where the shipped ones hold
/// RGB9E5 ([`crate::io::rgb9e5::weighted_sum`]). Values are clamped to the half range.
pub(super) fn weighted_sum_rgba16f(parts: &[&[[f32; 3]]], weights: &[[f32; 3]], out: &mut [u8]) {
    let one = half::f16::ONE.to_le_bytes();
    for (t, texel) in out.chunks_exact_mut(8).enumerate() {
        let mut sum = [0.0f32; 3];
        for (part, w) in parts.iter().zip(weights) {
            for c in 0..3 {
                sum[c] += w[c] * part[t][c];
            }
        }
        for c in 0..3 {
            let v = crate::io::output::half_clamped(sum[c] as f64);
            texel[2 * c..2 * c + 2].copy_from_slice(&v.to_le_bytes());
        }
        texel[6..8].copy_from_slice(&one);
    }
}
