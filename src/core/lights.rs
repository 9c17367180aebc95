//! Punctual lights (KHR_lights_punctual: point, spot, directional) as the radiosity core sees them,
//! with the exact falloffs Bevy 0.19 renders them with, so that a baked scene and the same scene
//! lit in realtime by Bevy agree.
//!
//! Units follow glTF and Bevy: a point or spot light's `intensity` is luminous intensity in
//! candela (Bevy stores 4π × that as lumens and its renderer divides the 4π back out,
//! `bevy_pbr/src/render/light.rs`), a directional light's is illuminance in lux. The incident
//! irradiance at a point with normal n, from `bevy_pbr/src/render/pbr_lighting.wgsl`:
//!
//! - point: E = I · (n·l) · falloff(d²) / max(d², 1e-4),
//!   falloff(d²) = saturate(1 − (d²/r²)²)²            (`getDistanceAttenuation`, r = range)
//! - spot: the point value × saturate(cos θ_s · scale + offset)², scale = 1 / max(cos inner −
//!   cos outer, 1e-4), offset = −cos outer · scale      (`spot_light`, `light.rs`)
//! - directional: E = illuminance · (n·l)
//!
//! The colour is Bevy's `Color::srgb_from_array(light.color())` made linear (its glTF loader reads
//! KHR light colours as sRGB), times the intensity. Bevy's diffuse term is then
//! albedo · E · Fd_Burley / … ≈ albedo · E / π, which is what a lightmap texel of value E / π gives.
//!
//! Limits: lights are points (Bevy's `radius` only shapes its specular highlight); shadows are
//! hard, one ray per point.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// What kind of punctual light, with its kind's parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "type")]
pub enum LightKind {
    /// Candela; `range` in world units (Bevy's default 20 when the glTF gives none).
    Point { position: DVec3, range: f64 },
    /// Candela; cone half-angles in radians, `direction` the cone axis (unit).
    Spot {
        position: DVec3,
        direction: DVec3,
        range: f64,
        inner_angle: f64,
        outer_angle: f64,
    },
    /// Lux; `direction` is where the light travels (unit).
    Directional { direction: DVec3 },
}

/// A punctual light: kind, linear RGB colour × intensity (candela or lux), and a name.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PunctualLight {
    pub name: String,
    pub kind: LightKind,
    /// Linear RGB × intensity.
    pub intensity: DVec3,
    /// The light layer group it was given (glTF node extras `{"radiosity": {"layer": NAME}}`):
    /// a bake with per-light layers keeps the lights of one group in one layer.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub layer: Option<String>,
}

/// Where a shadow ray from a receiving point must reach unblocked.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ShadowTarget {
    /// A point at a finite distance.
    Point(DVec3),
    /// A direction to infinity.
    Direction(DVec3),
}

/// sRGB transfer function, decoded (IEC 61966-2-1), as `Color::srgb_from_array(..).to_linear()`.
pub fn srgb_to_linear(c: f64) -> f64 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

impl PunctualLight {
    /// Unoccluded irradiance at `point` with unit `normal`, and where the shadow ray must go;
    /// `None` when the point gets nothing (behind the light's reach or facing away).
    pub fn irradiance(&self, point: DVec3, normal: DVec3) -> Option<(DVec3, ShadowTarget)> {
        match self.kind {
            LightKind::Directional { direction } => {
                let cosine = normal.dot(-direction);
                (cosine > 0.0)
                    .then(|| (self.intensity * cosine, ShadowTarget::Direction(-direction)))
            }
            LightKind::Point { position, range } => {
                let (e, _) = point_irradiance(point, normal, position, range)?;
                Some((self.intensity * e, ShadowTarget::Point(position)))
            }
            LightKind::Spot {
                position,
                direction,
                range,
                inner_angle,
                outer_angle,
            } => {
                let (e, to_point) = point_irradiance(point, normal, position, range)?;
                let cos_outer = outer_angle.cos();
                let scale = 1.0 / (inner_angle.cos() - cos_outer).max(1e-4);
                let offset = -cos_outer * scale;
                let cone = (direction.dot(to_point) * scale + offset).clamp(0.0, 1.0);
                let e = e * cone * cone;
                (e > 0.0).then(|| (self.intensity * e, ShadowTarget::Point(position)))
            }
        }
    }
}

/// Bevy's point-light geometry term: (n·l) · falloff(d²) / max(d², 1e-4), and the unit vector
/// from the light to the point.
fn point_irradiance(point: DVec3, normal: DVec3, light: DVec3, range: f64) -> Option<(f64, DVec3)> {
    let to_light = light - point;
    let distance_squared = to_light.length_squared();
    if distance_squared == 0.0 {
        return None;
    }
    let l = to_light / distance_squared.sqrt();
    let cosine = normal.dot(l);
    if cosine <= 0.0 {
        return None;
    }
    let inverse_range_squared = 1.0 / (range * range);
    let factor = distance_squared * inverse_range_squared;
    let smooth = (1.0 - factor * factor).clamp(0.0, 1.0);
    let falloff = smooth * smooth;
    let e = cosine * falloff / distance_squared.max(1e-4);
    (e > 0.0).then_some((e, -l))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn point_light_is_inverse_square_with_bevys_range_window() {
        let light = PunctualLight {
            name: "p".into(),
            kind: LightKind::Point {
                position: DVec3::new(0.0, 2.0, 0.0),
                range: 1e6,
            },
            intensity: DVec3::splat(10.0),
            layer: None,
        };
        let (e, _) = light.irradiance(DVec3::ZERO, DVec3::Y).unwrap();
        assert!((e.x - 2.5).abs() < 1e-9);
        // 45°: cosθ / d² = (√½) / 8.
        let (e, _) = light
            .irradiance(DVec3::new(2.0, 0.0, 0.0), DVec3::Y)
            .unwrap();
        assert!((e.x - 10.0 * 0.5f64.sqrt() / 8.0).abs() < 1e-9);
        assert!(light.irradiance(DVec3::ZERO, -DVec3::Y).is_none());
        let short = PunctualLight {
            kind: LightKind::Point {
                position: DVec3::new(0.0, 2.0, 0.0),
                range: 2.0,
            },
            ..light
        };
        assert!(short.irradiance(DVec3::ZERO, DVec3::Y).is_none());
    }

    #[test]
    fn spot_cone_is_full_inside_inner_and_dark_outside_outer() {
        let light = PunctualLight {
            name: "s".into(),
            kind: LightKind::Spot {
                position: DVec3::new(0.0, 1.0, 0.0),
                direction: -DVec3::Y,
                range: 1e6,
                inner_angle: 0.3,
                outer_angle: 0.5,
            },
            intensity: DVec3::ONE,
            layer: None,
        };
        let (e, _) = light.irradiance(DVec3::ZERO, DVec3::Y).unwrap();
        assert!((e.x - 1.0).abs() < 1e-9);
        let outside = DVec3::new(0.6f64.tan(), 0.0, 0.0);
        assert!(light.irradiance(outside, DVec3::Y).is_none());
    }

    #[test]
    fn srgb_decoding_matches_the_standard() {
        assert_eq!(srgb_to_linear(0.0), 0.0);
        assert!((srgb_to_linear(1.0) - 1.0).abs() < 1e-12);
        assert!((srgb_to_linear(0.5) - 0.214_041).abs() < 1e-6);
    }
}
