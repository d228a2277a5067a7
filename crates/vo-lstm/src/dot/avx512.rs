//! The AVX-512 kernel for batches (two vectors or more), giving the AVX2 kernel's bits with
//! twice its lanes per instruction.
//!
//! A zmm accumulator holds two of the AVX2 kernel's: one row against a *pair* of vectors, the
//! first vector's eight lanes low, the second's high. The row's eight columns are broadcast to
//! both halves (a load, no shuffle) and the pair's columns come from a copy of the vectors
//! interleaved eight columns at a time ([`pair`], made once per product). Each lane therefore
//! runs exactly the FMA sequence of the AVX2 kernel's lane, and each half is summed by its
//! [`hsum`](super::avx2::hsum): the outputs equal the AVX2 kernel's bit for bit, so a
//! trajectory does not depend on which of the two a CPU runs.

/// Pairs of `k` vectors of `cols`, interleaved by eight columns over the first `cols / 8 * 8`
/// (the tail is read from the plain vectors); an odd last vector is paired with zeros.
pub fn pair(xs: &[f32], k: usize, cols: usize) -> Vec<super::Line> {
    let main = cols / 8 * 8;
    // 2 · main floats per pair: whole lines.
    let mut lines = vec![super::Line::default(); k.div_ceil(2) * 2 * main / 16];
    // SAFETY: a Line is 16 f32 and nothing else (repr C).
    let out: &mut [f32] = unsafe { std::slice::from_raw_parts_mut(lines.as_mut_ptr().cast(), lines.len() * 16) };
    for (j, x) in xs.chunks_exact(cols).enumerate().take(k) {
        let base = j / 2 * 2 * main + j % 2 * 8;
        for c in (0..main).step_by(8) {
            out[base + 2 * c..base + 2 * c + 8].copy_from_slice(&x[c..c + 8]);
        }
    }
    lines
}

/// Columns of a block of rows kept in L1 while every pair passes over them: 6 f32 rows (12 KiB)
/// beside the 3 pairs a block reads (12 KiB) in a 32-48 KiB L1 (1024 columns filled it and
/// both operands came from L2: batch 16, one thread, 5.5-5.8 -> 5.2-5.4 ms per step).
const KC1: usize = 512;
/// Rows whose accumulators (pairs x 64 bytes each) stay in L1-L2 across column chunks.
const PANEL: usize = 64;

/// AVX-512F on top of the AVX2 kernel's features, unless `VO_ISA` rules it out.
pub fn available() -> bool {
    vo_core::Isa::Avx512.enabled()
}

macro_rules! kernel {
    ($format:ident, $ty:ty, $load:path, $widen:path) => {
        pub mod $format {
            use super::super::Vectors;
            use super::super::avx2::{L2_VECTORS, hsum};
            use super::{KC1, PANEL};
            use std::arch::x86_64::*;

            /// Rows `r..r + R` against pairs `p..p + P` over columns `c0..c1` (multiples of
            /// 8), continuing the accumulators `acc[row * pairs + pair]`; with `FETCH`, the
            /// rows' next [`KC1`] columns are prefetched meanwhile (the first pass of a
            /// sub-chunk: batch 4, 2 threads, 5.8-6.1 -> 5.2 ms per step on the Xeon).
            ///
            /// # Safety
            /// AVX-512F, AVX2, FMA, F16C; rows, pairs and columns in bounds.
            #[target_feature(enable = "avx512f,avx2,fma,f16c")]
            #[inline]
            unsafe fn block<const R: usize, const P: usize, const FETCH: bool>(
                a: &[$ty],
                cols: usize,
                (xp, pairs, stride): (&[f32], usize, usize),
                (r, p): (usize, usize),
                (c0, c1): (usize, usize),
                acc: &mut [__m512],
            ) {
                debug_assert!((r + R) * cols <= a.len() && (p + P) * stride <= xp.len() && 2 * c1 <= stride);
                let ap: [*const $ty; R] = std::array::from_fn(|i| unsafe { a.as_ptr().add((r + i) * cols) });
                let xq: [*const f32; P] = std::array::from_fn(|q| unsafe { xp.as_ptr().add((p + q) * stride) });
                let mut s: [[__m512; P]; R] =
                    std::array::from_fn(|i| std::array::from_fn(|q| acc[(r + i) * pairs + p + q]));
                let mut c = c0;
                while c < c1 {
                    let av: [__m512; R] = std::array::from_fn(|i| unsafe { $load(ap[i].add(c)) });
                    if FETCH && c % 16 == 0 {
                        // The rows' next sub-chunk, from memory while this one computes (a
                        // hint: it reads nothing, whatever the address).
                        for p in ap {
                            _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(c + KC1).cast());
                        }
                    }
                    for q in 0..P {
                        let xv = unsafe { _mm512_loadu_ps(xq[q].add(2 * c)) };
                        for i in 0..R {
                            s[i][q] = _mm512_fmadd_ps(av[i], xv, s[i][q]);
                        }
                    }
                    c += 8;
                }
                for i in 0..R {
                    for q in 0..P {
                        acc[(r + i) * pairs + p + q] = s[i][q];
                    }
                }
            }

            /// Rows `r..r + R` against every pair over columns `c0..c1`, in sub-chunks of
            /// [`KC1`] columns: the rows' sub-chunk stays in L1 while all pairs pass over it,
            /// so only the pairs come from L2 (`64 / R` bytes per FMA).
            ///
            /// # Safety
            /// As [`block`]; the caller bounds `r + R` and the columns.
            #[target_feature(enable = "avx512f,avx2,fma,f16c")]
            unsafe fn rows_block<const R: usize>(
                a: &[$ty],
                cols: usize,
                xp: (&[f32], usize, usize),
                r: usize,
                (c0, c1): (usize, usize),
                acc: &mut [__m512],
            ) {
                let pairs = xp.1;
                for c in (c0..c1).step_by(KC1) {
                    let sub = (c, (c + KC1).min(c1));
                    let mut p = 0;
                    // SAFETY (all calls): p + P <= pairs; rows and columns as the caller's.
                    // The first pass over the sub-chunk fetches the next.
                    if pairs >= 3 {
                        unsafe { block::<R, 3, true>(a, cols, xp, (r, 0), sub, acc) };
                        p = 3;
                    }
                    while p + 3 <= pairs {
                        unsafe { block::<R, 3, false>(a, cols, xp, (r, p), sub, acc) };
                        p += 3;
                    }
                    match (pairs - p, p == 0) {
                        (2, true) => unsafe { block::<R, 2, true>(a, cols, xp, (r, p), sub, acc) },
                        (2, false) => unsafe { block::<R, 2, false>(a, cols, xp, (r, p), sub, acc) },
                        (1, true) => unsafe { block::<R, 1, true>(a, cols, xp, (r, p), sub, acc) },
                        (1, false) => unsafe { block::<R, 1, false>(a, cols, xp, (r, p), sub, acc) },
                        _ => {}
                    }
                }
            }

            /// `out[j * rows + r] = a[r, ..] · xs[j]`, from the vectors' paired copy.
            ///
            /// # Safety
            /// The CPU must have AVX-512F, AVX2, FMA and F16C; `v` must hold its pairs.
            #[target_feature(enable = "avx512f,avx2,fma,f16c")]
            pub unsafe fn rows_dot(a: &[$ty], rows: usize, v: &Vectors<'_>, out: &mut [f32]) {
                let (cols, k) = (v.cols, v.k);
                let (main, pairs) = (cols / 8 * 8, k.div_ceil(2));
                let paired = v.paired_floats();
                assert!(a.len() >= rows * cols && paired.len() == pairs * 2 * main && out.len() >= k * rows);
                let xp = (paired, pairs, 2 * main);
                let mut acc = vec![_mm512_setzero_ps(); rows * pairs];
                // Chunks of columns whose vectors stay in L2 while every row passes; panels of
                // rows whose accumulators stay near. Each weight is read from memory once.
                let kc = (L2_VECTORS / (4 * k)).max(KC1) / KC1 * KC1;
                for r0 in (0..rows).step_by(PANEL) {
                    let r1 = (r0 + PANEL).min(rows);
                    for c0 in (0..main).step_by(kc) {
                        let chunk = (c0, (c0 + kc).min(main));
                        let mut r = r0;
                        // SAFETY (all calls): r + R <= r1, the chunk inside the columns.
                        while r < r1 {
                            r += match r1 - r {
                                n if n >= 6 => unsafe {
                                    rows_block::<6>(a, cols, xp, r, chunk, &mut acc);
                                    6
                                },
                                4 | 5 => unsafe {
                                    rows_block::<4>(a, cols, xp, r, chunk, &mut acc);
                                    4
                                },
                                2 | 3 => unsafe {
                                    rows_block::<2>(a, cols, xp, r, chunk, &mut acc);
                                    2
                                },
                                _ => unsafe {
                                    rows_block::<1>(a, cols, xp, r, chunk, &mut acc);
                                    1
                                },
                            };
                        }
                    }
                }
                for r in 0..rows {
                    for j in 0..k {
                        let both = _mm512_castps_pd(acc[r * pairs + j / 2]);
                        let half = if j % 2 == 0 {
                            _mm512_castpd512_pd256(both)
                        } else {
                            _mm512_extractf64x4_pd::<1>(both)
                        };
                        let mut s = hsum(_mm256_castpd_ps(half));
                        for c in main..cols {
                            s += $widen(a[r * cols + c]) * v.plain[j * cols + c];
                        }
                        out[j * rows + r] = s;
                    }
                }
            }
        }
    };
}

/// # Safety
/// AVX-512F; eight f32 at `p`, put in both halves.
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn load_f32(p: *const f32) -> std::arch::x86_64::__m512 {
    use std::arch::x86_64::*;
    unsafe { _mm512_castpd_ps(_mm512_broadcast_f64x4(_mm256_loadu_pd(p.cast()))) }
}

/// # Safety
/// AVX-512F, AVX2; eight f16 at `p`, widened into both halves.
#[target_feature(enable = "avx512f,avx2")]
#[inline]
unsafe fn load_f16(p: *const half::f16) -> std::arch::x86_64::__m512 {
    use std::arch::x86_64::*;
    unsafe { _mm512_cvtph_ps(_mm256_broadcastsi128_si256(_mm_loadu_si128(p.cast()))) }
}

fn widen_f32(x: f32) -> f32 {
    x
}

kernel!(f32, f32, super::load_f32, super::widen_f32);
kernel!(f16, half::f16, super::load_f16, half::f16::to_f32);

#[cfg(test)]
mod tests {
    use super::super::Vectors;
    use super::*;

    /// The AVX2 kernel's signature: rows, columns, plain vectors, their count, outputs.
    type Avx2<W> = unsafe fn(&[W], usize, usize, &[f32], usize, &mut [f32]);

    fn same_bits_as_avx2<W: crate::Weight>(avx512: unsafe fn(&[W], usize, &Vectors<'_>, &mut [f32]), avx2: Avx2<W>) {
        // Row remainders of every pass, column tails, chunks past KC, vectors past L2_VECTORS,
        // odd and even batches.
        for (rows, cols) in [(1, 1), (7, 9), (37, 45), (19, 8200), (5, 8)] {
            for k in [2, 3, 4, 5, 7, 8, 9, 17] {
                let (a, xs) = crate::matvec::test_data::<W>(rows, cols, k);
                let v = Vectors::new(&xs, k, cols);
                let (mut wide, mut narrow) = (vec![0.0; k * rows], vec![0.0; k * rows]);
                // SAFETY: the caller checked AVX-512F, AVX2, FMA and F16C; `v` was paired.
                unsafe {
                    avx512(&a, rows, &v, &mut wide);
                    avx2(&a, rows, cols, &xs, k, &mut narrow);
                }
                assert!(
                    wide.iter().zip(&narrow).all(|(p, q)| p.to_bits() == q.to_bits()),
                    "{} {rows}x{cols}, {k} vectors: AVX-512 differs from AVX2",
                    W::NAME
                );
            }
        }
    }

    #[test]
    fn equals_the_avx2_kernel_bit_for_bit() {
        if !available() {
            vo_testkit::cpu_lacks("dot::avx512::equals_the_avx2_kernel_bit_for_bit", "AVX-512F");
            return;
        }
        same_bits_as_avx2::<f32>(f32::rows_dot, super::super::avx2::f32::rows_dot);
        same_bits_as_avx2::<half::f16>(f16::rows_dot, super::super::avx2::f16::rows_dot);
    }
}
