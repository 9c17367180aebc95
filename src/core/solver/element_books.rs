//! The solver's books of light per element and per patch ([`ElementBooks`]), kept once for
//! the whole solve and once per light layer ([`super::layers`]), with the updates both share:
//! light received from a source, emission taken out, a shot distributed.

use glam::DVec3;

#[cfg(doc)]
use super::Solver;
use crate::core::formfactor::SparseFormFactors;
use crate::core::patches::Discretization;
use crate::core::scene::Scene;

/// A patch's unshot light as a shot takes it ([`ElementBooks::unshot_of`]).
#[derive(Clone, Debug)]
pub(super) struct Unshot {
    /// The patch's unshot radiosity ΔB_i.
    pub radiosity: DVec3,
    /// The part of it that is the patch's own emission.
    pub emitted: DVec3,
    /// Its elements' shares, in element order.
    pub elements: Vec<DVec3>,
}

/// The solver's books of light, element by element and patch by patch: the whole solve's, or
/// one layer's share of it ([`super::layers`]).
#[derive(Clone, Debug, Default)]
pub(super) struct ElementBooks {
    /// Element radiosity B_j (emitted + reflected), W/m² per channel.
    pub radiosity: Vec<DVec3>,
    /// Element irradiance H_j (incident power per area), W/m² per channel.
    pub irradiance: Vec<DVec3>,
    /// The part of H_j that came straight from emitters (their emitted, not reflected, power).
    pub direct_irradiance: Vec<DVec3>,
    /// Per element, its share of its patch's unshot radiosity: patch_unshot_p = Σ_{j∈p} ΔB_j
    /// A_j / A_p. A shot spreads the patch's power over its area as these are spread.
    pub element_unshot: Vec<DVec3>,
    pub patch_unshot: Vec<DVec3>,
    /// The part of each patch's unshot radiosity that is its own emission, not yet shot.
    pub patch_unshot_emitted: Vec<DVec3>,
}

impl ElementBooks {
    /// The books before any light is received: each element's and patch's own emission π L_e
    /// (emitters are Lambertian: B = π L) where `in_layer` holds its surface, nothing elsewhere.
    pub fn emitting(
        scene: &Scene,
        discretization: &Discretization,
        in_layer: &dyn Fn(u32) -> bool,
    ) -> Self {
        let pi = std::f64::consts::PI;
        let emitted = |surface: u32| {
            if in_layer(surface) {
                scene.surfaces[surface as usize].emission * pi
            } else {
                DVec3::ZERO
            }
        };
        let patch_unshot: Vec<DVec3> = discretization
            .patches
            .iter()
            .map(|p| emitted(p.surface))
            .collect();
        let elements = &discretization.elements;
        Self {
            radiosity: elements.iter().map(|e| emitted(e.surface)).collect(),
            irradiance: vec![DVec3::ZERO; elements.len()],
            direct_irradiance: vec![DVec3::ZERO; elements.len()],
            element_unshot: elements
                .iter()
                .map(|e| patch_unshot[e.patch as usize])
                .collect(),
            patch_unshot_emitted: patch_unshot.clone(),
            patch_unshot,
        }
    }

    /// Irradiance `e` received by element `j` of albedo `rho` straight from a source: received
    /// (H_j += E_j, counted as direct light) and reflected (ΔB_j += ρ_j E_j, into the element's
    /// patch's unshot radiosity).
    pub fn receive_direct_at(
        &mut self,
        discretization: &Discretization,
        j: usize,
        e: DVec3,
        rho: DVec3,
    ) {
        let element = &discretization.elements[j];
        self.irradiance[j] += e;
        self.direct_irradiance[j] += e;
        self.radiosity[j] += rho * e;
        self.element_unshot[j] += rho * e;
        let p = element.patch as usize;
        self.patch_unshot[p] += rho * e * (element.area / discretization.patches[p].area);
    }

    /// [`Self::receive_direct_at`] for every element with light in `per_element`.
    pub fn receive_direct(
        &mut self,
        discretization: &Discretization,
        albedo: &[DVec3],
        per_element: &[DVec3],
    ) {
        for (j, e) in per_element.iter().enumerate() {
            if *e != DVec3::ZERO {
                self.receive_direct_at(discretization, j, *e, albedo[j]);
            }
        }
    }

    /// Takes every patch's own emission out of the unshot radiosity (what exact direct light
    /// replaces, [`Solver::replace_emission_with`]); the power it held, Σ ΔB_own A, in patch
    /// order.
    pub fn take_emission(&mut self, discretization: &Discretization) -> DVec3 {
        let mut emitted = DVec3::ZERO;
        for (i, patch) in discretization.patches.iter().enumerate() {
            let own = std::mem::take(&mut self.patch_unshot_emitted[i]);
            emitted += own * patch.area;
            self.patch_unshot[i] -= own;
            let first = patch.first_element as usize;
            for unshot in &mut self.element_unshot[first..first + patch.element_count as usize] {
                *unshot -= own;
            }
        }
        emitted
    }

    /// What a shot of patch `patch_index` takes: its unshot radiosity now, the part of it that
    /// is its own emission, and its elements' shares.
    pub fn unshot_of(&self, discretization: &Discretization, patch_index: usize) -> Unshot {
        let patch = &discretization.patches[patch_index];
        let first = patch.first_element as usize;
        Unshot {
            radiosity: self.patch_unshot[patch_index],
            emitted: self.patch_unshot_emitted[patch_index],
            elements: self.element_unshot[first..first + patch.element_count as usize].to_vec(),
        }
    }

    /// A shot of `taken` (what [`ElementBooks::unshot_of`] read from patch `patch_index`)
    /// along `form_factors` (Cohen et al. 1988: ΔB_j += ρ_j ΔB_i F_ij A_i / A_j, and the part
    /// of it that is the patch's own emission counted as direct light); the power shot,
    /// ΔB_i A_i. `taken` leaves the patch's books: read just before, they are zero after; light
    /// the patch received since stays unshot, to go with a later shot whose form factors follow
    /// where on the patch it landed.
    pub fn shoot(
        &mut self,
        discretization: &Discretization,
        albedo: &[DVec3],
        patch_index: usize,
        taken: &Unshot,
        form_factors: &SparseFormFactors,
    ) -> DVec3 {
        let (elements, patches) = (&discretization.elements, &discretization.patches);
        let patch = &patches[patch_index];
        let (shot_radiosity, emitted) = (taken.radiosity, taken.emitted);
        self.patch_unshot[patch_index] -= shot_radiosity;
        self.patch_unshot_emitted[patch_index] -= emitted;
        let first = patch.first_element as usize;
        let members = &mut self.element_unshot[first..first + patch.element_count as usize];
        debug_assert_eq!(members.len(), taken.elements.len(), "a share per element");
        for (unshot, share) in members.iter_mut().zip(&taken.elements) {
            *unshot -= *share;
        }
        let shot_power = shot_radiosity * patch.area;
        // A layer whose light has not reached the patch has nothing to shoot.
        if shot_radiosity == DVec3::ZERO {
            return shot_power;
        }
        // Per channel, the share of this shot that is emission rather than reflected light.
        let emitted_share = (emitted / shot_radiosity).map(|x| {
            if x.is_finite() {
                x.clamp(0.0, 1.0)
            } else {
                0.0
            }
        });
        for (j, f) in form_factors.iter() {
            if f == 0.0 {
                continue;
            }
            let j = j as usize;
            let element = &elements[j];
            // Incident power on j: ΔB_i A_i F_ij; per unit area of j: ΔB_i F_ij A_i / A_j.
            let gained_irradiance = shot_power * f / element.area;
            let gained_radiosity = albedo[j] * gained_irradiance;
            self.irradiance[j] += gained_irradiance;
            self.direct_irradiance[j] += gained_irradiance * emitted_share;
            self.radiosity[j] += gained_radiosity;
            self.element_unshot[j] += gained_radiosity;
            let receiving_patch = element.patch as usize;
            self.patch_unshot[receiving_patch] +=
                gained_radiosity * (element.area / patches[receiving_patch].area);
        }
        shot_power
    }
}
