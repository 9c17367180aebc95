//! Lightmap texels: which texels a mesh's unwrapped triangles cover, where on the surface each
//! one samples, and the dilation that fills the padding around charts.
//!
//! Data flow: atlas triangles (UV in texel units, from [`crate::bake::xatlas`] or the mesh's own
//! TEXCOORD_1) → [`cover`] → one [`TexelSample`] per covered texel (its triangle and the
//! barycentric coordinates of the point it stands for) → the baker evaluates irradiance there
//! ([`crate::core::field`]) → [`dilate`] → [`Lightmap`].
//!
//! Coverage is conservative: a texel is covered when its square footprint touches a triangle
//! (separating-axis test), not only when its centre lies inside, so no texel a bilinear fetch can
//! read inside a chart is left empty. A texel whose centre is outside every triangle it touches
//! samples the nearest point of the nearest one. Dilation then copies chart borders outwards
//! into the padding, so bilinear filtering at a chart's edge never blends in an empty texel.
//!
//! Values are what Bevy's `Lightmap` expects: its shader adds `lightmap × diffuse colour ×
//! exposure` to the outgoing radiance, so a texel holds irradiance / π (the radiance a white
//! Lambertian surface would reflect), in the scene's emission units.

use crate::core::image::Wrap;
use glam::{DVec2, DVec3};

pub use crate::core::image::bilinear;

/// Where a covered texel samples the surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TexelSample {
    /// Index into the triangle list given to [`cover`].
    pub triangle: u32,
    /// Barycentric coordinates of the sampled point in that triangle.
    pub barycentric: DVec3,
}

/// An RGB float image, row-major, row 0 at UV v = 0 (glTF's and Bevy's top).
#[derive(Clone, Debug, PartialEq)]
pub struct Lightmap {
    pub width: u32,
    pub height: u32,
    pub texels: Vec<DVec3>,
    /// Texels a triangle covers (before dilation).
    pub covered: Vec<bool>,
}

impl Lightmap {
    /// Bilinear lookup at normalized UV, as a GPU sampler with clamp-to-edge reads it.
    pub fn sample(&self, uv: DVec2) -> DVec3 {
        bilinear(
            &self.texels,
            self.width,
            self.height,
            uv,
            [Wrap::ClampToEdge; 2],
        )
    }
}

/// Whether the unit texel square [x, x+1] × [y, y+1] and the triangle overlap (separating axes:
/// the square's two, the triangle's three edge normals; touching counts).
pub fn texel_touches_triangle(x: f64, y: f64, t: &[DVec2; 3]) -> bool {
    let square = [
        DVec2::new(x, y),
        DVec2::new(x + 1.0, y),
        DVec2::new(x + 1.0, y + 1.0),
        DVec2::new(x, y + 1.0),
    ];
    let (lo, hi) = (t[0].min(t[1]).min(t[2]), t[0].max(t[1]).max(t[2]));
    if hi.x < x || lo.x > x + 1.0 || hi.y < y || lo.y > y + 1.0 {
        return false;
    }
    for k in 0..3 {
        let edge = t[(k + 1) % 3] - t[k];
        let axis = DVec2::new(-edge.y, edge.x);
        let project = |p: DVec2| axis.dot(p);
        let tri = [project(t[0]), project(t[1]), project(t[2])];
        let (tlo, thi) = (
            tri.iter().cloned().fold(f64::INFINITY, f64::min),
            tri.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        );
        let sq = square.map(project);
        let (slo, shi) = (
            sq.iter().cloned().fold(f64::INFINITY, f64::min),
            sq.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        );
        if shi < tlo || slo > thi {
            return false;
        }
    }
    true
}

/// `p`'s barycentric coordinates in triangle `t` (the weights of its corners, in order, either
/// winding; all ≥ 0 inside), or `None` for a degenerate triangle.
pub fn barycentric(p: DVec2, t: &[DVec2; 3]) -> Option<DVec3> {
    let (a, b, c) = (t[0], t[1], t[2]);
    let area = (b - a).perp_dot(c - a);
    if area == 0.0 {
        return None;
    }
    // Each corner's weight from the opposite edge.
    let l1 = (c - b).perp_dot(p - b) / area;
    let l2 = (a - c).perp_dot(p - c) / area;
    Some(DVec3::new(l1, l2, 1.0 - l1 - l2))
}

/// The point of triangle `t` nearest to `p`, as barycentric coordinates, and its distance.
pub fn nearest_on_triangle(p: DVec2, t: &[DVec2; 3]) -> (DVec3, f64) {
    let a = t[0];
    // Inside: the point itself.
    if let Some(weights) = barycentric(p, t).filter(|w| w.min_element() >= 0.0) {
        return (weights, 0.0);
    }
    let mut best = (DVec3::new(1.0, 0.0, 0.0), (p - a).length());
    for (i, j) in [(0usize, 1usize), (1, 2), (2, 0)] {
        let (u, v) = (t[i], t[j]);
        let d = v - u;
        let s = if d.length_squared() > 0.0 {
            ((p - u).dot(d) / d.length_squared()).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let q = u + d * s;
        let distance = (p - q).length();
        if distance < best.1 {
            let mut bary = DVec3::ZERO;
            bary[i] = 1.0 - s;
            bary[j] = s;
            best = (bary, distance);
        }
    }
    best
}

/// Every texel the triangles (UV in texel units) touch, with where it samples: the triangle
/// holding its centre (the lowest index on shared edges) or else the nearest one.
pub fn cover(width: u32, height: u32, triangles: &[[DVec2; 3]]) -> Vec<Option<TexelSample>> {
    let (w, h) = (width as usize, height as usize);
    let mut best: Vec<Option<(f64, TexelSample)>> = vec![None; w * h];
    for (index, t) in triangles.iter().enumerate() {
        let lo = t[0].min(t[1]).min(t[2]);
        let hi = t[0].max(t[1]).max(t[2]);
        if !(lo.is_finite() && hi.is_finite()) {
            continue;
        }
        let x0 = (lo.x.floor() as i64 - 1).max(0) as usize;
        let y0 = (lo.y.floor() as i64 - 1).max(0) as usize;
        let x1 = ((hi.x.ceil() as i64 + 1).max(0) as usize).min(w);
        let y1 = ((hi.y.ceil() as i64 + 1).max(0) as usize).min(h);
        for y in y0..y1 {
            for x in x0..x1 {
                if !texel_touches_triangle(x as f64, y as f64, t) {
                    continue;
                }
                let centre = DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
                let (barycentric, distance) = nearest_on_triangle(centre, t);
                let slot = &mut best[y * w + x];
                if slot.is_none_or(|(d, _)| distance < d) {
                    *slot = Some((
                        distance,
                        TexelSample {
                            triangle: index as u32,
                            barycentric,
                        },
                    ));
                }
            }
        }
    }
    best.into_iter().map(|b| b.map(|(_, s)| s)).collect()
}

/// Fills up to `passes` rings of empty texels around the covered ones, each with the mean of its
/// filled 8-neighbours (in a fixed order: deterministic).
pub fn dilate(lightmap: &mut Lightmap, passes: u32) {
    let (w, h) = (lightmap.width as usize, lightmap.height as usize);
    let mut filled = lightmap.covered.clone();
    for _ in 0..passes {
        let mut next = lightmap.texels.clone();
        let mut next_filled = filled.clone();
        let mut changed = false;
        for y in 0..h {
            for x in 0..w {
                if filled[y * w + x] {
                    continue;
                }
                let (mut sum, mut count) = (DVec3::ZERO, 0);
                for dy in -1i64..=1 {
                    for dx in -1i64..=1 {
                        let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                        if (dx, dy) == (0, 0)
                            || nx < 0
                            || ny < 0
                            || nx >= w as i64
                            || ny >= h as i64
                        {
                            continue;
                        }
                        let n = ny as usize * w + nx as usize;
                        if filled[n] {
                            sum += lightmap.texels[n];
                            count += 1;
                        }
                    }
                }
                if count > 0 {
                    next[y * w + x] = sum / count as f64;
                    next_filled[y * w + x] = true;
                    changed = true;
                }
            }
        }
        lightmap.texels = next;
        filled = next_filled;
        if !changed {
            break;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coverage_is_conservative_and_centres_pick_their_triangle() {
        // Two triangles of the square [1, 5]² sharing the diagonal.
        let a = [
            DVec2::new(1.0, 1.0),
            DVec2::new(5.0, 1.0),
            DVec2::new(5.0, 5.0),
        ];
        let b = [
            DVec2::new(1.0, 1.0),
            DVec2::new(5.0, 5.0),
            DVec2::new(1.0, 5.0),
        ];
        let samples = cover(8, 8, &[a, b]);
        for y in 0..8 {
            for x in 0..8 {
                let inside = (0..=5).contains(&x) && (0..=5).contains(&y);
                assert_eq!(samples[y * 8 + x].is_some(), inside, "texel {x},{y}");
            }
        }
        // Texel (3, 1) has its centre (3.5, 1.5) below the diagonal: triangle a.
        assert_eq!(samples[8 + 3].unwrap().triangle, 0);
        assert_eq!(samples[3 * 8 + 1].unwrap().triangle, 1);
        // Texel (0, 0) only touches the corner: it samples the corner itself.
        let corner = samples[0].unwrap();
        let t = [a, b][corner.triangle as usize];
        let p =
            t[0] * corner.barycentric.x + t[1] * corner.barycentric.y + t[2] * corner.barycentric.z;
        assert!((p - DVec2::new(1.0, 1.0)).length() < 1e-12);
    }

    #[test]
    fn dilation_fills_the_padding_ring_and_no_further() {
        let mut map = Lightmap {
            width: 5,
            height: 5,
            texels: vec![DVec3::ZERO; 25],
            covered: vec![false; 25],
        };
        map.texels[12] = DVec3::ONE;
        map.covered[12] = true;
        dilate(&mut map, 1);
        for y in 0..5 {
            for x in 0..5 {
                let ring = (1..=3).contains(&x) && (1..=3).contains(&y);
                assert_eq!(map.texels[y * 5 + x] == DVec3::ONE, ring);
            }
        }
    }

    #[test]
    fn bilinear_sampling_reads_texel_centres_exactly() {
        let map = Lightmap {
            width: 2,
            height: 1,
            texels: vec![DVec3::ZERO, DVec3::ONE],
            covered: vec![true; 2],
        };
        assert_eq!(map.sample(DVec2::new(0.25, 0.5)), DVec3::ZERO);
        assert_eq!(map.sample(DVec2::new(0.75, 0.5)), DVec3::ONE);
        assert!((map.sample(DVec2::new(0.5, 0.5)).x - 0.5).abs() < 1e-12);
    }
}
