//! One stream, one owner: an exclusive lock on each output's state folder, held for the
//! daemon's lifetime and released by the kernel however the daemon ends.

use crate::durable::StateDir;
use std::fs::File;
use std::io::{Read, Seek, Write};
use std::os::fd::AsRawFd;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum LockError {
    #[error("{} is being written by another vo-daemon ({holder}; lock {}){}: one daemon per output", out.display(), lock.display(), shared(out, theirs))]
    Held {
        out: PathBuf,
        lock: PathBuf,
        holder: String,
        /// The output the holder writes, when it said.
        theirs: Option<String>,
    },
    #[error("cannot lock {}: {source}", lock.display())]
    Io {
        lock: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

fn shared(out: &Path, theirs: &Option<String>) -> String {
    match theirs {
        Some(t) if crate::control::absolute(out).is_ok_and(|o| o.as_os_str() != t.as_str()) => format!(
            ", which writes {t}: the two names share this state folder (or the file), give them different names"
        ),
        _ => String::new(),
    }
}

/// Held while it lives.
pub struct OutputLock {
    _state: File,
    _out: File,
}

/// Takes `path`'s lock or says who holds it (the pid and output written in the lock file).
fn lock(path: &Path, out: &Path, create: bool, note: Option<&str>) -> Result<File, LockError> {
    let io = |source| LockError::Io {
        lock: path.to_owned(),
        source,
    };
    let mut o = std::fs::OpenOptions::new();
    o.read(true).custom_flags(libc::O_NOFOLLOW);
    if create {
        o.write(true).create(true).truncate(false).mode(0o600);
    } else {
        // The trajectory itself: created as the sink would create it (umask applies).
        o.append(true).create(true);
    }
    let mut f = o.open(path).map_err(io)?;
    // SAFETY: flock on a descriptor we own.
    if unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
        let e = std::io::Error::last_os_error();
        if e.raw_os_error() != Some(libc::EWOULDBLOCK) {
            return Err(io(e));
        }
        let mut text = String::new();
        if note.is_some() {
            let _ = f.read_to_string(&mut text);
        }
        let mut lines = text.lines();
        let holder = match lines.next().map(str::trim) {
            Some(h) if !h.is_empty() => format!("pid {h}"),
            _ => "pid unknown".to_string(),
        };
        return Err(LockError::Held {
            out: out.to_owned(),
            lock: path.to_owned(),
            holder,
            theirs: lines.next().map(str::to_owned),
        });
    }
    if let Some(n) = note {
        f.set_len(0).map_err(io)?;
        f.rewind().map_err(io)?;
        writeln!(f, "{}\n{n}", std::process::id()).map_err(io)?;
    }
    Ok(f)
}

impl OutputLock {
    /// Takes the lock of `out`'s state folder (created if missing) and of the trajectory
    /// itself (so a second name of the same file, a hard link, is refused too), or says who
    /// holds it.
    pub fn acquire(out: &Path, state: &StateDir) -> Result<Self, LockError> {
        std::fs::create_dir_all(&state.path).map_err(|source| LockError::Io {
            lock: state.lock(),
            source,
        })?;
        let me = crate::control::absolute(out).map_or_else(|_| out.display().to_string(), |p| p.display().to_string());
        let state_lock = lock(&state.lock(), out, true, Some(&me))?;
        let out_lock = lock(out, out, false, None)?;
        Ok(Self {
            _state: state_lock,
            _out: out_lock,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_owner_is_refused_with_the_holder_named() {
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("traj.txt");
        let st = StateDir::of_output(&out);
        let held = OutputLock::acquire(&out, &st).unwrap();
        let e = OutputLock::acquire(&out, &st).err().unwrap().to_string();
        assert!(
            e.contains(&format!("pid {}", std::process::id())) && e.contains("traj.txt"),
            "{e}"
        );
        drop(held);
        OutputLock::acquire(&out, &st).unwrap();
    }
}
