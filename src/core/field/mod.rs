//! The element field: the element solution made continuous over each surface, so that texels,
//! probes and refinement read light at any point.
//!
//! A point's irradiance is E = E_direct + E_indirect. E_direct is computed at the point
//! (`crate::bake::direct`), or with `DirectLighting::Elements` carried by the elements and
//! interpolated here with the rest:
//! - E_indirect, which is smooth, is interpolated from the elements (H_j minus its direct part):
//!   each element vertex (node) gets a value from the elements that share it on the same smooth
//!   surface — normals within [`SMOOTHING_ANGLE_DEGREES`], so the facets of a curved mesh share
//!   their edges' values and a box's faces do not (Gouraud-style nodal averaging, Cohen &
//!   Wallace 1993 §8.3) — by a [`NodalRule`], and a point is interpolated linearly (triangles)
//!   or bilinearly (parallelograms) from its element's vertices. Vertices are matched by
//!   position across surfaces, so the field is continuous across the triangles of a mesh and
//!   across UV seams: they are the same world-space vertices. Where a vertex lies inside a
//!   smooth neighbour's edge (a T-junction: refinement stopped on one side, a contact cut one
//!   patch and not the next, two surfaces of one plane were cut differently), it takes that
//!   edge's interpolated value, so the field stays continuous there too.
//! - Sealed light ([`crate::core::sealing::point_is_sealed`]): a point another surface lies against or
//!   encloses gets no indirect light (the floor under a box); an element partly sealed received
//!   its power on its open part, which therefore gets its value / (1 − sealed fraction).
//!
//! The bake uses [`NodalRule::Gradient`]: each element carried to the node along its fitted
//! gradient, so the field is exact for linearly varying light out to a surface's outline and on
//! graded meshes. On the Cornell box (accurate solver, 3 elements per 0.25 m patch edge) it
//! lowers the probe error against gathered probes from 1.86% ([`NodalRule::Mean`]) to 1.10%
//! (docs/studies/adaptive.md). Where the elements carry direct light it uses [`NodalRule::Conserving`],
//! the same nodes relaxed until each element's interpolated mean is its value (with the
//! accurate solver, 2 elements per patch edge: 5.05% → 3.87%).
//!
//! Limits: nodal averaging blurs light over about one element, and what varies faster than
//! linearly within an element (the last centimetres of a concave corner) is not followed; the
//! gradient rule carries an element's bias along with its value (the default solver's near-field
//! quadrature bias beside a contact reaches a closed box's outline as 1.5% at worst, test
//! `every_texel_of_a_closed_box_holds_the_closed_form`); a T-junction is made continuous only
//! where the vertex lies on the other element's edge within 4 × 10⁻⁷ of the scene's extent
//! (two surfaces of one plane that merely overlap keep a step); the conserving rule's two sweeps remove only part of a residual that alternates
//! from element to element (a checkerboard of nodal values changes no element's mean, so such
//! modes relax slowly; the test penumbra's worst element keeps 0.019 of its 0.044).

use glam::{DVec2, DVec3};
use serde::{Deserialize, Serialize};

use crate::core::geometry::Frame;
use crate::core::patches::Discretization;

mod gradient;
mod nodes;

pub use gradient::{GRADIENT_SIGNIFICANCE, ONE_LINE_SPREAD};
pub(crate) use gradient::{GradientFit, guided_gradient, least_squares_gradient};
use nodes::Nodes;

/// A per-element quantity made continuous over each plane.
pub struct ElementField {
    shapes: Vec<ElementShape>,
    surfaces: Vec<SurfaceIndex>,
}

#[derive(Clone, Copy)]
struct ElementShape {
    origin: DVec3,
    u: DVec3,
    v: DVec3,
    triangle: bool,
    nodal: [DVec3; 4],
}

impl ElementShape {
    /// (s, t) with p ≈ origin + s·u + t·v, least squares in the element's plane.
    fn parameters(&self, p: DVec3) -> DVec2 {
        let w = p - self.origin;
        let (uu, uv, vv) = (self.u.dot(self.u), self.u.dot(self.v), self.v.dot(self.v));
        let (wu, wv) = (w.dot(self.u), w.dot(self.v));
        let det = uu * vv - uv * uv;
        if det == 0.0 {
            return DVec2::ZERO;
        }
        DVec2::new((vv * wu - uv * wv) / det, (uu * wv - uv * wu) / det)
    }

    /// How far (in parameter units) (s, t) lies outside the element; 0 inside.
    fn outside(&self, st: DVec2) -> f64 {
        let below = (-st.x).max(0.0) + (-st.y).max(0.0);
        if self.triangle {
            below + (st.x + st.y - 1.0).max(0.0)
        } else {
            below + (st.x - 1.0).max(0.0) + (st.y - 1.0).max(0.0)
        }
    }

    fn interpolate(&self, st: DVec2) -> DVec3 {
        let n = &self.nodal;
        if self.triangle {
            let (mut s, mut t) = (st.x.max(0.0), st.y.max(0.0));
            let sum = s + t;
            if sum > 1.0 {
                s /= sum;
                t /= sum;
            }
            n[0] * (1.0 - s - t) + n[1] * s + n[2] * t
        } else {
            let (s, t) = (st.x.clamp(0.0, 1.0), st.y.clamp(0.0, 1.0));
            n[0] * ((1.0 - s) * (1.0 - t))
                + n[1] * (s * (1.0 - t))
                + n[2] * (s * t)
                + n[3] * ((1.0 - s) * t)
        }
    }
}

/// A uniform 2D grid over one surface's elements, in the surface's plane.
struct SurfaceIndex {
    frame: Frame,
    origin: DVec3,
    lo: DVec2,
    cell: f64,
    size: (usize, usize),
    cells: Vec<Vec<u32>>,
}

impl SurfaceIndex {
    fn to_plane(&self, p: DVec3) -> DVec2 {
        let l = self.frame.to_local(p - self.origin);
        DVec2::new(l.x, l.y)
    }

    fn cell_of(&self, q: DVec2) -> usize {
        let i = (((q.x - self.lo.x) / self.cell).floor().max(0.0) as usize).min(self.size.0 - 1);
        let j = (((q.y - self.lo.y) / self.cell).floor().max(0.0) as usize).min(self.size.1 - 1);
        j * self.size.0 + i
    }
}

/// How a node gets its value from the elements that meet there.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum NodalRule {
    /// The elements' values, weighted by 1 / |v − c_j|: smooth, but one-sided along a
    /// surface's outline (it stops about half an element short of the light's change there)
    /// and biased toward a coarse neighbour's centre on graded meshes.
    Mean,
    /// Each element's value carried along its least-squares gradient to the node,
    /// E_j + ∇E_j · (v − c_j), gradients the neighbours cannot tell from noise shrunk away,
    /// clamped to the elements' range inside a surface: exact for linearly varying light on
    /// any mesh grading and out to the outline. What the bake uses for reflected light alone
    /// (`crate::bake::BakeSettings::field_rule`).
    Gradient,
    /// The gradient rule's nodes, then relaxed so that every element's interpolated mean is its
    /// own value ([`CONSERVING_SWEEPS`] Jacobi sweeps): each node moves by the area-weighted
    /// mean of its elements' residuals E_j − Ē_j, Ē_j the mean of the element's nodal values
    /// (the exact mean of its linear or bilinear interpolant). For fields whose element values
    /// are accurate means of light that bends inside them — direct light carried by the
    /// elements, a penumbra across elements near the minimum size, where the gradient rule
    /// pulls the nodes toward the lit side — so the field keeps each element's power. What the
    /// bake uses when the elements carry direct light.
    Conserving,
}

/// Jacobi sweeps of [`NodalRule::Conserving`]. Each sweep removes most of the residual an
/// element's own nodes can remove; what is left alternates from element to element, a mode
/// further sweeps relax only slowly (see the module's limits), so two are kept.
pub const CONSERVING_SWEEPS: usize = 2;

/// Elements whose normals differ by less than this share nodal values: the facets of a curved
/// mesh get one continuous field, the faces of a box (90°) keep their own. Between a 12-sided
/// column's 30° (smooth, with room for f32 rounding of its normals) and an octagon's 45°.
pub const SMOOTHING_ANGLE_DEGREES: f64 = 40.0;

impl ElementField {
    /// Makes `per_element` continuous (nodal averaging per smooth surface, see the module docs).
    /// `sealed` (empty for none) is each element's sealed fraction, the part of it that gets no
    /// light because a surface lies against it or encloses it
    /// ([`crate::core::sealing::sealed_fraction`]). A partly sealed element received its power on its
    /// open part only, so that part's irradiance is its value / (1 − fraction); a wholly sealed
    /// one keeps its value but gives none to its neighbours' nodes, so the field does not ramp
    /// down into the light next to a box standing on the floor.
    pub fn new(
        discretization: &Discretization,
        surfaces: usize,
        per_element: &[DVec3],
        sealed: &[f64],
        rule: NodalRule,
    ) -> Self {
        Self::guided(discretization, surfaces, per_element, None, sealed, rule)
    }

    /// [`Self::new`] with every choice the nodal rule makes by value taken from `guide`'s values
    /// (one per element) instead: the field is then linear in `per_element`, and fields of
    /// parts of a sum guided by the sum add up to the sum's field (a bake's light layers,
    /// `crate::bake::layers`). `None`: [`Self::new`].
    pub fn guided(
        discretization: &Discretization,
        surfaces: usize,
        per_element: &[DVec3],
        guide: Option<&[DVec3]>,
        sealed: &[f64],
        rule: NodalRule,
    ) -> Self {
        let elements = &discretization.elements;
        let open_part = |values: &[DVec3]| -> Vec<DVec3> {
            values
                .iter()
                .enumerate()
                .map(|(j, v)| match sealed.get(j) {
                    Some(&f) if f > 0.0 && f < 1.0 - 1e-9 => *v / (1.0 - f),
                    _ => *v,
                })
                .collect()
        };
        let open = open_part(per_element);
        let guide = guide.map(open_part);
        let extent = elements
            .iter()
            .flat_map(|e| e.vertices())
            .fold(0.0f64, |m, v| m.max(v.abs().max_element()))
            .max(1e-9);
        let quantum = extent * 1e-7;
        let nodes = Nodes::new(elements, &open, guide.as_deref(), sealed, quantum, rule);
        let shapes: Vec<ElementShape> = elements
            .iter()
            .enumerate()
            .map(|(j, e)| {
                let v = e.vertices();
                let mut values = [DVec3::ZERO; 4];
                for (k, value) in values.iter_mut().enumerate().take(v.len()) {
                    *value = nodes.value[nodes.of_vertex[j][k] as usize];
                }
                ElementShape {
                    origin: v[0],
                    u: v[1] - v[0],
                    v: if v.len() == 3 {
                        v[2] - v[0]
                    } else {
                        v[3] - v[0]
                    },
                    triangle: v.len() == 3,
                    nodal: values,
                }
            })
            .collect();

        let mut ranges: Vec<Vec<u32>> = vec![Vec::new(); surfaces];
        for (j, e) in elements.iter().enumerate() {
            ranges[e.surface as usize].push(j as u32);
        }
        let surfaces = ranges
            .into_iter()
            .map(|members| {
                let normal = members
                    .first()
                    .map_or(DVec3::Z, |&j| elements[j as usize].normal);
                let origin = members
                    .first()
                    .map_or(DVec3::ZERO, |&j| elements[j as usize].vertices[0]);
                let frame = Frame::from_normal(normal);
                let mut index = SurfaceIndex {
                    frame,
                    origin,
                    lo: DVec2::ZERO,
                    cell: 1.0,
                    size: (1, 1),
                    cells: vec![Vec::new()],
                };
                let boxes: Vec<(DVec2, DVec2)> = members
                    .iter()
                    .map(|&j| {
                        let (mut lo, mut hi) = (DVec2::INFINITY, DVec2::NEG_INFINITY);
                        for v in elements[j as usize].vertices() {
                            let q = index.to_plane(*v);
                            lo = lo.min(q);
                            hi = hi.max(q);
                        }
                        (lo, hi)
                    })
                    .collect();
                if boxes.is_empty() {
                    return index;
                }
                let lo = boxes.iter().fold(DVec2::INFINITY, |m, b| m.min(b.0));
                let hi = boxes.iter().fold(DVec2::NEG_INFINITY, |m, b| m.max(b.1));
                let span = (hi - lo).max(DVec2::splat(1e-12));
                let target = (members.len() as f64).sqrt().ceil().max(1.0);
                let cell = (span.x.max(span.y) / target).max(1e-12);
                let size = (
                    ((span.x / cell).ceil() as usize).clamp(1, 4096),
                    ((span.y / cell).ceil() as usize).clamp(1, 4096),
                );
                index.lo = lo;
                index.cell = cell;
                index.size = size;
                index.cells = vec![Vec::new(); size.0 * size.1];
                for (&j, (blo, bhi)) in members.iter().zip(&boxes) {
                    let a = index.cell_of(*blo);
                    let b = index.cell_of(*bhi);
                    let (ai, aj) = (a % size.0, a / size.0);
                    let (bi, bj) = (b % size.0, b / size.0);
                    for cj in aj..=bj {
                        for ci in ai..=bi {
                            index.cells[cj * size.0 + ci].push(j);
                        }
                    }
                }
                index
            })
            .collect();
        Self { shapes, surfaces }
    }

    /// The interpolated value at `point` on `surface` (the nearest element when the point is
    /// on no element, e.g. a hair outside the surface).
    pub fn sample(&self, surface: usize, point: DVec3) -> DVec3 {
        self.locate(surface, point)
            .map_or(DVec3::ZERO, |(j, st)| self.shapes[j].interpolate(st))
    }

    /// [`Self::sample`] and the element it was read from (the nearest one when none holds the
    /// point); `None` on a surface without elements.
    pub fn sample_with_element(&self, surface: usize, point: DVec3) -> Option<(DVec3, usize)> {
        self.locate(surface, point)
            .map(|(j, st)| (self.shapes[j].interpolate(st), j))
    }

    fn locate(&self, surface: usize, point: DVec3) -> Option<(usize, DVec2)> {
        let index = &self.surfaces[surface];
        let q = index.to_plane(point);
        let candidates = &index.cells[index.cell_of(q)];
        let mut best: Option<(f64, usize, DVec2)> = None;
        let consider = |best: &mut Option<(f64, usize, DVec2)>, j: u32| {
            let shape = &self.shapes[j as usize];
            let st = shape.parameters(point);
            let d = shape.outside(st);
            if best.is_none_or(|(bd, _, _)| d < bd) {
                *best = Some((d, j as usize, st));
            }
        };
        for &j in candidates {
            consider(&mut best, j);
        }
        if best.is_none_or(|(d, _, _)| d > 1e-9) {
            for cell in &index.cells {
                for &j in cell {
                    consider(&mut best, j);
                }
            }
        }
        best.map(|(_, j, st)| (j, st))
    }
}

#[cfg(test)]
mod tests;
