//! What the workspace's tests share: where the real data (`../shared/data`) and the Python
//! oracles (`.venv`) are, and skips that cannot pass unseen.
//!
//! A test that lacks what it needs calls [`skip`]: the reason is written straight to the
//! terminal (past the test harness's capture, so `cargo test` shows it), appended to
//! `$VO_SKIP_LOG` (the summary `tools/test.sh` prints), and, when `CI` is set, the test fails
//! instead: CI has the data and the oracles, so a skip there means something is broken.
//! Two kinds never fail: [`opt_in`] (long checks run by hand) and [`cpu_lacks`].

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn announce(test: &str, why: &str) {
    let line = format!("skipped: {test}: {why}");
    let _ = writeln!(std::io::stderr(), "{line}");
    if let Some(log) = std::env::var_os("VO_SKIP_LOG")
        && let Ok(mut f) = std::fs::OpenOptions::new().create(true).append(true).open(log)
    {
        let _ = writeln!(f, "{line}");
    }
}

/// `test` cannot run: says why, visibly; fails under CI (see the crate doc).
pub fn skip(test: &str, why: &str) {
    announce(test, why);
    if std::env::var_os("CI").is_some() {
        panic!("{test}: {why} (CI is set: everything the tests need must be there)");
    }
}

/// A long check that runs only when asked for by `env` (set to anything): says so when it is
/// not, and never fails for it, in CI too (CI does not ask for it; it is run by hand).
pub fn opt_in(test: &str, env: &str, what: &str) -> bool {
    if std::env::var_os(env).is_some() {
        return true;
    }
    announce(test, &format!("set {env}=1 for {what}"));
    false
}

/// This CPU lacks `feature`, which the test is about: says so and is listed with the skips,
/// but does not fail under CI, whose CPU is whatever the machine has (the kernels choose at
/// run time, so a missing feature is not a broken setup).
pub fn cpu_lacks(test: &str, feature: &str) {
    announce(test, &format!("this CPU ({}) has no {feature}", cpu_model()));
}

/// `../shared/data` beside the clone (or `$VO_SHARED_DATA`), else a [`skip`].
pub fn shared_data(test: &str) -> Option<PathBuf> {
    let p = std::env::var_os("VO_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("../shared/data"));
    if p.is_dir() {
        Some(p)
    } else {
        skip(test, &format!("the shared data folder {} is absent", p.display()));
        None
    }
}

/// A Python that can import `modules` (`$VO_PYTHON`, else `.venv`), else a [`skip`].
pub fn python_with(test: &str, modules: &str) -> Option<PathBuf> {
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
        skip(
            test,
            &format!(
                "no Python with {modules} at {} (tools/test.sh sets up .venv)",
                py.display()
            ),
        );
        None
    }
}

/// The CPU's model name (`/proc/cpuinfo`), which every benchmark table starts with: the
/// machines vary between sessions.
pub fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| c.lines().find(|l| l.starts_with("model name")).map(str::to_owned))
        .unwrap_or_else(|| "model name: ?".to_owned())
}
