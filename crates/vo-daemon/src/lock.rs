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
    #[error("{} is being written by another vo-daemon ({holder}; lock {}): one daemon per output", out.display(), lock.display())]
    Held {
        out: PathBuf,
        lock: PathBuf,
        holder: String,
    },
    #[error("cannot lock {}: {source}", lock.display())]
    Io {
        lock: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// Held while it lives.
pub struct OutputLock {
    _file: File,
}

impl OutputLock {
    /// Takes the lock of `out`'s state folder (created if missing), or says who holds it.
    pub fn acquire(out: &Path, state: &StateDir) -> Result<Self, LockError> {
        let lock = state.lock();
        let io = |source| LockError::Io {
            lock: lock.clone(),
            source,
        };
        std::fs::create_dir_all(&state.path).map_err(io)?;
        let mut f = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .custom_flags(libc::O_NOFOLLOW)
            .mode(0o600)
            .open(&lock)
            .map_err(io)?;
        // SAFETY: flock on a descriptor we own.
        if unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
            let e = std::io::Error::last_os_error();
            if e.raw_os_error() == Some(libc::EWOULDBLOCK) {
                let mut holder = String::new();
                let _ = f.read_to_string(&mut holder);
                let holder = match holder.trim() {
                    "" => "pid unknown".to_string(),
                    h => format!("pid {h}"),
                };
                return Err(LockError::Held {
                    out: out.to_owned(),
                    lock,
                    holder,
                });
            }
            return Err(io(e));
        }
        f.set_len(0).map_err(io)?;
        f.rewind().map_err(io)?;
        writeln!(f, "{}", std::process::id()).map_err(io)?;
        Ok(Self { _file: f })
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
