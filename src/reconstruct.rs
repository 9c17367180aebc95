//! From the element solution to irradiance at any point of a surface: what texels and probes read.
//!
//! A point's irradiance is E = E_direct + E_indirect:
//! - E_direct is recomputed exactly at the point, not read from elements: for each emitting patch
//!   Lambert's formula (the unoccluded point-to-polygon form factor, [`point_to_polygon_form_factor`])
//!   times the fraction of stratified points on the patch the point sees (shadow rays through the
//!   receivers' BVH), E = Σ π L_e F_point→patch · V; plus each punctual light's
//!   [`PunctualLight::irradiance`] times one shadow ray. Shadows are therefore as sharp as the
//!   texels, whatever the element size.
//! - E_indirect, which is smooth, is interpolated from the elements (H_j minus its direct part):
//!   each element vertex gets the area-weighted mean of the elements that share it on the same
//!   plane (Gouraud-style nodal averaging, Cohen & Wallace 1993 §8.3), and a point is interpolated
//!   linearly (triangles) or bilinearly (parallelograms) from its element's vertices. Vertices are
//!   matched by position across surfaces of one plane, so the field is continuous across the
//!   triangles of a mesh and across UV seams: they are the same world-space vertices.
//!
//! Limits: nodal averaging blurs indirect light over one element; T-junctions between surfaces
//! of one plane (vertices of one not on the other) leave small steps there.

use glam::{DVec2, DVec3};
use std::collections::HashMap;

use crate::formfactor::ReceiverSet;
use crate::geometry::{Frame, Placement, point_to_polygon_form_factor, stratified_points};
use crate::lights::{PunctualLight, ShadowTarget};
use crate::patches::Discretization;
use crate::scene::Scene;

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

impl ElementField {
    /// Makes `per_element` continuous (nodal averaging per plane, see the module docs).
    pub fn new(discretization: &Discretization, surfaces: usize, per_element: &[DVec3]) -> Self {
        let elements = &discretization.elements;
        let extent = elements
            .iter()
            .flat_map(|e| e.vertices())
            .fold(0.0f64, |m, v| m.max(v.abs().max_element()))
            .max(1e-9);
        let quantum = extent * 1e-7;
        let key = |normal: DVec3, p: DVec3| -> [i64; 6] {
            let n = (normal * 1e3).round();
            let q = (p / quantum).round();
            [
                n.x as i64, n.y as i64, n.z as i64, q.x as i64, q.y as i64, q.z as i64,
            ]
        };
        let mut nodes: HashMap<[i64; 6], (DVec3, f64)> = HashMap::new();
        for (e, value) in elements.iter().zip(per_element) {
            for v in e.vertices() {
                let node = nodes.entry(key(e.normal, *v)).or_default();
                node.0 += *value * e.area;
                node.1 += e.area;
            }
        }
        let nodal = |normal: DVec3, p: DVec3| {
            let (sum, weight) = nodes[&key(normal, p)];
            sum / weight
        };
        let shapes: Vec<ElementShape> = elements
            .iter()
            .map(|e| {
                let v = e.vertices();
                let mut values = [DVec3::ZERO; 4];
                for (k, vertex) in v.iter().enumerate() {
                    values[k] = nodal(e.normal, *vertex);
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
        best.map_or(DVec3::ZERO, |(_, j, st)| self.shapes[j].interpolate(st))
    }
}

/// Exact direct irradiance at points: emitting patches (Lambert × shadow-ray visibility) and
/// punctual lights (one shadow ray each).
pub struct DirectLight<'a> {
    emitters: Vec<Emitter>,
    lights: &'a [PunctualLight],
    receivers: &'a ReceiverSet,
}

struct Emitter {
    vertices: Vec<DVec3>,
    radiance: DVec3,
    surface: u32,
    samples: Vec<DVec3>,
}

/// Direct irradiance at a point, split by source.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DirectIrradiance {
    /// From emitting surfaces.
    pub emitters: DVec3,
    /// From punctual lights.
    pub lights: DVec3,
}

impl<'a> DirectLight<'a> {
    /// `visibility_points` shadow-ray targets per emitting patch when there are few of them;
    /// scenes with many emitting patches get fewer per patch (at least one) so a point never
    /// costs more than about 4 × `visibility_points` rays.
    pub fn new(
        scene: &Scene,
        discretization: &Discretization,
        lights: &'a [PunctualLight],
        receivers: &'a ReceiverSet,
        visibility_points: usize,
    ) -> Self {
        let emitting: Vec<_> = discretization
            .patches
            .iter()
            .filter(|p| scene.surfaces[p.surface as usize].emission != DVec3::ZERO)
            .collect();
        let per_patch = if emitting.len() <= 4 {
            visibility_points
        } else {
            (4 * visibility_points / emitting.len()).max(1)
        };
        let emitters = emitting
            .into_iter()
            .map(|p| Emitter {
                vertices: p.vertices.clone(),
                radiance: scene.surfaces[p.surface as usize].emission,
                surface: p.surface,
                samples: stratified_points(&p.vertices, per_patch, Placement::Centroid)
                    .into_iter()
                    .map(|w| w.position)
                    .collect(),
            })
            .collect();
        Self {
            emitters,
            lights,
            receivers,
        }
    }

    /// Direct irradiance at `point` (unit `normal`) on `surface`.
    pub fn at(&self, point: DVec3, normal: DVec3, surface: u32) -> DirectIrradiance {
        let mut out = DirectIrradiance::default();
        for emitter in &self.emitters {
            if emitter.surface == surface {
                continue;
            }
            let f = point_to_polygon_form_factor(point, normal, &emitter.vertices);
            if f <= 0.0 {
                continue;
            }
            let seen = emitter
                .samples
                .iter()
                .filter(|q| {
                    !self.receivers.occluded(
                        point,
                        **q - point,
                        1.0,
                        [Some(surface), Some(emitter.surface)],
                    )
                })
                .count();
            // E = L ∫ cosθ dω = π L F_dA→A (Lambert; F from the exact polygon formula).
            out.emitters += emitter.radiance
                * (std::f64::consts::PI * f * seen as f64 / emitter.samples.len() as f64);
        }
        for light in self.lights {
            let Some((e, target)) = light.irradiance(point, normal) else {
                continue;
            };
            let (direction, t_max) = match target {
                ShadowTarget::Point(q) => (q - point, 1.0),
                ShadowTarget::Direction(d) => (d, f64::INFINITY),
            };
            if !self
                .receivers
                .occluded(point, direction, t_max, [Some(surface), None])
            {
                out.lights += e;
            }
        }
        out
    }
}
