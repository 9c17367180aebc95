//! The geodesic dome: an icosahedron subdivided at any integer frequency, pushed onto the unit
//! sphere, and kept above the horizon — the paper's discretization of the hemisphere (§3.2).
//!
//! Each face of the icosahedron is cut into frequency² triangles (Class I, "alternate" breakdown),
//! whose vertices are normalized onto the sphere. Renka's tetrahedral scheme only reaches 4^k
//! cells; this reaches 10·f² (about) for any f. Cells that straddle the horizon are clipped at it
//! (the plane z = 0 passes through the centre, so clipping the flat cell clips its spherical image
//! exactly). Each cell stores
//! - its centre direction: the normalized centroid of the flat (clipped) cell;
//! - its area: the **spherical** area, i.e. the solid angle Ω the cell subtends from the centre
//!   (Van Oosterom–Strackee). The flat area is up to 1/f² smaller and varies from cell to cell,
//!   and it is the solid angle that the delta form factor integrates over;
//! - its delta form factor, by [`DeltaRule`]: the paper's eq. (7), ΔF = cosθ·Ω/π with θ the centre
//!   direction's polar angle, normalized so the hemisphere sums to 1; or the exact value
//!   ΔF = (1/π)∫_cell cosθ dω by Lambert's formula, which sums to 1 by construction.
//!
//! Two layouts share this code: [`Dome::hemisphere`], the paper's dome with precomputed deltas, and
//! [`Dome::sphere`], the whole geodesic sphere with a 2D tree per half, which a shot may turn by
//! any 3D rotation (see [`crate::core::formfactor::DomeRotation`]).
//!
//! Data flow: built once per frequency; [`Dome::covered_cells`] takes a receiving
//! polygon in the shooter's local frame (z along the normal) and reports the cells whose centre
//! direction falls inside its projection, via the [`KdTree2`] over the cells' centres projected on
//! the base (x, y). Cells are stored in tree order, so a reported slot indexes every array here.
//!
//! The selection is exact, not the paper's straight-segment approximation: a receiver's edge
//! projects onto the base as an ellipse arc, not a segment, so the query rectangle bounds each
//! arc's true extremes, and the inside test is done on the sphere with the planes through the
//! centre and each edge (a direction d is inside iff d·(v_k × v_{k+1}) ≥ 0 for every edge).

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

use crate::core::geometry::{SmallPolygon, polygon_solid_angle, projected_solid_angle};
use crate::core::kdtree::{KdTree2, Rect};

/// How each cell's delta form factor is computed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
pub enum DeltaRule {
    /// ΔF = (1/π)∫_cell cosθ dω, exact by Lambert's formula; the cells sum to 1.
    #[default]
    Exact,
    /// The paper's eq. (7): ΔF = cosθ_centre · Ω_cell / π, normalized to sum to 1.
    CellCentre,
}

/// Numbers that describe a dome's quality.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DomeStats {
    pub frequency: u32,
    /// Cells above the horizon, clipped ones included.
    pub cells: usize,
    /// Cells that straddled the horizon and were clipped.
    pub clipped_cells: usize,
    /// Σ cosθ·Ω/π over all cells before normalization (the paper's rule; 1 in the limit).
    pub raw_centre_rule_sum: f64,
    /// Σ of the exact deltas (1 up to rounding: a check, not a correction).
    pub exact_sum: f64,
    /// Largest over smallest spherical area among unclipped cells (1 for a perfect dome).
    pub max_min_area_ratio: f64,
}

/// One geodesic dome: the cells, their data in tree order, and the 2D tree(s).
#[derive(Clone, Debug)]
pub struct Dome {
    /// Unit centre directions, in tree order: the upper half's cells, then (for a
    /// [`Dome::sphere`]) the lower half's.
    pub directions: Vec<DVec3>,
    /// Hemisphere: delta form factors summing to 1. Sphere: Ω/π per cell, to be multiplied by the
    /// cosine to the shooter's normal at shot time.
    pub deltas: Vec<f64>,
    /// Spherical areas (solid angles), in tree order.
    pub solid_angles: Vec<f64>,
    upper: KdTree2,
    /// Over the lower half's centres mirrored to z > 0, so both halves share one query code.
    lower: Option<KdTree2>,
    pub stats: DomeStats,
}

impl Dome {
    /// The paper's dome: the upper hemisphere of a geodesic sphere of the given frequency (≥ 1),
    /// its icosahedron turned by `orientation`, cells straddling the horizon clipped at it.
    pub fn hemisphere(frequency: u32, orientation: DQuat, rule: DeltaRule) -> Self {
        let f = frequency.max(1) as usize;
        let mut cells: Vec<SmallPolygon> = Vec::with_capacity(10 * f * f + 10 * f);
        let mut clipped_cells = 0;
        let mut min_area = f64::INFINITY;
        let mut max_area: f64 = 0.0;
        for tri in geodesic_triangles(f, orientation) {
            let above = SmallPolygon::from_slice(&tri).clip_through_origin(DVec3::Z);
            if above.is_empty() {
                continue;
            }
            if tri.iter().any(|v| v.z < 0.0) {
                clipped_cells += 1;
            } else {
                let omega = polygon_solid_angle(&tri);
                min_area = min_area.min(omega);
                max_area = max_area.max(omega);
            }
            cells.push(above);
        }

        let mut directions = Vec::with_capacity(cells.len());
        let mut solid_angles = Vec::with_capacity(cells.len());
        let mut exact = Vec::with_capacity(cells.len());
        let mut centre_rule = Vec::with_capacity(cells.len());
        for cell in &cells {
            let direction = cell_centre(cell.vertices());
            let omega = polygon_solid_angle(cell.vertices());
            directions.push(direction);
            solid_angles.push(omega);
            // Paper eq. (7): ΔF = cosθ · A_cell / (π r²) with r = 1.
            centre_rule.push(direction.z * omega / PI);
            exact.push(projected_solid_angle(cell.vertices(), DVec3::Z) / PI);
        }
        let raw_centre_rule_sum: f64 = centre_rule.iter().sum();
        let exact_sum: f64 = exact.iter().sum();
        let deltas: Vec<f64> = match rule {
            DeltaRule::Exact => exact,
            DeltaRule::CellCentre => centre_rule
                .iter()
                .map(|d| d / raw_centre_rule_sum)
                .collect(),
        };

        let base: Vec<[f64; 2]> = directions.iter().map(|d| [d.x, d.y]).collect();
        let upper = KdTree2::build(&base);
        let reorder = |values: &[f64]| {
            upper
                .order()
                .iter()
                .map(|&i| values[i as usize])
                .collect::<Vec<_>>()
        };
        let stats = DomeStats {
            frequency: f as u32,
            cells: cells.len(),
            clipped_cells,
            raw_centre_rule_sum,
            exact_sum,
            max_min_area_ratio: max_area / min_area,
        };
        Self {
            deltas: reorder(&deltas),
            solid_angles: reorder(&solid_angles),
            directions: upper
                .order()
                .iter()
                .map(|&i| directions[i as usize])
                .collect(),
            upper,
            lower: None,
            stats,
        }
    }

    /// The whole geodesic sphere (20·f² cells, none clipped) with one 2D tree per half, for domes
    /// that turn freely in 3D: a shot turns the sphere by a random rotation, and the cells above
    /// the shooter's horizon form its dome. Each cell's delta is then cosθ·Ω/π with θ measured
    /// at shot time (the paper's eq. 7), since a cell's cosine depends on the rotation.
    pub fn sphere(frequency: u32) -> Self {
        let f = frequency.max(1) as usize;
        let (mut upper_cells, mut lower_cells) = (Vec::new(), Vec::new());
        let (mut min_area, mut max_area) = (f64::INFINITY, 0.0f64);
        // A generic fixed orientation, so that no cell centre lies on the equator where the two
        // halves meet (the identity puts a ring of centres exactly at z = 0).
        for tri in geodesic_triangles(f, uniform_rotation(0.137, 0.291, 0.613)) {
            let direction = cell_centre(&tri);
            let omega = polygon_solid_angle(&tri);
            min_area = min_area.min(omega);
            max_area = max_area.max(omega);
            if direction.z >= 0.0 {
                upper_cells.push((direction, omega))
            } else {
                lower_cells.push((direction, omega))
            }
        }
        let tree_of = |cells: &[(DVec3, f64)]| {
            KdTree2::build(&cells.iter().map(|(d, _)| [d.x, d.y]).collect::<Vec<_>>())
        };
        let (upper, lower) = (tree_of(&upper_cells), tree_of(&lower_cells));
        let mut directions = Vec::with_capacity(upper_cells.len() + lower_cells.len());
        let mut solid_angles = Vec::with_capacity(directions.capacity());
        for (tree, cells) in [(&upper, &upper_cells), (&lower, &lower_cells)] {
            for &i in tree.order() {
                directions.push(cells[i as usize].0);
                solid_angles.push(cells[i as usize].1);
            }
        }
        let total: f64 = solid_angles.iter().sum();
        let upper_centre_rule: f64 = directions
            .iter()
            .zip(&solid_angles)
            .map(|(d, o)| d.z.max(0.0) * o / PI)
            .sum();
        let stats = DomeStats {
            frequency: f as u32,
            cells: directions.len(),
            clipped_cells: 0,
            raw_centre_rule_sum: upper_centre_rule,
            exact_sum: total / (4.0 * PI),
            max_min_area_ratio: max_area / min_area,
        };
        Self {
            deltas: solid_angles.iter().map(|o| o / PI).collect(),
            solid_angles,
            directions,
            upper,
            lower: Some(lower),
            stats,
        }
    }

    pub fn len(&self) -> usize {
        self.directions.len()
    }

    pub fn is_empty(&self) -> bool {
        self.directions.is_empty()
    }

    /// Whether this is a whole [`Dome::sphere`].
    pub fn is_sphere(&self) -> bool {
        self.lower.is_some()
    }

    /// Calls `visit(slot)` for every cell of the upper half whose centre direction lies in
    /// `region`, via the 2D tree: the rectangle query, then the exact inside test.
    #[inline]
    pub fn covered_cells(&self, region: &SphericalRegion, mut visit: impl FnMut(usize)) {
        self.upper.query(region.base_rect, |slot| {
            if region.contains(self.directions[slot]) {
                visit(slot);
            }
        });
    }

    /// The same for the lower half of a sphere; `mirrored_region` is the region with z negated
    /// (so it lies above z = 0, where the lower tree's mirrored centres are).
    #[inline]
    pub fn covered_cells_lower(
        &self,
        mirrored_region: &SphericalRegion,
        mut visit: impl FnMut(usize),
    ) {
        let Some(lower) = &self.lower else { return };
        let offset = self.upper.len();
        lower.query(mirrored_region.base_rect, |slot| {
            let d = self.directions[offset + slot];
            if mirrored_region.contains(DVec3::new(d.x, d.y, -d.z)) {
                visit(offset + slot);
            }
        });
    }

    /// The upper-half selection by testing every cell: the reference the tree is checked against.
    pub fn covered_cells_brute_force(
        &self,
        region: &SphericalRegion,
        mut visit: impl FnMut(usize),
    ) {
        for (slot, d) in self.directions[..self.upper.len()].iter().enumerate() {
            if region.contains(*d) {
                visit(slot);
            }
        }
    }
}

/// The flat cells of a Class I geodesic sphere: each icosahedron face cut into f² triangles,
/// vertices at the barycentric grid points pushed onto the unit sphere.
fn geodesic_triangles(f: usize, orientation: DQuat) -> Vec<[DVec3; 3]> {
    let (ico_vertices, ico_faces) = icosahedron();
    let ico_vertices: Vec<DVec3> = ico_vertices.iter().map(|v| orientation * *v).collect();
    let mut out = Vec::with_capacity(20 * f * f);
    for [a, b, c] in ico_faces {
        let (a, b, c) = (ico_vertices[a], ico_vertices[b], ico_vertices[c]);
        let point = |i: usize, j: usize| {
            let (wi, wj) = (i as f64 / f as f64, j as f64 / f as f64);
            (a * (1.0 - wi - wj) + b * wi + c * wj).normalize()
        };
        for j in 0..f {
            for i in 0..f - j {
                out.push([point(i, j), point(i + 1, j), point(i, j + 1)]);
                if i + j + 1 < f {
                    out.push([point(i + 1, j), point(i + 1, j + 1), point(i, j + 1)]);
                }
            }
        }
    }
    out
}

/// A cell's centre direction: its flat centroid pushed onto the sphere.
fn cell_centre(vertices: &[DVec3]) -> DVec3 {
    (vertices.iter().copied().sum::<DVec3>() / vertices.len() as f64).normalize()
}

/// A convex polygon seen from the origin: the cone of directions through it, clipped to z ≥ 0,
/// with the bounding rectangle of its projection on the base z = 0.
#[derive(Clone, Copy, Debug)]
pub struct SphericalRegion {
    edge_normals: [DVec3; crate::core::geometry::SMALL_POLYGON_MAX],
    edge_count: usize,
    pub base_rect: Rect,
}

impl SphericalRegion {
    /// `polygon` is in the shooter's local frame (origin at the shooter, z up) and must already be
    /// clipped to z ≥ 0. `None` if it is seen edge-on or is empty.
    pub fn new(polygon: &SmallPolygon) -> Option<Self> {
        let v = polygon.vertices();
        let n = v.len();
        if n < 3 {
            return None;
        }
        // Unit directions to the vertices and the (unnormalized) planes through consecutive ones.
        let mut unit = [DVec3::ZERO; crate::core::geometry::SMALL_POLYGON_MAX];
        let mut cross = [DVec3::ZERO; crate::core::geometry::SMALL_POLYGON_MAX];
        let mut inner = DVec3::ZERO;
        for k in 0..n {
            unit[k] = v[k].normalize();
            inner += unit[k];
        }
        // Orientation: the interior must be on the positive side of every edge plane; all edges of
        // a convex polygon agree, so the sign is taken from the plane with the largest margin.
        let mut orientation = 0.0f64;
        for k in 0..n {
            cross[k] = unit[k].cross(unit[(k + 1) % n]);
            let margin = cross[k].dot(inner);
            if margin.abs() > orientation.abs() {
                orientation = margin;
            }
        }
        if orientation == 0.0 || !orientation.is_finite() {
            return None;
        }
        let sign = orientation.signum();
        let mut edge_normals = [DVec3::ZERO; crate::core::geometry::SMALL_POLYGON_MAX];
        let mut edge_count = 0;
        let mut min = [f64::INFINITY; 2];
        let mut max = [f64::NEG_INFINITY; 2];
        for k in 0..n {
            let length = cross[k].length();
            // A (nearly) repeated vertex, as clipping leaves where a vertex lies on the clip
            // plane: its cross product is rounding noise, and a plane from noise would cut the
            // region at random. Dropping an edge shorter than 1e-10 rad widens the region by at
            // most that angle.
            if length.is_nan() || length <= 1e-10 {
                continue;
            }
            let arc_normal = cross[k] / length;
            edge_normals[edge_count] = arc_normal * sign;
            edge_count += 1;
            arc_extent(unit[k], unit[(k + 1) % n], arc_normal, &mut min, &mut max);
        }
        if edge_count < 3 {
            return None;
        }
        // Padding so a centre exactly on the border reaches the exact test, which decides.
        let pad = 1e-12;
        Some(Self {
            edge_normals,
            edge_count,
            base_rect: Rect {
                min: [min[0] - pad, min[1] - pad],
                max: [max[0] + pad, max[1] + pad],
            },
        })
    }

    /// Whether the unit direction `d` is inside (borders included).
    #[inline]
    pub fn contains(&self, d: DVec3) -> bool {
        self.edge_normals[..self.edge_count]
            .iter()
            .all(|e| e.dot(d) >= 0.0)
    }
}

/// Grows `min`/`max` to hold the base projection (x, y) of the great-circle arc from unit `a` to
/// unit `b` (the shorter way), on the great circle with unit normal n = a×b/|a×b| (`normal`).
/// On that circle the largest value of e·p (e = x̂ or ŷ) is |m| at the direction of
/// m = e − (e·n) n, and the smallest is −|m| at −m; either is an interior extreme of the arc iff it
/// lies between a and b, i.e. on the positive side of the planes with normals n × a and b × n.
/// No trigonometry: a handful of dot and cross products and one square root per axis.
#[inline]
fn arc_extent(a: DVec3, b: DVec3, normal: DVec3, min: &mut [f64; 2], max: &mut [f64; 2]) {
    for axis in 0..2 {
        min[axis] = min[axis].min(a[axis]).min(b[axis]);
        max[axis] = max[axis].max(a[axis]).max(b[axis]);
    }
    let (after_a, before_b) = (normal.cross(a), b.cross(normal));
    for axis in 0..2 {
        let mut m = -normal * normal[axis];
        m[axis] += 1.0;
        let (sa, sb) = (m.dot(after_a), m.dot(before_b));
        let r = m.length();
        if sa >= 0.0 && sb >= 0.0 {
            max[axis] = max[axis].max(r);
        }
        if sa <= 0.0 && sb <= 0.0 {
            min[axis] = min[axis].min(-r);
        }
    }
}

/// The regular icosahedron with vertices on the unit sphere, faces wound outward.
fn icosahedron() -> (Vec<DVec3>, Vec<[usize; 3]>) {
    let phi = (1.0 + 5f64.sqrt()) / 2.0;
    let mut vertices = Vec::with_capacity(12);
    for &s1 in &[-1.0, 1.0] {
        for &s2 in &[-1.0, 1.0] {
            vertices.push(DVec3::new(0.0, s1, s2 * phi));
            vertices.push(DVec3::new(s1, s2 * phi, 0.0));
            vertices.push(DVec3::new(s2 * phi, 0.0, s1));
        }
    }
    // Edges have length 2 in these coordinates; every triple of mutually adjacent vertices is a face.
    let adjacent = |i: usize, j: usize| ((vertices[i] - vertices[j]).length() - 2.0).abs() < 1e-9;
    let mut faces = Vec::with_capacity(20);
    for i in 0..12 {
        for j in i + 1..12 {
            for k in j + 1..12 {
                if adjacent(i, j) && adjacent(j, k) && adjacent(i, k) {
                    let outward = (vertices[j] - vertices[i])
                        .cross(vertices[k] - vertices[i])
                        .dot(vertices[i])
                        > 0.0;
                    faces.push(if outward { [i, j, k] } else { [i, k, j] });
                }
            }
        }
    }
    debug_assert_eq!(faces.len(), 20);
    (vertices.into_iter().map(|v| v.normalize()).collect(), faces)
}

/// A uniformly distributed random rotation from three uniform numbers in [0, 1)
/// (Shoemake 1992, "Uniform random rotations", Graphics Gems III).
pub fn uniform_rotation(u1: f64, u2: f64, u3: f64) -> DQuat {
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    let (t2, t3) = (2.0 * PI * u2, 2.0 * PI * u3);
    DQuat::from_xyzw(a * t2.sin(), a * t2.cos(), b * t3.sin(), b * t3.cos()).normalize()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arc_extent_bounds_densely_sampled_arcs_tightly() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
        for _ in 0..2000 {
            let mut random_unit = || {
                DVec3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(0.0..1.0),
                )
                .normalize()
            };
            let (a, b) = (random_unit(), random_unit());
            let (mut min, mut max) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
            arc_extent(a, b, a.cross(b).normalize(), &mut min, &mut max);
            let (mut smin, mut smax) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
            for k in 0..=2000 {
                let t = k as f64 / 2000.0;
                // Slerp by normalizing the chord point: same arc, same endpoints.
                let p = (a * (1.0 - t) + b * t).normalize();
                for axis in 0..2 {
                    smin[axis] = smin[axis].min(p[axis]);
                    smax[axis] = smax[axis].max(p[axis]);
                }
            }
            for axis in 0..2 {
                assert!(min[axis] <= smin[axis] + 1e-12 && max[axis] >= smax[axis] - 1e-12);
                assert!(smin[axis] - min[axis] < 1e-5 && max[axis] - smax[axis] < 1e-5);
            }
        }
    }

    #[test]
    fn icosahedron_is_regular() {
        let (v, f) = icosahedron();
        assert_eq!(v.len(), 12);
        assert_eq!(f.len(), 20);
        let total: f64 = f
            .iter()
            .map(|[a, b, c]| polygon_solid_angle(&[v[*a], v[*b], v[*c]]))
            .sum();
        assert!((total - 4.0 * PI).abs() < 1e-9);
    }

    #[test]
    fn any_frequency_tiles_the_hemisphere() {
        for frequency in [1, 2, 3, 5, 7, 16, 33] {
            for (i, q) in [
                DQuat::IDENTITY,
                uniform_rotation(0.3, 0.6, 0.1),
                uniform_rotation(0.9, 0.2, 0.7),
            ]
            .into_iter()
            .enumerate()
            {
                for rule in [DeltaRule::Exact, DeltaRule::CellCentre] {
                    let dome = Dome::hemisphere(frequency, q, rule);
                    let omega: f64 = dome.solid_angles.iter().sum();
                    assert!(
                        (omega - 2.0 * PI).abs() < 1e-9,
                        "f={frequency} orientation {i}: Ω = {omega}"
                    );
                    let sum: f64 = dome.deltas.iter().sum();
                    assert!((sum - 1.0).abs() < 1e-12, "f={frequency}: Σ ΔF = {sum}");
                    assert!((dome.stats.exact_sum - 1.0).abs() < 1e-12);
                    assert!(
                        dome.directions
                            .iter()
                            .all(|d| d.z >= 0.0 && (d.length() - 1.0).abs() < 1e-12)
                    );
                    // Whole-sphere cell count is 20 f²; the upper half holds about half, plus the
                    // clipped cells along the horizon.
                    let full = 20 * frequency as usize * frequency as usize;
                    assert!(
                        dome.len() >= full / 2
                            && dome.len() <= full / 2 + 4 * 10 * frequency as usize
                    );
                }
            }
        }
    }

    #[test]
    fn the_sphere_has_every_cell_once_and_both_trees_cover_their_half() {
        for frequency in [1, 3, 16] {
            let sphere = Dome::sphere(frequency);
            assert_eq!(sphere.len(), 20 * (frequency * frequency) as usize);
            let omega: f64 = sphere.solid_angles.iter().sum();
            assert!((omega - 4.0 * PI).abs() < 1e-9);
            assert!(sphere.is_sphere());
            // A region holding the whole upper (lower, mirrored) half selects exactly that half.
            let square = SmallPolygon::from_slice(&[
                DVec3::new(-10.0, -10.0, 1e-9),
                DVec3::new(10.0, -10.0, 1e-9),
                DVec3::new(10.0, 10.0, 1e-9),
                DVec3::new(-10.0, 10.0, 1e-9),
            ]);
            let region = SphericalRegion::new(&square).unwrap();
            let (mut up, mut down) = (0, 0);
            sphere.covered_cells(&region, |slot| {
                assert!(sphere.directions[slot].z >= 0.0);
                up += 1;
            });
            sphere.covered_cells_lower(&region, |slot| {
                assert!(sphere.directions[slot].z < 0.0);
                down += 1;
            });
            let upper_count = sphere.directions.iter().filter(|d| d.z >= 0.0).count();
            assert!(
                up >= upper_count - 4 * frequency as usize && up <= upper_count,
                "{up} of {upper_count}"
            );
            assert!(up + down >= sphere.len() - 8 * frequency as usize);
        }
    }

    #[test]
    fn the_centre_rule_converges_to_one_and_cells_are_nearly_equal() {
        let coarse = Dome::hemisphere(4, DQuat::IDENTITY, DeltaRule::CellCentre).stats;
        let fine = Dome::hemisphere(32, DQuat::IDENTITY, DeltaRule::CellCentre).stats;
        assert!((fine.raw_centre_rule_sum - 1.0).abs() < (coarse.raw_centre_rule_sum - 1.0).abs());
        assert!(
            (fine.raw_centre_rule_sum - 1.0).abs() < 1e-3,
            "{}",
            fine.raw_centre_rule_sum
        );
        // Class I cells with normalized (not slerped) vertices differ in area by a bounded factor:
        // measured 1.93 at f = 32 (cells near the icosahedron's vertices are smallest, those at
        // face centres largest), against the unbounded ratio of a latitude-longitude split.
        assert!(fine.max_min_area_ratio < 2.0, "{}", fine.max_min_area_ratio);
        assert!(
            coarse.max_min_area_ratio < 2.0,
            "{}",
            coarse.max_min_area_ratio
        );
    }
}
