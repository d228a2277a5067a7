//! Randomised surface textures (`vo-synth --textures`): every wall, car and ground patch gets
//! its own texture scale, contrast and pattern, drawn from its texture seed, instead of the
//! plain city's one weak grain. Real scenes are textured at every scale and with high contrast
//! (FlowNet learnt flow that transfers to real frames from randomly textured objects); a model
//! that only saw smooth walls with window grids may read real texture as motion it never saw.
//!
//! Everything is a function of the seed and the point, so the plain city's random draws are
//! untouched: a drive without `--textures` renders byte-identically.

use super::noise::{band, fbm, hash2, value2};

/// One surface's texture parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Texture {
    /// The seed it was drawn from, which its noise is also made from.
    seed: u64,
    /// Coarsest noise scale, metres (0.08-3).
    scale: f64,
    octaves: u32,
    /// Brightness swing around the surface's colour, 0.2-1.0 of it.
    contrast: f32,
    /// Blotches of a second colour (two-tone surfaces: stains, moss, paint), 0 for none.
    blotch: f32,
    second: [f32; 3],
    /// Horizontal courses (brick, siding, planks), metres between them; 0 for none.
    courses: f64,
}

fn unit(h: u64, k: u64) -> f64 {
    (hash2(h, k as i64, 0x7E57) >> 11) as f64 / (1u64 << 53) as f64
}

impl Texture {
    pub(super) fn draw(seed: u64) -> Self {
        let u = |k| unit(seed, k);
        let tone = 0.25 + 0.7 * u(6) as f32;
        Self {
            seed,
            scale: 0.08 * 37.5f64.powf(u(0)),
            octaves: 2 + (u(1) * 4.0) as u32,
            contrast: (0.2 + 0.8 * u(2)) as f32,
            blotch: if u(3) < 0.4 { (0.3 + 0.6 * u(4)) as f32 } else { 0.0 },
            second: [tone * (0.8 + 0.4 * u(7) as f32), tone, tone * (0.8 + 0.4 * u(8) as f32)],
            courses: if u(5) < 0.3 { 0.07 + 0.5 * u(9) } else { 0.0 },
        }
    }

    /// The surface colour at face coordinates (u, v), metres, for a pixel footprint `fw`.
    pub(super) fn shade(&self, colour: [f32; 3], u: f64, v: f64, fw: f64) -> [f32; 3] {
        let seed = self.seed;
        let grain = fbm(seed ^ 0x7E47, u, v, self.scale, self.octaves, fw);
        let mut c = colour.map(|x| x * (1.0 - 0.5 * self.contrast + self.contrast * grain));
        if self.blotch > 0.0 {
            let b = value2(seed ^ 0xB107, u / (4.0 * self.scale), v / (4.0 * self.scale));
            let t = (((b - 0.55) * 6.0).clamp(0.0, 1.0) * self.blotch).min(1.0);
            c = [0, 1, 2].map(|i| c[i] + (self.second[i] * (0.7 + 0.6 * grain) - c[i]) * t);
        }
        if self.courses > 0.0 {
            let joint = band(v, 0.0, 0.15 * self.courses, self.courses, fw);
            c = c.map(|x| x * (1.0 - 0.45 * joint));
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn textures_vary_between_surfaces_and_are_textured() {
        let draws: Vec<Texture> = (0..64).map(|s| Texture::draw(s * 7919)).collect();
        let scales: Vec<f64> = draws.iter().map(|t| t.scale).collect();
        let (lo, hi) = scales
            .iter()
            .fold((f64::MAX, 0.0f64), |(a, b), &s| (a.min(s), b.max(s)));
        assert!(lo < 0.3 && hi > 1.5, "scales {lo}..{hi}");
        assert!(draws.iter().any(|t| t.blotch > 0.0) && draws.iter().any(|t| t.blotch == 0.0));
        assert!(draws.iter().any(|t| t.courses > 0.0));
        assert_eq!(Texture::draw(5), Texture::draw(5));
        // A surface seen sharply varies across a metre; seen from far (a footprint of 10 m)
        // it fades to its mean instead of aliasing.
        let t = Texture::draw(11);
        let row = |fw: f64| -> (f32, f32) {
            (0..200)
                .map(|i| t.shade([0.5; 3], i as f64 * 0.01, 1.3, fw)[1])
                .fold((f32::MAX, 0.0f32), |(a, b), x| (a.min(x), b.max(x)))
        };
        let (sharp, far) = (row(0.001), row(10.0));
        assert!(sharp.1 - sharp.0 > 0.02, "sharp {sharp:?}");
        assert!(far.1 - far.0 < sharp.1 - sharp.0, "far {far:?} sharp {sharp:?}");
    }

    /// `--textures` changes what the city looks like, not the drive: the same poses, other
    /// pixels, and more fine detail (the mean absolute difference of neighbouring pixels).
    #[test]
    fn textures_change_the_looks_not_the_drive() {
        let cfg = crate::SynthConfig {
            width: 96,
            height: 32,
            frames: 4,
            seed: 3,
        };
        let scenery = crate::Scenery {
            textures: true,
            ..crate::Scenery::default()
        };
        let plain = crate::Drive::generate(cfg).unwrap();
        let textured = crate::Drive::generate_in(cfg, scenery).unwrap();
        assert_eq!(plain.poses, textured.poses);
        let detail = |d: &crate::Drive| {
            let mut rgb = vec![0u8; 96 * 32 * 3];
            d.render_rgb(3, &mut rgb);
            let g: Vec<f64> = rgb.chunks_exact(3).map(|p| p[1] as f64).collect();
            let sum: f64 = g
                .chunks_exact(96)
                .flat_map(|r| r.windows(2).map(|w| (w[1] - w[0]).abs()))
                .sum();
            (rgb, sum / (95.0 * 32.0))
        };
        let ((a, da), (b, db)) = (detail(&plain), detail(&textured));
        assert_ne!(a, b);
        assert!(db > da, "detail plain {da:.2}, textured {db:.2}");
    }
}
