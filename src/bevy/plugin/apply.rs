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
            let c = if c.is_finite() {
                c.clamp(0.0, 65504.0)
            } else {
                0.0
            };
            data.extend_from_slice(&half::f16::from_f64(c).to_le_bytes());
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
    /// bevy#20299).
    fn show(&mut self, entities: &[Entity], lightmaps: &[InstanceLightmap], new_meshes: bool) {
        for lm in lightmaps {
            let entity = entities[lm.instance];
            let Ok((mesh3d, existing, visibility, pending)) = self.targets.get(entity) else {
                continue;
            };
            let visible = visibility_after_swaps(visibility, pending);
            let image = lightmap_image(&lm.lightmap);
            let same_size = existing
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
            } else {
                let lightmap = Lightmap {
                    image: self.images.add(image),
                    uv_rect: Rect::new(0.0, 0.0, 1.0, 1.0),
                    bicubic_sampling: false,
                };
                let mut e = self.commands.entity(entity);
                if existing.is_some() {
                    swap_lightmap(&mut e, Some(lightmap), visible);
                } else {
                    // A preview's lightmap may still be swapping in: this one supersedes it.
                    e.remove::<LightmapSwap>().insert((lightmap, visible));
                }
            }
        }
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
                Ok((_, l, visibility, swap)) => {
                    (l.cloned(), visibility_after_swaps(visibility, swap))
                }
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
    shows.show(&entities, &baked.lightmaps, before.is_none());
    shows.set_realtime_diffuse(mode);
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

/// The visibility an entity returns to once a running swap is done (or has now).
fn visibility_after_swaps(
    visibility: Option<&Visibility>,
    swap: Option<&LightmapSwap>,
) -> Visibility {
    swap.map_or_else(|| visibility.copied().unwrap_or_default(), |s| s.visibility)
}
