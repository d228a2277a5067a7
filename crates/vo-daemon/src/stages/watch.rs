//! Which files of a camera directory become frames, and in what order.
//!
//! Capture order is the natural order of names. A file is complete once it ends as a whole
//! PNG or JPEG does (its IEND chunk, its EOI marker: no wait for a file renamed into place or
//! written to its end) or once unchanged in size for the settle time (a file with data after
//! its end marker); a file still being written holds back the files
//! named after it (for at most [`HOLD_BACK`]). The policies for files that break the order:
//! - a file that becomes complete after a later-named one was taken is *refused* with a
//!   record naming it (posing it late would silently reorder the trajectory);
//! - a file that cannot be read is read again if it changes within the retry time (a writer
//!   that paused longer than the settle time), holding back the files after it meanwhile;
//!   after that it is reported as bad and the stream goes on;
//! - links leading out of the folder, names that are not UTF-8 and entries that are not
//!   regular files (a directory or FIFO named like an image) are refused with a record each.
//!
//! The directory is listed again only when its mtime moved, while files wait, or every
//! 500 ms (file systems with coarse mtimes), so a folder of 100 000 files is not re-read every
//! 15 ms. Names are forgotten once gone from the folder (a ring buffer), so memory stays flat.

use crate::contract::ErrorKind;
use std::collections::{HashMap, VecDeque};
use std::fs::Metadata;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime};
use vo_io::dataset::{is_image_name, natural_cmp};

/// Longest time a file that is still being written holds back the files named after it; a
/// file that keeps changing longer stops blocking.
pub const HOLD_BACK: Duration = Duration::from_secs(10);
/// A listing older than this is refreshed even if the folder's mtime did not move.
const RELIST: Duration = Duration::from_millis(500);

/// A file seen but not complete yet.
struct Pending {
    size: u64,
    /// Last change of size.
    since: Instant,
    first_seen: Instant,
}

/// A file whose read failed, waiting to change.
struct Failed {
    size: u64,
    mtime: Option<SystemTime>,
    until: Instant,
    error: String,
}

enum Entry {
    Frame(Metadata),
    Refused(ErrorKind, String),
}

/// What the watcher hands out, in capture order.
pub enum Next {
    /// A complete file to decode; `backlog` complete files wait behind it.
    Frame {
        name: String,
        meta: Metadata,
        backlog: usize,
    },
    /// An entry that will not become a frame, and why (one error record).
    Refused { name: String, kind: ErrorKind, why: String },
}

pub struct Watcher {
    pub dir: PathBuf,
    root: PathBuf,
    settle: Duration,
    retry: Duration,
    /// Names taken, refused or reported, with the listing that last saw them.
    done: HashMap<String, u64>,
    pending: HashMap<String, (Pending, u64)>,
    failed: HashMap<String, (Failed, u64)>,
    /// Complete files and refused entries not handed out yet, in name order: a refusal takes
    /// its turn like a frame, so records stay in capture order.
    ready: VecDeque<(String, Entry)>,
    /// The last name taken: anything complete later must sort after it.
    last_taken: Option<String>,
    /// On resume: names up to this one were done by the earlier run...
    resumed_after: Option<String>,
    /// ...by this time (ns since the epoch): one modified later arrived while none ran.
    resumed_at_ns: Option<u64>,
    listing: u64,
    listed: Option<(Option<SystemTime>, Instant)>,
    active: Instant,
}

impl Watcher {
    /// A folder that does not exist yet is watched as empty until it appears.
    pub fn new(
        dir: &Path,
        settle: Duration,
        retry: Duration,
        resume_after: Option<String>,
        resumed_at_ns: Option<u64>,
    ) -> std::io::Result<Self> {
        let root = crate::camera::resolved_or_absolute(dir)?;
        Ok(Self {
            dir: dir.to_owned(),
            root,
            settle,
            retry,
            done: HashMap::new(),
            pending: HashMap::new(),
            failed: HashMap::new(),
            ready: VecDeque::new(),
            last_taken: resume_after.clone(),
            resumed_after: resume_after,
            resumed_at_ns,
            listing: 0,
            listed: None,
            active: Instant::now(),
        })
    }

    /// Starts the idle clock afresh (when the pipeline is ready to take files).
    pub fn wake(&mut self) {
        self.active = Instant::now();
    }

    /// How long nothing was complete, waiting or taken.
    pub fn idle_for(&self) -> Duration {
        self.active.elapsed()
    }

    /// Files complete or on their way (they keep the stream from being idle).
    pub fn waiting(&self) -> usize {
        self.ready.len() + self.pending.len() + self.failed.len()
    }

    fn enqueue(&mut self, name: String, e: Entry) {
        let at = self
            .ready
            .iter()
            .position(|(n, _)| natural_cmp(&name, n).is_lt())
            .unwrap_or(self.ready.len());
        self.ready.insert(at, (name, e));
    }

    /// Lists the directory again if it may have changed.
    pub fn poll(&mut self) -> std::io::Result<()> {
        let mtime = std::fs::metadata(&self.dir).and_then(|m| m.modified()).ok();
        let fresh = matches!(self.listed, Some((m, t)) if m == mtime && t.elapsed() < RELIST);
        if fresh && self.pending.is_empty() && self.failed.is_empty() {
            return Ok(());
        }
        self.listed = Some((mtime, Instant::now()));
        let entries = match std::fs::read_dir(&self.dir) {
            Ok(r) => r,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
            Err(e) => return Err(e),
        };
        if mtime.is_some() && self.listing == 0 {
            // The first listing of a folder that may have appeared since: links are judged
            // against where it really is.
            self.root = std::fs::canonicalize(&self.dir)?;
        }
        self.listing += 1;
        let mut complete = Vec::new();
        for e in entries.flatten() {
            if let Some(c) = self.look_at(&e) {
                complete.push(c);
            }
        }
        let l = self.listing;
        self.done.retain(|_, seen| *seen == l);
        self.pending.retain(|_, (_, seen)| *seen == l);
        self.failed.retain(|_, (_, seen)| *seen == l);
        self.resumed_after = None;
        complete.sort_by(|a, b| natural_cmp(&a.0, &b.0));
        for (name, meta) in complete {
            self.accept(name, meta);
        }
        if self.waiting() > 0 {
            self.active = Instant::now();
        }
        Ok(())
    }

    /// One directory entry: `Some` when it is a complete file not handled yet.
    fn look_at(&mut self, e: &std::fs::DirEntry) -> Option<(String, Metadata)> {
        let l = self.listing;
        let raw = e.file_name();
        let Some(name) = raw.to_str() else {
            let lossy = raw.to_string_lossy().into_owned();
            if self.done.insert(format!("\0{lossy}"), l).is_none() {
                self.refuse(
                    lossy,
                    ErrorKind::Skipped,
                    "file name is not valid UTF-8: skipped".into(),
                );
            }
            return None;
        };
        if !is_image_name(name) {
            return None;
        }
        if let Some(seen) = self.done.get_mut(name) {
            *seen = l;
            return None;
        }
        if self.ready.iter().any(|(n, _)| n == name) {
            return None;
        }
        if let Some(after) = &self.resumed_after
            && natural_cmp(name, after).is_le()
        {
            let after = after.clone();
            self.done.insert(name.to_owned(), l);
            let modified = e.metadata().ok().and_then(|m| m.modified().ok());
            let late = match (
                modified.and_then(|t| t.duration_since(SystemTime::UNIX_EPOCH).ok()),
                self.resumed_at_ns,
            ) {
                (Some(t), Some(done)) => t.as_nanos() as u64 > done,
                _ => false,
            };
            if late {
                let why = format!(
                    "arrived while no daemon ran, after {after}, which is named after it, was done: out of capture order, not posed \
                     (give it a name after the last frame to include it)"
                );
                self.refuse(name.to_owned(), ErrorKind::OutOfOrder, why);
            }
            return None;
        }
        let link = std::fs::symlink_metadata(e.path()).ok()?;
        if link.file_type().is_symlink()
            && let Some(why) = self.link_refusal(&e.path())
        {
            self.done.insert(name.to_owned(), l);
            self.refuse(name.to_owned(), ErrorKind::Skipped, why);
            return None;
        }
        let meta = std::fs::metadata(e.path()).ok()?;
        if !meta.is_file() {
            self.done.insert(name.to_owned(), l);
            self.refuse(
                name.to_owned(),
                ErrorKind::Skipped,
                "not a regular file (a directory, FIFO or device named like an image): skipped".into(),
            );
            return None;
        }
        if let Some((f, seen)) = self.failed.get_mut(name) {
            *seen = l;
            if (f.size, f.mtime) != (meta.len(), meta.modified().ok()) {
                self.failed.remove(name);
            } else if Instant::now() >= f.until {
                let (f, _) = self.failed.remove(name).expect("present");
                self.done.insert(name.to_owned(), l);
                self.refuse(name.to_owned(), ErrorKind::Unreadable, f.error);
                return None;
            } else {
                return None;
            }
        }
        self.settled(name, meta)
    }

    /// Why a link may not be followed (it leads outside the folder or nowhere).
    fn link_refusal(&self, path: &Path) -> Option<String> {
        match std::fs::canonicalize(path) {
            Ok(t) if t.starts_with(&self.root) => None,
            Ok(t) => Some(format!(
                "symbolic link to {} outside the camera directory: refused",
                t.display()
            )),
            Err(err) => Some(format!("symbolic link that cannot be followed ({err}): refused")),
        }
    }

    /// Tracks a file's size; `Some` once it has been stable for the settle time.
    fn settled(&mut self, name: &str, meta: Metadata) -> Option<(String, Metadata)> {
        let l = self.listing;
        let now = Instant::now();
        let (p, seen) = self.pending.entry(name.to_owned()).or_insert((
            Pending {
                size: meta.len(),
                since: now,
                first_seen: now,
            },
            l,
        ));
        *seen = l;
        let ends = || vo_io::frame::ends_complete(&self.dir.join(name));
        if p.size != meta.len() {
            (p.size, p.since) = (meta.len(), now);
            if !ends() {
                return None;
            }
        } else if p.since.elapsed() < self.settle && !ends() {
            return None;
        }
        self.pending.remove(name);
        Some((name.to_owned(), meta))
    }

    /// A complete file joins the queue, unless a later-named file was taken already.
    fn accept(&mut self, name: String, meta: Metadata) {
        if let Some(last) = &self.last_taken
            && natural_cmp(&name, last).is_le()
        {
            let why = format!(
                "became complete after {last}, which is named after it, was taken: out of capture order, not posed \
                 (give it a name after the last frame to include it)"
            );
            self.done.insert(name.clone(), self.listing);
            self.refuse(name, ErrorKind::OutOfOrder, why);
            return;
        }
        self.enqueue(name, Entry::Frame(meta));
    }

    fn refuse(&mut self, name: String, kind: ErrorKind, why: String) {
        self.enqueue(name, Entry::Refused(kind, why));
    }

    /// The first name that may not be taken yet: a file still being written (within
    /// [`HOLD_BACK`]) or a failed one waiting to change.
    fn hold_from(&self) -> Option<&str> {
        let writing = self
            .pending
            .iter()
            .filter(|(_, (p, _))| p.first_seen.elapsed() < HOLD_BACK)
            .map(|(n, _)| n.as_str());
        writing
            .chain(self.failed.keys().map(String::as_str))
            .min_by(|a, b| natural_cmp(a, b))
    }

    /// The next entry in capture order, if one may go now. A frame must then be reported back
    /// with [`Watcher::taken`] or [`Watcher::read_failed`].
    pub fn next_entry(&mut self) -> Option<Next> {
        let hold = self.hold_from().map(str::to_owned);
        let last = self.last_taken.clone();
        // A late file's refusal sorts before what was taken; it may always go.
        let may = |n: &str| {
            hold.as_deref().is_none_or(|h| natural_cmp(n, h).is_lt())
                || last.as_deref().is_some_and(|l| natural_cmp(n, l).is_le())
        };
        if !self.ready.front().is_some_and(|(n, _)| may(n)) {
            return None;
        }
        let (name, e) = self.ready.pop_front().expect("front checked");
        Some(match e {
            Entry::Refused(kind, why) => Next::Refused { name, kind, why },
            Entry::Frame(meta) => {
                let backlog = self
                    .ready
                    .iter()
                    .take_while(|(n, _)| may(n))
                    .filter(|(_, e)| matches!(e, Entry::Frame(_)))
                    .count();
                Next::Frame { name, meta, backlog }
            }
        })
    }

    /// `name` became a frame (or a record): later files must sort after it.
    pub fn taken(&mut self, name: &str) {
        self.done.insert(name.to_owned(), self.listing);
        if self.last_taken.as_deref().is_none_or(|l| natural_cmp(name, l).is_gt()) {
            self.last_taken = Some(name.to_owned());
        }
        self.active = Instant::now();
    }

    /// `name` could not be read: wait for it to change for the retry time, holding back the
    /// files after it, then report `error`.
    pub fn read_failed(&mut self, name: &str, meta: &Metadata, error: String) {
        let f = Failed {
            size: meta.len(),
            mtime: meta.modified().ok(),
            until: Instant::now() + self.retry,
            error,
        };
        self.failed.insert(name.to_owned(), (f, self.listing));
        self.active = Instant::now();
        // Listed again next time, so the change is seen.
        self.listed = None;
    }

    /// Files a drain leaves behind: complete, waiting or being written.
    pub fn left(&self) -> usize {
        self.waiting()
    }
}
