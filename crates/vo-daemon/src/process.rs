//! The daemon's processes: stage children that die with it, and its own signal handling.

use crate::stage_cli::StageCli;
use anyhow::{Context, Result};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::sync::atomic::{AtomicU32, Ordering};

/// The built-in stage executable: `vo-stage` beside this one, else this executable itself
/// (`vo-daemon stage ...`).
pub fn builtin_stage_exe() -> Result<PathBuf> {
    let me = std::env::current_exe().context("cannot find the running executable")?;
    let sibling = me.with_file_name("vo-stage");
    Ok(if sibling.is_file() { sibling } else { me })
}

/// Starts a stage: in its own process group (a terminal's Ctrl-C reaches the daemon only,
/// which then drains) and killed by the kernel if the daemon dies (`PR_SET_PDEATHSIG`), so no
/// stage outlives its daemon to race the next one.
pub fn spawn_stage(exe: &Path, cli: &StageCli) -> Result<Child> {
    let mut c = Command::new(exe);
    if std::env::current_exe().is_ok_and(|me| me == exe) {
        c.arg("stage");
    }
    c.args(cli.to_args()).process_group(0);
    // SAFETY: getpid before fork.
    let parent = unsafe { libc::getpid() };
    // SAFETY: only async-signal-safe calls between fork and exec.
    unsafe {
        c.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // The daemon may have died before the prctl: then nobody would kill us.
            if libc::getppid() != parent {
                libc::_exit(1);
            }
            Ok(())
        });
    }
    c.spawn().with_context(|| format!("cannot start {}", exe.display()))
}

static SIGNALS: AtomicU32 = AtomicU32::new(0);

extern "C" fn on_signal(_: libc::c_int) {
    SIGNALS.fetch_add(1, Ordering::SeqCst);
}

/// SIGINT and SIGTERM are counted (see [`signals`]): the first drains, a second forces.
pub fn install_signal_handlers() {
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: a handler that only touches an atomic.
        unsafe {
            libc::signal(sig, on_signal as *const () as libc::sighandler_t);
        }
    }
}

/// Termination signals received so far.
pub fn signals() -> u32 {
    SIGNALS.load(Ordering::SeqCst)
}

/// `running`, `stopped` (SIGSTOP, a debugger) or `exited`, from /proc.
pub fn proc_state(pid: u32) -> &'static str {
    let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
        return "exited";
    };
    match stat.rfind(')').and_then(|i| stat[i + 2..].chars().next()) {
        Some('T' | 't') => "stopped",
        Some('Z' | 'X') | None => "exited",
        Some(_) => "running",
    }
}
