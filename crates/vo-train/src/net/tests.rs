use super::*;
use vo_engine::DeepVo;
use vo_io::model::ModelConfig;
use vo_io::model::Preset;

fn tiny(hidden: usize, seed: u64) -> TrainNet {
    let cfg = ModelConfig::new(Preset::Paper, 64, 64, hidden);
    let mut t = DeepVo::init_tensors(&cfg, seed, true);
    let m = DeepVo::from_tensors(cfg, &mut t).unwrap();
    TrainNet::new(m.encoder, m.lstm, 100.0, 0.0)
}

fn data(rng: &mut SplitMix64, t: usize) -> (Vec<Vec<f32>>, Vec<[f32; 6]>) {
    let frames = (0..=t)
        .map(|_| (0..3 * 64 * 64).map(|_| rng.range(-1.0, 1.0) as f32).collect())
        .collect();
    let targets = (0..t)
        .map(|_| std::array::from_fn(|_| rng.range(-0.1, 0.1) as f32))
        .collect();
    (frames, targets)
}

/// Central differences in f32 on a handful of coordinates of every parameter tensor.
/// ε = 1e-2: measured on this model, the central difference agrees with the analytic
/// gradient to < 0.1 % there, while smaller ε is swamped by the f32 rounding of the loss
/// (≈ 1e-6 of a loss ≈ 10, divided by 2ε); 5 % is the tolerance.
/// Whole tiny model (T = 3 steps, both LSTM layers, head, every conv). ReLU's kink makes a
/// finite difference wrong whenever ±ε moves a pre-activation across zero, which a bias
/// shared by a whole channel always does; so the convolutions are made linear here, and
/// the ReLU mask is checked on its own in `relu_layer_gradient`.
#[test]
fn gradients_match_finite_differences_for_the_whole_tiny_model() {
    let mut net = tiny(6, 1);
    for c in &mut net.convs {
        c.activation = Activation::None;
        c.weight.iter_mut().for_each(|w| *w *= 0.7);
    }
    let mut rng = SplitMix64::new(2);
    let (frames, targets) = data(&mut rng, 3);
    let fr: Vec<&[f32]> = frames.iter().map(|f| f.as_slice()).collect();
    let mut g = net.zero_grads();
    net.loss(&fr, &targets, Some(&mut g), None);
    let names: Vec<String> = net.params().iter().map(|(n, _, _)| n.clone()).collect();
    let mut checked = 0;
    let mut worst: f64 = 0.0;
    for (pi, name) in names.iter().enumerate() {
        let len = net.params_mut()[pi].len();
        for trial in 0..3 {
            let idx = (trial * 7919 + pi * 104729) % len;
            let ana = g.0[pi][idx] as f64;
            let orig = net.params_mut()[pi][idx];
            let eps = 1e-2f32;
            net.params_mut()[pi][idx] = orig + eps;
            let lp = net.loss(&fr, &targets, None, None);
            net.params_mut()[pi][idx] = orig - eps;
            let lm = net.loss(&fr, &targets, None, None);
            net.params_mut()[pi][idx] = orig;
            let num = (lp - lm) / (2.0 * eps as f64);
            let scale = ana.abs().max(num.abs());
            // 2e-4: the f32 rounding floor of the difference quotient (see above).
            assert!(
                (ana - num).abs() <= 5e-2 * scale + 2e-4,
                "{name}[{idx}]: analytic {ana:.6e} numeric {num:.6e}"
            );
            if scale > 4e-3 {
                worst = worst.max((ana - num).abs() / scale);
                checked += 1;
            }
        }
    }
    println!("checked {checked} coordinates, worst relative difference {worst:.2e}");
    assert!(checked > 15, "only {checked} coordinates above the noise floor");
}

/// Two windows that share their boundary frame, with the state carried, compute what one
/// long window does: stateful training sees exactly the stream inference sees.
#[test]
fn carried_windows_equal_one_long_window() {
    let net = tiny(5, 3);
    let mut rng = SplitMix64::new(4);
    let (frames, targets) = data(&mut rng, 6);
    let fr: Vec<&[f32]> = frames.iter().map(|f| f.as_slice()).collect();
    let whole = net.loss(&fr, &targets, None, None);
    let mut carry = net.zero_carry();
    let a = net.loss_carried(&fr[..4], &targets[..3], None, None, &mut carry);
    let b = net.loss_carried(&fr[3..], &targets[3..], None, None, &mut carry);
    assert!(((a + b) / 2.0 - whole).abs() <= 1e-6 * whole, "{a} + {b} vs {whole}");
    let c = net.loss(&fr[3..], &targets[3..], None, None);
    assert!((b - c).abs() > 1e-6 * c, "the carried state must matter");
}
