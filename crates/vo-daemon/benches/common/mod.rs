//! What the pipeline benches share: the built `vo-daemon` and its `run` command line.

use std::path::{Path, PathBuf};
use std::process::Command;

/// `target/release/vo-daemon`, next to the bench's own `deps/` folder.
pub fn daemon_exe() -> PathBuf {
    let exe = std::env::current_exe().expect("bench executable");
    let d = exe
        .parent()
        .and_then(Path::parent)
        .expect("target dir")
        .join("vo-daemon");
    assert!(d.exists(), "build first: cargo build --release -p vo-daemon");
    d
}

/// `vo-daemon run` on `cam` with `model`, writing `out`, exiting after `idle_s` idle seconds,
/// with `$VO_BENCH_DAEMON_ARGS` (e.g. `--lstm-threads 1`) appended.
pub fn run_command(cam: &Path, model: &Path, out: &Path, idle_s: u32, threads: usize) -> Command {
    let mut c = Command::new(daemon_exe());
    c.arg("run")
        .arg("--camera-dir")
        .arg(cam)
        .arg("--model")
        .arg(model)
        .arg("--out")
        .arg(out)
        .args([
            "--exit-after-idle",
            &idle_s.to_string(),
            "--threads",
            &threads.to_string(),
        ]);
    if let Ok(extra) = std::env::var("VO_BENCH_DAEMON_ARGS") {
        c.args(extra.split_whitespace());
    }
    c
}

/// Processes whose parent is `pid` (the field after the command in /proc/<p>/stat).
#[allow(dead_code)]
pub fn children_of(pid: u32) -> Vec<u32> {
    let parent = |p: u32| -> Option<u32> {
        let stat = std::fs::read_to_string(format!("/proc/{p}/stat")).ok()?;
        stat[stat.rfind(')')? + 2..].split_whitespace().nth(1)?.parse().ok()
    };
    std::fs::read_dir("/proc")
        .map(|r| {
            r.flatten()
                .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
                .filter(|p| parent(*p) == Some(pid))
                .collect()
        })
        .unwrap_or_default()
}

/// Prints the CPU model, the line every bench table starts with.
#[allow(dead_code)]
pub fn print_cpu() {
    println!("{}", vo_testkit::cpu_model());
}
