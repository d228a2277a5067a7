//! The three stage processes. Each is a loop: take a sample from its input link, compute, write
//! the result straight into a sample loaned from its output link, send, wake the next stage.

use crate::contract::{
    FEATURES, FRAMES, FrameHeader, Kind, Names, POSES, PoseMsg, STAGE_CNN, STAGE_DECODE, STAGE_LSTM, now_ns, put_text,
};
use crate::link::{Input, Node, Output};
use anyhow::{Context, Result, anyhow};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use vo_engine::DeepVo;
use vo_io::Se3;
use vo_io::dataset::{is_image_name, natural_cmp};
use vo_io::geometry::PoseVector;
use vo_io::model::ModelDir;

/// How long a link waits for its subscriber at start.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(60);

/// Sends `hdr` with an empty payload (errors and end of stream).
fn send_marker<T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + Default + Copy + 'static>(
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
fn pass_on<T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + Default + Copy + 'static>(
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
fn linger<T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static>(out: &Output<T>) {
    use iceoryx2::service::port_factory::PortFactory as _;
    let start = Instant::now();
    while out.service.dynamic_config().number_of_subscribers() > 0 && start.elapsed() < Duration::from_secs(30) {
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn producer(name: &str) -> [u8; 32] {
    let mut p = [0u8; 32];
    put_text(&mut p, &format!("{name}/{}", env!("CARGO_PKG_VERSION")));
    p
}

/// A file in the camera directory waiting to be complete.
struct Pending {
    size: u64,
    /// Last change of size.
    since: Instant,
    /// When the file was first seen incomplete (for [`HOLD_BACK`]).
    first_seen: Instant,
    /// The directory listing that last saw the file (see `listing` in `run_decode`).
    seen: u64,
}

/// Longest time a file that is still being written holds back the files named after it.
/// Capture order is name order, so a frame renamed into place must not overtake an earlier one
/// still being written in place; a file that keeps changing longer than this stops blocking.
const HOLD_BACK: Duration = Duration::from_secs(10);

fn mtime_ns(meta: &std::fs::Metadata) -> u64 {
    meta.modified()
        .ok()
        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        .map_or(0, |d| d.as_nanos() as u64)
}

/// Where a restarted daemon continues: files already done, the next frame index, and the
/// last good file, which primes the CNN's pairing.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct Resume {
    pub next_frame: u64,
    pub done: Vec<String>,
    pub context: Option<String>,
}

/// Decode: watches `camera` and publishes each complete image, in natural-sort order of the
/// names that became complete together, as one normalised CHW frame.
/// What the decode stage watches and how.
pub struct DecodeOptions<'a> {
    pub sequence: u64,
    pub camera: &'a Path,
    pub model: &'a Path,
    /// A file is complete once its size has been stable this long.
    pub settle: Duration,
    pub resume: Option<Resume>,
    /// End the stream at the next frame boundary once this file exists.
    pub stop_file: Option<&'a Path>,
}

pub fn run_decode(node: &Node, names: &Names, opt: DecodeOptions<'_>) -> Result<()> {
    let DecodeOptions {
        sequence,
        camera,
        model,
        settle,
        resume,
        stop_file,
    } = opt;
    let stop_requested = || stop_file.is_some_and(Path::exists);
    let md = ModelDir::read(model)?;
    let size = md.config.frame_size()?;
    drop(md.tensors);
    let mut decoder = vo_io::frame::FrameDecoder::new(size, md.config.normalization()?);
    let out = Output::<f32>::open(node, names, FRAMES, size.frame_len())?;
    out.wait_ready(node, CONNECT_TIMEOUT)?;
    tracing::info!("decode: watching {} ({size})", camera.display());
    let camera_root = std::fs::canonicalize(camera).with_context(|| format!("cannot resolve {}", camera.display()))?;
    // Names already handled, each with the number of the listing that last saw it.
    let mut done: HashMap<String, u64> = HashMap::new();
    let mut pending: HashMap<String, Pending> = HashMap::new();
    let mut frame = 0u64;
    if let Some(r) = resume {
        frame = r.next_frame;
        done.extend(r.done.into_iter().map(|n| (n, 0)));
        if let Some(ctx) = r.context {
            let path = camera.join(&ctx);
            let mut sample = out
                .publisher
                .loan_slice(size.frame_len())
                .map_err(|e| anyhow!("loan on frames: {e:?}"))?;
            decoder
                .decode_file(&path, sample.payload_mut())
                .with_context(|| format!("cannot re-read {} to resume", path.display()))?;
            let mut hdr = FrameHeader {
                sequence,
                frame: r.next_frame.saturating_sub(1),
                kind: Kind::Context as u32,
                shape: [3, size.height as u32, size.width as u32, 0],
                producer: producer("decode"),
                ..Default::default()
            };
            put_text(&mut hdr.name, &ctx);
            *sample.user_header_mut() = hdr;
            sample.send().map_err(|e| anyhow!("send on frames: {e:?}"))?;
            out.notify();
        }
        tracing::info!("decode: resuming at frame {frame} ({} files done)", done.len());
    }
    let mut stopping = false;
    // The directory is listed again only when its mtime moved (a file was created, renamed or
    // removed), while files wait to settle, or every 500 ms (file systems with coarse mtimes):
    // a camera directory of 100 000 files is not re-read every 15 ms.
    let mut listed: Option<(std::time::SystemTime, Instant)> = None;
    let mut listing = 0u64;
    while !stopping {
        if node.wait(Duration::from_millis(15)).is_err() || stop_requested() {
            stopping = true; // drain what is complete, then end the stream
        }
        let dir_mtime = std::fs::metadata(camera).and_then(|m| m.modified()).ok();
        let unchanged = matches!((listed, dir_mtime), (Some((m, t)), Some(now))
            if m == now && t.elapsed() < Duration::from_millis(500));
        if unchanged && pending.is_empty() && !stopping {
            continue;
        }
        listed = dir_mtime.map(|m| (m, Instant::now()));
        listing += 1;
        let mut ready = Vec::new();
        // The first file (in name order) that is still incomplete: nothing after it is sent.
        let mut hold_from: Option<String> = None;
        let entries = std::fs::read_dir(camera).with_context(|| format!("cannot list {}", camera.display()))?;
        let mut refused: Vec<(String, String)> = Vec::new();
        for e in entries.flatten() {
            let raw = e.file_name();
            let Some(name) = raw.to_str().map(str::to_owned) else {
                let lossy = raw.to_string_lossy().into_owned();
                if done.insert(format!("\0{lossy}"), listing).is_none() {
                    refused.push((lossy, "file name is not valid UTF-8: skipped".into()));
                }
                continue;
            };
            if !is_image_name(&name) {
                continue;
            }
            if let Some(seen) = done.get_mut(&name) {
                *seen = listing;
                continue;
            }
            let Ok(link) = std::fs::symlink_metadata(e.path()) else {
                continue; // gone already; nothing to report for a file never seen complete
            };
            if link.file_type().is_symlink() {
                let why = match std::fs::canonicalize(e.path()) {
                    Ok(t) if t.starts_with(&camera_root) => None,
                    Ok(t) => Some(format!(
                        "symbolic link to {} outside the camera directory: refused",
                        t.display()
                    )),
                    Err(err) => Some(format!("symbolic link that cannot be followed ({err}): refused")),
                };
                if let Some(why) = why {
                    done.insert(name.clone(), listing);
                    refused.push((name, why));
                    continue;
                }
            }
            let Ok(meta) = std::fs::metadata(e.path()) else {
                continue;
            };
            if !meta.is_file() {
                continue;
            }
            let p = pending.entry(name.clone()).or_insert(Pending {
                size: meta.len(),
                since: Instant::now(),
                first_seen: Instant::now(),
                seen: listing,
            });
            p.seen = listing;
            let settled = p.size == meta.len() && p.since.elapsed() >= settle;
            if p.size != meta.len() {
                (p.size, p.since) = (meta.len(), Instant::now());
            }
            if settled {
                ready.push((name, meta));
            } else if p.first_seen.elapsed() < HOLD_BACK
                && hold_from
                    .as_ref()
                    .is_none_or(|h: &String| natural_cmp(&name, h).is_lt())
            {
                hold_from = Some(name);
            }
        }
        // Names this listing did not see are gone from the directory: forgetting them keeps
        // decode's memory flat over days when old files are removed (a ring buffer).
        done.retain(|_, seen| *seen == listing);
        pending.retain(|_, p| p.seen == listing);
        refused.sort_by(|a, b| natural_cmp(&a.0, &b.0));
        for (name, why) in refused {
            tracing::warn!("decode: {name}: {why}");
            let mut hdr = FrameHeader {
                sequence,
                frame,
                arrival_ns: now_ns(),
                kind: Kind::Error as u32,
                producer: producer("decode"),
                ..Default::default()
            };
            put_text(&mut hdr.name, &name);
            put_text(&mut hdr.error, &format!("{}: {why}", camera.join(&name).display()));
            frame += 1;
            send_marker(&out, hdr)?;
        }
        ready.sort_by(|a, b| natural_cmp(&a.0, &b.0));
        if let Some(h) = &hold_from {
            ready.retain(|(name, _)| natural_cmp(name, h).is_lt());
        }
        let listed_ready = ready.len();
        for (taken, (name, meta)) in ready.into_iter().enumerate() {
            // A drain (shutdown, swap) ends the stream at the next frame boundary; files not
            // taken yet stay in the camera directory for the next run.
            if stopping || stop_requested() || node.wait(Duration::ZERO).is_err() {
                stopping = true;
                break;
            }
            let path = camera.join(&name);
            pending.remove(&name);
            done.insert(name.clone(), listing);
            let t0 = Instant::now();
            let mut hdr = FrameHeader {
                sequence,
                frame,
                capture_ns: mtime_ns(&meta),
                arrival_ns: now_ns(),
                backlog: (listed_ready - 1 - taken) as u32,
                producer: producer("decode"),
                ..Default::default()
            };
            put_text(&mut hdr.name, &name);
            let bytes = std::fs::read(&path);
            let mut sample = out
                .publisher
                .loan_slice(size.frame_len())
                .map_err(|e| anyhow!("loan on frames: {e:?}"))?;
            let res = match &bytes {
                Ok(b) => decoder.decode_bytes(&path, b, sample.payload_mut()).map(|_| ()),
                Err(e) => Err(vo_io::Error::io(&path, std::io::Error::new(e.kind(), e.to_string()))),
            };
            // A writer that paused longer than the settle time: the file changed after we read
            // it, so it was not complete yet. Wait for it again instead of reporting it.
            if res.is_err()
                && let Ok(now) = std::fs::metadata(&path)
                && (now.len() != meta.len() || now.modified().ok() != meta.modified().ok())
            {
                drop(sample);
                done.remove(&name);
                pending.insert(
                    name,
                    Pending {
                        size: now.len(),
                        since: Instant::now(),
                        first_seen: Instant::now(),
                        seen: listing,
                    },
                );
                // The files after it wait for it (see HOLD_BACK) from the next listing on.
                break;
            }
            frame += 1;
            match res {
                Ok(()) => {
                    hdr.shape = [3, size.height as u32, size.width as u32, 0];
                    hdr.stage_ns[STAGE_DECODE] = t0.elapsed().as_nanos() as u64;
                    *sample.user_header_mut() = hdr;
                    sample.send().map_err(|e| anyhow!("send on frames: {e:?}"))?;
                    out.notify();
                }
                Err(e) => {
                    drop(sample);
                    tracing::warn!("decode: {e}");
                    hdr.kind = Kind::Error as u32;
                    put_text(&mut hdr.error, &e.to_string());
                    send_marker(&out, hdr)?;
                }
            }
        }
    }
    let hdr = FrameHeader {
        sequence,
        frame,
        kind: Kind::End as u32,
        producer: producer("decode"),
        ..Default::default()
    };
    send_marker(&out, hdr)?;
    tracing::info!("decode: end of stream after {frame} files");
    linger(&out);
    Ok(())
}

/// CNN: pairs each good frame with the previous good one and publishes the conv6 feature,
/// computed straight into the loaned sample. The first good frame yields an empty feature
/// (there is no pair yet). A bad frame is passed on as an error and does not break the
/// pairing: the next good frame pairs with the last good one.
pub fn run_cnn(node: &Node, names: &Names, model: &Path, threads: usize) -> Result<()> {
    let m = DeepVo::load(model)?;
    let mut input = Input::<f32>::open(node, names, FRAMES)?;
    let out = Output::<f32>::open(node, names, FEATURES, m.encoder.feature_len())?;
    out.wait_ready(node, CONNECT_TIMEOUT)?;
    let frame_len = m.encoder.input_len() / 2;
    let mut prev: Option<Vec<f32>> = None;
    let mut pair = vec![0.0f32; m.encoder.input_len()];
    let mut scratch = m.encoder.scratch();
    loop {
        let Some(sample) = input.next(Duration::from_millis(100))? else {
            continue;
        };
        let mut hdr = *sample.user_header();
        hdr.producer = producer("cnn-faer");
        match hdr.kind() {
            Some(Kind::Data) => {
                let t0 = Instant::now();
                let frame = sample.payload();
                if frame.len() != frame_len {
                    return Err(anyhow!(
                        "frame {} has {} floats, {frame_len} expected",
                        hdr.frame,
                        frame.len()
                    ));
                }
                match prev.as_mut() {
                    None => {
                        prev = Some(frame.to_vec());
                        drop(sample);
                        hdr.shape = [0; 4];
                        hdr.stage_ns[STAGE_CNN] = t0.elapsed().as_nanos() as u64;
                        send_marker(&out, hdr)?;
                    }
                    Some(p) => {
                        pair[..frame_len].copy_from_slice(p);
                        pair[frame_len..].copy_from_slice(frame);
                        p.copy_from_slice(frame);
                        drop(sample);
                        let mut o = out
                            .publisher
                            .loan_slice(m.encoder.feature_len())
                            .map_err(|e| anyhow!("loan on features: {e:?}"))?;
                        m.encoder.forward(&pair, o.payload_mut(), &mut scratch, threads)?;
                        let (h, w) = (m.config.height.div_ceil(64) as u32, m.config.width.div_ceil(64) as u32);
                        hdr.shape = [1024, h, w, 0];
                        hdr.stage_ns[STAGE_CNN] = t0.elapsed().as_nanos() as u64;
                        *o.user_header_mut() = hdr;
                        o.send().map_err(|e| anyhow!("send on features: {e:?}"))?;
                        out.notify();
                    }
                }
            }
            Some(Kind::Context) => {
                prev = Some(sample.payload().to_vec());
            }
            Some(k @ (Kind::Error | Kind::End)) => {
                drop(sample);
                if pass_on(&out, hdr, k)? {
                    return Ok(());
                }
            }
            None => return Err(anyhow!("frame {}: unknown sample kind {}", hdr.frame, hdr.kind)),
        }
    }
}

/// What the LSTM stage persists after every frame, so that a restart continues from the
/// last frame the sink wrote. Floats are stored as their bit patterns: decimal text parsed
/// back through f64 can land one f32 ulp away, and a resumed stream must match to the bit.
#[derive(serde::Serialize, serde::Deserialize)]
struct Snapshot {
    frame: u64,
    h: Vec<Vec<u32>>,
    c: Vec<Vec<u32>>,
    pose: [u64; 12],
}

impl Snapshot {
    fn new(frame: u64, state: &vo_lstm::LstmState, pose: &Se3) -> Self {
        let bits = |v: &Vec<Vec<f32>>| v.iter().map(|l| l.iter().map(|x| x.to_bits()).collect()).collect();
        Self {
            frame,
            h: bits(&state.h),
            c: bits(&state.c),
            pose: pose.to_kitti_row().map(f64::to_bits),
        }
    }

    fn restore(&self) -> (vo_lstm::LstmState, Se3) {
        let floats = |v: &Vec<Vec<u32>>| {
            v.iter()
                .map(|l| l.iter().map(|x| f32::from_bits(*x)).collect())
                .collect()
        };
        (
            vo_lstm::LstmState {
                h: floats(&self.h),
                c: floats(&self.c),
            },
            Se3::from_kitti_row(&self.pose.map(f64::from_bits)),
        )
    }
}

/// Frames between the LSTM and the sink at most (link buffers and loans), plus margin.
const SNAPSHOTS_KEPT: u64 = 32;

fn snapshot_path(dir: &Path, frame: u64) -> PathBuf {
    dir.join(format!("lstm-{frame:09}.json"))
}

/// Writes a file so that a crash leaves the old or the new one, never a torn one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write;
    let tmp = path.with_extension("tmp");
    let mut f = std::fs::File::create(&tmp).with_context(|| format!("cannot write {}", tmp.display()))?;
    f.write_all(bytes)?;
    f.sync_data()?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot rename to {}", path.display()))?;
    Ok(())
}

/// LSTM: the stateful pose regressor. Publishes the 6-vector and the absolute pose (f64,
/// composed exactly as `vo-infer` composes it).
///
/// While decode reports files waiting behind a frame ([`FrameHeader::backlog`]), up to
/// `max_batch` ([`crate::contract::MAX_BATCH`] by default) features are collected and computed
/// together: the first layer's weights, nearly all of the model, are then read once per batch
/// instead of once per frame, which leaves more of the cores to the CNN when the pipeline runs
/// behind the camera. The numbers are the same bit for bit ([`vo_lstm::PoseLstm::seq_each`]);
/// a frame with nothing behind it is answered at once.
pub fn run_lstm(
    node: &Node,
    names: &Names,
    model: &Path,
    threads: usize,
    state_dir: Option<&Path>,
    resume_frame: Option<u64>,
    max_batch: usize,
) -> Result<()> {
    let m = DeepVo::load(model)?;
    let mut input = Input::<f32>::open(node, names, FEATURES)?;
    let out = Output::<PoseMsg>::open(node, names, POSES, 1)?;
    let mut state = m.lstm.zero_state();
    let mut pose = Se3::IDENTITY;
    if let (Some(dir), Some(f)) = (state_dir, resume_frame) {
        let p = snapshot_path(dir, f);
        let snap: Snapshot = serde_json::from_slice(
            &std::fs::read(&p).with_context(|| format!("cannot resume: no LSTM state {}", p.display()))?,
        )
        .with_context(|| format!("{} is not an LSTM state", p.display()))?;
        (state, pose) = snap.restore();
        m.lstm.check_state(&state)?;
        tracing::info!("lstm: resumed from the state after frame {f}");
    }
    if let Some(dir) = state_dir {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    out.wait_ready(node, CONNECT_TIMEOUT)?;
    // Emits one pose: state snapshot first (durable), then the sample.
    let publish = |mut hdr: FrameHeader, relative: [f32; 6], pose: &Se3, state: &vo_lstm::LstmState| -> Result<()> {
        if let Some(dir) = state_dir {
            let snap = Snapshot::new(hdr.frame, state, pose);
            write_atomic(&snapshot_path(dir, hdr.frame), &serde_json::to_vec(&snap)?)?;
            if hdr.frame >= SNAPSHOTS_KEPT {
                let _ = std::fs::remove_file(snapshot_path(dir, hdr.frame - SNAPSHOTS_KEPT));
            }
        }
        let mut o = out
            .publisher
            .loan_slice(1)
            .map_err(|e| anyhow!("loan on poses: {e:?}"))?;
        o.payload_mut()[0] = PoseMsg {
            relative,
            absolute: pose.to_kitti_row(),
        };
        hdr.shape = [1, 0, 0, 0];
        *o.user_header_mut() = hdr;
        o.send().map_err(|e| anyhow!("send on poses: {e:?}"))?;
        out.notify();
        Ok(())
    };
    let mut batch = Batch::default();
    let flush = |batch: &mut Batch, state: &mut vo_lstm::LstmState, pose: &mut Se3| -> Result<()> {
        let k = batch.headers.len();
        if k == 0 {
            return Ok(());
        }
        let t0 = Instant::now();
        let mut steps = Vec::with_capacity(k);
        m.lstm.seq_each(&batch.features, k, state, threads, |_, st, v| {
            steps.push((st.clone(), v))
        })?;
        let per_frame = t0.elapsed().as_nanos() as u64 / k as u64;
        for (mut hdr, (st, v)) in batch.headers.drain(..).zip(steps) {
            *pose = pose.compose(&PoseVector::from_f32(&v).to_se3());
            hdr.batch = k as u32;
            hdr.stage_ns[STAGE_LSTM] = per_frame;
            publish(hdr, v, pose, &st)?;
        }
        batch.features.clear();
        batch.since = None;
        if k > 1 {
            tracing::debug!("lstm: {k} frames in one batch");
        }
        Ok(())
    };
    loop {
        let Some(sample) = input.next(Duration::from_millis(100))? else {
            // Upstream went quiet with frames announced: answer what we have.
            if batch.since.is_some_and(|t| t.elapsed() > BATCH_WAIT) {
                flush(&mut batch, &mut state, &mut pose)?;
            }
            continue;
        };
        let mut hdr = *sample.user_header();
        hdr.producer = producer("lstm-faer");
        match hdr.kind() {
            Some(Kind::Data) if !sample.payload().is_empty() => {
                if batch.headers.is_empty() {
                    batch.since = Some(Instant::now());
                }
                batch.features.extend_from_slice(sample.payload());
                batch.headers.push(hdr);
                drop(sample);
                if hdr.backlog == 0 || batch.headers.len() >= max_batch {
                    flush(&mut batch, &mut state, &mut pose)?;
                }
            }
            Some(Kind::Data) => {
                // The first good frame: no pair yet, the identity pose.
                drop(sample);
                flush(&mut batch, &mut state, &mut pose)?;
                hdr.batch = 1;
                publish(hdr, [0.0; 6], &pose, &state)?;
            }
            Some(k @ (Kind::Error | Kind::End)) => {
                drop(sample);
                flush(&mut batch, &mut state, &mut pose)?;
                if pass_on(&out, hdr, k)? {
                    return Ok(());
                }
            }
            Some(Kind::Context) | None => {
                return Err(anyhow!("frame {}: unexpected sample kind {}", hdr.frame, hdr.kind));
            }
        }
    }
}

/// Features waiting to be computed together, with their headers.
#[derive(Default)]
struct Batch {
    headers: Vec<FrameHeader>,
    features: Vec<f32>,
    since: Option<Instant>,
}

/// Longest wait for the rest of an announced batch before answering the frames held.
const BATCH_WAIT: Duration = Duration::from_secs(2);

/// Where the stage executables are: next to the running one.
/// The built-in stage executable: `vo-stage` beside this one, else this executable itself
/// (`vo-daemon stage ...`, see [`stage_command`]).
pub fn stage_exe() -> Result<PathBuf> {
    let me = std::env::current_exe()?;
    let sibling = me.with_file_name("vo-stage");
    Ok(if sibling.is_file() { sibling } else { me })
}

/// A command that starts `exe` as a stage: the daemon's own executable needs `stage` first.
pub fn stage_command(exe: &Path) -> std::process::Command {
    let mut c = std::process::Command::new(exe);
    if std::env::current_exe().is_ok_and(|me| me == exe) {
        c.arg("stage");
    }
    c
}
