//! What the daemon trusts on disk, and why: only what no other user can change under it.
//!
//! - A stage executable is run by its canonical path, and only if every directory on the way
//!   to it and every link followed is owned by this user or root and not writable by others
//!   (a sticky folder such as /tmp counts as closed for what it holds of ours), and the file
//!   is a regular executable of ours or root's that nobody else can write. Then nobody else
//!   can make that path lead elsewhere between the check and the exec.
//! - An output's state folder, trajectory and event log must be ours (real files, no links),
//!   the state folder and what it holds closed to others, and the folder holding them not
//!   open to others without the sticky bit (they could swap our files for theirs at any time).

use std::collections::VecDeque;
use std::ffi::OsString;
use std::fs::Metadata;
use std::os::unix::fs::MetadataExt;
use std::path::{Component, Path, PathBuf};

/// Links followed before a path counts as a loop.
const MAX_LINKS: usize = 40;

fn ours_or_root(m: &Metadata) -> bool {
    m.uid() == crate::runtime::euid() || m.uid() == 0
}

/// A folder whose entries only its owner can replace.
fn closed(m: &Metadata) -> bool {
    m.mode() & 0o022 == 0 || m.mode() & 0o1000 != 0
}

fn check_dir(p: &Path, m: &Metadata) -> Result<(), String> {
    if !ours_or_root(m) {
        return Err(format!("{} is a folder owned by uid {}", p.display(), m.uid()));
    }
    if !closed(m) {
        return Err(format!(
            "{} is a folder other users can write (mode {:o})",
            p.display(),
            m.mode() & 0o7777
        ));
    }
    Ok(())
}

fn lstat(p: &Path) -> Result<Metadata, String> {
    std::fs::symlink_metadata(p).map_err(|e| format!("{}: {e}", p.display()))
}

/// The canonical path of an executable that may run as a stage (see the module doc), or why
/// it may not. A relative `path` is taken from the current folder.
pub fn trusted_executable(path: &Path) -> Result<PathBuf, String> {
    let start = std::path::absolute(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut todo: VecDeque<OsString> = parts(&start);
    let mut at = PathBuf::from("/");
    check_dir(&at, &lstat(&at)?)?;
    let mut links = 0;
    while let Some(c) = todo.pop_front() {
        if c == ".." {
            at.pop();
            continue;
        }
        let next = at.join(&c);
        let m = lstat(&next)?;
        if m.file_type().is_symlink() {
            links += 1;
            if links > MAX_LINKS {
                return Err(format!("{}: too many links", path.display()));
            }
            if !ours_or_root(&m) {
                return Err(format!("{} is a link owned by uid {}", next.display(), m.uid()));
            }
            let target = std::fs::read_link(&next).map_err(|e| format!("{}: {e}", next.display()))?;
            if target.is_absolute() {
                at = PathBuf::from("/");
            }
            for p in parts(&target).into_iter().rev() {
                todo.push_front(p);
            }
            continue;
        }
        if todo.is_empty() {
            check_file(&next, &m)?;
            return Ok(next);
        }
        if !m.is_dir() {
            return Err(format!("{} is not a folder", next.display()));
        }
        check_dir(&next, &m)?;
        at = next;
    }
    Err(format!("{} is not a regular file", path.display()))
}

/// The names in `p`, without the root and `.`.
fn parts(p: &Path) -> VecDeque<OsString> {
    p.components()
        .filter_map(|c| match c {
            Component::Normal(n) => Some(n.to_owned()),
            Component::ParentDir => Some("..".into()),
            Component::RootDir | Component::CurDir | Component::Prefix(_) => None,
        })
        .collect()
}

fn check_file(p: &Path, m: &Metadata) -> Result<(), String> {
    if !m.is_file() {
        return Err(format!("{} is not a regular file", p.display()));
    }
    if m.mode() & 0o111 == 0 {
        return Err(format!("{} is not executable", p.display()));
    }
    if !ours_or_root(m) {
        return Err(format!(
            "{} is owned by uid {} (only yours or root's may run as a stage)",
            p.display(),
            m.uid()
        ));
    }
    if m.mode() & 0o022 != 0 {
        return Err(format!(
            "{} is writable by other users (mode {:o})",
            p.display(),
            m.mode() & 0o7777
        ));
    }
    Ok(())
}

/// Refuses an output whose files another user could have planted or could swap: see the
/// module doc. `state` must exist; `files` may not yet.
pub fn check_output(state: &Path, files: &[&Path]) -> Result<(), String> {
    let planted = |p: &Path, why: String| {
        format!(
            "{}: {why}; refusing it (another user may have planted it): remove it or use another --out",
            p.display()
        )
    };
    let parent = match state.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let pm = std::fs::metadata(parent).map_err(|e| format!("{}: {e}", parent.display()))?;
    if !closed(&pm) {
        return Err(planted(
            parent,
            "other users can write this folder and it is not sticky".into(),
        ));
    }
    let m = lstat(state)?;
    if m.file_type().is_symlink() || !m.is_dir() {
        return Err(planted(state, "not a real folder".into()));
    }
    if m.uid() != crate::runtime::euid() || m.mode() & 0o022 != 0 {
        return Err(planted(
            state,
            format!("owned by uid {}, mode {:o}", m.uid(), m.mode() & 0o7777),
        ));
    }
    check_tree(state, 0).map_err(|(p, why)| planted(&p, why))?;
    for f in files {
        match std::fs::symlink_metadata(f) {
            Ok(m) if m.file_type().is_symlink() => return Err(planted(f, "a symbolic link".into())),
            Ok(m) if m.uid() != crate::runtime::euid() => {
                return Err(planted(f, format!("owned by uid {}", m.uid())));
            }
            _ => {}
        }
    }
    Ok(())
}

/// Everything under a state folder: ours, no links, folders closed to others.
fn check_tree(dir: &Path, depth: usize) -> Result<(), (PathBuf, String)> {
    let rd = std::fs::read_dir(dir).map_err(|e| (dir.to_owned(), e.to_string()))?;
    for e in rd.flatten() {
        let p = e.path();
        let m = std::fs::symlink_metadata(&p).map_err(|e| (p.clone(), e.to_string()))?;
        if m.file_type().is_symlink() {
            return Err((p, "a symbolic link in a state folder".into()));
        }
        if m.uid() != crate::runtime::euid() {
            return Err((p, format!("owned by uid {}", m.uid())));
        }
        if m.is_dir() {
            if m.mode() & 0o022 != 0 || depth > 0 {
                return Err((
                    p,
                    format!("a folder open to others or too deep (mode {:o})", m.mode() & 0o7777),
                ));
            }
            check_tree(&p, depth + 1)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    #[test]
    fn executables_must_be_ours_and_closed() {
        let d = tempfile::tempdir().unwrap();
        let exe = d.path().join("stage.sh");
        std::fs::write(&exe, b"#!/bin/sh\n").unwrap();
        assert!(trusted_executable(&exe).unwrap_err().contains("not executable"));
        std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755)).unwrap();
        let canonical = std::fs::canonicalize(&exe).unwrap();
        assert_eq!(trusted_executable(&exe).unwrap(), canonical);
        std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o777)).unwrap();
        assert!(
            trusted_executable(&exe)
                .unwrap_err()
                .contains("writable by other users")
        );
        assert!(trusted_executable(d.path()).unwrap_err().contains("not a regular file"));
        assert!(trusted_executable(&d.path().join("none")).is_err());
    }

    #[test]
    fn links_are_followed_to_the_canonical_path_and_open_folders_refused() {
        let d = tempfile::tempdir().unwrap();
        let bin = d.path().join("bin");
        std::fs::create_dir(&bin).unwrap();
        let exe = bin.join("stage.sh");
        std::fs::write(&exe, b"#!/bin/sh\n").unwrap();
        std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755)).unwrap();
        // A chain of two links, one relative with `..`, one absolute.
        std::os::unix::fs::symlink("../bin/stage.sh", bin.join("one")).unwrap();
        std::os::unix::fs::symlink(bin.join("one"), d.path().join("two")).unwrap();
        let canonical = std::fs::canonicalize(&exe).unwrap();
        assert_eq!(trusted_executable(&d.path().join("two")).unwrap(), canonical);
        // A folder on the way that others may write (not sticky): refused, wherever it is.
        std::fs::set_permissions(&bin, std::fs::Permissions::from_mode(0o777)).unwrap();
        let e = trusted_executable(&d.path().join("two")).unwrap_err();
        assert!(e.contains("other users can write"), "{e}");
        // Sticky, as /tmp: closed for what it holds of ours.
        std::fs::set_permissions(&bin, std::fs::Permissions::from_mode(0o1777)).unwrap();
        assert_eq!(trusted_executable(&exe).unwrap(), canonical);
        // A loop.
        std::os::unix::fs::symlink("loop", d.path().join("loop")).unwrap();
        assert!(
            trusted_executable(&d.path().join("loop"))
                .unwrap_err()
                .contains("too many links")
        );
    }
}
