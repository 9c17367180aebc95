//! Per-light layers of one solve: the light of each group of sources (a lamp, a window's sun)
//! kept apart, so that a game can weigh each group at runtime and the baked bounce light
//! follows.
//!
//! The solution is linear in the emitted power: with sources split into layers l, the radiosity
//! is B = Σ_l B_l, each B_l what the sources of layer l alone would give. Each layer keeps its
//! own books (radiosity, irradiance, direct irradiance, unshot radiosity per element and per
//! patch); the solve chooses its patches, and computes each shot's form factors, from the sum
//! of the layers as it would without them, and every shot moves each layer's unshot power
//! from the shooter along those same form factors:
//!   ΔB_j,l += ρ_j ΔB_i,l F_ij A_i / A_j          (the solver's own update, per layer).
//! So the layers add up to the single-layer solve to rounding, shot for shot, whatever the
//! weights a game later puts on them. A shot's element distribution
//! ([`super::SolverSettings::shoot_element_distribution`]) is the total's: each layer is shot
//! as the sum's power is spread over the patch, which is exact for the sum and, for one layer
//! whose light falls on the patch unlike the others', an approximation of the order of that
//! refinement itself.
//!
//! Cost: the form factors are computed once per shot, as without layers; each layer adds one
//! multiply-add per receiver a shot reaches, and six arrays of one value per element.
//!
//! Limits: a layered solve does not resume from a kept state ([`super::SolverState`] has one
//! layer): its sources are not signed deltas of one light.

use glam::DVec3;

use super::element_books::{ElementBooks, Unshot};
use super::{Solution, Solver, StopReason};
use crate::core::formfactor::SparseFormFactors;
use crate::core::scene::Scene;

/// Per element, the sum over layers (`per_layer[l]`, one value per element), in layer order.
pub fn layer_sum(per_layer: &[Vec<DVec3>], elements: usize) -> Vec<DVec3> {
    let mut sum = vec![DVec3::ZERO; elements];
    for layer in per_layer {
        assert_eq!(layer.len(), elements, "one value per element");
        for (s, v) in sum.iter_mut().zip(layer) {
            *s += *v;
        }
    }
    sum
}

impl Solver {
    /// Splits the solve into `layers` layers, before any light is added or shot: each emitting
    /// surface's emission goes to the layer `surface_layer` gives it (see the module docs).
    pub fn split_into_layers(
        &mut self,
        scene: &Scene,
        layers: usize,
        surface_layer: &dyn Fn(u32) -> u32,
    ) {
        assert_eq!(self.shots, 0, "layers must be split before shooting");
        self.books_changed();
        assert!(
            !self.signed,
            "a resumed solve has one layer (its sources are deltas)"
        );
        self.layers = (0..layers as u32)
            .map(|l| {
                ElementBooks::emitting(scene, &self.discretization, &|surface| {
                    surface_layer(surface) == l
                })
            })
            .collect();
    }

    /// How many layers the solve keeps apart (0: none, one solution).
    pub fn layer_count(&self) -> usize {
        self.layers.len()
    }

    /// [`Solver::replace_emission_with`] with each layer's direct irradiance (`per_layer[l]`,
    /// one value per element); the whole receives their sum.
    pub fn replace_emission_with_layers(&mut self, per_layer: &[Vec<DVec3>]) {
        assert_eq!(per_layer.len(), self.layers.len(), "one list per layer");
        self.replace_emission_with(&layer_sum(per_layer, self.books.radiosity.len()));
        for (books, direct) in self.layers.iter_mut().zip(per_layer) {
            books.take_emission(&self.discretization);
            books.receive_direct(&self.discretization, &self.element_albedo, direct);
        }
    }

    /// [`Solver::add_direct_irradiance`] with each layer's irradiance (`per_layer[l]`, one
    /// value per element); the whole receives their sum.
    pub fn add_direct_irradiance_layers(&mut self, per_layer: &[Vec<DVec3>]) {
        assert_eq!(per_layer.len(), self.layers.len(), "one list per layer");
        self.add_direct_irradiance(&layer_sum(per_layer, self.books.radiosity.len()));
        for (books, direct) in self.layers.iter_mut().zip(per_layer) {
            books.receive_direct(&self.discretization, &self.element_albedo, direct);
        }
    }

    /// Every layer's part of a shot whose form factors the whole computed.
    pub(super) fn shoot_layers(
        &mut self,
        patch_index: usize,
        taken: &[Unshot],
        form_factors: &SparseFormFactors,
    ) {
        debug_assert_eq!(taken.len(), self.layers.len(), "one share per layer");
        for (books, taken) in self.layers.iter_mut().zip(taken) {
            books.shoot(
                &self.discretization,
                &self.element_albedo,
                patch_index,
                taken,
                form_factors,
            );
        }
    }

    /// Layer `layer`'s solution: its radiosity and irradiance, the shots and books of the
    /// whole, and no ambient term (a layer is read converged).
    pub fn layer_solution(&self, layer: usize, stop: StopReason) -> Solution {
        let books = &self.layers[layer];
        Solution {
            radiosity: books.radiosity.clone(),
            irradiance: books.irradiance.clone(),
            direct_irradiance: books.direct_irradiance.clone(),
            ambient: vec![DVec3::ZERO; books.radiosity.len()],
            shots: self.shots,
            stop,
            energy: self.energy,
        }
    }
}
