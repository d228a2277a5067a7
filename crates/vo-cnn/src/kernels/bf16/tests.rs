use super::*;
use proptest::prelude::*;

#[test]
fn rounding_is_to_nearest_even() {
    assert_eq!(round(1.0), 0x3f80);
    // Halfway between 0x3f80 and 0x3f81: to the even one; between 0x3f81 and 0x3f82: up.
    assert_eq!(round(f32::from_bits(0x3f80_8000)), 0x3f80);
    assert_eq!(round(f32::from_bits(0x3f81_8000)), 0x3f82);
    assert_eq!(round(f32::from_bits(0x3f80_8001)), 0x3f81);
    assert_eq!(round(-2.5), 0xc020);
    assert_eq!(round(f32::MAX), 0x7f80, "past bf16's largest: infinity");
    assert!(widen(round(f32::NAN)).is_nan());
    for h in [0x0000u16, 0x8000, 0x3f80, 0x4049, 0x7f7f, 0x0080] {
        assert_eq!(round(widen(h)), h, "a bf16 rounds to itself");
    }
}

/// A matrix of `len` values in 0.01..4 in magnitude (no value near f32's subnormal range,
/// which `VDPBF16PS` and the tiles flush).
pub(super) fn values(len: usize) -> impl Strategy<Value = Vec<f32>> {
    prop::collection::vec((0.01f32..4.0, any::<bool>()), len)
        .prop_map(|v| v.into_iter().map(|(x, s)| if s { -x } else { x }).collect())
}

fn shapes() -> impl Strategy<Value = (usize, usize, usize)> {
    (1usize..11, 1usize..75, 1usize..75)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The reference is f32 GEMM of the rounded operands to f32's rounding error.
    #[test]
    fn the_reference_is_the_rounded_operands_product((m, k, n) in shapes(), seed in any::<u64>()) {
        let mut r = vo_core::rng::SplitMix64::new(seed);
        let a: Vec<f32> = (0..m * k).map(|_| r.range(-2.0, 2.0) as f32).collect();
        let b: Vec<f32> = (0..k * n).map(|_| r.range(-2.0, 2.0) as f32).collect();
        let (pa, pb) = (PackedA16::new(&a, m, k), PackedB16::new(&b, k, n));
        let mut c = vec![0.0; m * n];
        Bf16Kernel::Reference.gemm(&pa, &pb, &mut c);
        for i in 0..m {
            for j in 0..n {
                let (mut exact, mut mag) = (0.0f64, 0.0f64);
                for q in 0..k {
                    let p = widen(round(a[i * k + q])) as f64 * widen(round(b[q * n + j])) as f64;
                    exact += p;
                    mag += p.abs();
                }
                let bound = k as f64 * f32::EPSILON as f64 * mag + 1e-30;
                prop_assert!((c[i * n + j] as f64 - exact).abs() <= bound, "{} vs {exact}", c[i * n + j]);
                // And bf16 rounding of the inputs costs about 2^-8 of each product, no more.
                let f: f64 = (0..k).map(|q| a[i * k + q] as f64 * b[q * n + j] as f64).sum();
                prop_assert!((exact - f).abs() <= 2.0 * 2f64.powi(-8) * mag + 1e-12);
            }
        }
    }

    /// VDPBF16PS gives the reference's bits, odd sizes and tails included.
    #[test]
    fn avx512_bf16_gives_the_references_bits((m, k, n) in shapes(), a in values(10 * 74), b in values(74 * 74)) {
        if !Bf16Kernel::Avx512Bf16.available() {
            vo_testkit::cpu_lacks("bf16::avx512_bf16_gives_the_references_bits", "AVX512-BF16");
            return Ok(());
        }
        let (pa, pb) = (PackedA16::new(&a[..m * k], m, k), PackedB16::new(&b[..k * n], k, n));
        let (mut want, mut got) = (vec![0.0; m * n], vec![f32::NAN; m * n]);
        Bf16Kernel::Reference.gemm(&pa, &pb, &mut want);
        Bf16Kernel::Avx512Bf16.gemm(&pa, &pb, &mut got);
        prop_assert_eq!(bits(&want), bits(&got));
    }
}

/// The bit patterns, for comparing sums exactly.
pub(super) fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// B's pair rows shuffled into one buffer with gaps, at a random base (as a convolution's
/// taps read its input's pair planes): the buffer, each row's offset, the base.
pub(super) fn scattered(pb: &PackedB16, seed: u64) -> (Vec<u32>, Vec<usize>, usize) {
    let mut r = vo_core::rng::SplitMix64::new(seed);
    let (kp, n, base) = (pb.k.div_ceil(2), pb.n, r.range_usize(0, 20));
    let mut order: Vec<usize> = (0..kp).collect();
    for i in (1..kp).rev() {
        order.swap(i, r.range_usize(0, i));
    }
    let (mut rows, mut end) = (vec![0; kp], 0);
    for &p in &order {
        rows[p] = end + r.range_usize(0, 5);
        end = rows[p] + n;
    }
    let mut buf = vec![u32::MAX; base + end];
    for (p, &at) in rows.iter().enumerate() {
        buf[base + at..base + at + n].copy_from_slice(&pb.pairs[p * n..(p + 1) * n]);
    }
    (buf, rows, base)
}

/// Every kernel this CPU runs, both sum orders.
fn kernels() -> impl Iterator<Item = Bf16Kernel> {
    [
        Bf16Kernel::Reference,
        Bf16Kernel::Avx512Bf16,
        Bf16Kernel::Tiles,
        Bf16Kernel::Amx,
    ]
    .into_iter()
    .filter(|k| k.available())
}

/// Any f32 at all: NaNs of both signs and payloads, infinities, subnormals, ties.
fn any_bits(len: std::ops::Range<usize>) -> impl Strategy<Value = Vec<f32>> {
    prop::collection::vec(any::<u32>().prop_map(f32::from_bits), len)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The SIMD rounding gives `round`'s bits on every f32, tails included.
    #[test]
    fn simd_pairs_give_the_portable_bits(v in any_bits(0..80)) {
        if !Bf16Kernel::Avx512Bf16.available() {
            vo_testkit::cpu_lacks("bf16::simd_pairs_give_the_portable_bits", "AVX512-BF16");
            return Ok(());
        }
        let n = v.len() / 2;
        let (even, odd) = (&v[..n], &v[n..2 * n]);
        let (mut want, mut got) = (vec![0u32; n], vec![0u32; n]);
        Bf16Kernel::Reference.pairs(even, odd, &mut want);
        Bf16Kernel::Avx512Bf16.pairs(even, odd, &mut got);
        prop_assert_eq!(&want, &got);
        for (i, w) in want.iter().enumerate() {
            prop_assert_eq!(*w, round(even[i]) as u32 | (round(odd[i]) as u32) << 16);
        }
    }

    /// Any rows of C alone are those rows of the whole C, on every kernel.
    #[test]
    fn some_rows_are_those_rows_of_the_whole((m, k, n) in shapes(), split in (0usize..11, 0usize..11), a in values(10 * 74), b in values(74 * 74)) {
        let (lo, hi) = (split.0.min(split.1).min(m), split.0.max(split.1).min(m));
        let (pa, pb) = (PackedA16::new(&a[..m * k], m, k), PackedB16::new(&b[..k * n], k, n));
        for kernel in kernels() {
            let (mut whole, mut part) = (vec![0.0; m * n], vec![f32::NAN; (hi - lo) * n]);
            kernel.gemm(&pa, &pb, &mut whole);
            kernel.gemm_rows(&pa, lo..hi, pb.view(), &mut part);
            prop_assert_eq!(bits(&whole[lo * n..hi * n]), bits(&part));
        }
    }

    /// B's pair rows scattered in one buffer, in any order, at any base: the same bits as
    /// B packed, on every kernel.
    #[test]
    fn rows_anywhere_are_the_packed_rows((m, k, n) in shapes(), a in values(10 * 74), b in values(74 * 74), seed in any::<u64>()) {
        let (pa, pb) = (PackedA16::new(&a[..m * k], m, k), PackedB16::new(&b[..k * n], k, n));
        let (buf, rows, base) = scattered(&pb, seed);
        for kernel in kernels() {
            let (mut want, mut got) = (vec![0.0; m * n], vec![f32::NAN; m * n]);
            kernel.gemm(&pa, &pb, &mut want);
            kernel.gemm_rows(&pa, 0..m, PairsB::new(&buf, &rows, base, n), &mut got);
            prop_assert_eq!(bits(&want), bits(&got));
        }
    }

    /// B packed row by row is B packed from its matrix, odd k (a zero partner) included.
    #[test]
    fn packing_rows_as_they_come_is_packing_the_matrix((k, n) in (1usize..9, 1usize..40), seed in any::<u64>()) {
        let mut r = vo_core::rng::SplitMix64::new(seed);
        let b: Vec<f32> = (0..k * n).map(|_| r.range(-3.0, 3.0) as f32).collect();
        let whole = PackedB16::new(&b, k, n);
        let mut rows = Vec::new();
        let mut by_rows = PackedB16::new(&[], 0, 0);
        by_rows.fill_rows(Bf16Kernel::best(), k, n, &mut rows, |i, dst| dst.copy_from_slice(&b[i * n..(i + 1) * n]));
        prop_assert_eq!((whole.k, whole.n), (by_rows.k, by_rows.n));
        prop_assert_eq!(whole.pairs, by_rows.pairs);
    }
}
