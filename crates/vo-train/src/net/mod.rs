//! Loss and gradients of one sub-sequence.

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use vo_cnn::{Activation, Conv2d, ConvScratch, Encoder};
use vo_io::rng::SplitMix64;
use vo_io::tensors::{Tensor, TensorMap};
use vo_lstm::{LstmLayer, LstmState, PoseLstm};

/// The trainable network: the encoder's convolutions and the pose LSTM, plus the loss weights.
#[derive(Clone)]
pub struct TrainNet {
    pub convs: Vec<Conv2d>,
    pub lstm: PoseLstm,
    pub height: usize,
    pub width: usize,
    /// κ of eq. (5): weight of the angle error.
    pub kappa: f32,
    /// Dropout on the LSTM output during training (DeepVO-pytorch: 0.5).
    pub dropout: f32,
}

/// Gradients, laid out like the parameters (see [`TrainNet::params`]).
#[derive(Clone, Debug)]
pub struct Grads(pub Vec<Vec<f32>>);

impl Grads {
    pub fn add(&mut self, other: &Grads) {
        for (a, b) in self.0.iter_mut().zip(&other.0) {
            a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
        }
    }

    pub fn scale(&mut self, s: f32) {
        self.0.iter_mut().flatten().for_each(|x| *x *= s);
    }
}

struct LstmCache {
    x: Vec<f32>,
    h_prev: Vec<f32>,
    c_prev: Vec<f32>,
    gates: Vec<f32>, // i f g o after their nonlinearity, 4H
    c: Vec<f32>,
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

impl TrainNet {
    pub fn new(encoder: Encoder, lstm: PoseLstm, kappa: f32, dropout: f32) -> Self {
        let convs = encoder.layers;
        Self {
            convs,
            lstm,
            height: encoder.height,
            width: encoder.width,
            kappa,
            dropout,
        }
    }

    /// Parameters in a fixed order with their state-dict names.
    pub fn params(&self) -> Vec<(String, Vec<usize>, &Vec<f32>)> {
        let mut out = Vec::new();
        for (c, spec) in self.convs.iter().zip(vo_cnn::TABLE_I) {
            let n = &spec.name[4..];
            out.push((
                format!("conv{n}.0.weight"),
                vec![c.cout, c.cin, c.kernel, c.kernel],
                &c.weight,
            ));
            out.push((format!("conv{n}.0.bias"), vec![c.cout], &c.bias));
        }
        for (l, layer) in self.lstm.layers.iter().enumerate() {
            let h4 = 4 * layer.hidden;
            out.push((format!("rnn.weight_ih_l{l}"), vec![h4, layer.input], &layer.w_ih));
            out.push((format!("rnn.weight_hh_l{l}"), vec![h4, layer.hidden], &layer.w_hh));
            out.push((format!("rnn.bias_ih_l{l}"), vec![h4], &layer.b_ih));
            out.push((format!("rnn.bias_hh_l{l}"), vec![h4], &layer.b_hh));
        }
        out.push(("linear.weight".into(), vec![6, self.lstm.hidden()], &self.lstm.linear_w));
        out.push(("linear.bias".into(), vec![6], &self.lstm.linear_b));
        out
    }

    pub fn params_mut(&mut self) -> Vec<&mut Vec<f32>> {
        let mut out: Vec<&mut Vec<f32>> = Vec::new();
        for c in &mut self.convs {
            out.push(&mut c.weight);
            out.push(&mut c.bias);
        }
        for layer in &mut self.lstm.layers {
            out.push(&mut layer.w_ih);
            out.push(&mut layer.w_hh);
            out.push(&mut layer.b_ih);
            out.push(&mut layer.b_hh);
        }
        out.push(&mut self.lstm.linear_w);
        out.push(&mut self.lstm.linear_b);
        out
    }

    pub fn zero_grads(&self) -> Grads {
        Grads(self.params().iter().map(|(_, _, p)| vec![0.0; p.len()]).collect())
    }

    /// The weights as a state dict `vo-infer` loads.
    pub fn to_tensors(&self) -> TensorMap {
        let mut t = TensorMap::new("trained");
        for (name, shape, data) in self.params() {
            t.insert(name, Tensor::new(shape, data.clone()));
        }
        t
    }

    fn shapes(&self) -> Vec<(usize, usize, usize)> {
        let ch: [usize; 9] = std::array::from_fn(|i| self.convs[i].cout);
        vo_cnn::layer_shapes_with(self.height, self.width, &ch)
    }

    /// Encoder activations of one pair: `acts[l]` is the output of layer l.
    fn cnn_forward(&self, pair: &[f32], scratch: &mut ConvScratch) -> Vec<Vec<f32>> {
        let shapes = self.shapes();
        let (mut h, mut w) = (self.height, self.width);
        let mut acts: Vec<Vec<f32>> = Vec::with_capacity(self.convs.len());
        for (l, (c, &(co, oh, ow))) in self.convs.iter().zip(&shapes).enumerate() {
            let mut out = vec![0.0; co * oh * ow];
            let input: &[f32] = if l == 0 { pair } else { &acts[l - 1] };
            c.forward(vo_cnn::ChwRef::new(input, c.cin, h, w), &mut out, scratch, 1);
            acts.push(out);
            (h, w) = (oh, ow);
        }
        acts
    }

    /// Backward through the encoder for one pair given d(loss)/d(feature).
    fn cnn_backward(&self, pair: &[f32], acts: &[Vec<f32>], dfeat: Vec<f32>, grads: &mut Grads) {
        let shapes = self.shapes();
        let mut dy = dfeat;
        for l in (0..self.convs.len()).rev() {
            let c = &self.convs[l];
            let (ih, iw) = if l == 0 {
                (self.height, self.width)
            } else {
                (shapes[l - 1].1, shapes[l - 1].2)
            };
            let (_, oh, ow) = shapes[l];
            let n = oh * ow;
            let k = c.cin * c.kernel * c.kernel;
            let y = &acts[l];
            for (d, yv) in dy.iter_mut().zip(y) {
                *d *= match c.activation {
                    Activation::None => 1.0,
                    Activation::Relu => (*yv > 0.0) as u8 as f32,
                    Activation::LeakyRelu(a) => {
                        if *yv > 0.0 {
                            1.0
                        } else {
                            a
                        }
                    }
                };
            }
            let input: &[f32] = if l == 0 { pair } else { &acts[l - 1] };
            let mut col = vec![0.0f32; k * n];
            c.im2col(vo_cnn::ChwRef::new(input, c.cin, ih, iw), 0..n, &mut col);
            let dz = MatRef::from_row_major_slice(&dy, c.cout, n);
            let (gw, gb) = grads.0.split_at_mut(2 * l + 1);
            let gw = &mut gw[2 * l];
            matmul(
                MatMut::from_row_major_slice_mut(gw, c.cout, k),
                Accum::Add,
                dz,
                MatRef::from_row_major_slice(&col, k, n).transpose(),
                1.0f32,
                Par::Seq,
            );
            for (co, b) in gb[0].iter_mut().enumerate() {
                *b += dy[co * n..(co + 1) * n].iter().sum::<f32>();
            }
            if l > 0 {
                let mut dcol = vec![0.0f32; k * n];
                matmul(
                    MatMut::from_row_major_slice_mut(&mut dcol, k, n),
                    Accum::Replace,
                    MatRef::from_row_major_slice(&c.weight, c.cout, k).transpose(),
                    dz,
                    1.0f32,
                    Par::Seq,
                );
                let mut dx = vec![0.0f32; c.cin * ih * iw];
                c.col2im(&dcol, ih, iw, &mut dx);
                dy = dx;
            }
        }
    }

    /// Loss of eq. (5) over a sub-sequence (`frames`: T + 1 CHW frames, `targets`: T vectors
    /// `[rx ry rz tx ty tz]`), and its gradient added into `grads` when given. `rng` drives
    /// dropout; `None` evaluates without dropout.
    pub fn loss(
        &self,
        frames: &[&[f32]],
        targets: &[[f32; 6]],
        grads: Option<&mut Grads>,
        rng: Option<&mut SplitMix64>,
    ) -> f64 {
        self.loss_carried(frames, targets, grads, rng, &mut self.zero_carry())
    }

    /// The LSTM state a window starts from; in stateful training each window gets the one the
    /// previous window ended in (no gradient flows through it: truncated BPTT).
    pub fn zero_carry(&self) -> LstmState {
        self.lstm.zero_state()
    }

    /// [`TrainNet::loss`] starting from the LSTM state `carry`, which it replaces with the
    /// state after the last step. The forward pass fills the caches the backward pass reads
    /// in reverse order (the central-difference test checks the whole).
    pub fn loss_carried(
        &self,
        frames: &[&[f32]],
        targets: &[[f32; 6]],
        mut grads: Option<&mut Grads>,
        rng: Option<&mut SplitMix64>,
        carry: &mut LstmState,
    ) -> f64 {
        let t_len = targets.len();
        assert_eq!(frames.len(), t_len + 1, "T + 1 frames for T targets");
        let fl = frames[0].len();
        let mut scratch = ConvScratch::default();
        let mut pairs = Vec::with_capacity(t_len);
        let mut acts = Vec::with_capacity(t_len);
        for t in 0..t_len {
            let mut p = Vec::with_capacity(2 * fl);
            p.extend_from_slice(frames[t]);
            p.extend_from_slice(frames[t + 1]);
            acts.push(self.cnn_forward(&p, &mut scratch));
            pairs.push(p);
        }
        let hs = self.lstm.hidden();
        let nl = self.lstm.layers.len();
        let mut caches: Vec<Vec<LstmCache>> = (0..nl).map(|_| Vec::with_capacity(t_len)).collect();
        let mut h = std::mem::take(&mut carry.h);
        let mut c = std::mem::take(&mut carry.c);
        assert!(
            h.len() == nl && c.len() == nl,
            "carry has {} layers, the LSTM {nl}",
            h.len()
        );
        let keep = 1.0 - self.dropout;
        let mut rng = rng;
        let mut masks: Vec<Vec<f32>> = Vec::with_capacity(t_len);
        let mut loss = 0.0f64;
        let mut dys: Vec<[f32; 6]> = Vec::with_capacity(t_len);
        for t in 0..t_len {
            let mut x = acts[t].last().expect("conv6").clone();
            for (l, layer) in self.lstm.layers.iter().enumerate() {
                let (cache, hn) = cell_forward(layer, std::mem::take(&mut x), &mut h[l], &mut c[l]);
                caches[l].push(cache);
                x = hn;
            }
            let mask: Vec<f32> = match rng.as_deref_mut() {
                Some(r) if self.dropout > 0.0 => (0..hs)
                    .map(|_| if r.next_f64() < keep as f64 { 1.0 / keep } else { 0.0 })
                    .collect(),
                _ => vec![1.0; hs],
            };
            let hd: Vec<f32> = x.iter().zip(&mask).map(|(a, m)| a * m).collect();
            let dy = self.head_loss(&hd, &targets[t], t_len, &mut loss);
            masks.push(mask);
            dys.push(dy);
            if let Some(g) = grads.as_deref_mut() {
                let lw = g.0.len() - 2;
                outer_add(&mut g.0[lw], &dy, &hd);
                g.0[lw + 1].iter_mut().zip(&dy).for_each(|(b, d)| *b += d);
            }
        }
        let loss = loss / t_len as f64;
        *carry = LstmState { h, c };
        let Some(grads) = grads else { return loss };
        // d loss / d h of the top layer at each step, through the head and the dropout mask.
        let dh_top: Vec<Vec<f32>> = (0..t_len)
            .map(|t| {
                (0..hs)
                    .map(|q| (0..6).map(|r| dys[t][r] * self.lstm.linear_w[r * hs + q]).sum::<f32>() * masks[t][q])
                    .collect()
            })
            .collect();
        let mut dfeat = self.lstm_backward(&caches, dh_top, grads);
        for t in 0..t_len {
            self.cnn_backward(&pairs[t], &acts[t], std::mem::take(&mut dfeat[t]), grads);
        }
        loss
    }

    /// The head's pose for the (dropped-out) top state `hd`: its eq. (5) terms added into
    /// `loss`, and d loss / d y returned (the mean over `t_len` steps).
    fn head_loss(&self, hd: &[f32], target: &[f32; 6], t_len: usize, loss: &mut f64) -> [f32; 6] {
        let hs = self.lstm.hidden();
        let mut dy = [0.0f32; 6];
        for r in 0..6 {
            let y = self.lstm.linear_b[r] + (0..hs).map(|q| self.lstm.linear_w[r * hs + q] * hd[q]).sum::<f32>();
            let e = y - target[r];
            let wgt = if r < 3 { self.kappa } else { 1.0 };
            *loss += (wgt * e * e) as f64 / 3.0;
            dy[r] = 2.0 * wgt * e / (3.0 * t_len as f32);
        }
        dy
    }

    /// Backpropagation through time over the window, top layer first: the LSTM weights'
    /// gradients added into `grads`, d loss / d feature of every step returned.
    fn lstm_backward(
        &self,
        caches: &[Vec<LstmCache>],
        mut dh_above: Vec<Vec<f32>>,
        grads: &mut Grads,
    ) -> Vec<Vec<f32>> {
        let hs = self.lstm.hidden();
        let t_len = dh_above.len();
        for l in (0..self.lstm.layers.len()).rev() {
            let layer = &self.lstm.layers[l];
            let base = 2 * self.convs.len() + 4 * l;
            let mut dh_next = vec![0.0f32; hs];
            let mut dc_next = vec![0.0f32; hs];
            let mut dx_all = vec![Vec::new(); t_len];
            for t in (0..t_len).rev() {
                let cc = &caches[l][t];
                let da = cell_backward(cc, &dh_above[t], &dh_next, &mut dc_next);
                outer_add(&mut grads.0[base], &da, &cc.x);
                outer_add(&mut grads.0[base + 1], &da, &cc.h_prev);
                for (k, v) in da.iter().enumerate() {
                    grads.0[base + 2][k] += v;
                    grads.0[base + 3][k] += v;
                }
                let mut dx = vec![0.0f32; layer.input];
                matvec_t(&layer.w_ih, 4 * hs, layer.input, &da, &mut dx);
                matvec_t(&layer.w_hh, 4 * hs, hs, &da, &mut dh_next);
                dx_all[t] = dx;
            }
            dh_above = dx_all;
        }
        dh_above
    }
}

/// One LSTM cell step: `h` and `c` replaced by the new state, the cache for the backward pass
/// and the new `h` returned.
fn cell_forward(layer: &LstmLayer, x: Vec<f32>, h: &mut Vec<f32>, c: &mut Vec<f32>) -> (LstmCache, Vec<f32>) {
    let hs = h.len();
    let mut a = vec![0.0f32; 4 * hs];
    matvec(&layer.w_ih, 4 * hs, layer.input, &x, &mut a, Accum::Replace);
    matvec(&layer.w_hh, 4 * hs, hs, h, &mut a, Accum::Add);
    let mut gates = vec![0.0f32; 4 * hs];
    let mut cn = vec![0.0f32; hs];
    for j in 0..hs {
        let pre = |k: usize| a[k * hs + j] + layer.b_ih[k * hs + j] + layer.b_hh[k * hs + j];
        let (i, f, g, o) = (sigmoid(pre(0)), sigmoid(pre(1)), pre(2).tanh(), sigmoid(pre(3)));
        gates[j] = i;
        gates[hs + j] = f;
        gates[2 * hs + j] = g;
        gates[3 * hs + j] = o;
        cn[j] = f * c[j] + i * g;
    }
    let hn: Vec<f32> = (0..hs).map(|j| gates[3 * hs + j] * cn[j].tanh()).collect();
    let cache = LstmCache {
        x,
        h_prev: std::mem::replace(h, hn.clone()),
        c_prev: std::mem::replace(c, cn.clone()),
        gates,
        c: cn,
    };
    (cache, hn)
}

/// The gates' gradient of one cell step from d loss / d h (from above and from the next
/// step); `dc_next` becomes this step's d loss / d c_prev.
fn cell_backward(cc: &LstmCache, dh_above: &[f32], dh_next: &[f32], dc_next: &mut [f32]) -> Vec<f32> {
    let hs = dh_next.len();
    let mut da = vec![0.0f32; 4 * hs];
    for j in 0..hs {
        let (i, f, g, o) = (
            cc.gates[j],
            cc.gates[hs + j],
            cc.gates[2 * hs + j],
            cc.gates[3 * hs + j],
        );
        let tc = cc.c[j].tanh();
        let dh = dh_above[j] + dh_next[j];
        let dc = dc_next[j] + dh * o * (1.0 - tc * tc);
        da[j] = dc * g * i * (1.0 - i);
        da[hs + j] = dc * cc.c_prev[j] * f * (1.0 - f);
        da[2 * hs + j] = dc * i * (1.0 - g * g);
        da[3 * hs + j] = dh * tc * o * (1.0 - o);
        dc_next[j] = dc * f;
    }
    da
}

fn matvec(a: &[f32], rows: usize, cols: usize, x: &[f32], y: &mut [f32], acc: Accum) {
    matmul(
        MatMut::from_column_major_slice_mut(y, rows, 1),
        acc,
        MatRef::from_row_major_slice(a, rows, cols),
        MatRef::from_column_major_slice(x, cols, 1),
        1.0f32,
        Par::Seq,
    );
}

/// `y = Aᵀ x` (replacing y).
fn matvec_t(a: &[f32], rows: usize, cols: usize, x: &[f32], y: &mut [f32]) {
    matmul(
        MatMut::from_column_major_slice_mut(y, cols, 1),
        Accum::Replace,
        MatRef::from_row_major_slice(a, rows, cols).transpose(),
        MatRef::from_column_major_slice(x, rows, 1),
        1.0f32,
        Par::Seq,
    );
}

/// `g += u ⊗ v` for a row-major `|u| x |v|` matrix.
fn outer_add(g: &mut [f32], u: &[f32], v: &[f32]) {
    for (r, ur) in u.iter().enumerate() {
        if *ur == 0.0 {
            continue;
        }
        for (gq, vq) in g[r * v.len()..(r + 1) * v.len()].iter_mut().zip(v) {
            *gq += ur * vq;
        }
    }
}

#[cfg(test)]
mod tests;
