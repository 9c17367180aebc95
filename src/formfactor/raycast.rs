//! Monte Carlo form factors by ray casting: Malley's method.
//!
//! A ray leaving dA_i in a cosine-distributed direction lands on A_j first with probability exactly
//! F(dA_i → A_j), occlusion included, so the fraction of R such rays hitting j is an unbiased
//! estimate with variance F(1 − F)/R — bounded, unlike point-pair shadow-ray estimators whose
//! 1/r² weight blows up where surfaces touch. Directions are stratified: a √R × √R jittered grid
//! on the unit square, mapped to the disk by Shirley & Chiu's concentric map and lifted to the
//! hemisphere (Malley: z = √(1 − x² − y²)).
//!
//! Rays are traced through a BVH over the receivers (obvhs, f32 bounds) and intersected with the
//! receivers' exact f64 planes, so the only f32 step is culling boxes, padded by one ulp-ish margin.

use glam::DVec3;
use obvhs::aabb::Aabb;
use obvhs::bvh2::Bvh2;
use obvhs::ray::{Ray, RayHit};
use obvhs::{Boundable, BvhBuildParams};
use obvhs_glam::Vec3A;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use super::{Projector, Receiver, ReceiverSet, Shooter, ShotLoss};

/// Ray-casting parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RayCastSettings {
    /// Rays per shooting point.
    pub rays: u32,
}

impl Default for RayCastSettings {
    fn default() -> Self {
        Self { rays: 4096 }
    }
}

pub struct RayCastProjector {
    settings: RayCastSettings,
}

impl RayCastProjector {
    pub fn new(settings: RayCastSettings) -> Self {
        Self { settings }
    }
}

impl Projector for RayCastProjector {
    fn shoot(
        &self,
        shooter: &Shooter,
        receivers: &ReceiverSet,
        form_factors: &mut [f64],
    ) -> ShotLoss {
        let frame = shooter.frame(false);
        let side = (self.settings.rays.max(1) as f64).sqrt().ceil() as usize;
        let weight = 1.0 / (side * side) as f64;
        let mut rng = rand_pcg::Pcg64::seed_from_u64(shooter.seed);
        let mut loss = ShotLoss::default();
        for j in 0..side {
            for i in 0..side {
                let u = (i as f64 + rng.random::<f64>()) / side as f64;
                let v = (j as f64 + rng.random::<f64>()) / side as f64;
                let (x, y) = concentric_disk(u, v);
                let z = (1.0 - x * x - y * y).max(0.0).sqrt();
                let direction = frame.to_world(DVec3::new(x, y, z));
                match receivers.bvh.nearest(
                    receivers.receivers(),
                    shooter.origin,
                    direction,
                    shooter.surface,
                ) {
                    None => loss.escaped += weight,
                    Some(index) => {
                        let receiver = &receivers.receivers()[index];
                        if receiver.height_of(shooter.origin) > 0.0 {
                            form_factors[receiver.id as usize] += weight;
                        } else {
                            loss.back_face += weight;
                        }
                    }
                }
            }
        }
        loss
    }

    fn name(&self) -> &'static str {
        "raycast"
    }
}

/// Shirley & Chiu 1997: the unit square to the unit disk, area-preserving and low-distortion.
pub fn concentric_disk(u: f64, v: f64) -> (f64, f64) {
    let (a, b) = (2.0 * u - 1.0, 2.0 * v - 1.0);
    if a == 0.0 && b == 0.0 {
        return (0.0, 0.0);
    }
    let quarter = std::f64::consts::FRAC_PI_4;
    let (r, theta) = if a.abs() > b.abs() {
        (a, quarter * (b / a))
    } else {
        (b, 2.0 * quarter - quarter * (a / b))
    };
    (r * theta.cos(), r * theta.sin())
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
