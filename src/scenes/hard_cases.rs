//! The hard cases the default bake is held to, built the way levels are built, each with an
//! exact or independently computed answer: a closed room beside a lit one under one floor quad
//! ([`rooms_in_a_row`]: exactly dark), a cube on a floor ([`room_with_a_cube`]: a contact
//! umbra, against [`super::reference`]), a decal and a duplicate lying on a floor
//! ([`lit_room`] with [`decal_and_duplicate`]: the single floor's light), floor tiles that
//! overlap ([`overlapping_tiles`]: the same), a floor of 1000:1
//! slivers ([`slivered_floor`]: the same), a one-sided shelf seen
//! from behind ([`one_sided_shelf`]) and millimetre triangles on a large ground in a sun
//! ([`huge_and_tiny`]: closed forms).
//!
//! Data flow: a builder → a [`Scene`] (and for the ground its [`Sun`]) → written to glTF by the
//! caller, baked like any user's scene. `tests/bake/hard_cases.rs` bakes the small versions,
//! `studies/hard_cases.rs` the heavy ones (docs/hard_cases.md).
//!
//! Limits: one material (albedo [`ALBEDO`]) throughout; the rooms are lit by one emitting panel
//! (the path tracer's one light), the ground by one sun.

use glam::DVec3;

use crate::core::scene::{Scene, Surface};

/// Every hard case's albedo.
pub const ALBEDO: f64 = 0.6;

/// A parallelogram origin, origin + u, origin + u + v, origin + v of albedo [`ALBEDO`]: its front
/// faces u × v.
pub fn face(name: &str, origin: DVec3, u: DVec3, v: DVec3, emission: f64) -> Surface {
    Surface::new(
        name,
        vec![origin, origin + u, origin + u + v, origin + v],
        DVec3::splat(ALBEDO),
        DVec3::splat(emission),
    )
}

/// The dividing walls' thickness in [`rooms_in_a_row`].
pub const WALL: f64 = 0.02;

/// `rooms` closed rooms in a row along x, 1 × 1 × 1 m each, split by [`WALL`]-thick walls built
/// as slabs (six faces each), room k spanning k (1 + WALL) < x < k (1 + WALL) + 1. The floor, the
/// ceiling and the front and back walls are single quads spanning every room, passing under,
/// over and beside the slabs, as a level's are. A light panel lies a millimetre under room 0's
/// ceiling; every other room is closed, so its light is exactly 0.
pub fn rooms_in_a_row(rooms: usize) -> Scene {
    let rooms = rooms.max(1);
    let (x, y, z) = (DVec3::X, DVec3::Y, DVec3::Z);
    let w = rooms as f64 + (rooms - 1) as f64 * WALL;
    let o = DVec3::ZERO;
    let mut surfaces = vec![
        face("floor", o, z, x * w, 0.0),
        face("ceiling", y, x * w, z, 0.0),
        face("left", o, y, z, 0.0),
        face("right", x * w, z, y, 0.0),
        face("back", o, x * w, y, 0.0),
        face("front", z, y, x * w, 0.0),
    ];
    for k in 1..rooms {
        let slab = x * (k as f64 * (1.0 + WALL) - WALL);
        let t = x * WALL;
        surfaces.extend([
            face(&format!("slab {k} a"), slab, z, y, 0.0),
            face(&format!("slab {k} b"), slab + t, y, z, 0.0),
            face(&format!("slab {k} bottom"), slab, t, z, 0.0),
            face(&format!("slab {k} top"), slab + y, z, t, 0.0),
            face(&format!("slab {k} back"), slab, y, t, 0.0),
            face(&format!("slab {k} front"), slab + z, t, y, 0.0),
        ]);
    }
    surfaces.push(face(
        "panel",
        DVec3::new(0.3, 1.0 - 1e-3, 0.3),
        x * 0.4,
        z * 0.4,
        5.0,
    ));
    Scene::new(surfaces)
}

/// [`rooms_in_a_row`] with its floor laid in strips `strip` wide along z, as many as fill it:
/// at a width dividing [`WALL`] and 1 m, seams fall on both feet of every slab, where no
/// contact cuts a strip, yet the strips on its two sides touch the same wall.
pub fn rooms_in_a_row_on_strips(rooms: usize, strip: f64) -> Scene {
    let mut scene = rooms_in_a_row(rooms);
    let floor = scene.surfaces.remove(0);
    let width = (floor.vertices[3] - floor.vertices[0]).length();
    let count = (width / strip).round().max(1.0) as usize;
    let (x, z) = (DVec3::X, DVec3::Z);
    scene.surfaces.extend((0..count).map(|i| {
        face(
            &format!("floor strip {i}"),
            x * (width * i as f64 / count as f64),
            z,
            x * (width / count as f64),
            0.0,
        )
    }));
    scene
}

/// Which room of [`rooms_in_a_row`] a point lies in (its x beyond the walls), or `None` inside a
/// wall.
pub fn room_of(point: DVec3) -> Option<usize> {
    let k = (point.x / (1.0 + WALL)).floor().max(0.0);
    (point.x - k * (1.0 + WALL) <= 1.0 + 1e-9).then_some(k as usize)
}

/// A closed 1 m room (inward faces) lit by a 0.2 m panel a millimetre under its ceiling, with
/// `extra` surfaces added.
pub fn lit_room(extra: Vec<Surface>) -> Scene {
    let (x, y, z) = (DVec3::X, DVec3::Y, DVec3::Z);
    let o = DVec3::ZERO;
    let mut surfaces = vec![
        face("floor", o, z, x, 0.0),
        face("ceiling", y, x, z, 0.0),
        face("left", o, y, z, 0.0),
        face("right", x, z, y, 0.0),
        face("back", o, x, y, 0.0),
        face("front", z, y, x, 0.0),
        face(
            "panel",
            DVec3::new(0.4, 1.0 - 1e-3, 0.4),
            x * 0.2,
            z * 0.2,
            10.0,
        ),
    ];
    surfaces.extend(extra);
    Scene::new(surfaces)
}

/// [`lit_room`] with a cube of side `side` standing in the middle of its floor (no bottom: the
/// floor under it is enclosed).
pub fn room_with_a_cube(side: f64) -> Scene {
    let (x, y, z) = (DVec3::X, DVec3::Y, DVec3::Z);
    let lo = 0.5 - 0.5 * side;
    let corner = DVec3::new(lo, 0.0, lo);
    lit_room(vec![
        face("cube_top", corner + y * side, z * side, x * side, 0.0),
        face("cube_left", corner, z * side, y * side, 0.0),
        face("cube_right", corner + x * side, y * side, z * side, 0.0),
        face("cube_back", corner, y * side, x * side, 0.0),
        face("cube_front", corner + z * side, x * side, y * side, 0.0),
    ])
}

/// Two faces to add to [`lit_room`]: a decal lying exactly on the floor over its middle
/// (0.2 < x, z < 0.8), and the whole floor again (a mesh exported twice). Each must read the
/// light of the room's single floor.
pub fn decal_and_duplicate() -> Vec<Surface> {
    let (o, x, z) = (DVec3::ZERO, DVec3::X, DVec3::Z);
    vec![
        face("decal", DVec3::new(0.2, 0.0, 0.2), z * 0.6, x * 0.6, 0.0),
        face("floor again", o, z, x, 0.0),
    ]
}

/// [`lit_room`] with its floor made of two tiles that overlap, in one plane: tile a over
/// x < 0.6, tile b over x > 0.4. Each must read the light of the room's single floor, in the
/// overlap too.
pub fn overlapping_tiles() -> Scene {
    let (x, z) = (DVec3::X, DVec3::Z);
    let mut scene = lit_room(vec![]);
    scene.surfaces.remove(0);
    scene.surfaces.extend([
        face("floor a", DVec3::ZERO, z, x * 0.6, 0.0),
        face("floor b", x * 0.4, z, x * 0.6, 0.0),
    ]);
    scene
}

/// [`lit_room`] with its floor cut into `strips` strips along z, each 1 m by 1/`strips` (at
/// 1,000, slivers of aspect 1000:1). Each must read the light of the room's single floor.
pub fn slivered_floor(strips: usize) -> Scene {
    let (x, z) = (DVec3::X, DVec3::Z);
    let strips = strips.max(1);
    let width = 1.0 / strips as f64;
    let mut scene = lit_room(vec![]);
    scene.surfaces.remove(0);
    scene.surfaces.extend((0..strips).map(|i| {
        face(
            &format!("floor strip {i}"),
            x * (i as f64 * width),
            z,
            x * width,
            0.0,
        )
    }));
    scene
}

/// [`lit_room`] with a one-sided 0.4 m shelf halfway up, facing the floor: the light sees only
/// its back, which stops and absorbs what reaches it.
pub fn one_sided_shelf() -> Scene {
    let (x, z) = (DVec3::X, DVec3::Z);
    lit_room(vec![face(
        "shelf",
        DVec3::new(0.3, 0.5, 0.3),
        x * 0.4,
        z * 0.4,
        0.0,
    )])
}

/// A directional light: the unit direction toward it and its illuminance (lux).
#[derive(Clone, Copy, Debug)]
pub struct Sun {
    pub to_sun: DVec3,
    pub lux: f64,
}

impl Sun {
    /// The sun as a glTF directional light (KHR_lights_punctual, white), to export with the scene.
    pub fn light(&self) -> crate::io::gltf_export::ExportLight {
        crate::io::gltf_export::ExportLight {
            name: "sun".into(),
            kind: "directional",
            colour: [1.0, 1.0, 1.0],
            intensity: self.lux as f32,
            range: None,
            cone: None,
            position: DVec3::new(0.0, 10.0, 0.0),
            direction: -self.to_sun,
            layer: None,
        }
    }
}

/// The millimetre triangles' edge in [`huge_and_tiny`].
pub const TINY: f64 = 1e-3;

/// A square ground `half_width` × 2 on a side in a [`Sun`], with two [`TINY`] triangles on it:
/// one lying a tenth of a millimetre over it at (3, 3), one standing on it at (−2, −2), facing
/// +x. The ground and the lying triangle see the sun and the sky only: E = E_sun (n·l). The
/// standing one also sees the lit ground below its horizon: E = E_sun (n·l) + ρ E_ground / 2
/// (the view factor from a vertical element to an infinite plane is 1/2; the ground's finite
/// size and the half millimetre the triangle stands up take a 10⁻⁴ of it away at
/// `half_width` ≥ 5). `half_width` must exceed 3.
pub fn huge_and_tiny(half_width: f64) -> (Scene, Sun, [(&'static str, f64); 3]) {
    let surface = |name: &str, vertices: Vec<DVec3>| {
        Surface::new(name, vertices, DVec3::splat(ALBEDO), DVec3::ZERO)
    };
    let h = half_width;
    let scene = Scene::new(vec![
        surface(
            "ground",
            vec![
                DVec3::new(-h, 0.0, -h),
                DVec3::new(-h, 0.0, h),
                DVec3::new(h, 0.0, h),
                DVec3::new(h, 0.0, -h),
            ],
        ),
        surface(
            "lying",
            vec![
                DVec3::new(3.0, 1e-4, 3.0),
                DVec3::new(3.0, 1e-4, 3.0 + TINY),
                DVec3::new(3.0 + TINY, 1e-4, 3.0),
            ],
        ),
        surface(
            "standing",
            vec![
                DVec3::new(-2.0, 5e-4, -2.0),
                DVec3::new(-2.0, 5e-4, -2.0 - TINY),
                DVec3::new(-2.0, 5e-4 + TINY, -2.0 - 0.5 * TINY),
            ],
        ),
    ]);
    let sun = Sun {
        to_sun: DVec3::new(1.0, 2.0, 0.5).normalize(),
        lux: 1000.0,
    };
    let ground = sun.lux * sun.to_sun.y;
    let answers = [
        ("ground", ground),
        ("lying", ground),
        ("standing", sun.lux * sun.to_sun.x + 0.5 * ALBEDO * ground),
    ];
    (scene, sun, answers)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_hard_case_is_a_valid_scene() {
        for scene in [
            rooms_in_a_row(1),
            rooms_in_a_row(4),
            room_with_a_cube(0.3),
            lit_room(decal_and_duplicate()),
            one_sided_shelf(),
            slivered_floor(1000),
            overlapping_tiles(),
            huge_and_tiny(5.0).0,
        ] {
            scene.validate().expect("a valid scene");
        }
        assert_eq!(rooms_in_a_row(4).surfaces.len(), 6 + 3 * 6 + 1);
        assert_eq!(room_of(DVec3::new(0.5, 0.0, 0.5)), Some(0));
        assert_eq!(room_of(DVec3::new(1.01, 0.0, 0.5)), None);
        assert_eq!(room_of(DVec3::new(1.03, 0.0, 0.5)), Some(1));
        assert_eq!(room_of(DVec3::new(3.1, 0.0, 0.5)), Some(3));
    }
}
