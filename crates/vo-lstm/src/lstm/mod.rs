//! Stacked LSTM + Linear head, PyTorch semantics.

use crate::matvec::{matvec, matvecs};
use crate::weights::Weight;
use crate::{Error, Result};
use vo_core::rng::SplitMix64;
use vo_core::tensor::{Tensor, TensorMap};

/// One LSTM layer: `gates = W_ih x + b_ih + W_hh h + b_hh`, gates ordered i, f, g, o. The
/// matrices are stored as `W` (f32 as trained, or f16: half the bytes a step reads); the
/// biases, the state and all arithmetic stay f32.
#[derive(Clone, Debug)]
pub struct LstmLayer<W = f32> {
    pub input: usize,
    pub hidden: usize,
    /// `4H x input`, row-major.
    pub w_ih: Vec<W>,
    /// `4H x H`, row-major.
    pub w_hh: Vec<W>,
    pub b_ih: Vec<f32>,
    pub b_hh: Vec<f32>,
}

/// Hidden and cell state of every layer: what a stream carries from frame to frame, what a
/// stage hands to its successor and what training carries from window to window.
///
/// Serialised with each float as its bit pattern (`u32`): decimal text read back through f64
/// can land one f32 ulp away, and a resumed stream must continue to the bit.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LstmState {
    #[serde(with = "f32_bits")]
    pub h: Vec<Vec<f32>>,
    #[serde(with = "f32_bits")]
    pub c: Vec<Vec<f32>>,
}

mod f32_bits {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &[Vec<f32>], s: S) -> Result<S::Ok, S::Error> {
        let bits: Vec<Vec<u32>> = v.iter().map(|l| l.iter().map(|x| x.to_bits()).collect()).collect();
        bits.serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Vec<f32>>, D::Error> {
        let bits = Vec::<Vec<u32>>::deserialize(d)?;
        Ok(bits
            .into_iter()
            .map(|l| l.into_iter().map(f32::from_bits).collect())
            .collect())
    }
}

/// The pose regressor: stacked LSTM layers and `linear` (6 x H, f32 whatever `W` is: it is
/// 0.02 % of the weights).
#[derive(Clone, Debug)]
pub struct PoseLstm<W = f32> {
    pub layers: Vec<LstmLayer<W>>,
    pub linear_w: Vec<f32>,
    pub linear_b: Vec<f32>,
}

/// A single feature of the wrong length, named as such (not as a sequence).
pub(crate) fn check_input(found: usize, expected: usize) -> Result<()> {
    if found == expected {
        return Ok(());
    }
    Err(Error::BufferLen {
        what: "LSTM input",
        expected,
        found,
    })
}

#[inline]
fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

impl<W: Weight> LstmLayer<W> {
    /// Combines precomputed `W_ih x` with the recurrent term and advances `h`, `c`.
    fn cell(&self, wx: &[f32], h: &mut [f32], c: &mut [f32], gates: &mut [f32], threads: usize) {
        let hs = self.hidden;
        matvec(&self.w_hh, 4 * hs, hs, h, gates, threads);
        for j in 0..hs {
            let g = |k: usize| wx[k * hs + j] + self.b_ih[k * hs + j] + (gates[k * hs + j] + self.b_hh[k * hs + j]);
            let (i, f, gg, o) = (sigmoid(g(0)), sigmoid(g(1)), g(2).tanh(), sigmoid(g(3)));
            c[j] = f * c[j] + i * gg;
            h[j] = o * c[j].tanh();
        }
    }
}

impl PoseLstm {
    /// Takes `rnn.*_l{k}` and `linear.*` out of `tensors`.
    pub fn from_tensors(tensors: &mut TensorMap, input: usize, hidden: usize, layers: usize) -> Result<Self> {
        let mut out = Vec::with_capacity(layers);
        let mut inp = input;
        for l in 0..layers {
            out.push(LstmLayer {
                input: inp,
                hidden,
                w_ih: tensors.take(&format!("rnn.weight_ih_l{l}"), &[4 * hidden, inp])?,
                w_hh: tensors.take(&format!("rnn.weight_hh_l{l}"), &[4 * hidden, hidden])?,
                b_ih: tensors.take(&format!("rnn.bias_ih_l{l}"), &[4 * hidden])?,
                b_hh: tensors.take(&format!("rnn.bias_hh_l{l}"), &[4 * hidden])?,
            });
            inp = hidden;
        }
        Ok(Self {
            layers: out,
            linear_w: tensors.take("linear.weight", &[6, hidden])?,
            linear_b: tensors.take("linear.bias", &[6])?,
        })
    }

    /// PyTorch's default initialisation (uniform ±1/√H) with the forget-gate bias at 1, as
    /// DeepVO-pytorch sets it; written into `tensors` under the state-dict names.
    pub fn init_tensors(tensors: &mut TensorMap, input: usize, hidden: usize, layers: usize, rng: &mut SplitMix64) {
        let k = 1.0 / (hidden as f64).sqrt();
        let mut uni = |n: usize| -> Vec<f32> { (0..n).map(|_| rng.range(-k, k) as f32).collect() };
        let mut inp = input;
        for l in 0..layers {
            tensors.insert(
                format!("rnn.weight_ih_l{l}"),
                Tensor::new(vec![4 * hidden, inp], uni(4 * hidden * inp)),
            );
            tensors.insert(
                format!("rnn.weight_hh_l{l}"),
                Tensor::new(vec![4 * hidden, hidden], uni(4 * hidden * hidden)),
            );
            let mut b = uni(4 * hidden);
            b[hidden..2 * hidden].iter_mut().for_each(|v| *v = 1.0);
            tensors.insert(format!("rnn.bias_ih_l{l}"), Tensor::new(vec![4 * hidden], b));
            tensors.insert(
                format!("rnn.bias_hh_l{l}"),
                Tensor::new(vec![4 * hidden], uni(4 * hidden)),
            );
            inp = hidden;
        }
        tensors.insert("linear.weight", Tensor::new(vec![6, hidden], uni(6 * hidden)));
        tensors.insert("linear.bias", Tensor::new(vec![6], uni(6)));
    }

    /// The same network with its matrices stored as `V`; a weight `V` cannot hold is an error
    /// naming its tensor.
    pub fn to_weights<V: Weight>(&self) -> Result<PoseLstm<V>> {
        let conv = |w: &[f32], name: String| -> Result<Vec<V>> {
            // On huge pages, as the loader's f32 matrices are (streamed once per step).
            let mut out = vo_core::memory::huge_vec(w.len());
            for &x in w {
                out.push(V::from_f32(x).ok_or_else(|| Error::Range {
                    tensor: name.clone(),
                    format: V::NAME,
                    value: w.iter().fold(0.0f32, |m, x| m.max(x.abs())),
                })?);
            }
            Ok(out)
        };
        let layers = self
            .layers
            .iter()
            .enumerate()
            .map(|(l, layer)| {
                Ok(LstmLayer {
                    input: layer.input,
                    hidden: layer.hidden,
                    w_ih: conv(&layer.w_ih, format!("rnn.weight_ih_l{l}"))?,
                    w_hh: conv(&layer.w_hh, format!("rnn.weight_hh_l{l}"))?,
                    b_ih: layer.b_ih.clone(),
                    b_hh: layer.b_hh.clone(),
                })
            })
            .collect::<Result<_>>()?;
        Ok(PoseLstm {
            layers,
            linear_w: self.linear_w.clone(),
            linear_b: self.linear_b.clone(),
        })
    }
}

impl<W: Weight> PoseLstm<W> {
    /// Bytes of the stored matrices: what one step reads.
    pub fn weight_bytes(&self) -> usize {
        let n: usize = self.layers.iter().map(|l| l.w_ih.len() + l.w_hh.len()).sum();
        n * std::mem::size_of::<W>()
    }

    pub fn input_len(&self) -> usize {
        self.layers[0].input
    }

    pub fn hidden(&self) -> usize {
        self.layers[0].hidden
    }

    pub fn zero_state(&self) -> LstmState {
        let n = self.layers.len();
        let h = self.hidden();
        LstmState {
            h: vec![vec![0.0; h]; n],
            c: vec![vec![0.0; h]; n],
        }
    }

    /// Checks that `state` was made for this model's shape.
    pub fn check_state(&self, state: &LstmState) -> Result<()> {
        let h = self.hidden();
        let ok = state.h.len() == self.layers.len()
            && state.c.len() == self.layers.len()
            && state
                .h
                .iter()
                .chain(&state.c)
                .all(|v| v.len() == h && v.iter().all(|x| x.is_finite()));
        if ok {
            Ok(())
        } else {
            Err(Error::State(format!(
                "expected {} layers of {h} finite values for h and c",
                self.layers.len()
            )))
        }
    }

    fn head(&self, h: &[f32]) -> [f32; 6] {
        let hs = self.hidden();
        std::array::from_fn(|r| {
            let row = &self.linear_w[r * hs..(r + 1) * hs];
            row.iter().zip(h).map(|(w, x)| w * x).sum::<f32>() + self.linear_b[r]
        })
    }

    /// One step of the stream: feature (conv6 flattened) → 6-vector; `state` advances.
    pub fn step(&self, feature: &[f32], state: &mut LstmState, threads: usize) -> Result<[f32; 6]> {
        check_input(feature.len(), self.input_len())?;
        let mut y = [0.0f32; 6];
        self.seq_each(feature, 1, state, threads, |_, _, v| y = v)?;
        Ok(y)
    }

    /// `steps` features (row-major `steps x input`) → one 6-vector per step, equal bit for bit
    /// to `steps` calls of [`PoseLstm::step`].
    pub fn seq(&self, features: &[f32], steps: usize, state: &mut LstmState, threads: usize) -> Result<Vec<[f32; 6]>> {
        let mut out = Vec::with_capacity(steps);
        self.seq_each(features, steps, state, threads, |_, _, v| out.push(v))?;
        Ok(out)
    }

    /// [`PoseLstm::seq`], calling `each(t, state after step t, output t)` for every step in
    /// order (a stage saves the state of every frame). Each layer's input projection, nearly
    /// all of its weights, is computed for all steps in one pass over the weights; its
    /// recurrence then runs step by step.
    pub fn seq_each(
        &self,
        features: &[f32],
        steps: usize,
        state: &mut LstmState,
        threads: usize,
        each: impl FnMut(usize, &LstmState, [f32; 6]),
    ) -> Result<()> {
        let tracks = vec![0; steps];
        self.interleaved_each(features, &tracks, std::slice::from_mut(state), threads, each)
    }

    /// Steps of several streams at once (several cameras' frames): step `t` continues stream
    /// `tracks[t]`, whose state is `states[tracks[t]]`. Each layer's input projection of every
    /// step is one pass over the weights, as in [`PoseLstm::seq_each`]; each stream's numbers
    /// are those of its own steps alone, bit for bit (a column of the projection does not
    /// depend on the others).
    pub fn interleaved_each(
        &self,
        features: &[f32],
        tracks: &[usize],
        states: &mut [LstmState],
        threads: usize,
        mut each: impl FnMut(usize, &LstmState, [f32; 6]),
    ) -> Result<()> {
        let (inp, steps) = (self.input_len(), tracks.len());
        if features.len() != steps * inp {
            return Err(Error::BufferLen {
                what: "LSTM sequence input",
                expected: steps * inp,
                found: features.len(),
            });
        }
        if let Some(t) = tracks.iter().find(|t| **t >= states.len()) {
            return Err(Error::State(format!("step of stream {t}, but {} states", states.len())));
        }
        for st in states.iter() {
            self.check_state(st)?;
        }
        let hs = self.hidden();
        // Layer by layer over all the steps: each layer's input projection is one pass over
        // its input matrix for every step (the layer below has already run them all), then its
        // recurrence runs step by step. Per step the same operations as one step alone.
        let mut wx = vec![0.0f32; steps * 4 * hs];
        let mut gates = vec![0.0f32; 4 * hs];
        // Every step's h and c of every layer: the next layer's input, and the state handed
        // to `each`.
        let (mut hs_of, mut cs_of): (Vec<Vec<f32>>, Vec<Vec<f32>>) = (Vec::new(), Vec::new());
        for (l, layer) in self.layers.iter().enumerate() {
            let below = hs_of.last().map_or(features, |h| &h[..]);
            matvecs(&layer.w_ih, 4 * hs, layer.input, below, steps, &mut wx, threads);
            let (mut h_all, mut c_all) = (vec![0.0f32; steps * hs], vec![0.0f32; steps * hs]);
            for (t, &track) in tracks.iter().enumerate() {
                let st = &mut states[track];
                let (h, c) = (&mut st.h[l], &mut st.c[l]);
                layer.cell(&wx[t * 4 * hs..(t + 1) * 4 * hs], h, c, &mut gates, threads);
                h_all[t * hs..(t + 1) * hs].copy_from_slice(h);
                c_all[t * hs..(t + 1) * hs].copy_from_slice(c);
            }
            hs_of.push(h_all);
            cs_of.push(c_all);
        }
        let mut at = self.zero_state();
        let top = hs_of.last().map_or(features, |h| &h[..]);
        for (t, top) in top.chunks_exact(hs).enumerate() {
            for l in 0..self.layers.len() {
                at.h[l].copy_from_slice(&hs_of[l][t * hs..(t + 1) * hs]);
                at.c[l].copy_from_slice(&cs_of[l][t * hs..(t + 1) * hs]);
            }
            each(t, &at, self.head(top));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;
