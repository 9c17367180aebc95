//! Visibility: the scene's surfaces (or elements) as receiving and occluding convex polygons,
//! with one BVH over them for every ray the bake casts — shadow rays, nearest hits, near-field
//! queries — and for the ray-casting and small-receiver form factors.
//!
//! Data flow: elements → [`Receiver`]s (exact f64 planes) → [`ReceiverSet`] (an obvhs BVH over
//! f32 boxes) → hits, shadow tests and overlap queries.
//!
//! Limits: the BVH's boxes are f32, padded so that rounding never culls a true hit; the exact
//! test is always the f64 plane. Every receiver occludes, whichever side faces the ray.

use glam::DVec3;
use obvhs::aabb::Aabb;
use obvhs::bvh2::Bvh2;
use obvhs::ray::{Ray, RayHit};
use obvhs::{Boundable, BvhBuildParams};
use obvhs_glam::Vec3A;

/// A receiving (and occluding) convex polygon of at most four vertices.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Receiver {
    vertices: [DVec3; 4],
    vertex_count: u8,
    /// Unit normal of the front side.
    pub normal: DVec3,
    /// Form factors to this receiver accumulate into slot `id`.
    pub id: u32,
    /// Receivers on the shooter's own surface are skipped (see [`Shooter::surface`]).
    pub surface: u32,
}

impl Receiver {
    /// `vertices` must be planar, convex and counter-clockwise seen from the front; 3 or 4 of them.
    pub fn new(vertices: &[DVec3], id: u32, surface: u32) -> Self {
        assert!(
            (3..=4).contains(&vertices.len()),
            "a receiver has 3 or 4 vertices"
        );
        let mut stored = [DVec3::ZERO; 4];
        stored[..vertices.len()].copy_from_slice(vertices);
        Self {
            vertices: stored,
            vertex_count: vertices.len() as u8,
            normal: crate::core::geometry::newell(vertices).normalize_or_zero(),
            id,
            surface,
        }
    }

    #[inline]
    pub fn vertices(&self) -> &[DVec3] {
        &self.vertices[..self.vertex_count as usize]
    }

    /// Signed distance of `point` from the receiver's plane (positive in front).
    #[inline]
    pub fn height_of(&self, point: DVec3) -> f64 {
        self.normal.dot(point - self.vertices[0])
    }

    /// Ray parameter of the hit with `origin + t·direction`, if inside (borders included).
    pub fn intersect(&self, origin: DVec3, direction: DVec3) -> Option<f64> {
        let denominator = self.normal.dot(direction);
        if denominator == 0.0 {
            return None;
        }
        let t = self.normal.dot(self.vertices[0] - origin) / denominator;
        if t.is_nan() || t <= 0.0 {
            return None;
        }
        let p = origin + direction * t;
        let v = self.vertices();
        let n = v.len();
        for k in 0..n {
            let (a, b) = (v[k], v[(k + 1) % n]);
            if (b - a).cross(p - a).dot(self.normal) < 0.0 {
                return None;
            }
        }
        Some(t)
    }
}

/// The receivers of one scene, with the BVH the ray-casting projector needs.
pub struct ReceiverSet {
    receivers: Vec<Receiver>,
    id_count: usize,
    bvh: ReceiverBvh,
}

impl ReceiverSet {
    /// `id_count` is one more than the largest id (ids may repeat: a polygon split in pieces).
    pub fn new(receivers: Vec<Receiver>) -> Self {
        let id_count = receivers
            .iter()
            .map(|r| r.id as usize + 1)
            .max()
            .unwrap_or(0);
        let bvh = ReceiverBvh::build(&receivers);
        Self {
            receivers,
            id_count,
            bvh,
        }
    }

    /// One receiver per element, id = element index.
    pub fn from_elements(elements: &[crate::core::patches::Element]) -> Self {
        Self::new(
            elements
                .iter()
                .enumerate()
                .map(|(i, e)| Receiver::new(e.vertices(), i as u32, e.surface))
                .collect(),
        )
    }

    pub fn receivers(&self) -> &[Receiver] {
        &self.receivers
    }

    /// The index of the nearest receiver the ray `origin + t·direction`, t > 0, hits (not on
    /// `skip_surface`).
    pub fn nearest(
        &self,
        origin: DVec3,
        direction: DVec3,
        skip_surface: Option<u32>,
    ) -> Option<usize> {
        self.bvh
            .nearest(&self.receivers, origin, direction, skip_surface)
    }

    /// The nearest receiver the ray `origin + t·direction`, t > 0, hits (not on `skip_surface`),
    /// and its ray parameter.
    pub fn nearest_hit(
        &self,
        origin: DVec3,
        direction: DVec3,
        skip_surface: Option<u32>,
    ) -> Option<(usize, f64)> {
        let index = self
            .bvh
            .nearest(&self.receivers, origin, direction, skip_surface)?;
        let t = self.receivers[index].intersect(origin, direction)?;
        Some((index, t))
    }

    /// Whether the segment `origin + t·direction`, 0 < t < `t_max` (∞ for a ray), crosses a
    /// receiver that is not on one of the `skip` surfaces: a shadow ray. Skipping the surfaces at
    /// both ends is exact, not a bias: a planar convex surface cannot shadow its own points.
    pub fn occluded(
        &self,
        origin: DVec3,
        direction: DVec3,
        t_max: f64,
        skip: [Option<u32>; 2],
    ) -> bool {
        self.bvh
            .any_hit(&self.receivers, origin, direction, t_max, skip)
    }

    pub fn id_count(&self) -> usize {
        self.id_count
    }

    /// Indices (ascending) of the receivers that may lie within `radius` of `centre`: those whose
    /// bounding box meets the cube around the ball, found through the BVH, so a near-field query
    /// costs O(log n + found) instead of a pass over every receiver.
    pub fn near(&self, centre: DVec3, radius: f64) -> Vec<usize> {
        self.bvh
            .overlapping(centre - DVec3::splat(radius), centre + DVec3::splat(radius))
    }
}

struct Bounds(Aabb);

impl Boundable for Bounds {
    fn aabb(&self) -> Aabb {
        self.0
    }
}

/// A BVH over receivers, f32 boxes padded so that rounding never culls a true hit.
pub(crate) struct ReceiverBvh {
    bvh: Option<Bvh2>,
}

impl ReceiverBvh {
    pub(crate) fn build(receivers: &[Receiver]) -> Self {
        if receivers.is_empty() {
            return Self { bvh: None };
        }
        let bounds: Vec<Bounds> = receivers
            .iter()
            .map(|r| {
                let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
                for v in r.vertices() {
                    lo = lo.min(*v);
                    hi = hi.max(*v);
                }
                let pad = (hi - lo)
                    .max_element()
                    .max(lo.abs().max(hi.abs()).max_element())
                    * 1e-6;
                let to32 = |v: DVec3| Vec3A::new(v.x as f32, v.y as f32, v.z as f32);
                Bounds(Aabb {
                    min: to32(lo - DVec3::splat(pad)),
                    max: to32(hi + DVec3::splat(pad)),
                })
            })
            .collect();
        let bvh = obvhs::bvh2::builder::build_bvh2(
            &bounds,
            BvhBuildParams::medium_build(),
            &mut Default::default(),
        );
        Self { bvh: Some(bvh) }
    }

    /// Whether any receiver not on a `skip` surface crosses the ray strictly before `t_max`
    /// (a shadow ray; `direction` need not be unit, `t_max` is in its units).
    pub(crate) fn any_hit(
        &self,
        receivers: &[Receiver],
        origin: DVec3,
        direction: DVec3,
        t_max: f64,
        skip: [Option<u32>; 2],
    ) -> bool {
        let Some(bvh) = self.bvh.as_ref() else {
            return false;
        };
        let limit = if t_max.is_finite() {
            (t_max * (1.0 + 1e-5)) as f32
        } else {
            f32::INFINITY
        };
        let ray = Ray::new(
            Vec3A::new(origin.x as f32, origin.y as f32, origin.z as f32),
            Vec3A::new(direction.x as f32, direction.y as f32, direction.z as f32),
            0.0,
            limit,
        );
        let missed = bvh.ray_traverse_miss(ray, |_, slot| {
            let receiver = &receivers[bvh.primitive_indices[slot] as usize];
            if skip.contains(&Some(receiver.surface)) {
                return f32::INFINITY;
            }
            match receiver.intersect(origin, direction) {
                Some(t) if t < t_max * (1.0 - 1e-9) => 0.0,
                _ => f32::INFINITY,
            }
        });
        !missed
    }

    /// Indices of the receivers whose (padded) bounding box overlaps the axis-aligned box
    /// [`lo`, `hi`], in ascending order.
    pub(crate) fn overlapping(&self, lo: DVec3, hi: DVec3) -> Vec<usize> {
        let Some(bvh) = self.bvh.as_ref() else {
            return Vec::new();
        };
        let to32 = |v: DVec3| Vec3A::new(v.x as f32, v.y as f32, v.z as f32);
        let query = Aabb {
            min: to32(lo) - Vec3A::splat(lo.abs().max_element() as f32 * 1e-6),
            max: to32(hi) + Vec3A::splat(hi.abs().max_element() as f32 * 1e-6),
        };
        let mut found = Vec::new();
        bvh.aabb_traverse(query, |bvh, node_index| {
            let node = &bvh.nodes[node_index as usize];
            for slot in node.first_index..node.first_index + node.prim_count {
                let index = bvh.primitive_indices[slot as usize] as usize;
                found.push(index);
            }
            true
        });
        found.sort_unstable();
        found
    }

    /// Index of the nearest receiver hit by the ray (skipping `skip_surface`), ties to the lower index.
    pub(crate) fn nearest(
        &self,
        receivers: &[Receiver],
        origin: DVec3,
        direction: DVec3,
        skip_surface: Option<u32>,
    ) -> Option<usize> {
        let bvh = self.bvh.as_ref()?;
        let ray = Ray::new_inf(
            Vec3A::new(origin.x as f32, origin.y as f32, origin.z as f32),
            Vec3A::new(direction.x as f32, direction.y as f32, direction.z as f32),
        );
        let mut best: Option<(f64, usize)> = None;
        let mut hit = RayHit::none();
        bvh.ray_traverse(ray, &mut hit, |_, slot| {
            let index = bvh.primitive_indices[slot] as usize;
            let receiver = &receivers[index];
            if Some(receiver.surface) == skip_surface {
                return f32::INFINITY;
            }
            if let Some(t) = receiver.intersect(origin, direction) {
                let better = match best {
                    None => true,
                    Some((bt, bi)) => t < bt || (t == bt && index < bi),
                };
                if better {
                    best = Some((t, index));
                }
            }
            // The exact f64 comparison above decides; the f32 ray only shrinks to a bound safely
            // beyond the best hit, so rounding never culls a box holding an f64-nearer hit.
            best.map_or(f32::INFINITY, |(t, _)| {
                (t * (1.0 + 1e-5)) as f32 * (1.0 + 1e-6)
            })
        });
        best.map(|(_, index)| index)
    }
}
