//! Randomised looks for training: what a real camera does to the same scene. Applied to the
//! rendered pixels, so the geometry (and the ground truth) is untouched.

use super::noise::hash2;
use vo_io::rng::SplitMix64;

/// A camera's response: grayscale (as KITTI's odometry frames: R = G = B), exposure gain,
/// gamma and sensor noise (standard deviation, in 0..1 units).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Looks {
    pub grayscale: bool,
    pub gain: f32,
    pub gamma: f32,
    pub noise: f32,
    pub seed: u64,
}

impl Default for Looks {
    fn default() -> Self {
        Self {
            grayscale: false,
            gain: 1.0,
            gamma: 1.0,
            noise: 0.0,
            seed: 0,
        }
    }
}

impl Looks {
    /// A drive's looks drawn from `seed`: gain 0.6-1.5, gamma 0.75-1.35, noise up to 2.5 %.
    pub fn random(seed: u64, grayscale: bool) -> Self {
        let mut rng = SplitMix64::new(seed ^ 0x100C5);
        Self {
            grayscale,
            gain: rng.range(0.6, 1.5) as f32,
            gamma: rng.range(0.75, 1.35) as f32,
            noise: rng.range(0.0, 0.025) as f32,
            seed,
        }
    }

    /// Whether these looks leave the rendering as it is.
    pub fn is_plain(&self) -> bool {
        *self == Self::default()
    }

    /// Applies the looks to frame `k`'s interleaved RGB8 pixels.
    pub fn apply(&self, k: usize, rgb: &mut [u8]) {
        if self.is_plain() {
            return;
        }
        for (i, px) in rgb.chunks_exact_mut(3).enumerate() {
            let mut c = [px[0], px[1], px[2]].map(|v| v as f32 / 255.0);
            if self.grayscale {
                let l = 0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2];
                c = [l; 3];
            }
            let n = if self.noise > 0.0 {
                // Gaussian-ish: the sum of two uniforms, per pixel and frame (grey noise).
                let h = hash2(self.seed, k as i64, i as i64);
                let u = ((h & 0xffff) as f32 + (h >> 16 & 0xffff) as f32) / 65535.0 - 1.0;
                u * self.noise * 2.45
            } else {
                0.0
            };
            for (o, v) in px.iter_mut().zip(c) {
                let v = (v * self.gain).clamp(0.0, 1.0).powf(self.gamma) + n;
                *o = (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_looks_change_nothing_and_grayscale_is_grey() {
        let mut px: Vec<u8> = (0..300).map(|i| (i * 7 % 256) as u8).collect();
        let before = px.clone();
        Looks::default().apply(3, &mut px);
        assert_eq!(px, before);
        Looks::random(5, true).apply(3, &mut px);
        assert!(px.chunks_exact(3).all(|p| p[0] == p[1] && p[1] == p[2]));
        assert_ne!(px, before);
    }
}
