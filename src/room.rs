//! A furnished room built from boxes, for scale: the larger bundled scene.
//!
//! A 5 × 2.8 × 4 m room (y up) lit by a ceiling panel and a window-sized warm emitter on one wall,
//! with a bed, a table and four chairs, a sofa under the window, and a bookshelf whose shelves hold rows of books.
//! Every piece is an axis-aligned box whose six faces point outward (the room's point inward), so
//! the scene is closed and consistently wound. `books_per_shelf` sets the size: the default gives
//! about 2,000 polygons.

use glam::DVec3;

use crate::scene::{Scene, Surface};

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

/// The furnished room; `books_per_shelf` (≥ 0) scales the polygon count by six faces a book.
pub fn furnished_room(books_per_shelf: usize) -> Scene {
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
    // Ceiling panel, 1 cm below the ceiling, facing down; a warm "window" 1 cm off the x = 0 wall.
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
            v(0.01, 1.0, 2.8),
            v(0.01, 2.2, 2.8),
            v(0.01, 2.2, 1.2),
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
    Scene::new(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_room_is_valid_and_scales_with_its_books() {
        let room = furnished_room(60);
        room.validate().unwrap();
        assert!(room.surfaces.len() > 1500, "{}", room.surfaces.len());
        assert_eq!(
            furnished_room(61).surfaces.len(),
            room.surfaces.len() + 4 * 6
        );
        let floor = room.surfaces.iter().find(|s| s.name == "room_y-").unwrap();
        assert!((floor.normal() - DVec3::Y).length() < 1e-12);
        let top = room
            .surfaces
            .iter()
            .find(|s| s.name == "mattress_y+")
            .unwrap();
        assert!((top.normal() - DVec3::Y).length() < 1e-12);
        assert!(room.emitted_power().min_element() > 0.0);
    }
}
