//! Separable triangle-filter resampling, the "bilinear" of PIL/torchvision: plain bilinear
//! with half-pixel centres when enlarging, a triangle widened by the scale when shrinking (so a
//! 1241 → 608 reduction averages instead of aliasing).

/// Per-output-sample source window and weights along one axis.
#[derive(Clone, Debug, PartialEq)]
pub struct AxisWeights {
    pub src: usize,
    pub dst: usize,
    /// First source index of each output sample.
    pub start: Vec<usize>,
    /// Number of taps of each output sample.
    pub taps: Vec<usize>,
    /// `dst * stride` weights, row i holds the taps of output i; rows sum to 1.
    pub weights: Vec<f32>,
    pub stride: usize,
}

impl AxisWeights {
    pub fn new(src: usize, dst: usize) -> Self {
        assert!(src > 0 && dst > 0);
        let ratio = src as f64 / dst as f64;
        let scale = ratio.max(1.0);
        let support = scale;
        let stride = (2.0 * support).ceil() as usize + 2;
        let mut start = Vec::with_capacity(dst);
        let mut taps = Vec::with_capacity(dst);
        let mut weights = vec![0.0f32; dst * stride];
        let mut w = vec![0.0f64; stride];
        for i in 0..dst {
            let centre = (i as f64 + 0.5) * ratio;
            let lo = ((centre - support + 0.5).floor().max(0.0)) as usize;
            let hi = ((centre + support + 0.5).floor() as usize).min(src);
            let n = hi - lo;
            let mut sum = 0.0;
            for (j, wj) in w.iter_mut().enumerate().take(n) {
                let x = ((lo + j) as f64 - centre + 0.5) / scale;
                *wj = (1.0 - x.abs()).max(0.0);
                sum += *wj;
            }
            for j in 0..n {
                weights[i * stride + j] = (w[j] / sum) as f32;
            }
            start.push(lo);
            taps.push(n);
        }
        Self {
            src,
            dst,
            start,
            taps,
            weights,
            stride,
        }
    }

    #[inline]
    pub fn row(&self, i: usize) -> (usize, &[f32]) {
        let w = &self.weights[i * self.stride..i * self.stride + self.taps[i]];
        (self.start[i], w)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_are_normalised_and_identity_is_exact() {
        for (s, d) in [(1226, 640), (370, 192), (100, 320), (64, 64), (7, 3)] {
            let a = AxisWeights::new(s, d);
            for i in 0..d {
                let (lo, w) = a.row(i);
                assert!(lo + w.len() <= s);
                let sum: f32 = w.iter().sum();
                assert!((sum - 1.0).abs() < 1e-6);
            }
        }
        let id = AxisWeights::new(10, 10);
        for i in 0..10 {
            let (lo, w) = id.row(i);
            let nz: Vec<(usize, f32)> = w
                .iter()
                .enumerate()
                .filter(|(_, v)| **v != 0.0)
                .map(|(j, v)| (lo + j, *v))
                .collect();
            assert_eq!(nz, vec![(i, 1.0)]);
        }
    }

    #[test]
    fn enlarging_is_half_pixel_bilinear() {
        // 2 → 4: outputs at source coordinates -0.25, 0.25, 0.75, 1.25 (clamped at the edges).
        let a = AxisWeights::new(2, 4);
        let (lo, w) = a.row(1);
        assert_eq!(lo, 0);
        assert!((w[0] - 0.75).abs() < 1e-7 && (w[1] - 0.25).abs() < 1e-7);
    }
}
