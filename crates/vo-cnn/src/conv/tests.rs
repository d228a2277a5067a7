use super::*;
use vo_core::rng::SplitMix64;

/// Direct convolution in f64, the oracle for the GEMM path.
pub fn naive(c: &Conv2d, input: &[f32], h: usize, w: usize) -> Vec<f64> {
    let (oh, ow) = c.out_hw(h, w);
    let mut out = vec![0.0f64; c.cout * oh * ow];
    for co in 0..c.cout {
        for oy in 0..oh {
            for ox in 0..ow {
                let mut acc = c.bias[co] as f64;
                for ci in 0..c.cin {
                    for ky in 0..c.kernel {
                        for kx in 0..c.kernel {
                            let iy = (oy * c.stride + ky) as isize - c.padding as isize;
                            let ix = (ox * c.stride + kx) as isize - c.padding as isize;
                            if iy < 0 || ix < 0 || iy >= h as isize || ix >= w as isize {
                                continue;
                            }
                            let wv = c.weight[((co * c.cin + ci) * c.kernel + ky) * c.kernel + kx] as f64;
                            acc += wv * input[(ci * h + iy as usize) * w + ix as usize] as f64;
                        }
                    }
                }
                let a = match c.activation {
                    Activation::None => acc,
                    Activation::Relu => acc.max(0.0),
                    Activation::LeakyRelu(s) => {
                        if acc >= 0.0 {
                            acc
                        } else {
                            s as f64 * acc
                        }
                    }
                };
                out[(co * oh + oy) * ow + ox] = a;
            }
        }
    }
    out
}

pub fn random(rng: &mut SplitMix64, n: usize, scale: f64) -> Vec<f32> {
    (0..n).map(|_| rng.range(-scale, scale) as f32).collect()
}

/// A layer of this shape with random weights and biases (the kernel tests' cases).
pub fn random_conv(
    rng: &mut SplitMix64,
    cin: usize,
    cout: usize,
    kernel: usize,
    stride: usize,
    padding: usize,
    activation: Activation,
) -> Conv2d {
    Conv2d {
        cin,
        cout,
        kernel,
        stride,
        padding,
        weight: random(rng, cout * cin * kernel * kernel, 0.5),
        bias: random(rng, cout, 0.5),
        activation,
    }
}

/// Largest |out - want| against the f64 oracle.
pub fn worst(out: &[f32], want: &[f64]) -> f64 {
    out.iter()
        .zip(want)
        .map(|(a, b)| (*a as f64 - b).abs())
        .fold(0.0, f64::max)
}

#[test]
fn col2im_is_the_adjoint_of_im2col() {
    // <im2col(x), c> == <x, col2im(c)> for random x and c.
    let mut rng = SplitMix64::new(4);
    let c = Conv2d {
        cin: 3,
        cout: 2,
        kernel: 5,
        stride: 2,
        padding: 2,
        weight: vec![0.0; 2 * 3 * 25],
        bias: vec![0.0; 2],
        activation: Activation::None,
    };
    let (h, w) = (9, 11);
    let (oh, ow) = c.out_hw(h, w);
    let n = oh * ow;
    let x = random(&mut rng, 3 * h * w, 1.0);
    let cv = random(&mut rng, 75 * n, 1.0);
    let mut col = vec![0.0; 75 * n];
    c.im2col(crate::ChwRef::new(&x, c.cin, h, w), 0..n, &mut col);
    let mut back = vec![0.0; 3 * h * w];
    c.col2im(&cv, h, w, &mut back);
    let a: f64 = col.iter().zip(&cv).map(|(p, q)| *p as f64 * *q as f64).sum();
    let b: f64 = x.iter().zip(&back).map(|(p, q)| *p as f64 * *q as f64).sum();
    assert!((a - b).abs() < 1e-4 * a.abs().max(1.0), "{a} vs {b}");
}

#[test]
fn matches_direct_convolution_for_odd_shapes() {
    let mut rng = SplitMix64::new(9);
    // (cin, cout, k, stride, pad, h, w, act)
    let cases = [
        (3, 5, 3, 1, 1, 7, 9, Activation::None),
        (2, 4, 5, 2, 2, 11, 13, Activation::Relu),
        (6, 8, 7, 2, 3, 17, 23, Activation::LeakyRelu(0.1)),
        (4, 3, 3, 2, 1, 5, 4, Activation::Relu),
        (5, 7, 1, 1, 0, 6, 6, Activation::None),
        (3, 70, 3, 1, 0, 40, 45, Activation::LeakyRelu(0.2)),
    ];
    for (cin, cout, k, s, p, h, w, act) in cases {
        let c = random_conv(&mut rng, cin, cout, k, s, p, act);
        let x = random(&mut rng, cin * h * w, 1.0);
        let want = naive(&c, &x, h, w);
        for threads in [1, 2, 3] {
            let (oh, ow) = c.out_hw(h, w);
            let mut out = vec![f32::NAN; cout * oh * ow];
            c.forward(
                crate::ChwRef::new(&x, c.cin, h, w),
                &mut out,
                &mut ConvScratch::default(),
                threads,
            );
            let worst = worst(&out, &want);
            assert!(
                worst < 1e-5,
                "case {cin} {cout} {k} {s} {p} {h}x{w} threads {threads}: {worst}"
            );
        }
    }
}

/// Both ways of sharing the output between two threads (pixel tiles from a counter, rows of
/// channels); Miri (`tools/check/miri.sh`) checks the threads' views on the row path only:
/// the tile path needs four tiles of 2^18 column floats, a million multiply-adds that take
/// Miri longer than the whole check should.
#[test]
fn threads_share_the_output_soundly() {
    let mut rng = SplitMix64::new(10);
    // 64 x 3 x 3 = 576 rows of the column matrix: 448-pixel tiles, so 43 x 43 pixels give
    // 5 tiles (the tile path) and 6 x 6 one (the row path).
    let cases: &[_] = if cfg!(miri) {
        &[(3, 5, 6, 6)]
    } else {
        &[(64, 2, 43, 43), (3, 5, 6, 6)]
    };
    for &(cin, cout, h, w) in cases {
        let c = random_conv(&mut rng, cin, cout, 3, 1, 1, Activation::Relu);
        let x = random(&mut rng, cin * h * w, 1.0);
        let want = naive(&c, &x, h, w);
        let mut out = vec![f32::NAN; want.len()];
        c.forward(
            crate::ChwRef::new(&x, c.cin, h, w),
            &mut out,
            &mut ConvScratch::default(),
            2,
        );
        assert!(worst(&out, &want) < 1e-4, "{cin}->{cout} {h}x{w}");
    }
}
