//! Soak: many synthetic frames fed at full speed through `vo-daemon run` (real processes),
//! with the resident memory of the daemon and of each stage sampled every second. Reports
//! RSS early vs late per process, frames/s over time, and whether anything of ours is left in
//! /dev/shm or iceoryx2's folders afterwards. Writes the samples to `target/tmp/soak-rss.csv`.
//! `cargo build --release -p vo-daemon && cargo bench -p vo-daemon --bench soak -- [FRAMES]
//! [ring]` (default 20000; a small 64 x 64 model, so the run measures the pipeline, not the
//! CNN). `ring`: the feeder deletes frames once they have a pose, as a camera ring buffer
//! would, so the directory stays small and any growth left is the pipeline's own.

mod common;

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

fn ipc_footprint() -> std::collections::HashSet<String> {
    vo_daemon::link::Ipc {
        root: vo_daemon::runtime::RuntimeDir::open().unwrap().ipc_root(),
    }
    .footprint()
}
use vo_engine::DeepVo;
use vo_io::model::ModelConfig;
use vo_io::model::{ModelDir, Preset};
use vo_io::tensors::StoreAs;
use vo_synth::{Drive, SynthConfig, frame_name};

fn rss_kib(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines()
        .find(|l| l.starts_with("VmRSS:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

/// Children of `pid` named by the stage in their command line (`vo-stage --id X cnn …` → `cnn`).
fn stages_of(pid: u32) -> Vec<(u32, String)> {
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Ok(p) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{p}/stat")) else {
            continue;
        };
        let Some(close) = stat.rfind(')') else { continue };
        let ppid = stat[close + 2..]
            .split_whitespace()
            .nth(1)
            .and_then(|s| s.parse::<u32>().ok());
        if ppid == Some(pid) {
            let cmd = std::fs::read(format!("/proc/{p}/cmdline")).unwrap_or_default();
            let args: Vec<String> = cmd
                .split(|b| *b == 0)
                .map(|a| String::from_utf8_lossy(a).into_owned())
                .collect();
            let stage = args
                .iter()
                .find(|a| ["decode", "cnn", "lstm"].contains(&a.as_str()))
                .cloned()
                .unwrap_or_else(|| format!("pid {p}"));
            out.push((p, stage));
        }
    }
    out
}

fn lines(p: &Path) -> usize {
    std::fs::read(p)
        .map(|b| b.iter().filter(|c| **c == b'\n').count())
        .unwrap_or(0)
}

fn main() {
    let n: usize = std::env::args().skip(1).find_map(|s| s.parse().ok()).unwrap_or(20000);
    let ring = std::env::args().any(|a| a == "ring");
    common::daemon_exe();
    let d = tempfile::tempdir().unwrap();
    let (mdir, pngs) = inputs(d.path(), n);
    let cam = d.path().join("cam");
    std::fs::create_dir_all(&cam).unwrap();
    let out = d.path().join("traj.txt");
    let before = ipc_footprint();
    let t0 = Instant::now();
    let mut child = common::run_command(&cam, &mdir, &out, 5, 1)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    let feeder = feeder(cam.clone(), out.clone(), pngs, n, ring);
    // Under target/, so that a run leaves nothing in the source tree.
    let csv_path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("soak-rss.csv");
    let mut csv = std::fs::File::create(&csv_path).unwrap();
    writeln!(csv, "seconds,poses,process,rss_kib").unwrap();
    let mut samples: BTreeMap<String, Vec<(f64, u64)>> = BTreeMap::new();
    let mut progress: Vec<(f64, usize)> = Vec::new();
    while child.try_wait().unwrap().is_none() {
        std::thread::sleep(Duration::from_secs(1));
        let t = t0.elapsed().as_secs_f64();
        let done = lines(&out);
        progress.push((t, done));
        let mut procs = vec![(pid, "daemon".to_string())];
        procs.extend(stages_of(pid));
        for (p, name) in procs {
            if let Some(kib) = rss_kib(p) {
                writeln!(csv, "{t:.1},{done},{name},{kib}").unwrap();
                samples.entry(name).or_default().push((t, kib));
            }
        }
        if progress.len().is_multiple_of(10) {
            eprintln!("{t:6.0} s  {done:6} poses");
        }
    }
    feeder.join().unwrap();
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "daemon: {}", String::from_utf8_lossy(&o.stderr));
    let wall = t0.elapsed().as_secs_f64();
    let poses = lines(&out);
    let events = lines(&out.with_extension("events.jsonl"));
    println!(
        "{n} frames 64x64 through the pipeline in {wall:.0} s{}: {poses} poses, {events} event records",
        if ring {
            " (ring buffer: frames deleted once posed)"
        } else {
            " (all frames kept in the camera directory)"
        }
    );
    assert_eq!((poses, events), (n, n), "every frame exactly once");
    summary(&progress, &samples, n);
    let leaked: Vec<String> = ipc_footprint().difference(&before).cloned().collect();
    println!(
        "left in /dev/shm and iceoryx2's folders after exit: {}",
        if leaked.is_empty() {
            "nothing".to_string()
        } else {
            format!("{leaked:?}")
        }
    );
    println!("RSS samples: {}", csv_path.display());
}

/// The model and the 500 distinct frames (PNG bytes) the soak writes over and over.
fn inputs(dir: &Path, n: usize) -> (std::path::PathBuf, Vec<Vec<u8>>) {
    let mut cfg = ModelConfig::new(Preset::Paper, 64, 64, 16);
    cfg.channels = Some(vo_cnn::TABLE_I_CHANNELS.map(|c| c / 8));
    let mdir = dir.join("model");
    ModelDir::write(&mdir, &cfg, &DeepVo::init_tensors(&cfg, 1, false), StoreAs::F32).unwrap();
    // 500 distinct frames, written over and over under new names: the pipeline sees an
    // endless drive (with a jump every 500 frames, which does not matter here).
    let distinct = 500.min(n);
    let drive = Drive::generate(SynthConfig {
        width: 64,
        height: 64,
        frames: distinct,
        seed: 9,
    })
    .unwrap();
    let pngs: Vec<Vec<u8>> = (0..distinct)
        .map(|k| {
            let p = dir.join("frame.png");
            drive.write_png(k, &p, &mut Vec::new()).unwrap();
            std::fs::read(&p).unwrap()
        })
        .collect();
    (mdir, pngs)
}

/// Feeder: write-then-rename at full speed, never more than 1000 frames ahead of the poses
/// (the camera directory is the buffer; this bounds the disk, not the daemon).
fn feeder(
    cam: std::path::PathBuf,
    out: std::path::PathBuf,
    pngs: Vec<Vec<u8>>,
    n: usize,
    ring: bool,
) -> std::thread::JoinHandle<()> {
    let distinct = pngs.len();
    std::thread::spawn(move || {
        let (mut posed, mut deleted) = (0, 0);
        for k in 0..n {
            // Counting the trajectory's lines costs a read of it: only every 250 frames.
            while k >= posed + 1000 || (k % 250 == 0 && k > 0) {
                posed = lines(&out);
                if k < posed + 1000 {
                    break;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            // Keep the last posed frame: a restart would decode it again as context.
            while ring && deleted + 1 < posed {
                std::fs::remove_file(cam.join(frame_name(deleted))).unwrap();
                deleted += 1;
            }
            let tmp = cam.join(format!(".{k}.tmp"));
            std::fs::write(&tmp, &pngs[k % distinct]).unwrap();
            std::fs::rename(&tmp, cam.join(frame_name(k))).unwrap();
        }
    })
}

/// Throughput in the first and last quarter of the run, and each process's RSS over it.
fn summary(progress: &[(f64, usize)], samples: &BTreeMap<String, Vec<(f64, u64)>>, n: usize) {
    let q = progress.len() / 4;
    if q >= 2 {
        let rate = |a: &[(f64, usize)]| (a[a.len() - 1].1 - a[0].1) as f64 / (a[a.len() - 1].0 - a[0].0);
        let busy: Vec<(f64, usize)> = progress.iter().copied().filter(|p| p.1 < n).collect();
        let q = busy.len() / 4;
        if q >= 2 {
            println!(
                "poses/s: first quarter {:.0}, last quarter {:.0}",
                rate(&busy[..q]),
                rate(&busy[busy.len() - q..])
            );
        }
    }
    println!("process   RSS MiB: first quarter median   last quarter median   max   growth");
    for (name, s) in samples {
        let med = |v: &[(f64, u64)]| {
            let mut x: Vec<u64> = v.iter().map(|p| p.1).collect();
            x.sort();
            x[x.len() / 2] as f64 / 1024.0
        };
        let q = (s.len() / 4).max(1);
        let (a, b) = (med(&s[..q]), med(&s[s.len() - q..]));
        let max = s.iter().map(|p| p.1).max().unwrap_or(0) as f64 / 1024.0;
        println!("  {name:<8} {a:28.1} {b:21.1} {max:6.1} {:+7.1} %", 100.0 * (b - a) / a);
    }
}
