//! The Cornell box from Cornell University's published measurements
//! (<https://www.graphics.cornell.edu/online/box/data.html>), converted from millimetres to metres.
//!
//! Changes from the published data, each for a reason: the light is lowered 0.5 mm below the
//! ceiling so the two are not coplanar; every polygon is wound so that its front faces the air
//! (walls inward, blocks outward); a published quad that is not planar within the scene
//! validator's tolerance is split into two triangles. Albedos are the usual linear-RGB fits of
//! the measured spectra (white 0.725/0.71/0.68, red 0.63/0.065/0.05, green 0.14/0.45/0.091); the
//! light's radiance is (17, 12, 4), the common RGB stand-in for its spectrum.

use glam::DVec3;

use crate::core::scene::{Scene, Surface};

pub const WHITE: DVec3 = DVec3::new(0.725, 0.71, 0.68);
pub const RED: DVec3 = DVec3::new(0.63, 0.065, 0.05);
pub const GREEN: DVec3 = DVec3::new(0.14, 0.45, 0.091);
pub const LIGHT_RADIANCE: DVec3 = DVec3::new(17.0, 12.0, 4.0);
/// Drop of the light below the ceiling, metres.
pub const LIGHT_DROP: f64 = 0.0005;

type Quad = [[f64; 3]; 4];

const ROOM: [(&str, Quad, DVec3); 5] = [
    (
        "floor",
        [
            [552.8, 0.0, 0.0],
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 559.2],
            [549.6, 0.0, 559.2],
        ],
        WHITE,
    ),
    (
        "ceiling",
        [
            [556.0, 548.8, 0.0],
            [556.0, 548.8, 559.2],
            [0.0, 548.8, 559.2],
            [0.0, 548.8, 0.0],
        ],
        WHITE,
    ),
    (
        "back_wall",
        [
            [549.6, 0.0, 559.2],
            [0.0, 0.0, 559.2],
            [0.0, 548.8, 559.2],
            [556.0, 548.8, 559.2],
        ],
        WHITE,
    ),
    (
        "green_wall",
        [
            [0.0, 0.0, 559.2],
            [0.0, 0.0, 0.0],
            [0.0, 548.8, 0.0],
            [0.0, 548.8, 559.2],
        ],
        GREEN,
    ),
    (
        "red_wall",
        [
            [552.8, 0.0, 0.0],
            [549.6, 0.0, 559.2],
            [556.0, 548.8, 559.2],
            [556.0, 548.8, 0.0],
        ],
        RED,
    ),
];

const LIGHT: Quad = [
    [343.0, 548.8, 227.0],
    [343.0, 548.8, 332.0],
    [213.0, 548.8, 332.0],
    [213.0, 548.8, 227.0],
];

const SHORT_BLOCK: [Quad; 5] = [
    [
        [130.0, 165.0, 65.0],
        [82.0, 165.0, 225.0],
        [240.0, 165.0, 272.0],
        [290.0, 165.0, 114.0],
    ],
    [
        [290.0, 0.0, 114.0],
        [290.0, 165.0, 114.0],
        [240.0, 165.0, 272.0],
        [240.0, 0.0, 272.0],
    ],
    [
        [130.0, 0.0, 65.0],
        [130.0, 165.0, 65.0],
        [290.0, 165.0, 114.0],
        [290.0, 0.0, 114.0],
    ],
    [
        [82.0, 0.0, 225.0],
        [82.0, 165.0, 225.0],
        [130.0, 165.0, 65.0],
        [130.0, 0.0, 65.0],
    ],
    [
        [240.0, 0.0, 272.0],
        [240.0, 165.0, 272.0],
        [82.0, 165.0, 225.0],
        [82.0, 0.0, 225.0],
    ],
];

const TALL_BLOCK: [Quad; 5] = [
    [
        [423.0, 330.0, 247.0],
        [265.0, 330.0, 296.0],
        [314.0, 330.0, 456.0],
        [472.0, 330.0, 406.0],
    ],
    [
        [423.0, 0.0, 247.0],
        [423.0, 330.0, 247.0],
        [472.0, 330.0, 406.0],
        [472.0, 0.0, 406.0],
    ],
    [
        [472.0, 0.0, 406.0],
        [472.0, 330.0, 406.0],
        [314.0, 330.0, 456.0],
        [314.0, 0.0, 456.0],
    ],
    [
        [314.0, 0.0, 456.0],
        [314.0, 330.0, 456.0],
        [265.0, 330.0, 296.0],
        [265.0, 0.0, 296.0],
    ],
    [
        [265.0, 0.0, 296.0],
        [265.0, 330.0, 296.0],
        [423.0, 330.0, 247.0],
        [423.0, 0.0, 247.0],
    ],
];

/// The Cornell box as a validated scene, in metres (y up, the open side at z = 0).
pub fn cornell_box() -> Scene {
    let mm = |q: &Quad| {
        q.iter()
            .map(|p| DVec3::from_array(*p) * 0.001)
            .collect::<Vec<_>>()
    };
    let room_centre = DVec3::new(0.278, 0.274, 0.28);
    let mut surfaces = Vec::new();
    let mut push =
        |name: &str, vertices: Vec<DVec3>, facing: DVec3, albedo: DVec3, emission: DVec3| {
            // Wind so that the normal points towards `facing` (a point in the air in front).
            let mut vertices = vertices;
            let centre = vertices.iter().copied().sum::<DVec3>() / vertices.len() as f64;
            if crate::core::geometry::newell(&vertices).dot(facing - centre) < 0.0 {
                vertices.reverse();
            }
            let quad = Surface::new(name, vertices.clone(), albedo, emission);
            if quad.validate(0).is_ok() {
                surfaces.push(quad);
            } else {
                surfaces.push(Surface::new(
                    format!("{name}_a"),
                    vec![vertices[0], vertices[1], vertices[2]],
                    albedo,
                    emission,
                ));
                surfaces.push(Surface::new(
                    format!("{name}_b"),
                    vec![vertices[0], vertices[2], vertices[3]],
                    albedo,
                    emission,
                ));
            }
        };
    for (name, quad, albedo) in &ROOM {
        push(name, mm(quad), room_centre, *albedo, DVec3::ZERO);
    }
    let light: Vec<DVec3> = mm(&LIGHT)
        .into_iter()
        .map(|v| v - DVec3::Y * LIGHT_DROP)
        .collect();
    push("light", light, room_centre, WHITE, LIGHT_RADIANCE);
    for (block, faces) in [("short_block", &SHORT_BLOCK), ("tall_block", &TALL_BLOCK)] {
        let all: Vec<DVec3> = faces.iter().flat_map(mm).collect();
        let block_centre = all.iter().copied().sum::<DVec3>() / all.len() as f64;
        for (k, quad) in faces.iter().enumerate() {
            let vertices = mm(quad);
            let centre = vertices.iter().copied().sum::<DVec3>() / 4.0;
            // In front of an outer face: away from the block's centre.
            push(
                &format!("{block}_{k}"),
                vertices,
                centre + (centre - block_centre),
                WHITE,
                DVec3::ZERO,
            );
        }
    }
    Scene::new(surfaces)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cornell_box_is_valid_and_faces_inward() {
        let scene = cornell_box();
        scene.validate().unwrap();
        let floor = scene
            .surfaces
            .iter()
            .find(|s| s.name.starts_with("floor"))
            .unwrap();
        assert!((floor.normal() - DVec3::Y).length() < 1e-9);
        let light = scene
            .surfaces
            .iter()
            .find(|s| s.name.starts_with("light"))
            .unwrap();
        assert!((light.normal() + DVec3::Y).length() < 1e-9);
        assert!((light.area() - 0.13 * 0.105).abs() < 1e-9);
        let top = scene
            .surfaces
            .iter()
            .find(|s| s.name == "tall_block_0")
            .unwrap();
        assert!((top.normal() - DVec3::Y).length() < 1e-9);
        // The red wall is on +x, the green on x = 0, both facing the room.
        let red = scene
            .surfaces
            .iter()
            .find(|s| s.name.starts_with("red_wall"))
            .unwrap();
        assert!(red.normal().x < -0.99);
        let green = scene
            .surfaces
            .iter()
            .find(|s| s.name.starts_with("green_wall"))
            .unwrap();
        assert!(green.normal().x > 0.99);
    }
}
