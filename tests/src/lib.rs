//! Helpers shared by the workspace-level tests in `tests/tests/`.

use std::path::{Path, PathBuf};

pub use vo_testkit::{opt_in, python_with, root, shared_data, skip};

/// Built binaries of the workspace live next to this test's executable.
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test exe");
    let dir = exe.parent().and_then(Path::parent).expect("target dir");
    dir.join(name)
}
