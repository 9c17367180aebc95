//! One form factor between two polygons, with occluders: the engine behind
//! `radiosity form-factor PAIR.json`.
//!
//! PAIR.json is `{"from": [[x,y,z], ...], "to": [[x,y,z], ...], "occluders": [[[x,y,z], ...], ...]}`:
//! planar convex polygons, counter-clockwise seen from their front. The value is the area-averaged
//! F(from → to) with occlusion; occluders block light from either side.

use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::time::Instant;

use crate::core::dome::DeltaRule;
use crate::core::formfactor::analytic::area_to_polygon_form_factor;
use crate::core::formfactor::area::{AreaSampling, area_form_factors};
use crate::core::formfactor::{
    DomeProjector, DomeSettings, HemicubeProjector, HemicubeSettings, Projector, RayCastProjector,
    RayCastSettings, Receiver, ReceiverSet,
};
use crate::core::scene::{SceneError, Surface};

/// The input file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pair {
    pub from: Vec<[f64; 3]>,
    pub to: Vec<[f64; 3]>,
    #[serde(default)]
    pub occluders: Vec<Vec<[f64; 3]>>,
}

/// Which method computes the pair.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum PairMethod {
    #[default]
    Dome,
    Hemicube,
    Raycast,
    /// Lambert's exact point-to-polygon formula averaged over `from`; refuses occluders.
    Analytic,
}

/// Settings; `None` takes the method's recommended default.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PairSettings {
    pub method: PairMethod,
    pub dome_frequency: Option<u32>,
    pub hemicube_resolution: Option<u32>,
    /// Shooting points over `from` (quadrature points for `analytic`).
    pub samples: Option<usize>,
    /// Rays per shooting point for `raycast`.
    pub rays: Option<u32>,
    pub delta_rule: DeltaRule,
    pub seed: u64,
    /// The dome's small-receiver rule ([`crate::core::formfactor::small_receivers`]): a receiver
    /// expected to cover fewer cells than this gets Lambert's exact value times a shadow ray;
    /// `None`: [`PAIR_SMALL_RECEIVER_CELLS`]; 0: the cells alone.
    #[serde(default)]
    pub small_receiver_cells: Option<f64>,
}

/// The pair's default small-receiver threshold, in expected dome cells: a receiver smaller than
/// four cells gets from the cells it happens to catch an estimate whose spread is at least half
/// its value (about 1/√c), and Lambert's formula with one shadow ray per shooting point is
/// unbiased for it (test `a_receiver_smaller_than_a_dome_cell_is_unbiased_by_default`).
pub const PAIR_SMALL_RECEIVER_CELLS: f64 = 4.0;

/// Recommended shooting points per method: with 64 (dome, hemicube) the midpoint rule's error is
/// well inside the 1% closed-form tolerance (`tests/form_factors.rs`; 256 points are within 0.1%
/// for C-11); ray casting averages its noise over more points; `analytic` is the reference.
pub fn default_samples(method: PairMethod) -> usize {
    match method {
        PairMethod::Dome | PairMethod::Hemicube => 64,
        PairMethod::Raycast => 256,
        PairMethod::Analytic => 4096,
    }
}

/// The printed result.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairResult {
    pub method: PairMethod,
    /// Area-averaged F(from → to), occlusion included.
    pub value: f64,
    pub seconds: f64,
    /// Shooting points used over `from`.
    pub samples: usize,
    /// Dome cells, hemicube pixels or rays per shooting point (0 for analytic).
    pub resolution: usize,
    /// Fraction of `from`'s power that left the scene (none for `analytic`, which ignores the scene).
    pub escaped: Option<f64>,
    /// Areas of the two polygons, for reciprocity: A_from F(from → to) = A_to F(to → from).
    pub from_area: f64,
    pub to_area: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum PairError {
    #[error("{0}")]
    Polygon(#[from] SceneError),
    #[error("the analytic method ignores occlusion; remove the occluders or use --method raycast")]
    AnalyticWithOccluders,
}

impl Pair {
    fn surface(name: &str, points: &[[f64; 3]]) -> Surface {
        Surface::new(
            name,
            points.iter().map(|p| DVec3::from_array(*p)).collect(),
            DVec3::ZERO,
            DVec3::ZERO,
        )
    }

    /// Checks every polygon (planar, convex, finite, non-degenerate).
    pub fn validate(&self) -> Result<(), SceneError> {
        Self::surface("from", &self.from).validate(0)?;
        Self::surface("to", &self.to).validate(1)?;
        for (k, o) in self.occluders.iter().enumerate() {
            Self::surface(&format!("occluder {k}"), o).validate(2 + k)?;
        }
        Ok(())
    }

    /// Receivers: `to` (id 0) and the occluders (ids 1…), each cut into triangles and quads.
    pub fn receivers(&self) -> ReceiverSet {
        let mut receivers = Vec::new();
        let mut add = |points: &[[f64; 3]], id: u32| {
            let v: Vec<DVec3> = points.iter().map(|p| DVec3::from_array(*p)).collect();
            if v.len() <= 4 {
                receivers.push(Receiver::new(&v, id, id + 1));
            } else {
                for k in 1..v.len() - 1 {
                    receivers.push(Receiver::new(&[v[0], v[k], v[k + 1]], id, id + 1));
                }
            }
        };
        add(&self.to, 0);
        for (k, o) in self.occluders.iter().enumerate() {
            add(o, 1 + k as u32);
        }
        ReceiverSet::new(receivers)
    }

    /// Computes F(from → to).
    pub fn evaluate(&self, settings: &PairSettings) -> Result<PairResult, PairError> {
        self.validate()?;
        if settings.method == PairMethod::Analytic && !self.occluders.is_empty() {
            return Err(PairError::AnalyticWithOccluders);
        }
        let from: Vec<DVec3> = self.from.iter().map(|p| DVec3::from_array(*p)).collect();
        let to: Vec<DVec3> = self.to.iter().map(|p| DVec3::from_array(*p)).collect();
        let samples = settings
            .samples
            .unwrap_or_else(|| default_samples(settings.method))
            .max(1);
        let start = Instant::now();
        let (value, escaped, resolution) = if settings.method == PairMethod::Analytic {
            (area_to_polygon_form_factor(&from, &to, samples), None, 0)
        } else {
            let receivers = self.receivers();
            let (projector, resolution): (Box<dyn Projector>, usize) = match settings.method {
                PairMethod::Dome => {
                    let dome = DomeProjector::new(DomeSettings {
                        frequency: settings
                            .dome_frequency
                            .unwrap_or(DomeSettings::default().frequency),
                        delta_rule: settings.delta_rule,
                        small_receiver_cells: settings
                            .small_receiver_cells
                            .unwrap_or(PAIR_SMALL_RECEIVER_CELLS),
                        ..Default::default()
                    });
                    let cells = dome.cells_per_shot();
                    (Box::new(dome), cells)
                }
                PairMethod::Hemicube => {
                    let cube = HemicubeProjector::new(HemicubeSettings {
                        resolution: settings
                            .hemicube_resolution
                            .unwrap_or(HemicubeSettings::default().resolution),
                        delta_rule: settings.delta_rule,
                        ..Default::default()
                    });
                    let pixels = cube.pixel_count();
                    (Box::new(cube), pixels)
                }
                _ => {
                    let rays = settings.rays.unwrap_or(RayCastSettings::default().rays);
                    (
                        Box::new(RayCastProjector::new(RayCastSettings { rays })),
                        rays as usize,
                    )
                }
            };
            let placement = crate::core::geometry::Placement::Centroid;
            let (form_factors, loss) = area_form_factors(
                projector.as_ref(),
                &from,
                None,
                &receivers,
                // No near-field correction: the value is the method's own.
                &AreaSampling {
                    points: samples,
                    near_field_points: 0,
                    reciprocal_near_field: false,
                },
                placement,
                None,
                settings.seed,
            );
            (form_factors.get(0), Some(loss.escaped), resolution)
        };
        Ok(PairResult {
            method: settings.method,
            value,
            seconds: start.elapsed().as_secs_f64(),
            samples,
            resolution,
            escaped,
            from_area: Self::surface("from", &self.from).area(),
            to_area: Self::surface("to", &self.to).area(),
        })
    }
}
