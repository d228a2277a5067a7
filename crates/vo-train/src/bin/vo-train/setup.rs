//! A run's starting point: a fresh network or the checkpoint of an earlier run.

use anyhow::{Context, Result, bail};
use std::path::Path;
use vo_engine::DeepVo;
use vo_io::model::{ModelConfig, Preset};
use vo_io::tensors::read_safetensors;
use vo_train::data;
use vo_train::net::TrainNet;
use vo_train::optim::Optimizer;

use crate::args::Args;

#[derive(serde::Serialize, serde::Deserialize)]
pub(crate) struct TrainState {
    pub(crate) epoch: usize,
    pub(crate) best_val: f64,
    pub(crate) bad_epochs: usize,
    pub(crate) train_loss: Vec<f64>,
    pub(crate) val_loss: Vec<f64>,
    pub(crate) optimizer: Optimizer,
    pub(crate) rng: u64,
    pub(crate) config: ModelConfig,
    /// --carry of the run that wrote this state: validation losses of the two modes measure
    /// different things (windows vs whole streams), so a change restarts the best-model search.
    #[serde(default)]
    pub(crate) carry: usize,
}

pub(crate) fn channels(a: &Args) -> Result<Option<[usize; 9]>> {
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
pub(crate) fn resumed(a: &Args) -> Result<(TrainNet, TrainState)> {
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
pub(crate) fn fresh(a: &Args, lr: f32, train: &[data::Sequence], px: usize) -> Result<(TrainNet, TrainState)> {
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

/// Copies convolution weights from a file by name (`theirs=ours` pairs map names).
pub(crate) fn init_cnn(t: &mut vo_io::tensors::TensorMap, file: &Path, map: &[String]) -> Result<()> {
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
