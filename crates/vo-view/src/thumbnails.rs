//! Frames are decoded and shrunk on a thread of their own, so a pose is never late for an
//! image: a live stream drops a thumbnail while the previous one is still being made.

use crate::log::log_at;
use crate::{At, FramePolicy, ViewError};
use rerun::{EntityPath, RecordingStream};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::thread::JoinHandle;

/// Widest thumbnail logged (px); the aspect ratio is kept.
const MAX_WIDTH: u32 = 320;

type Job = (EntityPath, At, PathBuf);

pub(crate) struct Thumbnails {
    tx: Option<SyncSender<Job>>,
    thread: Option<JoinHandle<()>>,
    policy: FramePolicy,
    dropped: std::sync::atomic::AtomicU64,
}

impl Thumbnails {
    pub(crate) fn start(rec: RecordingStream, policy: FramePolicy) -> Self {
        let (tx, rx) = sync_channel::<Job>(1);
        let thread = std::thread::Builder::new()
            .name("rerun-frames".into())
            .spawn(move || {
                lowest_priority();
                run(&rec, &rx)
            })
            .expect("spawning the thumbnail thread");
        Self {
            tx: Some(tx),
            thread: Some(thread),
            policy,
            dropped: Default::default(),
        }
    }

    pub(crate) fn send(&self, job: Job) {
        let Some(tx) = &self.tx else { return };
        let sent = match self.policy {
            FramePolicy::Wait => tx.send(job).is_ok(),
            FramePolicy::DropWhenBusy => !matches!(tx.try_send(job), Err(TrySendError::Full(_))),
        };
        if !sent {
            self.dropped.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
    }

    /// Waits for the thumbnails in flight; returns how many frames were skipped.
    pub(crate) fn finish(&mut self) -> u64 {
        self.tx = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        self.dropped.load(std::sync::atomic::Ordering::Relaxed)
    }
}

impl Drop for Thumbnails {
    fn drop(&mut self) {
        self.finish();
    }
}

/// The view must not take a core from the pipeline it shows: on Linux a thread's nice value is
/// its own, so this one runs only on time the stages leave (and drops frames, see
/// [`FramePolicy::DropWhenBusy`], when there is none).
fn lowest_priority() {
    #[cfg(target_os = "linux")]
    // SAFETY: gettid and setpriority on this thread's id; a failure only leaves the priority.
    unsafe {
        let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
        libc::setpriority(libc::PRIO_PROCESS, tid, 19);
    }
}

fn run(rec: &RecordingStream, rx: &Receiver<Job>) {
    while let Ok((entity, at, path)) = rx.recv() {
        let logged = thumbnail(&path)
            .and_then(|(rgb, w, h)| log_at(rec, &at, entity.clone(), &rerun::Image::from_rgb24(rgb, [w, h])));
        // A frame a camera has already deleted (a ring buffer) is no error of the run.
        if let Err(e) = logged {
            tracing::debug!("no thumbnail for {}: {e}", path.display());
        }
    }
}

fn thumbnail(path: &Path) -> Result<(Vec<u8>, u32, u32), ViewError> {
    let bytes = std::fs::read(path).map_err(|e| ViewError::Image(vo_io::Error::io(path, e)))?;
    // The same gate as the pipeline's decoder: PNG or JPEG only, within the bomb limits.
    let img = vo_io::frame::DecodeLimits::default()
        .decode(path, &bytes)
        .map_err(ViewError::Image)?;
    let w = img.width().clamp(1, MAX_WIDTH);
    let h = ((img.height() as u64 * w as u64) / img.width().max(1) as u64).max(1) as u32;
    let small = img.thumbnail_exact(w, h).into_rgb8();
    Ok((small.into_raw(), w, h))
}
