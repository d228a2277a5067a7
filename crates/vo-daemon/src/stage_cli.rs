//! The command line of one pipeline stage process: the `vo-stage` binary, and `vo-daemon
//! stage` (the same, so that `cargo run -p vo-daemon` alone gives a working pipeline even when
//! `vo-stage` was not built). See [`crate::contract`] for what an implementation must read and
//! write.

use crate::contract::Names;
use crate::link;
use crate::stages;
use anyhow::Result;
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::time::Duration;

#[derive(Parser, Debug)]
#[command(version, about = "One DeepVO pipeline stage (decode, cnn or lstm) over iceoryx2")]
struct Cli {
    /// Daemon id: services live under deepvo/<id>/.
    #[arg(long)]
    id: String,
    #[command(subcommand)]
    stage: Stage,
}

#[derive(Subcommand, Debug)]
enum Stage {
    /// Watch a camera directory, decode complete images into shared memory.
    Decode {
        #[arg(long)]
        camera_dir: PathBuf,
        #[arg(long)]
        model: PathBuf,
        /// Stream id written into every header.
        #[arg(long, default_value_t = 0)]
        sequence: u64,
        /// A file is complete once its size has not changed for this long (ms); files renamed
        /// into place are complete at once after this wait.
        #[arg(long, default_value_t = 100)]
        settle_ms: u64,
        /// Continue a stream: JSON `{next_frame, done: [names], context}` (written by vo-daemon).
        #[arg(long)]
        resume: Option<PathBuf>,
        /// End the stream at the next frame boundary once this file exists.
        #[arg(long)]
        stop_file: Option<PathBuf>,
    },
    /// Pair frames and run the encoder.
    Cnn {
        #[arg(long)]
        model: PathBuf,
        #[arg(long, default_value_t = 2)]
        threads: usize,
    },
    /// Run the stateful LSTM and integrate poses.
    Lstm {
        #[arg(long)]
        model: PathBuf,
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Persist the state after every frame here (for restarts).
        #[arg(long)]
        state_dir: Option<PathBuf>,
        /// Start from the state saved after this frame.
        #[arg(long)]
        resume_frame: Option<u64>,
        /// Most frames computed together while decode reports files waiting behind them.
        #[arg(long, default_value_t = crate::contract::MAX_BATCH as u32, value_parser = clap::value_parser!(u32).range(1..=64))]
        max_batch: u32,
    },
}

/// Parses `args` (program name first) and runs the stage; returns the exit code.
pub fn main<I, T>(args: I) -> i32
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    vo_io::logging::init();
    let cli = Cli::parse_from(args);
    let names = Names::new(&cli.id);
    let res: Result<()> = (|| match cli.stage {
        Stage::Decode {
            camera_dir,
            model,
            sequence,
            settle_ms,
            resume,
            stop_file,
        } => {
            let resume = match resume {
                Some(p) => Some(
                    serde_json::from_slice(&std::fs::read(&p)?).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?,
                ),
                None => None,
            };
            // Decode reacts to SIGTERM/SIGINT by draining; the others end with the stream.
            let node = link::node(&format!("decode-{}", cli.id), true)?;
            stages::run_decode(
                &node,
                &names,
                stages::DecodeOptions {
                    sequence,
                    camera: &camera_dir,
                    model: &model,
                    settle: Duration::from_millis(settle_ms),
                    resume,
                    stop_file: stop_file.as_deref(),
                },
            )
        }
        Stage::Cnn { model, threads } => {
            let node = link::node(&format!("cnn-{}", cli.id), false)?;
            stages::run_cnn(&node, &names, &model, threads)
        }
        Stage::Lstm {
            model,
            threads,
            state_dir,
            resume_frame,
            max_batch,
        } => {
            let node = link::node(&format!("lstm-{}", cli.id), false)?;
            let state_dir = state_dir.as_deref();
            stages::run_lstm(
                &node,
                &names,
                &model,
                threads,
                state_dir,
                resume_frame,
                max_batch as usize,
            )
        }
    })();
    match res {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("vo-stage: error: {e:#}");
            1
        }
    }
}
