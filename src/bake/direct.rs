//! Exact direct light at any point of a surface: what texels, elements and probes add before
//! (and instead of) shooting it through the dome.
//!
//! E_direct = Σ π L_e F_point→patch · V over the emitting patches — Lambert's formula (the
//! unoccluded point-to-polygon form factor, [`point_to_polygon_form_factor`]) times the patch's
//! visible share V — plus each punctual light's [`PunctualLight::irradiance`] times one shadow
//! ray. V is the kernel-weighted share of shadow-ray targets on the patch the point sees
//! ([`DirectLight::at`]), taken again over [`PENUMBRA_REFINEMENT`] × as many targets where the
//! first ones disagree (a penumbra). Shadows are therefore as sharp as the texels, whatever the
//! element size.
//!
//! Data flow: the scene's emitting patches and punctual lights, and the surfaces' BVH →
//! [`DirectLight`] → per point, [`DirectIrradiance`] split by source (the bake's `indirect` mode
//! leaves the punctual lights' part to Bevy's realtime lights).
//!
//! Limits: emitting patches are never refined, so a large emitter's targets are spread over it
//! at `visibility_points` per patch; scenes with many emitting patches get fewer targets per
//! patch so a point costs at most about 4 × `visibility_points` rays.

use glam::DVec3;

use crate::core::formfactor::ReceiverSet;
use crate::core::geometry::{Placement, point_to_polygon_form_factor, stratified_points};
use crate::core::lights::{PunctualLight, ShadowTarget};
use crate::core::patches::Discretization;
use crate::core::scene::Scene;

/// Exact direct irradiance at points: emitting patches (Lambert × shadow-ray visibility) and
/// punctual lights (one shadow ray each).
///
/// Layers ([`super::layers`]): each emitting surface and punctual light belongs to one layer
/// ([`Self::assign_layers`], all to layer 0 until then), and [`Self::only_layer`] is a view that
/// adds up one layer's sources only. Every choice a point's light depends on (the penumbra pass
/// of an emitter, the emitter a sampled estimate draws) is made per source or from all of them,
/// never from the layer, so the layers' views sum to the whole at every point.
#[derive(Clone)]
pub struct DirectLight<'a> {
    emitters: Vec<Emitter>,
    /// The emitting surfaces, each with its patches' indices in `emitters`: a sampled estimate
    /// ([`Self::at_sampled`]) weighs whole surfaces, one Lambert formula each.
    emitting_surfaces: Vec<EmittingSurface>,
    lights: &'a [PunctualLight],
    /// Per punctual light, its layer.
    light_layers: Vec<u32>,
    /// The one layer this view adds up; `None`: all of them.
    only: Option<u32>,
    receivers: &'a ReceiverSet,
}

#[derive(Clone)]
struct Emitter {
    vertices: Vec<DVec3>,
    /// Unit normal of the emitting side.
    normal: DVec3,
    radiance: DVec3,
    surface: u32,
    layer: u32,
    /// Shadow-ray targets: stratum centroids and their area shares (of this patch).
    samples: Vec<(DVec3, f64)>,
    /// The patch's area over the largest of its surface's patches: what turns its targets'
    /// shares into shares of the surface ([`DirectLight::at_sampled`]), exactly 1 where the
    /// surface is one patch.
    area_share: f64,
    /// The denser targets of points in a penumbra.
    penumbra_samples: Vec<(DVec3, f64)>,
}

impl Emitter {
    /// A target's weight in the visible share: its area `area` × the point-to-area kernel
    /// cosθ cosθ_e / r² at `q` (up to the 1/π both sides share), seen from `point` with unit
    /// `normal`; 0 behind either plane, and where the point lies on the target (NaN).
    fn kernel(&self, point: DVec3, normal: DVec3, q: DVec3, area: f64) -> f64 {
        let to = q - point;
        let r2 = to.length_squared();
        let k = area * normal.dot(to).max(0.0) * self.normal.dot(-to).max(0.0) / (r2 * r2);
        if k.is_nan() { 0.0 } else { k }
    }
}

/// An emitting surface: its polygon (the union of its patches), its radiance and its patches.
#[derive(Clone)]
struct EmittingSurface {
    vertices: Vec<DVec3>,
    radiance: DVec3,
    surface: u32,
    layer: u32,
    emitters: Vec<usize>,
}

/// How many times more shadow-ray targets a point in a penumbra uses (see [`DirectLight::at`]).
pub const PENUMBRA_REFINEMENT: usize = 16;

/// Direct irradiance at a point, split by source.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DirectIrradiance {
    /// From emitting surfaces.
    pub emitters: DVec3,
    /// From punctual lights.
    pub lights: DVec3,
}

impl<'a> DirectLight<'a> {
    /// `visibility_points` shadow-ray targets per emitting patch when there are few of them;
    /// scenes with many emitting patches get fewer per patch (at least one) so a point never
    /// costs more than about 4 × `visibility_points` rays.
    pub fn new(
        scene: &Scene,
        discretization: &Discretization,
        lights: &'a [PunctualLight],
        receivers: &'a ReceiverSet,
        visibility_points: usize,
    ) -> Self {
        let emitting: Vec<_> = discretization
            .patches
            .iter()
            .filter(|p| scene.surfaces[p.surface as usize].emission != DVec3::ZERO)
            .collect();
        let per_patch = if emitting.len() <= 4 {
            visibility_points
        } else {
            (4 * visibility_points / emitting.len()).max(1)
        };
        let emitters = emitting
            .into_iter()
            .zip(0u64..)
            .map(|(p, index)| Emitter {
                area_share: p.area,
                vertices: p.vertices.clone(),
                normal: scene.surfaces[p.surface as usize].normal(),
                radiance: scene.surfaces[p.surface as usize].emission,
                surface: p.surface,
                layer: 0,
                // Jittered within their strata (with a fixed seed: the same targets for every
                // point): on a regular grid a blocker's edge parallel to its rows would uncover
                // a whole row at a time, so a penumbra would fall in √N steps instead of N.
                samples: stratified_points(&p.vertices, per_patch, Placement::Jittered(index))
                    .into_iter()
                    .map(|w| (w.position, w.weight))
                    .collect(),
                penumbra_samples: stratified_points(
                    &p.vertices,
                    per_patch * PENUMBRA_REFINEMENT,
                    Placement::Jittered(!index),
                )
                .into_iter()
                .map(|w| (w.position, w.weight))
                .collect(),
            })
            .collect::<Vec<Emitter>>();
        // In the order of their first patch: deterministic.
        let mut emitting_surfaces: Vec<EmittingSurface> = Vec::new();
        let mut group_of: std::collections::HashMap<u32, usize> = Default::default();
        for (index, emitter) in emitters.iter().enumerate() {
            let group = *group_of.entry(emitter.surface).or_insert_with(|| {
                let surface = &scene.surfaces[emitter.surface as usize];
                emitting_surfaces.push(EmittingSurface {
                    vertices: surface.vertices.clone(),
                    radiance: surface.emission,
                    surface: emitter.surface,
                    layer: 0,
                    emitters: Vec::new(),
                });
                emitting_surfaces.len() - 1
            });
            emitting_surfaces[group].emitters.push(index);
        }
        let mut emitters = emitters;
        for group in &emitting_surfaces {
            let largest = group
                .emitters
                .iter()
                .map(|&e| emitters[e].area_share)
                .fold(0.0f64, f64::max);
            for &e in &group.emitters {
                let area = emitters[e].area_share;
                emitters[e].area_share = if largest > 0.0 { area / largest } else { 1.0 };
            }
        }
        Self {
            emitters,
            emitting_surfaces,
            light_layers: vec![0; lights.len()],
            lights,
            only: None,
            receivers,
        }
    }

    /// Puts each emitting surface in the layer `surface_layer` gives it and each punctual light
    /// in `light_layers`'s (one per light, in order).
    pub fn assign_layers(&mut self, surface_layer: &dyn Fn(u32) -> u32, light_layers: Vec<u32>) {
        assert_eq!(light_layers.len(), self.lights.len(), "one layer per light");
        for emitter in &mut self.emitters {
            emitter.layer = surface_layer(emitter.surface);
        }
        for surface in &mut self.emitting_surfaces {
            surface.layer = surface_layer(surface.surface);
        }
        self.light_layers = light_layers;
    }

    /// A view of this direct light that adds up `layer`'s sources only (see the type's docs).
    pub fn only_layer(&self, layer: u32) -> DirectLight<'a> {
        DirectLight {
            only: Some(layer),
            ..self.clone()
        }
    }

    /// Whether this view adds up a source of `layer`.
    fn counts(&self, layer: u32) -> bool {
        self.only.is_none_or(|only| only == layer)
    }

    /// Shadow rays [`Self::at_sampled`] casts at a point: one for the emitting surfaces (where
    /// there are any) and one per punctual light.
    pub fn sampled_shadow_rays(&self) -> usize {
        usize::from(!self.emitting_surfaces.is_empty()) + self.lights.len()
    }

    /// Direct irradiance at `point` (unit `normal`) on `surface`.
    pub fn at(&self, point: DVec3, normal: DVec3, surface: u32) -> DirectIrradiance {
        let mut out = DirectIrradiance {
            emitters: DVec3::ZERO,
            lights: self.punctual(point, normal, surface),
        };
        for emitter in &self.emitters {
            if emitter.surface == surface || !self.counts(emitter.layer) {
                continue;
            }
            let f = point_to_polygon_form_factor(point, normal, &emitter.vertices);
            if f <= 0.0 {
                continue;
            }
            // E = π L F_vis, F_vis = F_dA→A × V, with V the visible share of the point-to-area
            // kernel k(q) = cosθ cosθ_e / (π r²) over the emitter (F_vis = ∫ V k dA, the
            // visibility-weighted point-to-area form factor). Each target q_i stands for its
            // stratum's area a_i, so V ≈ Σ_seen a_i k(q_i) / Σ a_i k(q_i): the kernel's weight
            // decides what a blocked target takes away, not its count — a blocker over the near
            // part of a panel shadows more than one over the far part. Targets behind the receiver's plane have
            // k = 0 (F already leaves that part out): a panel that the plane of a block's face
            // cuts in two lights the face from its front half only.
            let visible_share = |targets: &[(DVec3, f64)]| {
                let (mut seen, mut total, mut blocked) = (0.0, 0.0, false);
                for &(q, area) in targets {
                    let k = emitter.kernel(point, normal, q, area);
                    if k <= 0.0 {
                        continue;
                    }
                    total += k;
                    if self.receivers.occluded(
                        point,
                        q - point,
                        1.0,
                        [Some(surface), Some(emitter.surface)],
                    ) {
                        blocked = true;
                    } else {
                        seen += k;
                    }
                }
                (seen, total, blocked)
            };
            let (mut seen, mut total, blocked) = visible_share(&emitter.samples);
            // In a penumbra (some targets seen, some not) the share is resolved with
            // PENUMBRA_REFINEMENT × as many targets: with 16 a soft shadow would fall in 16
            // steps. Only penumbra points pay for it.
            if blocked && seen > 0.0 {
                (seen, total, _) = visible_share(&emitter.penumbra_samples);
            }
            let visible = if total > 0.0 {
                seen / total
            } else {
                // F > 0 but no target in front (a grazing point): the unweighted share.
                let seen = emitter
                    .samples
                    .iter()
                    .filter(|(q, _)| {
                        !self.receivers.occluded(
                            point,
                            *q - point,
                            1.0,
                            [Some(surface), Some(emitter.surface)],
                        )
                    })
                    .count();
                seen as f64 / emitter.samples.len() as f64
            };
            // E = L ∫ cosθ dω = π L F_dA→A (Lambert; F from the exact polygon formula).
            out.emitters += emitter.radiance * (std::f64::consts::PI * f * visible);
        }
        out
    }

    /// [`Self::at`] from one shadow ray for all the emitters, for points whose light is
    /// averaged over many others (a final gather's hits): an unbiased estimate of it without
    /// its penumbra pass, exact where emitters of one colour are all wholly seen or all wholly
    /// hidden. With `pick` two uniform numbers in [0, 1): an emitting surface e is drawn with
    /// probability p_e = w_e / Σ w, w_e the channel sum of its unshadowed irradiance
    /// E_e = π L_e F_e (Lambert's exact polygon F, once per surface: the formula is additive
    /// over its patches, so a hit costs one evaluation per emitting surface, not per patch);
    /// one of its patches' targets q_i with probability k_i / Σ k (k_i its share of the
    /// point-to-area kernel, as [`Self::at`] weighs them, over the whole surface); and
    /// E ≈ E_e / p_e × V(q_i). Its mean over the picks is Σ_e E_e Σ_i (k_i / Σ k) V(q_i): each
    /// surface's light times the kernel-weighted visible share of its first targets (16 while
    /// there are at most four emitting patches). That is [`Self::at`]'s light without its
    /// penumbra pass where the surface is one patch; over several patches `at` weighs each
    /// patch's share by its exact Lambert value, this by its targets' kernel, which agree as
    /// the targets resolve the kernel. Emitters of one colour give Σ_e E_e exactly where the
    /// drawn target is seen. Punctual lights are tested as in [`Self::at`], one ray each.
    pub fn at_sampled(
        &self,
        point: DVec3,
        normal: DVec3,
        surface: u32,
        pick: [f64; 2],
    ) -> DirectIrradiance {
        let mut out = DirectIrradiance {
            emitters: DVec3::ZERO,
            lights: self.punctual(point, normal, surface),
        };
        // The surfaces' exact unshadowed light: the Lambert formula is additive over a
        // partition, so one evaluation per surface is its patches' sum.
        let unshadowed: Vec<(usize, DVec3)> = self
            .emitting_surfaces
            .iter()
            .enumerate()
            .filter(|(_, emitting)| emitting.surface != surface)
            .filter_map(|(index, emitting)| {
                let f = point_to_polygon_form_factor(point, normal, &emitting.vertices);
                let e = emitting.radiance * (std::f64::consts::PI * f);
                (f > 0.0 && e.element_sum() > 0.0).then_some((index, e))
            })
            .collect();
        let total: f64 = unshadowed.iter().map(|(_, e)| e.element_sum()).sum();
        let Some((index, e)) = pick_by_weight(
            unshadowed.iter().map(|(_, e)| e.element_sum()),
            pick[0] * total,
        )
        .map(|k| unshadowed[k]) else {
            return out;
        };
        let emitting = &self.emitting_surfaces[index];
        // Drawn from all the layers' emitters: the layers' estimates then sum to the whole's.
        if !self.counts(emitting.layer) {
            return out;
        }
        let targets: Vec<(DVec3, f64)> = emitting
            .emitters
            .iter()
            .flat_map(|&e| {
                let emitter = &self.emitters[e];
                // A target's share of its patch, made a share of the surface.
                emitter.samples.iter().map(move |&(q, share)| {
                    (
                        q,
                        emitter.kernel(point, normal, q, share * emitter.area_share),
                    )
                })
            })
            .collect();
        let kernel_total: f64 = targets.iter().map(|t| t.1).sum();
        // F > 0 but no target in front (a grazing point): the targets weigh alike, as in
        // [`Self::at`].
        let target = if kernel_total > 0.0 {
            pick_by_weight(targets.iter().map(|t| t.1), pick[1] * kernel_total).unwrap_or(0)
        } else {
            ((pick[1] * targets.len() as f64) as usize).min(targets.len().saturating_sub(1))
        };
        let Some(&(q, _)) = targets.get(target) else {
            return out;
        };
        if !self.receivers.occluded(
            point,
            q - point,
            1.0,
            [Some(surface), Some(emitting.surface)],
        ) {
            out.emitters = e * (total / e.element_sum());
        }
        out
    }

    /// The punctual lights' irradiance at `point` (unit `normal`) on `surface`: Bevy's
    /// falloffs, one shadow ray each.
    fn punctual(&self, point: DVec3, normal: DVec3, surface: u32) -> DVec3 {
        let mut sum = DVec3::ZERO;
        for (light, layer) in self.lights.iter().zip(&self.light_layers) {
            if !self.counts(*layer) {
                continue;
            }
            let Some((e, target)) = light.irradiance(point, normal) else {
                continue;
            };
            let (direction, t_max) = match target {
                ShadowTarget::Point(q) => (q - point, 1.0),
                ShadowTarget::Direction(d) => (d, f64::INFINITY),
            };
            if !self
                .receivers
                .occluded(point, direction, t_max, [Some(surface), None])
            {
                sum += e;
            }
        }
        sum
    }
}

/// The index of the weight whose running sum first passes `at` (in [0, Σ weights)); the last
/// positive one where rounding leaves `at` past the sum; none if all are 0.
fn pick_by_weight(weights: impl Iterator<Item = f64>, at: f64) -> Option<usize> {
    let mut rest = at;
    let mut last = None;
    for (index, w) in weights.enumerate() {
        if w <= 0.0 {
            continue;
        }
        if rest < w {
            return Some(index);
        }
        rest -= w;
        last = Some(index);
    }
    last
}

/// Points a partly sealed element or one a shadow's outline crosses averages its direct light
/// over (an 8 × 8 grid): four points misjudge a sealed share or a penumbra by up to a quarter of
/// the element, and where the elements carry direct light the lightmap shows that error.
const FINE_DIRECT_POINTS: usize = 64;

/// The direct light an element carries when the lightmap shows it (`DirectLighting::Elements`):
/// its mean over the element, the sealed part dark, as `(emitters, lights)`. `at` is the direct
/// light at a point, `sealed_fraction` the element's ([`crate::core::sealing::sealed_fraction`]).
///
/// The field shows value / (1 − f) on the open part, so the value is (1 − f) × the mean over
/// the open part, both from the same f: with f taken from 4 points instead, an element a
/// block's outline crosses came out up to a third too bright or too dark. `coarse_points`
/// stratified points decide where light is even; where they differ by more than a tenth of the
/// largest, or the element is partly sealed, [`FINE_DIRECT_POINTS`] do, the sealed ones left
/// out.
pub(super) fn element_direct_mean(
    vertices: &[DVec3],
    coarse_points: usize,
    sealed_fraction: f64,
    at: &dyn Fn(DVec3) -> (DVec3, DVec3),
    is_sealed: &dyn Fn(DVec3) -> bool,
) -> (DVec3, DVec3) {
    let open = (1.0 - sealed_fraction).clamp(0.0, 1.0);
    if open <= 0.0 {
        return (DVec3::ZERO, DVec3::ZERO);
    }
    let partly_sealed = sealed_fraction > 1e-9;
    let mean = |points: &[(f64, (DVec3, DVec3))]| {
        let weight: f64 = points.iter().map(|(w, _)| w).sum();
        let sum = points.iter().fold((DVec3::ZERO, DVec3::ZERO), |s, (w, v)| {
            (s.0 + v.0 * *w, s.1 + v.1 * *w)
        });
        (weight > 0.0).then(|| (sum.0 / weight, sum.1 / weight))
    };
    let coarse_at = stratified_points(vertices, coarse_points, Placement::Centroid);
    let coarse: Vec<(f64, (DVec3, DVec3))> = coarse_at
        .iter()
        .map(|w| (w.weight, at(w.position)))
        .collect();
    let level: Vec<f64> = coarse
        .iter()
        .map(|(_, (e, l))| (*e + *l).element_sum())
        .collect();
    let (low, high) = level
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
    if !partly_sealed && high - low <= 0.1 * high {
        return mean(&coarse).unwrap_or_default();
    }
    let fine: Vec<(f64, (DVec3, DVec3))> =
        stratified_points(vertices, FINE_DIRECT_POINTS, Placement::Centroid)
            .iter()
            .filter(|w| !partly_sealed || !is_sealed(w.position))
            .map(|w| (w.weight, at(w.position)))
            .collect();
    // No fine point open (a sliver of open part): the coarse open points, else nothing.
    let open_mean = mean(&fine).or_else(|| {
        let open_coarse: Vec<_> = coarse_at
            .iter()
            .zip(&coarse)
            .filter(|(w, _)| !is_sealed(w.position))
            .map(|(_, c)| *c)
            .collect();
        mean(&open_coarse)
    });
    open_mean.map_or((DVec3::ZERO, DVec3::ZERO), |(e, l)| (e * open, l * open))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::patches::SubdivisionSettings;
    use crate::core::scene::Surface;
    use std::sync::atomic::{AtomicUsize, Ordering};

    fn quad(a: DVec3, u: DVec3, v: DVec3) -> Vec<DVec3> {
        vec![a, a + u, a + u + v, a + v]
    }
    const SQUARE: [DVec3; 4] = [
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(1.0, 0.0, 0.0),
        DVec3::new(1.0, 1.0, 0.0),
        DVec3::new(0.0, 1.0, 0.0),
    ];

    #[test]
    fn a_partly_sealed_element_carries_its_open_parts_light_times_the_open_fraction() {
        // x < 0.3 sealed (a block's foot), even light E = 1 elsewhere: the field shows
        // value / (1 − f), which must be E. Four points would find two of them sealed and give
        // 0.5 / 0.7 = 0.71 E.
        let light = DVec3::new(1.0, 2.0, 3.0);
        let at = |p: DVec3| (if p.x < 0.3 { DVec3::ZERO } else { light }, DVec3::ZERO);
        let (emitters, lights) = element_direct_mean(&SQUARE, 4, 0.3, &at, &|p| p.x < 0.3);
        assert!(
            (emitters / 0.7 - light).abs().max_element() < 1e-12,
            "{emitters}"
        );
        assert_eq!(lights, DVec3::ZERO);
        // Wholly sealed: nothing, whatever `at` says.
        let (emitters, _) = element_direct_mean(&SQUARE, 4, 1.0, &|_| (light, light), &|_| true);
        assert_eq!(emitters, DVec3::ZERO);
    }

    #[test]
    fn a_penumbra_is_averaged_finely_and_even_light_from_the_coarse_points() {
        let calls = AtomicUsize::new(0);
        let count = |value: DVec3| {
            calls.fetch_add(1, Ordering::Relaxed);
            (value, DVec3::ZERO)
        };
        // A shadow's outline at x = 0.3 (lit beyond): the mean is 0.7 to within half a column of
        // the 8 × 8 grid (0.3 falls between the columns at 0.1875 and 0.3125; 0.75 here).
        let (mean, _) = element_direct_mean(
            &SQUARE,
            4,
            0.0,
            &|p| count(DVec3::splat(if p.x < 0.3 { 0.0 } else { 1.0 })),
            &|_| unreachable!("nothing is sealed"),
        );
        assert!((mean.x - 0.7).abs() <= 1.0 / 16.0, "{mean}");
        assert_eq!(calls.swap(0, Ordering::Relaxed), 4 + FINE_DIRECT_POINTS);
        // Light that varies by less than a tenth across the element: the four points serve, and
        // a linear ramp's mean is exact on them.
        let (mean, _) = element_direct_mean(
            &SQUARE,
            4,
            0.0,
            &|p| count(DVec3::splat(1.0 + 0.05 * p.x)),
            &|_| unreachable!("nothing is sealed"),
        );
        assert!((mean.x - 1.025).abs() < 1e-12, "{mean}");
        assert_eq!(calls.load(Ordering::Relaxed), 4);
    }

    /// A 4 m floor (z = 0, facing up) under a 1 m panel at z = 2 (facing down) emitting
    /// `emission`, and `third` between them, cut into patches of `patch_size`, one element each.
    fn floor_under_panel(
        emission: DVec3,
        third: Surface,
        patch_size: f64,
    ) -> (Scene, Discretization, ReceiverSet) {
        let grey = DVec3::splat(0.5);
        let scene = Scene::new(vec![
            Surface::new(
                "floor",
                quad(DVec3::new(-2.0, -2.0, 0.0), 4.0 * DVec3::X, 4.0 * DVec3::Y),
                grey,
                DVec3::ZERO,
            ),
            Surface::new(
                "panel",
                quad(DVec3::new(-0.5, -0.5, 2.0), DVec3::Y, DVec3::X),
                grey,
                emission,
            ),
            third,
        ]);
        scene.validate().expect("a valid scene");
        let d = Discretization::uniform(
            &scene,
            &SubdivisionSettings {
                patch_size: Some(patch_size),
                elements_per_patch_edge: 1,
                ..SubdivisionSettings::default()
            },
        )
        .expect("valid");
        let geometry = ReceiverSet::from_elements(&d.elements);
        (scene, d, geometry)
    }

    /// [`floor_under_panel`] with a blocker at z = 1 over x < 0 (facing down), so that the
    /// floor's origin sees the panel's half x > 0 and a point at x = 2.5 all of it.
    fn half_shadowed_floor(patch_size: f64) -> (Scene, Discretization, ReceiverSet) {
        let blocker = Surface::new(
            "blocker",
            quad(DVec3::new(-3.0, -3.0, 1.0), 6.0 * DVec3::Y, 3.0 * DVec3::X),
            DVec3::splat(0.5),
            DVec3::ZERO,
        );
        floor_under_panel(DVec3::new(3.0, 2.0, 1.0), blocker, patch_size)
    }

    #[test]
    fn sampled_direct_light_is_exact_where_every_emitter_is_seen() {
        // Four emitting patches of one colour, all in view: whatever the picks, one shadow ray
        // gives the sum of their unshadowed light, Σ π L F, as the full test does.
        let (scene, d, geometry) = half_shadowed_floor(0.5);
        let direct = DirectLight::new(&scene, &d, &[], &geometry, 16);
        assert_eq!(direct.emitters.len(), 4);
        let (point, normal) = (DVec3::new(2.5, 0.3, 0.0), DVec3::Z);
        let full = direct.at(point, normal, 0).emitters;
        let panel = &scene.surfaces[1].vertices;
        let exact = std::f64::consts::PI * point_to_polygon_form_factor(point, normal, panel);
        assert!((full - exact * DVec3::new(3.0, 2.0, 1.0)).length() < 1e-9 * full.length());
        for pick in [[0.0, 0.0], [0.3, 0.9], [0.74, 0.2], [0.999_999, 0.5]] {
            let sampled = direct.at_sampled(point, normal, 0, pick).emitters;
            assert!(
                (sampled - full).length() < 1e-12 * full.length(),
                "{pick:?}: {sampled} against {full}"
            );
        }
    }

    #[test]
    fn sampled_direct_light_averages_to_the_targets_visible_share_in_a_penumbra() {
        // One emitting patch, half of it hidden from the floor's origin. Each pick reads the
        // panel as lit or dark; over a fine grid of picks the mean is the targets' visible
        // share of the kernel, Σ_seen k_i / Σ k_i (targets with x > 0), times π L F — about
        // half, as the full test's 256 penumbra targets find.
        let (scene, d, geometry) = half_shadowed_floor(2.0);
        let direct = DirectLight::new(&scene, &d, &[], &geometry, 16);
        assert_eq!(direct.emitters.len(), 1);
        let (point, normal) = (DVec3::ZERO, DVec3::Z);
        let emitter = &direct.emitters[0];
        let kernel = |(q, area): &(DVec3, f64)| {
            let to = *q - point;
            area * normal.dot(to) * emitter.normal.dot(-to) / to.length_squared().powi(2)
        };
        let total: f64 = emitter.samples.iter().map(kernel).sum();
        let seen: f64 = emitter
            .samples
            .iter()
            .filter(|(q, _)| q.x > 0.0)
            .map(kernel)
            .sum();
        let panel = &scene.surfaces[1].vertices;
        let unshadowed = std::f64::consts::PI
            * point_to_polygon_form_factor(point, normal, panel)
            * DVec3::new(3.0, 2.0, 1.0);
        let expected = unshadowed * (seen / total);
        let n = 512;
        let mean = (0..n)
            .map(|i| {
                let pick = [0.5, (i as f64 + 0.5) / n as f64];
                direct.at_sampled(point, normal, 0, pick).emitters
            })
            .sum::<DVec3>()
            / n as f64;
        assert!(
            (mean - expected).length() < 2e-3 * expected.length(),
            "{mean} against {expected}"
        );
        let resolved = direct.at(point, normal, 0).emitters;
        assert!(
            (resolved - 0.5 * unshadowed).length() < 0.02 * resolved.length(),
            "{resolved} against half of {unshadowed}"
        );
        assert!((mean - 0.5 * unshadowed).length() < 0.1 * mean.length());
        // A single pick is one of the two: lit or dark.
        for i in 0..16 {
            let e = direct
                .at_sampled(point, normal, 0, [0.5, (i as f64 + 0.5) / 16.0])
                .emitters;
            assert!(e == DVec3::ZERO || (e - unshadowed).length() < 1e-12 * unshadowed.length());
        }
    }

    #[test]
    fn sampled_direct_light_weighs_unequal_patches_by_their_area() {
        // A fin standing on the panel cuts it into patches of 85% and 15% of its area and
        // shadows the small one from the floor's origin: the sampled light's mean must be the
        // large patch's light, as the full test finds, not the mean of two patches weighed alike.
        let fin = Surface::new(
            "fin",
            quad(DVec3::new(0.35, -1.0, 1.0), 2.0 * DVec3::Y, DVec3::Z),
            DVec3::splat(0.5),
            DVec3::ZERO,
        );
        let (scene, d, geometry) = floor_under_panel(DVec3::ONE, fin, 2.0);
        let direct = DirectLight::new(&scene, &d, &[], &geometry, 16);
        assert_eq!(direct.emitters.len(), 2, "the panel cut at the fin's foot");
        let (point, normal) = (DVec3::ZERO, DVec3::Z);
        let resolved = direct.at(point, normal, 0).emitters.x;
        let n = 1024;
        let mean = (0..n)
            .map(|i| {
                let pick = [0.5, (i as f64 + 0.5) / n as f64];
                direct.at_sampled(point, normal, 0, pick).emitters.x
            })
            .sum::<f64>()
            / n as f64;
        let unshadowed = std::f64::consts::PI
            * point_to_polygon_form_factor(point, normal, &scene.surfaces[1].vertices);
        assert!(resolved < 0.95 * unshadowed && resolved > 0.7 * unshadowed);
        assert!(
            (mean / resolved - 1.0).abs() < 0.02,
            "{mean} against the resolved {resolved} (unshadowed {unshadowed})"
        );
    }

    #[test]
    fn an_emitter_cut_by_the_receivers_plane_lights_it_from_its_front_part() {
        // A unit block (outward faces) under a ceiling panel that the plane of its face x = 0
        // cuts in two. A point high on that face sees the panel's half at x < 0 unoccluded; the
        // half behind the plane is below its horizon (F counts none of it). Its shadow rays,
        // through the block, must not count: E = π L F exactly, not about half of it.
        let grey = DVec3::splat(0.5);
        let mut surfaces: Vec<Surface> = crate::scenes::room::closed_box(1.0, grey, DVec3::ZERO)
            .surfaces
            .into_iter()
            .map(|mut s| {
                s.vertices.reverse();
                s
            })
            .collect();
        let panel = vec![
            DVec3::new(-0.5, 0.25, 1.5),
            DVec3::new(-0.5, 0.75, 1.5),
            DVec3::new(0.5, 0.75, 1.5),
            DVec3::new(0.5, 0.25, 1.5),
        ];
        surfaces.push(Surface::new("panel", panel.clone(), grey, DVec3::ONE));
        let scene = Scene::new(surfaces);
        scene.validate().expect("a valid scene");
        let d = Discretization::uniform(
            &scene,
            &SubdivisionSettings {
                patch_size: Some(2.0),
                elements_per_patch_edge: 1,
                ..SubdivisionSettings::default()
            },
        )
        .expect("valid");
        let geometry = ReceiverSet::from_elements(&d.elements);
        let direct = DirectLight::new(&scene, &d, &[], &geometry, 64);
        let face = scene
            .surfaces
            .iter()
            .position(|s| s.name == "left")
            .expect("the face x = 0");
        let normal = scene.surfaces[face].normal();
        assert!((normal + DVec3::X).length() < 1e-12, "faces −x: {normal:?}");
        let point = DVec3::new(0.0, 0.5, 0.9);
        let exact = std::f64::consts::PI * point_to_polygon_form_factor(point, normal, &panel);
        let e = direct.at(point, normal, face as u32).emitters;
        assert!(exact > 0.0);
        assert!((e.x - exact).abs() < 1e-9 * exact, "{} vs {exact}", e.x);
    }
}
