//! Who may steer a running daemon, and how: each daemon has a folder in the private runtime
//! directory (see [`crate::runtime`]), named by its outputs, holding its status file and a
//! `control/` folder of swap requests. Only this user (and root) can write there; the daemon
//! reads a request only if it is a regular file owned by its own user, checks the
//! implementation it names before it drains anything, and records the outcome in its status.

use crate::records::{Status, SwapOutcome, SwapRequest};
use crate::runtime::{RuntimeDir, private_dir, read_own, write_atomic};
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

/// Largest control or status file read.
const MAX_FILE: u64 = 1 << 20;

/// One daemon's folder in the runtime directory.
#[derive(Clone, Debug)]
pub struct DaemonDir {
    pub path: PathBuf,
}

/// `out` made absolute through its (existing) parent folder, as the daemon and the clients
/// both name it.
pub fn absolute(out: &Path) -> Result<PathBuf> {
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let dir = std::fs::canonicalize(parent).with_context(|| format!("cannot resolve {}", parent.display()))?;
    Ok(dir.join(
        out.file_name()
            .with_context(|| format!("{} names no file", out.display()))?,
    ))
}

impl DaemonDir {
    /// The folder of the daemon writing `outs`.
    pub fn for_outputs(rt: &RuntimeDir, outs: &[PathBuf]) -> Result<Self> {
        let mut key = Vec::new();
        for o in outs {
            key.extend_from_slice(absolute(o)?.as_os_str().as_encoded_bytes());
            key.push(0);
        }
        Ok(Self {
            path: rt.daemons().join(vo_io::digest::fingerprint_bytes(&key)),
        })
    }

    pub fn status(&self) -> PathBuf {
        self.path.join("status.json")
    }

    pub fn control(&self) -> PathBuf {
        self.path.join("control")
    }

    /// Decode ends the stream at the next frame boundary once this exists.
    pub fn stop_file(&self) -> PathBuf {
        self.path.join("stop")
    }

    /// Creates the folders (private) and drops requests nobody was there to answer.
    pub fn create(&self) -> Result<()> {
        private_dir(&self.path)?;
        private_dir(&self.control())?;
        for (id, _) in self.requests() {
            tracing::warn!("dropping swap request {id}, made while no daemon ran");
            let _ = std::fs::remove_file(self.control().join(&id));
        }
        let _ = std::fs::remove_file(self.stop_file());
        Ok(())
    }

    /// Requests waiting, oldest first, each parsed or refused (and removed).
    pub fn take_requests(&self) -> Vec<(String, Result<SwapRequest, String>)> {
        let got = self.requests();
        for (id, _) in &got {
            let _ = std::fs::remove_file(self.control().join(id));
        }
        got
    }

    fn requests(&self) -> Vec<(String, Result<SwapRequest, String>)> {
        let Ok(rd) = std::fs::read_dir(self.control()) else {
            return Vec::new();
        };
        let mut ids: Vec<String> = rd
            .flatten()
            .filter_map(|e| e.file_name().to_str().map(str::to_owned))
            .filter(|n| n.ends_with(".json") && !n.starts_with('.'))
            .collect();
        ids.sort();
        ids.into_iter()
            .map(|id| {
                let parsed = match read_own(&self.control().join(&id), MAX_FILE) {
                    Ok(Some(b)) => {
                        serde_json::from_slice::<SwapRequest>(&b).map_err(|e| format!("not a swap request: {e}"))
                    }
                    Ok(None) => Err("vanished".into()),
                    Err(e) => Err(e.to_string()),
                };
                (id, parsed)
            })
            .collect()
    }

    pub fn write_status(&self, st: &Status) -> Result<()> {
        write_atomic(&self.status(), serde_json::to_string_pretty(st)?.as_bytes())?;
        Ok(())
    }

    pub fn read_status(&self) -> Result<Option<Status>> {
        match read_own(&self.status(), MAX_FILE)? {
            Some(b) => {
                Ok(Some(serde_json::from_slice(&b).with_context(|| {
                    format!("{} is not a status file", self.status().display())
                })?))
            }
            None => Ok(None),
        }
    }

    /// Queues a swap request; returns its id.
    pub fn submit(&self, req: &SwapRequest) -> Result<String> {
        let id = format!("{:020}-{}.json", crate::contract::now_ns(), std::process::id());
        write_atomic(&self.control().join(&id), &serde_json::to_vec(req)?)?;
        Ok(id)
    }
}

/// Whether `pid` is a live process (not a zombie).
pub fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .ok()
        .and_then(|s| s.rfind(')').map(|i| !s[i + 2..].starts_with('Z')))
        .unwrap_or(false)
}

/// Every daemon with a status file, running ones first.
pub fn list(rt: &RuntimeDir) -> Vec<(DaemonDir, Status)> {
    let mut out: Vec<(DaemonDir, Status)> = std::fs::read_dir(rt.daemons())
        .map(|r| {
            r.flatten()
                .filter_map(|e| {
                    let d = DaemonDir { path: e.path() };
                    let mut st = d.read_status().ok().flatten()?;
                    st.running &= alive(st.pid);
                    Some((d, st))
                })
                .collect()
        })
        .unwrap_or_default();
    out.sort_by(|a, b| {
        b.1.running
            .cmp(&a.1.running)
            .then(b.1.updated_unix_s.total_cmp(&a.1.updated_unix_s))
    });
    out
}

/// The daemon of `out`, or the only running one.
pub fn find(rt: &RuntimeDir, out: Option<&Path>) -> Result<(DaemonDir, Status)> {
    if let Some(o) = out {
        let want = absolute(o)?;
        return list(rt)
            .into_iter()
            .find(|(_, st)| {
                st.cameras
                    .iter()
                    .any(|c| absolute(Path::new(&c.out)).is_ok_and(|p| p == want))
            })
            .with_context(|| format!("no daemon has written {} (as this user)", o.display()));
    }
    let all = list(rt);
    let running: Vec<_> = all.iter().filter(|(_, st)| st.running).collect();
    match (running.len(), all.first()) {
        (1, _) => Ok(running[0].clone()),
        (0, Some(last)) => Ok(last.clone()),
        (0, None) => bail!(
            "no vo-daemon has run as this user (runtime directory {})",
            rt.path.display()
        ),
        (n, _) => bail!(
            "{n} daemons are running ({}): say which with --out",
            running
                .iter()
                .flat_map(|(_, st)| st.cameras.iter().map(|c| c.out.clone()))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// Waits for the daemon to answer request `id`.
pub fn await_outcome(dir: &DaemonDir, id: &str, timeout: std::time::Duration) -> Result<SwapOutcome> {
    let start = std::time::Instant::now();
    loop {
        if let Some(st) = dir.read_status()? {
            if let Some(o) = st.swaps.iter().find(|o| o.request == id) {
                return Ok(o.clone());
            }
            if !alive(st.pid) {
                bail!("the daemon (pid {}) exited before answering", st.pid);
            }
        }
        if start.elapsed() > timeout {
            bail!("the daemon did not answer within {timeout:?} (it swaps at the next frame boundary)");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
}
