//! Reading a file the watcher queued, when anyone may have replaced it since: through one
//! descriptor, opened without blocking (a FIFO moved into its place does not hang decode),
//! checked to be a regular file by that descriptor (not the device a link leads to), and
//! refused by its size before anything is read (a sparse 3 GiB file, `/dev/zero`).

use std::io::Read;
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;

/// How a file the daemon spooled for a message that could not become an image starts
/// (a ROS 2 topic camera's wrong encoding, size or data): the rest is the reason, and decode
/// reports it as the frame's error record.
pub const REFUSED: &[u8] = b"deepvo-refused\n";

/// Largest image file decode reads (a 4K 16-bit RGB PNG stored without compression is 50 MB).
pub const MAX_FILE_BYTES: u64 = 256 << 20;

#[derive(Debug, thiserror::Error)]
pub enum QueuedError {
    #[error("{}: removed before it could be read", .0.display())]
    Gone(std::path::PathBuf),
    #[error("{}: not a regular file any more (replaced after it was listed): skipped", .0.display())]
    NotRegular(std::path::PathBuf),
    #[error("{}: {} bytes, more than an image file may have ({MAX_FILE_BYTES}): skipped", .0.display(), .1)]
    TooLarge(std::path::PathBuf, u64),
    #[error("{}: {}", .0.display(), .1)]
    Io(std::path::PathBuf, std::io::Error),
}

/// The bytes of `path` (see the module doc), at most `max` of them.
pub fn read(path: &Path, max: u64) -> Result<Vec<u8>, QueuedError> {
    let io = |e: std::io::Error| match e.kind() {
        std::io::ErrorKind::NotFound => QueuedError::Gone(path.to_owned()),
        _ => QueuedError::Io(path.to_owned(), e),
    };
    let f = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK | libc::O_NOCTTY)
        .open(path)
        .map_err(io)?;
    let m = f.metadata().map_err(io)?;
    if !m.is_file() {
        return Err(QueuedError::NotRegular(path.to_owned()));
    }
    if m.len() > max {
        return Err(QueuedError::TooLarge(path.to_owned(), m.len()));
    }
    let mut bytes = Vec::with_capacity(m.len() as usize);
    // A file still growing is read no further than the limit.
    f.take(max + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > max {
        return Err(QueuedError::TooLarge(path.to_owned(), bytes.len() as u64));
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};

    #[test]
    fn fifos_devices_and_huge_files_are_refused_without_blocking_or_reading() {
        let d = tempfile::tempdir().unwrap();
        let fifo = d.path().join("000250.png");
        let c = std::ffi::CString::new(fifo.as_os_str().as_encoded_bytes()).unwrap();
        // SAFETY: mkfifo on a path we own.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        let t = Instant::now();
        assert!(matches!(read(&fifo, MAX_FILE_BYTES), Err(QueuedError::NotRegular(_))));
        assert!(
            t.elapsed() < Duration::from_secs(5),
            "opening a FIFO must not wait for a writer"
        );
        let zero = d.path().join("000251.png");
        std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
        assert!(matches!(read(&zero, MAX_FILE_BYTES), Err(QueuedError::NotRegular(_))));
        // 3 GiB, sparse: refused by its size, nothing read.
        let sparse = d.path().join("x.png");
        std::fs::File::create(&sparse).unwrap().set_len(3 << 30).unwrap();
        let e = read(&sparse, MAX_FILE_BYTES).unwrap_err();
        assert!(matches!(e, QueuedError::TooLarge(_, n) if n == 3 << 30), "{e}");
        assert!(matches!(read(&d.path().join("none.png"), 9), Err(QueuedError::Gone(_))));
        std::fs::write(d.path().join("ok.png"), b"12345").unwrap();
        assert_eq!(read(&d.path().join("ok.png"), 5).unwrap(), b"12345");
        assert!(matches!(
            read(&d.path().join("ok.png"), 4),
            Err(QueuedError::TooLarge(..))
        ));
    }
}
