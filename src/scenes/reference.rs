//! A Monte Carlo reference for irradiance at points of a [`Scene`], sharing nothing with the
//! radiosity solver but the scene's polygons and the ray-casting BVH: path tracing with
//! next-event estimation of the scene's one light (a parallelogram), cosine-sampled bounces and
//! Russian roulette, each point's paths seeded by the caller.
//!
//! Data flow: a scene → [`PathTracer::new`] → per point, [`PathTracer::irradiance`]: the mean of
//! its paths and their standard error. The held-out study (`studies/held_out.rs`) and the hard
//! cases' tests judge bakes against it.
//!
//! Limits: one emitting surface, a parallelogram; punctual lights are not traced; the error
//! falls as 1/√paths.

use glam::DVec3;
use rand::{Rng, SeedableRng};
use std::f64::consts::PI;

use crate::core::formfactor::{Receiver, ReceiverSet};
use crate::core::geometry::Frame;
use crate::core::scene::Scene;

/// Bounces before Russian roulette starts.
const SURE_BOUNCES: usize = 3;

/// The reference: path-traced irradiance over the scene's polygons.
pub struct PathTracer<'a> {
    scene: &'a Scene,
    geometry: ReceiverSet,
    /// The emitting surface: index, corner, edges (a parallelogram), normal, area, radiance.
    light: (u32, DVec3, DVec3, DVec3, DVec3, f64, DVec3),
}

impl<'a> PathTracer<'a> {
    /// The tracer of `scene`, whose one emitting surface must be a parallelogram.
    pub fn new(scene: &'a Scene) -> Self {
        let receivers = scene
            .surfaces
            .iter()
            .enumerate()
            .map(|(i, s)| Receiver::new(&s.vertices, i as u32, i as u32))
            .collect();
        let (index, light) = scene
            .surfaces
            .iter()
            .enumerate()
            .find(|(_, s)| s.emission != DVec3::ZERO)
            .expect("one light");
        let v = &light.vertices;
        let light = (
            index as u32,
            v[0],
            v[1] - v[0],
            v[3] - v[0],
            light.normal(),
            light.area(),
            light.emission,
        );
        Self {
            scene,
            geometry: ReceiverSet::new(receivers),
            light,
        }
    }

    /// One sample of the light's direct irradiance at `p` on `surface` facing `n`.
    fn direct(&self, p: DVec3, n: DVec3, surface: u32, rng: &mut impl Rng) -> DVec3 {
        let (light, corner, u, v, normal, area, radiance) = self.light;
        if surface == light {
            return DVec3::ZERO;
        }
        let q = corner + u * rng.random::<f64>() + v * rng.random::<f64>();
        let to = q - p;
        let r2 = to.length_squared();
        let (cos_p, cos_q) = (n.dot(to), normal.dot(-to));
        if cos_p <= 0.0 || cos_q <= 0.0 {
            return DVec3::ZERO;
        }
        if self
            .geometry
            .occluded(p, to, 1.0, [Some(surface), Some(light)])
        {
            return DVec3::ZERO;
        }
        radiance * (cos_p * cos_q / (r2 * r2) * area)
    }

    /// One path's estimate of the irradiance at `p` on `surface` facing `n`.
    fn path(&self, p: DVec3, n: DVec3, surface: u32, rng: &mut impl Rng) -> DVec3 {
        let mut total = DVec3::ZERO;
        let mut throughput = DVec3::ONE;
        let (mut p, mut n, mut surface) = (p, n, surface);
        for bounce in 0.. {
            total += throughput * self.direct(p, n, surface, rng);
            // Cosine-weighted direction: the irradiance estimate is π × the radiance seen.
            let (r, phi) = (rng.random::<f64>().sqrt(), 2.0 * PI * rng.random::<f64>());
            let local = DVec3::new(r * phi.cos(), r * phi.sin(), (1.0 - r * r).max(0.0).sqrt());
            let direction = Frame::from_normal(n).to_world(local);
            let Some((index, t)) = self.geometry.nearest_hit(p, direction, Some(surface)) else {
                break;
            };
            let receiver = &self.geometry.receivers()[index];
            if receiver.normal.dot(direction) >= 0.0 {
                break;
            }
            let hit = receiver.surface;
            // The reflected radiance ρ/π × E there, so π × it is ρ × E(hit).
            throughput *= self.scene.surfaces[hit as usize].albedo;
            if bounce >= SURE_BOUNCES {
                let survive = throughput.max_element().min(0.95);
                if rng.random::<f64>() >= survive {
                    break;
                }
                throughput /= survive;
            }
            (p, n, surface) = (p + direction * t, receiver.normal, hit);
        }
        total
    }

    /// The irradiance at `p` on `surface` facing `n`: the mean of `paths` paths seeded by
    /// `seed`, and its standard error (channels summed).
    pub fn irradiance(
        &self,
        p: DVec3,
        n: DVec3,
        surface: u32,
        paths: usize,
        seed: u64,
    ) -> (DVec3, f64) {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let (mut sum, mut square) = (DVec3::ZERO, 0.0);
        for _ in 0..paths {
            let e = self.path(p, n, surface, &mut rng);
            sum += e;
            square += e.element_sum().powi(2);
        }
        let paths = paths.max(1) as f64;
        let mean = sum / paths;
        let variance = (square / paths - mean.element_sum().powi(2)).max(0.0);
        (mean, (variance / paths).sqrt())
    }
}

/// The surface a probe lies on (as the bake finds it): facing its way within a millimetre of
/// its plane, holding the point.
pub fn surface_of(scene: &Scene, p: DVec3, n: DVec3) -> Option<u32> {
    scene
        .surfaces
        .iter()
        .enumerate()
        .filter(|(_, s)| s.normal().dot(n) > 0.99 && s.normal().dot(p - s.vertices[0]).abs() < 1e-3)
        .find(|(_, s)| {
            let v = &s.vertices;
            (0..v.len()).all(|k| {
                let (a, b) = (v[k], v[(k + 1) % v.len()]);
                (b - a).cross(p - a).dot(s.normal()) >= -1e-9
            })
        })
        .map(|(i, _)| i as u32)
}
