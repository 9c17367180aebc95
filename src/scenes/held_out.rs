//! The held-out box: a Cornell-class scene the defaults are judged on and never tuned on.
//!
//! Not the Cornell box: wider than it is deep, lower, a blue and an orange wall, a smaller and
//! brighter light off the centre, a cube turned the other way and a tall block near the right
//! wall whose foot nearly meets it. Every polygon faces the air (walls inward, blocks outward),
//! the light hangs 0.5 mm below the ceiling, and the front (z = DEPTH) is open.
//! `studies/held_out.rs` measures the bakes on it against a Monte Carlo reference of its own.

use glam::{DQuat, DVec3};

use crate::core::geometry::newell;
use crate::core::scene::{Scene, Surface};

/// Interior width (x), height (y) and depth (z), metres.
pub const WIDTH: f64 = 0.8;
pub const HEIGHT: f64 = 0.6;
pub const DEPTH: f64 = 0.7;

pub const WHITE: DVec3 = DVec3::new(0.74, 0.73, 0.7);
pub const BLUE: DVec3 = DVec3::new(0.1, 0.18, 0.6);
pub const ORANGE: DVec3 = DVec3::new(0.72, 0.38, 0.08);
pub const LIGHT_RADIANCE: DVec3 = DVec3::new(28.0, 24.0, 17.0);

/// The light panel: its centre (x, z) under the ceiling and its size (x, z).
pub const LIGHT_CENTRE: [f64; 2] = [0.32, 0.3];
pub const LIGHT_SIZE: [f64; 2] = [0.16, 0.1];

/// A box standing on the floor: centre (x, z) of its foot, size (x, y, z), turn about y (rad).
pub struct Block {
    pub name: &'static str,
    pub centre: [f64; 2],
    pub size: [f64; 3],
    pub turn: f64,
}

pub const BLOCKS: [Block; 2] = [
    Block {
        name: "cube",
        centre: [0.24, 0.46],
        size: [0.17, 0.17, 0.17],
        turn: -0.35,
    },
    Block {
        name: "tall",
        centre: [0.6, 0.24],
        size: [0.19, 0.38, 0.15],
        turn: 0.25,
    },
];

/// A face wound so that its front faces `towards`.
fn face(
    name: String,
    mut vertices: Vec<DVec3>,
    towards: DVec3,
    albedo: DVec3,
    emission: DVec3,
) -> Surface {
    let centre = vertices.iter().copied().sum::<DVec3>() / vertices.len() as f64;
    if newell(&vertices).dot(towards - centre) < 0.0 {
        vertices.reverse();
    }
    Surface::new(name, vertices, albedo, emission)
}

/// The four corners of the axis-aligned rectangle through `origin` spanned by `u` and `v`.
fn rectangle(origin: DVec3, u: DVec3, v: DVec3) -> Vec<DVec3> {
    vec![origin, origin + u, origin + u + v, origin + v]
}

/// The held-out box as a validated scene, in metres (y up, the open side at z = DEPTH).
pub fn held_out_box() -> Scene {
    let (w, h, d) = (WIDTH, HEIGHT, DEPTH);
    let inside = DVec3::new(w / 2.0, h / 2.0, d / 2.0);
    let (x, y, z) = (DVec3::X, DVec3::Y, DVec3::Z);
    let mut surfaces = vec![
        face(
            "floor".into(),
            rectangle(DVec3::ZERO, x * w, z * d),
            inside,
            WHITE,
            DVec3::ZERO,
        ),
        face(
            "ceiling".into(),
            rectangle(y * h, x * w, z * d),
            inside,
            WHITE,
            DVec3::ZERO,
        ),
        face(
            "back_wall".into(),
            rectangle(DVec3::ZERO, x * w, y * h),
            inside,
            WHITE,
            DVec3::ZERO,
        ),
        face(
            "blue_wall".into(),
            rectangle(DVec3::ZERO, y * h, z * d),
            inside,
            BLUE,
            DVec3::ZERO,
        ),
        face(
            "orange_wall".into(),
            rectangle(x * w, y * h, z * d),
            inside,
            ORANGE,
            DVec3::ZERO,
        ),
    ];
    let [cx, cz] = LIGHT_CENTRE;
    let [sx, sz] = LIGHT_SIZE;
    let corner = DVec3::new(cx - sx / 2.0, h - 0.0005, cz - sz / 2.0);
    surfaces.push(face(
        "light".into(),
        rectangle(corner, x * sx, z * sz),
        DVec3::new(cx, 0.0, cz),
        WHITE,
        LIGHT_RADIANCE,
    ));
    for block in &BLOCKS {
        let turn = DQuat::from_rotation_y(block.turn);
        let [bx, bz] = block.centre;
        let [sx, sy, sz] = block.size;
        let foot = DVec3::new(bx, 0.0, bz);
        let at = |dx: f64, dy: f64, dz: f64| foot + turn * DVec3::new(dx * sx, dy * sy, dz * sz);
        let centre = at(0.0, 0.5, 0.0);
        // Four sides and a top; the foot lies on the floor.
        let corners = [(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)];
        for k in 0..4 {
            let (a, b) = (corners[k], corners[(k + 1) % 4]);
            let side = vec![
                at(a.0, 0.0, a.1),
                at(b.0, 0.0, b.1),
                at(b.0, 1.0, b.1),
                at(a.0, 1.0, a.1),
            ];
            // In front of the side: away from the block's centre, at the same height.
            let middle = side.iter().copied().sum::<DVec3>() / 4.0;
            let outside = 2.0 * middle - centre;
            surfaces.push(face(
                format!("{}_side{k}", block.name),
                side,
                outside,
                WHITE,
                DVec3::ZERO,
            ));
        }
        let top: Vec<DVec3> = corners.iter().map(|&(a, c)| at(a, 1.0, c)).collect();
        surfaces.push(face(
            format!("{}_top", block.name),
            top,
            centre + DVec3::Y * sy,
            WHITE,
            DVec3::ZERO,
        ));
    }
    Scene::new(surfaces)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_held_out_box_is_valid_closed_but_for_its_front_and_faces_the_air() {
        let scene = held_out_box();
        scene.validate().unwrap();
        assert_eq!(scene.surfaces.len(), 5 + 1 + 2 * 5);
        let inside = DVec3::new(WIDTH / 2.0, HEIGHT / 2.0, DEPTH / 2.0);
        for s in &scene.surfaces[..6] {
            assert!(
                s.normal().dot(inside - s.centroid()) > 0.0,
                "{} faces away",
                s.name
            );
        }
        for (b, block) in BLOCKS.iter().enumerate() {
            let centre = DVec3::new(block.centre[0], block.size[1] / 2.0, block.centre[1]);
            for s in &scene.surfaces[6 + 5 * b..11 + 5 * b] {
                assert!(
                    s.normal().dot(s.centroid() - centre) > 0.0,
                    "{} faces in",
                    s.name
                );
            }
        }
        // The light faces down, the blocks stand inside the room.
        assert!(scene.surfaces[5].normal().y < -0.99);
        assert!(scene.surfaces.iter().flat_map(|s| &s.vertices).all(|v| {
            (0.0..=WIDTH).contains(&v.x)
                && (0.0..=HEIGHT).contains(&v.y)
                && (0.0..=DEPTH).contains(&v.z)
        }));
    }
}
