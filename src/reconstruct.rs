//! From the element solution to irradiance at any point of a surface: what texels and probes read.
//!
//! A point's irradiance is E = E_direct + E_indirect:
//! - E_direct is computed at the point, not read from elements: for each emitting patch
//!   Lambert's formula (the unoccluded point-to-polygon form factor, [`point_to_polygon_form_factor`])
//!   times the patch's visible share V, E = Σ π L_e F_point→patch · V; plus each punctual light's
//!   [`PunctualLight::irradiance`] times one shadow ray. V is the kernel-weighted share of
//!   shadow-ray targets on the patch the point sees ([`DirectLight::at`]), taken again over
//!   [`PENUMBRA_REFINEMENT`] × as many targets where the first ones disagree (a penumbra).
//!   Shadows are therefore as sharp as the texels, whatever the element size. With
//!   `DirectLighting::Elements` (crate::bake) the elements carry E_direct instead, and the field
//!   below interpolates all of E.
//! - E_indirect, which is smooth, is interpolated from the elements (H_j minus its direct part):
//!   each element vertex (node) gets a value from the elements that share it on the same smooth
//!   surface — normals within [`SMOOTHING_ANGLE_DEGREES`], so the facets of a curved mesh share
//!   their edges' values and a box's faces do not (Gouraud-style nodal averaging, Cohen &
//!   Wallace 1993 §8.3) — by a [`NodalRule`], and a point is interpolated linearly (triangles)
//!   or bilinearly (parallelograms) from its element's vertices. Vertices are matched by
//!   position across surfaces, so the field is continuous across the triangles of a mesh and
//!   across UV seams: they are the same world-space vertices. Where adaptive refinement stopped
//!   on one side of an edge, the finer side's vertices on it (T-junctions) take the coarser
//!   edge's interpolated value, so the field stays continuous there too.
//! - Sealed light ([`crate::sealing::point_is_sealed`]): a point another surface lies against or
//!   encloses gets no indirect light (the floor under a box); an element partly sealed received
//!   its power on its open part, which therefore gets its value / (1 − sealed fraction).
//!
//! The bake uses [`NodalRule::Gradient`]: each element carried to the node along its fitted
//! gradient, so the field is exact for linearly varying light out to a surface's outline and on
//! graded meshes. On the Cornell box (accurate solver, 3 elements per 0.25 m patch edge) it
//! lowers the probe error against gathered probes from 1.86% ([`NodalRule::Mean`]) to 1.10%
//! (docs/adaptive.md). Where the elements carry direct light it uses [`NodalRule::Conserving`],
//! the same nodes relaxed until each element's interpolated mean is its value (with the
//! accurate solver, 2 elements per patch edge: 5.05% → 3.87%).
//!
//! Limits: nodal averaging blurs light over about one element, and what varies faster than
//! linearly within an element (the last centimetres of a concave corner) is not followed; the
//! gradient rule carries an element's bias along with its value (the default solver's near-field
//! quadrature bias beside a contact reaches a closed box's outline as 1.5% at worst, test
//! `every_texel_of_a_closed_box_holds_the_closed_form`); T-junctions between unrelated surfaces
//! of one plane (vertices of one not on the other, and not from refinement) leave small steps
//! there; the conserving rule's two sweeps remove only part of a residual that alternates
//! from element to element (a checkerboard of nodal values changes no element's mean, so such
//! modes relax slowly; the test penumbra's worst element keeps 0.019 of its 0.044).

use glam::{DVec2, DVec3};
use serde::{Deserialize, Serialize};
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
/// element's own nodes can remove. Two, because a prototype of this rule on the Cornell box
/// (a scratch run, not in the repo's examples) measured two and eight sweeps alike.
pub const CONSERVING_SWEEPS: usize = 2;

/// Elements whose normals differ by less than this share nodal values: the facets of a curved
/// mesh get one continuous field, the faces of a box (90°) keep their own. Between a 12-sided
/// column's 30° (smooth, with room for f32 rounding of its normals) and an octagon's 45°.
pub const SMOOTHING_ANGLE_DEGREES: f64 = 40.0;

/// Nodal values: one node per vertex position and smooth group (elements meeting there whose
/// normals lie within [`SMOOTHING_ANGLE_DEGREES`] of the group's first), valued at the
/// area-weighted mean of its elements, then made conforming at T-junctions.
struct Nodes {
    /// Per element, per vertex: its node.
    of_vertex: Vec<[u32; 4]>,
    value: Vec<DVec3>,
}

impl Nodes {
    fn new(
        elements: &[crate::patches::Element],
        per_element: &[DVec3],
        sealed: &[f64],
        quantum: f64,
        rule: NodalRule,
    ) -> Self {
        let key = |p: DVec3| {
            let q = (p / quantum).round();
            [q.x as i64, q.y as i64, q.z as i64]
        };
        let smooth = SMOOTHING_ANGLE_DEGREES.to_radians().cos() - 1e-9;
        // Per position: its groups as (first normal, node).
        let mut at: HashMap<[i64; 3], Vec<(DVec3, u32)>> = HashMap::new();
        let mut node_count = 0u32;
        let mut of_vertex = vec![[0u32; 4]; elements.len()];
        for (j, e) in elements.iter().enumerate() {
            for (k, v) in e.vertices().iter().enumerate() {
                let groups = at.entry(key(*v)).or_default();
                let node = match groups.iter().find(|(n, _)| n.dot(e.normal) >= smooth) {
                    Some(&(_, node)) => node,
                    None => {
                        groups.push((e.normal, node_count));
                        node_count += 1;
                        node_count - 1
                    }
                };
                of_vertex[j][k] = node;
            }
        }
        let wholly_sealed = |j: usize| sealed.get(j).is_some_and(|f| *f >= 1.0 - 1e-9);
        let gradients: Vec<[DVec3; 3]> = match rule {
            NodalRule::Mean => vec![[DVec3::ZERO; 3]; elements.len()],
            NodalRule::Gradient | NodalRule::Conserving => gradients(
                elements,
                per_element,
                &of_vertex,
                node_count,
                &wholly_sealed,
            ),
        };
        // (open sum, open weight, sealed sum, sealed weight): a node takes its open elements'
        // estimates, or its sealed ones' where it has no open element. Each element's estimate
        // at vertex v is its value carried along its gradient, E_j + ∇E_j · (v − c_j): exact
        // for light that varies linearly, on meshes of any grading, and not one-sided along a
        // surface's outline, where a plain mean of the elements there would stop half an
        // element short of the light's change. Weights 1 / |v − c_j|: the nearer centroid is
        // the better witness of the vertex.
        let mut sums = vec![(DVec3::ZERO, 0.0, DVec3::ZERO, 0.0); node_count as usize];
        // Per node: the range of its open elements' values and the angle they fill around it.
        let mut range = vec![(DVec3::INFINITY, DVec3::NEG_INFINITY, 0.0f64); node_count as usize];
        for (j, (e, value)) in elements.iter().zip(per_element).enumerate() {
            let g = gradients[j];
            let vertices = e.vertices();
            for (k, v) in vertices.iter().enumerate() {
                // Only the gradient rule extrapolates; a mean stays in its range anyway.
                if rule != NodalRule::Mean && !wholly_sealed(j) {
                    let n = vertices.len();
                    let (a, b) = (vertices[(k + 1) % n] - *v, vertices[(k + n - 1) % n] - *v);
                    let r = &mut range[of_vertex[j][k] as usize];
                    r.0 = r.0.min(*value);
                    r.1 = r.1.max(*value);
                    r.2 += a.angle_between(b);
                }
                let d = *v - e.centroid;
                let estimate = *value + DVec3::new(g[0].dot(d), g[1].dot(d), g[2].dot(d));
                let weight = 1.0 / d.length().max(1e-12);
                let sum = &mut sums[of_vertex[j][k] as usize];
                if wholly_sealed(j) {
                    sum.2 += estimate * weight;
                    sum.3 += weight;
                } else {
                    sum.0 += estimate * weight;
                    sum.1 += weight;
                }
            }
        }
        let full_turn = 2.0 * std::f64::consts::PI - 1e-6;
        let mut value: Vec<DVec3> = sums
            .iter()
            .zip(&range)
            .map(|(&(open, w, closed, v), &(lo, hi, turn))| {
                if w > 0.0 {
                    let estimate = open / w;
                    // Inside a surface — elements all around the node — a linear function's
                    // value there lies between its elements' values: keeping it there stops
                    // the gradients overshooting across a penumbra's steep edge. On the outline
                    // the extrapolation is the point, and only negative light is ruled out.
                    if turn >= full_turn {
                        estimate.clamp(lo, hi)
                    } else {
                        estimate.max(DVec3::ZERO)
                    }
                } else if v > 0.0 {
                    (closed / v).max(DVec3::ZERO)
                } else {
                    DVec3::ZERO
                }
            })
            .collect();

        if rule == NodalRule::Conserving {
            conserve_means(elements, per_element, sealed, &of_vertex, &mut value);
        }

        // T-junctions: a node in the middle of a coarser element's edge (where refinement
        // stopped on one side) takes the mean of that edge's ends, and so on down the halves,
        // so the finer side interpolates along the edge exactly as the coarser one does: the
        // field is continuous. Longer edges first, so an end that is itself such a node is
        // settled before it is used.
        let mut edges: Vec<(f64, usize, usize)> = Vec::new();
        for (j, e) in elements.iter().enumerate() {
            let n = e.vertices().len();
            for k in 0..n {
                let (a, b) = (e.vertices[k], e.vertices[(k + 1) % n]);
                edges.push(((b - a).length(), j, k));
            }
        }
        edges.sort_by(|x, y| y.0.total_cmp(&x.0).then((x.1, x.2).cmp(&(y.1, y.2))));
        let node_at = |p: DVec3, normal: DVec3| {
            at.get(&key(p))?
                .iter()
                .find(|(n, _)| n.dot(normal) >= smooth)
                .map(|&(_, node)| node)
        };
        for &(_, j, k) in &edges {
            let e = &elements[j];
            let n = e.vertices().len();
            let mut stack = vec![(
                e.vertices[k],
                e.vertices[(k + 1) % n],
                of_vertex[j][k],
                of_vertex[j][(k + 1) % n],
                0u32,
            )];
            while let Some((a, b, na, nb, depth)) = stack.pop() {
                let m = (a + b) * 0.5;
                let Some(nm) = node_at(m, e.normal) else {
                    continue;
                };
                if nm == na || nm == nb {
                    continue;
                }
                value[nm as usize] = (value[na as usize] + value[nb as usize]) * 0.5;
                if depth < 16 {
                    stack.push((a, m, na, nm, depth + 1));
                    stack.push((m, b, nm, nb, depth + 1));
                }
            }
        }
        Self { of_vertex, value }
    }
}

/// [`NodalRule::Conserving`]'s relaxation: [`CONSERVING_SWEEPS`] Jacobi sweeps, each moving
/// every node by Σ_j A_j (E_j − Ē_j) / Σ_j A_j over the open elements j that share it (Ē_j the
/// mean of j's nodal values, its interpolant's mean), never below zero. Partly sealed elements
/// take no part: their value belongs to their open part, not to their whole interpolant.
fn conserve_means(
    elements: &[crate::patches::Element],
    per_element: &[DVec3],
    sealed: &[f64],
    of_vertex: &[[u32; 4]],
    value: &mut [DVec3],
) {
    let open = |j: usize| sealed.get(j).is_none_or(|f| *f <= 0.0);
    for _ in 0..CONSERVING_SWEEPS {
        let mut shift = vec![(DVec3::ZERO, 0.0f64); value.len()];
        for (j, e) in elements.iter().enumerate() {
            if !open(j) {
                continue;
            }
            let nodes = &of_vertex[j][..e.vertices().len()];
            let mean = nodes.iter().map(|&n| value[n as usize]).sum::<DVec3>() / nodes.len() as f64;
            let residual = per_element[j] - mean;
            for &n in nodes {
                let s = &mut shift[n as usize];
                s.0 += residual * e.area;
                s.1 += e.area;
            }
        }
        for (v, (sum, area)) in value.iter_mut().zip(shift) {
            if area > 0.0 {
                *v = (*v + sum / area).max(DVec3::ZERO);
            }
        }
    }
}

/// Per element, its least-squares gradient from the open (or, for a wholly sealed element, the
/// sealed) elements sharing one of its nodes — the sealed ones' values are not an open
/// element's light — shrunk where the neighbours cannot tell it from noise
/// ([`least_squares_gradient`]).
fn gradients(
    elements: &[crate::patches::Element],
    per_element: &[DVec3],
    of_vertex: &[[u32; 4]],
    node_count: u32,
    wholly_sealed: &dyn Fn(usize) -> bool,
) -> Vec<[DVec3; 3]> {
    let mut at_node: Vec<Vec<u32>> = vec![Vec::new(); node_count as usize];
    for (j, e) in elements.iter().enumerate() {
        for k in 0..e.vertices().len() {
            at_node[of_vertex[j][k] as usize].push(j as u32);
        }
    }
    elements
        .iter()
        .enumerate()
        .map(|(j, e)| {
            let sealed_j = wholly_sealed(j);
            let mut neighbours: Vec<u32> = (0..e.vertices().len())
                .flat_map(|k| at_node[of_vertex[j][k] as usize].iter().copied())
                .filter(|&k| k as usize != j && wholly_sealed(k as usize) == sealed_j)
                .collect();
            neighbours.sort_unstable();
            neighbours.dedup();
            let offsets: Vec<(DVec3, DVec3)> = neighbours
                .iter()
                .map(|&k| {
                    let k = k as usize;
                    (
                        elements[k].centroid - e.centroid,
                        per_element[k] - per_element[j],
                    )
                })
                .collect();
            least_squares_gradient(e.normal, &offsets, GradientFit::Smoothed)
        })
        .collect()
}

/// The k of `least_squares_gradient`'s shrinkage.
pub const GRADIENT_SIGNIFICANCE: f64 = 3.0;

/// Below this ratio of the smallest to the largest eigenvalue of a gradient fit's normal
/// matrix (a spread across under a tenth of the spread along) the fit's points lie on one
/// line and `least_squares_gradient` fits along it only.
pub const ONE_LINE_SPREAD: f64 = 1e-2;

/// How [`least_squares_gradient`] fits the neighbours' differences.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum GradientFit {
    /// The plane through the element's own value, Σ_k (ΔE_k − g · d_k)², taken whole: what a
    /// linear model anchored at the element leaves unexplained (refinement's gradient score).
    Anchored,
    /// The plane through the element and its neighbours with a free intercept — the element's
    /// value one point among the others, not a fixed anchor — shrunk where the scatter cannot
    /// tell it from zero. Anchored at a corner or along an outline, where every neighbour lies
    /// on one side, the element's own noise would pass for a gradient and be extrapolated.
    Smoothed,
}

/// The in-plane gradient, per channel, that best explains the neighbours' differences
/// (offset d_k, difference ΔE_k), in the plane normal to `normal`, fitted as `fit` says. When
/// the points lie on one line or nearly ([`ONE_LINE_SPREAD`]: a strip of elements, a ring of
/// facets round a tapered mesh) it is fitted along that line and is zero across it; with no
/// points it is zero.
///
/// `Smoothed` scales each channel's gradient by max(0, 1 − k Var(g) / |g|²), Var(g) =
/// σ² tr(M⁻¹) with σ² = RSS / (n − 2) the fit's residual variance (n + 1 points, three
/// parameters; M the centred normal matrix; along a line σ² = RSS / (n − 1) and tr(M⁻¹) =
/// 1 / Σ (q·e)²), k = [`GRADIENT_SIGNIFICANCE`]: a gradient the
/// scatter cannot tell from zero — form-factor noise over flat light — is not extrapolated,
/// and one it shows clearly is kept nearly whole. Over pure noise |g|² / Var(g) is about
/// χ²₂ / 2, so k = 3 keeps some of a noise gradient in e^−3 ≈ 5% of the elements (the
/// James–Stein k = 1 in e^−1 ≈ 37%).
pub(crate) fn least_squares_gradient(
    normal: DVec3,
    offsets: &[(DVec3, DVec3)],
    fit: GradientFit,
) -> [DVec3; 3] {
    let frame = Frame::from_normal(normal);
    // The points: each neighbour at its in-plane offset, and for a free intercept the element
    // itself at the origin with difference zero, all centred on their means.
    let mut points: Vec<(DVec2, DVec3)> = offsets
        .iter()
        .map(|(d, delta)| {
            let l = frame.to_local(*d);
            (DVec2::new(l.x, l.y), *delta)
        })
        .collect();
    if fit == GradientFit::Smoothed {
        points.push((DVec2::ZERO, DVec3::ZERO));
        let n = points.len() as f64;
        let q_mean = points.iter().map(|p| p.0).sum::<DVec2>() / n;
        let delta_mean = points.iter().map(|p| p.1).sum::<DVec3>() / n;
        for p in &mut points {
            p.0 -= q_mean;
            p.1 -= delta_mean;
        }
    }
    let (mut m, mut rhs) = ([0.0f64; 3], [DVec2::ZERO; 3]);
    for (q, delta) in &points {
        m[0] += q.x * q.x;
        m[1] += q.x * q.y;
        m[2] += q.y * q.y;
        for (c, r) in rhs.iter_mut().enumerate() {
            *r += *q * delta[c];
        }
    }
    // Points on (nearly) one line fix no gradient across it: a strip of elements, or the ring
    // of facets round a tapered mesh (a pot's side), whose centroids stand off the ring's line
    // by a tenth of a millimetre where they lie a centimetre and more apart along it. Fitted in
    // 2-D, the neighbours' common difference (both brighter than the element) reads as a slope
    // across, and a node 15 cm away takes it a thousandfold: a pot's rim came out 70× too
    // bright. Where M's eigenvalues λ_min < ONE_LINE_SPREAD · λ_max, the fit is the 1-D one
    // along the line's axis e (M's eigenvector for λ_max): g = e Σ (q·e) ΔE / Σ (q·e)².
    let half_trace = 0.5 * (m[0] + m[2]);
    let root = (0.25 * (m[0] - m[2]).powi(2) + m[1] * m[1]).sqrt();
    let (largest, smallest) = (half_trace + root, half_trace - root);
    // The axis and Σ (q·e)², the same for every channel.
    let line = (largest > 0.0 && smallest < ONE_LINE_SPREAD * largest).then(|| {
        let axis = if m[0] >= m[2] {
            DVec2::new(largest - m[2], m[1]).normalize()
        } else {
            DVec2::new(m[1], largest - m[0]).normalize()
        };
        let spread: f64 = points.iter().map(|(q, _)| q.dot(axis).powi(2)).sum();
        (axis, spread)
    });
    let ridge = 1e-6 * (m[0] + m[2]);
    let (a, b, d) = (m[0] + ridge, m[1], m[2] + ridge);
    let det = a * d - b * b;
    if line.is_none() && (det.is_nan() || det <= 0.0) {
        return [DVec3::ZERO; 3];
    }
    let mut out = [DVec3::ZERO; 3];
    for (c, r) in rhs.iter().enumerate() {
        // The fit, tr(M⁻¹) (along a line: 1 / Σ (q·e)²) and the degrees of freedom: n + 1
        // points (with the element), three parameters in 2-D, two along a line.
        let (g, inverse_spread, dof) = match line {
            Some((axis, spread)) => {
                let along: f64 = points.iter().map(|(q, delta)| q.dot(axis) * delta[c]).sum();
                (
                    axis * (along / spread),
                    1.0 / spread,
                    points.len() as f64 - 2.0,
                )
            }
            None => (
                DVec2::new((d * r.x - b * r.y) / det, (a * r.y - b * r.x) / det),
                (a + d) / det,
                points.len() as f64 - 3.0,
            ),
        };
        let scale = if fit == GradientFit::Smoothed && dof > 0.0 {
            let rss: f64 = points
                .iter()
                .map(|(q, delta)| (delta[c] - g.dot(*q)).powi(2))
                .sum();
            let variance = rss / dof * inverse_spread;
            let size = g.length_squared();
            if size > 0.0 {
                (1.0 - GRADIENT_SIGNIFICANCE * variance / size).max(0.0)
            } else {
                0.0
            }
        } else {
            1.0
        };
        out[c] = frame.to_world(DVec3::new(g.x, g.y, 0.0) * scale);
    }
    out
}

impl ElementField {
    /// Makes `per_element` continuous (nodal averaging per smooth surface, see the module docs).
    /// `sealed` (empty for none) is each element's sealed fraction, the part of it that gets no
    /// light because a surface lies against it or encloses it
    /// ([`crate::sealing::sealed_fraction`]). A partly sealed element received its power on its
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
        let elements = &discretization.elements;
        let open: Vec<DVec3> = per_element
            .iter()
            .enumerate()
            .map(|(j, v)| match sealed.get(j) {
                Some(&f) if f > 0.0 && f < 1.0 - 1e-9 => *v / (1.0 - f),
                _ => *v,
            })
            .collect();
        let extent = elements
            .iter()
            .flat_map(|e| e.vertices())
            .fold(0.0f64, |m, v| m.max(v.abs().max_element()))
            .max(1e-9);
        let quantum = extent * 1e-7;
        let nodes = Nodes::new(elements, &open, sealed, quantum, rule);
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

/// Exact direct irradiance at points: emitting patches (Lambert × shadow-ray visibility) and
/// punctual lights (one shadow ray each).
pub struct DirectLight<'a> {
    emitters: Vec<Emitter>,
    lights: &'a [PunctualLight],
    receivers: &'a ReceiverSet,
}

struct Emitter {
    vertices: Vec<DVec3>,
    /// Unit normal of the emitting side.
    normal: DVec3,
    radiance: DVec3,
    surface: u32,
    /// Shadow-ray targets: stratum centroids and their area shares.
    samples: Vec<(DVec3, f64)>,
    /// The denser targets of points in a penumbra.
    penumbra_samples: Vec<(DVec3, f64)>,
}

impl Emitter {
    /// A target's weight in the visible share: its area `area` × the point-to-area kernel
    /// cosθ cosθ_e / r² at `q` (up to the 1/π both sides share), seen from `point` with unit
    /// `normal`; 0 behind either plane, and where the point lies on the target (NaN).
    fn kernel(&self, point: DVec3, normal: DVec3, q: DVec3, area: f64) -> f64 {
        let to = q - point;
        let r2 = to.length_squared();
        let k = area * normal.dot(to).max(0.0) * self.normal.dot(-to).max(0.0) / (r2 * r2);
        if k.is_nan() { 0.0 } else { k }
    }
}

/// How many times more shadow-ray targets a point in a penumbra uses (see [`DirectLight::at`]).
pub const PENUMBRA_REFINEMENT: usize = 16;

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
            .zip(0u64..)
            .map(|(p, index)| Emitter {
                vertices: p.vertices.clone(),
                normal: scene.surfaces[p.surface as usize].normal(),
                radiance: scene.surfaces[p.surface as usize].emission,
                surface: p.surface,
                // Jittered within their strata (with a fixed seed: the same targets for every
                // point): on a regular grid a blocker's edge parallel to its rows would uncover
                // a whole row at a time, so a penumbra would fall in √N steps instead of N.
                samples: stratified_points(&p.vertices, per_patch, Placement::Jittered(index))
                    .into_iter()
                    .map(|w| (w.position, w.weight))
                    .collect(),
                penumbra_samples: stratified_points(
                    &p.vertices,
                    per_patch * PENUMBRA_REFINEMENT,
                    Placement::Jittered(!index),
                )
                .into_iter()
                .map(|w| (w.position, w.weight))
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
        let mut out = DirectIrradiance {
            emitters: DVec3::ZERO,
            lights: self.punctual(point, normal, surface),
        };
        for emitter in &self.emitters {
            if emitter.surface == surface {
                continue;
            }
            let f = point_to_polygon_form_factor(point, normal, &emitter.vertices);
            if f <= 0.0 {
                continue;
            }
            // E = π L F_vis, F_vis = F_dA→A × V, with V the visible share of the point-to-area
            // kernel k(q) = cosθ cosθ_e / (π r²) over the emitter (F_vis = ∫ V k dA, the
            // visibility-weighted point-to-area form factor). Each target q_i stands for its
            // stratum's area a_i, so V ≈ Σ_seen a_i k(q_i) / Σ a_i k(q_i): the kernel's weight
            // decides what a blocked target takes away, not its count — a blocker over the near
            // part of a panel shadows more than one over the far part. Targets behind the receiver's plane have
            // k = 0 (F already leaves that part out): a panel that the plane of a block's face
            // cuts in two lights the face from its front half only.
            let visible_share = |targets: &[(DVec3, f64)]| {
                let (mut seen, mut total, mut blocked) = (0.0, 0.0, false);
                for &(q, area) in targets {
                    let k = emitter.kernel(point, normal, q, area);
                    if k <= 0.0 {
                        continue;
                    }
                    total += k;
                    if self.receivers.occluded(
                        point,
                        q - point,
                        1.0,
                        [Some(surface), Some(emitter.surface)],
                    ) {
                        blocked = true;
                    } else {
                        seen += k;
                    }
                }
                (seen, total, blocked)
            };
            let (mut seen, mut total, blocked) = visible_share(&emitter.samples);
            // In a penumbra (some targets seen, some not) the share is resolved with
            // PENUMBRA_REFINEMENT × as many targets: with 16 a soft shadow would fall in 16
            // steps. Only penumbra points pay for it.
            if blocked && seen > 0.0 {
                (seen, total, _) = visible_share(&emitter.penumbra_samples);
            }
            let visible = if total > 0.0 {
                seen / total
            } else {
                // F > 0 but no target in front (a grazing point): the unweighted share.
                let seen = emitter
                    .samples
                    .iter()
                    .filter(|(q, _)| {
                        !self.receivers.occluded(
                            point,
                            *q - point,
                            1.0,
                            [Some(surface), Some(emitter.surface)],
                        )
                    })
                    .count();
                seen as f64 / emitter.samples.len() as f64
            };
            // E = L ∫ cosθ dω = π L F_dA→A (Lambert; F from the exact polygon formula).
            out.emitters += emitter.radiance * (std::f64::consts::PI * f * visible);
        }
        out
    }

    /// [`Self::at`] from one shadow ray for all the emitters, for points whose light is
    /// averaged over many others (a final gather's hits): an unbiased estimate of it without
    /// its penumbra pass, exact where emitters of one colour are all wholly seen or all wholly
    /// hidden. With `pick` two uniform numbers in [0, 1): an emitter e is drawn with
    /// probability p_e = w_e / Σ w, w_e the channel sum of its unshadowed irradiance
    /// E_e = π L_e F_e (Lambert, exact polygon F); one of its targets q_i with probability
    /// k_i / Σ k (k_i its share of the point-to-area kernel, as [`Self::at`] weighs them); and
    /// E ≈ E_e / p_e × V(q_i). Its mean over the picks is Σ_e E_e Σ_i (k_i / Σ k) V(q_i),
    /// [`Self::at`]'s light over each emitter's first targets (16 while there are at most four
    /// emitting patches) without its penumbra pass; emitters of one colour give Σ_e E_e exactly
    /// where the drawn target is seen. Punctual lights are tested as in [`Self::at`], one ray
    /// each.
    pub fn at_sampled(
        &self,
        point: DVec3,
        normal: DVec3,
        surface: u32,
        pick: [f64; 2],
    ) -> DirectIrradiance {
        let mut out = DirectIrradiance {
            emitters: DVec3::ZERO,
            lights: self.punctual(point, normal, surface),
        };
        let unshadowed: Vec<(usize, DVec3)> = self
            .emitters
            .iter()
            .enumerate()
            .filter(|(_, emitter)| emitter.surface != surface)
            .filter_map(|(index, emitter)| {
                let f = point_to_polygon_form_factor(point, normal, &emitter.vertices);
                let e = emitter.radiance * (std::f64::consts::PI * f);
                (f > 0.0 && e.element_sum() > 0.0).then_some((index, e))
            })
            .collect();
        let total: f64 = unshadowed.iter().map(|(_, e)| e.element_sum()).sum();
        let Some((index, e)) = pick_by_weight(
            unshadowed.iter().map(|(_, e)| e.element_sum()),
            pick[0] * total,
        )
        .map(|k| unshadowed[k]) else {
            return out;
        };
        let emitter = &self.emitters[index];
        let kernel: Vec<f64> = emitter
            .samples
            .iter()
            .map(|&(q, area)| emitter.kernel(point, normal, q, area))
            .collect();
        let kernel_total: f64 = kernel.iter().sum();
        // F > 0 but no target in front (a grazing point): the targets weigh alike, as in
        // [`Self::at`].
        let target = if kernel_total > 0.0 {
            pick_by_weight(kernel.iter().copied(), pick[1] * kernel_total).unwrap_or(0)
        } else {
            ((pick[1] * emitter.samples.len() as f64) as usize).min(emitter.samples.len() - 1)
        };
        let q = emitter.samples[target].0;
        if !self.receivers.occluded(
            point,
            q - point,
            1.0,
            [Some(surface), Some(emitter.surface)],
        ) {
            out.emitters = e * (total / e.element_sum());
        }
        out
    }

    /// The punctual lights' irradiance at `point` (unit `normal`) on `surface`: Bevy's
    /// falloffs, one shadow ray each.
    fn punctual(&self, point: DVec3, normal: DVec3, surface: u32) -> DVec3 {
        let mut sum = DVec3::ZERO;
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
                sum += e;
            }
        }
        sum
    }
}

/// The index of the weight whose running sum first passes `at` (in [0, Σ weights)); the last
/// positive one where rounding leaves `at` past the sum; none if all are 0.
fn pick_by_weight(weights: impl Iterator<Item = f64>, at: f64) -> Option<usize> {
    let mut rest = at;
    let mut last = None;
    for (index, w) in weights.enumerate() {
        if w <= 0.0 {
            continue;
        }
        if rest < w {
            return Some(index);
        }
        rest -= w;
        last = Some(index);
    }
    last
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::patches::{Discretization, SubdivisionSettings};
    use crate::refine::split_element;
    use crate::scene::Surface;

    fn quad(a: DVec3, u: DVec3, v: DVec3) -> Vec<DVec3> {
        vec![a, a + u, a + u + v, a + v]
    }

    /// A unit wall in z = 0, one patch cut `per_edge` × `per_edge`.
    fn unit_wall(per_edge: usize) -> Discretization {
        let scene = Scene::new(vec![Surface::new(
            "wall",
            quad(DVec3::ZERO, DVec3::X, DVec3::Y),
            DVec3::splat(0.5),
            DVec3::ZERO,
        )]);
        let settings = SubdivisionSettings {
            patch_size: 1.0,
            elements_per_patch_edge: per_edge,
            ..SubdivisionSettings::default()
        };
        Discretization::uniform(&scene, &settings).unwrap()
    }

    /// Deterministic, uneven values: a field with steps everywhere.
    fn values(n: usize) -> Vec<DVec3> {
        (0..n)
            .map(|j| DVec3::splat(((j * 7919) % 13) as f64 + 1.0))
            .collect()
    }

    #[test]
    fn the_field_reproduces_linear_light_on_a_graded_mesh_out_to_its_outline() {
        // A unit wall cut 4 × 4, an element on its outline split twice over (T-junctions, elements of three
        // sizes), each element valued at a linear function's centroid value — its exact mean.
        // Carried along least-squares gradients, the nodes take the function's own values:
        // inside, at the T-junctions and on the outline, where a mean of the elements there
        // would stop half an element short.
        let light = |p: DVec3| DVec3::new(3.0 + 2.0 * p.x - p.y, 1.0 + p.y, 2.0 - 0.5 * p.x);
        let mut d = unit_wall(4);
        assert_eq!((d.patches.len(), d.elements.len()), (1, 16));
        let mut children = split_element(&d.elements[1]);
        let grandchildren = split_element(&children[2]);
        children.remove(2);
        children.extend(grandchildren);
        d.elements.splice(1..2, children);
        d.patches[0].element_count = d.elements.len() as u32;
        let per_element: Vec<DVec3> = d.elements.iter().map(|e| light(e.centroid)).collect();
        // The conserving rule's residuals are zero there: it keeps the gradient rule's field.
        for rule in [NodalRule::Gradient, NodalRule::Conserving] {
            let field = ElementField::new(&d, 1, &per_element, &[], rule);
            for i in 0..=40 {
                for j in 0..=40 {
                    let p = DVec3::new(i as f64 / 40.0, j as f64 / 40.0, 0.0);
                    let (value, truth) = (field.sample(0, p), light(p));
                    assert!(
                        (value - truth).abs().max_element() < 1e-5,
                        "{rule:?} at {p}: {value} vs {truth}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_ring_of_facets_round_a_tapered_mesh_keeps_its_rims_within_its_light() {
        // A flower pot's side (radius 0.12 → 0.16 m over 0.3 m, 64 facets), each facet one
        // element: the facets' centroids form a ring, each element's two smooth neighbours
        // stand 1.4 cm to either side and 0.09 mm across the ring's line (the taper). One facet
        // darker than the rest (1.0 against 1.2) is darker than both its neighbours. Fitted in
        // 2-D, that read as a slope up the facet, and its rims, 15 cm from the centroid, took
        // it a thousandfold (83 here; a room's pot came out 70× too bright). Fitted along the
        // ring, the field stays within the light's range, widened by what extrapolating the
        // dark facet's neighbours half a facet along the ring adds (a quarter of the step).
        let mut surfaces = Vec::new();
        crate::room::lathe(
            "pot",
            DVec3::ZERO,
            &[(0.12, 0.0), (0.16, 0.3)],
            64,
            DVec3::splat(0.5),
            &mut surfaces,
        );
        let scene = Scene::new(surfaces);
        let settings = SubdivisionSettings {
            patch_size: 0.5,
            elements_per_patch_edge: 1,
            ..SubdivisionSettings::default()
        };
        let d = Discretization::uniform(&scene, &settings).unwrap();
        assert_eq!(d.elements.len(), 64);
        let per_element: Vec<DVec3> = d
            .elements
            .iter()
            .map(|e| DVec3::splat(if e.surface == 0 { 1.0 } else { 1.2 }))
            .collect();
        for rule in [NodalRule::Gradient, NodalRule::Conserving] {
            let field = ElementField::new(&d, 64, &per_element, &[], rule);
            for e in &d.elements {
                for &p in e.vertices() {
                    // A hair inside the facet, towards its centroid.
                    let value = field.sample(e.surface as usize, p + (e.centroid - p) * 1e-3);
                    assert!(
                        value.min_element() >= 1.0 - 0.05 && value.max_element() <= 1.2 + 0.05,
                        "{rule:?}, facet {} at {p}: {value}",
                        e.surface
                    );
                }
            }
        }
    }

    #[test]
    fn a_gradient_fit_on_one_line_follows_the_line_and_is_zero_across_it() {
        let normal = DVec3::Z;
        // Four neighbours on the x axis (a strip of elements), light rising 2 per unit along
        // it with some scatter; and the same four 1/1000 of their spacing off the axis, all
        // on one side (a tapered ring), both 0.1 brighter than a straight line would have them.
        let scatter = [0.01, -0.02, 0.015, -0.005];
        for off_axis in [0.0, 1e-3] {
            let offsets: Vec<(DVec3, DVec3)> = [-2.0, -1.0, 1.0, 2.0]
                .iter()
                .zip(scatter)
                .map(|(&x, e)| {
                    (
                        DVec3::new(x, off_axis, 0.0),
                        DVec3::splat(2.0 * x + e + 10.0 * off_axis.signum() * 0.01),
                    )
                })
                .collect();
            for fit in [GradientFit::Smoothed, GradientFit::Anchored] {
                let g = least_squares_gradient(normal, &offsets, fit);
                for channel in g {
                    assert!(
                        (channel.x - 2.0).abs() < 0.05,
                        "{fit:?}, {off_axis}: {channel}"
                    );
                    assert_eq!(channel.y, 0.0, "{fit:?}, {off_axis}: {channel}");
                    assert_eq!(channel.z, 0.0);
                }
            }
        }
        // Points spread in 2-D are fitted in 2-D: a plane's gradient, exactly.
        let plane = |x: f64, y: f64| DVec3::splat(2.0 * x - 3.0 * y);
        let offsets: Vec<(DVec3, DVec3)> = [(1.0, 0.0), (0.0, 1.0), (-1.0, 0.5), (0.5, -1.0)]
            .iter()
            .map(|&(x, y)| (DVec3::new(x, y, 0.0), plane(x, y)))
            .collect();
        for fit in [GradientFit::Smoothed, GradientFit::Anchored] {
            for channel in least_squares_gradient(normal, &offsets, fit) {
                assert!(
                    (channel - DVec3::new(2.0, -3.0, 0.0)).length() < 1e-5,
                    "{channel}"
                );
            }
        }
    }

    #[test]
    fn the_conserving_rule_keeps_the_elements_means_across_a_penumbra() {
        // A unit wall cut 8 × 8 under a penumbra 0.25 wide (a ramp from dark to lit, two
        // elements wide, its ends inside elements), each element valued at the ramp's exact
        // mean over it: light that bends inside elements, as direct light carried by elements
        // does. The gradient rule's nodes follow the elements' gradients, which a bend
        // misleads; the conserving rule moves them until each element's interpolated mean is
        // its value again.
        let light = |x: f64| ((x - 0.40) / 0.25).clamp(0.0, 1.0);
        let d = unit_wall(8);
        // The mean of f over [a, b] by the midpoint rule on 4,096 strips (exact to ~1e-7).
        let mean_over = |f: &dyn Fn(f64) -> f64, a: f64, b: f64| {
            (0..4096)
                .map(|k| f(a + (b - a) * (k as f64 + 0.5) / 4096.0))
                .sum::<f64>()
                / 4096.0
        };
        let span = |e: &crate::patches::Element| {
            let xs = e.vertices().iter().map(|v| v.x);
            (
                xs.clone().fold(f64::INFINITY, f64::min),
                xs.fold(f64::NEG_INFINITY, f64::max),
            )
        };
        let per_element: Vec<DVec3> = d
            .elements
            .iter()
            .map(|e| {
                let (a, b) = span(e);
                DVec3::splat(mean_over(&light, a, b))
            })
            .collect();
        // Per rule: the largest |interpolated mean − value| over the elements (the mean of the
        // field over an element by the midpoint rule on 32 × 32 points).
        let worst = |rule: NodalRule| {
            let field = ElementField::new(&d, 1, &per_element, &[], rule);
            d.elements
                .iter()
                .zip(&per_element)
                .map(|(e, value)| {
                    let (a, b) = span(e);
                    let (lo, hi) = e
                        .vertices()
                        .iter()
                        .fold((f64::INFINITY, f64::NEG_INFINITY), |m, v| {
                            (m.0.min(v.y), m.1.max(v.y))
                        });
                    let mut sum = 0.0;
                    for i in 0..32 {
                        for j in 0..32 {
                            let x = a + (b - a) * (i as f64 + 0.5) / 32.0;
                            let y = lo + (hi - lo) * (j as f64 + 0.5) / 32.0;
                            sum += field.sample(0, DVec3::new(x, y, 0.0)).x;
                        }
                    }
                    (sum / 1024.0 - value.x).abs()
                })
                .fold(0.0f64, f64::max)
        };
        // Per rule: the field's RMS error against the light itself, along the wall's middle.
        let field_error = |rule: NodalRule| {
            let field = ElementField::new(&d, 1, &per_element, &[], rule);
            let sum: f64 = (0..400)
                .map(|i| {
                    let x = (i as f64 + 0.5) / 400.0;
                    (field.sample(0, DVec3::new(x, 0.5, 0.0)).x - light(x)).powi(2)
                })
                .sum();
            (sum / 400.0).sqrt()
        };
        let (gradient, conserving) = (worst(NodalRule::Gradient), worst(NodalRule::Conserving));
        let (gradient_rms, conserving_rms) = (
            field_error(NodalRule::Gradient),
            field_error(NodalRule::Conserving),
        );
        println!(
            "largest element-mean error: gradient {gradient:.4}, conserving {conserving:.4}; \
             field RMS error: gradient {gradient_rms:.4}, conserving {conserving_rms:.4}"
        );
        // Measured: 0.0441 → 0.0188 and 0.0260 → 0.0182.
        assert!(
            gradient > 0.03,
            "the bend misleads the gradients: {gradient}"
        );
        assert!(
            conserving < 0.5 * gradient,
            "element means: conserving {conserving} against gradient {gradient}"
        );
        assert!(
            conserving_rms < 0.8 * gradient_rms,
            "field: conserving {conserving_rms} against gradient {gradient_rms}"
        );
    }

    #[test]
    fn the_field_is_continuous_across_refinement_t_junctions_and_smooth_creases() {
        // Two coplanar quads sharing the edge x = 1 (two surfaces, as two charts of a mesh
        // would be), and a third folded 20° down from the right one's far edge x = 2 (a crease
        // of a curved mesh).
        let grey = DVec3::splat(0.5);
        let fold = 20f64.to_radians();
        let scene = Scene::new(vec![
            Surface::new(
                "left",
                quad(DVec3::ZERO, DVec3::X, DVec3::Y),
                grey,
                DVec3::ZERO,
            ),
            Surface::new(
                "right",
                quad(DVec3::X, DVec3::X, DVec3::Y),
                grey,
                DVec3::ZERO,
            ),
            Surface::new(
                "folded",
                quad(
                    DVec3::X * 2.0,
                    DVec3::new(fold.cos(), 0.0, -fold.sin()),
                    DVec3::Y,
                ),
                grey,
                DVec3::ZERO,
            ),
        ]);
        let settings = SubdivisionSettings {
            patch_size: 10.0,
            elements_per_patch_edge: 1,
            ..SubdivisionSettings::default()
        };
        let mut d = Discretization::uniform(&scene, &settings).unwrap();
        // Refine the left quad twice near the seam and once elsewhere: hanging nodes at 1/4,
        // 1/2 and 3/4 of the shared edge.
        let left = d.elements[0];
        let mut pieces = split_element(&left);
        let near_seam = pieces
            .iter()
            .position(|e| e.centroid.x > 0.5 && e.centroid.y > 0.5)
            .unwrap();
        let grand = split_element(&pieces[near_seam]);
        pieces.remove(near_seam);
        pieces.extend(grand);
        let count = pieces.len() as u32;
        d.elements.splice(0..1, pieces);
        d.patches[0].element_count = count;
        for p in &mut d.patches[1..] {
            p.first_element += count - 1;
        }
        let field = ElementField::new(&d, 3, &values(d.elements.len()), &[], NodalRule::Gradient);
        for k in 0..=64 {
            let y = k as f64 / 64.0;
            let seam = DVec3::new(1.0, y, 0.0);
            let (a, b) = (field.sample(0, seam), field.sample(1, seam));
            assert!(
                (a - b).abs().max_element() < 1e-9,
                "seam at y = {y}: {a} vs {b}"
            );
            let crease = DVec3::new(2.0, y, 0.0);
            let (b, c) = (field.sample(1, crease), field.sample(2, crease));
            assert!(
                (b - c).abs().max_element() < 1e-9,
                "crease at y = {y}: {b} vs {c}"
            );
        }
        // A sealed element gives its neighbours' nodes nothing: with the refined corner sealed,
        // the field along the seam is the right quad's own value where no open left element
        // meets it... and stays continuous.
        let mut sealed = vec![0.0; d.elements.len()];
        sealed[0] = 1.0;
        let field = ElementField::new(
            &d,
            3,
            &values(d.elements.len()),
            &sealed,
            NodalRule::Gradient,
        );
        for k in 0..=16 {
            let seam = DVec3::new(1.0, k as f64 / 16.0, 0.0);
            let (a, b) = (field.sample(0, seam), field.sample(1, seam));
            assert!((a - b).abs().max_element() < 1e-9);
        }
    }

    /// A 4 m floor (z = 0, facing up) under a 1 m emitting panel at z = 2 (facing down) cut
    /// into patches of `patch_size`, and a blocker at z = 1 over x < 0 (facing down), so that
    /// the floor's origin sees the panel's half x > 0 and a point at x = 2.5 all of it.
    fn half_shadowed_floor(patch_size: f64) -> (Scene, Discretization, ReceiverSet) {
        let grey = DVec3::splat(0.5);
        let scene = Scene::new(vec![
            Surface::new(
                "floor",
                quad(DVec3::new(-2.0, -2.0, 0.0), 4.0 * DVec3::X, 4.0 * DVec3::Y),
                grey,
                DVec3::ZERO,
            ),
            Surface::new(
                "panel",
                quad(DVec3::new(-0.5, -0.5, 2.0), DVec3::Y, DVec3::X),
                grey,
                DVec3::new(3.0, 2.0, 1.0),
            ),
            Surface::new(
                "blocker",
                quad(DVec3::new(-3.0, -3.0, 1.0), 6.0 * DVec3::Y, 3.0 * DVec3::X),
                grey,
                DVec3::ZERO,
            ),
        ]);
        scene.validate().expect("a valid scene");
        let d = Discretization::uniform(
            &scene,
            &SubdivisionSettings {
                patch_size,
                elements_per_patch_edge: 1,
                ..SubdivisionSettings::default()
            },
        )
        .expect("valid");
        let geometry = ReceiverSet::from_elements(&d.elements);
        (scene, d, geometry)
    }

    #[test]
    fn sampled_direct_light_is_exact_where_every_emitter_is_seen() {
        // Four emitting patches of one colour, all in view: whatever the picks, one shadow ray
        // gives the sum of their unshadowed light, Σ π L F, as the full test does.
        let (scene, d, geometry) = half_shadowed_floor(0.5);
        let direct = DirectLight::new(&scene, &d, &[], &geometry, 16);
        assert_eq!(direct.emitters.len(), 4);
        let (point, normal) = (DVec3::new(2.5, 0.3, 0.0), DVec3::Z);
        let full = direct.at(point, normal, 0).emitters;
        let panel = &scene.surfaces[1].vertices;
        let exact = std::f64::consts::PI * point_to_polygon_form_factor(point, normal, panel);
        assert!((full - exact * DVec3::new(3.0, 2.0, 1.0)).length() < 1e-9 * full.length());
        for pick in [[0.0, 0.0], [0.3, 0.9], [0.74, 0.2], [0.999_999, 0.5]] {
            let sampled = direct.at_sampled(point, normal, 0, pick).emitters;
            assert!(
                (sampled - full).length() < 1e-12 * full.length(),
                "{pick:?}: {sampled} against {full}"
            );
        }
    }

    #[test]
    fn sampled_direct_light_averages_to_the_targets_visible_share_in_a_penumbra() {
        // One emitting patch, half of it hidden from the floor's origin. Each pick reads the
        // panel as lit or dark; over a fine grid of picks the mean is the targets' visible
        // share of the kernel, Σ_seen k_i / Σ k_i (targets with x > 0), times π L F — about
        // half, as the full test's 256 penumbra targets find.
        let (scene, d, geometry) = half_shadowed_floor(2.0);
        let direct = DirectLight::new(&scene, &d, &[], &geometry, 16);
        assert_eq!(direct.emitters.len(), 1);
        let (point, normal) = (DVec3::ZERO, DVec3::Z);
        let emitter = &direct.emitters[0];
        let kernel = |(q, area): &(DVec3, f64)| {
            let to = *q - point;
            area * normal.dot(to) * emitter.normal.dot(-to) / to.length_squared().powi(2)
        };
        let total: f64 = emitter.samples.iter().map(kernel).sum();
        let seen: f64 = emitter
            .samples
            .iter()
            .filter(|(q, _)| q.x > 0.0)
            .map(kernel)
            .sum();
        let panel = &scene.surfaces[1].vertices;
        let unshadowed = std::f64::consts::PI
            * point_to_polygon_form_factor(point, normal, panel)
            * DVec3::new(3.0, 2.0, 1.0);
        let expected = unshadowed * (seen / total);
        let n = 512;
        let mean = (0..n)
            .map(|i| {
                let pick = [0.5, (i as f64 + 0.5) / n as f64];
                direct.at_sampled(point, normal, 0, pick).emitters
            })
            .sum::<DVec3>()
            / n as f64;
        assert!(
            (mean - expected).length() < 2e-3 * expected.length(),
            "{mean} against {expected}"
        );
        let resolved = direct.at(point, normal, 0).emitters;
        assert!(
            (resolved - 0.5 * unshadowed).length() < 0.02 * resolved.length(),
            "{resolved} against half of {unshadowed}"
        );
        assert!((mean - 0.5 * unshadowed).length() < 0.1 * mean.length());
        // A single pick is one of the two: lit or dark.
        for i in 0..16 {
            let e = direct
                .at_sampled(point, normal, 0, [0.5, (i as f64 + 0.5) / 16.0])
                .emitters;
            assert!(e == DVec3::ZERO || (e - unshadowed).length() < 1e-12 * unshadowed.length());
        }
    }

    #[test]
    fn an_emitter_cut_by_the_receivers_plane_lights_it_from_its_front_part() {
        // A unit block (outward faces) under a ceiling panel that the plane of its face x = 0
        // cuts in two. A point high on that face sees the panel's half at x < 0 unoccluded; the
        // half behind the plane is below its horizon (F counts none of it). Its shadow rays,
        // through the block, must not count: E = π L F exactly, not about half of it.
        let grey = DVec3::splat(0.5);
        let mut surfaces: Vec<Surface> = crate::room::closed_box(1.0, grey, DVec3::ZERO)
            .surfaces
            .into_iter()
            .map(|mut s| {
                s.vertices.reverse();
                s
            })
            .collect();
        let panel = vec![
            DVec3::new(-0.5, 0.25, 1.5),
            DVec3::new(-0.5, 0.75, 1.5),
            DVec3::new(0.5, 0.75, 1.5),
            DVec3::new(0.5, 0.25, 1.5),
        ];
        surfaces.push(Surface::new("panel", panel.clone(), grey, DVec3::ONE));
        let scene = Scene::new(surfaces);
        scene.validate().expect("a valid scene");
        let d = Discretization::uniform(
            &scene,
            &SubdivisionSettings {
                patch_size: 2.0,
                elements_per_patch_edge: 1,
                ..SubdivisionSettings::default()
            },
        )
        .expect("valid");
        let geometry = ReceiverSet::from_elements(&d.elements);
        let direct = DirectLight::new(&scene, &d, &[], &geometry, 64);
        let face = scene
            .surfaces
            .iter()
            .position(|s| s.name == "left")
            .expect("the face x = 0");
        let normal = scene.surfaces[face].normal();
        assert!((normal + DVec3::X).length() < 1e-12, "faces −x: {normal:?}");
        let point = DVec3::new(0.0, 0.5, 0.9);
        let exact = std::f64::consts::PI * point_to_polygon_form_factor(point, normal, &panel);
        let e = direct.at(point, normal, face as u32).emitters;
        assert!(exact > 0.0);
        assert!((e.x - exact).abs() < 1e-9 * exact, "{} vs {exact}", e.x);
    }
}
