//! The three stage processes. Each is a loop: take a sample from its input link, compute,
//! write the result straight into a sample loaned from its output link, send, wake the next
//! stage.

pub mod cnn;
pub mod decode;
pub mod lstm;
pub mod queued;
pub mod watch;

use crate::contract::{FrameHeader, Kind, Names};
use crate::link::{Ipc, Output};
use crate::stage_cli::{StageArgs, StageCli};
use anyhow::{Result, anyhow};
use iceoryx2::prelude::ZeroCopySend;
use std::ffi::OsString;
use std::fmt::Debug;
use std::time::{Duration, Instant};

/// How long a link waits for its subscriber at start: the next stage may be loading a large
/// model. (A stage never outlives its daemon, so this bounds nothing else.)
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(600);

/// Parses `args` (program name first) and runs the stage; returns the exit code.
pub fn main<I, T>(args: I) -> i32
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    vo_io::logging::init();
    let cli = <StageCli as clap::Parser>::parse_from(args);
    match run(&cli) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("vo-stage {}: error: {e:#}", cli.stage());
            1
        }
    }
}

/// Runs the stage `cli` describes.
pub fn run(cli: &StageCli) -> Result<()> {
    let ipc = Ipc {
        root: cli.ipc_root.clone(),
    };
    let names = Names::new(&cli.id);
    let stage = cli.stage();
    crate::termination::defer_while_setting_up();
    // Decode reacts to SIGTERM/SIGINT by draining; the others end with the stream.
    let node = ipc.node(
        &format!("{stage}-{}", cli.id),
        matches!(cli.stage, StageArgs::Decode(_)),
    )?;
    match &cli.stage {
        StageArgs::Decode(a) => decode::run(&node, &names, a),
        StageArgs::Cnn(a) => cnn::run(&node, &names, a),
        StageArgs::Lstm(a) => lstm::run(&node, &names, a),
    }
}

/// Sends `hdr` with an empty payload (errors, end of stream, a first frame).
pub fn send_marker<T: Debug + ZeroCopySend + Default + Copy + 'static>(
    out: &Output<T>,
    hdr: FrameHeader,
) -> Result<()> {
    let mut s = out
        .publisher
        .loan_slice(0)
        .map_err(|e| anyhow!("loan on {}: {e:?}", out.link))?;
    *s.user_header_mut() = hdr;
    s.send().map_err(|e| anyhow!("send on {}: {e:?}", out.link))?;
    out.notify();
    Ok(())
}

/// Passes an error or the end of the stream downstream; true at the end (after lingering).
pub fn pass_on<T: Debug + ZeroCopySend + Default + Copy + 'static>(
    out: &Output<T>,
    hdr: FrameHeader,
    kind: Kind,
) -> Result<bool> {
    send_marker(out, hdr)?;
    if kind == Kind::End {
        linger(out);
        return Ok(true);
    }
    Ok(false)
}

/// After the end of stream: keep the samples alive until the subscriber has gone.
pub fn linger<T: Debug + ZeroCopySend + 'static>(out: &Output<T>) {
    use iceoryx2::service::port_factory::PortFactory as _;
    let start = Instant::now();
    while out.service.dynamic_config().number_of_subscribers() > 0 && start.elapsed() < Duration::from_secs(30) {
        std::thread::sleep(Duration::from_millis(10));
    }
}
