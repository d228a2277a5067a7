//! The training loop: shuffled mini-batches, data-parallel gradients, validation, early
//! stopping, a checkpoint every epoch.

use crate::data::Sample;
use crate::net::{Grads, TrainNet};
use crate::optim::Optimizer;
use vo_io::rng::SplitMix64;
use vo_lstm::LstmState;

/// `f` summed over `items`, the items split into one contiguous chunk per thread.
fn sum_on_threads<T: Sync>(items: &[T], threads: usize, f: impl Fn(&T) -> f64 + Sync) -> f64 {
    let per = items.len().div_ceil(threads.max(1)).max(1);
    let f = &f;
    std::thread::scope(|s| {
        items
            .chunks(per)
            .map(|chunk| s.spawn(move || chunk.iter().map(f).sum::<f64>()))
            .collect::<Vec<_>>()
            .into_iter()
            .map(|h| h.join().expect("worker"))
            .sum()
    })
}

/// Mean loss of `samples` (no dropout), computed on `threads` threads.
pub fn evaluate(net: &TrainNet, samples: &[Sample<'_>], threads: usize) -> f64 {
    if samples.is_empty() {
        return f64::NAN;
    }
    sum_on_threads(samples, threads, |x| net.loss(&x.frames, &x.targets, None, None)) / samples.len() as f64
}

/// Mean loss over whole tracks with the LSTM state carried from window to window, as a
/// stream is seen at inference; one track per thread at a time.
pub fn evaluate_tracks(net: &TrainNet, tracks: &[Vec<Sample<'_>>], threads: usize) -> f64 {
    let n: usize = tracks.iter().map(|t| t.len()).sum();
    if n == 0 {
        return f64::NAN;
    }
    let total = sum_on_threads(tracks, threads, |t| {
        let mut carry = net.zero_carry();
        t.iter()
            .map(|x| net.loss_carried(&x.frames, &x.targets, None, None, &mut carry))
            .sum()
    });
    total / n as f64
}

/// One optimiser step on `batch`: gradients of the samples split across threads, averaged.
pub fn step(
    net: &mut TrainNet,
    opt: &mut Optimizer,
    batch: &[&Sample<'_>],
    carries: &mut [LstmState],
    threads: usize,
    rng: &mut SplitMix64,
) -> f64 {
    assert_eq!(batch.len(), carries.len(), "one carried state per sample");
    let per = batch.len().div_ceil(threads.max(1));
    let seeds: Vec<u64> = (0..batch.len().div_ceil(per)).map(|_| rng.next_u64()).collect();
    let netr = &*net;
    let results: Vec<(f64, Grads)> = std::thread::scope(|s| {
        batch
            .chunks(per)
            .zip(carries.chunks_mut(per))
            .zip(&seeds)
            .map(|((chunk, cs), seed)| {
                s.spawn(move || {
                    let mut g = netr.zero_grads();
                    let mut r = SplitMix64::new(*seed);
                    let l: f64 = chunk
                        .iter()
                        .zip(cs)
                        .map(|(x, c)| netr.loss_carried(&x.frames, &x.targets, Some(&mut g), Some(&mut r), c))
                        .sum();
                    (l, g)
                })
            })
            .collect::<Vec<_>>()
            .into_iter()
            .map(|h| h.join().expect("worker"))
            .collect()
    });
    let mut it = results.into_iter();
    let (mut loss, mut grads) = it.next().expect("one chunk");
    for (l, g) in it {
        loss += l;
        grads.add(&g);
    }
    grads.scale(1.0 / batch.len() as f32);
    opt.apply(net.params_mut(), &grads.0);
    loss / batch.len() as f64
}
