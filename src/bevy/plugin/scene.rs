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
    let uv0 = match mesh.attribute(Mesh::ATTRIBUTE_UV_0) {
        Some(VertexAttributeValues::Float32x2(uv)) => Some(uv.clone()),
        _ => None,
    };
    Ok(Primitive {
        positions,
        normals,
        uv0,
        uv1: None,
        indices,
        material: None,
    })
}

/// Bevy's material as the core's (albedo, emission; textures not sampled).
pub fn material_from_standard(name: &str, m: &StandardMaterial) -> Material {
    let base = m.base_color.to_linear();
    let emissive = m.emissive;
    Material {
        name: name.into(),
        base_colour: DVec3::new(base.red as f64, base.green as f64, base.blue as f64),
        base_colour_texture: None,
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

fn linear(color: Color) -> DVec3 {
    let c = color.to_linear();
    DVec3::new(c.red as f64, c.green as f64, c.blue as f64)
}

pub(super) fn world_matrix(transform: &GlobalTransform) -> DMat4 {
    transform.to_matrix().as_dmat4()
}

/// Bevy's point, spot and directional lights in glTF's units (candela = lumens / 4π, lux as
/// is, colours linear).
pub(super) fn lights_from_world(
    points: &Query<(&PointLight, &GlobalTransform, Option<&Name>)>,
    spots: &Query<(&SpotLight, &GlobalTransform, Option<&Name>)>,
    suns: &Query<(&DirectionalLight, &GlobalTransform, Option<&Name>)>,
) -> Vec<PunctualLight> {
    let mut lights = Vec::new();
    let name = |n: Option<&Name>, kind: &str| n.map_or_else(|| kind.to_string(), |n| n.to_string());
    let four_pi = 4.0 * std::f64::consts::PI;
    for (light, transform, n) in points {
        lights.push(PunctualLight {
            name: name(n, "point"),
            kind: LightKind::Point {
                position: transform.translation().as_dvec3(),
                range: light.range as f64,
            },
            // Bevy's lumens back to candela: its renderer divides by 4π too.
            intensity: linear(light.color) * (light.intensity as f64 / four_pi),
            layer: None,
        });
    }
    for (light, transform, n) in spots {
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
            layer: None,
        });
    }
    for (light, transform, n) in suns {
        lights.push(PunctualLight {
            name: name(n, "directional"),
            kind: LightKind::Directional {
                direction: transform.forward().as_vec3().as_dvec3(),
            },
            intensity: linear(light.color) * light.illuminance as f64,
            layer: None,
        });
    }
    lights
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
