//! Adaptive refinement: the element mesh follows the light, so a bake models only what the
//! scene needs.
//!
//! Patches (shooters) stay as [`Discretization::uniform`] cut them; elements (receivers) start
//! coarse and are split where the solution changes — the adaptive substructuring of Cohen,
//! Greenberg, Immel & Brock (1986) §4. Data flow, one pass: elements → solve → [`Marks`] →
//! [`AdaptiveMesh::split`] → elements → solve …, until nothing is marked, the element budget is
//! spent or the passes run out. Before the first solve, elements against another surface are
//! split once ([`AdaptiveMesh::mark_contacts`]).
//!
//! What marks an element, each scored as an irradiance difference (luminance, W/m²) and kept
//! when the score exceeds `gradient_threshold` × Ē, the scene's area-mean irradiance of the
//! field the texels interpolate:
//! - **gradient**: the largest |ΔE_k − ∇E · d_k| over its neighbours k on the same smooth
//!   surface (within [`crate::core::field::SMOOTHING_ANGLE_DEGREES`]; offset d_k, difference
//!   ΔE_k), ∇E the least-squares gradient that best fits them: what departs from light varying
//!   linearly, which the field reconstructs exactly — a bend, a penumbra, a peak, not an even
//!   ramp. An element with fewer than three such neighbours (a light panel, a box's face one
//!   element wide) is a constant or a plane the neighbours fix exactly, so no departure can
//!   show: its score is instead half the range, over its corners, of the unoccluded light from
//!   the visibility sources, Σ_j B_j F(x_c → j);
//! - **visibility**: one of the brightest patches is seen from some of its corners and not from
//!   others — a shadow boundary crosses it; the score is what such shadows can take away,
//!   Σ B_j F(x→j) over those sources (Lambert's point-to-polygon form factor at its centroid);
//!   emitters' own light counts only when the elements carry direct light;
//! - **contact**: another surface reaches closer to its centroid than its own size, in front of
//!   it (room corners, an object standing on a floor): irradiance there varies on the scale of
//!   that distance. Geometric, so it is used before the first solve;
//! - **direct** (only when the elements carry direct light, [`DirectCheck`]): the largest
//!   difference, at four points inside the element, between the field's direct light and the
//!   exact direct light there — the interpolation error measured, not estimated.
//!
//! With the bake's default per-texel direct light ([`crate::core::field`]) the shadows of
//! emitters and punctual lights need no elements: only those of reflected light do.
//!
//! Shooters follow too: a patch that is a single element splits with it, up to
//! `patch_splits` times (not emitters, whose patches carry the direct light's shadow-ray
//! targets), so where refinement goes the light is also shot from finer patches.
//!
//! Skipped (never split): occluder-only surfaces (they block light and reflect it at the
//! coarsest resolution, but get no lightmap); surfaces that face nothing (every hemisphere ray
//! escapes and no punctual light reaches them: their irradiance is zero); sealed elements
//! (another surface lies against their front: the bottom of a box and the floor beneath it).
//!
//! Split rule and the minimum-angle bound: a triangle splits at its edge midpoints into four
//! triangles similar to it, a parallelogram at its midlines into four similar parallelograms,
//! any other quad once along its Delaunay diagonal (the one that maximises the smaller of the
//! two triangles' minimum angles) into two triangles. Similar children keep their parent's
//! angles, so every element's minimum angle is at least [`AdaptiveMesh::min_angle_bound`] of the
//! initial element it came from — the initial element's own minimum angle, or its Delaunay
//! split's — at any depth: refinement makes no slivers (tested).
//!
//! Budget and order: marked elements are split in order of the error they are expected to
//! remove, score² × area (the L² error of a constant across a jump of that size), ties by
//! index, while the mesh stays within `max_elements`; a split whose children would cover less
//! than `min_element_size`² (the bake raises it to one texel) is not made. Every step is a pure
//! function of the mesh and the solution, reductions in index order: refinement is
//! deterministic.

use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

use crate::core::contact::{Contacts, nearest_contacts};
use crate::core::field::{GradientFit, SMOOTHING_ANGLE_DEGREES, least_squares_gradient};
use crate::core::formfactor::ReceiverSet;
use crate::core::geometry::{Frame, centroid, hemisphere_strata, point_to_polygon_form_factor};
use crate::core::lights::PunctualLight;
use crate::core::patches::{Discretization, Element, Patch, is_parallelogram};
use crate::core::scene::Scene;
use crate::core::sealing::{is_sealed, sealed_fraction, sealing_gap};

/// Uniform elements, or elements refined where the light changes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[cfg_attr(feature = "bevy", derive(bevy::reflect::Reflect))]
#[serde(rename_all = "snake_case")]
pub enum SubdivisionMode {
    /// Every patch cut into the same number of elements ([`Discretization::uniform`]).
    #[default]
    Uniform,
    /// Start coarse, refine by gradient, visibility and contact (this module).
    Adaptive,
}

/// How adaptive refinement runs.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RefinementSettings {
    pub mode: SubdivisionMode,
    /// The element budget: no split takes the mesh past it.
    pub max_elements: usize,
    /// Solve-and-refine passes after the contact pass (each at most halves element edges).
    pub passes: u32,
    /// An element is marked when its score exceeds this fraction of the scene's mean irradiance
    /// in the field the texels interpolate (reflected light, or all of it when the elements
    /// carry direct light).
    pub gradient_threshold: f64,
    /// No element is split into children with an area below this squared (world units).
    pub min_element_size: f64,
    /// The brightest reflecting patches whose visibility is tested across each element.
    pub visibility_sources: usize,
    /// Weight of the contact score E_e (1 − d/h) of an element of size h at distance d from a
    /// corner or an object's foot; 0 leaves contacts to the gradient.
    pub contact_weight: f64,
    /// How many times a patch that is a single element splits with it (each split halves its
    /// edges): refinement then refines the shooters too, down to 2^−`patch_splits` of the
    /// patch size. 0 (the default) refines receivers only: finer shooters multiply the shots.
    #[serde(default)]
    pub patch_splits: u32,
}

impl Default for RefinementSettings {
    fn default() -> Self {
        Self {
            mode: SubdivisionMode::Uniform,
            max_elements: 250_000,
            passes: 2,
            gradient_threshold: 0.05,
            min_element_size: 0.0,
            visibility_sources: 8,
            contact_weight: 0.5,
            patch_splits: 0,
        }
    }
}

/// Why an element was marked.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Reason {
    Gradient,
    Visibility,
    Contact,
    /// The field's direct light departs from the exact direct light inside the element (only
    /// when the elements carry direct light).
    Direct,
}

/// What [`AdaptiveMesh::mark`] checks the elements' direct light against, when they carry it:
/// the field made of each element's direct irradiance, and the exact direct irradiance at a
/// point (point, normal, surface).
pub struct DirectCheck<'a> {
    pub field: &'a crate::core::field::ElementField,
    pub exact: &'a (dyn Fn(DVec3, DVec3, u32) -> DVec3 + Sync),
}

/// Marked elements, best first.
#[derive(Clone, Debug, Default)]
pub struct Marks {
    /// (element, score, reason), in split order.
    pub marked: Vec<(u32, f64, Reason)>,
}

impl Marks {
    pub fn count(&self, reason: Reason) -> usize {
        self.marked.iter().filter(|m| m.2 == reason).count()
    }
}

/// What refinement skipped, for the report.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Skipped {
    pub occluder_only_surfaces: usize,
    /// Surfaces whose hemisphere holds no geometry and no punctual light.
    pub unseen_surfaces: usize,
    /// Elements of the final mesh that are wholly sealed ([`crate::core::sealing`]): initial
    /// elements, and children of a split that lie wholly inside a sealed region.
    pub sealed_elements: usize,
}

/// An element mesh under refinement, with what it needs to go on: which elements may not be
/// split and which initial element each came from.
pub struct AdaptiveMesh<'a> {
    pub discretization: Discretization,
    /// Per element: never split (skipped, or its children would be too small).
    frozen: Vec<bool>,
    /// Per element: the index of the initial element it was cut from.
    root: Vec<u32>,
    /// Per initial element: the minimum-angle bound of everything cut from it (radians).
    root_angle_bound: Vec<f64>,
    /// The initial elements' geometry: rays for sealing, contact and visibility tests go
    /// through it (refinement does not change the surfaces).
    geometry: &'a ReceiverSet,
    /// One world-space tolerance: 1e-3 of the scene's extent.
    gap: f64,
    settings: RefinementSettings,
    pub skipped: Skipped,
    /// Per surface: it emits (its patches stay as they are: the exact direct light's shadow-ray
    /// targets are laid on them).
    emitting: Vec<bool>,
}

mod marking;

use marking::faces_nothing;

impl<'a> AdaptiveMesh<'a> {
    /// Takes the initial (coarse) mesh, and `geometry`, a receiver set of its elements, for rays,
    /// and decides what is skipped: `occluder_only` per surface,
    /// surfaces facing nothing (tested with hemisphere rays and `lights`), sealed elements.
    pub fn new(
        scene: &Scene,
        discretization: Discretization,
        occluder_only: &[bool],
        lights: &[PunctualLight],
        geometry: &'a ReceiverSet,
        settings: RefinementSettings,
    ) -> Self {
        let gap = sealing_gap(scene);
        let mut skipped = Skipped::default();
        let surface_count = scene.surfaces.len();
        let occluder = |s: usize| occluder_only.get(s).copied().unwrap_or(false);
        skipped.occluder_only_surfaces = (0..surface_count).filter(|&s| occluder(s)).count();
        let unseen: Vec<bool> = (0..surface_count)
            .into_par_iter()
            .map(|s| {
                !occluder(s)
                    && faces_nothing(&scene.surfaces[s].vertices, s as u32, geometry, lights, gap)
            })
            .collect();
        skipped.unseen_surfaces = unseen.iter().filter(|u| **u).count();
        let elements = &discretization.elements;
        let sealed: Vec<bool> = elements
            .par_iter()
            .map(|e| is_sealed(e, geometry, gap))
            .collect();
        skipped.sealed_elements = sealed.iter().filter(|s| **s).count();
        let frozen = elements
            .iter()
            .zip(&sealed)
            .map(|(e, sealed)| {
                let s = e.surface as usize;
                *sealed || occluder(s) || unseen[s]
            })
            .collect();
        let root_angle_bound = elements.iter().map(angle_bound_of).collect();
        let emitting = scene
            .surfaces
            .iter()
            .map(|s| s.emission != DVec3::ZERO)
            .collect();
        Self {
            emitting,
            root: (0..elements.len() as u32).collect(),
            frozen,
            root_angle_bound,
            geometry,
            gap,
            settings,
            skipped,
            discretization,
        }
    }

    pub fn element_count(&self) -> usize {
        self.discretization.elements.len()
    }

    /// The minimum-angle bound (radians) of element `index`: no angle of it is smaller.
    pub fn min_angle_bound(&self, index: usize) -> f64 {
        self.root_angle_bound[self.root[index] as usize]
    }

    /// The elements uniform subdivision would need to match the finest element here: every
    /// initial element cut as often as the most refined one.
    pub fn uniform_equivalent(&self) -> usize {
        let depth = self
            .discretization
            .elements
            .iter()
            .map(|e| e.level)
            .max()
            .unwrap_or(0);
        self.root_angle_bound.len() * 4usize.pow(depth as u32)
    }

    /// Splits marked elements in the marks' order while the budget lasts and this pass adds at
    /// most `pass_limit` elements; returns how many were split.
    pub fn split(&mut self, marks: &Marks, pass_limit: usize) -> usize {
        let d = &self.discretization;
        let min_area = self.settings.min_element_size.powi(2);
        let mut count = d.elements.len();
        let mut children: HashMap<u32, Vec<Element>> = HashMap::new();
        for &(j, _, _) in &marks.marked {
            if self.frozen[j as usize] {
                continue;
            }
            let parts = split_element(&d.elements[j as usize]);
            if parts.iter().any(|c| c.area < min_area) {
                continue;
            }
            let added = count + parts.len() - 1;
            if added > self.settings.max_elements || added - d.elements.len() > pass_limit {
                break;
            }
            count += parts.len() - 1;
            children.insert(j, parts);
        }
        if children.is_empty() {
            return 0;
        }
        let split = children.len();
        let mut out = Discretization {
            patches: Vec::with_capacity(d.patches.len()),
            elements: Vec::with_capacity(count),
        };
        let (mut frozen, mut root) = (Vec::with_capacity(count), Vec::with_capacity(count));
        let mut new_children = Vec::new();
        for patch in &d.patches {
            // A patch that is one element shoots as finely as it receives: when that element
            // splits (and the patch has split fewer than `patch_splits` times) its children
            // become patches too, so the shooters follow the light as the receivers do.
            let j = patch.first_element;
            if patch.element_count == 1
                && !self.emitting[patch.surface as usize]
                && (d.elements[j as usize].level as u32) < self.settings.patch_splits
                && d.elements[j as usize].vertices() == patch.vertices.as_slice()
                && let Some(parts) = children.remove(&j)
            {
                for child in parts {
                    new_children.push(out.elements.len());
                    out.patches.push(Patch {
                        vertices: child.vertices().to_vec(),
                        normal: patch.normal,
                        area: child.area,
                        surface: patch.surface,
                        first_element: out.elements.len() as u32,
                        element_count: 1,
                    });
                    out.elements.push(child);
                    frozen.push(false);
                    root.push(self.root[j as usize]);
                }
                continue;
            }
            let first = out.elements.len() as u32;
            for j in patch.first_element..patch.first_element + patch.element_count {
                match children.remove(&j) {
                    Some(parts) => {
                        for child in parts {
                            new_children.push(out.elements.len());
                            out.elements.push(child);
                            frozen.push(false);
                            root.push(self.root[j as usize]);
                        }
                    }
                    None => {
                        out.elements.push(d.elements[j as usize]);
                        frozen.push(self.frozen[j as usize]);
                        root.push(self.root[j as usize]);
                    }
                }
            }
            out.patches.push(Patch {
                first_element: first,
                element_count: out.elements.len() as u32 - first,
                ..patch.clone()
            });
        }
        // Patches were inserted: every element points at its patch's new index.
        for (p, patch) in out.patches.iter().enumerate() {
            let range =
                patch.first_element as usize..(patch.first_element + patch.element_count) as usize;
            for e in &mut out.elements[range] {
                e.patch = p as u32;
            }
        }
        // A child may lie wholly under another surface (the part of a floor under a box).
        let sealed: Vec<bool> = new_children
            .par_iter()
            .map(|&j| is_sealed(&out.elements[j], self.geometry, self.gap))
            .collect();
        for (&j, s) in new_children.iter().zip(sealed) {
            frozen[j] = s;
            self.skipped.sealed_elements += usize::from(s);
        }
        self.discretization = out;
        self.frozen = frozen;
        self.root = root;
        split
    }

    fn ordered(&self, mut marked: Vec<(u32, f64, Reason)>) -> Marks {
        let elements = &self.discretization.elements;
        marked.sort_by(|a, b| {
            let weight = |m: &(u32, f64, Reason)| m.1 * m.1 * elements[m.0 as usize].area;
            weight(b).total_cmp(&weight(a)).then(a.0.cmp(&b.0))
        });
        Marks { marked }
    }
}

/// The smallest interior angle of a polygon (radians).
pub fn min_angle(vertices: &[DVec3]) -> f64 {
    let n = vertices.len();
    (0..n)
        .map(|k| {
            let (prev, here, next) = (
                vertices[(k + n - 1) % n],
                vertices[k],
                vertices[(k + 1) % n],
            );
            (prev - here).angle_between(next - here)
        })
        .fold(f64::INFINITY, f64::min)
}

/// A non-parallelogram quad's two triangles along the diagonal that maximises their smaller
/// minimum angle (the Delaunay choice).
fn delaunay_split(v: &[DVec3]) -> [[DVec3; 3]; 2] {
    let a = [[v[0], v[1], v[2]], [v[0], v[2], v[3]]];
    let b = [[v[0], v[1], v[3]], [v[1], v[2], v[3]]];
    let worst = |t: &[[DVec3; 3]; 2]| min_angle(&t[0]).min(min_angle(&t[1]));
    if worst(&b) > worst(&a) { b } else { a }
}

/// What no element cut from `e` goes below (see the module docs).
fn angle_bound_of(e: &Element) -> f64 {
    let v = e.vertices();
    if v.len() == 4 && !is_parallelogram(v) {
        let [t0, t1] = delaunay_split(v);
        min_angle(v).min(min_angle(&t0)).min(min_angle(&t1))
    } else {
        min_angle(v)
    }
}

/// The children of one split (see the module docs): four similar pieces, or a quad's two
/// Delaunay triangles.
pub fn split_element(e: &Element) -> Vec<Element> {
    let v = e.vertices();
    let child = |vertices: &[DVec3]| Element::child_of(e, vertices);
    let mid = |a: DVec3, b: DVec3| (a + b) * 0.5;
    match v.len() {
        3 => {
            let (ab, bc, ca) = (mid(v[0], v[1]), mid(v[1], v[2]), mid(v[2], v[0]));
            vec![
                child(&[v[0], ab, ca]),
                child(&[ab, v[1], bc]),
                child(&[ca, bc, v[2]]),
                child(&[ab, bc, ca]),
            ]
        }
        _ if is_parallelogram(v) => {
            let (ab, bc, cd, da) = (
                mid(v[0], v[1]),
                mid(v[1], v[2]),
                mid(v[2], v[3]),
                mid(v[3], v[0]),
            );
            let o = mid(ab, cd);
            vec![
                child(&[v[0], ab, o, da]),
                child(&[ab, v[1], bc, o]),
                child(&[o, bc, v[2], cd]),
                child(&[da, o, cd, v[3]]),
            ]
        }
        _ => delaunay_split(v).iter().map(|t| child(t)).collect(),
    }
}

#[cfg(test)]
mod tests;
