//! The engine-independent scene: planar convex polygons in world space, each with a diffuse albedo
//! and an emitted radiance, both linear RGB.
//!
//! Data flow: a loader (the `radiosity form-factor` JSON, tests, later glTF and Bevy) builds a
//! [`Scene`]; [`Scene::validate`] rejects what would poison the solver (NaN, zero area, albedo ≥ 1);
//! [`crate::core::patches`] then cuts the surfaces into patches and elements.
//!
//! Conventions: a surface's front is the side its counter-clockwise winding faces (right-hand
//! rule); light leaves and arrives on the front only. Emission is radiance L (W·sr⁻¹·m⁻² per
//! channel, or any consistent unit); a Lambertian emitter of radiance L has radiosity B = πL.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::core::geometry::{centroid, newell};

/// One planar convex polygon of the scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Surface {
    /// For error messages and reports.
    pub name: String,
    /// Counter-clockwise seen from the front, at least three.
    pub vertices: Vec<DVec3>,
    /// Diffuse reflectance per channel, each in [0, 1).
    pub albedo: DVec3,
    /// Emitted radiance per channel, each ≥ 0.
    pub emission: DVec3,
}

impl Surface {
    pub fn new(
        name: impl Into<String>,
        vertices: Vec<DVec3>,
        albedo: DVec3,
        emission: DVec3,
    ) -> Self {
        Self {
            name: name.into(),
            vertices,
            albedo,
            emission,
        }
    }

    /// Unit normal by Newell's method (zero for a degenerate polygon).
    pub fn normal(&self) -> DVec3 {
        newell(&self.vertices).normalize_or_zero()
    }

    pub fn area(&self) -> f64 {
        0.5 * newell(&self.vertices).length()
    }

    pub fn centroid(&self) -> DVec3 {
        centroid(&self.vertices)
    }

    /// Checks one surface; `index` only labels the error.
    pub fn validate(&self, index: usize) -> Result<(), SceneError> {
        let at = |problem: Problem| SceneError {
            surface: index,
            name: self.name.clone(),
            problem,
        };
        if self.vertices.len() < 3 {
            return Err(at(Problem::TooFewVertices(self.vertices.len())));
        }
        if let Some(k) = self.vertices.iter().position(|v| !v.is_finite()) {
            return Err(at(Problem::NonFiniteVertex(k)));
        }
        if !self.albedo.is_finite()
            || self.albedo.min_element() < 0.0
            || self.albedo.max_element() >= 1.0
        {
            return Err(at(Problem::AlbedoOutOfRange(self.albedo.to_array())));
        }
        if !self.emission.is_finite() || self.emission.min_element() < 0.0 {
            return Err(at(Problem::BadEmission(self.emission.to_array())));
        }
        let area_vector = newell(&self.vertices);
        let size = self
            .vertices
            .iter()
            .map(|v| (*v - self.vertices[0]).length())
            .fold(0.0, f64::max);
        // Zero area, or so thin that its normal is noise: the area is below 1e-12 of the squared
        // extent (a 1 m sliver 1 pm wide), where f64 cross products keep about four digits.
        let area = 0.5 * area_vector.length();
        if !area.is_finite() || area <= 1e-12 * size * size {
            return Err(at(Problem::Degenerate { area }));
        }
        let normal = area_vector / (2.0 * area);
        let origin = self.vertices[0];
        let off_plane = self
            .vertices
            .iter()
            .map(|v| (*v - origin).dot(normal).abs())
            .fold(0.0, f64::max);
        if off_plane > 1e-6 * size {
            return Err(at(Problem::NonPlanar { off_plane }));
        }
        let n = self.vertices.len();
        for i in 0..n {
            let (a, b, c) = (
                self.vertices[i],
                self.vertices[(i + 1) % n],
                self.vertices[(i + 2) % n],
            );
            if (b - a).cross(c - b).dot(normal) < -1e-12 * size * size {
                return Err(at(Problem::NonConvex {
                    vertex: (i + 1) % n,
                }));
            }
        }
        Ok(())
    }
}

/// A list of surfaces.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    pub surfaces: Vec<Surface>,
}

impl Scene {
    pub fn new(surfaces: Vec<Surface>) -> Self {
        Self { surfaces }
    }

    /// The first problem found, if any.
    pub fn validate(&self) -> Result<(), SceneError> {
        if self.surfaces.is_empty() {
            return Err(SceneError {
                surface: 0,
                name: String::new(),
                problem: Problem::Empty,
            });
        }
        self.surfaces
            .iter()
            .enumerate()
            .try_for_each(|(i, s)| s.validate(i))
    }

    /// Removes the surfaces that fail only for being degenerate (zero area or too few vertices) and
    /// returns how many went; NaN, bad albedo or non-planar input is left for [`Scene::validate`]
    /// to report, since dropping it would hide a broken exporter.
    pub fn drop_degenerate(&mut self) -> usize {
        let before = self.surfaces.len();
        let mut index = 0;
        self.surfaces.retain(|s| {
            let keep = !matches!(
                s.validate(index),
                Err(SceneError {
                    problem: Problem::Degenerate { .. } | Problem::TooFewVertices(_),
                    ..
                })
            );
            index += 1;
            keep
        });
        before - self.surfaces.len()
    }

    /// The length of a typical surface: the area-weighted median of the surfaces' longest edges
    /// (half the scene's area lies on surfaces no longer than it). What the defaults measure the
    /// scene by: unlike its extent it ignores one huge ground plane or one far-off light, and
    /// unlike a plain median it is not set by the many facets of a tessellated curve.
    pub fn typical_length(&self) -> f64 {
        let mut sized: Vec<(f64, f64)> = self
            .surfaces
            .iter()
            .map(|s| {
                let v = &s.vertices;
                let longest = (0..v.len())
                    .map(|k| (v[(k + 1) % v.len()] - v[k]).length())
                    .fold(0.0, f64::max);
                (longest, s.area())
            })
            .filter(|(l, a)| l.is_finite() && a.is_finite() && *l > 0.0 && *a > 0.0)
            .collect();
        sized.sort_by(|a, b| a.0.total_cmp(&b.0));
        let half = 0.5 * sized.iter().map(|(_, a)| a).sum::<f64>();
        let mut covered = 0.0;
        for (length, area) in &sized {
            covered += area;
            if covered >= half {
                return *length;
            }
        }
        1.0
    }

    /// What a metre of the defaults is in this scene's units, in steps of a thousand — the SI
    /// prefixes exporters scale by (glTF says metres; scenes arrive in millimetres, sometimes in
    /// kilometres): a typical surface ([`Scene::typical_length`]) from 0.1 to 100 units long reads
    /// as metres, 100 to 100,000 as millimetres, 0.0001 to 0.1 as kilometres. Finer steps would
    /// misread real scenes: a level of 8 m rooms, whose typical surface is a whole floor or wall,
    /// read as decimetres with powers of ten. The metre band reaches further up than down because
    /// a misread on the fine side costs only time (the bake's budgets cap its texels and
    /// elements, `bake::budget`), one on the coarse side a thousandth of the resolution. A scene
    /// rescaled by a thousand bakes exactly as before.
    pub fn unit_scale(&self) -> f64 {
        let typical = self.typical_length();
        let step = ((typical.log10() + 1.0) / 3.0).floor().clamp(-100.0, 100.0) as i32;
        1000f64.powi(step)
    }

    /// Total emitted power Σ π L A per channel (Lambertian emitters: B = π L).
    pub fn emitted_power(&self) -> DVec3 {
        self.surfaces
            .iter()
            .map(|s| s.emission * (std::f64::consts::PI * s.area()))
            .sum()
    }
}

/// Why a scene was rejected, naming the surface.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("surface {surface} ({name:?}): {problem}")]
pub struct SceneError {
    pub surface: usize,
    pub name: String,
    pub problem: Problem,
}

#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Problem {
    #[error("the scene has no surfaces")]
    Empty,
    #[error("a polygon needs at least 3 vertices, this one has {0}")]
    TooFewVertices(usize),
    #[error("vertex {0} is NaN or infinite")]
    NonFiniteVertex(usize),
    #[error("albedo {0:?} is outside [0, 1) (an albedo of 1 or more never converges)")]
    AlbedoOutOfRange([f64; 3]),
    #[error("emission {0:?} is negative, NaN or infinite")]
    BadEmission([f64; 3]),
    #[error("degenerate polygon (area {area:e}): collinear or repeated vertices")]
    Degenerate { area: f64 },
    #[error("vertices lie up to {off_plane:e} off the polygon's plane")]
    NonPlanar { off_plane: f64 },
    #[error("not convex at vertex {vertex} (or wound inconsistently)")]
    NonConvex { vertex: usize },
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad() -> Vec<DVec3> {
        vec![DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::Y]
    }

    fn surface(vertices: Vec<DVec3>) -> Surface {
        Surface::new("s", vertices, DVec3::splat(0.5), DVec3::ZERO)
    }

    #[test]
    fn the_unit_is_read_in_steps_of_a_thousand() {
        let square = |side: f64| {
            Scene::new(vec![Surface::new(
                "square",
                vec![
                    DVec3::ZERO,
                    DVec3::new(side, 0.0, 0.0),
                    DVec3::new(side, side, 0.0),
                    DVec3::new(0.0, side, 0.0),
                ],
                DVec3::splat(0.5),
                DVec3::ZERO,
            )])
        };
        // (side, units per metre): a Cornell box wall in metres, millimetres and kilometres, a
        // level's 8 m floor and 40 m hall in metres, the band edges.
        for (side, scale) in [
            (0.556, 1.0),
            (556.0, 1e3),
            (0.000556, 1e-3),
            (8.0, 1.0),
            (40.0, 1.0),
            (0.1, 1.0),
            (0.099, 1e-3),
            (99.0, 1.0),
            (100.0, 1e3),
        ] {
            assert_eq!(square(side).unit_scale(), scale, "side {side}");
        }
    }

    #[test]
    fn a_good_quad_passes_and_has_area_one() {
        let s = surface(quad());
        assert_eq!(s.validate(0), Ok(()));
        assert!((s.area() - 1.0).abs() < 1e-15);
        assert_eq!(s.normal(), DVec3::Z);
    }

    #[test]
    fn every_kind_of_bad_input_is_named() {
        let mut nan = quad();
        nan[2].y = f64::NAN;
        type Case = (Surface, fn(&Problem) -> bool);
        let cases: Vec<Case> = vec![
            (surface(nan), |p| matches!(p, Problem::NonFiniteVertex(2))),
            (surface(vec![DVec3::ZERO, DVec3::X]), |p| {
                matches!(p, Problem::TooFewVertices(2))
            }),
            (surface(vec![DVec3::ZERO, DVec3::X, DVec3::X * 2.0]), |p| {
                matches!(p, Problem::Degenerate { .. })
            }),
            (
                surface(vec![
                    DVec3::ZERO,
                    DVec3::X,
                    DVec3::new(1.0, 1.0, 0.5),
                    DVec3::Y,
                ]),
                |p| matches!(p, Problem::NonPlanar { .. }),
            ),
            (
                surface(vec![
                    DVec3::ZERO,
                    DVec3::X,
                    DVec3::new(0.2, 0.2, 0.0),
                    DVec3::Y,
                ]),
                |p| matches!(p, Problem::NonConvex { .. }),
            ),
            (
                Surface {
                    albedo: DVec3::new(0.5, 1.0, 0.5),
                    ..surface(quad())
                },
                |p| matches!(p, Problem::AlbedoOutOfRange(_)),
            ),
            (
                Surface {
                    emission: DVec3::new(0.0, f64::INFINITY, 0.0),
                    ..surface(quad())
                },
                |p| matches!(p, Problem::BadEmission(_)),
            ),
        ];
        for (s, is_expected) in cases {
            let error = s.validate(3).unwrap_err();
            assert!(is_expected(&error.problem), "{error}");
            assert_eq!(error.surface, 3);
            assert!(!error.to_string().contains('\n'));
        }
    }

    #[test]
    fn degenerate_surfaces_can_be_dropped_but_nan_cannot() {
        let mut scene = Scene::new(vec![
            surface(quad()),
            surface(vec![DVec3::ZERO, DVec3::X, DVec3::X * 2.0]),
            surface(vec![DVec3::ZERO, DVec3::ZERO, DVec3::ZERO]),
        ]);
        assert_eq!(scene.drop_degenerate(), 2);
        assert_eq!(scene.validate(), Ok(()));
        let mut nan = quad();
        nan[0].x = f64::NAN;
        let mut scene = Scene::new(vec![surface(nan)]);
        assert_eq!(scene.drop_degenerate(), 0);
        assert!(scene.validate().is_err());
        assert!(matches!(
            Scene::default().validate().unwrap_err().problem,
            Problem::Empty
        ));
    }
}
