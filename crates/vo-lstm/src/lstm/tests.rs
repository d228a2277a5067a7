use super::*;

fn model(input: usize, hidden: usize, layers: usize, seed: u64) -> PoseLstm {
    let mut t = TensorMap::new("random");
    PoseLstm::init_tensors(&mut t, input, hidden, layers, &mut SplitMix64::new(seed));
    let m = PoseLstm::from_tensors(&mut t, input, hidden, layers).unwrap();
    t.finish().unwrap();
    m
}

/// Hand-written reference in f64: PyTorch's equations, gate by gate.
fn reference_step(m: &PoseLstm, x: &[f32], h: &mut [Vec<f64>], c: &mut [Vec<f64>]) -> [f64; 6] {
    let mut inp: Vec<f64> = x.iter().map(|v| *v as f64).collect();
    for (l, layer) in m.layers.iter().enumerate() {
        let hs = layer.hidden;
        let pre = |k: usize, j: usize| -> f64 {
            let r = k * hs + j;
            let mut a = layer.b_ih[r] as f64 + layer.b_hh[r] as f64;
            for (q, v) in inp.iter().enumerate() {
                a += layer.w_ih[r * layer.input + q] as f64 * v;
            }
            for (q, v) in h[l].iter().enumerate() {
                a += layer.w_hh[r * hs + q] as f64 * v;
            }
            a
        };
        let s = |v: f64| 1.0 / (1.0 + (-v).exp());
        let new: Vec<(f64, f64)> = (0..hs)
            .map(|j| {
                let (i, f, g, o) = (s(pre(0, j)), s(pre(1, j)), pre(2, j).tanh(), s(pre(3, j)));
                let cn = f * c[l][j] + i * g;
                (o * cn.tanh(), cn)
            })
            .collect();
        for (j, (hn, cn)) in new.into_iter().enumerate() {
            h[l][j] = hn;
            c[l][j] = cn;
        }
        inp = h[l].clone();
    }
    let hs = m.hidden();
    std::array::from_fn(|r| (0..hs).map(|q| m.linear_w[r * hs + q] as f64 * inp[q]).sum::<f64>() + m.linear_b[r] as f64)
}

#[test]
fn step_matches_hand_written_reference() {
    let m = model(40, 16, 2, 3);
    let mut rng = SplitMix64::new(8);
    let mut st = m.zero_state();
    let mut h = vec![vec![0.0; 16]; 2];
    let mut c = vec![vec![0.0; 16]; 2];
    for _ in 0..5 {
        let x: Vec<f32> = (0..40).map(|_| rng.range(-2.0, 2.0) as f32).collect();
        let y = m.step(&x, &mut st, 2).unwrap();
        let want = reference_step(&m, &x, &mut h, &mut c);
        for (a, b) in y.iter().zip(want) {
            assert!((*a as f64 - b).abs() < 1e-5, "{a} vs {b}");
        }
        for (a, b) in st.c[1].iter().zip(&c[1]) {
            assert!((*a as f64 - b).abs() < 1e-5);
        }
    }
}

#[test]
fn sequence_equals_single_steps_and_state_round_trips() {
    let m = model(33, 12, 2, 4);
    let mut rng = SplitMix64::new(5);
    let t = 7;
    let xs: Vec<f32> = (0..t * 33).map(|_| rng.range(-1.0, 1.0) as f32).collect();
    let mut s1 = m.zero_state();
    let steps: Vec<[f32; 6]> = (0..t)
        .map(|k| m.step(&xs[k * 33..(k + 1) * 33], &mut s1, 1).unwrap())
        .collect();
    let mut s2 = m.zero_state();
    let seq = m.seq(&xs, t, &mut s2, 2).unwrap();
    assert_eq!(steps, seq, "the batched input projection changes no bit");
    assert_eq!(s1, s2);
    let mut s3 = m.zero_state();
    let mut states = Vec::new();
    m.seq_each(&xs, t, &mut s3, 1, |k, st, _| states.push((k, st.clone())))
        .unwrap();
    assert_eq!(states.len(), t);
    assert_eq!(states[t - 1], (t - 1, s1.clone()));
    // Hand-over: serialise the state mid-stream, continue from the copy, same outputs.
    let json = serde_json::to_string(&s1).unwrap();
    let mut restored: LstmState = serde_json::from_str(&json).unwrap();
    assert!(
        restored
            .h
            .iter()
            .chain(&restored.c)
            .flatten()
            .map(|x| x.to_bits())
            .eq(s1.h.iter().chain(&s1.c).flatten().map(|x| x.to_bits())),
        "every bit survives"
    );
    let x = &xs[..33];
    assert_eq!(m.step(x, &mut s1, 1).unwrap(), m.step(x, &mut restored, 2).unwrap());
    let bad = LstmState {
        h: vec![vec![0.0; 3]],
        c: vec![vec![0.0; 3]],
    };
    assert!(m.check_state(&bad).is_err());
}

#[test]
fn interleaved_streams_equal_each_stream_alone() {
    let m = model(33, 12, 2, 9);
    let mut rng = SplitMix64::new(6);
    // Three streams, their steps interleaved unevenly: 0 1 0 2 2 1 0.
    let tracks = [0, 1, 0, 2, 2, 1, 0];
    let xs: Vec<f32> = (0..tracks.len() * 33).map(|_| rng.range(-1.0, 1.0) as f32).collect();
    let mut states = vec![m.zero_state(); 3];
    let mut got = Vec::new();
    m.interleaved_each(&xs, &tracks, &mut states, 2, |t, _, v| got.push((t, v)))
        .unwrap();
    for (s, state) in states.iter().enumerate() {
        let mine: Vec<usize> = (0..tracks.len()).filter(|t| tracks[*t] == s).collect();
        let own: Vec<f32> = mine.iter().flat_map(|t| xs[t * 33..(t + 1) * 33].to_vec()).collect();
        let mut alone = m.zero_state();
        let expect = m.seq(&own, mine.len(), &mut alone, 1).unwrap();
        let seen: Vec<[f32; 6]> = mine.iter().map(|t| got[*t].1).collect();
        assert_eq!(seen, expect, "stream {s}");
        assert_eq!(*state, alone, "stream {s}'s state");
    }
    assert!(
        m.interleaved_each(&xs[..33], &[3], &mut states, 1, |_, _, _| {})
            .is_err()
    );
}

#[test]
fn f16_weights_batch_alike_and_stay_near_f32() {
    let m = model(300, 24, 2, 6);
    let h = m.to_weights::<half::f16>().unwrap();
    assert_eq!(h.weight_bytes() * 2, m.weight_bytes());
    let mut rng = SplitMix64::new(2);
    let t = 9;
    let xs: Vec<f32> = (0..t * 300).map(|_| rng.range(-1.0, 1.0) as f32).collect();
    let (mut a, mut b, mut c) = (h.zero_state(), h.zero_state(), m.zero_state());
    let steps: Vec<[f32; 6]> = (0..t)
        .map(|k| h.step(&xs[k * 300..(k + 1) * 300], &mut a, 1).unwrap())
        .collect();
    assert_eq!(
        steps,
        h.seq(&xs, t, &mut b, 2).unwrap(),
        "f16: a batch equals its steps"
    );
    assert_eq!(a, b);
    let full = m.seq(&xs, t, &mut c, 1).unwrap();
    let worst = steps
        .iter()
        .flatten()
        .zip(full.iter().flatten())
        .fold(0.0f32, |w, (p, q)| w.max((p - q).abs()));
    // f16 keeps 11 bits: a weight moves by ≤ 2^-12 of itself.
    assert!(worst > 0.0 && worst < 1e-3, "f16 vs f32: {worst}");
    let dynamic: &dyn crate::PoseRegressor = &h;
    let mut d = h.zero_state();
    assert_eq!(dynamic.seq(&xs, t, &mut d, 1).unwrap(), steps);
    assert_eq!(dynamic.format(), "f16");
}

#[test]
fn a_weight_beyond_f16_is_refused_by_name() {
    let mut m = model(4, 3, 2, 1);
    m.layers[1].w_hh[5] = 1e6;
    let e = m.to_weights::<half::f16>().unwrap_err().to_string();
    assert!(e.contains("rnn.weight_hh_l1") && e.contains("f16"), "{e}");
}
