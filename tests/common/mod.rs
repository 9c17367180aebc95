//! Shared test scenes: the closed-form configurations, written once.
#![allow(dead_code)]

use bevy_radiosity::core::formfactor::{
    DomeProjector, DomeSettings, DomeVisibility, HemicubeProjector, HemicubeSettings, Projector,
    Receiver, ReceiverSet, Shooter,
};
use bevy_radiosity::core::pair::Pair;
use glam::DVec3;

/// Axis-aligned rectangle in the plane z = `z`, x ∈ [x0, x1], y ∈ [y0, y1], facing `up` or down.
pub fn rect_z(x0: f64, x1: f64, y0: f64, y1: f64, z: f64, up: bool) -> Vec<[f64; 3]> {
    let ccw_up = vec![[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]];
    if up {
        ccw_up
    } else {
        ccw_up.into_iter().rev().collect()
    }
}

/// The unit floor [0,1]² facing +z and the wall y = 0, x ∈ [0,1], z ∈ [0,h], facing +y (Howell C-14).
pub fn floor_and_wall(w: f64, h: f64) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let floor = rect_z(0.0, 1.0, 0.0, w, 0.0, true);
    let wall = vec![
        [0.0, 0.0, 0.0],
        [0.0, 0.0, h],
        [1.0, 0.0, h],
        [1.0, 0.0, 0.0],
    ];
    (floor, wall)
}

pub fn pair(from: Vec<[f64; 3]>, to: Vec<[f64; 3]>, occluders: Vec<Vec<[f64; 3]>>) -> Pair {
    Pair {
        from,
        to,
        occluders,
    }
}

pub fn points(p: &[[f64; 3]]) -> Vec<DVec3> {
    p.iter().map(|v| DVec3::from_array(*v)).collect()
}

/// The default dome and hemicube.
pub fn default_projectors() -> Vec<Box<dyn Projector>> {
    vec![
        Box::new(DomeProjector::new(DomeSettings {
            visibility: DomeVisibility::Project,
            ..Default::default()
        })),
        // The same dome, its item buffer filled by one ray per cell (what large scenes use).
        Box::new(DomeProjector::new(DomeSettings {
            visibility: DomeVisibility::Trace,
            ..Default::default()
        })),
        Box::new(HemicubeProjector::new(HemicubeSettings::default())),
    ]
}

/// Receivers from polygons, id = position; polygons with more than 4 vertices become fans.
pub fn receivers(polygons: &[Vec<DVec3>]) -> ReceiverSet {
    let mut list = Vec::new();
    for (id, v) in polygons.iter().enumerate() {
        if v.len() <= 4 {
            list.push(Receiver::new(v, id as u32, id as u32 + 1000));
        } else {
            for k in 1..v.len() - 1 {
                list.push(Receiver::new(
                    &[v[0], v[k], v[k + 1]],
                    id as u32,
                    id as u32 + 1000,
                ));
            }
        }
    }
    ReceiverSet::new(list)
}

/// Point form factors from `origin` facing `normal` to every polygon, one shot with `seed`.
pub fn point_form_factors(
    projector: &dyn Projector,
    origin: DVec3,
    normal: DVec3,
    set: &ReceiverSet,
    seed: u64,
) -> (Vec<f64>, bevy_radiosity::core::formfactor::ShotLoss) {
    let mut f = vec![0.0; set.id_count()];
    let loss = projector.shoot(
        &Shooter {
            origin,
            normal,
            surface: None,
            seed,
        },
        set,
        &mut f,
    );
    (f, loss)
}

/// A regular n-gon approximating a disk of radius r centred on the z axis at height h, facing −z.
pub fn disk_facing_down(r: f64, h: f64, n: usize) -> Vec<DVec3> {
    (0..n)
        .rev()
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / n as f64;
            DVec3::new(r * a.cos(), r * a.sin(), h)
        })
        .collect()
}

pub fn relative_error(value: f64, truth: f64) -> f64 {
    (value - truth).abs() / truth.abs()
}

/// Every file a bake wrote under `dir` (its folder and `lightmaps/`), by relative name, sorted.
pub fn snapshot(dir: &std::path::Path) -> Vec<(String, Vec<u8>)> {
    let mut files = Vec::new();
    for sub in ["", "lightmaps"] {
        for entry in std::fs::read_dir(dir.join(sub)).unwrap() {
            let path = entry.unwrap().path();
            if path.is_file() {
                let name = path.strip_prefix(dir).unwrap().display().to_string();
                files.push((name, std::fs::read(&path).unwrap()));
            }
        }
    }
    files.sort();
    files
}
