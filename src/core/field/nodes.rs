//! The element field's nodes: one value per vertex and smooth group, by a [`NodalRule`].

use glam::DVec3;
use std::collections::HashMap;

use super::*;

/// Nodal values: one node per vertex position and smooth group (elements meeting there whose
/// normals lie within [`SMOOTHING_ANGLE_DEGREES`] of the group's first), valued at the
/// area-weighted mean of its elements, then made conforming at T-junctions.
pub(super) struct Nodes {
    /// Per element, per vertex: its node.
    pub of_vertex: Vec<[u32; 4]>,
    pub value: Vec<DVec3>,
}

impl Nodes {
    /// Nodes for `per_element`'s values by `rule`; with `guide` (one value per element) every
    /// choice the rule makes by value — a gradient's shrinkage, a node clamped to its elements'
    /// range or to zero — is the guide's, so the nodes are linear in `per_element`: parts of a
    /// sum guided by the sum add up to the sum's nodes (a bake's light layers). `None`: the
    /// values guide themselves.
    ///
    /// One function, long: grouping vertices into nodes, valuing them and making T-junctions
    /// conform are three passes over the same position-keyed maps, which would otherwise have
    /// to be handed between functions.
    pub fn new(
        elements: &[crate::core::patches::Element],
        per_element: &[DVec3],
        guide: Option<&[DVec3]>,
        sealed: &[f64],
        quantum: f64,
        rule: NodalRule,
    ) -> Self {
        let guided = guide.is_some();
        let guide = guide.unwrap_or(per_element);
        let key = |p: DVec3| {
            let q = (p / quantum).round();
            [q.x as i64, q.y as i64, q.z as i64]
        };
        let smooth = SMOOTHING_ANGLE_DEGREES.to_radians().cos() - 1e-9;
        // Per position: its groups as (first normal, node).
        let mut at: HashMap<[i64; 3], Vec<(DVec3, u32)>> = HashMap::new();
        let mut node_count = 0u32;
        // Per node: where it is and its smooth group's first normal (for the T-junctions).
        let (mut position, mut group_normal) = (Vec::new(), Vec::new());
        let mut of_vertex = vec![[0u32; 4]; elements.len()];
        for (j, e) in elements.iter().enumerate() {
            for (k, v) in e.vertices().iter().enumerate() {
                let groups = at.entry(key(*v)).or_default();
                let node = match groups.iter().find(|(n, _)| n.dot(e.normal) >= smooth) {
                    Some(&(_, node)) => {
                        // The last vertex seen stands for the node (they differ by rounding).
                        position[node as usize] = *v;
                        node
                    }
                    None => {
                        groups.push((e.normal, node_count));
                        position.push(*v);
                        group_normal.push(e.normal);
                        node_count += 1;
                        node_count - 1
                    }
                };
                of_vertex[j][k] = node;
            }
        }
        let wholly_sealed = |j: usize| sealed.get(j).is_some_and(|f| *f >= 1.0 - 1e-9);
        let element_gradients: Vec<[DVec3; 3]> = match rule {
            NodalRule::Mean => vec![[DVec3::ZERO; 3]; elements.len()],
            NodalRule::Gradient | NodalRule::Conserving => gradients(
                elements,
                per_element,
                guided.then_some(guide),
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
        // The guide's estimates are summed alongside (the same sums where it is the values).
        let gradients_of_guide = match (rule, guided) {
            (NodalRule::Gradient | NodalRule::Conserving, true) => gradients(
                elements,
                guide,
                None,
                &of_vertex,
                node_count,
                &wholly_sealed,
            ),
            _ => element_gradients.clone(),
        };
        let mut sums = vec![NodeSums::default(); node_count as usize];
        let mut range = vec![NodeRange::default(); node_count as usize];
        for (j, e) in elements.iter().enumerate() {
            let (g, guide_g) = (element_gradients[j], gradients_of_guide[j]);
            let vertices = e.vertices();
            for (k, v) in vertices.iter().enumerate() {
                let node = of_vertex[j][k] as usize;
                // Only the gradient rule extrapolates; a mean stays in its range anyway.
                if rule != NodalRule::Mean && !wholly_sealed(j) {
                    let n = vertices.len();
                    let (a, b) = (vertices[(k + 1) % n] - *v, vertices[(k + n - 1) % n] - *v);
                    range[node].take(guide[j], per_element[j], a.angle_between(b));
                }
                let d = *v - e.centroid;
                let carried = |value: DVec3, g: [DVec3; 3]| {
                    value + DVec3::new(g[0].dot(d), g[1].dot(d), g[2].dot(d))
                };
                let weight = 1.0 / d.length().max(1e-12);
                sums[node].add(
                    wholly_sealed(j),
                    carried(per_element[j], g),
                    carried(guide[j], guide_g),
                    weight,
                );
            }
        }
        let full_turn = 2.0 * std::f64::consts::PI - 1e-6;
        let (mut value, mut guide_value): (Vec<DVec3>, Vec<DVec3>) = sums
            .iter()
            .zip(&range)
            .map(|(sums, range)| {
                let pick = |estimate: DVec3, guide: DVec3, bounds: Option<&NodeRange>| {
                    let (mut value, mut guided) = (estimate, guide);
                    for c in 0..3 {
                        // Inside a surface — elements all around the node — a linear
                        // function's value there lies between its elements' values: keeping
                        // it there stops the gradients overshooting across a penumbra's steep
                        // edge. On the outline the extrapolation is the point, and only
                        // negative light is ruled out.
                        let (floor, ceiling) = match bounds {
                            Some(r) => ((r.lo[c], r.lo_value[c]), (r.hi[c], r.hi_value[c])),
                            None => ((0.0, 0.0), (f64::INFINITY, f64::INFINITY)),
                        };
                        if guide[c] < floor.0 || guide[c].is_nan() {
                            (value[c], guided[c]) = (floor.1, floor.0);
                        } else if guide[c] > ceiling.0 {
                            (value[c], guided[c]) = (ceiling.1, ceiling.0);
                        }
                    }
                    (value, guided)
                };
                if sums.open_weight > 0.0 {
                    let w = sums.open_weight;
                    let inside = (range.turn >= full_turn).then_some(range);
                    pick(sums.open / w, sums.open_guide / w, inside)
                } else if sums.sealed_weight > 0.0 {
                    let w = sums.sealed_weight;
                    pick(sums.sealed / w, sums.sealed_guide / w, None)
                } else {
                    (DVec3::ZERO, DVec3::ZERO)
                }
            })
            .unzip();

        if rule == NodalRule::Conserving {
            conserve_means(
                elements,
                (per_element, guide),
                sealed,
                &of_vertex,
                (&mut value, &mut guide_value),
            );
        }

        // T-junctions: a node inside a coarser element's edge (where refinement stopped on one
        // side, where a contact cut one patch and not its neighbour, where two surfaces of one
        // plane were cut differently) takes the value the edge interpolates there, so the finer
        // side interpolates along the edge exactly as the coarser one does: the field is
        // continuous. Longer edges first, so an end that is itself such a node is settled
        // before it is used. Wholly sealed elements' edges are left out: their values are
        // their neighbours', not a witness of their own.
        let mut edges: Vec<(f64, usize, usize)> = Vec::new();
        for (j, e) in elements.iter().enumerate() {
            if wholly_sealed(j) {
                continue;
            }
            let n = e.vertices().len();
            for k in 0..n {
                let (a, b) = (e.vertices[k], e.vertices[(k + 1) % n]);
                edges.push(((b - a).length(), j, k));
            }
        }
        edges.sort_by(|x, y| y.0.total_cmp(&x.0).then((x.1, x.2).cmp(&(y.1, y.2))));
        // Nodes in a grid of cells about an edge long, to find those on an edge.
        let cell = edges
            .get(edges.len() / 2)
            .map_or(1.0, |edge| edge.0)
            .max(quantum * 16.0);
        let cell_of = |p: DVec3| {
            let c = (p / cell).floor();
            [c.x as i64, c.y as i64, c.z as i64]
        };
        let mut grid: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
        for (node, p) in position.iter().enumerate() {
            grid.entry(cell_of(*p)).or_default().push(node as u32);
        }
        let tolerance = 4.0 * quantum;
        let mut on_edge: Vec<(u32, f64)> = Vec::new();
        let mut cells: Vec<[i64; 3]> = Vec::new();
        for &(length, j, k) in &edges {
            if length <= 2.0 * tolerance {
                continue;
            }
            let e = &elements[j];
            let n = e.vertices().len();
            let (a, b) = (e.vertices[k], e.vertices[(k + 1) % n]);
            let (na, nb) = (of_vertex[j][k], of_vertex[j][(k + 1) % n]);
            let (lo, hi) = (cell_of(a.min(b) - tolerance), cell_of(a.max(b) + tolerance));
            // The cells the edge can touch: its bounds' where they are few, else the cells of
            // points every half cell along it and their neighbours (a long diagonal edge over a
            // fine grid would otherwise visit a volume of cells).
            cells.clear();
            if (0..3).map(|i| hi[i] - lo[i] + 1).product::<i64>() <= 64 {
                for z in lo[2]..=hi[2] {
                    for y in lo[1]..=hi[1] {
                        for x in lo[0]..=hi[0] {
                            cells.push([x, y, z]);
                        }
                    }
                }
            } else {
                let steps = (2.0 * length / cell).ceil() as usize;
                for k in 0..=steps {
                    let c = cell_of(a + (b - a) * (k as f64 / steps as f64));
                    for dz in -1..=1 {
                        for dy in -1..=1 {
                            for dx in -1..=1 {
                                cells.push([c[0] + dx, c[1] + dy, c[2] + dz]);
                            }
                        }
                    }
                }
                cells.sort_unstable();
                cells.dedup();
            }
            on_edge.clear();
            for key in &cells {
                for &node in grid.get(key).into_iter().flatten() {
                    if node == na || node == nb {
                        continue;
                    }
                    let p = position[node as usize];
                    let t = (p - a).dot(b - a) / (length * length);
                    let off = (a + (b - a) * t - p).length();
                    let inside = t * length > tolerance && (1.0 - t) * length > tolerance;
                    let same_side = group_normal[node as usize].dot(e.normal) >= smooth;
                    if inside && off <= tolerance && same_side {
                        on_edge.push((node, t));
                    }
                }
            }
            for &(node, t) in &on_edge {
                value[node as usize] = value[na as usize].lerp(value[nb as usize], t);
            }
        }
        Self { of_vertex, value }
    }
}

/// A node's sums of its elements' carried estimates and their weights, open and wholly
/// sealed apart, of the values and of the guide.
#[derive(Clone, Copy, Default)]
struct NodeSums {
    open: DVec3,
    open_guide: DVec3,
    open_weight: f64,
    sealed: DVec3,
    sealed_guide: DVec3,
    sealed_weight: f64,
}

impl NodeSums {
    fn add(&mut self, sealed: bool, estimate: DVec3, guide: DVec3, weight: f64) {
        if sealed {
            self.sealed += estimate * weight;
            self.sealed_guide += guide * weight;
            self.sealed_weight += weight;
        } else {
            self.open += estimate * weight;
            self.open_guide += guide * weight;
            self.open_weight += weight;
        }
    }
}

/// A node's open elements: per channel the guide's least and largest value and the values of
/// the elements that hold them, and the angle they fill around it.
#[derive(Clone, Copy)]
struct NodeRange {
    lo: DVec3,
    lo_value: DVec3,
    hi: DVec3,
    hi_value: DVec3,
    turn: f64,
}

impl Default for NodeRange {
    fn default() -> Self {
        Self {
            lo: DVec3::INFINITY,
            lo_value: DVec3::ZERO,
            hi: DVec3::NEG_INFINITY,
            hi_value: DVec3::ZERO,
            turn: 0.0,
        }
    }
}

impl NodeRange {
    fn take(&mut self, guide: DVec3, value: DVec3, angle: f64) {
        for c in 0..3 {
            if guide[c] < self.lo[c] {
                (self.lo[c], self.lo_value[c]) = (guide[c], value[c]);
            }
            if guide[c] > self.hi[c] {
                (self.hi[c], self.hi_value[c]) = (guide[c], value[c]);
            }
        }
        self.turn += angle;
    }
}

/// [`NodalRule::Conserving`]'s relaxation: [`CONSERVING_SWEEPS`] Jacobi sweeps, each moving
/// every node by Σ_j A_j (E_j − Ē_j) / Σ_j A_j over the open elements j that share it (Ē_j the
/// mean of j's nodal values, its interpolant's mean), never below zero. Partly sealed elements
/// take no part: their value belongs to their open part, not to their whole interpolant.
fn conserve_means(
    elements: &[crate::core::patches::Element],
    (per_element, guide): (&[DVec3], &[DVec3]),
    sealed: &[f64],
    of_vertex: &[[u32; 4]],
    (value, guide_value): (&mut [DVec3], &mut [DVec3]),
) {
    let open = |j: usize| sealed.get(j).is_none_or(|f| *f <= 0.0);
    for _ in 0..CONSERVING_SWEEPS {
        let mut shift = vec![(DVec3::ZERO, DVec3::ZERO, 0.0f64); value.len()];
        for (j, e) in elements.iter().enumerate() {
            if !open(j) {
                continue;
            }
            let nodes = &of_vertex[j][..e.vertices().len()];
            let mean = |of: &[DVec3]| {
                nodes.iter().map(|&n| of[n as usize]).sum::<DVec3>() / nodes.len() as f64
            };
            let residual = per_element[j] - mean(value);
            let guide_residual = guide[j] - mean(guide_value);
            for &n in nodes {
                let s = &mut shift[n as usize];
                s.0 += residual * e.area;
                s.1 += guide_residual * e.area;
                s.2 += e.area;
            }
        }
        for ((v, g), (sum, guide_sum, area)) in
            value.iter_mut().zip(guide_value.iter_mut()).zip(shift)
        {
            if area > 0.0 {
                // Never below zero, as the guide says.
                let (moved, guide_moved) = (*v + sum / area, *g + guide_sum / area);
                for c in 0..3 {
                    (v[c], g[c]) = if guide_moved[c] < 0.0 || guide_moved[c].is_nan() {
                        (0.0, 0.0)
                    } else {
                        (moved[c], guide_moved[c])
                    };
                }
            }
        }
    }
}

/// Per element, its least-squares gradient from the open (or, for a wholly sealed element, the
/// sealed) elements sharing one of its nodes — the sealed ones' values are not an open
/// element's light — shrunk where the neighbours cannot tell it from noise
/// ([`least_squares_gradient`]).
fn gradients(
    elements: &[crate::core::patches::Element],
    per_element: &[DVec3],
    guide: Option<&[DVec3]>,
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
            let guide_offsets: Option<Vec<DVec3>> = guide.map(|guide| {
                neighbours
                    .iter()
                    .map(|&k| guide[k as usize] - guide[j])
                    .collect()
            });
            guided_gradient(
                e.normal,
                &offsets,
                guide_offsets.as_deref(),
                GradientFit::Smoothed,
            )
        })
        .collect()
}
