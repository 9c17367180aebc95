//! The hemicube (Cohen & Greenberg 1985), the baseline the paper compares against.
//!
//! Five faces around the shooter: a top face of N×N pixels at z = 1 and four half faces of
//! N×(N/2) pixels at x = ±1, y = ±1, z ∈ [0, 1]. Per shot each receiver is clipped to each face's
//! view pyramid (four planes through the origin), projected on the face, scan-converted at pixel
//! centres, and z-buffered with the exact ray–plane distance along the pixel's centre direction.
//!
//! Delta form factors, by [`DeltaRule`]:
//! - `CellCentre`, the classic analytic values at pixel centres (Cohen & Greenberg eq. 6–7):
//!   top ΔF = ΔA / (π (x² + y² + 1)²), side (face x = 1) ΔF = z ΔA / (π (y² + z² + 1)²),
//!   normalized to sum to 1 (their raw sum is reported by [`HemicubeProjector::raw_centre_rule_sum`]);
//! - `Exact`, each pixel's exact (1/π)∫ cosθ dω by Lambert's formula over its square.

use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

use super::dome_projector::to_local_above_horizon;
use super::item_buffer::shoot_with_item_buffer;
use super::{Hit, Projector, ReceiverSet, Shooter, ShotLoss};
use crate::core::dome::DeltaRule;
use crate::core::geometry::{SmallPolygon, projected_solid_angle};

/// Hemicube parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HemicubeSettings {
    /// Top-face resolution N (even); the side faces are N × N/2.
    pub resolution: u32,
    /// Turn the hemicube by a random angle about the normal on every shot.
    pub rotate: bool,
    pub delta_rule: DeltaRule,
}

impl Default for HemicubeSettings {
    fn default() -> Self {
        Self {
            resolution: 128,
            rotate: true,
            delta_rule: DeltaRule::Exact,
        }
    }
}

/// One face: local (x, y, z) → face coordinates (a, b, c), c along the face's axis.
#[derive(Clone, Copy)]
struct Face {
    a: DVec3,
    b: DVec3,
    c: DVec3,
    /// Rows: N for the top face (b ∈ [−1, 1]), N/2 for a side (b ∈ [0, 1]).
    rows: usize,
    b_min: f64,
    first_pixel: usize,
}

/// The hemicube method.
pub struct HemicubeProjector {
    settings: HemicubeSettings,
    resolution: usize,
    faces: [Face; 5],
    deltas: Vec<f64>,
    raw_centre_rule_sum: f64,
}

impl HemicubeProjector {
    pub fn new(settings: HemicubeSettings) -> Self {
        let n = (settings.resolution.max(2) as usize).div_ceil(2) * 2;
        let half = n / 2;
        let side = |a: DVec3, c: DVec3, first_pixel| Face {
            a,
            b: DVec3::Z,
            c,
            rows: half,
            b_min: 0.0,
            first_pixel,
        };
        let faces = [
            Face {
                a: DVec3::X,
                b: DVec3::Y,
                c: DVec3::Z,
                rows: n,
                b_min: -1.0,
                first_pixel: 0,
            },
            side(DVec3::Y, DVec3::X, n * n),
            side(-DVec3::Y, -DVec3::X, n * n + n * half),
            side(-DVec3::X, DVec3::Y, n * n + 2 * n * half),
            side(DVec3::X, -DVec3::Y, n * n + 3 * n * half),
        ];
        let pixel = 2.0 / n as f64;
        let mut exact = Vec::with_capacity(3 * n * n);
        let mut centre = Vec::with_capacity(3 * n * n);
        for face in &faces {
            for row in 0..face.rows {
                for col in 0..n {
                    let (a0, b0) = (-1.0 + col as f64 * pixel, face.b_min + row as f64 * pixel);
                    let corner = |a: f64, b: f64| face.a * a + face.b * b + face.c;
                    let square = [
                        corner(a0, b0),
                        corner(a0 + pixel, b0),
                        corner(a0 + pixel, b0 + pixel),
                        corner(a0, b0 + pixel),
                    ];
                    exact.push(projected_solid_angle(&square, DVec3::Z) / PI);
                    let (ac, bc) = (a0 + 0.5 * pixel, b0 + 0.5 * pixel);
                    let r2 = ac * ac + bc * bc + 1.0;
                    // Top: cosθ_i = cosθ_j = 1/r; side: cosθ_i = b/r, cosθ_j = 1/r; ΔF = cos cos ΔA / (π r²).
                    let cos_i = if face.rows == n { 1.0 } else { bc };
                    centre.push(cos_i * pixel * pixel / (PI * r2 * r2));
                }
            }
        }
        let raw_centre_rule_sum: f64 = centre.iter().sum();
        let deltas = match settings.delta_rule {
            DeltaRule::Exact => exact,
            DeltaRule::CellCentre => centre.iter().map(|d| d / raw_centre_rule_sum).collect(),
        };
        Self {
            settings,
            resolution: n,
            faces,
            deltas,
            raw_centre_rule_sum,
        }
    }

    pub fn pixel_count(&self) -> usize {
        self.deltas.len()
    }

    /// Σ of the classic pixel-centre deltas before normalization (1 in the limit).
    pub fn raw_centre_rule_sum(&self) -> f64 {
        self.raw_centre_rule_sum
    }

    pub fn settings(&self) -> &HemicubeSettings {
        &self.settings
    }
}

impl Projector for HemicubeProjector {
    fn shoot_hits(
        &self,
        shooter: &Shooter,
        receivers: &ReceiverSet,
        hits: &mut Vec<Hit>,
    ) -> ShotLoss {
        let frame = shooter.frame(self.settings.rotate);
        let n = self.resolution;
        let pixel = 2.0 / n as f64;
        shoot_with_item_buffer(
            self.deltas.len(),
            &self.deltas,
            shooter,
            receivers,
            hits,
            |receiver, index, buffer| {
                let Some((local, height, normal)) =
                    to_local_above_horizon(receiver, shooter.origin, &frame)
                else {
                    return;
                };
                for face in &self.faces {
                    // Face coordinates, then the view pyramid |a| ≤ c, b ≤ c, and b ≥ −c (top) or b ≥ 0 (side).
                    let mut in_face = [DVec3::ZERO; crate::core::geometry::SMALL_POLYGON_MAX];
                    for (f, v) in in_face.iter_mut().zip(local.vertices()) {
                        *f = DVec3::new(face.a.dot(*v), face.b.dot(*v), face.c.dot(*v));
                    }
                    let polygon = SmallPolygon::from_slice(&in_face[..local.len()])
                        .clip(|v| v.z - v.x)
                        .clip(|v| v.z + v.x)
                        .clip(|v| v.z - v.y);
                    let polygon = if face.b_min < 0.0 {
                        polygon.clip(|v| v.z + v.y)
                    } else {
                        polygon.clip(|v| v.y)
                    };
                    if polygon.is_empty() {
                        continue;
                    }
                    let face_normal =
                        DVec3::new(face.a.dot(normal), face.b.dot(normal), face.c.dot(normal));
                    let mut projected = [[0.0f64; 2]; crate::core::geometry::SMALL_POLYGON_MAX];
                    let count = polygon.len();
                    for (p, v) in projected.iter_mut().zip(polygon.vertices()) {
                        *p = [v.x / v.z, v.y / v.z];
                    }
                    scan_convex(
                        &projected[..count],
                        n,
                        face.rows,
                        face.b_min,
                        pixel,
                        |row, col| {
                            let a = -1.0 + (col as f64 + 0.5) * pixel;
                            let b = face.b_min + (row as f64 + 0.5) * pixel;
                            // Ray parameter along (a, b, 1) in face coordinates; comparable across faces
                            // only within a pixel, which is all the z-buffer needs.
                            let t = height / face_normal.dot(DVec3::new(a, b, 1.0));
                            buffer.offer(face.first_pixel + row * n + col, t, index);
                        },
                    );
                }
            },
        )
    }

    fn name(&self) -> &'static str {
        "hemicube"
    }
}

/// Calls `visit(row, col)` for each pixel whose centre lies in the convex polygon (borders
/// included). Columns cover [−1, 1] in `cols` pixels, rows cover [b_min, b_min + rows·pixel].
#[inline]
fn scan_convex(
    polygon: &[[f64; 2]],
    cols: usize,
    rows: usize,
    b_min: f64,
    pixel: f64,
    mut visit: impl FnMut(usize, usize),
) {
    let (mut y_lo, mut y_hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in polygon {
        y_lo = y_lo.min(p[1]);
        y_hi = y_hi.max(p[1]);
    }
    // Rows whose centre b_min + (row + ½)·pixel lies in [y_lo, y_hi].
    let first_row = ((y_lo - b_min) / pixel - 0.5).ceil().max(0.0) as usize;
    let last_row = (((y_hi - b_min) / pixel - 0.5).floor()).min(rows as f64 - 1.0);
    if last_row < 0.0 {
        return;
    }
    let n = polygon.len();
    for row in first_row..=last_row as usize {
        let y = b_min + (row as f64 + 0.5) * pixel;
        let (mut x_lo, mut x_hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for k in 0..n {
            let (p, q) = (polygon[k], polygon[(k + 1) % n]);
            if (p[1] - y) * (q[1] - y) > 0.0 {
                continue;
            }
            if p[1] == q[1] {
                x_lo = x_lo.min(p[0].min(q[0]));
                x_hi = x_hi.max(p[0].max(q[0]));
            } else {
                let x = p[0] + (y - p[1]) * (q[0] - p[0]) / (q[1] - p[1]);
                x_lo = x_lo.min(x);
                x_hi = x_hi.max(x);
            }
        }
        if x_lo > x_hi {
            continue;
        }
        let first_col = ((x_lo + 1.0) / pixel - 0.5).ceil().max(0.0) as usize;
        let last_col = ((x_hi + 1.0) / pixel - 0.5).floor().min(cols as f64 - 1.0);
        if last_col < 0.0 {
            continue;
        }
        for col in first_col..=last_col as usize {
            visit(row, col);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_pixel_deltas_sum_to_one_and_the_classic_ones_nearly() {
        for resolution in [2, 16, 64] {
            let exact = HemicubeProjector::new(HemicubeSettings {
                resolution,
                ..Default::default()
            });
            assert_eq!(exact.pixel_count(), 3 * (resolution as usize).pow(2));
            assert!((exact.deltas.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            let raw = exact.raw_centre_rule_sum();
            assert!(
                (raw - 1.0).abs() < 2.0 / (resolution as f64).powi(2),
                "N={resolution}: {raw}"
            );
        }
    }

    #[test]
    fn scan_conversion_counts_pixel_centres() {
        // The square [−0.5, 0.5]² on an 8×8 grid over [−1, 1]²: centres at ±0.125, ±0.375 inside.
        let square = [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]];
        let mut count = 0;
        scan_convex(&square, 8, 8, -1.0, 0.25, |_, _| count += 1);
        assert_eq!(count, 16);
        let mut count = 0;
        scan_convex(
            &[[-2.0, -2.0], [2.0, -2.0], [0.0, 2.0]],
            8,
            8,
            -1.0,
            0.25,
            |_, _| count += 1,
        );
        assert!(count > 32 && count < 64);
    }
}
