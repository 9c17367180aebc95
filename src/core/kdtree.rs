//! The 2D tree of the paper (§3.1; Bentley 1975, de Berg et al. "Computational Geometry" §5.2):
//! a static, balanced binary tree over points in the plane whose levels alternate vertical and
//! horizontal cut lines through the median point, answering "which points lie in this rectangle".
//!
//! Data flow: built once per dome over its cells' centres projected on the dome's base, then
//! queried once per receiving element with the bounding rectangle of the element's projection.
//!
//! Layout: the tree is implicit. The points are permuted so that a node's point sits in the middle
//! of its slice, the left subtree before it and the right subtree after it; no pointers, one
//! contiguous array, built in O(n log n) by repeated median selection (the paper's recurrence
//! T(n) = 2T(n/2) + an). Slices of at most [`LEAF_SIZE`] points are scanned instead of split,
//! which changes the constant, not the algorithm. Queries report *slots* (positions in tree order);
//! [`KdTree2::order`] maps a slot back to the input index, so callers store per-point data in tree
//! order and index it by slot directly.

/// Slices this small are scanned linearly.
pub const LEAF_SIZE: usize = 8;

/// An axis-aligned rectangle, closed on every side.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect {
    pub min: [f64; 2],
    pub max: [f64; 2],
}

impl Rect {
    #[inline]
    pub fn contains(&self, p: [f64; 2]) -> bool {
        p[0] >= self.min[0] && p[0] <= self.max[0] && p[1] >= self.min[1] && p[1] <= self.max[1]
    }
}

/// A static 2D tree.
#[derive(Clone, Debug, Default)]
pub struct KdTree2 {
    points: Vec<[f64; 2]>,
    order: Vec<u32>,
}

impl KdTree2 {
    /// Builds the tree; the input order does not matter to the result's correctness, only to
    /// which of several equal coordinates lands where.
    pub fn build(points: &[[f64; 2]]) -> Self {
        let mut items: Vec<([f64; 2], u32)> = points
            .iter()
            .enumerate()
            .map(|(i, p)| (*p, i as u32))
            .collect();
        split(&mut items, 0);
        Self {
            points: items.iter().map(|(p, _)| *p).collect(),
            order: items.iter().map(|(_, i)| *i).collect(),
        }
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// `order()[slot]` is the input index of the point stored at `slot`.
    pub fn order(&self) -> &[u32] {
        &self.order
    }

    /// Points in tree order.
    pub fn points(&self) -> &[[f64; 2]] {
        &self.points
    }

    /// Calls `visit(slot)` for every point inside `rect`, each exactly once.
    #[inline]
    pub fn query(&self, rect: Rect, mut visit: impl FnMut(usize)) {
        // Depth ≤ log2(n / LEAF_SIZE) + 1, so 64 entries cover any n that fits in memory.
        let mut stack = [(0usize, 0usize, 0u8); 64];
        let mut top = 0;
        if !self.points.is_empty() {
            stack[0] = (0, self.points.len(), 0);
            top = 1;
        }
        while top > 0 {
            top -= 1;
            let (lo, hi, axis) = stack[top];
            if hi - lo <= LEAF_SIZE {
                for slot in lo..hi {
                    if rect.contains(self.points[slot]) {
                        visit(slot);
                    }
                }
                continue;
            }
            let mid = lo + (hi - lo) / 2;
            let p = self.points[mid];
            if rect.contains(p) {
                visit(mid);
            }
            let a = axis as usize;
            // Points left of the cut have coordinate ≤ p[a], right of it ≥ p[a].
            if rect.min[a] <= p[a] {
                stack[top] = (lo, mid, axis ^ 1);
                top += 1;
            }
            if rect.max[a] >= p[a] {
                stack[top] = (mid + 1, hi, axis ^ 1);
                top += 1;
            }
        }
    }
}

fn split(items: &mut [([f64; 2], u32)], axis: usize) {
    if items.len() <= LEAF_SIZE {
        return;
    }
    let mid = items.len() / 2;
    // Ties broken by input index so the layout is a pure function of the input.
    items.select_nth_unstable_by(mid, |a, b| {
        a.0[axis].total_cmp(&b.0[axis]).then(a.1.cmp(&b.1))
    });
    let (left, rest) = items.split_at_mut(mid);
    split(left, axis ^ 1);
    split(&mut rest[1..], axis ^ 1);
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_pcg::Pcg64;

    #[test]
    fn query_matches_brute_force_on_random_points_and_rectangles() {
        let mut rng = Pcg64::seed_from_u64(7);
        for n in [0usize, 1, 7, 8, 9, 100, 1000] {
            let mut points: Vec<[f64; 2]> = (0..n).map(|_| [rng.random(), rng.random()]).collect();
            // Duplicates and shared coordinates are the edge cases of median splits.
            if n > 10 {
                points[3] = points[5];
                points[4][0] = points[6][0];
            }
            let tree = KdTree2::build(&points);
            assert_eq!(tree.len(), n);
            for _ in 0..200 {
                let (x0, x1): (f64, f64) = (rng.random(), rng.random());
                let (y0, y1): (f64, f64) = (rng.random(), rng.random());
                let rect = Rect {
                    min: [x0.min(x1), y0.min(y1)],
                    max: [x0.max(x1), y0.max(y1)],
                };
                let mut found: Vec<u32> = Vec::new();
                tree.query(rect, |slot| found.push(tree.order()[slot]));
                found.sort();
                let expected: Vec<u32> = (0..n as u32)
                    .filter(|&i| rect.contains(points[i as usize]))
                    .collect();
                assert_eq!(found, expected);
            }
        }
    }

    #[test]
    fn a_rectangle_through_a_point_on_its_border_finds_it() {
        let points: Vec<[f64; 2]> = (0..50).map(|i| [i as f64, (i % 7) as f64]).collect();
        let tree = KdTree2::build(&points);
        let mut found = Vec::new();
        tree.query(
            Rect {
                min: [10.0, 3.0],
                max: [10.0, 3.0],
            },
            |slot| found.push(tree.order()[slot]),
        );
        assert_eq!(found, vec![10]);
    }
}
