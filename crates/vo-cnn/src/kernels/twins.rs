//! Every f32 SIMD kernel against its portable twin over random shapes, odd sizes and tails
//! included (proptest): the GEMM micro-kernels to rounding (the portable one does not fuse),
//! the phased conv1 rows bit for bit (the twin fuses in the kernels' order), the Winograd
//! transforms to rounding. A kernel this CPU lacks is skipped, and says so.

use super::gemm::{Activation, COut, Epilogue, MR, PackedA, b_len, gemm, pack_b_rows};
use super::winograd::{self, OutLane};
use super::{AlignedBuf, Isa, NR, phased};
use proptest::prelude::*;
use vo_core::rng::SplitMix64;

fn simd() -> Vec<Isa> {
    let have: Vec<Isa> = [Isa::Avx2, Isa::Avx512].into_iter().filter(|i| i.available()).collect();
    if have.is_empty() {
        vo_testkit::cpu_lacks("kernels::twins", "AVX2");
    }
    have
}

fn random(rng: &mut SplitMix64, n: usize) -> Vec<f32> {
    (0..n).map(|_| rng.range(-1.0, 1.0) as f32).collect()
}

fn activation() -> impl Strategy<Value = Activation> {
    prop_oneof![
        Just(Activation::None),
        Just(Activation::Relu),
        Just(Activation::LeakyRelu(0.1))
    ]
}

/// `m x n` of GEMM into C with `pad` spare columns per row (which must stay untouched).
fn gemm_on(isa: Isa, pa: &PackedA, pb: &[f32], (n, pad): (usize, usize), epi: Epilogue<'_>) -> Vec<f32> {
    let ldc = n + pad;
    let mut c = vec![7.0f32; pa.m * ldc];
    gemm(isa, pa, pb, COut { data: &mut c, n, ldc }, 0..pa.panels(), epi);
    c
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Each SIMD GEMM against the portable one: within f32 rounding of Σ|a||b| (k rounded
    /// additions each way), and the same elements written.
    #[test]
    fn simd_gemm_is_the_portable_one_to_rounding(
        m in 1usize..(3 * MR + 2), k in 1usize..300, n in 1usize..(5 * NR), pad in 0usize..5,
        act in activation(), seed in any::<u64>(),
    ) {
        let mut rng = SplitMix64::new(seed);
        let (a, b, bias) = (random(&mut rng, m * k), random(&mut rng, k * n), random(&mut rng, m));
        let pa = PackedA::new(&a, m, k);
        let mut pb = vec![0.0; b_len(k, n)];
        pack_b_rows(&b, k, n, n, &mut pb);
        let epi = Epilogue::BiasAct(&bias, act);
        let want = gemm_on(Isa::Generic, &pa, &pb, (n, pad), epi);
        for isa in simd() {
            let got = gemm_on(isa, &pa, &pb, (n, pad), epi);
            for (i, (x, y)) in got.iter().zip(&want).enumerate() {
                let (r, col) = (i / (n + pad), i % (n + pad));
                if col >= n {
                    prop_assert!(*x == 7.0 && *y == 7.0, "{isa:?} wrote past column {n}");
                    continue;
                }
                let mag: f32 = (0..k).map(|q| (a[r * k + q] * b[q * n + col]).abs()).sum::<f32>() + bias[r].abs();
                let tol = 2.0 * (k as f32 + 1.0) * f32::EPSILON * mag;
                prop_assert!((x - y).abs() <= tol, "{isa:?} {m}x{k}x{n} ({r}, {col}): {x} vs {y}");
            }
        }
    }

    /// The phased conv1 rows (AVX-512's 64-channel blocks, AVX2's 8) give the portable
    /// twin's bits, for any channel count, kernel, width, row and partial block.
    #[test]
    fn phased_rows_give_the_portable_bits(
        cin in 1usize..7, k in prop_oneof![Just(1usize), Just(3), Just(5), Just(7)], ow in 1usize..90,
        y in 0usize..3, cos_frac in 0.0f64..1.0, act in activation(), seed in any::<u64>(),
    ) {
        for isa in simd() {
            let block = if isa == Isa::Avx512 { phased::CO_WIDE } else { phased::CO };
            let cos = 1 + ((block - 1) as f64 * cos_frac) as usize;
            let (ph, pw) = (y + k.div_ceil(2), ow.div_ceil(phased::PX) * phased::PX + k.div_ceil(2));
            let mut rng = SplitMix64::new(seed);
            let planes = random(&mut rng, cin * 4 * ph * pw);
            let mut weights = AlignedBuf::zeroed(cin * k * k * block);
            weights.copy_from_slice(&random(&mut rng, cin * k * k * block));
            let mut bias = random(&mut rng, block);
            bias[cos..].fill(0.0);
            let row = phased::Row { planes: &planes, ph, pw, cin, k, weights: &weights, bias: &bias, cos, act, y, ow };
            // Channel planes of ow + 3 floats: the 3 past the row must stay untouched.
            let plane_out = ow + 3;
            let mut want = vec![7.0f32; block * plane_out];
            phased::row_portable(&row, block, &mut want, plane_out);
            let mut got = vec![7.0f32; block * plane_out];
            run_phased(isa, &row, &mut got, plane_out);
            let differ = got.iter().zip(&want).position(|(a, b)| a.to_bits() != b.to_bits());
            prop_assert!(differ.is_none(), "{isa:?} cin {cin} k {k} ow {ow} cos {cos}: first at {differ:?}");
        }
    }

    /// The Winograd transforms of 16 random patches of a random plane, to rounding.
    #[test]
    fn winograd_transforms_are_the_portable_ones_to_rounding(
        wp in 6usize..90, rows in 6usize..30, seed in any::<u64>(), act in activation(),
    ) {
        let mut rng = SplitMix64::new(seed);
        let plane = random(&mut rng, wp * rows);
        let base: [u32; NR] = std::array::from_fn(|_| {
            (rng.range_usize(0, rows - 6) * wp + rng.range_usize(0, wp - 6)) as u32
        });
        let mut want = [[0.0f32; NR]; 36];
        // SAFETY: each patch's 6 x 6 lies inside the plane (its corner is at least 6 before
        // the end of its row and column); want holds 36 rows of 16.
        unsafe { winograd::input16(Isa::Generic, &plane, wp, &base, want.as_mut_ptr().cast(), NR) };
        let pw = 4 * NR + 3;
        let lanes: [OutLane; NR] = std::array::from_fn(|l| OutLane {
            off: (4 * l) as u32,
            rows: rng.range_usize(1, 4) as u8,
            cols: rng.range_usize(1, 4) as u8,
        });
        let out_want = output(Isa::Generic, &want, act, pw, &lanes);
        for isa in simd() {
            let mut got = [[0.0f32; NR]; 36];
            // SAFETY: as above.
            unsafe { winograd::input16(isa, &plane, wp, &base, got.as_mut_ptr().cast(), NR) };
            let worst = got.iter().flatten().zip(want.iter().flatten()).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
            prop_assert!(worst < 2e-5, "{isa:?} input transform: {worst}");
            let out = output(isa, &want, act, pw, &lanes);
            for (a, b) in out.iter().zip(&out_want) {
                prop_assert!((a == b) || (*a != 7.0 && *b != 7.0 && (a - b).abs() < 1e-4), "{isa:?} output: {a} vs {b}");
            }
        }
    }
}

fn run_phased(isa: Isa, row: &phased::Row<'_>, out: &mut [f32], plane_out: usize) {
    #[cfg(target_arch = "x86_64")]
    if isa == Isa::Avx512 {
        let mut buf = vec![0.0; phased::channels_buf_len(row.ow)];
        // SAFETY: AVX-512 is present; the planes reach PX past the row and one row below its
        // taps; the weights are aligned; `out` holds `cos` planes of `plane_out ≥ ow`.
        unsafe { phased::row_channels_avx512(row, out.as_mut_ptr(), plane_out, &mut buf) };
        super::fence();
        return;
    }
    #[cfg(target_arch = "x86_64")]
    {
        let base = out.as_mut_ptr();
        let rows = std::array::from_fn(|c| base.wrapping_add(c.min(row.cos - 1) * plane_out));
        // SAFETY: AVX2 + FMA are present; as above, for the 8-channel block.
        unsafe { phased::row_avx2(row, rows) };
    }
    let _ = (isa, row, out, plane_out);
}

/// 16 tiles' output transform into a row of 4 x 4 tiles side by side, 7.0 where unwritten.
fn output(isa: Isa, m: &[[f32; NR]; 36], act: Activation, pw: usize, lanes: &[OutLane; NR]) -> Vec<f32> {
    let mut o = vec![7.0f32; 4 * pw];
    // SAFETY: lane l writes at most 4 x 4 from column 4 l of 4 rows of pw > 4 · 16.
    unsafe { winograd::output16(isa, m.as_ptr().cast(), NR, (0.25, act), pw, lanes, o.as_mut_ptr()) };
    o
}
