//! `vo-model`: create and inspect DeepVO model directories (config.json + model.safetensors).

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use vo_engine::DeepVo;
use vo_engine::import::{DEEPVO_PYTORCH_MEAN, DEEPVO_PYTORCH_STD, ImportOptions, config_for, drop_batchnorm_counters};
use vo_io::model::{ModelConfig, ModelDir, Preset};
use vo_io::tensors::StoreAs;

#[derive(Parser, Debug)]
#[command(version, about = "Create or inspect DeepVO model directories")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Write a freshly initialised model (He-uniform convs, PyTorch LSTM init, forget bias 1).
    Init {
        #[arg(long)]
        out: PathBuf,
        /// paper | deepvo-pytorch
        #[arg(long, default_value = "paper")]
        preset: Preset,
        #[arg(long, default_value_t = 184)]
        height: usize,
        #[arg(long, default_value_t = 608)]
        width: usize,
        #[arg(long, default_value_t = 1000)]
        hidden: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Store weights as f16 (half the size; converted back to f32 at load).
        #[arg(long)]
        f16: bool,
        /// Random BatchNorm statistics instead of PyTorch's defaults (for cross-checks).
        #[arg(long)]
        perturb_batchnorm: bool,
    },
    /// Load a model directory, validate every tensor, print its shape summary.
    Info { dir: PathBuf },
    /// Convert a PyTorch checkpoint (torch.save: the zip archive of PyTorch ≥ 1.6 or the legacy
    /// pickle of 0.4-1.5) of a DeepVO state dict into a model directory. Nothing in the file is
    /// executed. Hidden size, layers and channels come from the tensors; the frame size and the
    /// normalisation the network was trained with from the flags (defaults: DeepVO-pytorch's).
    Import {
        /// The checkpoint (a state dict; nested under `state_dict`/`model_state_dict`/`model`
        /// and a DataParallel `module.` prefix are handled).
        #[arg(long)]
        pth: PathBuf,
        /// The model directory to write (config.json + model.safetensors).
        #[arg(long)]
        out: PathBuf,
        /// Frame height the network was trained at (DeepVO-pytorch: 184).
        #[arg(long, default_value_t = 184)]
        height: usize,
        /// Frame width the network was trained at (DeepVO-pytorch: 608).
        #[arg(long, default_value_t = 608)]
        width: usize,
        /// paper | deepvo-pytorch (default: from the tensors)
        #[arg(long)]
        preset: Option<Preset>,
        /// Per-channel mean and std of `(p/255 - mean) / std`, R,G,B. Default: DeepVO-pytorch's
        /// params.py, whose `p/255 - 0.5` then `(x - img_means) / img_stds` is mean = 0.5 +
        /// img_means (0.6901,0.6517,0.6066), std = img_stds (0.2611,0.2573,0.2516).
        #[arg(long, value_parser = rgb)]
        mean: Option<[f32; 3]>,
        /// See `--mean`.
        #[arg(long, value_parser = rgb)]
        std: Option<[f32; 3]>,
    },
}

/// `R,G,B` as three floats.
fn rgb(s: &str) -> std::result::Result<[f32; 3], String> {
    let v: Vec<f32> = s
        .split(',')
        .map(|x| x.trim().parse::<f32>().map_err(|e| format!("{x:?}: {e}")))
        .collect::<std::result::Result<_, _>>()?;
    v.try_into()
        .map_err(|v: Vec<f32>| format!("three values R,G,B expected, {} given", v.len()))
}

fn main() -> Result<()> {
    vo_io::logging::init();
    match Cli::parse().cmd {
        Cmd::Init {
            out,
            preset,
            height,
            width,
            hidden,
            seed,
            f16,
            perturb_batchnorm,
        } => {
            let cfg = ModelConfig::new(preset, height, width, hidden);
            cfg.frame_size()?;
            let t = DeepVo::init_tensors(&cfg, seed, perturb_batchnorm);
            ModelDir::write(&out, &cfg, &t, if f16 { StoreAs::F16 } else { StoreAs::F32 })?;
            let params: usize = t.names().map(|n| t.get(n).map_or(0, |x| x.data.len())).sum();
            println!(
                "wrote {} ({} tensors, {:.1} M parameters)",
                out.display(),
                t.len(),
                params as f64 / 1e6
            );
        }
        Cmd::Import {
            pth,
            out,
            height,
            width,
            preset,
            mean,
            std,
        } => {
            let opts = ImportOptions {
                height,
                width,
                preset,
                mean: mean.unwrap_or(DEEPVO_PYTORCH_MEAN),
                std: std.unwrap_or(DEEPVO_PYTORCH_STD),
            };
            import(&pth, &out, &opts)?
        }
        Cmd::Info { dir } => {
            let m = DeepVo::load(&dir)?;
            println!("{}", serde_json::to_string_pretty(&m.config)?);
            println!(
                "encoder input 6 x {} x {}, feature {}, LSTM {} x {}",
                m.config.height,
                m.config.width,
                m.encoder.feature_len(),
                m.config.layers,
                m.config.hidden
            );
        }
    }
    Ok(())
}

fn import(pth: &std::path::Path, out: &std::path::Path, opts: &ImportOptions) -> Result<()> {
    let bytes = std::fs::read(pth).with_context(|| format!("cannot read {}", pth.display()))?;
    let mut ck = vo_torch::parse(&bytes, pth).with_context(|| format!("{}", pth.display()))?;
    drop_batchnorm_counters(&mut ck.tensors);
    drop(bytes);
    let mut cfg = config_for(&ck.tensors, opts).with_context(|| {
        format!(
            "{}: not a DeepVO model at {} x {}",
            pth.display(),
            opts.width,
            opts.height
        )
    })?;
    cfg.notes.insert("imported_from".into(), pth.display().to_string());
    ModelDir::write(out, &cfg, &ck.tensors, StoreAs::F32)?;
    println!(
        "imported {} ({:?} layout{}{}, {} tensors, preset {:?}, hidden {}) into {}",
        pth.display(),
        ck.format,
        ck.nested_in.map(|k| format!(", under `{k}`")).unwrap_or_default(),
        if ck.stripped_prefix {
            ", `module.` prefix removed"
        } else {
            ""
        },
        ck.tensors.len(),
        cfg.preset,
        cfg.hidden,
        out.display()
    );
    Ok(())
}
