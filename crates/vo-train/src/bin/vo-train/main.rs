//! `vo-train`: train DeepVO (paper preset) end to end on sequence directories.

mod args;
mod epoch;
mod setup;

use anyhow::{Context, Result, bail};
use clap::Parser;
use std::time::Instant;
use vo_io::model::Preset;
use vo_io::rng::SplitMix64;
use vo_io::samples::SubsequenceSpec;
use vo_train::net::TrainNet;
use vo_train::{data, trainer};

use args::{Args, Schedule, parse_len};
use epoch::{Progress, epoch_on_tracks, epoch_on_windows, record_epoch};
use setup::{fresh, resumed};

fn main() {
    vo_io::logging::init();
    if let Err(e) = run(Args::parse()) {
        eprintln!("vo-train: error: {e:#}");
        std::process::exit(1);
    }
}

fn run(a: Args) -> Result<()> {
    let sched = Schedule::of(&a);
    tracing::info!("{:?}, lr {}, {}", a.optimizer, sched.lr, sched.describe());
    if a.preset != Preset::Paper {
        bail!("only the paper preset is trainable (BatchNorm training is not implemented)");
    }
    let (_lo, hi) = parse_len(&a.seq_len)?;
    let bar = indicatif::ProgressBar::new(0).with_style(
        indicatif::ProgressStyle::with_template("{msg} {bar:30} {pos}/{len} {per_sec} eta {eta}").expect("template"),
    );
    let (mut net, mut st, [train, val]) = load(&a, &sched, &bar)?;
    let d = windows(&a, &train, &val)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot create {}", a.out.display()))?;
    let mut rng = SplitMix64::new(st.rng);
    while st.epoch < a.epochs {
        let carry = sched.carry_in(st.epoch);
        if st.carry != carry {
            tracing::info!(
                "epoch {}: --carry {carry} (was {}); validation now measures {}, so the best model is chosen afresh",
                st.epoch + 1,
                st.carry,
                if carry == 0 {
                    "independent windows"
                } else {
                    "whole streams"
                }
            );
            (st.carry, st.best_val, st.bad_epochs) = (carry, f64::INFINITY, 0);
        }
        let t0 = Instant::now();
        bar.reset();
        let mut p = Progress {
            bar: &bar,
            epoch: st.epoch + 1,
            sum: 0.0,
            seen: 0,
        };
        if carry == 0 {
            epoch_on_windows(&a, &mut net, &mut st.optimizer, &d.train_s, &mut rng, &mut p);
        } else {
            let tracks = data::tracks(&train, hi, carry.max(hi), rng.next_u64())?;
            epoch_on_tracks(&a, &mut net, &mut st.optimizer, tracks, &mut rng, &mut p);
        }
        let (train_loss, seen) = (p.sum / p.seen as f64, p.seen);
        let kept = st.optimizer.average.as_ref().map(|avg| avg.applied_to(&net));
        let kept = kept.as_ref().unwrap_or(&net);
        let val_loss = if carry == 0 {
            trainer::evaluate(kept, &d.val_s, a.threads)
        } else {
            trainer::evaluate_tracks(kept, &d.val_tracks, a.threads)
        };
        st.rng = rng.next_u64();
        rng = SplitMix64::new(st.rng);
        let secs = t0.elapsed().as_secs_f64();
        let improved = record_epoch(&a, &mut st, [&net, kept], [train_loss, val_loss], secs, seen)?;
        bar.suspend(|| {
            tracing::info!(
                "epoch {}: train {train_loss:.5}, val {val_loss:.5}{} ({secs:.1} s, {:.1} samples/s)",
                st.epoch,
                if improved { " (best)" } else { "" },
                seen as f64 / secs
            )
        });
        if st.bad_epochs >= a.patience {
            tracing::info!("early stop: no better validation loss for {} epochs", a.patience);
            break;
        }
    }
    bar.finish_and_clear();
    println!("best validation loss {:.5}; model in {}", st.best_val, a.out.display());
    Ok(())
}

/// The windows and tracks cut from the decoded sequences.
struct Windows<'a> {
    train_s: Vec<data::Sample<'a>>,
    val_s: Vec<data::Sample<'a>>,
    val_tracks: Vec<Vec<data::Sample<'a>>>,
}

/// Decodes and normalises the sequences, and builds (or resumes) the network they train.
fn load(
    a: &Args,
    sched: &Schedule,
    bar: &indicatif::ProgressBar,
) -> Result<(TrainNet, setup::TrainState, [Vec<data::Sequence>; 2])> {
    let size = vo_io::frame::FrameSize::new(a.width, a.height)?;
    bar.set_message("decoding");
    let mut train = data::load(&a.train, size, &|| bar.inc(1))?;
    if a.mirror {
        let mirrors: Vec<_> = train.iter().map(|s| data::mirrored(s, a.width)).collect();
        train.extend(mirrors);
    }
    let mut val = data::load(&a.val, size, &|| bar.inc(1))?;
    let px = size.pixels();
    let (net, mut st) = if a.resume {
        resumed(a)?
    } else {
        fresh(a, sched.lr, &train, px)?
    };
    if let Some(decay) = a.average {
        let params: Vec<&Vec<f32>> = net.params().into_iter().map(|(_, _, p)| p).collect();
        st.optimizer.keep_average(decay, &params);
    }
    data::normalise(&mut train, px, st.config.mean, st.config.std);
    data::normalise(&mut val, px, st.config.mean, st.config.std);
    Ok((net, st, [train, val]))
}

/// The training windows, and the validation windows and tracks, of `--seq-len`.
fn windows<'a>(a: &Args, train: &'a [data::Sequence], val: &'a [data::Sequence]) -> Result<Windows<'a>> {
    let (lo, hi) = parse_len(&a.seq_len)?;
    let spec = SubsequenceSpec {
        min_len: lo,
        max_len: hi,
        stride: a.stride,
    };
    spec.validate()?;
    let train_s = data::samples(train, spec, a.seed)?;
    let val_s = data::samples(val, spec, a.seed + 1)?;
    let longest = val.iter().map(|s| s.frames.len()).max().unwrap_or(0).max(hi);
    let val_tracks = data::tracks(val, hi, longest, a.seed + 1)?;
    if train_s.is_empty() {
        bail!("the training set yields no sub-sequence of {} frames", spec.min_len);
    }
    if val_s.is_empty() {
        bail!("the validation set yields no sub-sequence of {} frames", spec.min_len);
    }
    tracing::info!(
        "{} training and {} validation sub-sequences",
        train_s.len(),
        val_s.len()
    );
    Ok(Windows {
        train_s,
        val_s,
        val_tracks,
    })
}
