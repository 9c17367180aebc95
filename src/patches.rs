//! Cutting surfaces into patches (shooters) and elements (receivers): the two-level
//! substructuring of Cohen, Greenberg, Immel & Brock (1986).
//!
//! Light is shot from a patch, sampled at a few stratified points over it, and received by every
//! element; a patch's radiosity is the area-weighted mean of its elements'. Shooting from coarse
//! patches keeps the number of shots low; receiving at fine elements keeps shadows and gradients.
//!
//! Data flow: [`Scene`] → [`Discretization::uniform`] → patches and elements, each element
//! remembering its surface and patch → [`crate::formfactor::ReceiverSet`] and the solver.
//!
//! Limits: this is uniform subdivision (a world-space patch size, a fixed number of elements per
//! patch edge). A parallelogram becomes a grid; any other convex polygon becomes its fan of
//! triangles, each cut into congruent sub-triangles, so no element is thinner than its surface.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::geometry::{centroid, newell};
use crate::scene::{Scene, SceneError};

/// Sizes for uniform subdivision.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SubdivisionSettings {
    /// Target patch edge length in world units; a surface edge of length ℓ gets ⌈ℓ / size⌉ patches.
    pub patch_size: f64,
    /// Each patch edge is cut into this many element edges (elements per patch = this², ≥ 1).
    pub elements_per_patch_edge: usize,
}

impl Default for SubdivisionSettings {
    fn default() -> Self {
        Self {
            patch_size: 0.25,
            elements_per_patch_edge: 2,
        }
    }
}

/// A receiving element: a convex triangle or quad.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Element {
    pub vertices: [DVec3; 4],
    /// 3 or 4.
    pub vertex_count: u8,
    pub normal: DVec3,
    pub area: f64,
    pub centroid: DVec3,
    pub surface: u32,
    pub patch: u32,
}

impl Element {
    pub fn vertices(&self) -> &[DVec3] {
        &self.vertices[..self.vertex_count as usize]
    }

    fn new(vertices: &[DVec3], surface: u32, patch: u32) -> Self {
        let mut stored = [DVec3::ZERO; 4];
        stored[..vertices.len()].copy_from_slice(vertices);
        let area_vector = newell(vertices);
        Self {
            vertices: stored,
            vertex_count: vertices.len() as u8,
            normal: area_vector.normalize_or_zero(),
            area: 0.5 * area_vector.length(),
            centroid: centroid(vertices),
            surface,
            patch,
        }
    }
}

/// A shooting patch: a convex triangle or quad made of a contiguous range of elements.
#[derive(Clone, Debug, PartialEq)]
pub struct Patch {
    pub vertices: Vec<DVec3>,
    pub normal: DVec3,
    pub area: f64,
    pub surface: u32,
    /// `elements[first_element .. first_element + element_count]`.
    pub first_element: u32,
    pub element_count: u32,
}

/// The scene cut into patches and elements.
#[derive(Clone, Debug, Default)]
pub struct Discretization {
    pub patches: Vec<Patch>,
    pub elements: Vec<Element>,
}

impl Discretization {
    /// Validates the scene, then subdivides every surface uniformly.
    pub fn uniform(scene: &Scene, settings: &SubdivisionSettings) -> Result<Self, SceneError> {
        scene.validate()?;
        let patch_size = if settings.patch_size.is_finite() && settings.patch_size > 0.0 {
            settings.patch_size
        } else {
            f64::INFINITY
        };
        let per_edge = settings.elements_per_patch_edge.max(1);
        let mut out = Self::default();
        for (surface_index, surface) in scene.surfaces.iter().enumerate() {
            let surface_index = surface_index as u32;
            for patch_vertices in split_polygon(&surface.vertices, patch_size) {
                let first_element = out.elements.len() as u32;
                let patch_index = out.patches.len() as u32;
                for element_vertices in split_into_grid(&patch_vertices, per_edge) {
                    out.elements
                        .push(Element::new(&element_vertices, surface_index, patch_index));
                }
                let area_vector = newell(&patch_vertices);
                out.patches.push(Patch {
                    normal: area_vector.normalize_or_zero(),
                    area: 0.5 * area_vector.length(),
                    vertices: patch_vertices,
                    surface: surface_index,
                    first_element,
                    element_count: out.elements.len() as u32 - first_element,
                });
            }
        }
        Ok(out)
    }
}

/// Cuts a convex polygon into pieces whose edges are at most about `size` long.
fn split_polygon(vertices: &[DVec3], size: f64) -> Vec<Vec<DVec3>> {
    if vertices.len() == 4 && is_parallelogram(vertices) {
        let (u, v) = (vertices[1] - vertices[0], vertices[3] - vertices[0]);
        let nu = divisions(u.length(), size);
        let nv = divisions(v.length(), size);
        return grid(vertices[0], u, v, nu, nv);
    }
    let mut pieces = Vec::new();
    for i in 1..vertices.len() - 1 {
        let triangle = [vertices[0], vertices[i], vertices[i + 1]];
        let longest = (0..3)
            .map(|k| (triangle[(k + 1) % 3] - triangle[k]).length())
            .fold(0.0, f64::max);
        pieces.extend(triangle_grid(triangle, divisions(longest, size)));
    }
    pieces
}

/// Cuts a triangle or parallelogram into `n` × `n` similar pieces.
fn split_into_grid(vertices: &[DVec3], n: usize) -> Vec<Vec<DVec3>> {
    if vertices.len() == 4 {
        let (u, v) = (vertices[1] - vertices[0], vertices[3] - vertices[0]);
        grid(vertices[0], u, v, n, n)
    } else {
        triangle_grid([vertices[0], vertices[1], vertices[2]], n)
    }
}

fn divisions(length: f64, size: f64) -> usize {
    ((length / size).ceil() as usize).clamp(1, 1 << 16)
}

fn is_parallelogram(v: &[DVec3]) -> bool {
    let scale = (v[1] - v[0]).length().max((v[3] - v[0]).length());
    ((v[0] + v[2]) - (v[1] + v[3])).length() <= 1e-9 * scale
}

/// Parallelogram origin + s·u + t·v cut into nu × nv cells, counter-clockwise like the input.
fn grid(origin: DVec3, u: DVec3, v: DVec3, nu: usize, nv: usize) -> Vec<Vec<DVec3>> {
    let point =
        |i: usize, j: usize| origin + u * (i as f64 / nu as f64) + v * (j as f64 / nv as f64);
    let mut cells = Vec::with_capacity(nu * nv);
    for j in 0..nv {
        for i in 0..nu {
            cells.push(vec![
                point(i, j),
                point(i + 1, j),
                point(i + 1, j + 1),
                point(i, j + 1),
            ]);
        }
    }
    cells
}

/// A triangle cut into n² congruent triangles (n(n+1)/2 upward, n(n−1)/2 downward).
fn triangle_grid([a, b, c]: [DVec3; 3], n: usize) -> Vec<Vec<DVec3>> {
    let point =
        |i: usize, j: usize| a + (b - a) * (i as f64 / n as f64) + (c - a) * (j as f64 / n as f64);
    let mut cells = Vec::with_capacity(n * n);
    for j in 0..n {
        for i in 0..n - j {
            cells.push(vec![point(i, j), point(i + 1, j), point(i, j + 1)]);
            if i + j + 1 < n {
                cells.push(vec![point(i + 1, j), point(i + 1, j + 1), point(i, j + 1)]);
            }
        }
    }
    cells
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Surface;

    #[test]
    fn subdivision_preserves_area_normal_and_winding() {
        let scene = Scene::new(vec![
            Surface::new(
                "quad",
                vec![
                    DVec3::ZERO,
                    DVec3::X * 2.0,
                    DVec3::new(2.0, 1.0, 0.0),
                    DVec3::Y,
                ],
                DVec3::splat(0.5),
                DVec3::ZERO,
            ),
            Surface::new(
                "pentagon",
                (0..5)
                    .map(|k| {
                        let a = k as f64 * std::f64::consts::TAU / 5.0;
                        DVec3::new(a.cos(), 0.0, -a.sin())
                    })
                    .collect(),
                DVec3::splat(0.5),
                DVec3::ZERO,
            ),
        ]);
        let settings = SubdivisionSettings {
            patch_size: 0.5,
            elements_per_patch_edge: 3,
        };
        let d = Discretization::uniform(&scene, &settings).unwrap();
        for (s, surface) in scene.surfaces.iter().enumerate() {
            let elements: Vec<&Element> = d
                .elements
                .iter()
                .filter(|e| e.surface == s as u32)
                .collect();
            let area: f64 = elements.iter().map(|e| e.area).sum();
            assert!((area - surface.area()).abs() < 1e-12 * surface.area());
            for e in elements {
                assert!((e.normal - surface.normal()).length() < 1e-12);
            }
        }
        assert_eq!(d.patches.iter().filter(|p| p.surface == 0).count(), 8);
        for (p, patch) in d.patches.iter().enumerate() {
            let range =
                patch.first_element as usize..(patch.first_element + patch.element_count) as usize;
            assert_eq!(patch.element_count, 9);
            let area: f64 = d.elements[range.clone()].iter().map(|e| e.area).sum();
            assert!((area - patch.area).abs() < 1e-12);
            assert!(d.elements[range].iter().all(|e| e.patch == p as u32));
        }
    }
}
