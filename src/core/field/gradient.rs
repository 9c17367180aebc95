//! Least-squares gradients of an element's light from its neighbours' differences.

use glam::{DVec2, DVec3};

use crate::core::geometry::Frame;

/// The k of `least_squares_gradient`'s shrinkage.
pub const GRADIENT_SIGNIFICANCE: f64 = 3.0;

/// Below this ratio of the smallest to the largest eigenvalue of a gradient fit's normal
/// matrix (a spread across under a tenth of the spread along) the fit's points lie on one
/// line and `least_squares_gradient` fits along it only.
pub const ONE_LINE_SPREAD: f64 = 1e-2;

/// How [`least_squares_gradient`] fits the neighbours' differences.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum GradientFit {
    /// The plane through the element's own value, Σ_k (ΔE_k − g · d_k)², taken whole: what a
    /// linear model anchored at the element leaves unexplained (refinement's gradient score).
    Anchored,
    /// The plane through the element and its neighbours with a free intercept — the element's
    /// value one point among the others, not a fixed anchor — shrunk where the scatter cannot
    /// tell it from zero. Anchored at a corner or along an outline, where every neighbour lies
    /// on one side, the element's own noise would pass for a gradient and be extrapolated.
    Smoothed,
}

/// The in-plane gradient, per channel, that best explains the neighbours' differences
/// (offset d_k, difference ΔE_k), in the plane normal to `normal`, fitted as `fit` says. When
/// the points lie on one line or nearly ([`ONE_LINE_SPREAD`]: a strip of elements, a ring of
/// facets round a tapered mesh) it is fitted along that line and is zero across it; with no
/// points it is zero.
///
/// `Smoothed` scales each channel's gradient by max(0, 1 − k Var(g) / |g|²), Var(g) =
/// σ² tr(M⁻¹) with σ² = RSS / (n − 2) the fit's residual variance (n + 1 points, three
/// parameters; M the centred normal matrix; along a line σ² = RSS / (n − 1) and tr(M⁻¹) =
/// 1 / Σ (q·e)²), k = [`GRADIENT_SIGNIFICANCE`]: a gradient the
/// scatter cannot tell from zero — form-factor noise over flat light — is not extrapolated,
/// and one it shows clearly is kept nearly whole. Over pure noise |g|² / Var(g) is about
/// χ²₂ / 2, so k = 3 keeps some of a noise gradient in e^−3 ≈ 5% of the elements (the
/// James–Stein k = 1 in e^−1 ≈ 37%).
pub(crate) fn least_squares_gradient(
    normal: DVec3,
    offsets: &[(DVec3, DVec3)],
    fit: GradientFit,
) -> [DVec3; 3] {
    guided_gradient(normal, offsets, None, fit)
}

/// [`least_squares_gradient`] of the differences in `offsets`, shrunk as `guide`'s differences
/// (one per offset, at the same offsets) would be: the fit is linear in the differences and
/// the shrinkage is the guide's, so the gradients of parts (a bake's light layers) guided by
/// their sum add up to the sum's gradient. `None`: the differences guide themselves.
pub(crate) fn guided_gradient(
    normal: DVec3,
    offsets: &[(DVec3, DVec3)],
    guide: Option<&[DVec3]>,
    fit: GradientFit,
) -> [DVec3; 3] {
    let frame = Frame::from_normal(normal);
    // The points: each neighbour at its in-plane offset with its difference and the guide's,
    // and for a free intercept the element itself at the origin with difference zero, all
    // centred on their means.
    let mut points: Vec<(DVec2, DVec3, DVec3)> = offsets
        .iter()
        .enumerate()
        .map(|(k, (d, delta))| {
            let l = frame.to_local(*d);
            (DVec2::new(l.x, l.y), *delta, guide.map_or(*delta, |g| g[k]))
        })
        .collect();
    if fit == GradientFit::Smoothed {
        points.push((DVec2::ZERO, DVec3::ZERO, DVec3::ZERO));
        let n = points.len() as f64;
        let q_mean = points.iter().map(|p| p.0).sum::<DVec2>() / n;
        let delta_mean = points.iter().map(|p| p.1).sum::<DVec3>() / n;
        let guide_mean = points.iter().map(|p| p.2).sum::<DVec3>() / n;
        for p in &mut points {
            p.0 -= q_mean;
            p.1 -= delta_mean;
            p.2 -= guide_mean;
        }
    }
    let (mut m, mut rhs, mut guide_rhs) = ([0.0f64; 3], [DVec2::ZERO; 3], [DVec2::ZERO; 3]);
    for (q, delta, guide) in &points {
        m[0] += q.x * q.x;
        m[1] += q.x * q.y;
        m[2] += q.y * q.y;
        for c in 0..3 {
            rhs[c] += *q * delta[c];
            guide_rhs[c] += *q * guide[c];
        }
    }
    // Points on (nearly) one line fix no gradient across it: a strip of elements, or the ring
    // of facets round a tapered mesh (a pot's side), whose centroids stand off the ring's line
    // by a tenth of a millimetre where they lie a centimetre and more apart along it. Fitted in
    // 2-D, the neighbours' common difference (both brighter than the element) reads as a slope
    // across, and a node 15 cm away takes it a thousandfold: a pot's rim came out 70× too
    // bright. Where M's eigenvalues λ_min < ONE_LINE_SPREAD · λ_max, the fit is the 1-D one
    // along the line's axis e (M's eigenvector for λ_max): g = e Σ (q·e) ΔE / Σ (q·e)².
    let half_trace = 0.5 * (m[0] + m[2]);
    let root = (0.25 * (m[0] - m[2]).powi(2) + m[1] * m[1]).sqrt();
    let (largest, smallest) = (half_trace + root, half_trace - root);
    // The axis and Σ (q·e)², the same for every channel.
    let line = (largest > 0.0 && smallest < ONE_LINE_SPREAD * largest).then(|| {
        let axis = if m[0] >= m[2] {
            DVec2::new(largest - m[2], m[1]).normalize()
        } else {
            DVec2::new(m[1], largest - m[0]).normalize()
        };
        let spread: f64 = points.iter().map(|(q, ..)| q.dot(axis).powi(2)).sum();
        (axis, spread)
    });
    let ridge = 1e-6 * (m[0] + m[2]);
    let (a, b, d) = (m[0] + ridge, m[1], m[2] + ridge);
    let det = a * d - b * b;
    if line.is_none() && (det.is_nan() || det <= 0.0) {
        return [DVec3::ZERO; 3];
    }
    let mut out = [DVec3::ZERO; 3];
    // The fit of channel c of the differences (`pick` 1) or of the guide's (2), tr(M⁻¹)
    // (along a line: 1 / Σ (q·e)²) and the degrees of freedom: n + 1 points (with the
    // element), three parameters in 2-D, two along a line.
    let fitted = |c: usize, r: DVec2, pick: fn(&(DVec2, DVec3, DVec3)) -> DVec3| match line {
        Some((axis, spread)) => {
            let along: f64 = points.iter().map(|p| p.0.dot(axis) * pick(p)[c]).sum();
            (
                axis * (along / spread),
                1.0 / spread,
                points.len() as f64 - 2.0,
            )
        }
        None => (
            DVec2::new((d * r.x - b * r.y) / det, (a * r.y - b * r.x) / det),
            (a + d) / det,
            points.len() as f64 - 3.0,
        ),
    };
    for c in 0..3 {
        let (g, ..) = fitted(c, rhs[c], |p| p.1);
        let (guide_g, inverse_spread, dof) = fitted(c, guide_rhs[c], |p| p.2);
        let scale = if fit == GradientFit::Smoothed && dof > 0.0 {
            let rss: f64 = points
                .iter()
                .map(|p| (p.2[c] - guide_g.dot(p.0)).powi(2))
                .sum();
            let variance = rss / dof * inverse_spread;
            let size = guide_g.length_squared();
            if size > 0.0 {
                (1.0 - GRADIENT_SIGNIFICANCE * variance / size).max(0.0)
            } else {
                0.0
            }
        } else {
            1.0
        };
        out[c] = frame.to_world(DVec3::new(g.x, g.y, 0.0) * scale);
    }
    out
}
