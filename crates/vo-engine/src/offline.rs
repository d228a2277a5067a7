//! A recorded image folder to a trajectory, in one process (`vo-infer`, and the reference the
//! pipeline's output is compared with byte for byte).
//!
//! A recorded sequence allows what a live stream does not: the next frames are decoded by a
//! thread of their own while the network runs, and the LSTM takes the features of up to
//! [`CHUNK`] pairs at once, so its first layer's input weights (nearly all of its bytes) are
//! read once per chunk instead of once per frame. The numbers are those of the frame-by-frame
//! [`Stream`](crate::Stream): a batch of steps equals the steps one at a time, bit for bit
//! (`vo_lstm::PoseRegressor::seq_each`).

use crate::stream::{Pairing, next_pose};
use crate::{CnnImpl, DeepVo, Error, LstmImpl, Result};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::time::{Duration, Instant};
use vo_io::Se3;
use vo_io::frame::FrameDecoder;
use vo_io::poses::format_kitti_row;

/// Pairs whose features the LSTM takes in one call.
pub const CHUNK: usize = 16;

/// Frames decoded ahead of the network.
const AHEAD: usize = 4;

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
    /// Waiting for the decoding thread (what decoding ahead did not hide).
    pub decode_wait: Duration,
    pub cnn: Duration,
    pub lstm: Duration,
    pub pairs: usize,
}

impl Profile {
    /// `cnn x ms, lstm y ms, waiting for decode z ms per pair`.
    pub fn per_pair(&self) -> String {
        let ms = |d: Duration| d.as_secs_f64() * 1e3 / self.pairs.max(1) as f64;
        format!(
            "cnn {:.1} ms, lstm {:.1} ms, waiting for decode {:.1} ms per pair",
            ms(self.cnn),
            ms(self.lstm),
            ms(self.decode_wait)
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

/// Runs every image through the network with the LSTM state carried across the sequence;
/// `progress` is called once per frame.
pub fn infer(model: DeepVo, run: &Offline<'_>, progress: &dyn Fn()) -> Result<Inferred> {
    let dec = model.decoder()?;
    let DeepVo { encoder, lstm, .. } = model;
    let mut cnn = run.cnn.build(encoder);
    let lstm = run.lstm.build(lstm)?;
    let threads = run.threads.max(1);
    let (fl, n) = (cnn.feature_len(), run.images.len());
    let mut pairing = Pairing::new(cnn.input_len() / 2);
    let mut state = lstm.zero_state();
    let mut out = Inferred::default();
    let mut pose = Se3::IDENTITY;
    let mut feats: Vec<f32> = Vec::with_capacity(CHUNK * fl);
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
            let frame = rx
                .recv()
                .map_err(|_| Error::Thread("the decoding thread stopped".into()))??;
            p.decode_wait += t0.elapsed();
            if k == 0 {
                out.poses.push(pose);
                progress();
            }
            if let Some(pair) = pairing.push(&frame, k as u64)? {
                let t0 = Instant::now();
                let at = feats.len();
                feats.resize(at + fl, 0.0);
                cnn.encode(pair, &mut feats[at..], threads)?;
                p.cnn += t0.elapsed();
                p.pairs += 1;
            }
            let _ = back.try_send(frame);
            let steps = feats.len() / fl;
            if steps == CHUNK || (k + 1 == n && steps > 0) {
                let t0 = Instant::now();
                lstm.seq_each(&feats, steps, &mut state, threads, &mut |_, _, v| {
                    pose = next_pose(&pose, &v);
                    out.relative.push(v);
                    out.poses.push(pose);
                    progress();
                })?;
                p.lstm += t0.elapsed();
                feats.clear();
            }
        }
        Ok(())
    })?;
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
