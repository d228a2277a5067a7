//! A recorded image folder to a trajectory, in one process (`vo-infer`, and the reference the
//! pipeline's output is compared with byte for byte).
//!
//! A recorded sequence allows what a live stream does not. Frames are taken in chunks of
//! [`CHUNK`] pairs (the first shorter, to start soon): frames are decoded ahead by a thread of
//! their own while the network runs; the chunk's pairs go through the CNN one per thread, each
//! encoder taking the next free pair (an encoder per thread, sharing the weights: two cores
//! compute two pairs apart faster than one pair together on some CPUs, [`crate::apart`]); and
//! the LSTM takes the chunk's features at once, so each layer's input weights (nearly all of
//! its bytes) are read once per chunk instead of once per frame. The numbers are those of the
//! frame-by-frame [`Stream`](crate::Stream): the encoders give the same bits on any thread
//! count, and a batch of LSTM steps equals the steps one at a time
//! (`vo_lstm::PoseRegressor::seq_each`).

use crate::stream::next_pose;
use crate::{CnnImpl, DeepVo, Error, LstmImpl, Result};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::time::{Duration, Instant};
use vo_cnn::{Pair, PairEncoder};
use vo_io::Se3;
use vo_io::frame::FrameDecoder;
use vo_io::poses::format_kitti_row;

/// Pairs per chunk: the CNN's, and the LSTM's batch (the first chunk's features join the
/// second's).
pub const CHUNK: usize = 32;

/// Pairs of the first chunk.
const FIRST: usize = 4;

/// Frames decoded ahead of the network: a whole chunk, decoded while the last one computes.
const AHEAD: usize = CHUNK;

/// What to run on which frames.
pub struct Offline<'a> {
    pub images: &'a [PathBuf],
    pub threads: usize,
    pub cnn: CnnImpl,
    pub lstm: LstmImpl,
}

/// Where the time of a run went (wall time of the calling thread).
#[derive(Clone, Copy, Debug, Default)]
pub struct Profile {
    /// Building the implementations (packing and transforming the weights).
    pub setup: Duration,
    /// From the first frame taken to the last pose.
    pub frames: Duration,
    /// Waiting for the decoding thread (what decoding ahead did not hide).
    pub decode_wait: Duration,
    pub cnn: Duration,
    pub lstm: Duration,
    pub pairs: usize,
}

impl Profile {
    /// `x ms per pair (cnn, lstm, waiting for decode); setup s`.
    pub fn per_pair(&self) -> String {
        let ms = |d: Duration| d.as_secs_f64() * 1e3 / self.pairs.max(1) as f64;
        format!(
            "{:.1} ms per pair: cnn {:.1} ms, lstm {:.1} ms, waiting for decode {:.1} ms; setup {:.2} s",
            ms(self.frames),
            ms(self.cnn),
            ms(self.lstm),
            ms(self.decode_wait),
            self.setup.as_secs_f64()
        )
    }
}

/// One pose per image (first = identity) and the network output per step k ≥ 1.
#[derive(Clone, Debug, Default)]
pub struct Inferred {
    pub poses: Vec<Se3>,
    pub relative: Vec<[f32; 6]>,
    pub profile: Profile,
}

impl Inferred {
    /// KITTI rows, as `vo-infer --out` and the daemon write them.
    pub fn kitti_text(&self) -> String {
        self.poses.iter().map(|p| format_kitti_row(p) + "\n").collect()
    }

    /// `rx ry rz tx ty tz` per step, as `vo-infer --relative` writes them.
    pub fn relative_text(&self) -> String {
        self.relative
            .iter()
            .map(|v| v.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(" ") + "\n")
            .collect()
    }
}

/// Decodes `images` in order into buffers handed back through `free`; stops at the first
/// error (sent on) or when the receiver is gone.
fn decode_ahead(
    mut dec: FrameDecoder,
    images: &[PathBuf],
    out: SyncSender<Result<Vec<f32>>>,
    free: Receiver<Vec<f32>>,
) {
    let len = dec.size().frame_len();
    for path in images {
        let mut buf = free.try_recv().unwrap_or_else(|_| vec![0.0; len]);
        let r = dec.decode_file(path, &mut buf).map(|_| buf).map_err(Error::from);
        let failed = r.is_err();
        if out.send(r).is_err() || failed {
            return;
        }
    }
}

/// Frames of the current chunk, consecutive, so that pair `i` is `frames[i..i + 2]` as one
/// slice: the last frame of a chunk becomes the first of the next.
struct Chunk {
    frames: Vec<f32>,
    frame_len: usize,
    held: usize,
}

impl Chunk {
    fn push(&mut self, frame: &[f32]) {
        let fl = self.frame_len;
        self.frames[self.held * fl..(self.held + 1) * fl].copy_from_slice(frame);
        self.held += 1;
    }

    fn pairs(&self) -> usize {
        self.held.saturating_sub(1)
    }

    fn pair(&self, i: usize) -> Pair<'_> {
        Pair::stacked(&self.frames[i * self.frame_len..(i + 2) * self.frame_len])
    }

    /// Keeps the last frame as the first of the next chunk.
    fn roll(&mut self) {
        let (fl, last) = (self.frame_len, self.held - 1);
        self.frames.copy_within(last * fl..(last + 1) * fl, 0);
        self.held = 1;
    }
}

/// The chunk's pairs through the CNN into `feats`: apart, one pair per encoder at a time,
/// each encoder on one thread taking the next free pair, or (where that is slower on this
/// CPU, [`crate::apart`]) one pair at a time on all `threads`.
fn encode_chunk(
    encoders: &[Mutex<Box<dyn PairEncoder>>],
    (apart, threads): (bool, usize),
    chunk: &Chunk,
    feats: &mut [f32],
) -> Result<()> {
    let fl = feats.len() / chunk.pairs();
    if !apart {
        let mut e = encoders[0].lock().expect("encoder");
        for (i, f) in feats.chunks_exact_mut(fl).enumerate() {
            e.encode(chunk.pair(i), f, threads)?;
        }
        return Ok(());
    }
    let pairs: Vec<Pair<'_>> = (0..chunk.pairs()).map(|i| chunk.pair(i)).collect();
    Ok(vo_cnn::encode_apart(
        encoders,
        &pairs,
        feats.chunks_exact_mut(fl).collect(),
    )?)
}

/// One encoder per thread, all sharing the weights of `cnn`.
fn forked(cnn: Box<dyn PairEncoder>, threads: usize) -> Vec<Mutex<Box<dyn PairEncoder>>> {
    let mut encoders = vec![cnn];
    while encoders.len() < threads {
        encoders.push(encoders[0].fork());
    }
    encoders.into_iter().map(Mutex::new).collect()
}

/// Frame `k` from the decoding thread, checked to be the network's size.
fn next_frame(rx: &Receiver<Result<Vec<f32>>>, k: usize, frame_len: usize) -> Result<Vec<f32>> {
    let frame = rx
        .recv()
        .map_err(|_| Error::Thread("the decoding thread stopped".into()))??;
    if frame.len() != frame_len {
        return Err(Error::FrameLen {
            frame: k as u64,
            expected: frame_len,
            found: frame.len(),
        });
    }
    Ok(frame)
}

/// Runs every image through the network with the LSTM state carried across the sequence;
/// `progress` is called once per frame.
pub fn infer(model: DeepVo, run: &Offline<'_>, progress: &dyn Fn()) -> Result<Inferred> {
    let t_setup = Instant::now();
    let dec = model.decoder()?;
    let DeepVo { encoder, lstm, .. } = model;
    let cnn = run.cnn.build(encoder)?;
    let threads = run.threads.max(1);
    let (fl, n) = (cnn.feature_len(), run.images.len());
    let frame_len = cnn.input_len() / 2;
    let encoders = forked(cnn, threads);
    let apart = encoders.len() > 1 && n > 2 && crate::apart::choose(&encoders, threads)?;
    let lstm = run.lstm.build(lstm)?;
    let mut state = lstm.zero_state();
    let mut out = Inferred::default();
    let mut pose = Se3::IDENTITY;
    let mut chunk = Chunk {
        frames: vec![0.0; (CHUNK + 1) * frame_len],
        frame_len,
        held: 0,
    };
    // The first chunk's features wait for the second's: the LSTM takes them in one batch.
    let (mut feats, mut pending) = (vec![0.0f32; (FIRST + CHUNK) * fl], 0);
    out.profile.setup = t_setup.elapsed();
    let t_frames = Instant::now();
    std::thread::scope(|s| -> Result<()> {
        let (tx, rx) = sync_channel(AHEAD);
        let (back, free) = sync_channel(AHEAD + 2);
        std::thread::Builder::new()
            .name("vo-decode".into())
            .spawn_scoped(s, move || decode_ahead(dec, run.images, tx, free))
            .map_err(|e| Error::Thread(e.to_string()))?;
        let p = &mut out.profile;
        for k in 0..n {
            let t0 = Instant::now();
            let frame = next_frame(&rx, k, frame_len)?;
            p.decode_wait += t0.elapsed();
            chunk.push(&frame);
            let _ = back.try_send(frame);
            if k == 0 {
                out.poses.push(pose);
                progress();
            }
            // The first chunk is short: the CNN starts after a few frames are decoded, not
            // CHUNK + 1 (later chunks are decoded while the one before computes).
            let (steps, limit) = (chunk.pairs(), if p.pairs == 0 { FIRST } else { CHUNK });
            let full = steps == limit || (k + 1 == n && steps > 0);
            if full {
                let t0 = Instant::now();
                let to = &mut feats[pending * fl..(pending + steps) * fl];
                encode_chunk(&encoders, (apart, threads), &chunk, to)?;
                p.cnn += t0.elapsed();
                p.pairs += steps;
                chunk.roll();
                pending += steps;
            }
            if pending >= CHUNK || (k + 1 == n && pending > 0) {
                let t0 = Instant::now();
                lstm.seq_each(&feats[..pending * fl], pending, &mut state, threads, &mut |_, _, v| {
                    pose = next_pose(&pose, &v);
                    out.relative.push(v);
                    out.poses.push(pose);
                    progress();
                })?;
                pending = 0;
                p.lstm += t0.elapsed();
            }
        }
        Ok(())
    })?;
    out.profile.frames = t_frames.elapsed();
    Ok(out)
}

/// [`infer`] on a folder's images in natural order.
pub fn infer_folder(model_dir: &Path, images: &Path, threads: usize, cnn: CnnImpl, lstm: LstmImpl) -> Result<Inferred> {
    let list = vo_io::dataset::list_images(images)?;
    let run = Offline {
        images: &list,
        threads,
        cnn,
        lstm,
    };
    infer(DeepVo::load(model_dir)?, &run, &|| {})
}
