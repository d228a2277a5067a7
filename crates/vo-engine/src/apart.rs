//! Whether two cores take two waiting pairs faster apart (one encoder and thread each,
//! [`vo_cnn::encode_apart`]) or one pair at a time on both: it depends on the CPU (in the
//! pipeline, measured: apart on an AMD Zen 3, 14.4 against 11.8 frames/s; together on an
//! AVX-512 Xeon, 20.0 against 16.2), so it is timed once on the machine at hand.

use crate::{Pair, PairEncoder, Result};
use std::sync::Mutex;
use std::time::Instant;

/// The outcome of [`measure`]: ms per pair each way, best of its rounds.
#[derive(Clone, Copy, Debug)]
pub struct Apart {
    pub apart_ms: f64,
    pub together_ms: f64,
}

impl Apart {
    pub fn faster(&self) -> bool {
        self.apart_ms < self.together_ms
    }
}

/// Whether `encoders` (two or more) should take waiting pairs apart: [`measure`], three rounds
/// logged.
pub fn choose(encoders: &[Mutex<Box<dyn PairEncoder>>], threads: usize) -> Result<bool> {
    let a = measure(encoders, threads, 3)?;
    tracing::info!(
        "two pairs apart {:.1} ms per pair, one at a time on {threads} threads {:.1}: {}",
        a.apart_ms,
        a.together_ms,
        if a.faster() { "apart" } else { "one at a time" }
    );
    Ok(a.faster())
}

/// Times two synthetic pairs apart on `encoders` (forks of one another, one thread each) and
/// one after the other on `encoders[0]` with `threads` threads, `rounds` times. Both ways must
/// give the same bits, which is checked.
pub fn measure(encoders: &[Mutex<Box<dyn PairEncoder>>], threads: usize, rounds: usize) -> Result<Apart> {
    let (len, fl) = {
        let e = encoders[0].lock().expect("encoder");
        (e.input_len(), e.feature_len())
    };
    let pairs: Vec<Vec<f32>> = (0..2)
        .map(|p| {
            (0..len)
                .map(|i| ((i * 7919 + p * 104_729) % 1000) as f32 / 500.0 - 1.0)
                .collect()
        })
        .collect();
    let refs: Vec<Pair<'_>> = pairs.iter().map(|p| Pair::stacked(p)).collect();
    let (mut apart, mut together) = (vec![vec![0.0; fl]; 2], vec![vec![0.0; fl]; 2]);
    let mut best = Apart {
        apart_ms: f64::INFINITY,
        together_ms: f64::INFINITY,
    };
    for _ in 0..rounds.max(1) {
        let t0 = Instant::now();
        vo_cnn::encode_apart(encoders, &refs, apart.iter_mut().map(|f| &mut f[..]).collect())?;
        best.apart_ms = best.apart_ms.min(t0.elapsed().as_secs_f64() * 500.0);
        let t0 = Instant::now();
        {
            let mut e = encoders[0].lock().expect("encoder");
            for (p, f) in refs.iter().zip(together.iter_mut()) {
                e.encode(*p, f, threads)?;
            }
        }
        best.together_ms = best.together_ms.min(t0.elapsed().as_secs_f64() * 500.0);
    }
    let same = apart
        .iter()
        .flatten()
        .zip(together.iter().flatten())
        .all(|(a, b)| a.to_bits() == b.to_bits());
    if !same {
        return Err(crate::Error::Thread(
            "a pair encoded apart differs from the same pair on all threads".into(),
        ));
    }
    Ok(best)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::CnnImpl;

    /// Both ways are timed and agree bit for bit, for every implementation.
    #[test]
    fn both_ways_agree_and_are_timed() {
        let cfg = vo_io::model::ModelConfig::new(vo_io::model::Preset::Paper, 64, 64, 8);
        let mut t = crate::DeepVo::init_tensors(&cfg, 5, false);
        let enc = vo_cnn::Encoder::from_tensors(&mut t, &crate::model::encoder_config(&cfg)).unwrap();
        for imp in CnnImpl::ALL.iter().filter(|i| i.available()) {
            let e = imp.build(enc.clone()).unwrap();
            let encoders = vec![Mutex::new(e.fork()), Mutex::new(e)];
            let a = measure(&encoders, 2, 2).unwrap();
            assert!(
                a.apart_ms > 0.0 && a.together_ms > 0.0 && a.apart_ms.is_finite(),
                "{imp}: {a:?}"
            );
        }
    }
}
