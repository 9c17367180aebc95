//! Speed against error, measured in one run: the sweep behind `radiosity bench`.
//!
//! Error: a suite of form-factor configurations (parallel, perpendicular, offset, angled, small and
//! distant, near-field, partially occluded). Each is shot from the same stratified points of its
//! `from` polygon by every method, and compared with a reference *at the same points* — Lambert's
//! exact formula where nothing occludes, many-ray Monte Carlo where something does — so that the
//! error measured is the hemisphere discretization's alone, not the quadrature over `from` that
//! every method shares. The suite's closed forms (Howell C-11, C-14) also check the references.
//!
//! Speed: the seconds of one shot (one shooting point) against every element of the bundled
//! Cornell box, the solver's inner step, timed by repetition in the same run for every setting.
//!
//! Equal error: for each method, log(seconds) is interpolated against log(RMS error) between the
//! measured settings; the time ratio at a target error is hemicube time over dome time there.

use glam::DVec3;
use serde::Serialize;
use std::time::Instant;

use bevy_radiosity::core::formfactor::area::{AreaSampling, area_form_factors};
use bevy_radiosity::core::formfactor::{
    DomeProjector, DomeSettings, DomeVisibility, HemicubeProjector, HemicubeSettings, Projector,
    RayCastProjector, RayCastSettings, Receiver, ReceiverSet, Shooter,
};
use bevy_radiosity::core::geometry::{
    Placement, newell, point_to_polygon_form_factor, stratified_points,
};
use bevy_radiosity::core::patches::{Discretization, SubdivisionSettings};

/// One configuration of the suite.
pub struct Configuration {
    pub name: &'static str,
    pub from: Vec<DVec3>,
    pub to: Vec<DVec3>,
    pub occluders: Vec<Vec<DVec3>>,
    /// Howell's closed form for the whole area-to-area value, where one exists.
    pub closed_form: Option<f64>,
    /// A receiver smaller than a dome cell or hemicube pixel: its error is hit-or-miss noise that
    /// would swamp every other configuration's, so it is reported on its own and kept out of the
    /// headline RMS.
    pub sub_resolution: bool,
}

fn rect_z(x0: f64, x1: f64, y0: f64, y1: f64, z: f64, up: bool) -> Vec<DVec3> {
    let v = vec![
        DVec3::new(x0, y0, z),
        DVec3::new(x1, y0, z),
        DVec3::new(x1, y1, z),
        DVec3::new(x0, y1, z),
    ];
    if up { v } else { v.into_iter().rev().collect() }
}

/// The suite: eight unoccluded configurations (one of them smaller than a cell) and one partially
/// occluded.
pub fn suite() -> Vec<Configuration> {
    use bevy_radiosity::core::formfactor::closed_form::{
        parallel_rectangles, perpendicular_rectangles_common_edge,
    };
    let unit = rect_z(0.0, 1.0, 0.0, 1.0, 0.0, true);
    let wall = |w: f64, h: f64| {
        vec![
            DVec3::ZERO,
            DVec3::new(0.0, 0.0, h),
            DVec3::new(w, 0.0, h),
            DVec3::new(w, 0.0, 0.0),
        ]
    };
    let tilted = {
        // A unit square above the floor, turned 45° about x and centred over (0.5, 1.5, 1).
        let (c, s) = (
            std::f64::consts::FRAC_1_SQRT_2,
            std::f64::consts::FRAC_1_SQRT_2,
        );
        let centre = DVec3::new(0.5, 1.5, 1.0);
        let u = DVec3::X * 0.5;
        let v = DVec3::new(0.0, -c, s) * 0.5;
        // Wound so its normal ∝ u × v = (0, −s, −c): facing down and towards the floor square.
        vec![
            centre - u - v,
            centre + u - v,
            centre + u + v,
            centre - u + v,
        ]
    };
    vec![
        Configuration {
            name: "parallel 1×1 at 1 (C-11)",
            from: unit.clone(),
            to: rect_z(0.0, 1.0, 0.0, 1.0, 1.0, false),
            occluders: vec![],
            closed_form: Some(parallel_rectangles(1.0, 1.0, 1.0)),
            sub_resolution: false,
        },
        Configuration {
            name: "parallel 2×1 at 0.5 (C-11)",
            from: rect_z(0.0, 2.0, 0.0, 1.0, 0.0, true),
            to: rect_z(0.0, 2.0, 0.0, 1.0, 0.5, false),
            occluders: vec![],
            closed_form: Some(parallel_rectangles(2.0, 1.0, 0.5)),
            sub_resolution: false,
        },
        Configuration {
            name: "near-field parallel at 0.1 (C-11)",
            from: unit.clone(),
            to: rect_z(0.0, 1.0, 0.0, 1.0, 0.1, false),
            occluders: vec![],
            closed_form: Some(parallel_rectangles(1.0, 1.0, 0.1)),
            sub_resolution: false,
        },
        Configuration {
            name: "perpendicular 1×1, common edge (C-14)",
            from: unit.clone(),
            to: wall(1.0, 1.0),
            occluders: vec![],
            closed_form: Some(perpendicular_rectangles_common_edge(1.0, 1.0, 1.0)),
            sub_resolution: false,
        },
        Configuration {
            name: "perpendicular 2 deep, 0.5 high (C-14)",
            from: rect_z(0.0, 1.0, 0.0, 2.0, 0.0, true),
            to: wall(1.0, 0.5),
            occluders: vec![],
            closed_form: Some(perpendicular_rectangles_common_edge(2.0, 0.5, 1.0)),
            sub_resolution: false,
        },
        Configuration {
            name: "parallel, offset by one side",
            from: unit.clone(),
            to: rect_z(1.0, 2.0, 0.0, 1.0, 1.0, false),
            occluders: vec![],
            closed_form: None,
            sub_resolution: false,
        },
        Configuration {
            name: "angled 45°",
            from: unit.clone(),
            to: tilted,
            occluders: vec![],
            closed_form: None,
            sub_resolution: false,
        },
        Configuration {
            name: "small (0.1) and distant (5)",
            from: unit.clone(),
            to: rect_z(2.0, 2.1, 1.0, 1.1, 5.0, false),
            occluders: vec![],
            closed_form: None,
            sub_resolution: true,
        },
        Configuration {
            name: "half occluded (Monte Carlo reference)",
            from: unit.clone(),
            to: rect_z(0.0, 1.0, 0.0, 1.0, 1.0, false),
            occluders: vec![rect_z(0.0, 0.5, -0.5, 1.5, 0.5, false)],
            closed_form: None,
            sub_resolution: false,
        },
    ]
}

impl Configuration {
    fn receivers(&self) -> ReceiverSet {
        let mut list = vec![Receiver::new(&self.to, 0, 1)];
        for (k, o) in self.occluders.iter().enumerate() {
            list.push(Receiver::new(o, 1 + k as u32, 2 + k as u32));
        }
        ReceiverSet::new(list)
    }

    /// The reference at the same stratified points the methods shoot from.
    fn reference(&self, points: usize) -> f64 {
        if self.occluders.is_empty() {
            let normal = newell(&self.from).normalize();
            stratified_points(&self.from, points, Placement::Centroid)
                .iter()
                .map(|p| p.weight * point_to_polygon_form_factor(p.position, normal, &self.to))
                .sum()
        } else {
            let rays = RayCastProjector::new(RayCastSettings { rays: 1 << 18 });
            self.value(&rays, points, 0xfeed)
        }
    }

    fn value(&self, projector: &dyn Projector, points: usize, seed: u64) -> f64 {
        let sampling = AreaSampling {
            points,
            near_field_points: 0,
            reciprocal_near_field: false,
        };
        area_form_factors(
            projector,
            &self.from,
            None,
            &self.receivers(),
            &sampling,
            Placement::Centroid,
            None,
            seed,
        )
        .0
        .get(0)
    }
}

/// One measured setting of one method.
#[derive(Clone, Debug, Serialize)]
pub struct Measurement {
    pub method: &'static str,
    /// Dome frequency, hemicube resolution or rays per point.
    pub setting: u32,
    /// Cells, pixels or rays per shot.
    pub resolution: usize,
    /// RMS over the suite (less the sub-resolution receiver) of each configuration's RMS relative
    /// error, and the largest of those.
    pub rms_error: f64,
    pub max_error: f64,
    /// The sub-resolution receiver's RMS relative error.
    pub sub_resolution_error: f64,
    /// Seconds of one shot against the Cornell box's elements, per workload.
    pub shot_seconds: Vec<f64>,
    /// Relative error per configuration, in suite order.
    pub errors: Vec<f64>,
}

/// What `radiosity bench` measures.
#[derive(Clone, Debug, Serialize)]
pub struct SpeedVsError {
    pub shooting_points: usize,
    pub repetitions: usize,
    /// Per workload: Cornell-box patch size and element count.
    pub workloads: Vec<(f64, usize)>,
    pub configurations: Vec<String>,
    /// Reference values, and Howell's closed form of the whole area value where it exists (a
    /// check of the quadrature, not used as the reference).
    pub references: Vec<f64>,
    pub closed_forms: Vec<Option<f64>>,
    pub measurements: Vec<Measurement>,
}

/// Settings to sweep.
pub struct Sweep {
    pub dome_frequencies: Vec<u32>,
    pub hemicube_resolutions: Vec<u32>,
    pub ray_counts: Vec<u32>,
    pub shooting_points: usize,
    /// Seeds per configuration (each a different set of dome rotations / ray directions).
    pub repetitions: usize,
    /// Minimum seconds of repeated shots per timing.
    pub timing_seconds: f64,
    /// Patch sizes (metres) of the Cornell-box workloads timed (elements: 2×2 a patch).
    pub workload_patch_sizes: Vec<f64>,
}

/// A timing workload: one shooting point from the light or the floor of the Cornell box against
/// all its elements.
struct Workload {
    patch_size: f64,
    receivers: ReceiverSet,
    shooters: [Shooter; 2],
}

impl Workload {
    fn cornell(scene: &bevy_radiosity::core::scene::Scene, patch_size: f64) -> Self {
        // Uncut at contacts: a fixed element mesh for comparing form-factor methods.
        let subdivision = SubdivisionSettings {
            patch_size: Some(patch_size),
            cut_at_contacts: false,
            ..Default::default()
        };
        let discretization =
            Discretization::uniform(scene, &subdivision).expect("the Cornell box is valid");
        let patch_of = |name: &str| {
            discretization
                .patches
                .iter()
                .find(|p| scene.surfaces[p.surface as usize].name == name)
                .expect("the Cornell box has a light and a floor")
        };
        let shooters = [patch_of("light"), patch_of("floor")].map(|p| Shooter {
            origin: bevy_radiosity::core::geometry::centroid(&p.vertices),
            normal: p.normal,
            surface: Some(p.surface),
            seed: 0,
        });
        Self {
            patch_size,
            receivers: ReceiverSet::from_elements(&discretization.elements),
            shooters,
        }
    }

    /// Mean seconds per shot over at least `seconds` of shots (and at least 4), alternating the
    /// two shooters and changing the seed every shot.
    fn seconds_per_shot(&self, projector: &dyn Projector, seconds: f64) -> f64 {
        let mut form_factors = vec![0.0; self.receivers.id_count()];
        let mut shots = 0u64;
        let start = Instant::now();
        while start.elapsed().as_secs_f64() < seconds || shots < 4 {
            let shooter = Shooter {
                seed: shots,
                ..self.shooters[(shots % 2) as usize]
            };
            form_factors.iter_mut().for_each(|f| *f = 0.0);
            projector.shoot(&shooter, &self.receivers, &mut form_factors);
            shots += 1;
        }
        start.elapsed().as_secs_f64() / shots as f64
    }
}

impl Default for Sweep {
    fn default() -> Self {
        Self {
            dome_frequencies: vec![4, 6, 8, 12, 16, 24, 32, 48, 64],
            hemicube_resolutions: vec![8, 16, 24, 32, 48, 64, 96, 128, 192, 256],
            ray_counts: vec![64, 256, 1024, 4096],
            shooting_points: 64,
            repetitions: 8,
            timing_seconds: 0.3,
            workload_patch_sizes: vec![0.25, 0.05, 0.0125],
        }
    }
}

/// Runs the sweep; `progress` is told each setting as it finishes.
pub fn measure(sweep: &Sweep, mut progress: impl FnMut(&Measurement)) -> SpeedVsError {
    let configurations = suite();
    let references: Vec<f64> = configurations
        .iter()
        .map(|c| c.reference(sweep.shooting_points))
        .collect();
    let scene = bevy_radiosity::scenes::cornell::cornell_box();
    let workloads: Vec<Workload> = sweep
        .workload_patch_sizes
        .iter()
        .map(|&size| Workload::cornell(&scene, size))
        .collect();

    let mut measurements = Vec::new();
    let mut run = |method: &'static str,
                   setting: u32,
                   resolution: usize,
                   projector: &dyn Projector| {
        // Per configuration, the RMS relative error over `repetitions` seeds: the expected error of
        // one evaluation, not the luck of one seed (a receiver smaller than a cell is hit or
        // missed, so single-seed errors jump about).
        let errors: Vec<f64> = configurations
            .iter()
            .zip(&references)
            .map(|(c, r)| {
                let squares: f64 = (0..sweep.repetitions)
                    .map(|k| {
                        ((c.value(projector, sweep.shooting_points, 17 + k as u64) - r) / r).powi(2)
                    })
                    .sum();
                (squares / sweep.repetitions as f64).sqrt()
            })
            .collect();
        let regular: Vec<f64> = errors
            .iter()
            .zip(&configurations)
            .filter(|(_, c)| !c.sub_resolution)
            .map(|(e, _)| *e)
            .collect();
        let rms_error = (regular.iter().map(|e| e * e).sum::<f64>() / regular.len() as f64).sqrt();
        let max_error = regular.iter().copied().fold(0.0, f64::max);
        let sub_resolution_error = errors
            .iter()
            .zip(&configurations)
            .filter(|(_, c)| c.sub_resolution)
            .map(|(e, _)| *e)
            .fold(0.0, f64::max);
        let shot_seconds: Vec<f64> = workloads
            .iter()
            .map(|w| w.seconds_per_shot(projector, sweep.timing_seconds))
            .collect();
        let m = Measurement {
            method,
            setting,
            resolution,
            rms_error,
            max_error,
            sub_resolution_error,
            shot_seconds,
            errors,
        };
        progress(&m);
        measurements.push(m);
    };
    for &frequency in &sweep.dome_frequencies {
        let dome = DomeProjector::new(DomeSettings {
            frequency,
            visibility: DomeVisibility::Project,
            ..Default::default()
        });
        run("dome", frequency, dome.cells_per_shot(), &dome);
    }
    for &frequency in &sweep.dome_frequencies {
        let dome = DomeProjector::new(DomeSettings {
            frequency,
            visibility: DomeVisibility::Trace,
            ..Default::default()
        });
        run("dome-traced", frequency, dome.cells_per_shot(), &dome);
    }
    for &resolution in &sweep.hemicube_resolutions {
        let cube = HemicubeProjector::new(HemicubeSettings {
            resolution,
            ..Default::default()
        });
        run("hemicube", resolution, cube.pixel_count(), &cube);
    }
    for &rays in &sweep.ray_counts {
        run(
            "raycast",
            rays,
            rays as usize,
            &RayCastProjector::new(RayCastSettings { rays }),
        );
    }
    SpeedVsError {
        shooting_points: sweep.shooting_points,
        repetitions: sweep.repetitions,
        workloads: workloads
            .iter()
            .map(|w| (w.patch_size, w.receivers.id_count()))
            .collect(),
        configurations: configurations.iter().map(|c| c.name.to_string()).collect(),
        references,
        closed_forms: configurations.iter().map(|c| c.closed_form).collect(),
        measurements,
    }
}
