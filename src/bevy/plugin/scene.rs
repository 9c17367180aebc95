//! Bevy's world as the bake's scene: meshes as triangle primitives under their transforms,
//! `StandardMaterial`s as albedo and emission, and Bevy's lights in glTF's units — the one path
//! from Bevy to the bake, so the in-app bake and `radiosity bake` cut, cap and light a scene
//! alike.

use super::*;

/// A Bevy mesh as the core's primitive (local space).
pub fn primitive_from_mesh(name: &str, mesh: &Mesh) -> Result<Primitive, String> {
    use bevy::mesh::PrimitiveTopology;
    if mesh.primitive_topology() != PrimitiveTopology::TriangleList {
        return Err(format!("mesh {name:?}: only triangle lists can be baked"));
    }
    let positions = match mesh.try_attribute_option(Mesh::ATTRIBUTE_POSITION) {
        Ok(Some(VertexAttributeValues::Float32x3(p))) => p.clone(),
        Ok(_) => return Err(format!("mesh {name:?}: no Float32x3 positions")),
        Err(_) => {
            return Err(format!(
                "mesh {name:?}: its data is in the render world only (keep RenderAssetUsages::MAIN_WORLD)"
            ));
        }
    };
    let indices: Vec<u32> = match mesh.indices() {
        Some(i) => i.iter().map(|k| k as u32).collect(),
        None => (0..positions.len() as u32).collect(),
    };
    if !indices.len().is_multiple_of(3) || indices.iter().any(|&i| i as usize >= positions.len()) {
        return Err(format!("mesh {name:?}: bad indices"));
    }
    let normals = match mesh.attribute(Mesh::ATTRIBUTE_NORMAL) {
        Some(VertexAttributeValues::Float32x3(n)) => Some(n.clone()),
        _ => None,
    };
    let uv = |attribute| match mesh.attribute(attribute) {
        Some(VertexAttributeValues::Float32x2(uv)) => Some(uv.clone()),
        _ => None,
    };
    Ok(Primitive {
        positions,
        normals,
        uv0: uv(Mesh::ATTRIBUTE_UV_0),
        // Read only by a base colour texture on UV_1: the bake unwraps its own.
        uv1: uv(Mesh::ATTRIBUTE_UV_1),
        indices,
        material: None,
    })
}

/// Bevy's material as the core's (albedo, emission; textures: [`attach_textures`]).
pub fn material_from_standard(name: &str, m: &StandardMaterial) -> Material {
    let base = m.base_color.to_linear();
    let emissive = m.emissive;
    Material {
        name: name.into(),
        base_colour: DVec3::new(base.red as f64, base.green as f64, base.blue as f64),
        base_colour_texture: None,
        emissive_texture: None,
        emission: DVec3::new(
            emissive.red as f64,
            emissive.green as f64,
            emissive.blue as f64,
        )
        .max(DVec3::ZERO),
        emissive_factor: [emissive.red, emissive.green, emissive.blue],
        emissive_strength: 1.0,
        base_colour_factor: [base.red, base.green, base.blue, base.alpha],
        metallic: m.metallic,
        roughness: m.perceptual_roughness,
    }
}

/// A Bevy image as the core's base colour texture: linear RGB, top row first (Bevy's UV origin
/// is the image's top-left corner, as glTF's), wrapped as its sampler's address modes say (an
/// image on the app's default sampler as clamp-to-edge, Bevy's own default). Any format
/// `Image::get_color_at` reads (8- and 16-bit, float; not block-compressed ones) is read.
pub fn texture_from_image(image: &Image) -> Result<Texture, String> {
    use crate::core::image::Wrap;
    use bevy::image::{ImageAddressMode, ImageSampler, ImageSamplerBorderColor};
    use bevy::render::render_resource::TextureDimension;
    let descriptor = &image.texture_descriptor;
    if descriptor.dimension != TextureDimension::D2 || descriptor.size.depth_or_array_layers != 1 {
        return Err("not a 2D image of one layer".into());
    }
    if image.data.is_none() {
        return Err(
            "its data is in the render world only (keep RenderAssetUsages::MAIN_WORLD)".into(),
        );
    }
    let (width, height) = (image.width(), image.height());
    let mut texels = Vec::with_capacity(width as usize * height as usize);
    for y in 0..height {
        for x in 0..width {
            let c = image
                .get_color_at(x, y)
                .map_err(|e| format!("{:?} cannot be read: {e}", descriptor.format))?
                .to_linear();
            texels.push(DVec3::new(c.red as f64, c.green as f64, c.blue as f64));
        }
    }
    // An image on the app's default sampler: Bevy's is clamp-to-edge.
    let wrap = match &image.sampler {
        ImageSampler::Descriptor(d) => {
            // wgpu's border colours, as RGB (alpha plays no part in albedo).
            let border = match d.border_color {
                Some(ImageSamplerBorderColor::OpaqueWhite) => DVec3::ONE,
                _ => DVec3::ZERO,
            };
            let wrap = |mode: ImageAddressMode| match mode {
                ImageAddressMode::ClampToEdge => Wrap::ClampToEdge,
                ImageAddressMode::Repeat => Wrap::Repeat,
                ImageAddressMode::MirrorRepeat => Wrap::MirroredRepeat,
                ImageAddressMode::ClampToBorder => Wrap::ClampToBorder(border),
            };
            [wrap(d.address_mode_u), wrap(d.address_mode_v)]
        }
        ImageSampler::Default => [Wrap::ClampToEdge; 2],
    };
    Ok(Texture {
        width,
        height,
        texels,
        wrap,
    })
}

/// Gives `material` (made from `standard` by [`material_from_standard`]) the standard
/// material's base colour and emissive textures, read into `scene.textures` once per image
/// (`read` lists the images already there, by index), on the UV sets they name (UV_0 for UV_1
/// where the mesh has none, as Bevy's shader does); the material's `uv_transform` is applied
/// to `primitive`'s UV sets that a texture reads (Bevy transforms both before sampling). A
/// texture that is not loaded or not readable is left out — a base colour texture then bakes
/// as white × the base colour, an emissive one as its emissive colour all over — and the
/// reasons come back.
pub(super) fn attach_textures(
    standard: &StandardMaterial,
    images: &Assets<Image>,
    read: &mut Vec<AssetId<Image>>,
    scene: &mut ImportedScene,
    material: &mut Material,
    primitive: &mut Primitive,
) -> Result<(), String> {
    let mut index_of = |handle: &Handle<Image>, what: &str| -> Result<usize, String> {
        if let Some(index) = read.iter().position(|id| *id == handle.id()) {
            return Ok(index);
        }
        let image = images
            .get(handle)
            .ok_or_else(|| format!("its {what} texture is not loaded"))?;
        let texture = texture_from_image(image).map_err(|e| format!("its {what} texture: {e}"))?;
        scene.textures.push(texture);
        read.push(handle.id());
        Ok(read.len() - 1)
    };
    // Bevy's shader reads UV_0 for UV_1 where the mesh has no UV_1.
    let has_uv1 = primitive.uv1.is_some();
    let set = |channel: &bevy::mesh::UvChannel| match channel {
        bevy::mesh::UvChannel::Uv1 if has_uv1 => 1,
        _ => 0,
    };
    let mut errors = Vec::new();
    let mut attach = |handle: &Option<Handle<Image>>, channel, what, without| match handle {
        Some(handle) => match index_of(handle, what) {
            Ok(index) => Some((index, set(channel))),
            Err(e) => {
                errors.push(format!("{e} ({without})"));
                None
            }
        },
        None => None,
    };
    material.base_colour_texture = attach(
        &standard.base_color_texture,
        &standard.base_color_channel,
        "base colour",
        "baked at its base colour",
    );
    material.emissive_texture = attach(
        &standard.emissive_texture,
        &standard.emissive_channel,
        "emissive",
        "it emits its emissive colour all over",
    );
    // Bevy transforms both UV sets by `uv_transform` before sampling; the bake's UV_1 is its
    // own unwrap, so the mesh's UV_1 here is read by textures alone.
    if standard.uv_transform != bevy::math::Affine2::IDENTITY {
        for read in [0, 1] {
            let reads = [material.base_colour_texture, material.emissive_texture]
                .iter()
                .flatten()
                .any(|(_, set)| *set == read);
            let uvs = if read == 0 {
                &mut primitive.uv0
            } else {
                &mut primitive.uv1
            };
            if let (true, Some(uvs)) = (reads, uvs) {
                for uv in uvs {
                    *uv = standard
                        .uv_transform
                        .transform_point2(Vec2::from_array(*uv))
                        .to_array();
                }
            }
        }
    }
    if errors.is_empty() {
        Ok(())
    } else {
        Err(errors.join("; "))
    }
}

fn linear(color: Color) -> DVec3 {
    let c = color.to_linear();
    DVec3::new(c.red as f64, c.green as f64, c.blue as f64)
}

pub(super) fn world_matrix(transform: &GlobalTransform) -> DMat4 {
    transform.to_matrix().as_dmat4()
}

/// Bevy's point, spot and directional lights in glTF's units (candela = lumens / 4π, lux as
/// is, colours linear), with their [`LightLayerGroup`]s; and their entities, in the same order:
/// each kind by entity (a query's order moves when a component is added to one of them).
pub(super) fn lights_from_world(
    points: &BakedLights<PointLight>,
    spots: &BakedLights<SpotLight>,
    suns: &BakedLights<DirectionalLight>,
) -> (Vec<PunctualLight>, Vec<Entity>) {
    let mut lights = Vec::new();
    let mut entities = Vec::new();
    let name = |n: Option<&Name>, kind: &str| n.map_or_else(|| kind.to_string(), |n| n.to_string());
    let group = |g: Option<&LightLayerGroup>| g.map(|g| g.0.clone());
    let four_pi = 4.0 * std::f64::consts::PI;
    let (mut points, mut spots, mut suns) = (
        points.iter().collect::<Vec<_>>(),
        spots.iter().collect::<Vec<_>>(),
        suns.iter().collect::<Vec<_>>(),
    );
    points.sort_by_key(|l| l.0);
    spots.sort_by_key(|l| l.0);
    suns.sort_by_key(|l| l.0);
    for (entity, light, transform, n, g) in points {
        entities.push(entity);
        lights.push(PunctualLight {
            name: name(n, "point"),
            kind: LightKind::Point {
                position: transform.translation().as_dvec3(),
                range: light.range as f64,
            },
            // Bevy's lumens back to candela: its renderer divides by 4π too.
            intensity: linear(light.color) * (light.intensity as f64 / four_pi),
            layer: group(g),
        });
    }
    for (entity, light, transform, n, g) in spots {
        entities.push(entity);
        lights.push(PunctualLight {
            name: name(n, "spot"),
            kind: LightKind::Spot {
                position: transform.translation().as_dvec3(),
                direction: transform.forward().as_vec3().as_dvec3(),
                range: light.range as f64,
                inner_angle: light.inner_angle as f64,
                outer_angle: light.outer_angle as f64,
            },
            intensity: linear(light.color) * (light.intensity as f64 / four_pi),
            layer: group(g),
        });
    }
    for (entity, light, transform, n, g) in suns {
        entities.push(entity);
        lights.push(PunctualLight {
            name: name(n, "directional"),
            kind: LightKind::Directional {
                direction: transform.forward().as_vec3().as_dvec3(),
            },
            intensity: linear(light.color) * light.illuminance as f64,
            layer: group(g),
        });
    }
    (lights, entities)
}

#[cfg(test)]
mod tests {
    use super::*;
    use bevy::math::primitives::Cuboid;
    use bevy::mesh::{MeshBuilder, Meshable, PrimitiveTopology};

    #[test]
    fn a_scaled_turned_cuboid_becomes_six_outward_quads_of_the_right_area() {
        let mesh = Cuboid::new(1.0, 2.0, 3.0).mesh().build();
        let transform = GlobalTransform::from(
            Transform::from_xyz(5.0, 0.0, -1.0)
                .with_rotation(Quat::from_rotation_y(0.3))
                .with_scale(Vec3::splat(2.0)),
        );
        let mut primitive = primitive_from_mesh("box", &mesh).unwrap();
        assert_eq!(primitive.indices.len(), 36);
        let white = StandardMaterial {
            base_color: Color::WHITE,
            ..Default::default()
        };
        primitive.material = Some(0);
        let scene = ImportedScene {
            instances: vec![MeshInstance {
                node_index: 0,
                node_name: "box".into(),
                mesh_index: 0,
                mesh_name: "box".into(),
                world_from_local: world_matrix(&transform),
                primitives: vec![primitive],
                occluder_only: false,
                light_layer: None,
            }],
            materials: vec![material_from_standard("white", &white)],
            ..Default::default()
        };
        // The bake's own path: its albedo cap, its quads.
        let settings = BakeSettings::default();
        let surfaces = crate::bake::radiosity_scene(&scene, &settings);
        assert_eq!(surfaces.surfaces.len(), 6);
        // 2·(1·2 + 2·3 + 1·3) = 22 m², scaled by 2² = 88 m².
        let area: f64 = surfaces.surfaces.iter().map(|s| s.area()).sum();
        assert!((area - 88.0).abs() < 1e-4, "{area}");
        let centre = DVec3::new(5.0, 0.0, -1.0);
        for s in &surfaces.surfaces {
            assert!(
                s.normal().dot(s.centroid() - centre) > 0.0,
                "{} faces inward",
                s.name
            );
            assert_eq!(s.albedo, DVec3::splat(settings.max_albedo));
        }
        surfaces.validate().unwrap();
    }

    /// A 64 × 64 checkerboard of 3-texel squares of two sRGB colours (a period no sampling grid
    /// lines up with), and its texels' mean linear colour.
    fn checkerboard() -> (Image, DVec3) {
        use bevy::render::render_resource::{Extent3d, TextureDimension, TextureFormat};
        let colours = [[220u8, 60, 40, 255], [40, 60, 220, 255]];
        let mut data = Vec::new();
        for y in 0..64 {
            for x in 0..64 {
                data.extend_from_slice(&colours[(x / 3 + y / 3) % 2]);
            }
        }
        let mean = data
            .chunks_exact(4)
            .map(|c| linear(Color::srgb_u8(c[0], c[1], c[2])))
            .sum::<DVec3>()
            / 4096.0;
        let image = Image::new(
            Extent3d {
                width: 64,
                height: 64,
                depth_or_array_layers: 1,
            },
            TextureDimension::D2,
            data,
            TextureFormat::Rgba8UnormSrgb,
            RenderAssetUsages::MAIN_WORLD,
        );
        (image, mean)
    }

    /// Adds `mesh` under `transform` with `standard` (its textures read from `images`) to
    /// `scene`, as the in-app bake does; the material as read.
    fn add_instance(
        scene: &mut ImportedScene,
        images: &Assets<Image>,
        read: &mut Vec<AssetId<Image>>,
        (name, mesh, transform): (&str, &Mesh, Transform),
        standard: &StandardMaterial,
    ) -> Material {
        let mut primitive = primitive_from_mesh(name, mesh).unwrap();
        let mut material = material_from_standard(name, standard);
        attach_textures(standard, images, read, scene, &mut material, &mut primitive).unwrap();
        primitive.material = Some(scene.materials.len());
        scene.materials.push(material.clone());
        scene.instances.push(MeshInstance {
            node_index: scene.instances.len(),
            node_name: name.to_string(),
            mesh_index: scene.instances.len(),
            mesh_name: name.to_string(),
            world_from_local: world_matrix(&GlobalTransform::from(transform)),
            primitives: vec![primitive],
            occluder_only: false,
            light_layer: None,
        });
        material
    }

    #[test]
    fn a_textures_wrap_modes_follow_its_sampler() {
        use crate::core::image::Wrap;
        use bevy::image::{
            ImageAddressMode, ImageSampler, ImageSamplerBorderColor, ImageSamplerDescriptor,
        };
        let (mut image, _) = checkerboard();
        assert_eq!(
            texture_from_image(&image).unwrap().wrap,
            [Wrap::ClampToEdge; 2],
            "Bevy's default sampler clamps"
        );
        for (u, v, border, wrap) in [
            (
                ImageAddressMode::Repeat,
                ImageAddressMode::MirrorRepeat,
                None,
                [Wrap::Repeat, Wrap::MirroredRepeat],
            ),
            (
                ImageAddressMode::ClampToBorder,
                ImageAddressMode::ClampToEdge,
                Some(ImageSamplerBorderColor::OpaqueWhite),
                [Wrap::ClampToBorder(DVec3::ONE), Wrap::ClampToEdge],
            ),
            (
                ImageAddressMode::ClampToBorder,
                ImageAddressMode::ClampToBorder,
                Some(ImageSamplerBorderColor::OpaqueBlack),
                [Wrap::ClampToBorder(DVec3::ZERO); 2],
            ),
        ] {
            image.sampler = ImageSampler::Descriptor(ImageSamplerDescriptor {
                address_mode_u: u,
                address_mode_v: v,
                border_color: border,
                ..Default::default()
            });
            assert_eq!(texture_from_image(&image).unwrap().wrap, wrap);
        }
    }

    #[test]
    fn a_checkerboard_walls_colour_bleeding_matches_its_mean_albedo() {
        use bevy::math::primitives::Plane3d;
        let (image, mean) = checkerboard();
        let texture = texture_from_image(&image).unwrap();
        assert_eq!((texture.width, texture.height), (64, 64));
        let texel_mean = texture.texels.iter().sum::<DVec3>() / 4096.0;
        assert!(
            (texel_mean - mean).abs().max_element() < 1e-6,
            "{texel_mean}"
        );
        let mut images = Assets::<Image>::default();
        let checker = images.add(image);
        // A 2 m floor, the checkerboard wall (squares of 9.4 cm) standing on its −x edge, a
        // light panel above.
        let plane = Plane3d::default().mesh().size(2.0, 2.0).build();
        let parts = [
            ("floor", Transform::IDENTITY),
            (
                "wall",
                Transform::from_xyz(-1.0, 1.0, 0.0)
                    .with_rotation(Quat::from_rotation_z(-std::f32::consts::FRAC_PI_2)),
            ),
            (
                "light",
                Transform::from_xyz(0.0, 1.5, 0.0)
                    .with_rotation(Quat::from_rotation_x(std::f32::consts::PI))
                    .with_scale(Vec3::splat(0.3)),
            ),
        ];
        let wall = |base_color: Color, texture: Option<Handle<Image>>| StandardMaterial {
            base_color,
            base_color_texture: texture,
            ..Default::default()
        };
        let probes: Vec<crate::bake::Probe> = [-0.5, 0.0, 0.5]
            .map(|z| crate::bake::Probe {
                p: DVec3::new(-0.5, 0.0, z),
                n: DVec3::Y,
            })
            .to_vec();
        let bleed_of = |wall_material: StandardMaterial| -> Vec<DVec3> {
            let mut scene = ImportedScene::default();
            let mut read = Vec::new();
            for (name, transform) in &parts {
                let standard = match *name {
                    "floor" => wall(Color::srgb(0.7, 0.7, 0.7), None),
                    "wall" => wall_material.clone(),
                    _ => StandardMaterial {
                        base_color: Color::BLACK,
                        emissive: LinearRgba::rgb(20.0, 20.0, 20.0),
                        ..Default::default()
                    },
                };
                let part = (*name, &plane, *transform);
                add_instance(&mut scene, &images, &mut read, part, &standard);
            }
            let baked = crate::bake::bake(&scene, &BakeSettings::default(), &probes, |_| {
                ControlFlow::Continue(())
            })
            .unwrap();
            baked
                .probes
                .iter()
                .map(|p| p.irradiance.expect("the probe lies on the floor"))
                .collect()
        };
        let textured = bleed_of(wall(Color::WHITE, Some(checker)));
        let [r, g, b] = mean.as_vec3().to_array();
        let flat = bleed_of(wall(Color::linear_rgb(r, g, b), None));
        let black = bleed_of(wall(Color::BLACK, None));
        let mut worst = 0.0f64;
        for k in 0..probes.len() {
            // What the wall reflects onto the floor, red and blue (the squares' strong channels).
            let (with_texture, with_mean) = (textured[k] - black[k], flat[k] - black[k]);
            for c in [0, 2] {
                let error = (with_texture[c] / with_mean[c] - 1.0).abs();
                worst = worst.max(error);
                assert!(
                    error < 0.02,
                    "probe {k}, channel {c}: {with_texture} against {with_mean} ({error:.4})"
                );
            }
            assert!(with_mean.x > 0.05 * black[k].x, "the wall's share is seen");
        }
        eprintln!("the checkerboard's bleeding against its mean's: {worst:.4} at worst");
    }

    #[test]
    fn an_emissive_texture_emits_its_mean_and_one_image_is_read_once() {
        use bevy::math::primitives::Plane3d;
        let (image, mean) = checkerboard();
        let mut images = Assets::<Image>::default();
        let checker = images.add(image);
        let standard = StandardMaterial {
            base_color_texture: Some(checker.clone()),
            emissive_texture: Some(checker),
            emissive: LinearRgba::rgb(2.0, 2.0, 2.0),
            ..Default::default()
        };
        let plane = Plane3d::default().mesh().size(2.0, 2.0).build();
        let mut scene = ImportedScene::default();
        let sign = ("sign", &plane, Transform::IDENTITY);
        let material = add_instance(&mut scene, &images, &mut Vec::new(), sign, &standard);
        assert_eq!(scene.textures.len(), 1);
        assert_eq!(material.base_colour_texture, Some((0, 0)));
        assert_eq!(material.emissive_texture, Some((0, 0)));
        let surfaces = crate::bake::radiosity_scene(&scene, &BakeSettings::default()).surfaces;
        for s in &surfaces {
            let want = mean * 2.0;
            assert!(
                (s.emission - want).abs().max_element() < 0.01 * want.max_element(),
                "{}",
                s.emission
            );
        }
        // An image not loaded leaves the material untextured, and says so.
        let mut missing = material_from_standard("m", &standard);
        let error = attach_textures(
            &standard,
            &Assets::<Image>::default(),
            &mut Vec::new(),
            &mut ImportedScene::default(),
            &mut missing,
            &mut primitive_from_mesh("m", &plane).unwrap(),
        )
        .unwrap_err();
        assert!(error.contains("not loaded"), "{error}");
        assert_eq!(missing.emissive_texture, None);
    }

    #[test]
    fn unsupported_meshes_are_named_errors() {
        let points = Mesh::new(PrimitiveTopology::PointList, Default::default());
        let error = primitive_from_mesh("p", &points).unwrap_err();
        assert!(
            error.contains("\"p\"") && error.contains("triangle lists"),
            "{error}"
        );
        let empty = Mesh::new(PrimitiveTopology::TriangleList, Default::default());
        assert!(
            primitive_from_mesh("e", &empty)
                .unwrap_err()
                .contains("positions")
        );
        let broken = Mesh::new(PrimitiveTopology::TriangleList, Default::default())
            .with_inserted_attribute(
                Mesh::ATTRIBUTE_POSITION,
                vec![[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            )
            .with_inserted_indices(Indices::U32(vec![0, 1, 7]));
        assert!(
            primitive_from_mesh("b", &broken)
                .unwrap_err()
                .contains("bad indices")
        );
        // Negative emission is no light.
        let dark = StandardMaterial {
            emissive: LinearRgba::new(-1.0, 0.0, 2.0, 1.0),
            ..Default::default()
        };
        assert_eq!(
            material_from_standard("d", &dark).emission,
            DVec3::new(0.0, 0.0, 2.0)
        );
    }
}
