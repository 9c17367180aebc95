//! Polygon cutting for [`super::Discretization`]: a surface into patch-sized pieces, a piece into
//! its grid of elements.

use glam::DVec3;

/// The length of a polygon's longest edge.
pub(super) fn longest_edge(v: &[DVec3]) -> f64 {
    (0..v.len())
        .map(|k| (v[(k + 1) % v.len()] - v[k]).length())
        .fold(0.0, f64::max)
}

/// Cuts a convex polygon into pieces whose edges are at most about `size` long.
pub(super) fn split_polygon(vertices: &[DVec3], size: f64) -> Vec<Vec<DVec3>> {
    // Already small enough (a facet of a tessellated curved mesh, say): one patch, whatever its
    // shape, instead of its fan's triangles.
    let n = vertices.len();
    let longest = longest_edge(vertices);
    if n <= 4 && longest <= size {
        return vec![vertices.to_vec()];
    }
    if vertices.len() == 4 && is_parallelogram(vertices) {
        let (u, v) = (vertices[1] - vertices[0], vertices[3] - vertices[0]);
        let nu = divisions(u.length(), size);
        let nv = divisions(v.length(), size);
        return grid(vertices[0], u, v, nu, nv);
    }
    let mut pieces = Vec::new();
    for i in 1..vertices.len() - 1 {
        let triangle = [vertices[0], vertices[i], vertices[i + 1]];
        let longest = longest_edge(&triangle);
        pieces.extend(triangle_grid(triangle, divisions(longest, size)));
    }
    pieces
}

/// Cuts a triangle or parallelogram into `n` × `n` similar pieces, any other convex quad into
/// its two triangles' pieces; `n` = 1 keeps the polygon whole.
pub(super) fn split_into_grid(vertices: &[DVec3], n: usize) -> Vec<Vec<DVec3>> {
    if n <= 1 {
        return vec![vertices.to_vec()];
    }
    if vertices.len() == 4 && is_parallelogram(vertices) {
        let (u, v) = (vertices[1] - vertices[0], vertices[3] - vertices[0]);
        return grid(vertices[0], u, v, n, n);
    }
    (1..vertices.len() - 1)
        .flat_map(|i| triangle_grid([vertices[0], vertices[i], vertices[i + 1]], n))
        .collect()
}

pub(super) fn divisions(length: f64, size: f64) -> usize {
    ((length / size).ceil() as usize).clamp(1, 1 << 16)
}

pub(crate) fn is_parallelogram(v: &[DVec3]) -> bool {
    let scale = (v[1] - v[0]).length().max((v[3] - v[0]).length());
    ((v[0] + v[2]) - (v[1] + v[3])).length() <= 1e-9 * scale
}

/// Parallelogram origin + s·u + t·v cut into nu × nv cells, counter-clockwise like the input.
fn grid(origin: DVec3, u: DVec3, v: DVec3, nu: usize, nv: usize) -> Vec<Vec<DVec3>> {
    let point =
        |i: usize, j: usize| origin + u * (i as f64 / nu as f64) + v * (j as f64 / nv as f64);
    let mut cells = Vec::with_capacity(nu * nv);
    for j in 0..nv {
        for i in 0..nu {
            cells.push(vec![
                point(i, j),
                point(i + 1, j),
                point(i + 1, j + 1),
                point(i, j + 1),
            ]);
        }
    }
    cells
}

/// A triangle cut into n² congruent triangles (n(n+1)/2 upward, n(n−1)/2 downward).
fn triangle_grid([a, b, c]: [DVec3; 3], n: usize) -> Vec<Vec<DVec3>> {
    let point =
        |i: usize, j: usize| a + (b - a) * (i as f64 / n as f64) + (c - a) * (j as f64 / n as f64);
    let mut cells = Vec::with_capacity(n * n);
    for j in 0..n {
        for i in 0..n - j {
            cells.push(vec![point(i, j), point(i + 1, j), point(i, j + 1)]);
            if i + j + 1 < n {
                cells.push(vec![point(i + 1, j), point(i + 1, j + 1), point(i, j + 1)]);
            }
        }
    }
    cells
}
