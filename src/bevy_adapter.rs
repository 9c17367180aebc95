//! The Bevy layer's entry into the core: Bevy meshes become radiosity scene surfaces.
//!
//! Data flow: a `bevy::mesh::Mesh` (triangle list, `ATTRIBUTE_POSITION`, optional indices) under
//! its `GlobalTransform`, with a linear-RGB albedo and emitted radiance, → one [`Surface`] per
//! non-degenerate triangle in world space (f64), wound as Bevy winds front faces
//! (counter-clockwise). The core then validates, subdivides and solves them like any scene.
//!
//! Limits: only `PrimitiveTopology::TriangleList` meshes with `Float32x3` positions are read;
//! anything else is a [`MeshImportError`]. Albedos are clamped to [0, `MAX_ALBEDO`] (a Bevy base
//! colour of 1 is common, and an albedo of 1 never converges). Emission is taken as radiance in the
//! caller's units: converting Bevy's emissive and light units is the plugin's job, not this one's.
//! Reading materials, lights and entities from a `World` belongs to the plugin.

use bevy::color::LinearRgba;
use bevy::mesh::{Mesh, PrimitiveTopology, VertexAttributeValues};
use bevy::transform::components::GlobalTransform;
use glam::DVec3;

use crate::scene::Surface;

/// The largest albedo a surface gets from a Bevy colour.
pub const MAX_ALBEDO: f64 = 0.99;

/// Why a mesh could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum MeshImportError {
    #[error("mesh {0:?}: only triangle lists can be baked, this one is {1:?}")]
    Topology(String, PrimitiveTopology),
    #[error("mesh {0:?}: no Float32x3 ATTRIBUTE_POSITION")]
    NoPositions(String),
    #[error(
        "mesh {0:?}: its data was moved to the render world (keep RenderAssetUsages::MAIN_WORLD to bake it)"
    )]
    Extracted(String),
    #[error("mesh {0:?}: index {1} is out of range for {2} vertices")]
    IndexOutOfRange(String, usize, usize),
    #[error("mesh {0:?}: {1} indices is not a whole number of triangles")]
    PartialTriangle(String, usize),
}

/// What a mesh became.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportedMesh {
    pub surfaces: Vec<Surface>,
    /// Triangles dropped for having (near) zero area.
    pub degenerate_triangles: usize,
}

/// Linear RGB of a Bevy colour as an albedo, clamped to [0, MAX_ALBEDO].
pub fn albedo_from(color: LinearRgba) -> DVec3 {
    DVec3::new(color.red as f64, color.green as f64, color.blue as f64)
        .clamp(DVec3::ZERO, DVec3::splat(MAX_ALBEDO))
}

/// Linear RGB of a Bevy colour as radiance (negative and non-finite channels become 0).
pub fn radiance_from(color: LinearRgba) -> DVec3 {
    let c = DVec3::new(color.red as f64, color.green as f64, color.blue as f64);
    DVec3::select(c.cmpge(DVec3::ZERO) & c.is_finite_mask(), c, DVec3::ZERO)
}

/// The mesh's triangles in world space as surfaces named `name/index`.
pub fn surfaces_from_mesh(
    name: &str,
    mesh: &Mesh,
    transform: &GlobalTransform,
    albedo: DVec3,
    emission: DVec3,
) -> Result<ImportedMesh, MeshImportError> {
    let topology = mesh.primitive_topology();
    if topology != PrimitiveTopology::TriangleList {
        return Err(MeshImportError::Topology(name.into(), topology));
    }
    let positions = match mesh.try_attribute_option(Mesh::ATTRIBUTE_POSITION) {
        Err(_) => return Err(MeshImportError::Extracted(name.into())),
        Ok(Some(VertexAttributeValues::Float32x3(p))) => p,
        Ok(_) => return Err(MeshImportError::NoPositions(name.into())),
    };
    let world: Vec<DVec3> = positions
        .iter()
        .map(|p| transform.transform_point((*p).into()).as_dvec3())
        .collect();
    let indices: Vec<usize> = match mesh.try_indices_option() {
        Err(_) => return Err(MeshImportError::Extracted(name.into())),
        Ok(Some(indices)) => indices.iter().collect(),
        Ok(None) => (0..world.len()).collect(),
    };
    if !indices.len().is_multiple_of(3) {
        return Err(MeshImportError::PartialTriangle(name.into(), indices.len()));
    }
    if let Some(&bad) = indices.iter().find(|&&i| i >= world.len()) {
        return Err(MeshImportError::IndexOutOfRange(
            name.into(),
            bad,
            world.len(),
        ));
    }
    let mut imported = ImportedMesh {
        surfaces: Vec::with_capacity(indices.len() / 3),
        degenerate_triangles: 0,
    };
    for (t, triangle) in indices.chunks_exact(3).enumerate() {
        let surface = Surface::new(
            format!("{name}/{t}"),
            triangle.iter().map(|&i| world[i]).collect(),
            albedo,
            emission,
        );
        match surface.validate(t) {
            Ok(()) => imported.surfaces.push(surface),
            Err(_) => imported.degenerate_triangles += 1,
        }
    }
    Ok(imported)
}

#[cfg(test)]
mod tests {
    use super::*;
    use bevy::math::primitives::Cuboid;
    use bevy::math::{Quat, Vec3};
    use bevy::mesh::{Indices, MeshBuilder, Meshable};
    use bevy::transform::components::Transform;

    #[test]
    fn a_scaled_turned_cuboid_becomes_twelve_outward_triangles_of_the_right_area() {
        let mesh = Cuboid::new(1.0, 2.0, 3.0).mesh().build();
        let transform = GlobalTransform::from(
            Transform::from_xyz(5.0, 0.0, -1.0)
                .with_rotation(Quat::from_rotation_y(0.3))
                .with_scale(Vec3::splat(2.0)),
        );
        let albedo = albedo_from(LinearRgba::new(1.0, 0.5, 0.25, 1.0));
        assert_eq!(albedo, DVec3::new(MAX_ALBEDO, 0.5, 0.25));
        let imported = surfaces_from_mesh("box", &mesh, &transform, albedo, DVec3::ZERO).unwrap();
        assert_eq!(imported.surfaces.len(), 12);
        assert_eq!(imported.degenerate_triangles, 0);
        let area: f64 = imported.surfaces.iter().map(|s| s.area()).sum();
        // 2·(1·2 + 2·3 + 1·3) = 22 m², scaled by 2² = 88 m².
        assert!((area - 88.0).abs() < 1e-4, "{area}");
        let centre = DVec3::new(5.0, 0.0, -1.0);
        for s in &imported.surfaces {
            assert!(
                s.normal().dot(s.centroid() - centre) > 0.0,
                "{} faces inward",
                s.name
            );
        }
        crate::scene::Scene::new(imported.surfaces)
            .validate()
            .unwrap();
    }

    #[test]
    fn unsupported_meshes_are_named_errors() {
        let points = Mesh::new(PrimitiveTopology::PointList, Default::default());
        assert!(matches!(
            surfaces_from_mesh(
                "p",
                &points,
                &GlobalTransform::IDENTITY,
                DVec3::ZERO,
                DVec3::ZERO
            ),
            Err(MeshImportError::Topology(..))
        ));
        let empty = Mesh::new(PrimitiveTopology::TriangleList, Default::default());
        assert!(matches!(
            surfaces_from_mesh(
                "e",
                &empty,
                &GlobalTransform::IDENTITY,
                DVec3::ZERO,
                DVec3::ZERO
            ),
            Err(MeshImportError::NoPositions(_))
        ));
        let broken = Mesh::new(PrimitiveTopology::TriangleList, Default::default())
            .with_inserted_attribute(
                Mesh::ATTRIBUTE_POSITION,
                vec![[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            )
            .with_inserted_indices(Indices::U32(vec![0, 1, 7]));
        let error = surfaces_from_mesh(
            "b",
            &broken,
            &GlobalTransform::IDENTITY,
            DVec3::ZERO,
            DVec3::ZERO,
        )
        .unwrap_err();
        assert_eq!(error, MeshImportError::IndexOutOfRange("b".into(), 7, 3));
        let degenerate = Mesh::new(PrimitiveTopology::TriangleList, Default::default())
            .with_inserted_attribute(
                Mesh::ATTRIBUTE_POSITION,
                vec![[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]],
            );
        let imported = surfaces_from_mesh(
            "d",
            &degenerate,
            &GlobalTransform::IDENTITY,
            DVec3::ZERO,
            DVec3::ZERO,
        )
        .unwrap();
        assert_eq!(
            (imported.surfaces.len(), imported.degenerate_triangles),
            (0, 1)
        );
        assert_eq!(
            radiance_from(LinearRgba::new(-1.0, f32::NAN, 2.0, 1.0)),
            DVec3::new(0.0, 0.0, 2.0)
        );
    }
}
