//! Form factors to receivers smaller than the dome's cells: Lambert's exact value times a shadow
//! ray, in place of the cells they happen to catch.
//!
//! The dome gives receiver j the deltas of the cells whose centre rays meet it first. A receiver
//! expected to catch c cells (c = Ω_j / Ω_cell, Ω_cell = 2π / cells of a shot) gets about c ± √c
//! of them, so its estimate has a relative spread of about 1/√c; below one cell it is 0 or a whole
//! cell's delta. Unbiased (the dome turns at random every shot), but an element mesh refined below
//! the cells' size carries that noise into every node around it. For a receiver that small the
//! form factor is nearly its unoccluded value times the fraction of it the shooter sees, and both
//! are cheap:
//!   F̃_j = F_L(dA_i → A_j) · V_j,
//! with F_L Lambert's point-to-polygon formula ([`point_to_polygon_form_factor`]) and V_j ∈ {0, 1}
//! one shadow ray to a uniformly random point of j (seeded per shot), whose mean is j's visible
//! fraction. A receiver counts as small when c < `cells` at its centroid, Ω_j ≈ A_j cosθ_j / r²,
//! and an id of several pieces only when every piece is.
//!
//! Energy stays exactly where the cells put it: the shot's received, escaped and back-face
//! fractions are the cells' own. The small receivers' share changes from D = Σ_small F̂ to
//! A = Σ_small F̃, and the large receivers (c ≥ `cells`) give or take the difference in proportion
//! to their estimates (scaled by k = (R − A) / (R − D), R the whole received fraction). Where they
//! hold too little for that (k outside [½, 2]: nearly every receiver is small), the escaped share
//! takes the difference where it is at least as large (the cells that missed a small receiver by
//! a hair escaped: a lone small receiver under an open sky, the form-factor tool's pair; never in
//! a closed room, where nothing escapes); failing that too, the
//! small receivers are scaled to D, which keeps their total noisy but their split among them
//! exact.
//!
//! Limits: one ray per receiver and shot, so a receiver in a penumbra is lit or not by each shot
//! (noise only there, unbiased); F_L is the point value at the shooting point, as the cells' are.

use glam::DVec3;
use rayon::prelude::*;

use super::{ReceiverSet, Shooter, ShotLoss, mix_seed, unit_interval};
use crate::core::geometry::{centroid, newell, point_to_polygon_form_factor};

/// Receivers per parallel task.
const CHUNK: usize = 512;

/// What one receiver piece contributes: nothing (it cannot receive from this shooter), a large
/// receiver, or a small one with its estimate F_L · V; per id, what its pieces add up to.
#[derive(Clone, Copy)]
enum Piece {
    Skipped,
    Large,
    Small(f64),
}

/// Replaces the cells' estimates `form_factors` (one shot, every id) of the receivers expected to
/// cover fewer than `cells` cells of a dome of `cells_per_shot` cells by F_L · V, keeping the
/// shot's books: the large receivers, or else `loss`'s escaped share, take the difference (the
/// module docs).
pub(crate) fn replace_small_receivers(
    shooter: &Shooter,
    receivers: &ReceiverSet,
    cells_per_shot: usize,
    cells: f64,
    form_factors: &mut [f64],
    loss: &mut ShotLoss,
) {
    if cells.is_nan() || cells <= 0.0 || cells_per_shot == 0 {
        return;
    }
    // Ω_cell = 2π / cells: the cells of a shot tile the hemisphere.
    let cell_solid_angle = std::f64::consts::TAU / cells_per_shot as f64;
    let largest_small = cells * cell_solid_angle;
    let list = receivers.receivers();
    let piece = |index: usize| -> Piece {
        let receiver = &list[index];
        if Some(receiver.surface) == shooter.surface || receiver.height_of(shooter.origin) <= 0.0 {
            return Piece::Skipped;
        }
        let vertices = receiver.vertices();
        let to_receiver = centroid(vertices) - shooter.origin;
        let distance_squared = to_receiver.length_squared();
        // Ω ≈ A cosθ_j / r², with 2A cosθ_j = |n · r̂| for the Newell vector n (|n| = 2A).
        let solid_angle =
            0.5 * newell(vertices).dot(to_receiver).abs() / distance_squared.powf(1.5);
        if solid_angle.is_nan() || solid_angle >= largest_small {
            return Piece::Large;
        }
        let lambert = point_to_polygon_form_factor(shooter.origin, shooter.normal, vertices);
        if lambert <= 0.0 {
            return Piece::Small(0.0);
        }
        let seed = mix_seed(shooter.seed, 0x5a11_0000 ^ index as u64);
        let target = uniform_point(
            vertices,
            unit_interval(seed),
            unit_interval(mix_seed(seed, 1)),
        );
        // Up to the target, skipping the shooter's and the receiver's own planar surfaces
        // (neither can shadow it); just short of it so the receiver itself never counts.
        let visible = !receivers.occluded(
            shooter.origin,
            target - shooter.origin,
            1.0 - 1e-9,
            [shooter.surface, Some(receiver.surface)],
        );
        Piece::Small(if visible { lambert } else { 0.0 })
    };
    let pieces: Vec<Piece> = if list.len() <= CHUNK {
        (0..list.len()).map(piece).collect()
    } else {
        (0..list.len())
            .into_par_iter()
            .with_min_len(CHUNK)
            .map(piece)
            .collect()
    };
    // Per id: Skipped while only skipped pieces were seen, Small(Σ) while every piece seen is
    // small, Large as soon as one is not.
    let mut by_id = vec![Piece::Skipped; form_factors.len()];
    for (receiver, piece) in list.iter().zip(&pieces) {
        let slot = &mut by_id[receiver.id as usize];
        *slot = match (*slot, *piece) {
            (state, Piece::Skipped) => state,
            (Piece::Large, _) | (_, Piece::Large) => Piece::Large,
            (Piece::Skipped, Piece::Small(value)) => Piece::Small(value),
            (Piece::Small(sum), Piece::Small(value)) => Piece::Small(sum + value),
        };
    }
    let (mut cells_share, mut exact_share, mut received) = (0.0, 0.0, 0.0);
    for (f, slot) in form_factors.iter().zip(&by_id) {
        received += f;
        if let Piece::Small(value) = slot {
            cells_share += f;
            exact_share += value;
        }
    }
    if exact_share == cells_share {
        return;
    }
    // Large receivers take up the difference: Σ_large k F̂ = R − A, with Σ_large F̂ = R − D.
    let large_share = received - cells_share;
    let k = (received - exact_share) / large_share;
    let (small_scale, large_scale) = if large_share > 0.0 && (0.5..=2.0).contains(&k) {
        (1.0, k)
    } else if loss.escaped >= (exact_share - cells_share).abs() {
        // An open shot (at least as much escaped as moves): the escaped cells give or take it.
        loss.escaped += cells_share - exact_share;
        (1.0, 1.0)
    } else if exact_share > 0.0 {
        (cells_share / exact_share, 1.0)
    } else {
        // No small receiver is lit by its ray where cells found some: keep the cells' split.
        return;
    };
    for (f, slot) in form_factors.iter_mut().zip(&by_id) {
        match slot {
            Piece::Small(value) => *f = small_scale * value,
            Piece::Large => *f *= large_scale,
            Piece::Skipped => {}
        }
    }
}

/// A uniformly distributed point of a convex polygon (a triangle fan from its first vertex,
/// each triangle chosen in proportion to its area) from two uniform numbers in [0, 1).
fn uniform_point(vertices: &[DVec3], u: f64, v: f64) -> DVec3 {
    let a = vertices[0];
    let area = |k: usize| (vertices[k] - a).cross(vertices[k + 1] - a).length();
    let triangles = vertices.len() - 2;
    let total: f64 = (1..=triangles).map(area).sum();
    let mut pick = u * total;
    let mut k = 1;
    while k < triangles && pick >= area(k) {
        pick -= area(k);
        k += 1;
    }
    let u = if area(k) > 0.0 {
        (pick / area(k)).clamp(0.0, 1.0)
    } else {
        0.5
    };
    // Uniform in the triangle (a, b, c): √u along the median's fan (Osada et al. 2002).
    let (b, c) = (vertices[k], vertices[k + 1]);
    let s = u.sqrt();
    a * (1.0 - s) + b * (s * (1.0 - v)) + c * (s * v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::formfactor::{DomeProjector, DomeSettings, Projector, Receiver};

    /// A square of side `side` centred at `centre` in the plane z = `centre.z`, facing −z.
    fn square_facing_down(centre: DVec3, side: f64, id: u32, surface: u32) -> Receiver {
        let h = side / 2.0;
        let corners =
            [(-h, -h), (-h, h), (h, h), (h, -h)].map(|(x, y)| centre + DVec3::new(x, y, 0.0));
        Receiver::new(&corners, id, surface)
    }

    /// A ceiling of 4 × 4 m at height 1 facing down, a 1 cm square just below it, and, when
    /// `blocked`, a 20 cm plate at half height between it and a shooter at the origin facing up.
    fn scene(blocked: bool) -> ReceiverSet {
        let mut receivers = vec![
            square_facing_down(DVec3::new(0.0, 0.0, 1.0), 4.0, 0, 0),
            square_facing_down(DVec3::new(0.3, 0.2, 0.99), 0.01, 1, 1),
        ];
        if blocked {
            receivers.push(square_facing_down(DVec3::new(0.15, 0.1, 0.5), 0.2, 2, 2));
        }
        ReceiverSet::new(receivers)
    }

    fn shoot(settings: DomeSettings, receivers: &ReceiverSet, seed: u64) -> (Vec<f64>, f64) {
        let shooter = Shooter {
            origin: DVec3::ZERO,
            normal: DVec3::Z,
            surface: None,
            seed,
        };
        let mut form_factors = vec![0.0; receivers.id_count()];
        let loss = DomeProjector::new(settings).shoot(&shooter, receivers, &mut form_factors);
        (form_factors, loss.escaped + loss.back_face)
    }

    #[test]
    fn a_receiver_smaller_than_a_cell_gets_its_exact_form_factor_and_the_books_stay_the_cells() {
        let receivers = scene(false);
        let exact = point_to_polygon_form_factor(
            DVec3::ZERO,
            DVec3::Z,
            receivers.receivers()[1].vertices(),
        );
        // f = 8: 640 cells of 0.0098 sr; the square subtends 1.0e-4 sr, a hundredth of a cell.
        let cells_only = DomeSettings {
            frequency: 8,
            ..Default::default()
        };
        let hybrid = DomeSettings {
            small_receiver_cells: 4.0,
            ..cells_only
        };
        let mut caught = 0;
        for seed in 0..64 {
            let (dome, dome_lost) = shoot(cells_only, &receivers, seed);
            let (mixed, mixed_lost) = shoot(hybrid, &receivers, seed);
            // The cells give all or nothing; the hybrid gives Lambert's value, exactly.
            caught += usize::from(dome[1] > 0.0);
            assert!(dome[1] == 0.0 || dome[1] > 10.0 * exact, "{}", dome[1]);
            assert!((mixed[1] - exact).abs() <= 1e-15, "{} {exact}", mixed[1]);
            // Escaped and received as the cells said; the ceiling gives up what the square got.
            assert_eq!(mixed_lost, dome_lost);
            let (received, cells_received) = (mixed.iter().sum::<f64>(), dome.iter().sum::<f64>());
            assert!((received - cells_received).abs() < 1e-14);
            assert!((received + mixed_lost - 1.0).abs() < 1e-12);
        }
        assert!(caught < 8, "{caught} of 64 shots caught the square");
    }

    #[test]
    fn a_shadowed_small_receiver_gets_nothing_and_the_rest_keep_the_cells_estimates() {
        let receivers = scene(true);
        let hybrid = DomeSettings {
            frequency: 8,
            small_receiver_cells: 4.0,
            ..Default::default()
        };
        let cells_only = DomeSettings {
            small_receiver_cells: 0.0,
            ..hybrid
        };
        for seed in 0..16 {
            let (mixed, _) = shoot(hybrid, &receivers, seed);
            let (dome, _) = shoot(cells_only, &receivers, seed);
            // The plate (0.13 sr, 13 cells) is large; the square, behind it, gets nothing from
            // its ray as from the cells, so nothing moves.
            assert_eq!(mixed[1], 0.0);
            assert!(mixed[2] > 0.0);
            assert_eq!(mixed, dome);
        }
    }

    #[test]
    fn uniform_points_cover_a_quad_by_area() {
        // A trapezoid: the fan's triangles from the first vertex have areas 1.5 and 1, so 60% of
        // the points land in the first.
        let quad = [
            DVec3::ZERO,
            DVec3::new(3.0, 0.0, 0.0),
            DVec3::new(2.0, 1.0, 0.0),
            DVec3::new(0.0, 1.0, 0.0),
        ];
        let n = 300;
        let mut first = 0;
        for i in 0..n {
            for j in 0..n {
                let p = uniform_point(
                    &quad,
                    (i as f64 + 0.5) / n as f64,
                    (j as f64 + 0.5) / n as f64,
                );
                assert!(p.y >= 0.0 && p.y <= 1.0 && p.x >= 0.0 && p.x <= 3.0 - p.y);
                // The first triangle (a, b, c) lies below the diagonal y = x / 2.
                first += usize::from(p.y < p.x / 2.0);
            }
        }
        let share = first as f64 / (n * n) as f64;
        assert!((share - 0.6).abs() < 0.01, "{share}");
    }
}
