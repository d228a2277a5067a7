//! Polyak averaging: an exponential moving average of the weights over the optimiser's steps.
//!
//! With a constant learning rate the raw weights keep jittering from step to step, so which
//! epoch validates best is partly chance; their running mean sits nearer the middle of the
//! basin they wander in. The raw weights keep training; the average is what is validated and
//! kept.

use crate::net::TrainNet;

#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Average {
    /// Weight of the old average per step, once warmed up (e.g. 0.999: a memory of ~1000 steps).
    pub decay: f32,
    pub steps: u64,
    /// Laid out like [`TrainNet::params`].
    pub weights: Vec<Vec<f32>>,
}

impl Average {
    /// An average that starts at `params`.
    pub fn new(decay: f32, params: &[&Vec<f32>]) -> Self {
        Self {
            decay,
            steps: 0,
            weights: params.iter().map(|p| p.to_vec()).collect(),
        }
    }

    /// Folds in the weights after a step. The decay ramps up as (1 + t) / (10 + t), so the
    /// first steps do not leave the average stuck near the initial weights.
    pub fn update(&mut self, params: &[&Vec<f32>]) {
        self.steps += 1;
        let t = self.steps as f32;
        let d = self.decay.min((1.0 + t) / (10.0 + t));
        for (avg, p) in self.weights.iter_mut().zip(params) {
            avg.iter_mut()
                .zip(p.iter())
                .for_each(|(a, w)| *a = d * *a + (1.0 - d) * w);
        }
    }

    /// `net` with the averaged weights in place of its own.
    pub fn applied_to(&self, net: &TrainNet) -> TrainNet {
        let mut out = net.clone();
        for (p, avg) in out.params_mut().into_iter().zip(&self.weights) {
            p.copy_from_slice(avg);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optim::{Kind, Optimizer};
    use vo_io::rng::SplitMix64;

    #[test]
    fn a_constant_is_its_own_average() {
        let w = vec![1.5f32, -2.0, 0.25];
        let mut a = Average::new(0.99, &[&vec![0.0; 3]]);
        for _ in 0..5000 {
            a.update(&[&w]);
        }
        let err: f32 = a.weights[0]
            .iter()
            .zip(&w)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f32::max);
        assert!(err < 1e-4, "{:?}", a.weights);
    }

    /// Adam on a quadratic with noisy gradients: the raw weights jitter around the minimum,
    /// the average lands nearer it.
    #[test]
    fn the_average_is_nearer_the_minimum_than_the_jittering_weights() {
        let mut rng = SplitMix64::new(7);
        let mut w = [vec![3.0f32; 64]];
        let mut o = Optimizer::new(Kind::Adam, 0.05, &[64]);
        let mut avg = Average::new(0.99, &[&w[0]]);
        let (mut raw, mut averaged) = (0.0f64, 0.0f64);
        for step in 0..4000 {
            let g = vec![w[0].iter().map(|x| 2.0 * x + rng.range(-2.0, 2.0) as f32).collect()];
            o.apply(w.iter_mut().collect(), &g);
            avg.update(&[&w[0]]);
            if step >= 2000 {
                raw += w[0].iter().map(|x| (x * x) as f64).sum::<f64>();
                averaged += avg.weights[0].iter().map(|x| (x * x) as f64).sum::<f64>();
            }
        }
        assert!(
            averaged < 0.25 * raw,
            "mean square distance: averaged {averaged}, raw {raw}"
        );
    }
}
