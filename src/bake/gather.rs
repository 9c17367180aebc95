//! Final gather: a point's reflected irradiance gathered over its hemisphere from the solved
//! scene, instead of interpolated from the elements — slow, and independent of the element mesh
//! at the point: for probes that serve as references, and for every texel of a bake that asks
//! for it (`BakeSettings::final_gather_rays`, whose hits take their direct light from one shadow
//! ray, see [`HitVisibility`]).
//!
//! Data flow: solved elements (their indirect field) + exact direct light → the radiosity of
//! any surface point → one bounce to the gathering point. With directions drawn by cosine
//! (Malley's method: a stratified √R × √R jittered grid on the unit square, mapped to the disk
//! by Shirley & Chiu's concentric map and lifted to the hemisphere), the estimator of
//!   E_indirect(x) = ∫_Ω B(y(ω))/π · cosθ dω   is   Ê = (1/R) Σ_k B(y_k),
//! where y_k is the first surface the k-th ray meets, and
//!   B(y) = ρ(y) · (E_emitters(y) + E_lights(y) + E_indirect,elements(y))
//! (the light y reflects; emitters' own emission is left out, as the gathering point's direct
//! light is computed exactly from the emitters). The direct light at y is Lambert's exact
//! unshadowed light times shadow rays' visibility ([`DirectLight`]: the full test at a
//! reference's hits, one ray drawn for all the emitters at a final gather's, whose mean over the
//! draws is that test's over the first targets, [`HitVisibility`]), so the first bounce of
//! reflected light — most of it — carries no element error at all: shadows and penumbrae on the
//! surfaces the point sees (the floor at a block's foot) are resolved at the rays' hit points;
//! only the light reflected two or more times comes from the elements, averaged over the many
//! elements the hemisphere covers, which also averages their form-factor noise away.
//!
//! Limits: a ray that meets a surface's back sees no light (surfaces are one-sided); a hit point
//! is not tested for sealing (a ray reaches a sealed point only through a gap narrower than the
//! sealing tolerance); the estimator's noise falls as R^(−3/4) for piecewise smooth light.

use glam::DVec3;
use rand::{Rng, SeedableRng};

use crate::bake::direct::DirectLight;
use crate::core::field::ElementField;
use crate::core::formfactor::{ReceiverSet, mix_seed};
use crate::core::geometry::Frame;

/// What a gather reads from the solved scene.
pub struct GatherScene<'a> {
    /// The surfaces' geometry, for the rays.
    pub geometry: &'a ReceiverSet,
    /// The elements' indirect field (what the solve gives).
    pub field: &'a ElementField,
    /// Per element of `field`, its albedo.
    pub albedo: &'a [DVec3],
    /// Exact direct light at any point.
    pub direct: &'a DirectLight<'a>,
    /// Per surface, its unit normal.
    pub normals: &'a [DVec3],
    /// How the hits' direct light is shadowed.
    pub hit_visibility: HitVisibility,
}

/// How a gather's hits test their direct light's visibility.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HitVisibility {
    /// Every emitter's visible share from its targets, penumbrae resolved again over 16× as
    /// many ([`DirectLight::at`]): for references, whose every hit should be right.
    Resolved,
    /// One shadow ray for all the emitters, drawn by their light and their kernel
    /// ([`DirectLight::at_sampled`], unbiased for the targets' share): for a final gather,
    /// whose R hits average it. A hit costs one ray to emitters instead of 16 or more per
    /// emitting patch; a hit in a penumbra reads it as lit or dark.
    Sampled,
}

impl GatherScene<'_> {
    /// The light y reflects, B(y) = ρ(y) (E_direct(y) + E_indirect(y)), at `point` on `surface`;
    /// `pick` draws its shadow ray where the hits' visibility is sampled (none: resolved).
    fn reflected(&self, point: DVec3, surface: u32, pick: Option<[f64; 2]>) -> DVec3 {
        let s = surface as usize;
        let Some((indirect, element)) = self.field.sample_with_element(s, point) else {
            return DVec3::ZERO;
        };
        let normal = self.normals[s];
        let direct = match pick {
            None => self.direct.at(point, normal, surface),
            Some(pick) => self.direct.at_sampled(point, normal, surface, pick),
        };
        self.albedo[element] * (direct.emitters + direct.lights + indirect)
    }

    /// Ê = (1/R) Σ_k B(y_k) over `rays` (rounded up to a square) cosine-distributed directions
    /// from `point` on `surface` (unit `normal`), `seed` deciding the jitter; with the rays'
    /// harmonic mean hit distance and Ê's standard error, which an irradiance cache needs
    /// ([`crate::bake::irradiance_cache`]).
    pub fn gather(
        &self,
        point: DVec3,
        normal: DVec3,
        surface: u32,
        rays: usize,
        seed: u64,
    ) -> Gathered {
        let side = (rays as f64).sqrt().ceil().max(1.0) as usize;
        let frame = Frame::from_normal(normal);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(mix_seed(seed, 0x9a7e));
        // The hits' shadow-ray picks, a stream of their own: the directions do not depend on
        // how the hits are shadowed.
        let mut picks = rand_pcg::Pcg64::seed_from_u64(mix_seed(seed, 0x5a3d));
        let (mut sum, mut squares, mut inverse_distances) = (DVec3::ZERO, 0.0, 0.0);
        let mut back_faces = 0usize;
        for i in 0..side {
            for j in 0..side {
                let u = (i as f64 + rng.random::<f64>()) / side as f64;
                let v = (j as f64 + rng.random::<f64>()) / side as f64;
                let (x, y) = crate::core::formfactor::concentric_disk(u, v);
                let z = (1.0 - x * x - y * y).max(0.0).sqrt();
                let direction = frame.to_world(DVec3::new(x, y, z));
                let Some((index, t)) = self.geometry.nearest_hit(point, direction, Some(surface))
                else {
                    continue;
                };
                inverse_distances += 1.0 / t.max(1e-12);
                let receiver = &self.geometry.receivers()[index];
                // One-sided surfaces: the back of one reflects nothing.
                if receiver.normal.dot(direction) >= 0.0 {
                    back_faces += 1;
                    continue;
                }
                let pick = (self.hit_visibility == HitVisibility::Sampled)
                    .then(|| [picks.random(), picks.random()]);
                let b = self.reflected(point + direction * t, receiver.surface, pick);
                sum += b;
                squares += b.element_sum().powi(2);
            }
        }
        let n = (side * side) as f64;
        // The sample variance of the channel sums, over n − 1, and the mean's: s² / n.
        let mean = sum.element_sum() / n;
        let variance = ((squares - n * mean * mean) / (n - 1.0).max(1.0)).max(0.0);
        Gathered {
            irradiance: sum / n,
            standard_error: (variance / n).sqrt(),
            back_face_share: back_faces as f64 / n,
            // R = N / Σ 1/t_k, escaped rays counting as infinitely far (1/t = 0).
            harmonic_distance: if inverse_distances > 0.0 {
                n / inverse_distances
            } else {
                f64::INFINITY
            },
        }
    }
}

/// One point's gather.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gathered {
    /// Ê, the reflected irradiance.
    pub irradiance: DVec3,
    /// R = N / Σ_k 1/t_k over the rays' hit distances t_k (escaped rays count as infinitely far).
    pub harmonic_distance: f64,
    /// The standard error of Ê's channel sum, s / √N from the rays' own scatter (stratification
    /// makes the true error smaller: an upper estimate).
    pub standard_error: f64,
    /// The share of the rays that met a surface's back: most of them where the point lies
    /// inside a closed solid (an irradiance volume's voxel in a wall, [`crate::bake::irradiance_volume`]).
    pub back_face_share: f64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::lights::PunctualLight;
    use crate::core::patches::{Discretization, SubdivisionSettings};

    /// A closed unit cube whose inside faces all hold one irradiance value: every gathered ray
    /// meets a wall, so Ê = ρ · E exactly, whatever the jitter.
    #[test]
    fn a_uniform_closed_box_gathers_albedo_times_its_irradiance() {
        let rho = DVec3::new(0.2, 0.5, 0.8);
        let scene = crate::scenes::room::closed_box(1.0, rho, DVec3::ZERO);
        scene.validate().expect("a valid box");
        let d = Discretization::uniform(
            &scene,
            &SubdivisionSettings {
                patch_size: Some(0.5),
                elements_per_patch_edge: 2,
                ..SubdivisionSettings::default()
            },
        )
        .expect("a valid box");
        let geometry = ReceiverSet::from_elements(&d.elements);
        let e = DVec3::new(3.0, 2.0, 1.0);
        let field = ElementField::new(
            &d,
            scene.surfaces.len(),
            &vec![e; d.elements.len()],
            &[],
            crate::core::field::NodalRule::Mean,
        );
        let lights: [PunctualLight; 0] = [];
        let direct = DirectLight::new(&scene, &d, &lights, &geometry, 4);
        let normals: Vec<DVec3> = scene.surfaces.iter().map(|s| s.normal()).collect();
        let albedo = vec![rho; d.elements.len()];
        let gather = GatherScene {
            geometry: &geometry,
            field: &field,
            albedo: &albedo,
            direct: &direct,
            normals: &normals,
            hit_visibility: HitVisibility::Resolved,
        };
        // Off-centre points of three faces (between a corner and the centroid).
        for surface in [0, 2, 5] {
            let v = &scene.surfaces[surface].vertices;
            let point = v[0] * 0.3 + scene.surfaces[surface].centroid() * 0.7;
            let got = gather
                .gather(point, normals[surface], surface as u32, 256, 7)
                .irradiance;
            assert!(
                (got - rho * e).abs().max_element() < 1e-12,
                "{got:?} at {point:?}"
            );
        }
    }
}
