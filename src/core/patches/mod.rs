//! Cutting surfaces into patches (shooters) and elements (receivers): the two-level
//! substructuring of Cohen, Greenberg, Immel & Brock (1986).
//!
//! Light is shot from a patch, sampled at a few stratified points over it, and received by every
//! element; a patch's radiosity is the area-weighted mean of its elements'. Shooting from coarse
//! patches keeps the number of shots low; receiving at fine elements keeps shadows and gradients.
//!
//! Data flow: [`Scene`] → [`Discretization::uniform`] (each surface's patch grid, every patch
//! cut along the surface's contacts by [`crate::core::cuts`] so that no element straddles a wall's
//! foot) → patches and elements, each element remembering its surface and patch →
//! [`crate::core::formfactor::ReceiverSet`] and the solver.
//!
//! Adaptive refinement ([`crate::core::refine`]) starts from these elements and splits them where the
//! light changes; patches stay as cut here.
//!
//! Limits: this is uniform subdivision (a world-space patch size and element size). A patch is cut
//! into `elements_per_patch_edge` element edges per edge, or fewer when it is smaller than the
//! patch size (a facet of a finely tessellated curved mesh): elements keep the target size
//! patch_size / elements_per_patch_edge, and a facet smaller than that is one element. A
//! parallelogram becomes a grid; any other convex polygon becomes its fan of triangles, each cut
//! into congruent sub-triangles, so no element is thinner than its surface. Facets smaller than a
//! patch that curve gently, and the pieces of surfaces thinner than an element (a floor laid in
//! slivers), are clustered into one shooting patch (see [`Discretization::uniform`]); clustering
//! follows shared vertices, so slivers that meet in T-junctions stay apart.

use glam::DVec3;
use serde::{Deserialize, Serialize};

mod clusters;
mod polygons;

use crate::core::cuts::ContactCuts;
use crate::core::geometry::{centroid, newell};
use crate::core::scene::{Scene, SceneError};
use crate::core::sealing::sealing_gap;
use clusters::{clusters, tiled_rectangle};
pub(crate) use polygons::is_parallelogram;
use polygons::{divisions, longest_edge, split_into_grid, split_polygon};

/// The patch edge length of the defaults, in metres ([`SubdivisionSettings::patch_size_for`]).
pub const DEFAULT_PATCH_SIZE: f64 = 0.25;

/// Sizes for uniform subdivision.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SubdivisionSettings {
    /// Target patch edge length in world units; a surface edge of length ℓ gets ⌈ℓ / size⌉
    /// patches. `None` (the default): [`DEFAULT_PATCH_SIZE`] metres in the scene's units
    /// ([`Scene::unit_scale`]).
    #[serde(default)]
    pub patch_size: Option<f64>,
    /// Each patch edge is cut into this many element edges (elements per patch = this², ≥ 1);
    /// a patch smaller than `patch_size` gets only as many as keep elements
    /// `patch_size / elements_per_patch_edge` long.
    pub elements_per_patch_edge: usize,
    /// Surfaces of at most four vertices smaller than a patch (the facets of a tessellated
    /// curved mesh), and the patch-sized pieces of such surfaces thinner than an element, that
    /// share a vertex, emit nothing, lie within half a patch of a cluster's first member, whose
    /// normals lie within this angle (degrees) of its normal and that no contact line parts
    /// from its members are shot together as one patch (see [`Discretization::uniform`]); 0
    /// shoots every surface on its own.
    #[serde(default = "default_cluster_angle")]
    pub cluster_angle_degrees: f64,
    /// Cut surfaces along their contacts (walls standing on them, panels lying against them)
    /// before cutting patches and elements, so that no element straddles one
    /// ([`crate::core::cuts`]).
    #[serde(default = "crate::core::solver::yes")]
    pub cut_at_contacts: bool,
}

fn default_cluster_angle() -> f64 {
    25.0
}

impl Default for SubdivisionSettings {
    fn default() -> Self {
        Self {
            patch_size: None,
            elements_per_patch_edge: 2,
            cluster_angle_degrees: default_cluster_angle(),
            cut_at_contacts: true,
        }
    }
}

impl SubdivisionSettings {
    /// The patch size on `scene`: `patch_size`, or [`DEFAULT_PATCH_SIZE`] metres in its units.
    pub fn patch_size_for(&self, scene: &Scene) -> f64 {
        self.patch_size
            .unwrap_or_else(|| self.patch_size_in(scene.unit_scale()))
    }

    /// The patch size in a scene whose metre is `unit_scale` units ([`Scene::unit_scale`]).
    pub fn patch_size_in(&self, unit_scale: f64) -> f64 {
        self.patch_size.unwrap_or(DEFAULT_PATCH_SIZE * unit_scale)
    }

    /// The contact cuts these settings make on `scene` (none with `cut_at_contacts` off), with
    /// the sealing gap as the contact tolerance.
    pub fn contact_cuts(&self, scene: &Scene) -> ContactCuts {
        if self.cut_at_contacts {
            ContactCuts::find(scene, sealing_gap(scene))
        } else {
            ContactCuts::none()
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
    /// How many times adaptive refinement split this element's ancestors (0: as cut).
    pub level: u8,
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
            level: 0,
        }
    }

    /// A piece of `parent` (adaptive refinement, [`crate::core::refine`]): its surface and patch,
    /// one level deeper.
    pub(crate) fn child_of(parent: &Element, vertices: &[DVec3]) -> Self {
        Self {
            level: parent.level + 1,
            ..Self::new(vertices, parent.surface, parent.patch)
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
    ///
    /// Clusters: a curved mesh tessellated finely has thousands of facets each smaller than a
    /// patch, and progressive refinement needs a few shots per patch, so shooting every facet
    /// on its own would cost far more shots than its light is worth. Facets that share vertices,
    /// emit nothing, have normals within `cluster_angle_degrees` of the cluster's first facet and
    /// lie within half a patch of it are grown (breadth first, in index order: deterministic)
    /// into one patch whose elements are the facets. The cluster shoots from the facet whose
    /// normal is nearest the cluster's area-weighted mean normal, with that facet's normal: a
    /// true tangent plane of the mesh there, so on a convex mesh no ray leaves into the mesh
    /// itself. The error is that of treating the cluster as planar, at most the angle bound.
    ///
    /// A surface thinner than an element (a floor laid in 1 mm strips) would give patches as
    /// thin, thousands of them for the light of a few: its patch-sized pieces join clusters the
    /// same way, each piece a member, one piece of a surface at most per cluster; a piece a
    /// contact cuts is never clustered. No member joins a cluster across a contact line from
    /// any member ([`ContactCuts::separates`]: a wall standing on a seam between strips, or
    /// beside a doorway). Members that lie in one plane and tile a rectangle, facets or pieces,
    /// shoot from that rectangle, their union, rather than from one member.
    pub fn uniform(scene: &Scene, settings: &SubdivisionSettings) -> Result<Self, SceneError> {
        scene.validate()?;
        Self::uniform_with(scene, settings, &settings.contact_cuts(scene))
    }

    /// [`Self::uniform`] with the contact cuts already found (they do not depend on the sizes,
    /// so a caller trying several finds them once). Each surface's pieces are cut into patches
    /// (and a cluster member's into elements) as a whole surface would be.
    pub fn uniform_with(
        scene: &Scene,
        settings: &SubdivisionSettings,
        cuts: &ContactCuts,
    ) -> Result<Self, SceneError> {
        scene.validate()?;
        let patch_size = settings.patch_size_for(scene);
        let patch_size = if patch_size.is_finite() && patch_size > 0.0 {
            patch_size
        } else {
            f64::INFINITY
        };
        let per_edge = settings.elements_per_patch_edge.max(1);
        let element_size = patch_size / per_edge as f64;
        let clusters = clusters(
            scene,
            cuts,
            patch_size,
            element_size,
            settings.cluster_angle_degrees,
        );
        let mut out = Self::default();
        // Elements of one piece, cut to the element size (a piece smaller than a patch keeps the
        // element size, not the count).
        let push_elements = |out: &mut Self, piece: &[DVec3], surface: u32, patch: u32| {
            let longest = longest_edge(piece);
            let cuts = divisions(longest * (1.0 - 1e-9), element_size).min(per_edge);
            for element_vertices in split_into_grid(piece, cuts) {
                out.elements
                    .push(Element::new(&element_vertices, surface, patch));
            }
        };
        for cluster in &clusters {
            if let [member] = &cluster[..] {
                let surface_index = member.surface;
                let pieces = match &member.piece {
                    Some(piece) => vec![piece.clone()],
                    None => split_polygon(member.polygon(scene), patch_size),
                };
                let patches = pieces
                    .into_iter()
                    .flat_map(|patch| cut_parts(cuts, surface_index, patch));
                for patch_vertices in patches {
                    let first_element = out.elements.len() as u32;
                    let patch_index = out.patches.len() as u32;
                    push_elements(&mut out, &patch_vertices, surface_index, patch_index);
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
                continue;
            }
            let first_element = out.elements.len() as u32;
            let patch_index = out.patches.len() as u32;
            let mut area_vector = DVec3::ZERO;
            // The members that kept elements (the others lie under coincident faces).
            let mut kept = Vec::with_capacity(cluster.len());
            for (position, member) in cluster.iter().enumerate() {
                let polygon = member.polygon(scene);
                area_vector += newell(polygon);
                let before = out.elements.len();
                for part in cut_parts(cuts, member.surface, polygon.to_vec()) {
                    push_elements(&mut out, &part, member.surface, patch_index);
                }
                if out.elements.len() > before {
                    kept.push(position);
                }
            }
            if kept.is_empty() {
                continue;
            }
            let mean = area_vector.normalize_or_zero();
            let shooter = &cluster[*kept
                .iter()
                .max_by(|&&a, &&b| {
                    let along = |m: usize| scene.surfaces[cluster[m].surface as usize].normal();
                    let (sa, sb) = (cluster[a].surface, cluster[b].surface);
                    along(a)
                        .dot(mean)
                        .total_cmp(&along(b).dot(mean))
                        .then(sb.cmp(&sa))
                        .then(b.cmp(&a))
                })
                .expect("a cluster with elements has a member that kept them")];
            let normal = scene.surfaces[shooter.surface as usize].normal();
            let area: f64 = out.elements[first_element as usize..]
                .iter()
                .map(|e| e.area)
                .sum();
            let coplanar = cluster
                .iter()
                .all(|m| scene.surfaces[m.surface as usize].normal().dot(normal) >= 1.0 - 1e-9);
            let polygons: Vec<&[DVec3]> = cluster.iter().map(|m| m.polygon(scene)).collect();
            let outline = coplanar
                .then(|| tiled_rectangle(&polygons, normal, area))
                .flatten()
                .unwrap_or_else(|| shooter.polygon(scene).to_vec());
            out.patches.push(Patch {
                normal,
                area,
                vertices: outline,
                surface: shooter.surface,
                first_element,
                element_count: out.elements.len() as u32 - first_element,
            });
        }
        Ok(out)
    }
}

/// How many elements [`Discretization::uniform`] cuts `scene` into,
/// counted without cutting: the same patch grid per surface and the same element cuts per
/// patch, but only their counts (clusters of small facets keep each member's elements, so they
/// count as the members do).
pub fn element_count(scene: &Scene, subdivision: &SubdivisionSettings) -> u64 {
    element_count_with(scene, subdivision, &subdivision.contact_cuts(scene))
}

/// [`element_count`] with the contact cuts already found ([`Discretization::uniform_with`]).
pub fn element_count_with(
    scene: &Scene,
    subdivision: &SubdivisionSettings,
    cuts: &ContactCuts,
) -> u64 {
    let patch = subdivision.patch_size_for(scene);
    let patch = if patch.is_finite() && patch > 0.0 {
        patch
    } else {
        f64::INFINITY
    };
    let per_edge = subdivision.elements_per_patch_edge.max(1) as u64;
    let element = patch / per_edge as f64;
    let divisions = |length: f64, size: f64| divisions(length, size) as u64;
    // A piece with this longest edge and this many triangles (0: a parallelogram) is one
    // element, or cut into cuts × cuts elements per parallelogram or per triangle of its fan.
    let elements_of_piece = |longest: f64, triangles: u64| {
        let cuts = divisions(longest * (1.0 - 1e-9), element).min(per_edge);
        if cuts == 1 {
            1
        } else {
            triangles.max(1) * cuts * cuts
        }
    };
    let polygon_elements = |v: &[DVec3]| {
        let n = v.len();
        let longest = longest_edge(v);
        let parallelogram = n == 4 && is_parallelogram(v);
        let fan = if parallelogram { 0 } else { n as u64 - 2 };
        if n <= 4 && longest <= patch {
            return elements_of_piece(longest, fan);
        }
        if parallelogram {
            let (u, w) = ((v[1] - v[0]).length(), (v[3] - v[0]).length());
            let (nu, nw) = (divisions(u, patch), divisions(w, patch));
            let piece = (u / nu as f64).max(w / nw as f64);
            return (nu * nw).saturating_mul(elements_of_piece(piece, 0));
        }
        (1..n - 1)
            .map(|i| {
                let longest = longest_edge(&[v[0], v[i], v[i + 1]]);
                let m = divisions(longest, patch);
                (m * m).saturating_mul(elements_of_piece(longest / m as f64, 1))
            })
            .fold(0u64, u64::saturating_add)
    };
    // A cut surface: its patches cut as the cut does, each part counted as one patch.
    let cut_elements = |s: usize| {
        split_polygon(&scene.surfaces[s].vertices, patch)
            .into_iter()
            .flat_map(|p| cut_parts(cuts, s as u32, p))
            .map(|part| {
                let fan = match part.len() {
                    4 if is_parallelogram(&part) => 0,
                    n => n as u64 - 2,
                };
                elements_of_piece(longest_edge(&part), fan)
            })
            .fold(0u64, u64::saturating_add)
    };
    (0..scene.surfaces.len())
        .map(|s| {
            if cuts.cuts_anything(s) {
                cut_elements(s)
            } else {
                polygon_elements(&scene.surfaces[s].vertices)
            }
        })
        .fold(0u64, u64::saturating_add)
}

/// `polygon` (a patch or facet of `surface`) cut along the surface's contacts
/// ([`ContactCuts::cut`]), in triangles and parallelograms: any other piece becomes its fan of
/// triangles (an element of four vertices is interpolated as a parallelogram, so a trapezoid
/// kept whole would read light outside its own outline). Pieces under a coincident face are left
/// out ([`ContactCuts::is_covered`]).
fn cut_parts(cuts: &ContactCuts, surface: u32, polygon: Vec<DVec3>) -> Vec<Vec<DVec3>> {
    // A piece under a coincident face is that face's ([`crate::core::coincident`]).
    let covered = |piece: &Vec<DVec3>| cuts.is_covered(surface as usize, piece);
    let Some(pieces) = cuts.cut(surface as usize, &polygon) else {
        return if covered(&polygon) {
            Vec::new()
        } else {
            vec![polygon]
        };
    };
    pieces
        .into_iter()
        .filter(|piece| !covered(piece))
        .flat_map(|piece| {
            if piece.len() == 3 || (piece.len() == 4 && is_parallelogram(&piece)) {
                vec![piece]
            } else {
                (1..piece.len() - 1)
                    .map(|i| vec![piece[0], piece[i], piece[i + 1]])
                    .collect()
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::scene::Surface;

    #[test]
    fn the_element_count_is_the_cuts_own_without_cutting() {
        let grey = DVec3::splat(0.5);
        let surface = |name: &str, v: Vec<DVec3>| Surface::new(name, v, grey, DVec3::ZERO);
        let scene = Scene::new(vec![
            // A 1 × 0.5 m wall, a thin 1 × 0.1 m strip (pieces longer than they are wide), a
            // triangle with a 0.76 m edge, a trapezoid (two triangles) and a small facet.
            surface(
                "wall",
                vec![
                    DVec3::ZERO,
                    DVec3::X,
                    DVec3::new(1.0, 0.5, 0.0),
                    DVec3::new(0.0, 0.5, 0.0),
                ],
            ),
            surface(
                "strip",
                vec![
                    DVec3::new(0.0, 0.0, 2.0),
                    DVec3::new(1.0, 0.0, 2.0),
                    DVec3::new(1.0, 0.1, 2.0),
                    DVec3::new(0.0, 0.1, 2.0),
                ],
            ),
            surface(
                "triangle",
                vec![
                    DVec3::new(0.0, 0.0, 1.0),
                    DVec3::new(0.7, 0.0, 1.0),
                    DVec3::new(0.0, 0.3, 1.0),
                ],
            ),
            surface(
                "trapezoid",
                vec![
                    DVec3::new(0.0, 0.0, 3.0),
                    DVec3::new(0.9, 0.0, 3.0),
                    DVec3::new(0.6, 0.4, 3.0),
                    DVec3::new(0.2, 0.4, 3.0),
                ],
            ),
            surface(
                "facet",
                vec![
                    DVec3::new(0.0, 0.0, 4.0),
                    DVec3::new(0.1, 0.0, 4.0),
                    DVec3::new(0.0, 0.1, 4.0),
                ],
            ),
        ]);
        for per_edge in [1, 2, 3, 4] {
            for patch_size in [0.25, 0.13, 10.0] {
                let settings = SubdivisionSettings {
                    patch_size: Some(patch_size),
                    elements_per_patch_edge: per_edge,
                    ..SubdivisionSettings::default()
                };
                let cut = Discretization::uniform(&scene, &settings)
                    .unwrap()
                    .elements
                    .len();
                assert_eq!(
                    element_count(&scene, &settings),
                    cut as u64,
                    "{per_edge}, {patch_size}"
                );
            }
        }
    }

    #[test]
    fn the_element_count_is_exact_on_the_bundled_scenes() {
        let room = crate::scenes::room::furnished_room(60, Some(crate::scenes::room::ROUND_DETAIL));
        for scene in [crate::scenes::cornell::cornell_box(), room] {
            for per_edge in [1, 2, 4] {
                let settings = SubdivisionSettings {
                    elements_per_patch_edge: per_edge,
                    ..SubdivisionSettings::default()
                };
                let cut = Discretization::uniform(&scene, &settings)
                    .unwrap()
                    .elements
                    .len();
                assert_eq!(element_count(&scene, &settings), cut as u64, "{per_edge}");
            }
        }
    }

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
            patch_size: Some(0.5),
            elements_per_patch_edge: 3,
            ..Default::default()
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
