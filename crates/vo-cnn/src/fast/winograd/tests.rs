use super::*;
use crate::conv::tests::{naive, random, random_conv, worst};
use vo_core::rng::SplitMix64;

/// AVX-512 reading the input unpadded gives the bits of reading a padded copy: odd sizes
/// (a stride-2 phase one row or column short), both kinds, tails of panels and blocks.
#[test]
fn unpadded_reads_give_the_padded_bits() {
    if !Isa::Avx512.available() {
        vo_testkit::cpu_lacks("fast::winograd::unpadded_reads_give_the_padded_bits", "AVX-512");
        return;
    }
    let mut rng = SplitMix64::new(12);
    for (cin, cout, k, s, p, h, w) in [
        (3, 5, 3, 1, 1, 7, 9),
        (5, 9, 5, 2, 2, 11, 13),
        (4, 16, 5, 2, 2, 46, 38),
        (6, 8, 5, 2, 2, 93, 301),
        (17, 20, 3, 1, 1, 50, 70),
    ] {
        let c = random_conv(&mut rng, cin, cout, k, s, p, Activation::LeakyRelu(0.1));
        let x = random(&mut rng, cin * h * w, 1.0);
        let wg = WinogradConv::new(&c).unwrap();
        let (oh, ow) = wg.out_hw(h, w);
        let mut scratch = WinogradScratch::default();
        for threads in [1, 2] {
            let (mut a, mut b) = (vec![f32::NAN; cout * oh * ow], vec![f32::NAN; cout * oh * ow]);
            wg.forward_with(Isa::Avx512, true, (&x, h, w), &mut a, &mut scratch, threads);
            wg.forward_with(Isa::Avx512, false, (&x, h, w), &mut b, &mut scratch, threads);
            assert!(
                a.iter().zip(&b).all(|(p, q)| p.to_bits() == q.to_bits()),
                "{cin}->{cout} k{k} {h}x{w} on {threads} threads"
            );
        }
    }
}

/// Both kinds against a direct convolution in f64, for sizes that are not multiples of
/// the tile (4) or the block, channel counts off the vector width, each activation, on
/// 1-3 threads and every ISA this CPU has.
#[test]
fn matches_direct_convolution_for_odd_shapes() {
    let mut rng = SplitMix64::new(11);
    let cases = [
        (3, 5, 3, 1, 1, 7, 9, Activation::None),
        (16, 24, 3, 1, 1, 23, 76, Activation::Relu),
        (5, 9, 5, 2, 2, 11, 13, Activation::LeakyRelu(0.1)),
        (4, 16, 5, 2, 2, 46, 38, Activation::Relu),
        (7, 3, 3, 1, 1, 1, 1, Activation::None),
        (33, 17, 3, 1, 1, 50, 70, Activation::LeakyRelu(0.2)),
    ];
    // One scratch for all cases: a larger call's leftovers must not leak into a smaller one.
    let mut scratch = WinogradScratch::default();
    for (cin, cout, k, s, p, h, w, act) in cases {
        let c = random_conv(&mut rng, cin, cout, k, s, p, act);
        let x = random(&mut rng, cin * h * w, 1.0);
        let want = naive(&c, &x, h, w);
        let wg = WinogradConv::new(&c).unwrap();
        assert_eq!(wg.out_hw(h, w), c.out_hw(h, w));
        let scale = want.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        for isa in [Isa::Generic, Isa::Avx2, Isa::Avx512]
            .into_iter()
            .filter(|i| i.available())
        {
            for threads in [1, 2, 3] {
                let out = wg.forward_new(isa, ChwRef::new(&x, cin, h, w), &mut scratch, threads);
                let worst = worst(&out, &want);
                assert!(
                    worst < 2e-5 * scale.max(1.0),
                    "{cin}->{cout} k{k} s{s} {h}x{w} {act:?} {isa:?} {threads} threads: {worst} (scale {scale})"
                );
            }
        }
    }
    let s2 = Conv2d {
        cin: 2,
        cout: 2,
        kernel: 3,
        stride: 2,
        padding: 1,
        weight: vec![0.0; 36],
        bias: vec![0.0; 2],
        activation: Activation::None,
    };
    assert!(WinogradConv::new(&s2).is_none(), "3 x 3 stride 2 is not taken");
}

/// Two threads filling and reading the one shared scratch, small enough for Miri to check
/// that the workers' views of it are sound (`cargo +nightly miri test -p vo-cnn --lib
/// shared_scratch`): each phase's threads write disjoint parts of V, M and the output
/// through raw views, never through a `&mut` over the whole buffer.
#[test]
fn two_threads_share_the_scratch_soundly() {
    let mut rng = SplitMix64::new(13);
    let mut scratch = WinogradScratch::default();
    for (cin, cout, k, s, p, h, w) in [(3, 2, 3, 1, 1, 5, 6), (2, 3, 5, 2, 2, 7, 9)] {
        let c = random_conv(&mut rng, cin, cout, k, s, p, Activation::Relu);
        let x = random(&mut rng, cin * h * w, 1.0);
        let want = naive(&c, &x, h, w);
        let wg = WinogradConv::new(&c).unwrap();
        let out = wg.forward_new(Isa::Generic, ChwRef::new(&x, cin, h, w), &mut scratch, 2);
        assert!(worst(&out, &want) < 1e-4, "{cin}->{cout} k{k} {h}x{w}");
    }
}
