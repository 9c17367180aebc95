//! RGB9E5 (Vulkan spec, "Shared Exponent Conversion"; EXT_texture_shared_exponent), the texel
//! format of the KTX2 lightmaps and irradiance volumes a bake ships: three 9-bit mantissas and
//! one 5-bit exponent shared by the texel, bias 15, value = m · 2^(e − 15 − 9). The exponent is
//! the largest channel's, so each channel is kept to within half a step of 2^(e − 24): about
//! 1/1024 of the texel's largest channel, and dimmer channels of a strongly coloured texel lose
//! relative precision. Values are clamped to [0, 65408], the format's range.
//!
//! Compiled without the baker: the runtime plugin re-encodes lightmaps it recombines from light
//! layers.

use glam::DVec3;

/// Mantissa bits, exponent bias and the largest exponent of RGB9E5.
const MANTISSA_BITS: i32 = 9;
const BIAS: i32 = 15;
const MAX_EXPONENT: i32 = 31;

/// The largest value RGB9E5 holds: (2⁹ − 1)/2⁹ · 2^(31 − 15).
pub const RGB9E5_MAX: f64 = 511.0 / 512.0 * 65536.0;

/// One texel as RGB9E5 (red in bits 0–8, green 9–17, blue 18–26, the exponent 27–31), rounding
/// to nearest. NaN and negative channels become 0.
pub fn encode_rgb9e5(rgb: DVec3) -> u32 {
    let clamp = |v: f64| {
        if v.is_finite() {
            v.clamp(0.0, RGB9E5_MAX)
        } else if v == f64::INFINITY {
            RGB9E5_MAX
        } else {
            0.0
        }
    };
    let (r, g, b) = (clamp(rgb.x), clamp(rgb.y), clamp(rgb.z));
    let max = r.max(g).max(b);
    // ⌊log₂ max⌋ from the binary exponent, exact (log2 can round across a power of two).
    let floor_log2 = if max > 0.0 {
        ((max.to_bits() >> 52) & 0x7ff) as i32 - 1023
    } else {
        i32::MIN / 2
    };
    let mut exponent = floor_log2.max(-BIAS - 1) + 1 + BIAS;
    let step = |exponent: i32| 2f64.powi(exponent - BIAS - MANTISSA_BITS);
    if (max / step(exponent) + 0.5).floor() >= (1 << MANTISSA_BITS) as f64 {
        exponent += 1;
    }
    let exponent = exponent.min(MAX_EXPONENT);
    let quantize = |v: f64| ((v / step(exponent) + 0.5).floor() as u32).min(511);
    quantize(r) | (quantize(g) << 9) | (quantize(b) << 18) | ((exponent as u32) << 27)
}

/// The value of an RGB9E5 texel.
pub fn decode_rgb9e5(texel: u32) -> DVec3 {
    let exponent = (texel >> 27) as i32;
    let scale = 2f64.powi(exponent - BIAS - MANTISSA_BITS);
    DVec3::new(
        (texel & 511) as f64,
        ((texel >> 9) & 511) as f64,
        ((texel >> 18) & 511) as f64,
    ) * scale
}

/// The largest error RGB9E5 may make on a texel: half a step at its exponent.
pub fn rgb9e5_tolerance(rgb: DVec3) -> f64 {
    let exponent = (encode_rgb9e5(rgb) >> 27) as i32;
    0.5 * 2f64.powi(exponent - BIAS - MANTISSA_BITS)
}

/// Per texel, Σ_l weights[l] ⊙ layers[l] (RGB9E5 texels, one slice per layer, all of one
/// length), written as RGB9E5 little-endian bytes into `out` (4 a texel): how the runtime shows
/// a layered bake's lightmap at the weights a game sets.
pub fn weighted_sum(layers: &[&[u32]], weights: &[[f32; 3]], out: &mut [u8]) {
    assert_eq!(layers.len(), weights.len(), "one weight per layer");
    let texels = out.len() / 4;
    assert!(
        layers.iter().all(|l| l.len() == texels),
        "every layer has one texel per output texel"
    );
    let weights: Vec<DVec3> = weights
        .iter()
        .map(|w| DVec3::from_array(w.map(f64::from)))
        .collect();
    for (t, bytes) in out.chunks_exact_mut(4).enumerate() {
        let sum: DVec3 = layers
            .iter()
            .zip(&weights)
            .map(|(layer, w)| decode_rgb9e5(layer[t]) * *w)
            .sum();
        bytes.copy_from_slice(&encode_rgb9e5(sum).to_le_bytes());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_weighted_sum_of_layers_is_each_texel_s_weighted_sum_to_the_format_s_step() {
        let a = [DVec3::new(1.0, 0.5, 0.25), DVec3::new(0.0, 2.0, 8.0)];
        let b = [DVec3::new(0.5, 0.5, 0.5), DVec3::new(3.0, 0.0, 1.0)];
        let encode = |v: &[DVec3]| v.iter().map(|t| encode_rgb9e5(*t)).collect::<Vec<u32>>();
        let (la, lb) = (encode(&a), encode(&b));
        let weights = [[0.5, 1.0, 2.0], [2.0, 0.0, 1.0]];
        let mut out = vec![0u8; 8];
        weighted_sum(&[&la, &lb], &weights, &mut out);
        for t in 0..2 {
            let got = decode_rgb9e5(u32::from_le_bytes(
                out[4 * t..4 * t + 4].try_into().unwrap(),
            ));
            let want = a[t] * DVec3::new(0.5, 1.0, 2.0) + b[t] * DVec3::new(2.0, 0.0, 1.0);
            assert!(
                (got - want).abs().max_element() <= 2.0 * rgb9e5_tolerance(want),
                "{got} {want}"
            );
        }
        // Weights (1, 1) of one layer and a dark one give the layer back exactly.
        let dark = vec![0u32; 2];
        weighted_sum(&[&la, &dark], &[[1.0; 3], [1.0; 3]], &mut out);
        for t in 0..2 {
            assert_eq!(
                u32::from_le_bytes(out[4 * t..4 * t + 4].try_into().unwrap()),
                la[t]
            );
        }
    }
}
