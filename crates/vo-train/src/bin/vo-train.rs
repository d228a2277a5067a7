//! `vo-train`: train DeepVO (paper preset) end to end on sequence directories.

use anyhow::{Context, Result, bail};
use clap::Parser;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;
use vo_engine::DeepVo;
use vo_io::model::{ModelConfig, ModelDir, Preset};
use vo_io::rng::SplitMix64;
use vo_io::samples::SubsequenceSpec;
use vo_io::tensors::{StoreAs, read_safetensors};
use vo_train::net::TrainNet;
use vo_train::optim::{Kind, Optimizer};
use vo_train::{data, trainer};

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
struct Args {
    /// Training sequence directories, comma-separated.
    #[arg(long, value_delimiter = ',', required = true)]
    train: Vec<PathBuf>,
    /// Validation sequence directories, comma-separated (split by sequence).
    #[arg(long, value_delimiter = ',', required = true)]
    val: Vec<PathBuf>,
    /// Only `paper` is trainable (BatchNorm training is not implemented).
    #[arg(long, default_value = "paper")]
    preset: Preset,
    /// Input height (multiple of 64).
    #[arg(long, default_value_t = 64)]
    height: usize,
    /// Input width (multiple of 64).
    #[arg(long, default_value_t = 192)]
    width: usize,
    /// LSTM hidden size (paper: 1000).
    #[arg(long, default_value_t = 1000)]
    hidden: usize,
    #[arg(long, default_value_t = 200)]
    epochs: usize,
    #[arg(long)]
    out: PathBuf,
    /// adam | adagrad (the paper's)
    #[arg(long, default_value = "adam")]
    optimizer: Kind,
    /// Learning rate [default: 0.0002 for adam, 0.001 for adagrad].
    #[arg(long)]
    lr: Option<f32>,
    /// Weight of the angle error in eq. (5).
    #[arg(long, default_value_t = 100.0)]
    kappa: f32,
    /// Dropout on the LSTM output (the paper: 0.5; it slows learning on small sets).
    #[arg(long, default_value_t = 0.0)]
    dropout: f32,
    /// Sub-sequence length in frames, `N` or `MIN-MAX` (DeepVO-pytorch: 5-7).
    #[arg(long, default_value = "5-7")]
    seq_len: String,
    /// Frames between sub-sequence starts.
    #[arg(long, default_value_t = 3)]
    stride: usize,
    /// Stateful training: carry the LSTM state across consecutive windows (of the largest
    /// --seq-len) along tracks of this many frames, as inference carries it along the whole
    /// stream; validation then runs each validation sequence as one stream.
    #[arg(long, default_value_t = 100, conflicts_with = "window_only")]
    carry: usize,
    /// Train this many epochs on independent windows first (the CNN learns motion faster
    /// there), then carry the state (the LSTM learns to run on a stream) [default: a third of
    /// --epochs].
    #[arg(long, conflicts_with = "window_only")]
    warmup_epochs: Option<usize>,
    /// Independent zero-state windows throughout (DeepVO-pytorch's training); validation on
    /// windows too.
    #[arg(long)]
    window_only: bool,
    /// Divide Table I's conv channels by this (1 = the paper's network; 2 or 4 give a model
    /// small enough to bundle and 4x or 16x cheaper to train).
    #[arg(long, default_value_t = 1)]
    channel_div: usize,
    #[arg(long, default_value_t = 8)]
    batch: usize,
    /// Stop after this many epochs without a better validation loss.
    #[arg(long, default_value_t = 10)]
    patience: usize,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Continue from --out/checkpoint.
    #[arg(long)]
    resume: bool,
    /// Initialise the convolutions from this safetensors file (e.g. a FlowNetS export).
    #[arg(long)]
    init_cnn: Option<PathBuf>,
    /// Name mapping for --init-cnn: `theirs=ours,...` (default: the same names).
    #[arg(long, value_delimiter = ',')]
    init_map: Vec<String>,
}

#[derive(serde::Serialize, serde::Deserialize)]
struct TrainState {
    epoch: usize,
    best_val: f64,
    bad_epochs: usize,
    train_loss: Vec<f64>,
    val_loss: Vec<f64>,
    optimizer: Optimizer,
    rng: u64,
    config: ModelConfig,
    /// --carry of the run that wrote this state: validation losses of the two modes measure
    /// different things (windows vs whole streams), so a change restarts the best-model search.
    #[serde(default)]
    carry: usize,
}

fn main() {
    vo_io::logging::init();
    if let Err(e) = run(Args::parse()) {
        eprintln!("vo-train: error: {e:#}");
        std::process::exit(1);
    }
}

fn parse_len(s: &str) -> Result<(usize, usize)> {
    let (a, b) = s.split_once('-').unwrap_or((s, s));
    Ok((
        a.trim().parse().context("--seq-len")?,
        b.trim().parse().context("--seq-len")?,
    ))
}

/// The training schedule the flags ask for.
struct Schedule {
    lr: f32,
    /// Frames per carried track (0: windows only).
    carry: usize,
    /// Epochs on windows before carrying.
    warmup: usize,
}

impl Schedule {
    fn of(a: &Args) -> Self {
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
    fn carry_in(&self, epoch: usize) -> usize {
        if epoch < self.warmup { 0 } else { self.carry }
    }
}

fn channels(a: &Args) -> Result<Option<[usize; 9]>> {
    if a.channel_div <= 1 {
        return Ok(None);
    }
    let ch = vo_cnn::TABLE_I_CHANNELS.map(|c| c / a.channel_div);
    if ch.contains(&0) || vo_cnn::TABLE_I_CHANNELS.iter().any(|c| c % a.channel_div != 0) {
        bail!(
            "--channel-div {} does not divide Table I's channels (64 … 1024)",
            a.channel_div
        );
    }
    Ok(Some(ch))
}

/// The network and state to continue from `--out/checkpoint`.
fn resumed(a: &Args) -> Result<(TrainNet, TrainState)> {
    let ckpt = a.out.join("checkpoint");
    let m = DeepVo::load(&ckpt).with_context(|| format!("cannot resume from {}", ckpt.display()))?;
    let st: TrainState = serde_json::from_str(
        &std::fs::read_to_string(ckpt.join("train_state.json")).context("checkpoint has no train_state.json")?,
    )?;
    let c = &st.config;
    let div_ch = channels(a)?;
    if (c.height, c.width, c.hidden, c.preset, c.channels) != (a.height, a.width, a.hidden, a.preset, div_ch) {
        bail!(
            "checkpoint {} is for {}x{} hidden {} ({:?}, channels {:?}), not {}x{} hidden {} ({:?}, channels {:?})",
            ckpt.display(),
            c.width,
            c.height,
            c.hidden,
            c.preset,
            c.channels.unwrap_or(vo_cnn::TABLE_I_CHANNELS),
            a.width,
            a.height,
            a.hidden,
            a.preset,
            div_ch.unwrap_or(vo_cnn::TABLE_I_CHANNELS)
        );
    }
    Ok((TrainNet::new(m.encoder, m.lstm, a.kappa, a.dropout), st))
}

/// A freshly initialised network, normalised for `train`, its head at the mean motion.
fn fresh(a: &Args, lr: f32, train: &[data::Sequence], px: usize) -> Result<(TrainNet, TrainState)> {
    let (mean, std) = data::channel_stats(train, px);
    let mut cfg = ModelConfig::new(Preset::Paper, a.height, a.width, a.hidden);
    (cfg.mean, cfg.std) = (mean, std);
    cfg.channels = channels(a)?;
    cfg.notes
        .insert("trained_by".into(), format!("vo-train {}", env!("CARGO_PKG_VERSION")));
    cfg.notes
        .insert("command".into(), std::env::args().collect::<Vec<_>>().join(" "));
    let mut t = DeepVo::init_tensors(&cfg, a.seed, false);
    if let Some(f) = &a.init_cnn {
        init_cnn(&mut t, f, &a.init_map)?;
    }
    // The head starts at the mean motion (bias = mean target, weights scaled down 100x), so
    // the first epochs refine the mean instead of unlearning a random offset.
    let mean = data::mean_target(train);
    t.insert("linear.bias", vo_io::tensors::Tensor::new(vec![6], mean.to_vec()));
    let lw = t.get("linear.weight").expect("linear.weight").clone();
    let small = lw.data.iter().map(|w| w * 0.01).collect();
    t.insert("linear.weight", vo_io::tensors::Tensor::new(lw.shape.clone(), small));
    let m = DeepVo::from_tensors(cfg.clone(), &mut t)?;
    let net = TrainNet::new(m.encoder, m.lstm, a.kappa, a.dropout);
    let shapes: Vec<usize> = net.params().iter().map(|(_, _, p)| p.len()).collect();
    let st = TrainState {
        epoch: 0,
        best_val: f64::INFINITY,
        bad_epochs: 0,
        train_loss: Vec::new(),
        val_loss: Vec::new(),
        optimizer: Optimizer::new(a.optimizer, lr, &shapes),
        rng: a.seed ^ 0x5EED,
        carry: 0,
        config: cfg,
    };
    Ok((net, st))
}

/// Running mean of the training loss, shown on the bar.
struct Progress<'a> {
    bar: &'a indicatif::ProgressBar,
    epoch: usize,
    sum: f64,
    seen: usize,
}

impl Progress<'_> {
    fn add(&mut self, loss: f64, n: usize) {
        self.sum += loss * n as f64;
        self.seen += n;
        self.bar
            .set_message(format!("epoch {} loss {:.4}", self.epoch, self.sum / self.seen as f64));
        self.bar.inc(n as u64);
    }
}

/// One epoch on independent zero-state windows.
fn epoch_on_windows(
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

/// One epoch on tracks of chained windows: a fresh cut every epoch (new first frames), tracks
/// shuffled, `--batch` tracks advanced side by side, each with its own carried state.
#[allow(clippy::too_many_arguments)]
fn epoch_on_tracks(
    a: &Args,
    net: &mut TrainNet,
    opt: &mut Optimizer,
    train: &[data::Sequence],
    window: usize,
    carry: usize,
    rng: &mut SplitMix64,
    p: &mut Progress<'_>,
) -> Result<()> {
    let mut tracks = data::tracks(train, window, carry.max(window), rng.next_u64())?;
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
    Ok(())
}

/// Books an epoch's losses: the best model to `--out`, the checkpoint, the curve. True if the
/// validation loss improved.
fn record_epoch(
    a: &Args,
    st: &mut TrainState,
    net: &TrainNet,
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
        ModelDir::write(&a.out, &st.config, &net.to_tensors(), StoreAs::F32)?;
    } else {
        st.bad_epochs += 1;
    }
    let ckpt = a.out.join("checkpoint");
    ModelDir::write(&ckpt, &st.config, &net.to_tensors(), StoreAs::F32)?;
    std::fs::write(ckpt.join("train_state.json"), serde_json::to_string(&st)?)?;
    write_curve(&a.out, st, secs, seen)?;
    Ok(improved)
}

fn run(a: Args) -> Result<()> {
    let sched = Schedule::of(&a);
    tracing::info!(
        "{:?}, lr {}, {}",
        a.optimizer,
        sched.lr,
        if sched.carry == 0 {
            "independent windows".to_string()
        } else {
            format!(
                "{} epoch(s) on windows, then the state carried along {} frames",
                sched.warmup, sched.carry
            )
        }
    );
    if a.preset != Preset::Paper {
        bail!("only the paper preset is trainable (BatchNorm training is not implemented)");
    }
    let size = vo_io::frame::FrameSize::new(a.width, a.height)?;
    let (lo, hi) = parse_len(&a.seq_len)?;
    let spec = SubsequenceSpec {
        min_len: lo,
        max_len: hi,
        stride: a.stride,
    };
    spec.validate()?;
    let bar = indicatif::ProgressBar::new(0).with_style(
        indicatif::ProgressStyle::with_template("{msg} {bar:30} {pos}/{len} {per_sec} eta {eta}").expect("template"),
    );
    bar.set_message("decoding");
    let mut train = data::load(&a.train, size, &|| bar.inc(1))?;
    let mut val = data::load(&a.val, size, &|| bar.inc(1))?;
    let px = size.pixels();
    let (mut net, mut st) = if a.resume {
        resumed(&a)?
    } else {
        fresh(&a, sched.lr, &train, px)?
    };
    data::normalise(&mut train, px, st.config.mean, st.config.std);
    data::normalise(&mut val, px, st.config.mean, st.config.std);
    let train_s = data::samples(&train, spec, a.seed)?;
    let val_s = data::samples(&val, spec, a.seed + 1)?;
    let longest = val.iter().map(|s| s.frames.len()).max().unwrap_or(0).max(hi);
    let val_tracks = data::tracks(&val, hi, longest, a.seed + 1)?;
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
            epoch_on_windows(&a, &mut net, &mut st.optimizer, &train_s, &mut rng, &mut p);
        } else {
            epoch_on_tracks(&a, &mut net, &mut st.optimizer, &train, hi, carry, &mut rng, &mut p)?;
        }
        let (train_loss, seen) = (p.sum / p.seen as f64, p.seen);
        let val_loss = if carry == 0 {
            trainer::evaluate(&net, &val_s, a.threads)
        } else {
            trainer::evaluate_tracks(&net, &val_tracks, a.threads)
        };
        st.rng = rng.next_u64();
        rng = SplitMix64::new(st.rng);
        let secs = t0.elapsed().as_secs_f64();
        let improved = record_epoch(&a, &mut st, &net, [train_loss, val_loss], secs, seen)?;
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

fn write_curve(out: &Path, st: &TrainState, secs: f64, n: usize) -> Result<()> {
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

/// Copies convolution weights from a file by name (`theirs=ours` pairs map names).
fn init_cnn(t: &mut vo_io::tensors::TensorMap, file: &Path, map: &[String]) -> Result<()> {
    let src = read_safetensors(file)?;
    let mut pairs: Vec<(String, String)> = map
        .iter()
        .map(|m| {
            let (a, b) = m.split_once('=').unwrap_or((m, m));
            (a.to_string(), b.to_string())
        })
        .collect();
    if pairs.is_empty() {
        pairs = src
            .names()
            .filter(|n| n.starts_with("conv"))
            .map(|n| (n.to_string(), n.to_string()))
            .collect();
    }
    let mut copied = 0;
    for (theirs, ours) in pairs {
        let s = src
            .get(&theirs)
            .with_context(|| format!("{}: no tensor {theirs:?}", file.display()))?;
        let d = t
            .get(&ours)
            .with_context(|| format!("the model has no tensor {ours:?}"))?;
        if s.shape != d.shape {
            bail!(
                "{}: tensor {theirs:?} has shape {:?}, {ours:?} needs {:?}",
                file.display(),
                s.shape,
                d.shape
            );
        }
        t.insert(ours, s.clone());
        copied += 1;
    }
    tracing::info!("initialised {copied} convolution tensors from {}", file.display());
    Ok(())
}
