//! A family of generated game levels for measuring how a bake's cost grows with the scene.
//!
//! A level is a grid of rooms, 8 m square and 4 m high, with walls 0.3 m thick between them: each
//! wall to a neighbour has an arched doorway (its reveal and arch soffit modelled through the
//! wall), each room four columns standing on its floor and a square skylight in its ceiling. A
//! sun shines in through the skylights; the floors carry a checkerboard base-colour texture
//! (TEXCOORD_0). Each room's floor, ceiling, walls and columns are separate meshes, so a level of
//! n rooms has 4n mesh instances, as a real level has many meshes. The rooms are identical, so
//! the triangle count grows linearly with the rooms ([`TRIANGLES_PER_ROOM`]) while every room
//! has the same light, which is what a scaling measurement needs: cost per triangle at constant
//! detail.
//!
//! Data flow: [`level`] → an [`ExportScene`] → `.glb` bytes ([`glb_bytes`]) that
//! `radiosity bake` reads like any other scene. Y up, metres.

use glam::{DMat4, DVec3};

use crate::io::gltf_export::{
    ExportLight, ExportMaterial, ExportMesh, ExportPrimitive, ExportScene,
};

/// Room interior side and height, and wall thickness (metres).
const ROOM: f64 = 8.0;
const HEIGHT: f64 = 4.0;
const WALL: f64 = 0.3;
/// The skylight's half side, the doorway's half width and the height where its arch springs.
const SKYLIGHT: f64 = 1.5;
const DOOR_HALF: f64 = 1.0;
const DOOR_SPRING: f64 = 2.2;
/// Arch segments, and the columns' sides and rings.
const ARCH_SEGMENTS: usize = 16;
const COLUMN_SIDES: usize = 32;
const COLUMN_RINGS: usize = 8;
const COLUMN_RADIUS: f64 = 0.25;

/// Triangles per room (a room inside the grid: four arched walls).
pub const TRIANGLES_PER_ROOM: usize = 4 * COLUMN_SIDES * COLUMN_RINGS * 2 // columns
    + 2 // floor
    + 8 // ceiling around the skylight
    + 4 * 2 * (2 + ARCH_SEGMENTS) // the four walls' faces around their doorways
    + 2 * 2 * (2 + ARCH_SEGMENTS); // the reveals this room owns (its +x and +z walls)

/// A level of `rooms_x` × `rooms_z` rooms.
pub fn level(rooms_x: usize, rooms_z: usize) -> ExportScene {
    let mut scene = ExportScene {
        materials: materials(),
        images: vec![crate::io::gltf_export::ExportImage::repeating(
            checkerboard_png(),
        )],
        lights: vec![ExportLight {
            name: "sun".into(),
            kind: "directional",
            colour: [1.0, 0.95, 0.85],
            intensity: 5.0,
            range: None,
            cone: None,
            position: DVec3::new(0.0, 50.0, 0.0),
            direction: DVec3::new(0.25, -1.0, 0.15).normalize(),
            layer: None,
        }],
        ..Default::default()
    };
    for i in 0..rooms_x {
        for j in 0..rooms_z {
            let neighbours = Neighbours {
                west: i > 0,
                east: i + 1 < rooms_x,
                north: j > 0,
                south: j + 1 < rooms_z,
            };
            room(&mut scene, i, j, neighbours);
        }
    }
    scene
}

/// The smallest near-square level with at least `triangles` triangles.
pub fn level_with_triangles(triangles: usize) -> ExportScene {
    let (x, z) = grid_for(triangles);
    level(x, z)
}

/// Rooms along x and z for at least `triangles` triangles (interior rooms' count; border rooms
/// have fewer reveals, so the level's exact count is a little lower per room).
pub fn grid_for(triangles: usize) -> (usize, usize) {
    let rooms = triangles.div_ceil(TRIANGLES_PER_ROOM).max(1);
    let x = (rooms as f64).sqrt().ceil() as usize;
    (x, rooms.div_ceil(x))
}

#[derive(Clone, Copy)]
struct Neighbours {
    west: bool,
    east: bool,
    north: bool,
    south: bool,
}

const FLOOR: usize = 0;
const WALLS: usize = 1;
const CEILING: usize = 2;
const STONE: usize = 3;

fn materials() -> Vec<ExportMaterial> {
    let diffuse = |name: &str, colour: [f32; 3], texture: Option<(usize, u32)>| ExportMaterial {
        name: name.into(),
        base_colour_factor: [colour[0], colour[1], colour[2], 1.0],
        base_colour_texture: texture,
        emissive_factor: [0.0; 3],
        emissive_texture: None,
        emissive_strength: 1.0,
        metallic: 0.0,
        roughness: 1.0,
    };
    vec![
        diffuse("floor", [1.0, 1.0, 1.0], Some((0, 0))),
        diffuse("plaster", [0.7, 0.62, 0.5], None),
        diffuse("ceiling", [0.6, 0.6, 0.6], None),
        diffuse("stone", [0.55, 0.5, 0.45], None),
    ]
}

/// A 64 × 64 checkerboard of 8-texel squares, two warm greys (sRGB), as PNG.
fn checkerboard_png() -> Vec<u8> {
    let image = image::RgbaImage::from_fn(64, 64, |x, y| {
        if (x / 8 + y / 8) % 2 == 0 {
            image::Rgba([200, 180, 150, 255])
        } else {
            image::Rgba([90, 80, 70, 255])
        }
    });
    let mut bytes = Vec::new();
    image
        .write_to(
            &mut std::io::Cursor::new(&mut bytes),
            image::ImageFormat::Png,
        )
        .expect("a PNG encodes into memory");
    bytes
}

/// Triangles of one material, in world space, with flat normals.
#[derive(Default)]
struct Builder {
    primitive: ExportPrimitive,
}

impl Builder {
    /// A convex planar polygon facing `facing` (its winding is chosen to), with TEXCOORD_0
    /// from `uv` where the primitive carries one.
    fn polygon(
        &mut self,
        vertices: &[DVec3],
        facing: DVec3,
        uv: Option<&dyn Fn(DVec3) -> [f32; 2]>,
    ) {
        let mut vertices = vertices.to_vec();
        let normal = (vertices[1] - vertices[0]).cross(vertices[2] - vertices[0]);
        if normal.dot(facing) < 0.0 {
            vertices.reverse();
        }
        let normal = facing.normalize().as_vec3().to_array();
        let p = &mut self.primitive;
        let first = p.positions.len() as u32;
        for v in &vertices {
            p.positions.push(v.as_vec3().to_array());
            p.normals.get_or_insert_with(Vec::new).push(normal);
            if let Some(uv) = uv {
                p.uv0.get_or_insert_with(Vec::new).push(uv(*v));
            }
        }
        for k in 1..vertices.len() as u32 - 1 {
            p.indices.extend([first, first + k, first + k + 1]);
        }
    }

    fn mesh(self, name: String, material: usize) -> ExportMesh {
        let mut primitive = self.primitive;
        primitive.material = Some(material);
        ExportMesh {
            node_name: name.clone(),
            mesh_name: name,
            world_from_local: DMat4::IDENTITY,
            primitives: vec![primitive],
            occluder_only: false,
            light_layer: None,
        }
    }
}

fn room(scene: &mut ExportScene, i: usize, j: usize, neighbours: Neighbours) {
    let pitch = ROOM + WALL;
    let (x0, z0) = (i as f64 * pitch, j as f64 * pitch);
    let (x1, z1) = (x0 + ROOM, z0 + ROOM);
    let centre = DVec3::new(x0 + ROOM / 2.0, 0.0, z0 + ROOM / 2.0);
    let at = |x: f64, y: f64, z: f64| DVec3::new(x, y, z);
    let name = |part: &str| format!("room_{i}_{j}_{part}");

    let mut floor = Builder::default();
    let uv = |v: DVec3| [(v.x / 2.0) as f32, (v.z / 2.0) as f32];
    floor.polygon(
        &[
            at(x0, 0.0, z0),
            at(x0, 0.0, z1),
            at(x1, 0.0, z1),
            at(x1, 0.0, z0),
        ],
        DVec3::Y,
        Some(&uv),
    );
    scene.meshes.push(floor.mesh(name("floor"), FLOOR));

    // The ceiling: a frame of four quads around the skylight.
    let mut ceiling = Builder::default();
    let (sx0, sx1) = (centre.x - SKYLIGHT, centre.x + SKYLIGHT);
    let (sz0, sz1) = (centre.z - SKYLIGHT, centre.z + SKYLIGHT);
    for quad in [
        [(x0, z0), (x1, z0), (x1, sz0), (x0, sz0)],
        [(x0, sz1), (x1, sz1), (x1, z1), (x0, z1)],
        [(x0, sz0), (sx0, sz0), (sx0, sz1), (x0, sz1)],
        [(sx1, sz0), (x1, sz0), (x1, sz1), (sx1, sz1)],
    ] {
        let vertices: Vec<DVec3> = quad.iter().map(|&(x, z)| at(x, HEIGHT, z)).collect();
        ceiling.polygon(&vertices, DVec3::NEG_Y, None);
    }
    scene.meshes.push(ceiling.mesh(name("ceiling"), CEILING));

    // Walls, each face on the room's side facing in; the reveals through the wall belong to
    // the room on its −x or −z side.
    let mut walls = Builder::default();
    let sides = [
        (at(x0, 0.0, z1), DVec3::X, neighbours.west, false),
        (at(x1, 0.0, z0), DVec3::NEG_X, neighbours.east, true),
        (at(x0, 0.0, z0), DVec3::Z, neighbours.north, false),
        (at(x1, 0.0, z1), DVec3::NEG_Z, neighbours.south, true),
    ];
    for (origin, inward, doorway, owns_reveal) in sides {
        wall(&mut walls, origin, inward, doorway, doorway && owns_reveal);
    }
    scene.meshes.push(walls.mesh(name("walls"), WALLS));

    let mut columns = Builder::default();
    for (dx, dz) in [(-2.5, -2.5), (2.5, -2.5), (-2.5, 2.5), (2.5, 2.5)] {
        column(&mut columns, centre + DVec3::new(dx, 0.0, dz));
    }
    scene.meshes.push(columns.mesh(name("columns"), STONE));
}

/// A wall face `ROOM` wide from `origin` (its bottom corner), facing `inward`, with an arched
/// doorway in its middle where `doorway`, and the doorway's reveal through the wall where
/// `reveal`.
fn wall(out: &mut Builder, origin: DVec3, inward: DVec3, doorway: bool, reveal: bool) {
    // Along the wall so that (along × up) faces inward.
    let along = DVec3::Y.cross(inward);
    let point = |s: f64, t: f64| origin + along * s + DVec3::Y * t;
    if !doorway {
        out.polygon(
            &[
                point(0.0, 0.0),
                point(ROOM, 0.0),
                point(ROOM, HEIGHT),
                point(0.0, HEIGHT),
            ],
            inward,
            None,
        );
        return;
    }
    let middle = ROOM / 2.0;
    let (left, right) = (middle - DOOR_HALF, middle + DOOR_HALF);
    out.polygon(
        &[
            point(0.0, 0.0),
            point(left, 0.0),
            point(left, HEIGHT),
            point(0.0, HEIGHT),
        ],
        inward,
        None,
    );
    out.polygon(
        &[
            point(right, 0.0),
            point(ROOM, 0.0),
            point(ROOM, HEIGHT),
            point(right, HEIGHT),
        ],
        inward,
        None,
    );
    // The arch from the left jamb over to the right: (s, t) along it.
    let arch: Vec<(f64, f64)> = (0..=ARCH_SEGMENTS)
        .map(|k| {
            let angle = std::f64::consts::PI * (1.0 - k as f64 / ARCH_SEGMENTS as f64);
            (
                middle + DOOR_HALF * angle.cos(),
                DOOR_SPRING + DOOR_HALF * angle.sin(),
            )
        })
        .collect();
    for pair in arch.windows(2) {
        let ((s0, t0), (s1, t1)) = (pair[0], pair[1]);
        out.polygon(
            &[
                point(s0, t0),
                point(s1, t1),
                point(s1, HEIGHT),
                point(s0, HEIGHT),
            ],
            inward,
            None,
        );
    }
    if !reveal {
        return;
    }
    let through = -inward * WALL;
    // The jambs, facing the doorway's middle, and the arch's soffit, facing its centre.
    for (s, facing) in [(left, along), (right, -along)] {
        let (a, b) = (point(s, 0.0), point(s, DOOR_SPRING));
        out.polygon(&[a, b, b + through, a + through], facing, None);
    }
    let centre = point(middle, DOOR_SPRING);
    for pair in arch.windows(2) {
        let (a, b) = (point(pair[0].0, pair[0].1), point(pair[1].0, pair[1].1));
        let facing = centre - (a + b) / 2.0;
        out.polygon(&[a, b, b + through, a + through], facing, None);
    }
}

/// A column from the floor to the ceiling: `COLUMN_SIDES` flat sides in `COLUMN_RINGS` rings,
/// facing out.
fn column(out: &mut Builder, base: DVec3) {
    let at = |side: usize, ring: usize| {
        let angle = std::f64::consts::TAU * (side % COLUMN_SIDES) as f64 / COLUMN_SIDES as f64;
        base + DVec3::new(
            COLUMN_RADIUS * angle.cos(),
            HEIGHT * ring as f64 / COLUMN_RINGS as f64,
            COLUMN_RADIUS * angle.sin(),
        )
    };
    for ring in 0..COLUMN_RINGS {
        for side in 0..COLUMN_SIDES {
            let quad = [
                at(side, ring),
                at(side + 1, ring),
                at(side + 1, ring + 1),
                at(side, ring + 1),
            ];
            let middle = (quad[0] + quad[2]) / 2.0;
            let outward = DVec3::new(middle.x - base.x, 0.0, middle.z - base.z);
            out.polygon(&quad, outward, None);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn triangles(scene: &ExportScene) -> usize {
        scene
            .meshes
            .iter()
            .flat_map(|m| &m.primitives)
            .map(|p| p.indices.len() / 3)
            .sum()
    }

    #[test]
    fn an_interior_room_has_the_documented_triangles_and_levels_grow_by_rooms() {
        // The middle room of 3 × 3 has all four doorways and both reveals.
        let (one, nine) = (triangles(&level(1, 1)), triangles(&level(3, 3)));
        assert!(one < TRIANGLES_PER_ROOM);
        assert!(nine <= 9 * TRIANGLES_PER_ROOM && nine > 8 * TRIANGLES_PER_ROOM);
        assert_eq!(level(3, 3).meshes.len(), 36);
        let (x, z) = grid_for(250_000);
        assert!(x * z * TRIANGLES_PER_ROOM >= 250_000);
        assert!(x.abs_diff(z) <= 1);
    }

    #[test]
    fn every_face_points_where_it_was_asked_to() {
        // Floors up, ceilings down, a column's sides away from its axis.
        let scene = level(2, 1);
        for mesh in &scene.meshes {
            let p = &mesh.primitives[0];
            for t in p.indices.chunks(3) {
                let v = |k: usize| DVec3::from(p.positions[t[k] as usize].map(f64::from));
                let winding = (v(1) - v(0)).cross(v(2) - v(0));
                let normal = DVec3::from(p.normals.as_ref().unwrap()[t[0] as usize].map(f64::from));
                assert!(winding.dot(normal) > 0.0, "{}", mesh.node_name);
            }
        }
    }
}
