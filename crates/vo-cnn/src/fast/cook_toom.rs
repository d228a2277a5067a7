//! Winograd's minimal filtering F(m, r) from interpolation points (the modified Cook-Toom
//! construction with a point at infinity), in f64:
//! `y = Aᵀ [(G g) ⊙ (Bᵀ d)]` for the correlation `y_i = Σ_k g_k d_{i+k}` of m outputs.
//!
//! With points a_0 … a_{α-2} and ∞ (α = m + r − 1), the linear convolution s = g * h is
//! recovered from its values s(a_j) = g(a_j) h(a_j) and its leading coefficient by Lagrange
//! interpolation; transposing that gives the correlation: `Aᵀ[i][j] = a_jⁱ`, `G[j][k] =
//! a_jᵏ / Π_{l≠j}(a_j − a_l)`, `Bᵀ[j] =` the coefficients of `Π_{l≠j}(x − a_l)`, and for ∞
//! the unit rows/columns and the coefficients of `Π_l(x − a_l)`. The fractions go to G (the
//! weights, transformed once), so Bᵀ has integer entries for integer points.

/// The three matrices of F(m, r).
#[derive(Clone, Debug)]
pub struct CookToom {
    pub m: usize,
    pub r: usize,
    /// `m x α`
    pub at: Vec<Vec<f64>>,
    /// `α x r`
    pub g: Vec<Vec<f64>>,
    /// `α x α`
    pub bt: Vec<Vec<f64>>,
}

/// Coefficients (lowest power first) of Π (x − a) over `roots`.
fn poly(roots: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut c = vec![1.0];
    for a in roots {
        let mut next = vec![0.0; c.len() + 1];
        for (i, v) in c.iter().enumerate() {
            next[i + 1] += v;
            next[i] -= a * v;
        }
        c = next;
    }
    c
}

impl CookToom {
    /// F(m, r) on the finite `points` (m + r − 2 of them, distinct) and ∞.
    pub fn new(m: usize, r: usize, points: &[f64]) -> Self {
        let alpha = m + r - 1;
        assert_eq!(points.len(), alpha - 1, "F({m}, {r}) needs {} finite points", alpha - 1);
        let mut at = vec![vec![0.0; alpha]; m];
        let mut g = vec![vec![0.0; r]; alpha];
        let mut bt = vec![vec![0.0; alpha]; alpha];
        for (j, &a) in points.iter().enumerate() {
            let d: f64 = points
                .iter()
                .enumerate()
                .filter(|(l, _)| *l != j)
                .map(|(_, &b)| a - b)
                .product();
            for (i, row) in at.iter_mut().enumerate() {
                row[j] = a.powi(i as i32);
            }
            for (k, v) in g[j].iter_mut().enumerate() {
                *v = a.powi(k as i32) / d;
            }
            let others = points.iter().enumerate().filter(|(l, _)| *l != j).map(|(_, &b)| b);
            for (n, c) in poly(others).into_iter().enumerate() {
                bt[j][n] = c;
            }
        }
        at[m - 1][alpha - 1] = 1.0;
        g[alpha - 1][r - 1] = 1.0;
        for (n, c) in poly(points.iter().copied()).into_iter().enumerate() {
            bt[alpha - 1][n] = c;
        }
        Self { m, r, at, g, bt }
    }

    pub fn alpha(&self) -> usize {
        self.m + self.r - 1
    }

    /// F(2,3) on 0, ±1.
    pub fn f23() -> Self {
        Self::new(2, 3, &[0.0, 1.0, -1.0])
    }

    /// F(4,3) on 0, ±2, ±1/2: the points are powers of two, so the transforms' entries are
    /// exact in binary, and its f32 error is half that of the usual points 0, ±1, ±2 (a search
    /// over five points from {0, ±1/4, ±1/3, ±1/2, ±1, ±3/2, ±2, ±3, ±4} found none better).
    pub fn f43() -> Self {
        Self::new(4, 3, &[0.0, 2.0, -2.0, 0.5, -0.5])
    }

    /// F(4,3) on the usual points 0, ±1, ±2 (for the error comparison).
    pub fn f43_usual() -> Self {
        Self::new(4, 3, &[0.0, 1.0, -1.0, 2.0, -2.0])
    }

    pub fn f63() -> Self {
        Self::new(6, 3, &[0.0, 1.0, -1.0, 2.0, -2.0, 0.5, -0.5])
    }

    /// One 2-D tile computed in f32 as a layer would: `Y = Aᵀ[(G g Gᵀ) ⊙ (Bᵀ d B)]A`
    /// (`g`: r x r, `d`: α x α, both row-major). For the error study.
    pub fn tile_f32(&self, g: &[f32], d: &[f32]) -> Vec<f32> {
        let (a, r, m) = (self.alpha(), self.r, self.m);
        let f = |v: &Vec<Vec<f64>>| -> Vec<Vec<f32>> {
            v.iter().map(|row| row.iter().map(|x| *x as f32).collect()).collect()
        };
        let (at, bt) = (f(&self.at), f(&self.bt));
        // U = G g Gᵀ in f64 (weights are transformed once, at load), then stored as f32.
        let mut u = vec![0.0f32; a * a];
        for i in 0..a {
            for j in 0..a {
                let mut s = 0.0f64;
                for k in 0..r {
                    for l in 0..r {
                        s += self.g[i][k] * g[k * r + l] as f64 * self.g[j][l];
                    }
                }
                u[i * a + j] = s as f32;
            }
        }
        let mul = |x: &[Vec<f32>], y: &[f32], n: usize, p: usize| -> Vec<f32> {
            // x: rows x n, y: n x p (row-major) → rows x p
            let mut out = vec![0.0f32; x.len() * p];
            for (i, row) in x.iter().enumerate() {
                for c in 0..p {
                    out[i * p + c] = (0..n).map(|k| row[k] * y[k * p + c]).sum();
                }
            }
            out
        };
        let transpose = |v: &[f32], rows: usize, cols: usize| -> Vec<f32> {
            (0..cols * rows).map(|i| v[(i % rows) * cols + i / rows]).collect()
        };
        // V = Bᵀ d B
        let bd = mul(&bt, d, a, a);
        let v = transpose(&mul(&bt, &transpose(&bd, a, a), a, a), a, a);
        let prod: Vec<f32> = u.iter().zip(&v).map(|(p, q)| p * q).collect();
        let am = mul(&at, &prod, a, a);
        transpose(&mul(&at, &transpose(&am, m, a), a, m), m, m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vo_core::rng::SplitMix64;

    /// Every construction computes the correlation (in f64 arithmetic, exactly up to rounding).
    #[test]
    fn the_matrices_compute_the_correlation() {
        let mut rng = SplitMix64::new(1);
        for t in [CookToom::f23(), CookToom::f43(), CookToom::f63()] {
            let (a, r, m) = (t.alpha(), t.r, t.m);
            let g: Vec<f64> = (0..r).map(|_| rng.range(-1.0, 1.0)).collect();
            let d: Vec<f64> = (0..a).map(|_| rng.range(-1.0, 1.0)).collect();
            let gg: Vec<f64> = (0..a).map(|j| (0..r).map(|k| t.g[j][k] * g[k]).sum()).collect();
            let bd: Vec<f64> = (0..a).map(|j| (0..a).map(|n| t.bt[j][n] * d[n]).sum()).collect();
            for i in 0..m {
                let y: f64 = (0..a).map(|j| t.at[i][j] * gg[j] * bd[j]).sum();
                let want: f64 = (0..r).map(|k| g[k] * d[i + k]).sum();
                assert!((y - want).abs() < 1e-12, "F({m},{r}) output {i}: {y} vs {want}");
            }
        }
        // The usual F(4,3)'s Bᵀ is the integer matrix of Lavin & Gray (up to row signs).
        assert_eq!(CookToom::f43_usual().bt[5], vec![0.0, 4.0, 0.0, -5.0, 0.0, 1.0]);
    }

    /// The measured error of each tile size in f32, against the tile's f64 correlation, on
    /// data of the encoder's kind (weights ±1/3, inputs ±1): larger tiles save
    /// multiplications and lose digits. Measured (rms / largest): F(2,3) 3.3e-8 / 2.0e-7,
    /// F(4,3) on 0, ±2, ±1/2 1.5e-7 / 1.9e-6, on the usual 0, ±1, ±2 2.3e-7 / 4.1e-6, F(6,3)
    /// 5.1e-7 / 8.5e-6. F(4,3) on the power-of-two points is the choice: 4x fewer
    /// multiplications than direct, half the usual points' largest error.
    #[test]
    fn larger_tiles_lose_digits() {
        let (mut rms, mut max) = (Vec::new(), Vec::new());
        for t in [CookToom::f23(), CookToom::f43(), CookToom::f43_usual(), CookToom::f63()] {
            let (a, m) = (t.alpha(), t.m);
            // The same weights and inputs for every construction.
            let mut rng = SplitMix64::new(2);
            let (mut sq, mut n, mut worst) = (0.0f64, 0usize, 0.0f64);
            for _ in 0..3000 {
                let g: Vec<f32> = (0..9).map(|_| rng.range(-0.33, 0.33) as f32).collect();
                let d: Vec<f32> = (0..64).map(|_| rng.range(-1.0, 1.0) as f32).collect();
                let y = t.tile_f32(&g, &d[..a * a]);
                for i in 0..m {
                    for j in 0..m {
                        let want: f64 = (0..3)
                            .flat_map(|k| (0..3).map(move |l| (k, l)))
                            .map(|(k, l)| g[k * 3 + l] as f64 * d[(i + k) * a + j + l] as f64)
                            .sum();
                        let e = (y[i * m + j] as f64 - want).abs();
                        (sq, n, worst) = (sq + e * e, n + 1, worst.max(e));
                    }
                }
            }
            let r = (sq / n as f64).sqrt();
            println!(
                "F({m},3) on {:?}: rms error {r:.2e}, largest {worst:.2e} (inputs ±1)",
                &t.at[1][..a - 1]
            );
            rms.push(r);
            max.push(worst);
        }
        assert!(rms[0] < rms[1] && rms[1] < rms[2] && rms[2] < rms[3], "{rms:?}");
        assert!(rms[1] < 0.8 * rms[2] && max[1] < 0.6 * max[2], "{rms:?} {max:?}");
    }
}
