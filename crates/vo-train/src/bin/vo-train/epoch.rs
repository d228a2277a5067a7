//! One epoch: its steps, its progress bar, and what is written after it.

use anyhow::Result;
use std::io::Write;
use std::path::Path;
use vo_io::model::ModelDir;
use vo_io::rng::SplitMix64;
use vo_io::tensors::StoreAs;
use vo_train::net::TrainNet;
use vo_train::optim::Optimizer;
use vo_train::{data, trainer};

use crate::args::Args;
use crate::setup::TrainState;

/// Running mean of the training loss, shown on the bar.
pub(crate) struct Progress<'a> {
    pub(crate) bar: &'a indicatif::ProgressBar,
    pub(crate) epoch: usize,
    pub(crate) sum: f64,
    pub(crate) seen: usize,
}

impl Progress<'_> {
    pub(crate) fn add(&mut self, loss: f64, n: usize) {
        self.sum += loss * n as f64;
        self.seen += n;
        self.bar
            .set_message(format!("epoch {} loss {:.4}", self.epoch, self.sum / self.seen as f64));
        self.bar.inc(n as u64);
    }
}

/// One epoch on independent zero-state windows.
pub(crate) fn epoch_on_windows(
    a: &Args,
    net: &mut TrainNet,
    opt: &mut Optimizer,
    windows: &[data::Sample<'_>],
    rng: &mut SplitMix64,
    p: &mut Progress<'_>,
) {
    let mut order: Vec<usize> = (0..windows.len()).collect();
    rng.shuffle(&mut order);
    p.bar.set_length(order.len() as u64);
    for chunk in order.chunks(a.batch.max(1)) {
        let batch: Vec<&data::Sample<'_>> = chunk.iter().map(|&i| &windows[i]).collect();
        let mut carries = vec![net.zero_carry(); batch.len()];
        let l = trainer::step(net, opt, &batch, &mut carries, a.threads, rng);
        p.add(l, batch.len());
    }
}

/// One epoch on tracks of chained windows (cut afresh every epoch by the caller: new first
/// frames): tracks shuffled, `--batch` tracks advanced side by side, each with its own
/// carried state.
pub(crate) fn epoch_on_tracks(
    a: &Args,
    net: &mut TrainNet,
    opt: &mut Optimizer,
    mut tracks: Vec<Vec<data::Sample<'_>>>,
    rng: &mut SplitMix64,
    p: &mut Progress<'_>,
) {
    rng.shuffle(&mut tracks);
    p.bar.set_length(tracks.iter().map(|t| t.len() as u64).sum());
    for group in tracks.chunks(a.batch.max(1)) {
        let mut carries = vec![net.zero_carry(); group.len()];
        for k in 0..group.iter().map(|t| t.len()).max().unwrap_or(0) {
            let live: Vec<usize> = (0..group.len()).filter(|&i| k < group[i].len()).collect();
            let batch: Vec<&data::Sample<'_>> = live.iter().map(|&i| &group[i][k]).collect();
            let mut cs: Vec<_> = live.iter().map(|&i| carries[i].clone()).collect();
            let l = trainer::step(net, opt, &batch, &mut cs, a.threads, rng);
            for (&i, c) in live.iter().zip(cs) {
                carries[i] = c;
            }
            p.add(l, batch.len());
        }
    }
}

/// Books an epoch's losses: the best model to `--out` (the weights validated: `kept`), the
/// checkpoint (the weights training goes on from: `net`), the curve. True if the validation
/// loss improved.
pub(crate) fn record_epoch(
    a: &Args,
    st: &mut TrainState,
    [net, kept]: [&TrainNet; 2],
    [train, val]: [f64; 2],
    secs: f64,
    seen: usize,
) -> Result<bool> {
    st.epoch += 1;
    st.train_loss.push(train);
    st.val_loss.push(val);
    let improved = val < st.best_val;
    if improved {
        st.best_val = val;
        st.bad_epochs = 0;
        ModelDir::write(&a.out, &st.config, &kept.to_tensors(), StoreAs::F32)?;
    } else {
        st.bad_epochs += 1;
    }
    let ckpt = a.out.join("checkpoint");
    ModelDir::write(&ckpt, &st.config, &net.to_tensors(), StoreAs::F32)?;
    std::fs::write(ckpt.join("train_state.json"), serde_json::to_string(&st)?)?;
    write_curve(&a.out, st, secs, seen)?;
    Ok(improved)
}

pub(crate) fn write_curve(out: &Path, st: &TrainState, secs: f64, n: usize) -> Result<()> {
    let csv = out.join("loss.csv");
    let new = st.epoch == 1 || !csv.exists();
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(!new)
        .write(true)
        .truncate(new)
        .open(&csv)?;
    if new {
        writeln!(f, "epoch,train_loss,val_loss,seconds,windows_per_s")?;
    }
    writeln!(
        f,
        "{},{},{},{secs:.2},{:.2}",
        st.epoch,
        st.train_loss[st.epoch - 1],
        st.val_loss[st.epoch - 1],
        n as f64 / secs
    )?;
    vo_eval::plot::loss_curve(&out.join("loss"), &st.train_loss, &st.val_loss)?;
    Ok(())
}
