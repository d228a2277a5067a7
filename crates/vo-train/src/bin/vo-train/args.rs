//! The command line: options and the schedule they make.

use anyhow::{Context, Result};
use clap::Parser;
use std::path::PathBuf;
use vo_io::model::Preset;
use vo_train::optim::Kind;

/// Train DeepVO on sequence directories (image_2/ + poses.txt, e.g. from vo-synth or KITTI).
/// Writes the best model (by validation loss) to --out, a checkpoint every epoch to
/// --out/checkpoint, the loss curve to --out/loss.csv and --out/loss.png.
///
/// The defaults are the recipe measured to work: a third of the epochs on independent windows
/// (the CNN learns motion there), then the LSTM state carried along tracks of 100 frames, as
/// inference carries it over a whole stream; Adam. `--window-only --optimizer adagrad --lr
/// 0.001 --dropout 0.5` is the paper's and DeepVO-pytorch's setting, which cannot beat the
/// mean-motion predictor once the state is carried (its windows start from a zero state).
#[derive(Parser, Debug)]
#[command(version, about, long_about)]
pub(crate) struct Args {
    /// Training sequence directories, comma-separated.
    #[arg(long, value_delimiter = ',', required = true)]
    pub(crate) train: Vec<PathBuf>,
    /// Validation sequence directories, comma-separated (split by sequence).
    #[arg(long, value_delimiter = ',', required = true)]
    pub(crate) val: Vec<PathBuf>,
    /// Only `paper` is trainable (BatchNorm training is not implemented).
    #[arg(long, default_value = "paper")]
    pub(crate) preset: Preset,
    /// Input height (multiple of 64).
    #[arg(long, default_value_t = 64)]
    pub(crate) height: usize,
    /// Input width (multiple of 64).
    #[arg(long, default_value_t = 192)]
    pub(crate) width: usize,
    /// LSTM hidden size (paper: 1000).
    #[arg(long, default_value_t = 1000)]
    pub(crate) hidden: usize,
    #[arg(long, default_value_t = 200)]
    pub(crate) epochs: usize,
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// adam | adagrad (the paper's)
    #[arg(long, default_value = "adam")]
    pub(crate) optimizer: Kind,
    /// Learning rate [default: 0.0002 for adam, 0.001 for adagrad].
    #[arg(long)]
    pub(crate) lr: Option<f32>,
    /// Weight of the angle error in eq. (5).
    #[arg(long, default_value_t = 100.0)]
    pub(crate) kappa: f32,
    /// Dropout on the LSTM output (the paper: 0.5; it slows learning on small sets).
    #[arg(long, default_value_t = 0.0)]
    pub(crate) dropout: f32,
    /// Sub-sequence length in frames, `N` or `MIN-MAX` (DeepVO-pytorch: 5-7).
    #[arg(long, default_value = "5-7")]
    pub(crate) seq_len: String,
    /// Frames between sub-sequence starts.
    #[arg(long, default_value_t = 3)]
    pub(crate) stride: usize,
    /// Stateful training: carry the LSTM state across consecutive windows (of the largest
    /// --seq-len) along tracks of this many frames, as inference carries it along the whole
    /// stream; validation then runs each validation sequence as one stream.
    #[arg(long, default_value_t = 100, conflicts_with = "window_only")]
    pub(crate) carry: usize,
    /// Train this many epochs on independent windows first (the CNN learns motion faster
    /// there), then carry the state (the LSTM learns to run on a stream) [default: a third of
    /// --epochs].
    #[arg(long, conflicts_with = "window_only")]
    pub(crate) warmup_epochs: Option<usize>,
    /// Independent zero-state windows throughout (DeepVO-pytorch's training); validation on
    /// windows too.
    #[arg(long)]
    pub(crate) window_only: bool,
    /// Divide Table I's conv channels by this (1 = the paper's network; 2 or 4 give a model
    /// small enough to bundle and 4x or 16x cheaper to train).
    #[arg(long, default_value_t = 1)]
    pub(crate) channel_div: usize,
    #[arg(long, default_value_t = 8)]
    pub(crate) batch: usize,
    /// Stop after this many epochs without a better validation loss.
    #[arg(long, default_value_t = 10)]
    pub(crate) patience: usize,
    #[arg(long, default_value_t = 0)]
    pub(crate) seed: u64,
    /// Also train on every training sequence seen in a mirror (frames flipped left to
    /// right, turns and sideways moves reflected): twice the windows per epoch.
    #[arg(long)]
    pub(crate) mirror: bool,
    #[arg(long, default_value_t = 2)]
    pub(crate) threads: usize,
    /// Validate and keep the weights' moving average (Polyak averaging) instead of the raw
    /// weights: each step the average keeps this share of itself, e.g. 0.999 (a memory of
    /// about 1000 steps). The raw weights keep training.
    #[arg(long, value_parser = decay)]
    pub(crate) average: Option<f32>,
    /// Continue from --out/checkpoint.
    #[arg(long)]
    pub(crate) resume: bool,
    /// Initialise the convolutions from this safetensors file (e.g. a FlowNetS export).
    #[arg(long)]
    pub(crate) init_cnn: Option<PathBuf>,
    /// Name mapping for --init-cnn: `theirs=ours,...` (default: the same names).
    #[arg(long, value_delimiter = ',')]
    pub(crate) init_map: Vec<String>,
}

fn decay(s: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(d) if (0.0..1.0).contains(&d) => Ok(d),
        Ok(d) => Err(format!("{d} is not in [0, 1)")),
        Err(e) => Err(e.to_string()),
    }
}

pub(crate) fn parse_len(s: &str) -> Result<(usize, usize)> {
    let (a, b) = s.split_once('-').unwrap_or((s, s));
    Ok((
        a.trim().parse().context("--seq-len")?,
        b.trim().parse().context("--seq-len")?,
    ))
}

/// The training schedule the flags ask for.
pub(crate) struct Schedule {
    pub(crate) lr: f32,
    /// Frames per carried track (0: windows only).
    pub(crate) carry: usize,
    /// Epochs on windows before carrying.
    pub(crate) warmup: usize,
}

impl Schedule {
    /// How the epochs are spent, for the log.
    pub(crate) fn describe(&self) -> String {
        if self.carry == 0 {
            "independent windows".to_string()
        } else {
            format!(
                "{} epoch(s) on windows, then the state carried along {} frames",
                self.warmup, self.carry
            )
        }
    }

    pub(crate) fn of(a: &Args) -> Self {
        let lr = a.lr.unwrap_or(match a.optimizer {
            Kind::Adam => 0.0002,
            Kind::Adagrad => 0.001,
        });
        if a.window_only {
            Self {
                lr,
                carry: 0,
                warmup: a.epochs,
            }
        } else {
            Self {
                lr,
                carry: a.carry,
                warmup: a.warmup_epochs.unwrap_or(a.epochs.div_ceil(3)),
            }
        }
    }

    /// Frames per track in `epoch` (0-based): 0 while warming up on windows.
    pub(crate) fn carry_in(&self, epoch: usize) -> usize {
        if epoch < self.warmup { 0 } else { self.carry }
    }
}
