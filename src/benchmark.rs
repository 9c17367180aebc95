//! Speed against error, measured in one run: the engine behind `radiosity bench`.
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

use crate::formfactor::area::{AreaSampling, area_form_factors};
use crate::formfactor::{
    DomeProjector, DomeSettings, DomeVisibility, HemicubeProjector, HemicubeSettings, Projector,
    RayCastProjector, RayCastSettings, Receiver, ReceiverSet, Shooter,
};
use crate::geometry::{Placement, newell, point_to_polygon_form_factor, stratified_points};
use crate::patches::{Discretization, SubdivisionSettings};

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
    use crate::formfactor::closed_form::{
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
        .0[0]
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
    fn cornell(scene: &crate::scene::Scene, patch_size: f64) -> Self {
        let subdivision = SubdivisionSettings {
            patch_size,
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
            origin: crate::geometry::centroid(&p.vertices),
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
    let scene = crate::cornell::cornell_box();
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

impl SpeedVsError {
    /// Seconds per shot `method` needs for RMS error `target`, interpolating log-log between the
    /// cheapest setting at or below the target and the cheapest above it; `None` outside the range.
    pub fn seconds_at_error(&self, method: &str, target: f64, workload: usize) -> Option<f64> {
        let mut points: Vec<(f64, f64)> = self
            .measurements
            .iter()
            .filter(|m| m.method == method && m.rms_error > 0.0)
            .map(|m| (m.rms_error.ln(), m.shot_seconds[workload].ln()))
            .collect();
        points.sort_by(|a, b| b.0.total_cmp(&a.0));
        let t = target.ln();
        // The first crossing from above the target to at or below it, in order of falling error.
        for pair in points.windows(2) {
            let ((e0, s0), (e1, s1)) = (pair[0], pair[1]);
            if e0 >= t && e1 <= t {
                let w = if e0 == e1 { 0.0 } else { (e0 - t) / (e0 - e1) };
                return Some((s0 + w * (s1 - s0)).exp());
            }
        }
        None
    }

    /// Hemicube seconds over `dome` ("dome" or "dome-traced") seconds at the same RMS error, on
    /// one workload.
    pub fn hemicube_over_dome(&self, dome: &str, target: f64, workload: usize) -> Option<f64> {
        Some(
            self.seconds_at_error("hemicube", target, workload)?
                / self.seconds_at_error(dome, target, workload)?,
        )
    }

    /// The error targets of the headline table.
    pub const TARGETS: [f64; 5] = [0.005, 0.002, 0.001, 0.0005, 0.0002];

    /// The report as Markdown; `command` is the line that reproduces it.
    pub fn markdown(&self, command: &str, machine: &str) -> String {
        let mut out = String::new();
        out.push_str("# Speed against error\n\n");
        out.push_str(&format!("Reproduce: `{command}` (writes this file and its JSON). Measured on {machine}, all numbers from one run.\n\n"));
        out.push_str(&format!(
            "Error: RMS and largest relative error of the area-to-area form factor over the {} configurations \
             below (less the one smaller than a cell, reported in its own column), each shot from the same {} \
             stratified points of its `from` polygon, against Lambert's exact formula at those points (Monte Carlo \
             with 2^18 rays per point where an occluder is present); each configuration's error is the RMS over {} \
             seeds (different dome rotations and ray directions).\n\n\
             Speed: seconds of one shot (one shooting point) against all elements of the bundled Cornell box, \
             alternating a shot from the light and one from the floor, for {} workloads: {}.\n\n",
            self.configurations.len(),
            self.shooting_points,
            self.repetitions,
            self.workloads.len(),
            self.workloads
                .iter()
                .map(|(size, elements)| format!("{elements} elements (patch size {size} m)"))
                .collect::<Vec<_>>()
                .join(" and ")
        ));
        out.push_str("## Headline: hemicube time over dome time at equal error\n\n");
        out.push_str("A ratio above 1 means the dome is faster. Interpolated log-log between measured settings. \
            `dome` fills its item buffer as the paper does (every element projected, the 2D tree finds its cells); \
            `traced` fills the same buffer with one ray per cell through a BVH; the hemicube z-buffers every element.\n\n| RMS error |");
        for (_, elements) in &self.workloads {
            out.push_str(&format!(
                " dome s/shot ({elements} el.) | traced s/shot | hemicube s/shot | hemicube / dome | hemicube / traced |"
            ));
        }
        out.push_str("\n|---|");
        out.push_str(&"---|---|---|---|---|".repeat(self.workloads.len()));
        out.push('\n');
        let cell = |v: Option<f64>| v.map_or("out of range".to_string(), |s| format!("{s:.3e}"));
        for target in Self::TARGETS {
            out.push_str(&format!("| {:.2}% |", target * 100.0));
            for w in 0..self.workloads.len() {
                let ratio = |dome: &str| {
                    self.hemicube_over_dome(dome, target, w)
                        .map_or("—".to_string(), |r| format!("**{r:.2}×**"))
                };
                out.push_str(&format!(
                    " {} | {} | {} | {} | {} |",
                    cell(self.seconds_at_error("dome", target, w)),
                    cell(self.seconds_at_error("dome-traced", target, w)),
                    cell(self.seconds_at_error("hemicube", target, w)),
                    ratio("dome"),
                    ratio("dome-traced"),
                ));
            }
            out.push('\n');
        }
        out.push_str("\n## Every setting\n\n| method | setting | cells/pixels/rays per shot | RMS error | max error | sub-cell receiver error |");
        for (_, elements) in &self.workloads {
            out.push_str(&format!(" s/shot ({elements} el.) |"));
        }
        out.push_str("\n|---|---|---|---|---|---|");
        out.push_str(&"---|".repeat(self.workloads.len()));
        out.push('\n');
        for m in &self.measurements {
            out.push_str(&format!(
                "| {} | {} | {} | {:.3}% | {:.3}% | {:.1}% |",
                m.method,
                m.setting,
                m.resolution,
                m.rms_error * 100.0,
                m.max_error * 100.0,
                m.sub_resolution_error * 100.0
            ));
            for seconds in &m.shot_seconds {
                out.push_str(&format!(" {seconds:.3e} |"));
            }
            out.push('\n');
        }
        out.push_str("\n## Configurations\n\n| configuration | reference (same points) | Howell closed form (whole area) |\n|---|---|---|\n");
        for ((name, r), c) in self
            .configurations
            .iter()
            .zip(&self.references)
            .zip(&self.closed_forms)
        {
            out.push_str(&format!(
                "| {name} | {r:.6} | {} |\n",
                c.map_or("—".to_string(), |c| format!("{c:.6}"))
            ));
        }
        out
    }
}

/// Fonts tried for the plot's text, in order (plotters' `ab_glyph` backend needs one registered;
/// its `ttf` backend would need system fontconfig instead).
const FONT_PATHS: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];

impl SpeedVsError {
    /// Error against time, log-log, one curve per method, one panel per workload, as a PNG.
    pub fn plot(&self, path: &std::path::Path) -> Result<(), String> {
        use plotters::prelude::*;
        let font = FONT_PATHS
            .iter()
            .find_map(|p| std::fs::read(p).ok())
            .ok_or_else(|| format!("no font found for the plot's text (tried {FONT_PATHS:?})"))?;
        // register_font keeps the bytes for the process's lifetime.
        plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            Box::leak(font.into_boxed_slice()),
        )
        .map_err(|_| "the font could not be read".to_string())?;
        let width = 640 * self.workloads.len() as u32;
        let root = BitMapBackend::new(path, (width, 480)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let panels = root.split_evenly((1, self.workloads.len()));
        let colours = [
            ("dome", RGBColor(200, 40, 40)),
            ("dome-traced", RGBColor(230, 150, 20)),
            ("hemicube", RGBColor(40, 80, 200)),
            ("raycast", RGBColor(60, 150, 60)),
        ];
        for (w, panel) in panels.iter().enumerate() {
            let (x_min, x_max, y_min, y_max) = self.measurements.iter().fold(
                (f64::INFINITY, 0.0f64, f64::INFINITY, 0.0f64),
                |(a, b, c, d), m| {
                    (
                        a.min(m.shot_seconds[w]),
                        b.max(m.shot_seconds[w]),
                        c.min(m.rms_error),
                        d.max(m.rms_error),
                    )
                },
            );
            let mut chart = ChartBuilder::on(panel)
                .caption(
                    format!("{} elements", self.workloads[w].1),
                    ("sans-serif", 22),
                )
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(60)
                .build_cartesian_2d(
                    (x_min * 0.8..x_max * 1.25).log_scale(),
                    (y_min * 0.8..y_max * 1.25).log_scale(),
                )
                .map_err(|e| e.to_string())?;
            chart
                .configure_mesh()
                .x_desc("seconds per shot")
                .y_desc("RMS relative error")
                .x_label_formatter(&|x| format!("{x:.0e}"))
                .y_label_formatter(&|y| format!("{:.2}%", y * 100.0))
                .draw()
                .map_err(|e| e.to_string())?;
            for (method, colour) in colours {
                let points: Vec<(f64, f64)> = self
                    .measurements
                    .iter()
                    .filter(|m| m.method == method)
                    .map(|m| (m.shot_seconds[w], m.rms_error))
                    .collect();
                chart
                    .draw_series(LineSeries::new(points.clone(), colour.stroke_width(2)))
                    .map_err(|e| e.to_string())?
                    .label(method)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                    });
                chart
                    .draw_series(points.iter().map(|p| Circle::new(*p, 4, colour.filled())))
                    .map_err(|e| e.to_string())?;
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 16))
                .draw()
                .map_err(|e| e.to_string())?;
        }
        root.present().map_err(|e| e.to_string())
    }
}

/// Irradiance error of whole solves on the Cornell box, against a converged reference solved with
/// the most accurate setting; the probes are the elements' centroids (each element's irradiance).
#[derive(Clone, Debug, Serialize)]
pub struct SolveError {
    pub method: &'static str,
    pub setting: u32,
    pub shots: usize,
    pub seconds: f64,
    /// RMS over elements of |H − H_ref| (channels summed), over the mean of H_ref.
    pub rms_irradiance_error: f64,
}

/// The reference's settings and the solves compared with it.
#[derive(Clone, Debug, Serialize)]
pub struct CornellSolves {
    pub elements: usize,
    pub reference: String,
    pub reference_seconds: f64,
    pub solves: Vec<SolveError>,
}

/// Solves the Cornell box with each (method, setting) and compares irradiance with the reference.
pub fn cornell_solves(settings: &[(crate::formfactor::Method, u32)], quick: bool) -> CornellSolves {
    use crate::formfactor::Method;
    use crate::solver::{Solver, SolverSettings};
    let scene = crate::cornell::cornell_box();
    let subdivision = SubdivisionSettings::default();
    let solve = |settings: SolverSettings| {
        let d = Discretization::uniform(&scene, &subdivision).expect("the Cornell box is valid");
        let start = Instant::now();
        let solution =
            Solver::new(&scene, d, settings).solve(|_| std::ops::ControlFlow::Continue(()));
        (solution, start.elapsed().as_secs_f64())
    };
    let mut reference_settings = SolverSettings {
        convergence: 1e-4,
        shooting_points: 16,
        ..Default::default()
    };
    reference_settings.dome.frequency = if quick { 16 } else { 64 };
    let (reference, reference_seconds) = solve(reference_settings);
    let sum = |h: &DVec3| h.element_sum();
    let mean_reference =
        reference.irradiance.iter().map(sum).sum::<f64>() / reference.irradiance.len() as f64;
    let solves = settings
        .iter()
        .map(|&(method, setting)| {
            let mut s = SolverSettings {
                method,
                ..Default::default()
            };
            match method {
                Method::Dome => s.dome.frequency = setting,
                Method::Hemicube => s.hemicube.resolution = setting,
                Method::Raycast => s.raycast.rays = setting,
            }
            let (solution, seconds) = solve(s);
            let squares: f64 = solution
                .irradiance
                .iter()
                .zip(&reference.irradiance)
                .map(|(h, r)| (sum(h) - sum(r)).powi(2))
                .sum();
            let rms = (squares / solution.irradiance.len() as f64).sqrt() / mean_reference;
            let name = match method {
                Method::Dome => "dome",
                Method::Hemicube => "hemicube",
                Method::Raycast => "raycast",
            };
            SolveError {
                method: name,
                setting,
                shots: solution.shots,
                seconds,
                rms_irradiance_error: rms,
            }
        })
        .collect();
    CornellSolves {
        elements: reference.irradiance.len(),
        reference: format!(
            "dome f={}, 16 shooting points, 64 near-field points, converged to 1e-4 unshot",
            reference_settings.dome.frequency
        ),
        reference_seconds,
        solves,
    }
}

/// Time and memory against element count on the furnished room.
#[derive(Clone, Debug, Serialize)]
pub struct ScalingPoint {
    pub elements: usize,
    pub patches: usize,
    pub shots: usize,
    pub seconds: f64,
    pub seconds_per_shot: f64,
    /// The process's peak resident memory after this solve (sizes run in increasing order, so it
    /// is this solve's peak), from /proc/self/status; `None` where that is unavailable.
    pub peak_resident_bytes: Option<u64>,
}

/// Solves the furnished room of boxes only (20 books a shelf, patch size 0.5 m) for a fixed number of shots at
/// each number of elements per patch edge; the log-log slope of seconds per shot is returned too.
pub fn room_scaling(elements_per_patch_edge: &[usize], shots: usize) -> (Vec<ScalingPoint>, f64) {
    use crate::solver::{Solver, SolverSettings};
    let scene = crate::room::furnished_room(20, None);
    let points: Vec<ScalingPoint> = elements_per_patch_edge
        .iter()
        .map(|&per_edge| {
            let d = Discretization::uniform(
                &scene,
                &SubdivisionSettings {
                    patch_size: 0.5,
                    elements_per_patch_edge: per_edge,
                    ..Default::default()
                },
            )
            .expect("the room is valid");
            let (elements, patches) = (d.elements.len(), d.patches.len());
            let settings = SolverSettings {
                max_shots: shots,
                ..Default::default()
            };
            let start = Instant::now();
            let solution =
                Solver::new(&scene, d, settings).solve(|_| std::ops::ControlFlow::Continue(()));
            let seconds = start.elapsed().as_secs_f64();
            ScalingPoint {
                elements,
                patches,
                shots: solution.shots,
                seconds,
                seconds_per_shot: seconds / solution.shots.max(1) as f64,
                peak_resident_bytes: peak_resident_bytes(),
            }
        })
        .collect();
    // Least-squares slope of ln(seconds per shot) against ln(elements).
    let xy: Vec<(f64, f64)> = points
        .iter()
        .map(|p| ((p.elements as f64).ln(), p.seconds_per_shot.ln()))
        .collect();
    let n = xy.len() as f64;
    let (mx, my) = (
        xy.iter().map(|p| p.0).sum::<f64>() / n,
        xy.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let slope = xy.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
        / xy.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
    (points, slope)
}

/// VmHWM from /proc/self/status, in bytes.
fn peak_resident_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

impl CornellSolves {
    pub fn markdown(&self) -> String {
        let mut out = format!(
            "\n## Whole solves: irradiance error on the Cornell box\n\n{} elements (default subdivision), default \
             solver settings except the method's; the probes are the elements (their irradiance), compared with a \
             reference solved by {} ({:.1} s). Error: RMS over elements of the irradiance difference (channels \
             summed) over the reference's mean.\n\n| method | setting | shots | seconds | RMS irradiance error |\n|---|---|---|---|---|\n",
            self.elements, self.reference, self.reference_seconds
        );
        for s in &self.solves {
            out.push_str(&format!(
                "| {} | {} | {} | {:.2} | {:.2}% |\n",
                s.method,
                s.setting,
                s.shots,
                s.seconds,
                s.rms_irradiance_error * 100.0
            ));
        }
        out
    }
}

/// The scaling table as Markdown.
pub fn scaling_markdown(points: &[ScalingPoint], slope: f64) -> String {
    let mut out = format!(
        "\n## Scaling on the furnished room\n\nThe furnished room of boxes only (no round pieces; 20 books a shelf, patch size 0.5 m) with more and more \
         elements per patch, each solve capped at the same number of shots (the patches, hence the shots needed to \
         converge, stay the same). Log-log slope of seconds per shot against elements: **{slope:.2}**.\n\n\
         | elements | patches | shots | seconds | seconds/shot | peak resident memory |\n|---|---|---|---|---|---|\n"
    );
    for p in points {
        let memory = p.peak_resident_bytes.map_or("—".to_string(), |b| {
            format!("{:.0} MiB", b as f64 / (1 << 20) as f64)
        });
        out.push_str(&format!(
            "| {} | {} | {} | {:.2} | {:.3e} | {} |\n",
            p.elements, p.patches, p.shots, p.seconds, p.seconds_per_shot, memory
        ));
    }
    out
}
