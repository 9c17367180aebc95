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

/// The fewest smooth neighbours whose differences can depart from a fitted plane (two fix it).
const MIN_FIT_NEIGHBOURS: usize = 3;

/// Luminance of linear Rec. 709 RGB (ITU-R BT.709): what a difference in light is measured in.
fn luminance(c: DVec3) -> f64 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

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

    /// Elements partly sealed — another surface lies against some of them but not all (the
    /// outline of a box on a floor, of a light panel under a ceiling) — where the irradiance
    /// jumps from nothing to something. Geometry only: used before the first solve.
    pub fn mark_contacts(&self) -> Marks {
        let elements = &self.discretization.elements;
        let scored: Vec<Option<f64>> = elements
            .par_iter()
            .enumerate()
            .map(|(j, e)| {
                if self.frozen[j] {
                    return None;
                }
                let sealed = sealed_fraction(e, self.geometry, self.gap);
                // Or a surface lying against it nearer its centroid than its edges are: one
                // smaller than the element, between the sample points.
                let size = e.area.sqrt();
                let partly = (sealed > 0.0 && sealed < 1.0 - 1e-9)
                    || (sealed == 0.0
                        && self
                            .contacts(e, size)
                            .against
                            .is_some_and(|d| d < 0.5 * size));
                // The larger the sealed share, the larger the jump the element averages away.
                partly.then_some(0.5 + sealed)
            })
            .collect();
        let marked = scored
            .into_iter()
            .enumerate()
            .filter_map(|(j, s)| Some((j as u32, s?, Reason::Contact)))
            .collect();
        self.ordered(marked)
    }

    /// Marks by gradient, visibility and (with `direct`) direct-light error, from a solve on
    /// this mesh: per element the irradiance the texels interpolate (`field`: the indirect
    /// part, or all of it when the elements carry direct light) and its radiosity B, whose
    /// brightest patches are the visibility sources (an emitter's own emission, known from
    /// `scene`, among them only when the elements carry direct light, i.e. `direct` is given).
    pub fn mark(
        &self,
        scene: &Scene,
        field: &[DVec3],
        radiosity: &[DVec3],
        direct: Option<DirectCheck>,
    ) -> Marks {
        let emitters_are_sources = direct.is_some();
        let d = &self.discretization;
        let elements = &d.elements;
        assert_eq!(field.len(), elements.len(), "one value per element");
        let level: Vec<f64> = field.iter().map(|h| luminance(*h)).collect();
        let (mut weighted, mut area) = (0.0, 0.0);
        for (j, e) in elements.iter().enumerate() {
            if !self.frozen[j] {
                weighted += level[j] * e.area;
                area += e.area;
            }
        }
        let mean = if area > 0.0 { weighted / area } else { 0.0 };
        let threshold = self.settings.gradient_threshold * mean;
        if threshold <= 0.0 || !threshold.is_finite() {
            return Marks::default();
        }

        // Gradient: nodal means over smooth neighbours at each vertex.
        let quantum = self.gap * 1e-4;
        let key = |p: DVec3| {
            let q = (p / quantum).round();
            [q.x as i64, q.y as i64, q.z as i64]
        };
        let mut at_vertex: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
        for (j, e) in elements.iter().enumerate() {
            for v in e.vertices() {
                at_vertex.entry(key(*v)).or_default().push(j as u32);
            }
        }
        let smooth = SMOOTHING_ANGLE_DEGREES.to_radians().cos() - 1e-9;

        // Visibility sources: the brightest patches; their own emission counts only when the
        // elements carry direct light (otherwise it is exact per texel).
        // B_own = π L_e: the part of a patch's radiosity that it emits.
        let own_scale = if emitters_are_sources {
            0.0
        } else {
            std::f64::consts::PI
        };
        let mut sources: Vec<(usize, f64, f64)> = d
            .patches
            .iter()
            .enumerate()
            .filter_map(|(p, patch)| {
                let range = patch.first_element as usize
                    ..(patch.first_element + patch.element_count) as usize;
                let mut sum = 0.0;
                for j in range {
                    let e = &elements[j];
                    let own = scene.surfaces[e.surface as usize].emission * own_scale;
                    sum += luminance((radiosity[j] - own).max(DVec3::ZERO)) * e.area;
                }
                let b = sum / patch.area.max(1e-300);
                (sum > 0.0).then_some((p, sum, b))
            })
            .collect();
        sources.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        sources.truncate(self.settings.visibility_sources);
        let source_points: Vec<(DVec3, &Patch, f64)> = sources
            .iter()
            .map(|&(p, _, b)| {
                let patch = &d.patches[p];
                (centroid(&patch.vertices), patch, b)
            })
            .collect();

        let scored: Vec<Option<(f64, Reason)>> = elements
            .par_iter()
            .enumerate()
            .map(|(j, e)| {
                if self.frozen[j] {
                    return None;
                }
                // Gradient: the field reconstructs light that varies linearly exactly (the
                // gradient nodal rule, on any mesh), so what it gets wrong is what departs from
                // a linear model: the
                // largest |ΔE_k − ∇E · d_k| over the neighbours k (offset d_k, difference ΔE_k)
                // once the gradient ∇E that best fits them is taken out. A steep but even ramp
                // scores nothing; a bend, a penumbra or a peak does.
                let mut neighbours: Vec<u32> = e
                    .vertices()
                    .iter()
                    .flat_map(|v| at_vertex[&key(*v)].iter().copied())
                    .filter(|&k| {
                        k as usize != j && elements[k as usize].normal.dot(e.normal) >= smooth
                    })
                    .collect();
                neighbours.sort_unstable();
                neighbours.dedup();
                // Luminance differences in every channel: one fit serves.
                let offsets: Vec<(DVec3, DVec3)> = neighbours
                    .iter()
                    .map(|&k| {
                        let k = k as usize;
                        (
                            elements[k].centroid - e.centroid,
                            DVec3::splat(level[k] - level[j]),
                        )
                    })
                    .collect();
                // Fewer than three neighbours cannot show a departure from a plane (two fix one
                // exactly), and an element with none is a constant in the field — a light
                // panel, a box's face one element wide: there the score is how far the light
                // of the brightest patches strays across it from its mean.
                let gradient = if neighbours.len() < MIN_FIT_NEIGHBOURS {
                    self.source_variation(e, &source_points)
                } else {
                    let fitted =
                        least_squares_gradient(e.normal, &offsets, GradientFit::Anchored)[0];
                    offsets
                        .iter()
                        .fold(0.0f64, |m, &(d, x)| m.max((x.x - fitted.dot(d)).abs()))
                };
                // Direct: where the elements carry direct light, its interpolation error can be
                // measured, not guessed — at four points inside the element (its vertices a
                // quarter of the way in, not the points its mean was taken at), the largest
                // |E_field − E_exact| of the direct part.
                let direct_error = direct.as_ref().map_or(0.0, |check| {
                    e.vertices()
                        .iter()
                        .map(|v| {
                            let x = *v + (e.centroid - *v) * 0.25;
                            let field = check.field.sample(e.surface as usize, x);
                            let exact = (check.exact)(x, e.normal, e.surface);
                            (luminance(field) - luminance(exact)).abs()
                        })
                        .fold(0.0f64, f64::max)
                });
                let visibility = self.visibility_change(e, &source_points);
                // Near a corner or an object's foot the irradiance varies on the scale of the
                // distance d to it: over an element of size h > d by up to its own level, so
                // the interpolation error is of order E_e (1 − d/h).
                let size = e.area.sqrt();
                let contact = self.contacts(e, size).corner.map_or(0.0, |d| {
                    self.settings.contact_weight * level[j] * (1.0 - d / size)
                });
                let (score, reason) = [
                    (gradient, Reason::Gradient),
                    (visibility, Reason::Visibility),
                    (contact, Reason::Contact),
                    (direct_error, Reason::Direct),
                ]
                .into_iter()
                .fold(
                    (0.0, Reason::Gradient),
                    |best, c| if c.0 > best.0 { c } else { best },
                );
                (score > threshold).then_some((score, reason))
            })
            .collect();
        let marked = scored
            .into_iter()
            .enumerate()
            .filter_map(|(j, s)| s.map(|(score, reason)| (j as u32, score, reason)))
            .collect();
        self.ordered(marked)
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

    /// The nearest other surfaces within `size` of the element's centroid: one lying against
    /// its front (facing back at it, within the sealing gap), and one reaching in front of it
    /// from elsewhere (a wall at a corner, the side of an object standing on it).
    fn contacts(&self, e: &Element, size: f64) -> Contacts {
        nearest_contacts(
            self.geometry,
            e.centroid,
            e.normal,
            e.surface,
            size,
            self.gap,
        )
    }

    /// Half the range, over the element's corners, of the unoccluded irradiance from the
    /// visibility sources, Σ_j B_j F(x_c → j) (Lambert's point-to-polygon form factor): the most
    /// a constant misses of the light those patches cast across it.
    fn source_variation(&self, e: &Element, sources: &[(DVec3, &Patch, f64)]) -> f64 {
        let (mut low, mut high) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in e.vertices() {
            let corner = *v + (e.centroid - *v) * 0.05;
            let irradiance: f64 = sources
                .iter()
                .filter(|(_, patch, _)| patch.surface != e.surface)
                .map(|&(_, patch, b)| {
                    b * point_to_polygon_form_factor(corner, e.normal, &patch.vertices)
                })
                .sum();
            low = low.min(irradiance);
            high = high.max(irradiance);
        }
        if high > low { 0.5 * (high - low) } else { 0.0 }
    }

    /// The irradiance (luminance) from the sources whose visibility changes across `e`: what a
    /// shadow boundary there can take away; 0 when every corner sees every source alike.
    fn visibility_change(&self, e: &Element, sources: &[(DVec3, &Patch, f64)]) -> f64 {
        let corners: Vec<DVec3> = e
            .vertices()
            .iter()
            .map(|v| *v + (e.centroid - *v) * 0.05 + e.normal * (0.01 * self.gap))
            .collect();
        let mut lost = 0.0f64;
        for &(target, patch, b) in sources {
            if patch.surface == e.surface || e.normal.dot(target - e.centroid) <= self.gap {
                continue;
            }
            let mut seen = corners.iter().map(|&c| {
                let to = target - c;
                let distance = to.length();
                !self.geometry.occluded(
                    c,
                    to / distance,
                    distance * (1.0 - 1e-6),
                    [Some(e.surface), Some(patch.surface)],
                )
            });
            let first = seen.next().unwrap_or(true);
            if seen.any(|s| s != first) {
                lost += b * point_to_polygon_form_factor(e.centroid, e.normal, &patch.vertices);
            }
        }
        lost
    }
}

/// Whether the surface's front hemisphere holds nothing: rays from stratified points in
/// stratified cosine-weighted directions all escape, and no punctual light reaches any point.
fn faces_nothing(
    vertices: &[DVec3],
    surface: u32,
    geometry: &ReceiverSet,
    lights: &[PunctualLight],
    gap: f64,
) -> bool {
    let normal = crate::core::geometry::newell(vertices).normalize_or_zero();
    if normal == DVec3::ZERO {
        return false;
    }
    let frame = Frame::from_normal(normal);
    let centre = centroid(vertices);
    // A hair in front, so a surface lying against this one (behind or in front) is decided by
    // its side, not by a tie at distance zero.
    let mut points = vec![centre + normal * (0.01 * gap)];
    points.extend(
        vertices
            .iter()
            .map(|v| *v + (centre - *v) * 0.1 + normal * (0.01 * gap)),
    );
    points.into_iter().all(|p| {
        !lights.iter().any(|l| l.irradiance(p, normal).is_some())
            && hemisphere_strata(&frame, 4, 8)
                .all(|d| geometry.nearest_hit(p, d, Some(surface)).is_none())
    })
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
mod tests {
    use super::*;
    use crate::core::patches::SubdivisionSettings;
    use crate::core::scene::Surface;

    fn quad(a: DVec3, u: DVec3, v: DVec3) -> Vec<DVec3> {
        vec![a, a + u, a + u + v, a + v]
    }

    #[test]
    fn children_tile_their_parent_and_keep_its_angles() {
        let scene = Scene::new(vec![
            Surface::new(
                "parallelogram",
                quad(DVec3::ZERO, DVec3::X, DVec3::new(0.3, 0.0, 0.8)),
                DVec3::splat(0.5),
                DVec3::ZERO,
            ),
            Surface::new(
                "triangle",
                vec![
                    DVec3::Y,
                    DVec3::new(1.0, 1.0, 0.0),
                    DVec3::new(0.2, 1.0, 0.7),
                ],
                DVec3::splat(0.5),
                DVec3::ZERO,
            ),
            Surface::new(
                "trapezoid",
                vec![
                    DVec3::new(0.0, 2.0, 0.0),
                    DVec3::new(1.0, 2.0, 0.0),
                    DVec3::new(0.7, 2.0, 0.5),
                    DVec3::new(0.2, 2.0, 0.5),
                ],
                DVec3::splat(0.5),
                DVec3::ZERO,
            ),
        ]);
        let settings = SubdivisionSettings {
            patch_size: 10.0,
            elements_per_patch_edge: 1,
            ..SubdivisionSettings::default()
        };
        let d = Discretization::uniform(&scene, &settings).unwrap();
        for e in &d.elements {
            let bound = angle_bound_of(e);
            let mut generation = vec![*e];
            for depth in 1..=4u8 {
                generation = generation.iter().flat_map(split_element).collect();
                let area: f64 = generation.iter().map(|c| c.area).sum();
                assert!((area - e.area).abs() < 1e-12 * e.area.max(1.0));
                for c in &generation {
                    assert_eq!(c.level, depth);
                    assert_eq!((c.surface, c.patch), (e.surface, e.patch));
                    assert!(
                        c.normal.dot(e.normal) > 1.0 - 1e-12,
                        "children keep the plane"
                    );
                    assert!(min_angle(c.vertices()) >= bound - 1e-9, "no sliver");
                }
            }
        }
    }

    /// A floor (y = 0, up) under a light, and a closed block standing on it at `offset` (1 puts
    /// its sides on the floor's patch grid).
    fn open_box_with_block(offset: f64) -> Scene {
        let grey = DVec3::splat(0.5);
        let floor = Surface::new(
            "floor",
            quad(DVec3::ZERO, DVec3::Z * 4.0, DVec3::X * 4.0),
            grey,
            DVec3::ZERO,
        );
        let light = Surface::new(
            "light",
            quad(DVec3::new(1.5, 3.0, 1.5), DVec3::X, DVec3::Z),
            DVec3::ZERO,
            DVec3::splat(10.0),
        );
        let lo = DVec3::new(offset, 0.0, offset);
        let hi = lo + DVec3::ONE;
        let faces = [
            ("block bottom", quad(lo, DVec3::X, DVec3::Z)),
            (
                "block top",
                quad(DVec3::new(lo.x, hi.y, lo.z), DVec3::Z, DVec3::X),
            ),
            ("block -x", quad(lo, DVec3::Z, DVec3::Y)),
            (
                "block +x",
                quad(DVec3::new(hi.x, 0.0, lo.z), DVec3::Y, DVec3::Z),
            ),
            ("block -z", quad(lo, DVec3::Y, DVec3::X)),
            (
                "block +z",
                quad(DVec3::new(lo.x, 0.0, hi.z), DVec3::X, DVec3::Y),
            ),
        ];
        let mut surfaces = vec![floor, light];
        surfaces.extend(
            faces
                .into_iter()
                .map(|(n, v)| Surface::new(n, v, grey, DVec3::ZERO)),
        );
        Scene::new(surfaces)
    }

    fn coarse(scene: &Scene) -> Discretization {
        let settings = SubdivisionSettings {
            patch_size: 0.5,
            elements_per_patch_edge: 1,
            ..SubdivisionSettings::default()
        };
        Discretization::uniform(scene, &settings).unwrap()
    }

    fn mesh<'a>(
        scene: &Scene,
        geometry: &'a ReceiverSet,
        occluder_only: &[bool],
    ) -> AdaptiveMesh<'a> {
        AdaptiveMesh::new(
            scene,
            coarse(scene),
            occluder_only,
            &[],
            geometry,
            RefinementSettings::default(),
        )
    }

    #[test]
    fn sealed_and_unseen_faces_are_skipped_and_occluders_stay_coarse() {
        let scene = open_box_with_block(1.0);
        let geometry = ReceiverSet::from_elements(&coarse(&scene).elements);
        let mut occluder_only = vec![false; scene.surfaces.len()];
        occluder_only[3] = true; // the block's top
        let aligned = mesh(&scene, &geometry, &occluder_only);
        // The floor under the block (4 of its 64 patches) and the block's bottom (4) are sealed.
        assert_eq!(aligned.skipped.sealed_elements, 8);
        // Only the block's bottom faces nothing (it looks down under the floor); flip the light
        // to face the sky and it faces nothing too.
        assert_eq!(aligned.skipped.unseen_surfaces, 1);
        assert_eq!(aligned.skipped.occluder_only_surfaces, 1);
        assert!(
            aligned
                .frozen
                .iter()
                .zip(&aligned.discretization.elements)
                .all(|(f, e)| *f || e.surface != 3)
        );
        // On the grid, no element straddles the block's outline: no contact to split.
        assert_eq!(aligned.mark_contacts().marked.len(), 0);
        let mut flipped = scene.clone();
        flipped.surfaces[1].vertices.reverse();
        let flipped_geometry = ReceiverSet::from_elements(&coarse(&flipped).elements);
        assert_eq!(
            mesh(&flipped, &flipped_geometry, &occluder_only)
                .skipped
                .unseen_surfaces,
            2
        );

        // Off the grid, the floor elements the outline crosses are marked, and only they.
        let scene = open_box_with_block(1.1);
        let geometry = ReceiverSet::from_elements(&coarse(&scene).elements);
        let shifted = mesh(&scene, &geometry, &occluder_only);
        // One floor patch lies wholly under the block, plus the block's bottom.
        assert_eq!(shifted.skipped.sealed_elements, 5);
        let marks = shifted.mark_contacts();
        let straddling: Vec<u32> = (0..shifted.element_count() as u32)
            .filter(|&j| {
                let e = &shifted.discretization.elements[j as usize];
                let crosses = |x: f64| {
                    (1.1..2.1).contains(&x) || (x - 1.1).abs() < 0.25 || (x - 2.1).abs() < 0.25
                };
                let on_line = |x: f64| (x - 1.1).abs() < 0.25 || (x - 2.1).abs() < 0.25;
                let c = e.centroid;
                e.surface == 0 && crosses(c.x) && crosses(c.z) && (on_line(c.x) || on_line(c.z))
            })
            .collect();
        let mut marked: Vec<u32> = marks.marked.iter().map(|m| m.0).collect();
        marked.sort_unstable();
        assert_eq!(marked, straddling);
        assert_eq!(marked.len(), 8);
    }

    #[test]
    fn splitting_respects_the_budget_and_the_minimum_size_and_is_deterministic() {
        let scene = open_box_with_block(1.1);
        let geometry = ReceiverSet::from_elements(&coarse(&scene).elements);
        let run = |max_elements: usize, min_element_size: f64| {
            let settings = RefinementSettings {
                mode: SubdivisionMode::Adaptive,
                max_elements,
                min_element_size,
                ..RefinementSettings::default()
            };
            let mut mesh = AdaptiveMesh::new(&scene, coarse(&scene), &[], &[], &geometry, settings);
            for _ in 0..6 {
                let marks = mesh.mark_contacts();
                mesh.split(&marks, usize::MAX);
            }
            mesh
        };
        let initial = coarse(&scene).elements.len();
        let budget = initial + 60;
        let a = run(budget, 0.0);
        assert!(a.element_count() <= budget && a.element_count() > initial);
        let b = run(budget, 0.0);
        assert_eq!(a.discretization.elements, b.discretization.elements);
        // Children never cover less than min_element_size².
        let c = run(100_000, 0.1);
        assert!(
            c.discretization
                .elements
                .iter()
                .all(|e| e.area >= 0.01 - 1e-12)
        );
        assert!(c.element_count() > initial);
        // Patches keep contiguous element ranges covering their area.
        for patch in &c.discretization.patches {
            let range =
                patch.first_element as usize..(patch.first_element + patch.element_count) as usize;
            let area: f64 = c.discretization.elements[range]
                .iter()
                .map(|e| e.area)
                .sum();
            assert!((area - patch.area).abs() < 1e-9);
        }
    }

    #[test]
    fn an_element_without_neighbours_to_fit_is_scored_by_the_light_across_it() {
        // The block's faces are one element each (no smooth neighbours), the floor's 16 have
        // three or more; the floor is the only bright patch and the field is flat everywhere,
        // so no neighbour can show a departure: only the faces whose corners see the floor
        // differently (its sides: the bottom sees half of it, the top far less) are marked.
        let scene = open_box_with_block(1.1);
        let settings = SubdivisionSettings {
            patch_size: 1.0,
            elements_per_patch_edge: 1,
            ..SubdivisionSettings::default()
        };
        let marks_at = |per_edge: usize| {
            let d = Discretization::uniform(
                &scene,
                &SubdivisionSettings {
                    elements_per_patch_edge: per_edge,
                    ..settings
                },
            )
            .unwrap();
            let geometry = ReceiverSet::from_elements(&d.elements);
            let refinement = RefinementSettings {
                mode: SubdivisionMode::Adaptive,
                contact_weight: 0.0,
                visibility_sources: 64,
                ..RefinementSettings::default()
            };
            let mesh = AdaptiveMesh::new(&scene, d.clone(), &[], &[], &geometry, refinement);
            let field = vec![DVec3::ONE; d.elements.len()];
            let radiosity: Vec<DVec3> = d
                .elements
                .iter()
                .map(|e| {
                    if e.surface == 0 {
                        DVec3::ONE
                    } else {
                        DVec3::ZERO
                    }
                })
                .collect();
            let marks = mesh.mark(&scene, &field, &radiosity, None);
            marks
                .marked
                .iter()
                .map(|&(j, _, reason)| (d.elements[j as usize].surface, reason))
                .collect::<Vec<_>>()
        };
        let one = marks_at(1);
        let mut sides: Vec<u32> = one
            .iter()
            .filter(|(_, reason)| *reason == Reason::Gradient)
            .map(|(s, _)| *s)
            .collect();
        sides.sort_unstable();
        assert_eq!(
            sides,
            vec![4, 5, 6, 7],
            "the block's four sides, nothing else"
        );
        // Two elements per patch edge: every element has three neighbours or more, the field is
        // flat, and nothing departs from it.
        let two = marks_at(2);
        assert!(two.iter().all(|(_, reason)| *reason != Reason::Gradient));
    }

    #[test]
    fn a_single_element_patch_splits_with_its_element_as_often_as_allowed() {
        let scene = open_box_with_block(1.1);
        let geometry = ReceiverSet::from_elements(&coarse(&scene).elements);
        let settings = RefinementSettings {
            mode: SubdivisionMode::Adaptive,
            patch_splits: 1,
            ..RefinementSettings::default()
        };
        let mut mesh = AdaptiveMesh::new(&scene, coarse(&scene), &[], &[], &geometry, settings);
        let (patches, elements) = (
            mesh.discretization.patches.len(),
            mesh.discretization.elements.len(),
        );
        assert_eq!(patches, elements, "one element per patch");
        let first = (0..elements as u32)
            .find(|&j| !mesh.frozen[j as usize])
            .expect("an open element");
        let mark = |j: u32| Marks {
            marked: vec![(j, 1.0, Reason::Gradient)],
        };
        assert_eq!(mesh.split(&mark(first), usize::MAX), 1);
        let d = &mesh.discretization;
        // Its four children are four patches, each its own single element.
        assert_eq!(
            (d.patches.len(), d.elements.len()),
            (patches + 3, elements + 3)
        );
        for (p, patch) in d.patches.iter().enumerate() {
            assert_eq!(patch.element_count, 1);
            let e = &d.elements[patch.first_element as usize];
            assert_eq!(e.patch as usize, p);
            assert_eq!(e.vertices(), patch.vertices.as_slice());
            assert!((e.area - patch.area).abs() < 1e-12);
        }
        // A child is at the limit: it splits as an element, its patch stays whole.
        let child = d.elements.iter().position(|e| e.level == 1).unwrap() as u32;
        assert_eq!(mesh.split(&mark(child), usize::MAX), 1);
        let d = &mesh.discretization;
        assert_eq!(
            (d.patches.len(), d.elements.len()),
            (patches + 3, elements + 6)
        );
        let split = &d.patches[d.elements[child as usize].patch as usize];
        assert_eq!(split.element_count, 4);
        for (j, e) in d.elements.iter().enumerate() {
            let patch = &d.patches[e.patch as usize];
            assert!(
                (patch.first_element..patch.first_element + patch.element_count)
                    .contains(&(j as u32))
            );
        }
    }
}
