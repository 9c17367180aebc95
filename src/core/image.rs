//! Bilinear lookup of RGB float images, as a GPU sampler reads them: the bake samples glTF
//! textures for albedo with it, and tests read lightmaps back the way Bevy's shader does.
//!
//! Each axis has its own [`Wrap`], the address modes of glTF samplers (clamp, repeat, mirrored
//! repeat) and of wgpu's (those and clamp to a border colour). A lookup near an edge blends the
//! texels the wrap names on the far side, as a GPU's linear filter does.

use glam::{DVec2, DVec3};

/// What a lookup reads past an image's edge along one axis.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Wrap {
    /// The edge texel (glTF `CLAMP_TO_EDGE`, wgpu `ClampToEdge`).
    #[default]
    ClampToEdge,
    /// The image tiled (glTF `REPEAT`, wgpu `Repeat`).
    Repeat,
    /// The image tiled with every other copy flipped: texel n − 1 − k at n + k
    /// (glTF `MIRRORED_REPEAT`, wgpu `MirrorRepeat`).
    MirroredRepeat,
    /// A fixed colour past the edge (wgpu `ClampToBorder`, whose border colours are black or
    /// white).
    ClampToBorder(DVec3),
}

impl Wrap {
    /// The texel that integer index `k` on an axis of `n` texels reads; `None`: the border.
    pub fn index(self, k: i64, n: u32) -> Option<usize> {
        let n = i64::from(n.max(1));
        match self {
            Wrap::ClampToEdge => Some(k.clamp(0, n - 1) as usize),
            Wrap::Repeat => Some(k.rem_euclid(n) as usize),
            Wrap::MirroredRepeat => {
                let m = k.rem_euclid(2 * n);
                Some(if m < n { m } else { 2 * n - 1 - m } as usize)
            }
            Wrap::ClampToBorder(_) => (0..n).contains(&k).then_some(k as usize),
        }
    }

    /// A small code for hashing a texture's sampler (0 clamp, 1 repeat, 2 mirrored, 3 border).
    pub fn code(self) -> u8 {
        match self {
            Wrap::ClampToEdge => 0,
            Wrap::Repeat => 1,
            Wrap::MirroredRepeat => 2,
            Wrap::ClampToBorder(_) => 3,
        }
    }

    fn border(self) -> DVec3 {
        match self {
            Wrap::ClampToBorder(colour) => colour,
            _ => DVec3::ZERO,
        }
    }
}

/// Bilinear lookup of a row-major RGB image at normalized UV (texel centres at (i + ½) / size),
/// each axis wrapped by its [`Wrap`], as a GPU sampler does.
pub fn bilinear(texels: &[DVec3], width: u32, height: u32, uv: DVec2, wrap: [Wrap; 2]) -> DVec3 {
    let x = uv.x * width as f64 - 0.5;
    let y = uv.y * height as f64 - 0.5;
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let fetch = |i: f64, j: f64| {
        let column = wrap[0].index(i as i64, width);
        let row = wrap[1].index(j as i64, height);
        match (column, row) {
            (Some(column), Some(row)) => texels[row * width as usize + column],
            (None, _) => wrap[0].border(),
            (_, None) => wrap[1].border(),
        }
    };
    let top = fetch(x0, y0).lerp(fetch(x0 + 1.0, y0), fx);
    let bottom = fetch(x0, y0 + 1.0).lerp(fetch(x0 + 1.0, y0 + 1.0), fx);
    top.lerp(bottom, fy)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 4 × 1 ramp, texel k holding k.
    fn ramp() -> Vec<DVec3> {
        (0..4).map(|k| DVec3::splat(k as f64)).collect()
    }

    fn at(u: f64, wrap: Wrap) -> f64 {
        bilinear(&ramp(), 4, 1, DVec2::new(u, 0.5), [wrap, Wrap::ClampToEdge]).x
    }

    #[test]
    fn inside_the_image_every_wrap_reads_the_same_bilinear_value() {
        for wrap in [
            Wrap::ClampToEdge,
            Wrap::Repeat,
            Wrap::MirroredRepeat,
            Wrap::ClampToBorder(DVec3::ONE),
        ] {
            // Texel centres at (k + ½) / 4; halfway between texels 1 and 2.
            assert_eq!(at(0.375, wrap), 1.0);
            assert_eq!(at(0.5, wrap), 1.5);
            assert_eq!(at(0.625, wrap), 2.0);
        }
    }

    #[test]
    fn past_the_edge_each_wrap_reads_its_own_texels() {
        // u = 1.125 is texel position 4.5: the centre of the fifth texel from the start.
        assert_eq!(at(1.25 - 0.125, Wrap::ClampToEdge), 3.0);
        assert_eq!(at(1.125, Wrap::Repeat), 0.0);
        // Mirrored: texels 0 1 2 3 | 3 2 1 0 | 0 1 …, so the fifth is 3 and the sixth 2.
        assert_eq!(at(1.125, Wrap::MirroredRepeat), 3.0);
        assert_eq!(at(1.375, Wrap::MirroredRepeat), 2.0);
        assert_eq!(at(-0.125, Wrap::MirroredRepeat), 0.0);
        assert_eq!(at(-0.375, Wrap::MirroredRepeat), 1.0);
        assert_eq!(at(2.125, Wrap::MirroredRepeat), 0.0);
        assert_eq!(at(1.125, Wrap::ClampToBorder(DVec3::splat(9.0))), 9.0);
        // Halfway between the last texel and the border.
        assert_eq!(at(1.0, Wrap::ClampToBorder(DVec3::splat(9.0))), 6.0);
    }

    #[test]
    fn mirrored_repeat_is_continuous_across_every_edge_and_has_period_two() {
        for k in 0..64 {
            let u = -2.0 + k as f64 / 16.0;
            let (a, b) = (
                at(u, Wrap::MirroredRepeat),
                at(u + 2.0, Wrap::MirroredRepeat),
            );
            assert!((a - b).abs() < 1e-12, "period 2 at u = {u}");
            // Mirrored about u = 0 and u = 1.
            assert!(
                (at(-u, Wrap::MirroredRepeat) - a).abs() < 1e-12,
                "mirror at 0, u = {u}"
            );
            assert!(
                (at(2.0 - u, Wrap::MirroredRepeat) - a).abs() < 1e-12,
                "mirror at 1"
            );
        }
    }

    #[test]
    fn an_index_past_either_end_of_one_texel_stays_on_it() {
        for wrap in [Wrap::ClampToEdge, Wrap::Repeat, Wrap::MirroredRepeat] {
            for k in -3..3 {
                assert_eq!(wrap.index(k, 1), Some(0));
            }
        }
        assert_eq!(Wrap::ClampToBorder(DVec3::ZERO).index(-1, 1), None);
    }
}
