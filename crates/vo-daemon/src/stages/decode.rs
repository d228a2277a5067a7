//! Decode: watches the camera directories and publishes each complete image, in capture
//! order, as one normalised CHW frame decoded straight into the loaned sample. Cameras take
//! turns, one file each, so a camera that floods its folder cannot starve another.

use super::queued::QueuedError;
use super::watch::{Next, Watcher};
use super::{CONNECT_TIMEOUT, send_marker};
use crate::contract::{ErrorKind, FrameHeader, Kind, Link, Names, Stage, now_ns, put_text};
use crate::durable::{ResumePoint, StateDir};
use crate::link::{Node, Output};
use crate::stage_cli::DecodeArgs;
use anyhow::{Context, Result, anyhow, bail};
use std::path::Path;
use std::time::{Duration, Instant};
use vo_io::frame::{FrameDecoder, FrameSize};
use vo_io::model::ModelDir;

const PRODUCER: &str = crate::impls::DecodeImpl::NAME;

/// One camera's watcher and where its stream stands.
struct Feed {
    camera: u32,
    watcher: Watcher,
    state: StateDir,
    next_frame: u64,
}

/// Reads the resume point the daemon wrote (none: a fresh stream).
pub fn read_resume(state: &StateDir) -> Result<ResumePoint> {
    match std::fs::read(state.resume()) {
        Ok(b) => {
            serde_json::from_slice(&b).with_context(|| format!("{} is not a resume point", state.resume().display()))
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(ResumePoint::default()),
        Err(e) => Err(e).with_context(|| format!("cannot read {}", state.resume().display())),
    }
}

fn mtime_ns(meta: &std::fs::Metadata) -> u64 {
    meta.modified()
        .ok()
        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        .map_or(0, |d| d.as_nanos() as u64)
}

/// The shared state of the loop: the link, the decoder, the stream id.
struct Decode<'a> {
    out: Output<f32>,
    decoder: FrameDecoder,
    size: FrameSize,
    sequence: u64,
    args: &'a DecodeArgs,
}

pub fn run(node: &Node, names: &Names, args: &DecodeArgs) -> Result<()> {
    if args.camera_dirs.len() != args.state_dirs.len() {
        bail!(
            "{} --camera-dir but {} --state-dir: one state folder per camera",
            args.camera_dirs.len(),
            args.state_dirs.len()
        );
    }
    let config = ModelDir::read_config(&args.model)?;
    let size = config.frame_size()?;
    let decoder = vo_engine::model::decoder(&config)?;
    let mut feeds = Vec::new();
    for (i, (dir, state)) in args.camera_dirs.iter().zip(&args.state_dirs).enumerate() {
        let state = StateDir { path: state.clone() };
        let r = read_resume(&state)?;
        let settle = Duration::from_millis(args.settle_ms);
        let watcher = Watcher::new(
            dir,
            settle,
            Duration::from_millis(args.retry_ms),
            r.after.clone(),
            r.done_at_ns,
        )
        .with_context(|| format!("cannot watch {}", dir.display()))?;
        std::fs::create_dir_all(state.frames())
            .with_context(|| format!("cannot create {}", state.frames().display()))?;
        feeds.push((
            Feed {
                camera: i as u32,
                watcher,
                state,
                next_frame: r.next_frame,
            },
            r.context,
        ));
    }
    let out = Output::<f32>::open(node, names, Link::Frames, size.frame_len())?;
    out.wait_ready(node, CONNECT_TIMEOUT)?;
    let mut d = Decode {
        out,
        decoder,
        size,
        sequence: args.sequence,
        args,
    };
    for (feed, context) in &feeds {
        if let Some(ctx) = context {
            d.send_context(feed, *ctx)?;
        }
        tracing::info!(
            "decode: watching {} ({size}) from frame {}",
            feed.watcher.dir.display(),
            feed.next_frame
        );
    }
    let mut feeds: Vec<Feed> = feeds.into_iter().map(|(f, _)| f).collect();
    let why = d.stream(node, &mut feeds)?;
    let left: usize = feeds.iter().map(|f| f.watcher.left()).sum();
    let hdr = FrameHeader {
        sequence: d.sequence,
        kind: Kind::End as u32,
        backlog: left as u32,
        ..Default::default()
    };
    send_marker(&d.out, hdr)?;
    tracing::info!("decode: end of stream ({why}); {left} file(s) left waiting");
    super::linger(&d.out);
    Ok(())
}

impl Decode<'_> {
    fn stop_requested(&self, node: &Node) -> bool {
        node.wait(Duration::ZERO).is_err() || self.args.stop_file.as_deref().is_some_and(Path::exists)
    }

    /// Takes files until a drain is asked for or the cameras are idle; says which.
    ///
    /// One file per camera per turn, and every folder is looked at again between turns: a
    /// camera with a backlog cannot hold back a live one for longer than one file of each.
    fn stream(&mut self, node: &Node, feeds: &mut [Feed]) -> Result<&'static str> {
        let idle = self.args.exit_after_idle_ms.map(Duration::from_millis);
        feeds.iter_mut().for_each(|f| f.watcher.wake());
        let mut took = false;
        loop {
            // Wait only when the last turn found nothing to take.
            let wait = if took {
                Duration::ZERO
            } else {
                Duration::from_millis(15)
            };
            if node.wait(wait).is_err() || self.stop_requested(node) {
                return Ok("drain requested");
            }
            for f in feeds.iter_mut() {
                f.watcher
                    .poll()
                    .with_context(|| format!("cannot list {}", f.watcher.dir.display()))?;
            }
            if let Some(idle) = idle
                && feeds
                    .iter()
                    .all(|f| f.watcher.waiting() == 0 && f.watcher.idle_for() >= idle)
            {
                return Ok("idle");
            }
            took = false;
            for f in feeds.iter_mut() {
                if let Some(next) = f.watcher.next_entry() {
                    self.handle(f, next)?;
                    took = true;
                }
            }
        }
    }

    fn header(&self, feed: &Feed, name: &str) -> FrameHeader {
        let mut hdr = FrameHeader {
            sequence: self.sequence,
            frame: feed.next_frame,
            camera: feed.camera,
            arrival_ns: now_ns(),
            ..Default::default()
        };
        put_text(&mut hdr.name, name);
        hdr
    }

    fn handle(&mut self, feed: &mut Feed, next: Next) -> Result<()> {
        match next {
            Next::Refused { name, kind, why } => {
                tracing::warn!("decode: {name}: {why}");
                self.report(
                    feed,
                    &name,
                    kind,
                    &format!("{}: {why}", feed.watcher.dir.join(&name).display()),
                )
            }
            Next::Frame { name, meta, backlog } => self.frame(feed, name, meta, backlog),
        }
    }

    /// One error record for `name`; it takes a frame index like a frame.
    fn report(&mut self, feed: &mut Feed, name: &str, kind: ErrorKind, error: &str) -> Result<()> {
        let mut hdr = self.header(feed, name);
        hdr.kind = Kind::Error as u32;
        hdr.error_kind = kind as u32;
        hdr.stamp(Stage::Decode, PRODUCER, 0);
        put_text(&mut hdr.error, error);
        feed.next_frame += 1;
        feed.watcher.taken(name);
        send_marker(&self.out, hdr)
    }

    fn frame(&mut self, feed: &mut Feed, name: String, meta: std::fs::Metadata, backlog: usize) -> Result<()> {
        let path = feed.watcher.dir.join(&name);
        let t0 = Instant::now();
        let mut hdr = self.header(feed, &name);
        hdr.capture_ns = mtime_ns(&meta);
        hdr.backlog = backlog as u32;
        let bytes = match super::queued::read(&path, super::queued::MAX_FILE_BYTES) {
            Ok(b) => b,
            Err(e @ QueuedError::Gone(_)) => return self.report(feed, &name, ErrorKind::Vanished, &e.to_string()),
            Err(e @ (QueuedError::NotRegular(_) | QueuedError::TooLarge(..))) => {
                return self.report(feed, &name, ErrorKind::Skipped, &e.to_string());
            }
            Err(e @ QueuedError::Io(..)) => {
                feed.watcher.read_failed(&name, &meta, e.to_string());
                return Ok(());
            }
        };
        if let Some(why) = bytes.strip_prefix(super::queued::REFUSED) {
            let why = format!("{}: {}", path.display(), String::from_utf8_lossy(why));
            return self.report(feed, &name, ErrorKind::Unreadable, &why);
        }
        let mut sample = self
            .out
            .publisher
            .loan_slice(self.size.frame_len())
            .map_err(|e| anyhow!("loan on frames: {e:?}"))?;
        if let Err(e) = self.decoder.decode_bytes(&path, &bytes, sample.payload_mut()) {
            drop(sample);
            tracing::debug!("decode: {e}; read again if it changes");
            feed.watcher.read_failed(&name, &meta, e.to_string());
            return Ok(());
        }
        // The copy comes first: once the frame is on its way it may become the context of a
        // restart, and the camera may delete the file as soon as it is posed.
        let copy = feed.state.frame_copy(feed.next_frame);
        crate::runtime::write_atomic(&copy, &bytes)
            .with_context(|| format!("cannot keep a copy of {}", path.display()))?;
        hdr.shape = [3, self.size.height as u32, self.size.width as u32, 0];
        hdr.stamp(Stage::Decode, PRODUCER, t0.elapsed().as_nanos() as u64);
        *sample.user_header_mut() = hdr;
        sample.send().map_err(|e| anyhow!("send on frames: {e:?}"))?;
        self.out.notify();
        feed.next_frame += 1;
        feed.watcher.taken(&name);
        Ok(())
    }

    /// On resume: the last frame posed, from its copy, so that the CNN pairs the next one.
    fn send_context(&mut self, feed: &Feed, frame: u64) -> Result<()> {
        let copy = feed.state.frame_copy(frame);
        let bytes = std::fs::read(&copy).with_context(|| format!("cannot read {} to resume", copy.display()))?;
        let mut sample = self
            .out
            .publisher
            .loan_slice(self.size.frame_len())
            .map_err(|e| anyhow!("loan on frames: {e:?}"))?;
        self.decoder
            .decode_bytes(&copy, &bytes, sample.payload_mut())
            .with_context(|| format!("cannot decode {} to resume", copy.display()))?;
        let mut hdr = self.header(feed, "");
        hdr.frame = frame;
        hdr.kind = Kind::Context as u32;
        hdr.shape = [3, self.size.height as u32, self.size.width as u32, 0];
        hdr.stamp(Stage::Decode, PRODUCER, 0);
        *sample.user_header_mut() = hdr;
        sample.send().map_err(|e| anyhow!("send on frames: {e:?}"))?;
        self.out.notify();
        Ok(())
    }
}
