use super::*;
use crate::kernels::bf16::tests::{bits, scattered, values};
use crate::kernels::bf16::{Bf16Kernel, PackedB16};
use crate::kernels::generic::bf16::gemm_tiled;
use crate::kernels::generic::tmul::TileModel;
use proptest::prelude::*;

/// Shapes across the blocking's edges: up to 3 row blocks of 32, 3 chunks of 16 pairs and 3
/// column groups of 32, with tails, and as often whole blocks (where A's tiles are read in
/// place).
fn shapes() -> impl Strategy<Value = (usize, usize, usize)> {
    let whole = |n: usize| prop_oneof![Just(n), Just(2 * n)];
    (
        prop_oneof![1usize..80, whole(32)],
        prop_oneof![1usize..100, whole(32)],
        prop_oneof![1usize..80, whole(32)],
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// The blocking on the tile model gives the plain sum's bits: any rows, B anywhere.
    #[test]
    fn the_blocking_gives_the_plain_tiled_sum((m, k, n) in shapes(), cut in (0usize..80, 0usize..80), a in values(79 * 99), b in values(99 * 79), seed in any::<u64>()) {
        let (lo, hi) = (cut.0.min(cut.1).min(m), cut.0.max(cut.1).min(m));
        let (pa, pb) = (PackedA16::new(&a[..m * k], m, k), PackedB16::new(&b[..k * n], k, n));
        let (buf, rows, base) = scattered(&pb, seed);
        let view = PairsB::new(&buf, &rows, base, n);
        let (mut want, mut got) = (vec![0.0; (hi - lo) * n], vec![f32::NAN; (hi - lo) * n]);
        gemm_tiled(&pa, lo..hi, pb.view(), &mut want);
        gemm(&mut TileModel::new(), &pa, lo..hi, view, &mut got);
        prop_assert_eq!(bits(&want), bits(&got));
    }

    /// The tiles' order is another rounding of the same sum: within k ulps of the pair order.
    #[test]
    fn the_tiled_order_is_the_pair_orders_sum((m, k, n) in shapes(), a in values(79 * 99), b in values(99 * 79)) {
        let (pa, pb) = (PackedA16::new(&a[..m * k], m, k), PackedB16::new(&b[..k * n], k, n));
        let (mut pair, mut tile) = (vec![0.0; m * n], vec![0.0; m * n]);
        Bf16Kernel::Reference.gemm(&pa, &pb, &mut pair);
        Bf16Kernel::Tiles.gemm(&pa, &pb, &mut tile);
        let mag = 16.0 * k as f32;
        for (p, t) in pair.iter().zip(&tile) {
            prop_assert!((p - t).abs() <= 2.0 * k as f32 * f32::EPSILON * mag, "{p} vs {t}");
        }
    }
}

/// `TDPBF16PS` on the tiles, where the CPU has AMX: within the rounding of the exact sum of
/// the bf16 products (a wrong tile, stride or layout is off by the sum's size), and bit for
/// bit the tile model's if the hardware sums as the model does: how many outputs are is
/// printed, and asserted only under `VO_AMX_BITS=1` (until a CPU with AMX has shown it).
#[test]
fn amx_gives_the_tile_models_sums() {
    if !Bf16Kernel::Amx.available() {
        vo_testkit::cpu_lacks("bf16::tiled::amx_gives_the_tile_models_sums", "AMX-BF16");
        return;
    }
    let mut r = vo_core::rng::SplitMix64::new(30);
    let (mut same, mut all) = (0usize, 0usize);
    for (m, k, n) in [
        (16, 32, 16),
        (32, 64, 32),
        (64, 294, 64),
        (45, 77, 50),
        (1, 1, 1),
        (128, 2304, 40),
    ] {
        let a: Vec<f32> = (0..m * k).map(|_| r.range(-2.0, 2.0) as f32).collect();
        let b: Vec<f32> = (0..k * n).map(|_| r.range(-2.0, 2.0) as f32).collect();
        let (pa, pb) = (PackedA16::new(&a, m, k), PackedB16::new(&b, k, n));
        let (mut model, mut got) = (vec![0.0; m * n], vec![f32::NAN; m * n]);
        Bf16Kernel::Tiles.gemm(&pa, &pb, &mut model);
        Bf16Kernel::Amx.gemm(&pa, &pb, &mut got);
        let q = |x: f32| super::super::widen(super::super::round(x)) as f64;
        for (i, (want, g)) in model.iter().zip(&got).enumerate() {
            let (row, col) = (i / n, i % n);
            let products = (0..k).map(|j| q(a[row * k + j]) * q(b[j * n + col]));
            let (exact, mag) = products.fold((0.0, 0.0), |(s, m), p| (s + p, m + p.abs()));
            let bound = k as f64 * f32::EPSILON as f64 * mag;
            assert!(
                (*g as f64 - exact).abs() <= bound,
                "{m}x{k}x{n} at {i}: AMX {g}, exact {exact}"
            );
            assert!(
                (*want as f64 - exact).abs() <= bound,
                "{m}x{k}x{n} at {i}: model {want}, exact {exact}"
            );
            same += usize::from(want.to_bits() == g.to_bits());
        }
        all += m * n;
    }
    println!("AMX gives the tile model's bits on {same} of {all} outputs");
    if std::env::var_os("VO_AMX_BITS").is_some_and(|v| v == "1") {
        assert_eq!(same, all, "AMX sums otherwise than the tile model");
    }
}
