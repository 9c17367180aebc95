mod common;
use common::*;
use bevy_radiosity::formfactor::*;
use bevy_radiosity::formfactor::analytic::*;
use glam::DVec3;
#[test]
fn probe() {
    for (freq, orient) in [(8u32, 16u32), (8, 64), (8, 256)] {
    let dome = DomeProjector::new(DomeSettings { frequency: freq, orientations: orient, delta_rule: bevy_radiosity::dome::DeltaRule::CellCentre, ..Default::default() });
    let centre = DVec3::new(3.0, 1.5, 4.0);
    let towards = -centre.normalize();
    let frame = bevy_radiosity::geometry::Frame::from_normal(towards);
    let half = 0.5 * (1e-3f64).sqrt() * centre.length();
    let receiver: Vec<DVec3> = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)].iter().map(|(a, b)| centre + frame.tangent * (a * half) + frame.bitangent * (b * half)).collect();
    let truth = point_to_polygon_form_factor(DVec3::ZERO, DVec3::Z, &receiver);
    let set = receivers(&[receiver]);
    let shots = 1_000_000;
    let mut sum = 0.0;
    for seed in 0..shots { sum += point_form_factors(&dome, DVec3::ZERO, DVec3::Z, &set, seed).0[0]; }
    eprintln!("f={freq} o={orient} bias {:.4}", sum / shots as f64 / truth - 1.0);
    }
    for s in [16usize, 64, 256] {
        let (floor, wall) = floor_and_wall(1.0, 1.0);
        let v = area_to_polygon_form_factor(&points(&floor), &points(&wall), s);
        eprintln!("c14 s={s} err {:.5}", v / closed_form::perpendicular_rectangles_common_edge(1.0,1.0,1.0) - 1.0);
        let v = area_to_polygon_form_factor(&points(&rect_z(0.0, 1.0, 0.0, 1.0, 0.0, true)), &points(&rect_z(0.0, 1.0, 0.0, 1.0, 1.0, false)), s);
        eprintln!("c11 s={s} err {:.5}", v / closed_form::parallel_rectangles(1.0,1.0,1.0) - 1.0);
    }
}
