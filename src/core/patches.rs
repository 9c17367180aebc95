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

use glam::{DVec2, DVec3};
use serde::{Deserialize, Serialize};

use crate::core::cuts::ContactCuts;
use crate::core::geometry::{centroid, newell};
use crate::core::scene::{Scene, SceneError};
use crate::core::sealing::sealing_gap;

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

/// One member of a shooting group: a whole surface (`piece` none), or one patch-sized piece of
/// a surface thinner than an element (a strip of a floor laid in slivers).
#[derive(Clone, Debug)]
struct Member {
    surface: u32,
    piece: Option<Vec<DVec3>>,
}

impl Member {
    fn polygon<'a>(&'a self, scene: &'a Scene) -> &'a [DVec3] {
        self.piece
            .as_deref()
            .unwrap_or(&scene.surfaces[self.surface as usize].vertices)
    }
}

/// Whether a polygon's mean width across its longest edge (its area over that edge) is under
/// `size`: cut into patches, it would give patches narrower than an element, each shooting on
/// its own.
fn is_thin(vertices: &[DVec3], size: f64) -> bool {
    0.5 * newell(vertices).length() < size * longest_edge(vertices)
}

/// The shooting groups, in order of their first member: one surface alone, or a cluster of
/// small facets and thin pieces (see [`Discretization::uniform`]). A thin surface's pieces are
/// members of their own; one a contact cuts is a group alone.
fn clusters(
    scene: &Scene,
    cuts: &ContactCuts,
    patch_size: f64,
    element_size: f64,
    angle_degrees: f64,
) -> Vec<Vec<Member>> {
    let surfaces = &scene.surfaces;
    let mut units: Vec<(Member, bool)> = Vec::with_capacity(surfaces.len());
    for (index, s) in surfaces.iter().enumerate() {
        let surface = index as u32;
        let plain = angle_degrees > 0.0 && s.vertices.len() <= 4 && s.emission == DVec3::ZERO;
        if plain && longest_edge(&s.vertices) > patch_size && is_thin(&s.vertices, element_size) {
            for piece in split_polygon(&s.vertices, patch_size) {
                let clusterable = cuts.cut(index, &piece).is_none();
                let member = Member {
                    surface,
                    piece: Some(piece),
                };
                units.push((member, clusterable));
            }
        } else {
            let clusterable = plain && longest_edge(&s.vertices) <= patch_size;
            units.push((
                Member {
                    surface,
                    piece: None,
                },
                clusterable,
            ));
        }
    }
    if !units.iter().any(|(_, clusterable)| *clusterable) {
        return units.into_iter().map(|(member, _)| vec![member]).collect();
    }
    // Members by shared (quantized) vertex.
    let extent = surfaces
        .iter()
        .flat_map(|s| &s.vertices)
        .fold(0.0f64, |m, v| m.max(v.abs().max_element()))
        .max(1e-9);
    let quantum = extent * 1e-7;
    let key = |p: DVec3| {
        let q = (p / quantum).round();
        [q.x as i64, q.y as i64, q.z as i64]
    };
    let mut by_vertex: std::collections::HashMap<[i64; 3], Vec<u32>> = Default::default();
    for (index, (member, clusterable)) in units.iter().enumerate() {
        if *clusterable {
            for v in member.polygon(scene) {
                by_vertex.entry(key(*v)).or_default().push(index as u32);
            }
        }
    }
    let min_cos = angle_degrees.to_radians().cos();
    let radius = 0.5 * patch_size;
    let normal = |unit: usize| surfaces[units[unit].0.surface as usize].normal();
    let centre = |unit: usize| centroid(units[unit].0.polygon(scene));
    // Whether a contact line parts unit `n` from any of `members`: never across a wall's foot
    // (though the wall stands on a seam), nor around a wall's end.
    let parted = |members: &[usize], n: usize| {
        let (candidate, candidate_centre) = (units[n].0.surface as usize, centre(n));
        members.iter().any(|&m| {
            let (member, member_centre) = (units[m].0.surface as usize, centre(m));
            cuts.separates(member, member_centre, candidate_centre, min_cos)
                || cuts.separates(candidate, member_centre, candidate_centre, min_cos)
        })
    };
    let mut assigned = vec![false; units.len()];
    let mut groups = Vec::new();
    for seed in 0..units.len() {
        if assigned[seed] {
            continue;
        }
        assigned[seed] = true;
        if !units[seed].1 {
            groups.push(vec![seed]);
            continue;
        }
        let (seed_normal, seed_centre) = (normal(seed), centre(seed));
        let mut members = vec![seed];
        // A surface's pieces join a cluster one at most: the pieces of one thin triangle,
        // together, are no rectangle and would shoot as though they were one surface's patch.
        let seed_unit = &units[seed].0;
        let mut pieces_of: Vec<u32> = seed_unit.piece.iter().map(|_| seed_unit.surface).collect();
        let mut next = 0;
        while next < members.len() {
            let current = members[next];
            next += 1;
            let mut neighbours: Vec<u32> = units[current]
                .0
                .polygon(scene)
                .iter()
                .flat_map(|v| by_vertex.get(&key(*v)).into_iter().flatten().copied())
                .collect();
            neighbours.sort_unstable();
            neighbours.dedup();
            for n in neighbours.into_iter().map(|n| n as usize) {
                let (candidate, candidate_centre) = (&units[n].0, centre(n));
                let is_piece = candidate.piece.is_some();
                if assigned[n]
                    || normal(n).dot(seed_normal) < min_cos
                    || (candidate_centre - seed_centre).length() > radius
                    || (is_piece && pieces_of.contains(&candidate.surface))
                    || parted(&members, n)
                {
                    continue;
                }
                if is_piece {
                    pieces_of.push(candidate.surface);
                }
                assigned[n] = true;
                members.push(n);
            }
        }
        groups.push(members);
    }
    let mut units: Vec<Option<Member>> = units.into_iter().map(|(m, _)| Some(m)).collect();
    groups
        .into_iter()
        .map(|group| {
            group
                .into_iter()
                .map(|unit| units[unit].take().expect("each unit in one group"))
                .collect()
        })
        .collect()
}

/// The rectangle that `polygons` tile, when they lie in one plane with normal `normal` and their
/// `area` fills the rectangle of their extent (to 1e-6): the outline a cluster of coplanar
/// pieces shoots from, instead of one member's. Its sides are tried along each edge of the
/// first polygon. The area test assumes the members do not overlap (coincident faces are left
/// out before: [`ContactCuts::is_covered`]).
fn tiled_rectangle(polygons: &[&[DVec3]], normal: DVec3, area: f64) -> Option<Vec<DVec3>> {
    let origin = *polygons.first()?.first()?;
    let points = || polygons.iter().flat_map(|p| p.iter().copied());
    let extent = points().fold(0.0f64, |m, v| m.max((v - origin).length()));
    if area.is_nan()
        || area <= 0.0
        || points().any(|v| (v - origin).dot(normal).abs() > 1e-9 * extent)
    {
        return None;
    }
    let first = polygons[0];
    (0..first.len()).find_map(|k| {
        let u = (first[(k + 1) % first.len()] - first[k])
            .reject_from_normalized(normal)
            .normalize_or_zero();
        if u == DVec3::ZERO {
            return None;
        }
        let w = normal.cross(u);
        let (mut lo, mut hi) = (DVec2::INFINITY, DVec2::NEG_INFINITY);
        for v in points() {
            let p = DVec2::new((v - origin).dot(u), (v - origin).dot(w));
            lo = lo.min(p);
            hi = hi.max(p);
        }
        let size = hi - lo;
        // Lifted off the members' plane by far more than rounding (and far less than anything
        // seen): a ray shot from inside another member's outline would otherwise hit that
        // member at t ≈ 0 on a tilted plane, where its points lie a rounding off the plane.
        let lift = normal * (1e-9 * points().fold(0.0f64, |m, v| m.max(v.abs().max_element())));
        let corner = |a: f64, b: f64| origin + u * a + w * b + lift;
        ((size.x * size.y - area).abs() <= 1e-6 * area).then(|| {
            vec![
                corner(lo.x, lo.y),
                corner(hi.x, lo.y),
                corner(hi.x, hi.y),
                corner(lo.x, hi.y),
            ]
        })
    })
}

/// The length of a polygon's longest edge.
fn longest_edge(v: &[DVec3]) -> f64 {
    (0..v.len())
        .map(|k| (v[(k + 1) % v.len()] - v[k]).length())
        .fold(0.0, f64::max)
}

/// Cuts a convex polygon into pieces whose edges are at most about `size` long.
fn split_polygon(vertices: &[DVec3], size: f64) -> Vec<Vec<DVec3>> {
    // Already small enough (a facet of a tessellated curved mesh, say): one patch, whatever its
    // shape, instead of its fan's triangles.
    let n = vertices.len();
    let longest = longest_edge(vertices);
    if n <= 4 && longest <= size {
        return vec![vertices.to_vec()];
    }
    if vertices.len() == 4 && is_parallelogram(vertices) {
        let (u, v) = (vertices[1] - vertices[0], vertices[3] - vertices[0]);
        let nu = divisions(u.length(), size);
        let nv = divisions(v.length(), size);
        return grid(vertices[0], u, v, nu, nv);
    }
    let mut pieces = Vec::new();
    for i in 1..vertices.len() - 1 {
        let triangle = [vertices[0], vertices[i], vertices[i + 1]];
        let longest = longest_edge(&triangle);
        pieces.extend(triangle_grid(triangle, divisions(longest, size)));
    }
    pieces
}

/// Cuts a triangle or parallelogram into `n` × `n` similar pieces, any other convex quad into
/// its two triangles' pieces; `n` = 1 keeps the polygon whole.
fn split_into_grid(vertices: &[DVec3], n: usize) -> Vec<Vec<DVec3>> {
    if n <= 1 {
        return vec![vertices.to_vec()];
    }
    if vertices.len() == 4 && is_parallelogram(vertices) {
        let (u, v) = (vertices[1] - vertices[0], vertices[3] - vertices[0]);
        return grid(vertices[0], u, v, n, n);
    }
    (1..vertices.len() - 1)
        .flat_map(|i| triangle_grid([vertices[0], vertices[i], vertices[i + 1]], n))
        .collect()
}

fn divisions(length: f64, size: f64) -> usize {
    ((length / size).ceil() as usize).clamp(1, 1 << 16)
}

pub(crate) fn is_parallelogram(v: &[DVec3]) -> bool {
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

    #[test]
    fn facets_of_a_curved_mesh_cluster_into_patches_within_the_angle() {
        let mut surfaces = Vec::new();
        crate::scenes::room::lathe(
            "ball",
            DVec3::ZERO,
            &(0..=16)
                .map(|k| {
                    let polar = std::f64::consts::PI * k as f64 / 16.0;
                    let r = if k == 0 || k == 16 {
                        0.0
                    } else {
                        0.3 * polar.sin()
                    };
                    (r, 0.3 * (1.0 - polar.cos()))
                })
                .collect::<Vec<_>>(),
            32,
            DVec3::splat(0.5),
            &mut surfaces,
        );
        let scene = Scene::new(surfaces);
        // A ball of 0.3 m in a room of 0.25 m patches (alone, its 6 cm facets would read as
        // kilometres: `Scene::unit_scale`).
        let settings = SubdivisionSettings {
            patch_size: Some(0.25),
            ..SubdivisionSettings::default()
        };
        let d = Discretization::uniform(&scene, &settings).unwrap();
        // Every facet is one element (all are smaller than an element), each in one patch.
        assert_eq!(d.elements.len(), scene.surfaces.len());
        let mut seen = vec![0; scene.surfaces.len()];
        for e in &d.elements {
            seen[e.surface as usize] += 1;
        }
        assert!(seen.iter().all(|n| *n == 1));
        assert!(
            d.patches.len() * 8 < scene.surfaces.len(),
            "{} patches",
            d.patches.len()
        );
        let min_cos = (2.0 * settings.cluster_angle_degrees).to_radians().cos();
        for (p, patch) in d.patches.iter().enumerate() {
            let range =
                patch.first_element as usize..(patch.first_element + patch.element_count) as usize;
            let members = &d.elements[range];
            assert!(members.iter().all(|e| e.patch == p as u32));
            let area: f64 = members.iter().map(|e| e.area).sum();
            assert!((area - patch.area).abs() < 1e-12 * area.max(1e-12));
            // The shooter is a member, with its own plane; members turn at most twice the angle
            // from each other (each at most the angle from the first).
            assert!(members.iter().any(|e| e.surface == patch.surface));
            assert_eq!(
                patch.normal,
                scene.surfaces[patch.surface as usize].normal()
            );
            for a in members {
                for b in members {
                    assert!(a.normal.dot(b.normal) >= min_cos - 1e-12);
                }
            }
        }
        // Off, every facet shoots on its own.
        let single = Discretization::uniform(
            &scene,
            &SubdivisionSettings {
                cluster_angle_degrees: 0.0,
                ..settings
            },
        )
        .unwrap();
        assert_eq!(single.patches.len(), scene.surfaces.len());
        // Deterministic.
        let again = Discretization::uniform(&scene, &settings).unwrap();
        assert_eq!(again.patches, d.patches);
    }

    #[test]
    fn thin_strips_cluster_into_patches_shot_from_the_rectangle_they_tile() {
        // A unit floor laid in 100 strips 1 cm wide, in 0.25 m patches: each strip alone would
        // be 4 patches 1 cm wide, 400 in all.
        let grey = DVec3::splat(0.5);
        let strip = |i: usize| {
            let (x0, x1) = (i as f64 * 0.01, (i + 1) as f64 * 0.01);
            Surface::new(
                format!("strip {i}"),
                vec![
                    DVec3::new(x0, 0.0, 0.0),
                    DVec3::new(x0, 0.0, 1.0),
                    DVec3::new(x1, 0.0, 1.0),
                    DVec3::new(x1, 0.0, 0.0),
                ],
                grey,
                DVec3::ZERO,
            )
        };
        let scene = Scene::new((0..100).map(strip).collect());
        let settings = SubdivisionSettings {
            patch_size: Some(0.25),
            ..SubdivisionSettings::default()
        };
        let d = Discretization::uniform(&scene, &settings).unwrap();
        // Strips within half a patch of a cluster's first: 0.25 m by 0.13 m, 4 × 8 of them.
        assert_eq!(d.patches.len(), 32);
        assert_eq!(d.elements.len() as u64, element_count(&scene, &settings));
        let total: f64 = d.patches.iter().map(|p| p.area).sum();
        assert!((total - 1.0).abs() < 1e-12, "{total}");
        for (p, patch) in d.patches.iter().enumerate() {
            // Each shoots from the rectangle its strips tile, facing up like them.
            assert_eq!(patch.vertices.len(), 4);
            assert!(is_parallelogram(&patch.vertices));
            let outline = newell(&patch.vertices);
            assert!((0.5 * outline.length() - patch.area).abs() < 1e-9 * patch.area);
            assert!(outline.normalize().dot(patch.normal) > 1.0 - 1e-12);
            assert_eq!(patch.normal, DVec3::Y);
            let range =
                patch.first_element as usize..(patch.first_element + patch.element_count) as usize;
            let (lo, hi) = patch
                .vertices
                .iter()
                .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), v| {
                    (lo.min(*v), hi.max(*v))
                });
            // Lifted off the floor by a rounding's worth, no more.
            assert!(lo.y > 0.0 && hi.y < 1e-8, "{lo} {hi}");
            for e in &d.elements[range] {
                assert_eq!(e.patch, p as u32);
                let c = e.centroid;
                assert!(c.x >= lo.x && c.x <= hi.x && c.z >= lo.z && c.z <= hi.z);
            }
        }
        // Not tiling a rectangle (a 1 cm tile beside the first strip's corner), a cluster shoots
        // from a member, as curved facets do.
        let mut notched: Vec<Surface> = (0..100).map(strip).collect();
        notched.push(Surface::new(
            "tile",
            vec![
                DVec3::new(-0.01, 0.0, 0.0),
                DVec3::new(-0.01, 0.0, 0.01),
                DVec3::new(0.0, 0.0, 0.01),
                DVec3::ZERO,
            ],
            grey,
            DVec3::ZERO,
        ));
        let d = Discretization::uniform(&Scene::new(notched), &settings).unwrap();
        assert_eq!(d.patches.len(), 32);
        assert!(d.patches.iter().any(|p| {
            let area = 0.5 * newell(&p.vertices).length();
            (area - 0.0025).abs() < 1e-12 && p.area > 0.003
        }));
        // With clustering off, every piece shoots alone.
        let alone = Discretization::uniform(
            &scene,
            &SubdivisionSettings {
                cluster_angle_degrees: 0.0,
                ..settings
            },
        )
        .unwrap();
        assert_eq!(alone.patches.len(), 400);
    }
}
