//! Geometry shared by every form-factor method: orthonormal frames, small convex polygons that
//! live on the stack, half-space clipping, the solid angle and the projected solid angle of a
//! polygon seen from a point, and stratified sample points over a polygon.
//!
//! Everything is `f64` ([`DVec3`]): the stability suite puts receivers at 1e-6 and 1e6 metres,
//! where `f32` cosines and cross products lose all their digits.
//!
//! Limits: polygons are convex and planar; [`SmallPolygon`] holds at most [`SMALL_POLYGON_MAX`]
//! vertices, which is enough for a quad clipped by five planes.

use glam::DVec3;
use std::f64::consts::PI;

/// The most vertices a [`SmallPolygon`] holds: a quad clipped by up to 6 planes (the hemicube
/// clips by 5). Small, because clipping copies it in the per-element hot loop.
pub const SMALL_POLYGON_MAX: usize = 10;

/// A right-handed orthonormal frame: `tangent × bitangent = normal`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    pub tangent: DVec3,
    pub bitangent: DVec3,
    pub normal: DVec3,
}

impl Frame {
    /// A frame around a unit normal, continuous in `normal` except at one point (Duff et al. 2017,
    /// "Building an Orthonormal Basis, Revisited", as in pbrt-v4's `CoordinateSystem`).
    pub fn from_normal(normal: DVec3) -> Self {
        let sign = 1.0f64.copysign(normal.z);
        let a = -1.0 / (sign + normal.z);
        let b = normal.x * normal.y * a;
        let tangent = DVec3::new(
            1.0 + sign * normal.x * normal.x * a,
            sign * b,
            -sign * normal.x,
        );
        let bitangent = DVec3::new(b, sign + normal.y * normal.y * a, -normal.y);
        Self {
            tangent,
            bitangent,
            normal,
        }
    }

    /// The same frame turned by `angle` radians about its normal.
    pub fn rotated(&self, angle: f64) -> Self {
        let (s, c) = angle.sin_cos();
        Self {
            tangent: self.tangent * c + self.bitangent * s,
            bitangent: self.bitangent * c - self.tangent * s,
            normal: self.normal,
        }
    }

    /// World vector → frame coordinates (x along tangent, z along normal).
    #[inline]
    pub fn to_local(&self, v: DVec3) -> DVec3 {
        DVec3::new(
            v.dot(self.tangent),
            v.dot(self.bitangent),
            v.dot(self.normal),
        )
    }

    /// Frame coordinates → world vector.
    #[inline]
    pub fn to_world(&self, v: DVec3) -> DVec3 {
        self.tangent * v.x + self.bitangent * v.y + self.normal * v.z
    }
}

/// A convex polygon of at most [`SMALL_POLYGON_MAX`] vertices, stored inline so that clipping in
/// the per-element hot loop never allocates.
#[derive(Clone, Copy, Debug)]
pub struct SmallPolygon {
    vertices: [DVec3; SMALL_POLYGON_MAX],
    len: usize,
}

impl Default for SmallPolygon {
    fn default() -> Self {
        Self {
            vertices: [DVec3::ZERO; SMALL_POLYGON_MAX],
            len: 0,
        }
    }
}

impl SmallPolygon {
    /// Copies `vertices`; panics if there are more than [`SMALL_POLYGON_MAX`].
    pub fn from_slice(vertices: &[DVec3]) -> Self {
        let mut polygon = Self::default();
        polygon.vertices[..vertices.len()].copy_from_slice(vertices);
        polygon.len = vertices.len();
        polygon
    }

    #[inline]
    pub fn vertices(&self) -> &[DVec3] {
        &self.vertices[..self.len]
    }

    #[inline]
    pub fn len(&self) -> usize {
        self.len
    }

    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    #[inline]
    fn push(&mut self, v: DVec3) {
        // A convex n-gon clipped by one plane gains at most one vertex; callers clip at most
        // SMALL_POLYGON_MAX - 4 times, so this never overflows.
        self.vertices[self.len] = v;
        self.len += 1;
    }

    /// Keeps the part where `plane.dot(v) >= 0` (a half-space through the origin; translate first
    /// for other planes). Sutherland–Hodgman on one plane; the new vertices lie exactly on it
    /// up to rounding.
    pub fn clip_through_origin(&self, plane: DVec3) -> Self {
        self.clip(|v| plane.dot(v))
    }

    /// Keeps the part where `side · z >= 0`, with the new vertices exactly on z = 0, so that a
    /// region split at the equator leaves no sliver of directions between its two halves.
    pub fn clip_at_equator(&self, side: f64) -> Self {
        let mut out = self.clip(|v| side * v.z);
        for v in &mut out.vertices[..out.len] {
            if side * v.z <= 0.0 {
                v.z = 0.0;
            }
        }
        out
    }

    /// Keeps the part where `signed_distance(v) >= 0`; `signed_distance` must be affine.
    #[inline]
    pub fn clip(&self, signed_distance: impl Fn(DVec3) -> f64) -> Self {
        let mut out = Self::default();
        let n = self.len;
        if n == 0 {
            return out;
        }
        let mut all_inside = true;
        let mut distances = [0.0; SMALL_POLYGON_MAX];
        for (d, v) in distances.iter_mut().zip(self.vertices()) {
            *d = signed_distance(*v);
            all_inside &= *d >= 0.0;
        }
        if all_inside {
            return *self;
        }
        for i in 0..n {
            let j = (i + 1) % n;
            let (a, b) = (self.vertices[i], self.vertices[j]);
            let (da, db) = (distances[i], distances[j]);
            if da >= 0.0 {
                out.push(a);
            }
            if (da >= 0.0) != (db >= 0.0) {
                // Intersection a + t (b - a) with t = da / (da - db), written so that it is
                // symmetric in (a, b) and never divides by zero (da and db have opposite signs).
                let t = da / (da - db);
                out.push(a + (b - a) * t);
            }
        }
        if out.len < 3 {
            out.len = 0;
        }
        out
    }

    /// Newell's normal (unnormalized, length = 2 × area for a planar polygon).
    pub fn newell(&self) -> DVec3 {
        newell(self.vertices())
    }
}

/// Newell's method: for a planar polygon the result is the normal scaled by twice the area, and it
/// is robust to collinear vertices (Newell 1972; pbrt-v4 uses the same for polygon normals).
pub fn newell(vertices: &[DVec3]) -> DVec3 {
    let n = vertices.len();
    let mut sum = DVec3::ZERO;
    if n < 3 {
        return sum;
    }
    let origin = vertices[0];
    for i in 1..n - 1 {
        sum += (vertices[i] - origin).cross(vertices[i + 1] - origin);
    }
    sum
}

/// Whether `p` (a point of its plane) lies inside the convex polygon `outline`, counter-clockwise
/// seen from its unit `normal`, or at most `tolerance` outside any of its edges.
pub fn inside_convex(outline: &[DVec3], normal: DVec3, p: DVec3, tolerance: f64) -> bool {
    (0..outline.len()).all(|k| {
        let (a, b) = (outline[k], outline[(k + 1) % outline.len()]);
        let edge = b - a;
        // The signed distance of p from the edge's line, inward positive, times its length.
        edge.cross(p - a).dot(normal) >= -tolerance * edge.length()
    })
}

/// Area-weighted centroid of a planar polygon, by its fan of triangles.
pub fn centroid(vertices: &[DVec3]) -> DVec3 {
    let origin = vertices[0];
    let mut weighted = DVec3::ZERO;
    let mut total = 0.0;
    for i in 1..vertices.len().saturating_sub(1) {
        let (b, c) = (vertices[i], vertices[i + 1]);
        let area = (b - origin).cross(c - origin).length();
        weighted += (origin + b + c) * (area / 3.0);
        total += area;
    }
    if total > 0.0 {
        weighted / total
    } else {
        vertices.iter().copied().sum::<DVec3>() / vertices.len() as f64
    }
}

/// Projected solid angle ∫ cosθ dω of a polygon seen from the origin, measured against the unit
/// axis `axis`, for the part of the polygon with `axis · v >= 0` (the caller clips).
///
/// Lambert's formula (Lambert 1760; Baum, Rushmeier & Winget 1989, eq. 3):
///   ∫ cosθ dω = ½ |Σ_k γ_k (axis · (v_k × v_{k+1}) / |v_k × v_{k+1}|)|,
/// with γ_k the angle between v_k and v_{k+1}. The point form factor is this over π. Each edge's
/// great-circle arc contributes exactly, so the result is exact for any polygon, not only small
/// ones; that is why it also gives the exact delta form factor of a dome cell or hemicube pixel.
pub fn projected_solid_angle(vertices: &[DVec3], axis: DVec3) -> f64 {
    let n = vertices.len();
    if n < 3 {
        return 0.0;
    }
    let mut sum = 0.0;
    for i in 0..n {
        let a = vertices[i];
        let b = vertices[(i + 1) % n];
        let cross = a.cross(b);
        let cross_len = cross.length();
        if cross_len <= 0.0 {
            continue;
        }
        // γ = atan2(|a × b|, a · b) keeps full precision for tiny and near-π angles.
        let gamma = cross_len.atan2(a.dot(b));
        sum += gamma * axis.dot(cross) / cross_len;
    }
    0.5 * sum.abs()
}

/// Solid angle of a triangle seen from the origin (Van Oosterom & Strackee 1983):
///   tan(Ω/2) = a·(b×c) / (|a||b||c| + (a·b)|c| + (a·c)|b| + (b·c)|a|).
pub fn triangle_solid_angle(a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let (la, lb, lc) = (a.length(), b.length(), c.length());
    let numerator = a.dot(b.cross(c));
    let denominator = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
    (2.0 * numerator.atan2(denominator)).abs()
}

/// Solid angle of a convex polygon seen from the origin, by its fan of triangles.
pub fn polygon_solid_angle(vertices: &[DVec3]) -> f64 {
    (1..vertices.len().saturating_sub(1))
        .map(|i| triangle_solid_angle(vertices[0], vertices[i], vertices[i + 1]))
        .sum()
}

/// Point form factor from a differential area at `point` with unit normal `normal` to a planar
/// convex polygon, unoccluded, one-sided: zero unless the polygon's front (counter-clockwise side)
/// faces the point. The polygon is clipped to the point's upper half-space first, so a polygon
/// straddling the horizon counts only the part above it.
pub fn point_to_polygon_form_factor(point: DVec3, normal: DVec3, vertices: &[DVec3]) -> f64 {
    let polygon_normal = newell(vertices);
    if polygon_normal.dot(point - vertices[0]) <= 0.0 {
        return 0.0;
    }
    if vertices.len() <= 4 {
        // The near-field correction's hot path: no allocation.
        let mut relative = [DVec3::ZERO; 4];
        for (r, v) in relative.iter_mut().zip(vertices) {
            *r = *v - point;
        }
        let above =
            SmallPolygon::from_slice(&relative[..vertices.len()]).clip_through_origin(normal);
        return projected_solid_angle(above.vertices(), normal) / PI;
    }
    // Any vertex count, so clip into a Vec (this is the reference, not a hot loop).
    let n = vertices.len();
    let mut above = Vec::with_capacity(n + 1);
    for i in 0..n {
        let (a, b) = (vertices[i] - point, vertices[(i + 1) % n] - point);
        let (da, db) = (normal.dot(a), normal.dot(b));
        if da >= 0.0 {
            above.push(a);
        }
        if (da >= 0.0) != (db >= 0.0) {
            above.push(a + (b - a) * (da / (da - db)));
        }
    }
    projected_solid_angle(&above, normal) / PI
}

/// A weighted point on a polygon; the weights of one polygon's points sum to one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WeightedPoint {
    pub position: DVec3,
    pub weight: f64,
}

/// Where a stratified point sits inside its stratum.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Placement {
    /// At the stratum's centroid: the midpoint rule, error O(h²) for smooth integrands, no noise,
    /// but the same bias every time it is used.
    Centroid,
    /// Uniformly at random in the stratum (seeded): unbiased, so errors average out over repeated
    /// use (a patch shoots many times during a solve) instead of adding up.
    Jittered(u64),
}

/// About `count` stratified points over a convex polygon, on equal-area strata.
///
/// A parallelogram is split into a grid of near-square strata; any other polygon into its fan of
/// triangles, each split into m² congruent sub-triangles with m chosen from its share of the area.
/// The weights are the strata's area fractions and sum to one. `count` = 1 with
/// [`Placement::Centroid`] gives the polygon's centroid.
pub fn stratified_points(
    vertices: &[DVec3],
    count: usize,
    placement: Placement,
) -> Vec<WeightedPoint> {
    use rand::{Rng, SeedableRng};
    let count = count.max(1);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(match placement {
        Placement::Jittered(seed) => seed,
        Placement::Centroid => 0,
    });
    let jitter = matches!(placement, Placement::Jittered(_));
    let offset = |rng: &mut rand_pcg::Pcg64| -> (f64, f64) {
        if jitter {
            (rng.random(), rng.random())
        } else {
            (0.5, 0.5)
        }
    };
    if count == 1 && !jitter {
        return vec![WeightedPoint {
            position: centroid(vertices),
            weight: 1.0,
        }];
    }
    if let Some([a, b, _c, d]) = parallelogram(vertices) {
        // ku × kv ≈ count strata as square as the sides allow (ku / kv ≈ |u| / |v|): a long
        // patch cut k × k would have strata as elongated as itself, and the midpoint rule's
        // error grows with the longer side of a stratum.
        let (u, v) = (b - a, d - a);
        let aspect = u.length() / v.length();
        let ku = ((count as f64 * aspect).sqrt().round() as usize).clamp(1, count);
        let kv = (count as f64 / ku as f64).round().max(1.0) as usize;
        let weight = 1.0 / (ku * kv) as f64;
        let mut points = Vec::with_capacity(ku * kv);
        for j in 0..kv {
            for i in 0..ku {
                let (r1, r2) = offset(&mut rng);
                let s = (i as f64 + r1) / ku as f64;
                let t = (j as f64 + r2) / kv as f64;
                points.push(WeightedPoint {
                    position: a + u * s + v * t,
                    weight,
                });
            }
        }
        return points;
    }
    let total_area = newell(vertices).length();
    let mut points = Vec::new();
    // A point in the unit triangle (0,0), (1,0), (0,1): the centroid, or uniform by folding the
    // unit square along its diagonal.
    let in_triangle = |rng: &mut rand_pcg::Pcg64| -> (f64, f64) {
        if !jitter {
            return (1.0 / 3.0, 1.0 / 3.0);
        }
        let (r1, r2): (f64, f64) = (rng.random(), rng.random());
        if r1 + r2 > 1.0 {
            (1.0 - r1, 1.0 - r2)
        } else {
            (r1, r2)
        }
    };
    for i in 1..vertices.len() - 1 {
        let (a, b, c) = (vertices[0], vertices[i], vertices[i + 1]);
        let area = (b - a).cross(c - a).length();
        let share = area / total_area;
        let m = ((count as f64 * share).sqrt().round() as usize).max(1);
        let weight = share / (m * m) as f64;
        let (u, v) = ((b - a) / m as f64, (c - a) / m as f64);
        for row in 0..m {
            for col in 0..m - row {
                let base = a + u * col as f64 + v * row as f64;
                // Upward sub-triangle (base, base+u, base+v).
                let (s, t) = in_triangle(&mut rng);
                points.push(WeightedPoint {
                    position: base + u * s + v * t,
                    weight,
                });
                if col + row + 1 < m {
                    // Downward sub-triangle (base+u+v, base+v, base+u): the upward one reflected.
                    let (s, t) = in_triangle(&mut rng);
                    points.push(WeightedPoint {
                        position: base + u + v - u * s - v * t,
                        weight,
                    });
                }
            }
        }
    }
    points
}

/// The four vertices if they form a parallelogram (a + c = b + d within rounding).
fn parallelogram(vertices: &[DVec3]) -> Option<[DVec3; 4]> {
    let [a, b, c, d] = <[DVec3; 4]>::try_from(vertices).ok()?;
    let scale = (b - a).length().max((d - a).length());
    let tolerance = 1e-9 * scale.max(f64::MIN_POSITIVE);
    (((a + c) - (b + d)).length() <= tolerance).then_some([a, b, c, d])
}

/// `rings` × `sectors` directions over the hemisphere of `frame`'s normal, one per
/// cosine-weighted stratum: sin²θ uniform in [0, 1) (Malley's method), rings staggered by half
/// a sector.
pub(crate) fn hemisphere_strata(
    frame: &Frame,
    rings: usize,
    sectors: usize,
) -> impl Iterator<Item = DVec3> + '_ {
    (0..rings).flat_map(move |ring| {
        let sin = ((ring as f64 + 0.5) / rings as f64).sqrt();
        let cos = (1.0 - sin * sin).sqrt();
        (0..sectors).map(move |sector| {
            let phi =
                std::f64::consts::TAU * (sector as f64 + 0.5 * (ring % 2) as f64) / sectors as f64;
            frame.to_world(DVec3::new(sin * phi.cos(), sin * phi.sin(), cos))
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_square_at(z: f64) -> Vec<DVec3> {
        vec![
            DVec3::new(0.0, 0.0, z),
            DVec3::new(1.0, 0.0, z),
            DVec3::new(1.0, 1.0, z),
            DVec3::new(0.0, 1.0, z),
        ]
    }

    #[test]
    fn frame_is_orthonormal_and_right_handed_for_every_octant() {
        for &n in &[
            DVec3::Z,
            -DVec3::Z,
            DVec3::X,
            -DVec3::Y,
            DVec3::new(1.0, -2.0, 3.0).normalize(),
            DVec3::new(-1.0, -1.0, -1e-12).normalize(),
        ] {
            let f = Frame::from_normal(n).rotated(0.7);
            assert!((f.tangent.length() - 1.0).abs() < 1e-12);
            assert!((f.bitangent.length() - 1.0).abs() < 1e-12);
            assert!(f.tangent.dot(f.bitangent).abs() < 1e-12);
            assert!((f.tangent.cross(f.bitangent) - n).length() < 1e-12);
            let v = DVec3::new(0.3, -0.2, 0.9);
            assert!((f.to_world(f.to_local(v)) - v).length() < 1e-12);
        }
    }

    #[test]
    fn clipping_keeps_the_upper_part_exactly() {
        let square = SmallPolygon::from_slice(&[
            DVec3::new(0.0, -1.0, -1.0),
            DVec3::new(0.0, 1.0, -1.0),
            DVec3::new(0.0, 1.0, 1.0),
            DVec3::new(0.0, -1.0, 1.0),
        ]);
        let upper = square.clip_through_origin(DVec3::Z);
        assert_eq!(upper.len(), 4);
        assert!((upper.newell().length() / 2.0 - 2.0).abs() < 1e-12);
        assert!(
            square
                .clip_through_origin(DVec3::new(0.0, 0.0, 1.0))
                .vertices()
                .iter()
                .all(|v| v.z >= 0.0)
        );
        let none = square.clip(|v| v.x - 1.0);
        assert!(none.is_empty());
    }

    #[test]
    fn solid_angle_of_an_octant_is_pi_over_two() {
        let omega = triangle_solid_angle(DVec3::X, DVec3::Y, DVec3::Z);
        assert!((omega - PI / 2.0).abs() < 1e-12);
        // Projected solid angle of the octant on z: ∫ cosθ dω over a quarter hemisphere = π/4.
        let psa = projected_solid_angle(&[DVec3::X, DVec3::Y, DVec3::Z], DVec3::Z);
        assert!((psa - PI / 4.0).abs() < 1e-12);
    }

    #[test]
    fn lambert_formula_matches_a_disk_like_polygon() {
        // Regular 12-gon inscribed in a disk of radius R at height h: its point form factor lies
        // below the disk's R²/(R²+h²) and above that of the inscribed circle of radius R cos(π/12).
        let (r, h) = (1.0, 1.0);
        let ring: Vec<DVec3> = (0..12)
            .map(|k| {
                DVec3::new(
                    r * (k as f64 * PI / 6.0).cos(),
                    r * (k as f64 * PI / 6.0).sin(),
                    h,
                )
            })
            .collect();
        // The 12-gon is counter-clockwise seen from +z; the point below must see its front, so reverse.
        let facing_down: Vec<DVec3> = ring.iter().rev().copied().collect();
        let f = point_to_polygon_form_factor(DVec3::ZERO, DVec3::Z, &facing_down);
        let outer = r * r / (r * r + h * h);
        let ri = r * (PI / 12.0).cos();
        let inner = ri * ri / (ri * ri + h * h);
        assert!(f < outer && f > inner, "{inner} < {f} < {outer}");
        // One-sided: from above, the same polygon faces away.
        assert_eq!(
            point_to_polygon_form_factor(DVec3::new(0.0, 0.0, 2.0), -DVec3::Z, &facing_down),
            0.0
        );
    }

    #[test]
    fn stratified_points_have_unit_weight_and_lie_inside() {
        let square = unit_square_at(0.0);
        let points = stratified_points(&square, 16, Placement::Centroid);
        assert_eq!(points.len(), 16);
        assert!((points.iter().map(|p| p.weight).sum::<f64>() - 1.0).abs() < 1e-12);
        let mean: DVec3 = points.iter().map(|p| p.position * p.weight).sum();
        assert!((mean - DVec3::new(0.5, 0.5, 0.0)).length() < 1e-12);
        let triangle = [DVec3::ZERO, DVec3::X * 2.0, DVec3::Y];
        let points = stratified_points(&triangle, 25, Placement::Centroid);
        assert_eq!(points.len(), 25);
        let mean: DVec3 = points.iter().map(|p| p.position * p.weight).sum();
        assert!((mean - centroid(&triangle)).length() < 1e-12);
        for p in &points {
            assert!(
                p.position.x >= 0.0
                    && p.position.y >= 0.0
                    && p.position.x / 2.0 + p.position.y <= 1.0
            );
        }
        // Jittered points stay in their strata and average to the centroid over many seeds.
        let mut mean = DVec3::ZERO;
        for seed in 0..2000 {
            let points = stratified_points(&triangle, 9, Placement::Jittered(seed));
            assert_eq!(points.len(), 9);
            for p in &points {
                assert!(
                    p.position.x >= 0.0
                        && p.position.y >= 0.0
                        && p.position.x / 2.0 + p.position.y <= 1.0 + 1e-12
                );
            }
            mean += points.iter().map(|p| p.position * p.weight).sum::<DVec3>() / 2000.0;
        }
        assert!((mean - centroid(&triangle)).length() < 5e-3);
    }
}
