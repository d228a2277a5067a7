//! Adagrad (the paper's, lr 0.001) and Adam, with state that checkpoints serialise.

use crate::average::Average;

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    Adagrad,
    Adam,
}

impl std::str::FromStr for Kind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "adagrad" => Ok(Self::Adagrad),
            "adam" => Ok(Self::Adam),
            o => Err(format!("unknown optimiser {o:?} (adagrad or adam)")),
        }
    }
}

#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Optimizer {
    pub kind: Kind,
    pub lr: f32,
    pub step: u64,
    /// Adagrad: sum of squared gradients. Adam: first moment.
    pub m: Vec<Vec<f32>>,
    /// Adam: second moment.
    pub v: Vec<Vec<f32>>,
    /// The weights' moving average, updated after every step (`vo-train --average`).
    #[serde(default)]
    pub average: Option<Average>,
}

impl Optimizer {
    pub fn new(kind: Kind, lr: f32, shapes: &[usize]) -> Self {
        let z = || shapes.iter().map(|n| vec![0.0; *n]).collect();
        Self {
            kind,
            lr,
            step: 0,
            m: z(),
            v: if kind == Kind::Adam { z() } else { Vec::new() },
            average: None,
        }
    }

    /// Starts averaging the weights from `params` on, unless an average is already kept.
    pub fn keep_average(&mut self, decay: f32, params: &[&Vec<f32>]) {
        if self.average.is_none() {
            self.average = Some(Average::new(decay, params));
        }
    }

    pub fn apply(&mut self, mut params: Vec<&mut Vec<f32>>, grads: &[Vec<f32>]) {
        self.step += 1;
        let t = self.step as i32;
        for (i, (p, g)) in params.iter_mut().zip(grads).enumerate() {
            match self.kind {
                Kind::Adagrad => {
                    for ((w, gi), acc) in p.iter_mut().zip(g).zip(self.m[i].iter_mut()) {
                        *acc += gi * gi;
                        *w -= self.lr * gi / (acc.sqrt() + 1e-10);
                    }
                }
                Kind::Adam => {
                    let (b1, b2) = (0.9f32, 0.999f32);
                    let (c1, c2) = (1.0 - b1.powi(t), 1.0 - b2.powi(t));
                    for (j, (w, gi)) in p.iter_mut().zip(g).enumerate() {
                        let m = &mut self.m[i][j];
                        let v = &mut self.v[i][j];
                        *m = b1 * *m + (1.0 - b1) * gi;
                        *v = b2 * *v + (1.0 - b2) * gi * gi;
                        *w -= self.lr * (*m / c1) / ((*v / c2).sqrt() + 1e-8);
                    }
                }
            }
        }
        if let Some(avg) = &mut self.average {
            avg.update(&params.iter().map(|p| &**p).collect::<Vec<_>>());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_minimise_a_quadratic() {
        for kind in [Kind::Adagrad, Kind::Adam] {
            let mut w = vec![vec![3.0f32, -2.0]];
            let mut o = Optimizer::new(kind, 0.1, &[2]);
            for _ in 0..2000 {
                let g = vec![w[0].iter().map(|x| 2.0 * x).collect::<Vec<f32>>()];
                o.apply(w.iter_mut().collect(), &g);
            }
            assert!(w[0].iter().all(|x| x.abs() < 0.05), "{kind:?}: {w:?}");
        }
    }
}
