//! Contact cuts: a surface cut along the lines where other surfaces stand on it, pass through it
//! or lie against it, before it is cut into patches and elements, so that no element straddles
//! a wall's foot, a block's foot or the outline of a panel lying against a ceiling.
//!
//! An element is one value: one that straddles a wall standing on the floor holds a mean of the
//! light on both sides, shoots it to both sides and hands it to the field's nodes on both sides,
//! so a closed, dark room next to a lit one shows the lit room's light along its walls. Cut at
//! the wall's two feet, the floor becomes the lit side, the strip under the wall (sealed:
//! [`crate::core::sealing`]) and the dark side, and each element holds the light of one side
//! only. Production bakers fix the texels afterwards (invalidating those that see back faces);
//! conforming the elements to the contacts fixes the solution itself, so every later phase —
//! the solve, the element field, the texels, the probes — reads light from the right side.
//!
//! Data flow: [`Scene`] → [`ContactCuts::find`] (per surface, the surfaces near it in a grid
//! over their bounds; each one that stands on or passes through its plane gives the line where
//! the two planes meet, kept where the other surface is within the sealing gap; each one lying
//! against it gives its outline's edges; the lines whose contact crosses the surface cut it, and
//! those of standing surfaces that only touch it still part clusters: [`ContactCuts::separates`])
//! → [`crate::core::patches::Discretization`] cuts each patch of the surface along the lines
//! whose contact crosses it ([`ContactCuts::cut`]) and then cuts every piece into elements.
//!
//! Limits: a line cuts a patch only where the contact's own segment crosses it, but then across
//! the whole patch (pieces stay convex); a patch keeps at most [`MAX_PIECES`]; a contact is
//! judged with the sealing gap, so surfaces nearer than it count as touching; pieces can be
//! narrow where a line passes near a patch's edge, and a narrow element catches few dome cells
//! (noisier); the pieces of a patch meet its neighbours with T-junctions, which the element
//! field makes continuous ([`crate::core::field`]).

use glam::DVec3;
use rayon::prelude::*;

use crate::core::coincident::Covers;
use crate::core::scene::Scene;

/// The most pieces one polygon (a patch) is cut into; further contacts leave its pieces as they
/// are (a patch under a dense clutter of props would otherwise become a heap of slivers).
pub const MAX_PIECES: usize = 64;

/// Planes closer than this to parallel (|cos| of the angle between normals) are parallel: a
/// surface parallel to another can lie against it but not stand on it.
const PARALLEL_COS: f64 = 0.9999;

/// Per surface, the contact lines that cut its patches (see the module docs).
#[derive(Clone, Debug, Default)]
pub struct ContactCuts {
    /// Per surface, its contact lines in the order of the surfaces that give them (empty: none,
    /// and for a scene found with no cuts at all, no entries).
    lines: Vec<Vec<Line>>,
    /// Per surface, the contact lines of surfaces standing on it or passing through it that cut
    /// nothing of it (a wall standing along its edge, or on the seam between it and a coplanar
    /// neighbour): they cut no piece, but a cluster must not grow across them
    /// ([`Self::separates`]).
    touching: Vec<Vec<Line>>,
    /// Pieces narrower than this are not cut off.
    width: f64,
    /// Coincident faces over part of a surface: its pieces under them are not modelled.
    covers: Covers,
}

/// One contact line in a surface's plane: the points p with `across · (p − origin) = 0`, where the
/// contact itself spans `along · (p − origin)` ∈ `span`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Line {
    origin: DVec3,
    along: DVec3,
    across: DVec3,
    span: (f64, f64),
    /// The cosine between this surface's normal and that of the surface giving the line: near
    /// 1 for a coplanar neighbour or a decal lying on it, near 0 for a wall standing on it.
    /// A line from a surface turning less than a cluster's angle parts no cluster
    /// ([`ContactCuts::separates`]).
    facing: f64,
}

impl ContactCuts {
    /// No cuts: every polygon stays whole.
    pub fn none() -> Self {
        Self::default()
    }

    /// The contact lines of `scene`, where surfaces within `gap` count as touching
    /// ([`crate::core::sealing::sealing_gap`]). Deterministic: each surface's lines are applied
    /// in the order of the surfaces that give them.
    pub fn find(scene: &Scene, gap: f64) -> Self {
        let grid = BoundsGrid::new(scene, gap);
        let width = 0.01 * gap;
        // Once per surface, not once per pair of neighbours.
        let normals: Vec<DVec3> = scene.surfaces.iter().map(|s| s.normal()).collect();
        let (lines, touching) = (0..scene.surfaces.len())
            .into_par_iter()
            .map(|s| {
                let lines = contact_lines(scene, &normals, s, &grid.near(scene, s), gap);
                // Only lines whose contact crosses the surface itself can cut a part of it.
                let (lines, mut touching): (Vec<Line>, Vec<Line>) = lines
                    .into_iter()
                    .partition(|line| split(&scene.surfaces[s].vertices, line, width).is_some());
                // Of those, only surfaces standing on it or passing through it part clusters: an
                // outline lying against it that cuts nothing, a back-to-back twin's say, would
                // part every seam of a two-sided sheet.
                touching.retain(|line| line.facing.abs() < PARALLEL_COS);
                (lines, touching)
            })
            .unzip();
        Self {
            lines,
            touching,
            width,
            covers: Covers::find(scene, gap),
        }
    }

    /// The coincident face whose light `point` (on surface `surface`) takes because the piece
    /// of `surface` under it is not modelled ([`Covers::covering`]), if any.
    pub fn covering(&self, surface: usize, point: DVec3) -> Option<u32> {
        self.covers.covering(surface, point)
    }

    /// Whether a part of `polygon` of surface `surface`, a piece of [`Self::cut`], lies under a
    /// coincident face and so is not modelled.
    pub fn is_covered(&self, surface: usize, piece: &[DVec3]) -> bool {
        self.covers.has_covers(surface)
            && self
                .covers
                .covering(surface, crate::core::geometry::centroid(piece))
                .is_some()
    }

    /// `polygon` (convex, a part of surface `surface`: a patch, a facet) cut by the surface's
    /// contact lines whose contact crosses it, or `None` where none does.
    pub fn cut(&self, surface: usize, polygon: &[DVec3]) -> Option<Vec<Vec<DVec3>>> {
        let lines = self.lines.get(surface)?;
        if lines.is_empty() {
            return None;
        }
        let pieces = cut(polygon, lines, self.width);
        (pieces.len() > 1).then_some(pieces)
    }

    /// Whether a contact line of surface `surface` (one that cuts it, or one of a surface
    /// standing on it that only touches it), given by a surface whose normal is further than
    /// `min_cos` (a cosine) from its own, runs between points `a` and `b` of its plane: the
    /// segment from `a` to `b` crosses the line, more than the cut width from either, within
    /// the contact's own span. Clusters grow only between members it does not separate
    /// ([`crate::core::patches::Discretization::uniform`]): never across a wall's foot, but
    /// across the gentle bend of a curved mesh and the outline of a decal.
    pub fn separates(&self, surface: usize, a: DVec3, b: DVec3, min_cos: f64) -> bool {
        let width = self.width;
        [&self.lines, &self.touching]
            .into_iter()
            .filter_map(|lines| lines.get(surface))
            .flatten()
            .filter(|line| line.facing < min_cos)
            .any(|line| {
                let (da, db) = (
                    line.across.dot(a - line.origin),
                    line.across.dot(b - line.origin),
                );
                if !((da > width && db < -width) || (da < -width && db > width)) {
                    return false;
                }
                let crossing = a + (b - a) * (da / (da - db));
                let x = line.along.dot(crossing - line.origin);
                x >= line.span.0 - width && x <= line.span.1 + width
            })
    }

    /// Whether surface `surface` has contact lines or covers at all (if not, [`Self::cut`] cuts
    /// nothing and no part of it is covered).
    pub fn cuts_anything(&self, surface: usize) -> bool {
        self.lines.get(surface).is_some_and(|l| !l.is_empty()) || self.covers.has_covers(surface)
    }

    /// How many surfaces have contact lines.
    pub fn cut_surfaces(&self) -> usize {
        self.lines.iter().filter(|l| !l.is_empty()).count()
    }
}

/// The contact lines of surface `s` from the surfaces `near` it, in their order (`normals`: every
/// surface's unit normal).
fn contact_lines(scene: &Scene, normals: &[DVec3], s: usize, near: &[u32], gap: f64) -> Vec<Line> {
    let surface = &scene.surfaces[s];
    let mut lines = Vec::new();
    let normal = normals[s];
    let Some(&origin) = surface.vertices.first() else {
        return lines;
    };
    if surface.vertices.len() < 3 || normal == DVec3::ZERO {
        return lines;
    }
    for &t in near {
        let other = &scene.surfaces[t as usize];
        if t as usize == s || other.vertices.len() < 3 {
            continue;
        }
        let other_normal = normals[t as usize];
        if other_normal == DVec3::ZERO {
            continue;
        }
        let height = |p: DVec3| normal.dot(p - origin);
        let (low, high) = range(other.vertices.iter().map(|&p| height(p)));
        if low > gap || high < -gap {
            continue;
        }
        if normal.dot(other_normal).abs() >= PARALLEL_COS {
            // Lying against the surface (either way up): its outline bounds the part it seals.
            if low < -gap || high > gap {
                continue;
            }
            let n = other.vertices.len();
            for k in 0..n {
                let a = other.vertices[k] - normal * height(other.vertices[k]);
                let b = other.vertices[(k + 1) % n];
                let b = b - normal * height(b);
                let length = (b - a).length();
                if length <= gap {
                    continue;
                }
                let along = (b - a) / length;
                lines.push(Line {
                    origin: a,
                    along,
                    across: along.cross(normal),
                    span: (0.0, length),
                    facing: normal.dot(other_normal),
                });
            }
            continue;
        }
        if high <= gap {
            // Touching from behind only: light in front of the surface does not see it.
            continue;
        }
        // Standing on the plane or passing through it: the two planes meet along `along`; the
        // contact is the part of the other surface within the gap of the plane.
        let band = clip(&clip(&other.vertices, |p| gap - height(p)), |p| {
            height(p) + gap
        });
        if band.len() < 2 {
            continue;
        }
        let along = normal.cross(other_normal).normalize();
        let across = along.cross(normal);
        // A point of both planes: origin + α·across with other_normal · (point − other[0]) = 0.
        let alpha = other_normal.dot(other.vertices[0] - origin) / other_normal.dot(across);
        let line_origin = origin + across * alpha;
        let (lo, hi) = range(band.iter().map(|&p| along.dot(p - line_origin)));
        if hi - lo <= gap {
            continue;
        }
        lines.push(Line {
            origin: line_origin,
            along,
            across,
            span: (lo, hi),
            facing: normal.dot(other_normal),
        });
    }
    lines
}

/// `polygon` cut by `lines` in turn: a line splits each piece its contact segment crosses for
/// longer than `width` and that reaches more than `width` to both of its sides.
fn cut(polygon: &[DVec3], lines: &[Line], width: f64) -> Vec<Vec<DVec3>> {
    let mut pieces = vec![polygon.to_vec()];
    for line in lines {
        let mut next = Vec::with_capacity(pieces.len() + 1);
        // Each split adds one piece: none once that would pass the cap.
        let mut count = pieces.len();
        for piece in pieces {
            if count >= MAX_PIECES {
                next.push(piece);
                continue;
            }
            match split(&piece, line, width) {
                Some((front, back)) => {
                    next.push(front);
                    next.push(back);
                    count += 1;
                }
                None => next.push(piece),
            }
        }
        pieces = next;
    }
    pieces
}

/// The two halves of a convex `piece` on either side of `line`, if the line's contact crosses it.
fn split(piece: &[DVec3], line: &Line, width: f64) -> Option<(Vec<DVec3>, Vec<DVec3>)> {
    // A vertex within rounding of the line is on it: no sliver between it and its crossing.
    let snap = 1e-3 * width;
    let side: Vec<f64> = piece
        .iter()
        .map(|&p| line.across.dot(p - line.origin))
        .map(|d| if d.abs() <= snap { 0.0 } else { d })
        .collect();
    let (low, high) = range(side.iter().copied());
    if low >= -width || high <= width {
        return None;
    }
    // Where the line crosses the piece's outline: the chord, as positions along the line.
    let n = piece.len();
    let mut chord = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut front, mut back) = (Vec::with_capacity(n + 1), Vec::with_capacity(n + 1));
    for k in 0..n {
        let (a, b) = (piece[k], piece[(k + 1) % n]);
        let (da, db) = (side[k], side[(k + 1) % n]);
        if da >= 0.0 {
            front.push(a);
        }
        if da <= 0.0 {
            back.push(a);
        }
        if da == 0.0 {
            let x = line.along.dot(a - line.origin);
            chord = (chord.0.min(x), chord.1.max(x));
        }
        if (da > 0.0 && db < 0.0) || (da < 0.0 && db > 0.0) {
            // Written symmetric in (a, b); da and db have opposite signs, so no division by 0.
            let crossing = a + (b - a) * (da / (da - db));
            front.push(crossing);
            back.push(crossing);
            let x = line.along.dot(crossing - line.origin);
            chord = (chord.0.min(x), chord.1.max(x));
        }
    }
    let overlap = chord.1.min(line.span.1) - chord.0.max(line.span.0);
    (overlap > width && front.len() >= 3 && back.len() >= 3).then_some((front, back))
}

/// The smallest and largest of `values` (∞ and −∞ for none).
fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
        (lo.min(x), hi.max(x))
    })
}

/// The part of a convex polygon where `keep(p) ≥ 0` (`keep` affine), Sutherland–Hodgman
/// (`geometry::SmallPolygon::clip` holds a bounded number of vertices; a surface may have more).
fn clip(polygon: &[DVec3], keep: impl Fn(DVec3) -> f64) -> Vec<DVec3> {
    let n = polygon.len();
    let mut out = Vec::with_capacity(n + 1);
    for k in 0..n {
        let (a, b) = (polygon[k], polygon[(k + 1) % n]);
        let (da, db) = (keep(a), keep(b));
        if da >= 0.0 {
            out.push(a);
        }
        if (da >= 0.0) != (db >= 0.0) {
            out.push(a + (b - a) * (da / (da - db)));
        }
    }
    out
}

/// The surfaces' bounds (grown by a gap) in a uniform grid, to find the surfaces near one
/// without testing all.
pub(crate) struct BoundsGrid {
    lo: DVec3,
    cell: f64,
    /// Cell → surfaces whose bounds (grown by the gap) overlap it, in index order.
    cells: std::collections::HashMap<[i64; 3], Vec<u32>>,
    /// Surfaces too large for the grid (more than [`BoundsGrid::MAX_CELLS`] cells), tested with
    /// every query.
    large: Vec<u32>,
    bounds: Vec<(DVec3, DVec3)>,
}

impl BoundsGrid {
    const MAX_CELLS: i64 = 4096;

    pub(crate) fn new(scene: &Scene, gap: f64) -> Self {
        let bounds: Vec<(DVec3, DVec3)> = scene
            .surfaces
            .iter()
            .map(|s| {
                let (lo, hi) = s
                    .vertices
                    .iter()
                    .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), &v| {
                        (lo.min(v), hi.max(v))
                    });
                (lo - DVec3::splat(gap), hi + DVec3::splat(gap))
            })
            .collect();
        let lo = bounds
            .iter()
            .fold(DVec3::INFINITY, |m, b| m.min(b.0))
            .min(DVec3::ZERO);
        // Cells about the size of a typical surface: each surface in a few cells.
        let mut sizes: Vec<f64> = bounds.iter().map(|b| (b.1 - b.0).max_element()).collect();
        sizes.sort_by(f64::total_cmp);
        let cell = sizes.get(sizes.len() / 2).copied().unwrap_or(1.0).max(1e-9);
        let mut grid = Self {
            lo,
            cell,
            cells: Default::default(),
            large: Vec::new(),
            bounds,
        };
        for s in 0..grid.bounds.len() {
            let (a, b) = grid.cell_range(grid.bounds[s]);
            if Self::cell_count(a, b) > Self::MAX_CELLS {
                grid.large.push(s as u32);
                continue;
            }
            for z in a[2]..=b[2] {
                for y in a[1]..=b[1] {
                    for x in a[0]..=b[0] {
                        grid.cells.entry([x, y, z]).or_default().push(s as u32);
                    }
                }
            }
        }
        grid
    }

    fn cell_range(&self, (lo, hi): (DVec3, DVec3)) -> ([i64; 3], [i64; 3]) {
        let at = |p: DVec3| {
            let c = ((p - self.lo) / self.cell).floor();
            [c.x as i64, c.y as i64, c.z as i64]
        };
        (at(lo), at(hi))
    }

    fn cell_count(a: [i64; 3], b: [i64; 3]) -> i64 {
        (0..3).fold(1i64, |n, k| n.saturating_mul(b[k] - a[k] + 1))
    }

    /// The surfaces whose grown bounds overlap surface `s`'s, in index order.
    pub(crate) fn near(&self, scene: &Scene, s: usize) -> Vec<u32> {
        let bounds = self.bounds[s];
        let overlaps = |t: u32| {
            let other = self.bounds[t as usize];
            bounds.0.cmple(other.1).all() && other.0.cmple(bounds.1).all()
        };
        let (a, b) = self.cell_range(bounds);
        let mut near: Vec<u32> = if Self::cell_count(a, b) > Self::MAX_CELLS {
            (0..scene.surfaces.len() as u32)
                .filter(|&t| overlaps(t))
                .collect()
        } else {
            let mut found = self.large.clone();
            for z in a[2]..=b[2] {
                for y in a[1]..=b[1] {
                    for x in a[0]..=b[0] {
                        if let Some(members) = self.cells.get(&[x, y, z]) {
                            found.extend_from_slice(members);
                        }
                    }
                }
            }
            found.retain(|&t| overlaps(t));
            found
        };
        near.sort_unstable();
        near.dedup();
        near
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::scene::Surface;

    fn quad(name: &str, v: [[f64; 3]; 4]) -> Surface {
        Surface::new(
            name,
            v.iter().map(|p| DVec3::from_array(*p)).collect(),
            DVec3::splat(0.5),
            DVec3::ZERO,
        )
    }

    /// Surface `s` of `scene` as `cuts` cuts it whole.
    fn pieces_of(cuts: &ContactCuts, scene: &Scene, s: usize) -> Vec<Vec<DVec3>> {
        let whole = &scene.surfaces[s].vertices;
        cuts.cut(s, whole).unwrap_or_else(|| vec![whole.clone()])
    }

    fn area(polygon: &[DVec3]) -> f64 {
        0.5 * crate::core::geometry::newell(polygon).length()
    }

    /// A 2 × 1 floor (z = 0, facing up) and a 0.02-thick wall slab standing across it at x = 1,
    /// 1 high: its two faces, its top and its bottom, lying on the floor.
    fn floor_and_wall() -> Scene {
        let (x0, x1) = (0.99, 1.01);
        Scene::new(vec![
            quad(
                "floor",
                [[0., 0., 0.], [2., 0., 0.], [2., 1., 0.], [0., 1., 0.]],
            ),
            quad(
                "wall -x",
                [[x0, 0., 0.], [x0, 0., 1.], [x0, 1., 1.], [x0, 1., 0.]],
            ),
            quad(
                "wall +x",
                [[x1, 0., 0.], [x1, 1., 0.], [x1, 1., 1.], [x1, 0., 1.]],
            ),
            quad(
                "wall bottom",
                [[x0, 0., 0.], [x0, 1., 0.], [x1, 1., 0.], [x1, 0., 0.]],
            ),
            quad(
                "wall top",
                [[x0, 0., 1.], [x1, 0., 1.], [x1, 1., 1.], [x0, 1., 1.]],
            ),
        ])
    }

    #[test]
    fn a_wall_standing_on_a_floor_cuts_it_at_both_feet() {
        let scene = floor_and_wall();
        let cuts = ContactCuts::find(&scene, 1e-3);
        let pieces = pieces_of(&cuts, &scene, 0);
        assert_eq!(pieces.len(), 3, "{pieces:?}");
        let total: f64 = pieces.iter().map(|p| area(p)).sum();
        assert!((total - 2.0).abs() < 1e-12, "{total}");
        // Each piece wholly on one side of a foot, the middle one exactly under the wall.
        let mut spans: Vec<(f64, f64)> = pieces
            .iter()
            .map(|p| range(p.iter().map(|v| v.x)))
            .collect();
        spans.sort_by(|a, b| a.0.total_cmp(&b.0));
        let expected = [(0.0, 0.99), (0.99, 1.01), (1.01, 2.0)];
        for (got, want) in spans.iter().zip(expected) {
            assert!(
                (got.0 - want.0).abs() < 1e-12 && (got.1 - want.1).abs() < 1e-12,
                "{spans:?}"
            );
        }
        // The wall's faces meet the floor only at their own edges: nothing to cut there.
        for s in 1..5 {
            assert_eq!(pieces_of(&cuts, &scene, s).len(), 1, "surface {s}");
        }
        assert_eq!(cuts.cut_surfaces(), 1);
    }

    #[test]
    fn a_block_cuts_only_the_pieces_its_feet_cross_and_a_panel_its_outline() {
        // A 0.2 × 0.2 block foot in the middle of a unit floor: four foot lines, the first two
        // across the floor, the others only through the strip between them.
        let (a, b) = (0.4, 0.6);
        let side = |name: &str, p: [f64; 2], q: [f64; 2]| {
            quad(
                name,
                [
                    [p[0], p[1], 0.],
                    [q[0], q[1], 0.],
                    [q[0], q[1], 0.2],
                    [p[0], p[1], 0.2],
                ],
            )
        };
        let floor = quad(
            "floor",
            [[0., 0., 0.], [1., 0., 0.], [1., 1., 0.], [0., 1., 0.]],
        );
        let scene = Scene::new(vec![
            floor.clone(),
            side("-y", [a, a], [b, a]),
            side("+x", [b, a], [b, b]),
            side("+y", [b, b], [a, b]),
            side("-x", [a, b], [a, a]),
        ]);
        let cuts = ContactCuts::find(&scene, 1e-3);
        let pieces = pieces_of(&cuts, &scene, 0);
        // y = 0.4 across the floor (2 pieces); x = 0.6 through the upper one only, the one its
        // foot segment (0.4 < y < 0.6) crosses (3); y = 0.6 through the upper left (4); x = 0.4
        // through the strip 0.4 < y < 0.6 left of x = 0.6 (5).
        assert_eq!(pieces.len(), 5, "{pieces:?}");
        let total: f64 = pieces.iter().map(|p| area(p)).sum();
        assert!((total - 1.0).abs() < 1e-12);
        // The foot is one piece.
        assert!(pieces.iter().any(|p| (area(p) - 0.04).abs() < 1e-12
            && p.iter().all(|v| (a - 1e-12..=b + 1e-12).contains(&v.x)
                && (a - 1e-12..=b + 1e-12).contains(&v.y))));

        // A panel lying half a millimetre under a ceiling (facing down, as the ceiling does)
        // cuts the ceiling along its outline; far below, it cuts nothing.
        let ceiling = |z: f64| {
            quad(
                "ceiling",
                [[0., 0., z], [0., 1., z], [1., 1., z], [1., 0., z]],
            )
        };
        let panel = |z: f64| {
            quad(
                "panel",
                [[0.3, 0.3, z], [0.3, 0.7, z], [0.7, 0.7, z], [0.7, 0.3, z]],
            )
        };
        let scene = Scene::new(vec![ceiling(1.0), panel(0.9995)]);
        let cuts = ContactCuts::find(&scene, 1e-3);
        assert_eq!(pieces_of(&cuts, &scene, 0).len(), 5);
        assert_eq!(pieces_of(&cuts, &scene, 1).len(), 1);
        let scene = Scene::new(vec![ceiling(1.0), panel(0.9)]);
        assert_eq!(ContactCuts::find(&scene, 1e-3).cut_surfaces(), 0);
    }

    #[test]
    fn neighbours_in_one_plane_and_surfaces_behind_cut_nothing() {
        // Two floor tiles side by side (each other's outline lies on their own) and a wall below
        // the floor touching it from behind: no cut.
        let scene = Scene::new(vec![
            quad(
                "tile a",
                [[0., 0., 0.], [1., 0., 0.], [1., 1., 0.], [0., 1., 0.]],
            ),
            quad(
                "tile b",
                [[1., 0., 0.], [2., 0., 0.], [2., 1., 0.], [1., 1., 0.]],
            ),
            quad(
                "below",
                [[0.5, 0., -1.], [0.5, 1., -1.], [0.5, 1., 0.], [0.5, 0., 0.]],
            ),
        ]);
        assert_eq!(ContactCuts::find(&scene, 1e-3).cut_surfaces(), 0);
    }

    #[test]
    fn a_wall_passing_through_a_floor_cuts_it() {
        let scene = Scene::new(vec![
            quad(
                "floor",
                [[0., 0., 0.], [1., 0., 0.], [1., 1., 0.], [0., 1., 0.]],
            ),
            quad(
                "through",
                [[0.3, 0., -1.], [0.3, 1., -1.], [0.3, 1., 1.], [0.3, 0., 1.]],
            ),
        ]);
        let cuts = ContactCuts::find(&scene, 1e-3);
        let pieces = pieces_of(&cuts, &scene, 0);
        assert_eq!(pieces.len(), 2);
        let mut areas: Vec<f64> = pieces.iter().map(|p| area(p)).collect();
        areas.sort_by(f64::total_cmp);
        assert!((areas[0] - 0.3).abs() < 1e-12 && (areas[1] - 0.7).abs() < 1e-12);
    }
}
