//! The Table I encoder loaded from DeepVO-pytorch state-dict names.

use crate::chw::ChwRef;
use crate::conv::{Activation, Conv2d, ConvScratch};
use crate::table::{TABLE_I, TABLE_I_CHANNELS, layer_shapes_with};
use crate::{Error, Pair, Result};
use vo_core::rng::SplitMix64;
use vo_core::tensor::{Tensor, TensorMap};

/// How each layer is built, as the weights were trained.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConvStyle {
    /// The paper: conv with bias, ReLU after every conv but conv6.
    Biased,
    /// DeepVO-pytorch: conv without bias + BatchNorm + LeakyReLU, conv6 included.
    BatchNorm,
}

/// What the encoder needs to know of a model (vo-engine derives it from `config.json`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EncoderConfig {
    pub style: ConvStyle,
    pub height: usize,
    pub width: usize,
    /// Output channels of conv1 … conv6 ([`TABLE_I_CHANNELS`] for the paper's network).
    pub channels: [usize; 9],
    pub bn_eps: f32,
    pub leaky_slope: f32,
}

impl EncoderConfig {
    /// Table I's channels, DeepVO-pytorch's BatchNorm ε and LeakyReLU slope.
    pub fn new(style: ConvStyle, height: usize, width: usize) -> Self {
        Self {
            style,
            height,
            width,
            channels: TABLE_I_CHANNELS,
            bn_eps: 1e-5,
            leaky_slope: 0.1,
        }
    }
}

#[derive(Clone, Debug)]
pub struct Encoder {
    pub layers: Vec<Conv2d>,
    pub height: usize,
    pub width: usize,
}

/// Activation buffers and column tiles for one input size; allocate once, reuse per frame.
#[derive(Default)]
pub struct EncoderScratch {
    a: Vec<f32>,
    b: Vec<f32>,
    conv: ConvScratch,
}

/// Folds eval-mode BatchNorm `y = γ (x - μ) / sqrt(σ² + ε) + β` into the preceding conv.
pub fn fold_batchnorm(
    weight: &mut [f32],
    bias: &mut [f32],
    gamma: &[f32],
    beta: &[f32],
    mean: &[f32],
    var: &[f32],
    eps: f32,
) {
    let per = weight.len() / gamma.len();
    for co in 0..gamma.len() {
        let scale = gamma[co] / (var[co] + eps).sqrt();
        weight[co * per..(co + 1) * per].iter_mut().for_each(|w| *w *= scale);
        bias[co] = (bias[co] - mean[co]) * scale + beta[co];
    }
}

impl Encoder {
    /// Takes `convN.*` tensors out of `tensors` (the rest is left for the LSTM loader).
    pub fn from_tensors(tensors: &mut TensorMap, config: &EncoderConfig) -> Result<Self> {
        let (h, w) = (config.height, config.width);
        if h < 64 || w < 64 {
            return Err(Error::InputSize {
                height: h,
                width: w,
                reason: "must be at least 64 (conv6 has stride 64)",
            });
        }
        let mut cin = 6;
        let mut layers = Vec::with_capacity(TABLE_I.len());
        for (i, (spec, &cout)) in TABLE_I.iter().zip(&config.channels).enumerate() {
            let n = &spec.name[4..]; // "conv3_1" -> "3_1"
            let k = spec.kernel;
            let mut weight = tensors.take(&format!("conv{n}.0.weight"), &[cout, cin, k, k])?;
            let last = i + 1 == TABLE_I.len();
            let (bias, activation) = match config.style {
                ConvStyle::Biased => (
                    tensors.take(&format!("conv{n}.0.bias"), &[cout])?,
                    if last { Activation::None } else { Activation::Relu },
                ),
                ConvStyle::BatchNorm => {
                    let mut bias = vec![0.0; cout];
                    let g = tensors.take(&format!("conv{n}.1.weight"), &[cout])?;
                    let b = tensors.take(&format!("conv{n}.1.bias"), &[cout])?;
                    let m = tensors.take(&format!("conv{n}.1.running_mean"), &[cout])?;
                    let v = tensors.take(&format!("conv{n}.1.running_var"), &[cout])?;
                    fold_batchnorm(&mut weight, &mut bias, &g, &b, &m, &v, config.bn_eps);
                    (bias, Activation::LeakyRelu(config.leaky_slope))
                }
            };
            layers.push(Conv2d {
                cin,
                cout,
                kernel: k,
                stride: spec.stride,
                padding: spec.padding,
                weight,
                bias,
                activation,
            });
            cin = cout;
        }
        Ok(Self {
            layers,
            height: h,
            width: w,
        })
    }

    /// Fresh weights under the state-dict names: He-uniform convolutions, zero biases and
    /// PyTorch's BatchNorm defaults (γ = 1, β = 0, μ = 0, σ² = 1). `perturb_batchnorm` draws
    /// non-trivial BatchNorm statistics instead, for tests that must exercise the folding.
    pub fn init_tensors(
        tensors: &mut TensorMap,
        style: ConvStyle,
        channels: &[usize; 9],
        rng: &mut SplitMix64,
        perturb_batchnorm: bool,
    ) {
        let mut cin = 6;
        for (spec, &cout) in TABLE_I.iter().zip(channels) {
            let n = &spec.name[4..];
            let k = spec.kernel;
            let fan_in = (cin * k * k) as f64;
            let bound = (6.0 / fan_in).sqrt();
            let w: Vec<f32> = (0..cout * cin * k * k)
                .map(|_| rng.range(-bound, bound) as f32)
                .collect();
            tensors.insert(format!("conv{n}.0.weight"), Tensor::new(vec![cout, cin, k, k], w));
            let mut vec_of = |lo: f64, hi: f64, default: f32| -> Tensor {
                let v = if perturb_batchnorm {
                    (0..cout).map(|_| rng.range(lo, hi) as f32).collect()
                } else {
                    vec![default; cout]
                };
                Tensor::new(vec![cout], v)
            };
            match style {
                ConvStyle::Biased => {
                    tensors.insert(format!("conv{n}.0.bias"), vec_of(-0.05, 0.05, 0.0));
                }
                ConvStyle::BatchNorm => {
                    tensors.insert(format!("conv{n}.1.weight"), vec_of(0.6, 1.4, 1.0));
                    tensors.insert(format!("conv{n}.1.bias"), vec_of(-0.1, 0.1, 0.0));
                    tensors.insert(format!("conv{n}.1.running_mean"), vec_of(-0.1, 0.1, 0.0));
                    tensors.insert(format!("conv{n}.1.running_var"), vec_of(0.6, 1.6, 1.0));
                }
            }
            cin = cout;
        }
    }

    pub fn input_len(&self) -> usize {
        6 * self.height * self.width
    }

    pub fn feature_len(&self) -> usize {
        let (c, h, w) = *self.shapes().last().expect("nine layers");
        c * h * w
    }

    /// Output channels of each layer.
    pub fn channels(&self) -> [usize; 9] {
        std::array::from_fn(|i| self.layers[i].cout)
    }

    /// Output (C, H, W) of each layer.
    pub fn shapes(&self) -> Vec<(usize, usize, usize)> {
        layer_shapes_with(self.height, self.width, &self.channels())
    }

    pub fn scratch(&self) -> EncoderScratch {
        let max = self.shapes().iter().map(|(c, h, w)| c * h * w).max().unwrap_or(0);
        EncoderScratch {
            a: vec![0.0; max],
            b: vec![0.0; max],
            conv: ConvScratch::default(),
        }
    }

    /// `pair` (6 x H x W) → `feature` (conv6 flattened, C·H·W).
    pub fn forward(
        &self,
        pair: Pair<'_>,
        feature: &mut [f32],
        scratch: &mut EncoderScratch,
        threads: usize,
    ) -> Result<()> {
        self.forward_each(pair, feature, scratch, threads, |_, _, _| {})
    }

    /// [`Encoder::forward`] that also returns the time spent in each layer (for benchmarks).
    pub fn forward_timed(
        &self,
        pair: Pair<'_>,
        feature: &mut [f32],
        scratch: &mut EncoderScratch,
        threads: usize,
    ) -> Result<Vec<std::time::Duration>> {
        let mut t = Vec::with_capacity(self.layers.len());
        self.forward_each(pair, feature, scratch, threads, |_, d, _| t.push(d))?;
        Ok(t)
    }

    /// [`Encoder::forward`], calling `each(layer, time, output)` after every layer (benchmarks,
    /// and the per-layer comparison of the implementations).
    pub fn forward_each(
        &self,
        pair: Pair<'_>,
        feature: &mut [f32],
        scratch: &mut EncoderScratch,
        threads: usize,
        mut each: impl FnMut(usize, std::time::Duration, &[f32]),
    ) -> Result<()> {
        check_lengths(pair.len(), self.input_len(), feature.len(), self.feature_len())?;
        if scratch.a.len() < self.feature_len() {
            *scratch = self.scratch();
        }
        let shapes = self.shapes();
        let (mut h, mut w) = (self.height, self.width);
        let n = self.layers.len();
        for (i, (layer, &(c, oh, ow))) in self.layers.iter().zip(&shapes).enumerate() {
            let (len, cin) = (c * oh * ow, layer.cin);
            let EncoderScratch { a, b, conv } = scratch;
            let (x, dst) = layer_io((i, n), pair, [a, b], &mut feature[..], (cin, h, w), len);
            let t0 = std::time::Instant::now();
            layer.forward(x, dst, conv, threads);
            each(i, t0.elapsed(), dst);
            (h, w) = (oh, ow);
        }
        Ok(())
    }
}

/// Where layer `i` of `n` reads (`cin x h x w`) and writes (`len` floats): conv1 reads the
/// pair, the last layer writes the feature, and the layers between take turns on the two
/// activation buffers (`a` holds the even layers' outputs).
pub(crate) fn layer_io<'a>(
    (i, n): (usize, usize),
    pair: Pair<'a>,
    [a, b]: [&'a mut [f32]; 2],
    feature: &'a mut [f32],
    (cin, h, w): (usize, usize, usize),
    len: usize,
) -> (ChwRef<'a>, &'a mut [f32]) {
    let (src, dst) = if i % 2 == 1 { (a, b) } else { (b, a) };
    let src: &'a [f32] = src;
    let x = if i == 0 {
        pair.chw(h, w)
    } else {
        ChwRef::new(&src[..cin * h * w], cin, h, w)
    };
    (x, if i + 1 == n { feature } else { &mut dst[..len] })
}

/// The pair and feature buffers an encoder is given have the lengths it needs.
pub(crate) fn check_lengths(pair: usize, want_pair: usize, feature: usize, want_feature: usize) -> Result<()> {
    if pair != want_pair {
        return Err(Error::BufferLen {
            what: "encoder input",
            expected: want_pair,
            found: pair,
        });
    }
    if feature != want_feature {
        return Err(Error::BufferLen {
            what: "encoder output",
            expected: want_feature,
            found: feature,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conv::tests::{naive, random};
    use vo_core::rng::SplitMix64;

    #[test]
    fn folded_batchnorm_equals_conv_then_batchnorm() {
        let mut rng = SplitMix64::new(2);
        let (cin, cout, k) = (3, 4, 3);
        let weight = random(&mut rng, cout * cin * k * k, 0.5);
        let gamma = random(&mut rng, cout, 1.0);
        let beta = random(&mut rng, cout, 1.0);
        let mean = random(&mut rng, cout, 1.0);
        let var: Vec<f32> = random(&mut rng, cout, 1.0).iter().map(|v| v.abs() + 0.1).collect();
        let plain = Conv2d {
            cin,
            cout,
            kernel: k,
            stride: 2,
            padding: 1,
            weight: weight.clone(),
            bias: vec![0.0; cout],
            activation: Activation::None,
        };
        let x = random(&mut rng, cin * 9 * 8, 1.0);
        let conv_out = naive(&plain, &x, 9, 8);
        let per = conv_out.len() / cout;
        let unfolded: Vec<f64> = conv_out
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let c = i / per;
                let y = gamma[c] as f64 * (v - mean[c] as f64) / ((var[c] as f64) + 1e-5).sqrt() + beta[c] as f64;
                if y >= 0.0 { y } else { 0.1 * y }
            })
            .collect();
        let mut folded = plain.clone();
        fold_batchnorm(&mut folded.weight, &mut folded.bias, &gamma, &beta, &mean, &var, 1e-5);
        folded.activation = Activation::LeakyRelu(0.1);
        let got = naive(&folded, &x, 9, 8);
        let worst = got
            .iter()
            .zip(&unfolded)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-5, "{worst}");
    }
}
