//! A furnished room, for scale: the larger bundled scene.
//!
//! A 5 × 2.8 × 4 m room (y up) lit by a ceiling panel and a window-sized warm emitter on one wall,
//! with a bed and two pillows, a table with a vase and a bowl of fruit, four chairs, a sofa under
//! the window with a floor lamp beside it, a potted plant, a round rug, and a bookshelf whose
//! shelves hold rows of books. The straight pieces are axis-aligned boxes; the round ones are
//! surfaces of revolution about a vertical axis ([`lathe`]), whose facets between two rings are
//! exactly planar trapezoids (each is symmetric about the meridian plane through its middle), so
//! every polygon is planar and convex as the scene model requires. Every piece is closed with its
//! faces pointing outward (the room's point inward), so the scene is closed and consistently
//! wound. [`furnished_room`] with [`ROUND_DETAIL`] (the bundled asset) has about 17,000 polygons,
//! 35,000 triangles once triangulated.

use glam::DVec3;

use crate::core::scene::{Scene, Surface};

const WALL: DVec3 = DVec3::new(0.75, 0.73, 0.70);
const FLOOR: DVec3 = DVec3::new(0.45, 0.33, 0.22);
const WOOD: DVec3 = DVec3::new(0.55, 0.38, 0.24);
const FABRIC: DVec3 = DVec3::new(0.25, 0.35, 0.55);
const LINEN: DVec3 = DVec3::new(0.80, 0.78, 0.74);

/// The six faces of the box [min, max], wound to face outward (or inward for the room shell).
fn box_faces(
    name: &str,
    min: DVec3,
    max: DVec3,
    albedo: DVec3,
    inward: bool,
    out: &mut Vec<Surface>,
) {
    let corner = |x: usize, y: usize, z: usize| {
        DVec3::new([min.x, max.x][x], [min.y, max.y][y], [min.z, max.z][z])
    };
    // Each face counter-clockwise seen from outside the box.
    let faces = [
        (
            "x-",
            [
                corner(0, 0, 0),
                corner(0, 0, 1),
                corner(0, 1, 1),
                corner(0, 1, 0),
            ],
        ),
        (
            "x+",
            [
                corner(1, 0, 0),
                corner(1, 1, 0),
                corner(1, 1, 1),
                corner(1, 0, 1),
            ],
        ),
        (
            "y-",
            [
                corner(0, 0, 0),
                corner(1, 0, 0),
                corner(1, 0, 1),
                corner(0, 0, 1),
            ],
        ),
        (
            "y+",
            [
                corner(0, 1, 0),
                corner(0, 1, 1),
                corner(1, 1, 1),
                corner(1, 1, 0),
            ],
        ),
        (
            "z-",
            [
                corner(0, 0, 0),
                corner(0, 1, 0),
                corner(1, 1, 0),
                corner(1, 0, 0),
            ],
        ),
        (
            "z+",
            [
                corner(0, 0, 1),
                corner(1, 0, 1),
                corner(1, 1, 1),
                corner(0, 1, 1),
            ],
        ),
    ];
    for (side, quad) in faces {
        let mut vertices = quad.to_vec();
        if inward {
            vertices.reverse();
        }
        out.push(Surface::new(
            format!("{name}_{side}"),
            vertices,
            albedo,
            DVec3::ZERO,
        ));
    }
}

/// A closed surface of revolution about the vertical axis through `base`: `profile` lists
/// (radius, height above `base`) from the bottom pole (radius 0) up to the top pole (radius 0),
/// turned in `segments` steps. Facets between consecutive rings are planar trapezoids (triangles
/// at a pole), wound to face outward: with the profile running bottom → outside → top, outward is
/// to the right of its direction of travel, and each facet lists ring i, ring i + 1 at the same
/// angle, then ring i + 1 and ring i at the next angle. Each facet is named `{name}_{ring}_{step}`.
pub fn lathe(
    name: &str,
    base: DVec3,
    profile: &[(f64, f64)],
    segments: usize,
    albedo: DVec3,
    out: &mut Vec<Surface>,
) {
    let at = |(radius, height): (f64, f64), step: usize| {
        let angle = std::f64::consts::TAU * (step % segments) as f64 / segments as f64;
        base + DVec3::new(radius * angle.cos(), height, radius * angle.sin())
    };
    for ring in 0..profile.len().saturating_sub(1) {
        let (a, b) = (profile[ring], profile[ring + 1]);
        if a == b {
            continue;
        }
        for step in 0..segments {
            let mut vertices = vec![at(a, step), at(b, step), at(b, step + 1), at(a, step + 1)];
            if b.0 == 0.0 {
                vertices.remove(2);
            }
            if a.0 == 0.0 {
                vertices.remove(if b.0 == 0.0 { 2 } else { 3 });
            }
            if vertices.len() < 3 {
                continue;
            }
            out.push(Surface::new(
                format!("{name}_{ring}_{step}"),
                vertices,
                albedo,
                DVec3::ZERO,
            ));
        }
    }
}

/// An ellipsoid of horizontal radius `radius` and vertical semi-axis `half_height` resting on
/// `base` (its bottom pole there), as a [`lathe`] of `rings` bands.
fn spheroid(
    name: &str,
    base: DVec3,
    (radius, half_height): (f64, f64),
    rings: usize,
    segments: usize,
    albedo: DVec3,
    out: &mut Vec<Surface>,
) {
    let profile: Vec<(f64, f64)> = (0..=rings)
        .map(|k| {
            let polar = std::f64::consts::PI * k as f64 / rings as f64;
            let r = if k == 0 || k == rings {
                0.0
            } else {
                radius * polar.sin()
            };
            (r, half_height * (1.0 - polar.cos()))
        })
        .collect();
    lathe(name, base, &profile, segments, albedo, out);
}

/// Rings and steps of the round furniture in the bundled room.
pub const ROUND_DETAIL: RoundDetail = RoundDetail {
    rings: 32,
    segments: 64,
};

/// How finely the round pieces are tessellated: bands along the profile and steps around.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RoundDetail {
    pub rings: usize,
    pub segments: usize,
}

/// The six faces of the closed box [0, size]³, all facing inward, in the order bottom (z = 0),
/// front (y = 0), back (y = 1), left (x = 0), right (x = 1), top (z = 1), each with `albedo` and
/// `emission`: the closed-form test scene (uniform ρ and E give B = πE/(1 − ρ) everywhere).
pub fn closed_box(size: f64, albedo: DVec3, emission: DVec3) -> Scene {
    let v = |x: f64, y: f64, z: f64| DVec3::new(x, y, z) * size;
    let faces = [
        (
            "bottom",
            [v(0., 0., 0.), v(1., 0., 0.), v(1., 1., 0.), v(0., 1., 0.)],
        ),
        (
            "front",
            [v(0., 0., 0.), v(0., 0., 1.), v(1., 0., 1.), v(1., 0., 0.)],
        ),
        (
            "back",
            [v(0., 1., 0.), v(1., 1., 0.), v(1., 1., 1.), v(0., 1., 1.)],
        ),
        (
            "left",
            [v(0., 0., 0.), v(0., 1., 0.), v(0., 1., 1.), v(0., 0., 1.)],
        ),
        (
            "right",
            [v(1., 0., 0.), v(1., 0., 1.), v(1., 1., 1.), v(1., 1., 0.)],
        ),
        (
            "top",
            [v(0., 0., 1.), v(0., 1., 1.), v(1., 1., 1.), v(1., 0., 1.)],
        ),
    ];
    Scene::new(
        faces
            .iter()
            .map(|(name, q)| Surface::new(*name, q.to_vec(), albedo, emission))
            .collect(),
    )
}

/// The furnished room; `books_per_shelf` (≥ 0) scales the polygon count by six faces a book,
/// `round` the tessellation of the round pieces (`None` leaves them out: boxes only).
///
/// Long because it is data: each piece of furniture is a few lines of boxes, in the order a
/// reader walks the room.
pub fn furnished_room(books_per_shelf: usize, round: Option<RoundDetail>) -> Scene {
    let v = DVec3::new;
    let mut s = Vec::new();
    box_faces(
        "room",
        v(0.0, 0.0, 0.0),
        v(5.0, 2.8, 4.0),
        WALL,
        true,
        &mut s,
    );
    // The floor gets its own albedo.
    if let Some(floor) = s.iter_mut().find(|f| f.name == "room_y-") {
        floor.albedo = FLOOR;
    }
    // Ceiling panel, 1 cm below the ceiling, facing down; a warm "window" 1 cm off the x = 0 wall,
    // facing into the room (+x).
    s.push(Surface::new(
        "ceiling_light",
        vec![
            v(2.0, 2.79, 1.6),
            v(3.0, 2.79, 1.6),
            v(3.0, 2.79, 2.4),
            v(2.0, 2.79, 2.4),
        ],
        LINEN,
        DVec3::new(12.0, 11.0, 9.5),
    ));
    s.push(Surface::new(
        "window",
        vec![
            v(0.01, 1.0, 1.2),
            v(0.01, 2.2, 1.2),
            v(0.01, 2.2, 2.8),
            v(0.01, 1.0, 2.8),
        ],
        LINEN,
        DVec3::new(3.0, 2.6, 2.0),
    ));
    // Bed: frame and mattress.
    box_faces(
        "bed_frame",
        v(3.2, 0.0, 0.2),
        v(4.8, 0.3, 2.3),
        WOOD,
        false,
        &mut s,
    );
    box_faces(
        "mattress",
        v(3.25, 0.3, 0.25),
        v(4.75, 0.5, 2.25),
        LINEN,
        false,
        &mut s,
    );
    // Table with four legs and four chairs.
    box_faces(
        "table_top",
        v(1.2, 0.72, 2.6),
        v(2.4, 0.76, 3.4),
        WOOD,
        false,
        &mut s,
    );
    for (i, (x, z)) in [(1.25, 2.65), (2.31, 2.65), (1.25, 3.31), (2.31, 3.31)]
        .iter()
        .enumerate()
    {
        box_faces(
            &format!("table_leg{i}"),
            v(*x, 0.0, *z),
            v(x + 0.04, 0.72, z + 0.04),
            WOOD,
            false,
            &mut s,
        );
    }
    for (i, (x, z)) in [(1.35, 2.1), (1.85, 2.1), (1.35, 3.5), (1.85, 3.5)]
        .iter()
        .enumerate()
    {
        box_faces(
            &format!("chair{i}_seat"),
            v(*x, 0.42, *z),
            v(x + 0.4, 0.46, z + 0.4),
            WOOD,
            false,
            &mut s,
        );
        let back_z = if *z < 3.0 { *z } else { z + 0.36 };
        box_faces(
            &format!("chair{i}_back"),
            v(*x, 0.46, back_z),
            v(x + 0.4, 0.9, back_z + 0.04),
            WOOD,
            false,
            &mut s,
        );
        for (j, (dx, dz)) in [(0.0, 0.0), (0.36, 0.0), (0.0, 0.36), (0.36, 0.36)]
            .iter()
            .enumerate()
        {
            box_faces(
                &format!("chair{i}_leg{j}"),
                v(x + dx, 0.0, z + dz),
                v(x + dx + 0.04, 0.42, z + dz + 0.04),
                WOOD,
                false,
                &mut s,
            );
        }
    }
    // Sofa along the x = 0 wall, under the window.
    box_faces(
        "sofa_base",
        v(0.1, 0.0, 0.3),
        v(0.85, 0.42, 2.5),
        FABRIC,
        false,
        &mut s,
    );
    box_faces(
        "sofa_back",
        v(0.1, 0.42, 0.3),
        v(0.3, 0.85, 2.5),
        FABRIC,
        false,
        &mut s,
    );
    // Bookshelf against the x = 5 wall: sides, four shelves, books.
    let (x0, x1) = (4.6, 4.95);
    box_faces(
        "shelf_side_a",
        v(x0, 0.0, 2.7),
        v(x1, 2.0, 2.72),
        WOOD,
        false,
        &mut s,
    );
    box_faces(
        "shelf_side_b",
        v(x0, 0.0, 3.88),
        v(x1, 2.0, 3.9),
        WOOD,
        false,
        &mut s,
    );
    for k in 0..4 {
        let y = 0.1 + 0.5 * k as f64;
        box_faces(
            &format!("shelf{k}"),
            v(x0, y, 2.72),
            v(x1, y + 0.02, 3.88),
            WOOD,
            false,
            &mut s,
        );
        let width = 1.14 / books_per_shelf.max(1) as f64;
        for b in 0..books_per_shelf {
            let z = 2.73 + b as f64 * width;
            let height = 0.25 + 0.1 * ((b * 7 + k * 3) % 5) as f64 / 4.0;
            let tint = [FABRIC, WOOD, LINEN, DVec3::new(0.6, 0.15, 0.12)][(b + k) % 4];
            box_faces(
                &format!("book{k}_{b}"),
                v(x0 + 0.02, y + 0.02, z),
                v(x1 - 0.03, y + 0.02 + height, z + width * 0.9),
                tint,
                false,
                &mut s,
            );
        }
    }
    if let Some(detail) = round {
        round_pieces(detail, &mut s);
    }
    Scene::new(s)
}

/// The room's surfaces of revolution: pillows, vase, fruit, lamp, plant and rug.
///
/// Long because it is data: one lathe profile per piece.
fn round_pieces(detail: RoundDetail, s: &mut Vec<Surface>) {
    let v = DVec3::new;
    let RoundDetail { rings, segments } = detail;
    let smooth = |f: &dyn Fn(f64) -> (f64, f64)| -> Vec<(f64, f64)> {
        (0..=rings).map(|k| f(k as f64 / rings as f64)).collect()
    };
    // Two flattened pillows at the head of the bed, resting on the mattress (top y = 0.5).
    for (i, x) in [3.62, 4.38].iter().enumerate() {
        spheroid(
            &format!("pillow{i}"),
            v(*x, 0.5, 0.62),
            (0.3, 0.07),
            rings,
            segments,
            LINEN,
            s,
        );
    }
    // A vase on the table (top y = 0.76): flat foot, bulging body, narrow neck, closed lid.
    let mut vase = vec![(0.0, 0.0)];
    vase.extend(smooth(&|t| {
        let bulge = (std::f64::consts::PI * t).sin();
        (0.045 + 0.045 * bulge - 0.02 * t, 0.3 * t)
    }));
    vase.push((0.0, 0.3));
    lathe(
        "vase",
        v(1.55, 0.76, 2.85),
        &vase,
        segments,
        DVec3::new(0.20, 0.35, 0.60),
        s,
    );
    // A shallow bowl (a closed, flattened dish) with three pieces of fruit beside it.
    spheroid(
        "bowl",
        v(2.05, 0.76, 3.1),
        (0.14, 0.025),
        rings / 2,
        segments,
        LINEN,
        s,
    );
    for (i, (x, z, tint)) in [
        (1.85, 3.2, DVec3::new(0.70, 0.12, 0.08)),
        (1.95, 2.8, DVec3::new(0.55, 0.60, 0.10)),
        (2.25, 2.82, DVec3::new(0.80, 0.45, 0.05)),
    ]
    .iter()
    .enumerate()
    {
        spheroid(
            &format!("fruit{i}"),
            v(*x, 0.76, *z),
            (0.04, 0.04),
            rings / 2,
            segments / 2,
            *tint,
            s,
        );
    }
    // A floor lamp beside the sofa: base disc, a square pole (a round one this thin would be
    // slivers), and a closed conical shade.
    let lamp = v(0.45, 0.0, 2.85);
    lathe(
        "lamp_base",
        lamp,
        &[
            (0.0, 0.0),
            (0.08, 0.0),
            (0.15, 0.0),
            (0.15, 0.03),
            (0.08, 0.03),
            (0.0, 0.03),
        ],
        segments,
        LINEN,
        s,
    );
    box_faces(
        "lamp_pole",
        lamp + v(-0.015, 0.03, -0.015),
        lamp + v(0.015, 1.45, 0.015),
        WOOD,
        false,
        s,
    );
    lathe(
        "lamp_shade",
        lamp + v(0.0, 1.45, 0.0),
        &[
            (0.0, 0.0),
            (0.1, 0.0),
            (0.2, 0.0),
            (0.16, 0.15),
            (0.12, 0.3),
            (0.06, 0.3),
            (0.0, 0.3),
        ],
        segments,
        LINEN,
        s,
    );
    // A potted plant in the gap between rug and bed: a tapered pot and a round crown of leaves.
    lathe(
        "plant_pot",
        v(2.85, 0.0, 0.35),
        &[(0.0, 0.0), (0.12, 0.0), (0.16, 0.3), (0.0, 0.3)],
        segments,
        DVec3::new(0.55, 0.30, 0.20),
        s,
    );
    spheroid(
        "plant_leaves",
        v(2.85, 0.3, 0.35),
        (0.28, 0.3),
        rings,
        segments,
        DVec3::new(0.12, 0.35, 0.10),
        s,
    );
    // A round rug 1 cm thick in front of the sofa, in rings so that no facet is a sliver.
    let radii = [0.2, 0.4, 0.6, 0.8];
    let mut rug = vec![(0.0, 0.0)];
    rug.extend(radii.iter().map(|r| (*r, 0.0)));
    rug.extend(radii.iter().rev().map(|r| (*r, 0.01)));
    rug.push((0.0, 0.01));
    lathe(
        "rug",
        v(2.1, 0.0, 1.15),
        &rug,
        segments,
        DVec3::new(0.55, 0.20, 0.18),
        s,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_room_is_valid_and_scales_with_its_books() {
        let room = furnished_room(60, Some(ROUND_DETAIL));
        room.validate().unwrap();
        assert!(room.surfaces.len() > 12_000, "{}", room.surfaces.len());
        assert_eq!(
            furnished_room(61, Some(ROUND_DETAIL)).surfaces.len(),
            room.surfaces.len() + 4 * 6
        );
        let boxes = furnished_room(60, None);
        boxes.validate().unwrap();
        assert!(boxes.surfaces.len() < 2000);
        let floor = room.surfaces.iter().find(|s| s.name == "room_y-").unwrap();
        assert!((floor.normal() - DVec3::Y).length() < 1e-12);
        let top = room
            .surfaces
            .iter()
            .find(|s| s.name == "mattress_y+")
            .unwrap();
        assert!((top.normal() - DVec3::Y).length() < 1e-12);
        assert!(room.emitted_power().min_element() > 0.0);
        // Both emitters face into the room: the ceiling panel down, the window away from its
        // wall (it faced the wall until a test said so, and lit only the 1 cm behind it).
        for (name, facing) in [("ceiling_light", DVec3::NEG_Y), ("window", DVec3::X)] {
            let emitter = room.surfaces.iter().find(|s| s.name == name).unwrap();
            assert!((emitter.normal() - facing).length() < 1e-12, "{name}");
        }
    }
}
