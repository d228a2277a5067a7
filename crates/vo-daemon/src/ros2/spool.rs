//! A topic camera's images made durable before anything else sees them: each received image
//! becomes a file in the camera's spool folder (a hidden temporary name, fsynced, renamed, the
//! folder fsynced, its modification time set to the image's stamp), and from there the
//! daemon treats the folder as it treats any camera folder — the same capture order, resume,
//! crash and ring-buffer guarantees. Posed files are removed.

use std::io::Write;
use std::path::{Path, PathBuf};

/// Writes `bytes` as `STAMP.EXT` (stamp zero-padded, so name order is stamp order; `-N`
/// after a clash) durably; returns its path.
pub fn write(dir: &Path, stamp_ns: u64, ext: &str, bytes: &[u8]) -> std::io::Result<PathBuf> {
    std::fs::create_dir_all(dir)?;
    let mut path = dir.join(format!("{stamp_ns:020}.{ext}"));
    let mut n = 1;
    while path.exists() {
        path = dir.join(format!("{stamp_ns:020}-{n}.{ext}"));
        n += 1;
    }
    let name = path.file_name().expect("a name").to_string_lossy().into_owned();
    let tmp = dir.join(format!(".{name}.tmp"));
    let mut f = std::fs::File::create(&tmp)?;
    f.write_all(bytes)?;
    f.sync_data()?;
    let t = std::time::UNIX_EPOCH + std::time::Duration::from_nanos(stamp_ns);
    f.set_times(std::fs::FileTimes::new().set_modified(t).set_accessed(t))?;
    drop(f);
    std::fs::rename(&tmp, &path)?;
    std::fs::File::open(dir)?.sync_all()?;
    Ok(path)
}

/// A message that could not become an image: spooled as a refusal with its reason, so it
/// gets its error record in capture order like a bad file would.
pub fn refusal(dir: &Path, stamp_ns: u64, why: &str) -> std::io::Result<PathBuf> {
    let mut bytes = crate::stages::queued::REFUSED.to_vec();
    bytes.extend_from_slice(why.as_bytes());
    write(dir, stamp_ns, "png", &bytes)
}

/// The stamp of a header in ns, or now where the publisher left it zero.
pub fn stamp_ns(t: &super::msgs::Time) -> u64 {
    let ns = t.sec.max(0) as u64 * 1_000_000_000 + t.nanosec as u64;
    if ns == 0 { crate::contract::now_ns() } else { ns }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spooled_files_sort_by_stamp_carry_it_as_their_time_and_never_clash() {
        let d = tempfile::tempdir().unwrap();
        let a = write(d.path(), 1_700_000_000_123_456_789, "png", b"a").unwrap();
        let b = write(d.path(), 1_700_000_000_123_456_789, "png", b"b").unwrap();
        let c = write(d.path(), 999, "jpg", b"c").unwrap();
        assert_ne!(a, b);
        let mut names: Vec<String> = std::fs::read_dir(d.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort_by(|x, y| vo_io::dataset::natural_cmp(x, y));
        assert_eq!(names[0], c.file_name().unwrap().to_string_lossy());
        let m = std::fs::metadata(&a).unwrap().modified().unwrap();
        assert_eq!(
            m.duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos(),
            1_700_000_000_123_456_789
        );
        let r = refusal(d.path(), 5, "encoding \"yuv\"").unwrap();
        assert!(std::fs::read(r).unwrap().starts_with(crate::stages::queued::REFUSED));
    }
}
