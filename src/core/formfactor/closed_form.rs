//! Closed-form form factors from Howell's catalog ("A Catalog of Radiation Heat Transfer
//! Configuration Factors", configurations B-3, B-13, C-11, C-14), the ground truth of the tests and
//! of the speed-vs-error report. Each formula is written out and evaluated, not pasted as a number.

use std::f64::consts::PI;

/// C-11: between identical, parallel, directly opposed rectangles a × b at distance c.
/// Numerically, the bracket cancels catastrophically once X, Y ≲ 1e-4 (at X = Y = 1e-6 it returns
/// 0 against the true 3.2e-13); use the far-field limit XY/π there.
/// With X = a/c, Y = b/c:
/// F = 2/(πXY) { ln √[(1+X²)(1+Y²)/(1+X²+Y²)] + X√(1+Y²) atan(X/√(1+Y²))
///               + Y√(1+X²) atan(Y/√(1+X²)) − X atan X − Y atan Y }.
pub fn parallel_rectangles(a: f64, b: f64, c: f64) -> f64 {
    let (x, y) = (a / c, b / c);
    let (x2, y2) = (x * x, y * y);
    let log_term = 0.5 * ((1.0 + x2) * (1.0 + y2) / (1.0 + x2 + y2)).ln();
    let t1 = x * (1.0 + y2).sqrt() * (x / (1.0 + y2).sqrt()).atan();
    let t2 = y * (1.0 + x2).sqrt() * (y / (1.0 + x2).sqrt()).atan();
    2.0 / (PI * x * y) * (log_term + t1 + t2 - x * x.atan() - y * y.atan())
}

/// C-14: from rectangle w × l to rectangle h × l, perpendicular, sharing the edge of length l.
/// With H = h/l, W = w/l:
/// ```text
/// F = 1/(πW) { W atan(1/W) + H atan(1/H) − √(H²+W²) atan(1/√(H²+W²))
///   + ¼ ln[ (1+W²)(1+H²)/(1+W²+H²) · (W²(1+W²+H²)/((1+W²)(W²+H²)))^{W²}
///           · (H²(1+H²+W²)/((1+H²)(H²+W²)))^{H²} ] }
/// ```
pub fn perpendicular_rectangles_common_edge(w: f64, h: f64, l: f64) -> f64 {
    let (big_w, big_h) = (w / l, h / l);
    let (w2, h2) = (big_w * big_w, big_h * big_h);
    let s = (w2 + h2).sqrt();
    let arctangents =
        big_w * (1.0 / big_w).atan() + big_h * (1.0 / big_h).atan() - s * (1.0 / s).atan();
    let a = (1.0 + w2) * (1.0 + h2) / (1.0 + w2 + h2);
    let b = w2 * (1.0 + w2 + h2) / ((1.0 + w2) * (w2 + h2));
    let c = h2 * (1.0 + h2 + w2) / ((1.0 + h2) * (h2 + w2));
    let log_term = 0.25 * (a.ln() + w2 * b.ln() + h2 * c.ln());
    (arctangents + log_term) / (PI * big_w)
}

/// B-3: from a differential element to a parallel rectangle a × b at distance c whose corner lies
/// on the element's normal. With A = a/c, B = b/c:
/// F = 1/(2π) { A/√(1+A²) atan(B/√(1+A²)) + B/√(1+B²) atan(A/√(1+B²)) }.
pub fn differential_to_parallel_rectangle_corner(a: f64, b: f64, c: f64) -> f64 {
    let (big_a, big_b) = (a / c, b / c);
    let sa = (1.0 + big_a * big_a).sqrt();
    let sb = (1.0 + big_b * big_b).sqrt();
    (big_a / sa * (big_b / sa).atan() + big_b / sb * (big_a / sb).atan()) / (2.0 * PI)
}

/// B-13 (Nusselt): from a differential element to a coaxial parallel disk of radius r at height
/// h: F = r² / (r² + h²).
pub fn differential_to_coaxial_disk(r: f64, h: f64) -> f64 {
    r * r / (r * r + h * h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn catalog_values() {
        assert!((parallel_rectangles(1.0, 1.0, 1.0) - 0.199825).abs() < 1e-6);
        assert!((perpendicular_rectangles_common_edge(1.0, 1.0, 1.0) - 0.200044).abs() < 1e-6);
        assert!((differential_to_parallel_rectangle_corner(1.0, 1.0, 1.0) - 0.138532).abs() < 1e-6);
        assert_eq!(differential_to_coaxial_disk(1.0, 1.0), 0.5);
        // Limits: far apart → A cosθ cosθ/(π r²); very close → 1.
        let far = parallel_rectangles(1.0, 1.0, 100.0);
        assert!((far - 1.0 / (PI * 1e4)).abs() / far < 1e-3);
        assert!(parallel_rectangles(1.0, 1.0, 1e-3) > 0.998);
    }
}
