//! The daemon's runtime directory: status files, swap requests and iceoryx2's own files live
//! in a folder only this user can use.
//!
//! `$XDG_RUNTIME_DIR/deepvo` when that is a private folder of ours (systemd makes it), else
//! `$TMPDIR/deepvo-<uid>` (`/tmp` by default). A folder that exists already is used only if it
//! is a real directory (no link), owned by us, and closed to group and others; anything else is
//! refused, because another user could have planted it to steer the daemon. Files in it are
//! written through fresh temporary names (`O_EXCL`, `O_NOFOLLOW`) and renamed into place, and
//! read without following links, only when they are ours.

use std::fs::File;
use std::io::{Read, Write};
use std::os::unix::fs::{DirBuilderExt, MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    #[error(
        "{}: {why}; refusing to use it (another user may have made it to steer this daemon): remove it, or set XDG_RUNTIME_DIR to a private folder",
        path.display()
    )]
    Unsafe { path: PathBuf, why: String },
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

pub type Result<T, E = RuntimeError> = std::result::Result<T, E>;

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> RuntimeError + '_ {
    move |source| RuntimeError::Io {
        path: path.to_owned(),
        source,
    }
}

pub fn euid() -> u32 {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() }
}

/// Creates `path` (mode 0700) or checks that the folder there is safely ours.
pub fn private_dir(path: &Path) -> Result<()> {
    match std::fs::DirBuilder::new().mode(0o700).create(path) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(io(path)(e)),
    }
    let m = std::fs::symlink_metadata(path).map_err(io(path))?;
    let unsafe_because = |why: String| RuntimeError::Unsafe {
        path: path.to_owned(),
        why,
    };
    if m.file_type().is_symlink() {
        return Err(unsafe_because("it is a symbolic link".into()));
    }
    if !m.is_dir() {
        return Err(unsafe_because("it is not a directory".into()));
    }
    if m.uid() != euid() {
        return Err(unsafe_because(format!(
            "it is owned by uid {}, not by us (uid {})",
            m.uid(),
            euid()
        )));
    }
    if m.mode() & 0o077 != 0 {
        return Err(unsafe_because(format!(
            "its mode {:o} lets other users in",
            m.mode() & 0o7777
        )));
    }
    Ok(())
}

/// The runtime directory (see the module doc), created or checked.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RuntimeDir {
    pub path: PathBuf,
}

impl RuntimeDir {
    pub fn open() -> Result<Self> {
        if let Some(xdg) = std::env::var_os("XDG_RUNTIME_DIR").map(PathBuf::from)
            && xdg.is_absolute()
            && private_dir(&xdg).is_ok()
        {
            return Self::at(xdg.join("deepvo"));
        }
        Self::at(std::env::temp_dir().join(format!("deepvo-{}", euid())))
    }

    pub fn at(path: PathBuf) -> Result<Self> {
        private_dir(&path)?;
        let d = Self { path };
        private_dir(&d.ipc_root())?;
        private_dir(&d.daemons())?;
        Ok(d)
    }

    /// iceoryx2's node and service folders (its shared memory files carry [`ipc_prefix`]).
    pub fn ipc_root(&self) -> PathBuf {
        self.path.join("iceoryx2")
    }

    /// One folder per running (or last run) daemon, named by its output.
    pub fn daemons(&self) -> PathBuf {
        self.path.join("daemons")
    }
}

/// Prefix of this user's iceoryx2 shared-memory files in /dev/shm, so that users do not meet.
pub fn ipc_prefix() -> String {
    format!("iox2_deepvo{}_", euid())
}

/// Writes `path` so that a crash leaves the old or the new content, through a fresh
/// temporary name that cannot be a planted link; fsynced.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(
        ".{name}.{}.{}.tmp",
        std::process::id(),
        crate::contract::now_ns()
    ));
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .custom_flags(libc::O_NOFOLLOW)
        .mode(0o600)
        .open(&tmp)
        .map_err(io(&tmp))?;
    let done = f.write_all(bytes).and_then(|_| f.sync_data());
    if let Err(e) = done {
        let _ = std::fs::remove_file(&tmp);
        return Err(io(&tmp)(e));
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        io(path)(e)
    })
}

/// Reads `path` if it is a regular file of ours of at most `max` bytes, without following a
/// link; `Ok(None)` when there is no such file, an error naming why it was refused otherwise.
pub fn read_own(path: &Path, max: u64) -> Result<Option<Vec<u8>>> {
    let f = match std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK)
        .open(path)
    {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io(path)(e)),
    };
    let m = f.metadata().map_err(io(path))?;
    let refuse = |why: String| RuntimeError::Unsafe {
        path: path.to_owned(),
        why,
    };
    if !m.is_file() {
        return Err(refuse("it is not a regular file".into()));
    }
    if m.uid() != euid() {
        return Err(refuse(format!("it is owned by uid {}, not by us", m.uid())));
    }
    if m.len() > max {
        return Err(refuse(format!("it has {} bytes (at most {max} expected)", m.len())));
    }
    let mut bytes = Vec::with_capacity(m.len() as usize);
    f.take(max).read_to_end(&mut bytes).map_err(io(path))?;
    Ok(Some(bytes))
}

/// Opens `path` for appending without following a link at its last component.
pub fn open_append(path: &Path) -> Result<File> {
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .custom_flags(libc::O_NOFOLLOW)
        .open(path)
        .map_err(io(path))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    #[test]
    fn private_dirs_are_made_closed_and_open_ones_refused() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("rt");
        private_dir(&p).unwrap();
        assert_eq!(std::fs::metadata(&p).unwrap().mode() & 0o777, 0o700);
        private_dir(&p).unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o777)).unwrap();
        let e = private_dir(&p).unwrap_err().to_string();
        assert!(e.contains("lets other users in"), "{e}");
        let link = d.path().join("link");
        std::os::unix::fs::symlink(&p, &link).unwrap();
        assert!(private_dir(&link).unwrap_err().to_string().contains("symbolic link"));
    }

    #[test]
    fn atomic_writes_replace_a_planted_link_instead_of_following_it() {
        let d = tempfile::tempdir().unwrap();
        let victim = d.path().join("victim");
        std::fs::write(&victim, b"keep").unwrap();
        let status = d.path().join("status.json");
        std::os::unix::fs::symlink(&victim, &status).unwrap();
        write_atomic(&status, b"new").unwrap();
        assert_eq!(std::fs::read(&victim).unwrap(), b"keep");
        assert_eq!(std::fs::read(&status).unwrap(), b"new");
        assert!(!std::fs::symlink_metadata(&status).unwrap().file_type().is_symlink());
        // Reading refuses links and oversized files.
        std::fs::remove_file(&status).unwrap();
        std::os::unix::fs::symlink(&victim, &status).unwrap();
        assert!(read_own(&status, 100).is_err());
        assert_eq!(read_own(&victim, 100).unwrap().unwrap(), b"keep");
        assert!(read_own(&victim, 2).is_err());
        assert!(read_own(&d.path().join("none"), 2).unwrap().is_none());
    }
}
