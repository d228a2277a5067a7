//! Stateless value noise and box-filtered patterns: textures with no storage that stay
//! stable from frame to frame and fade instead of aliasing when a pixel covers many texels.

use vo_io::rng::mix64;

#[inline]
pub fn hash2(seed: u64, x: i64, y: i64) -> u64 {
    mix64(seed ^ mix64((x as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)))
}

#[inline]
fn unit(h: u64) -> f32 {
    (h >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
}

/// Smooth value noise in [0, 1) with lattice spacing 1.
#[inline]
pub fn value2(seed: u64, x: f64, y: f64) -> f32 {
    let (xf, yf) = (x.floor(), y.floor());
    let (xi, yi) = (xf as i64, yf as i64);
    let (fx, fy) = ((x - xf) as f32, (y - yf) as f32);
    let (sx, sy) = (fx * fx * (3.0 - 2.0 * fx), fy * fy * (3.0 - 2.0 * fy));
    let a = unit(hash2(seed, xi, yi));
    let b = unit(hash2(seed, xi + 1, yi));
    let c = unit(hash2(seed, xi, yi + 1));
    let d = unit(hash2(seed, xi + 1, yi + 1));
    let top = a + (b - a) * sx;
    let bot = c + (d - c) * sx;
    top + (bot - top) * sy
}

/// Octaves of value noise from `scale` metres down; octaves finer than twice the pixel
/// footprint `fw` (metres) are replaced by their mean.
pub fn fbm(seed: u64, x: f64, y: f64, scale: f64, octaves: u32, fw: f64) -> f32 {
    let (mut sum, mut amp, mut norm, mut s) = (0.0f32, 1.0f32, 0.0f32, scale);
    for o in 0..octaves {
        let fade = ((s / (2.0 * fw.max(1e-6)) - 1.0).clamp(0.0, 1.0)) as f32;
        let v = if fade > 0.0 {
            value2(seed.wrapping_add(o as u64), x / s, y / s)
        } else {
            0.5
        };
        sum += amp * (0.5 + (v - 0.5) * fade);
        norm += amp;
        amp *= 0.55;
        s *= 0.45;
    }
    sum / norm
}

/// Fraction of the interval `[x - fw/2, x + fw/2]` covered by the periodic band
/// `[lo, hi] (mod period)`: a box-filtered stripe.
pub fn band(x: f64, lo: f64, hi: f64, period: f64, fw: f64) -> f32 {
    let duty = (hi - lo) / period;
    if fw >= period {
        return duty as f32;
    }
    let fw = fw.max(1e-9);
    // Integral of the indicator from 0 to t, per period.
    let cum = |t: f64| {
        let k = (t / period).floor();
        let r = t - k * period;
        k * (hi - lo) + (r - lo).clamp(0.0, hi - lo)
    };
    ((cum(x + 0.5 * fw) - cum(x - 0.5 * fw)) / fw).clamp(0.0, 1.0) as f32
}

/// Box-filtered single interval `[lo, hi]` (not periodic).
pub fn interval(x: f64, lo: f64, hi: f64, fw: f64) -> f32 {
    let fw = fw.max(1e-9);
    let a = (x - 0.5 * fw).max(lo);
    let b = (x + 0.5 * fw).min(hi);
    ((b - a).max(0.0) / fw).min(1.0) as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn band_filters_to_its_duty_cycle() {
        assert_eq!(band(0.5, 0.0, 1.0, 2.0, 1e-6), 1.0);
        assert_eq!(band(1.5, 0.0, 1.0, 2.0, 1e-6), 0.0);
        assert!((band(1.0, 0.0, 1.0, 2.0, 0.5) - 0.5).abs() < 1e-6);
        assert!((band(7.3, 0.0, 1.0, 2.0, 10.0) - 0.5).abs() < 1e-6);
        assert!((interval(1.0, 0.0, 1.0, 1.0) - 0.5).abs() < 1e-6);
        let v = value2(3, 1.25, 7.5);
        assert!((0.0..1.0).contains(&v));
        assert_eq!(fbm(1, 3.0, 4.0, 2.0, 3, 1e3), 0.5);
    }
}
