//! The AVX2/FMA kernel both weight formats use, written once as a template: formats differ
//! only in how eight stored weights become a `__m256` (`vmovups`, or `vcvtph2ps` for f16).
//!
//! One 8-lane accumulator per (row, vector), FMA over 8 columns at a time in column order,
//! then a fixed horizontal sum and the scalar tail: each output is the same sequence of
//! operations whatever the row block, the batch or the thread count. A batch takes the columns
//! in chunks of [`KC`] with the accumulators kept in memory between chunks (a store and a load
//! are exact, so the bits stay those of one vector alone): a panel's chunk stays in L2 while
//! every vector of the batch passes over it, and the batch reads the weights once from memory
//! however many vectors it has.

/// For batches, columns per chunk and rows per panel: a panel's chunk (256 KiB of f32) and
/// the vectors' chunks (16 KiB each) stay in L2 while every vector passes over the panel.
pub const KC: usize = 4096;
pub const PANEL: usize = 16;
/// Bytes of vectors that stay in a 1-2 MiB L2 while the rows stream past.
pub const L2_VECTORS: usize = 512 << 10;

/// The fixed horizontal sum of an accumulator (the AVX-512 kernel sums its halves with it too,
/// which keeps its bits those of this kernel).
#[target_feature(enable = "avx2,fma")]
pub(super) fn hsum(v: std::arch::x86_64::__m256) -> f32 {
    use std::arch::x86_64::*;
    let s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
    let s = _mm_add_ps(s, _mm_movehl_ps(s, s));
    let s = _mm_add_ss(s, _mm_shuffle_ps(s, s, 1));
    _mm_cvtss_f32(s)
}

macro_rules! kernel {
    ($format:ident, $ty:ty, $load:path, $widen:path) => {
        pub mod $format {
            use super::{KC, L2_VECTORS, PANEL, hsum};
            use std::arch::x86_64::*;

            /// AVX2, FMA and F16C, unless `VO_ISA` rules them out (vo-core's detector).
            pub fn available() -> bool {
                vo_core::Isa::Avx2.enabled()
            }

            /// Rows `r..r + R` against vectors `j..j + K` over columns `c0..c1` (multiples
            /// of 8), continuing the accumulators `acc[row * k + vector]`.
            ///
            /// # Safety
            /// AVX2, FMA, F16C; rows, vectors and columns in bounds.
            #[target_feature(enable = "avx2,fma,f16c")]
            #[inline]
            unsafe fn block<const R: usize, const K: usize>(
                a: &[$ty],
                cols: usize,
                xs: &[f32],
                k: usize,
                (r, j): (usize, usize),
                (c0, c1): (usize, usize),
                acc: &mut [__m256],
            ) {
                debug_assert!((r + R) * cols <= a.len() && (j + K) * cols <= xs.len() && c1 <= cols);
                let ap: [*const $ty; R] = std::array::from_fn(|i| unsafe { a.as_ptr().add((r + i) * cols) });
                let xp: [*const f32; K] = std::array::from_fn(|q| unsafe { xs.as_ptr().add((j + q) * cols) });
                let mut s: [[__m256; K]; R] =
                    std::array::from_fn(|i| std::array::from_fn(|q| acc[(r + i) * k + j + q]));
                let mut c = c0;
                while c < c1 {
                    let av: [__m256; R] = std::array::from_fn(|i| unsafe { $load(ap[i].add(c)) });
                    for q in 0..K {
                        let xv = unsafe { _mm256_loadu_ps(xp[q].add(c)) };
                        for i in 0..R {
                            s[i][q] = _mm256_fmadd_ps(av[i], xv, s[i][q]);
                        }
                    }
                    c += 8;
                }
                for i in 0..R {
                    for q in 0..K {
                        acc[(r + i) * k + j + q] = s[i][q];
                    }
                }
            }

            /// Vectors `j..j + K` against rows `r0..r1` over one column chunk, `R` rows a block.
            ///
            /// # Safety
            /// As [`block`]; the caller bounds `j + K` and the chunk.
            #[target_feature(enable = "avx2,fma,f16c")]
            unsafe fn pass<const R: usize, const K: usize>(
                a: &[$ty],
                (r0, r1, cols): (usize, usize, usize),
                xs: &[f32],
                k: usize,
                j: usize,
                chunk: (usize, usize),
                acc: &mut [__m256],
            ) {
                let mut r = r0;
                // SAFETY (both calls): r + R <= r1, resp. r < r1.
                while r + R <= r1 {
                    unsafe { block::<R, K>(a, cols, xs, k, (r, j), chunk, acc) };
                    r += R;
                }
                while r < r1 {
                    unsafe { block::<1, K>(a, cols, xs, k, (r, j), chunk, acc) };
                    r += 1;
                }
            }

            /// `out[j * rows + r] = a[r, ..] · xs[j]`.
            ///
            /// # Safety
            /// The CPU must have AVX2, FMA and F16C.
            #[target_feature(enable = "avx2,fma,f16c")]
            pub unsafe fn rows_dot(a: &[$ty], rows: usize, cols: usize, xs: &[f32], k: usize, out: &mut [f32]) {
                assert!(a.len() >= rows * cols && xs.len() >= k * cols && out.len() >= k * rows);
                let main = cols / 8 * 8;
                let mut acc = vec![_mm256_setzero_ps(); rows * k];
                // Vectors that fit in L2 beside the rows: rows streamed whole. More: panels of
                // rows, each chunk of a panel kept in L2 while every vector passes over it.
                let fits = k * cols * 4 <= L2_VECTORS;
                let (panel, kc) = if fits { (rows, main.max(8)) } else { (PANEL, KC) };
                for r0 in (0..rows).step_by(panel) {
                    let dims = (r0, (r0 + panel).min(rows), cols);
                    for c0 in (0..main).step_by(kc) {
                        let chunk = (c0, (c0 + kc).min(main));
                        // Register budget (16 ymm): R·K accumulators + R rows + one vector chunk.
                        let mut j = 0;
                        // SAFETY (all calls): j + K <= k, the panel and chunk in bounds.
                        while j + 4 <= k {
                            unsafe { pass::<2, 4>(a, dims, xs, k, j, chunk, &mut acc) };
                            j += 4;
                        }
                        match k - j {
                            3 => unsafe { pass::<3, 3>(a, dims, xs, k, j, chunk, &mut acc) },
                            2 => unsafe { pass::<4, 2>(a, dims, xs, k, j, chunk, &mut acc) },
                            1 => unsafe { pass::<4, 1>(a, dims, xs, k, j, chunk, &mut acc) },
                            _ => {}
                        }
                    }
                }
                for r in 0..rows {
                    for j in 0..k {
                        let mut v = hsum(acc[r * k + j]);
                        for c in main..cols {
                            v += $widen(a[r * cols + c]) * xs[j * cols + c];
                        }
                        out[j * rows + r] = v;
                    }
                }
            }
        }
    };
}

/// # Safety
/// AVX; eight f32 at `p`.
#[target_feature(enable = "avx")]
#[inline]
unsafe fn load_f32(p: *const f32) -> std::arch::x86_64::__m256 {
    unsafe { std::arch::x86_64::_mm256_loadu_ps(p) }
}

/// # Safety
/// F16C; eight f16 at `p` (a transparent u16 each: one 128-bit load).
#[target_feature(enable = "avx,f16c")]
#[inline]
unsafe fn load_f16(p: *const half::f16) -> std::arch::x86_64::__m256 {
    use std::arch::x86_64::*;
    unsafe { _mm256_cvtph_ps(_mm_loadu_si128(p.cast())) }
}

fn widen_f32(x: f32) -> f32 {
    x
}

kernel!(f32, f32, super::load_f32, super::widen_f32);
kernel!(f16, half::f16, super::load_f16, half::f16::to_f32);
