//! Bilinear lookup of RGB float images, as a GPU sampler reads them: the bake samples glTF
//! textures for albedo with it, and tests read lightmaps back the way Bevy's shader does.

use glam::{DVec2, DVec3};

/// Bilinear lookup of a row-major RGB image at normalized UV (texel centres at (i + ½) / size),
/// each axis repeating or clamped to the edge, as a GPU sampler does.
pub fn bilinear(texels: &[DVec3], width: u32, height: u32, uv: DVec2, repeat: [bool; 2]) -> DVec3 {
    let x = uv.x * width as f64 - 0.5;
    let y = uv.y * height as f64 - 0.5;
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let wrap = |k: f64, n: u32, repeat: bool| -> usize {
        let (k, n) = (k as i64, n as i64);
        if repeat {
            k.rem_euclid(n) as usize
        } else {
            k.clamp(0, n - 1) as usize
        }
    };
    let fetch = |i: f64, j: f64| {
        texels[wrap(j, height, repeat[1]) * width as usize + wrap(i, width, repeat[0])]
    };
    let top = fetch(x0, y0).lerp(fetch(x0 + 1.0, y0), fx);
    let bottom = fetch(x0, y0 + 1.0).lerp(fetch(x0 + 1.0, y0 + 1.0), fx);
    top.lerp(bottom, fy)
}
