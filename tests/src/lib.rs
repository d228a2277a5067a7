//! Helpers shared by the workspace-level tests in `tests/tests/`.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// `../shared/data` (or `$VO_SHARED_DATA`) when present; prints why not otherwise.
pub fn shared_data() -> Option<PathBuf> {
    let p = std::env::var_os("VO_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("../shared/data"));
    if p.is_dir() {
        Some(p)
    } else {
        eprintln!("SKIP: shared data folder {} is absent", p.display());
        None
    }
}

/// A Python that can import `modules` ($VO_PYTHON or .venv), or None with a printed reason.
pub fn python_with(modules: &str) -> Option<PathBuf> {
    let py = std::env::var_os("VO_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join(".venv/bin/python"));
    let ok = Command::new(&py)
        .args(["-c", &format!("import {modules}")])
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    if ok {
        Some(py)
    } else {
        eprintln!(
            "SKIP: no Python with {modules} at {} (tools/test.sh sets up .venv)",
            py.display()
        );
        None
    }
}

/// Built binaries of the workspace live next to this test's executable.
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test exe");
    let dir = exe.parent().and_then(Path::parent).expect("target dir");
    dir.join(name)
}
