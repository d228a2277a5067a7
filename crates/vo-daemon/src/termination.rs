//! Termination held back while iceoryx2 resources are being made.
//!
//! iceoryx2 0.10 leaves a node or service killed half-made on disk in a state that no dead-node
//! cleanup removes (a node folder with a service tag and no details, a service without its
//! dynamic part). A stage still starting is stopped with SIGTERM, so a stage defers it across
//! [`setting_up`] and ends the moment the last such section closes. A handler, not a signal
//! mask: the mask is per thread, and the kernel hands a process-directed signal to any thread
//! that does not block it (a compute pool's, say).

use std::sync::atomic::{AtomicI32, AtomicU32, Ordering};

static SETTING_UP: AtomicU32 = AtomicU32::new(0);
static DEFERRED: AtomicI32 = AtomicI32::new(0);

extern "C" fn defer_or_end(sig: libc::c_int) {
    if SETTING_UP.load(Ordering::SeqCst) > 0 {
        DEFERRED.store(sig, Ordering::SeqCst);
    } else {
        end_by(sig);
    }
}

/// Ends the process as `sig`'s default action would (the parent sees "killed by signal").
fn end_by(sig: libc::c_int) {
    // SAFETY: signal and raise are async-signal-safe; inside the handler the raised signal
    // stays pending until the handler returns, then takes its default action.
    unsafe {
        libc::signal(sig, libc::SIG_DFL);
        libc::raise(sig);
    }
}

/// From now on SIGTERM and SIGINT wait for any [`setting_up`] section in flight; outside
/// one they end the process at once, as before. For stage processes, which have no other
/// use for these signals (decode's iceoryx2 node installs its own handler later, to drain).
pub fn defer_while_setting_up() {
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: the handler touches two atomics and calls async-signal-safe functions.
        unsafe {
            libc::signal(sig, defer_or_end as *const () as libc::sighandler_t);
        }
    }
}

/// Runs `f` (which makes iceoryx2 resources) with termination deferred; a termination
/// requested meanwhile takes effect when the last section in flight returns. Without
/// [`defer_while_setting_up`] (the daemon counts its signals itself) it only runs `f`.
pub fn setting_up<T>(f: impl FnOnce() -> T) -> T {
    SETTING_UP.fetch_add(1, Ordering::SeqCst);
    let r = f();
    if SETTING_UP.fetch_sub(1, Ordering::SeqCst) == 1 {
        let sig = DEFERRED.swap(0, Ordering::SeqCst);
        if sig != 0 {
            end_by(sig);
        }
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Forks a child that runs `body` with the deferring handler installed and writes what it
    /// reached to a pipe; returns what it wrote and the signal that ended it (0: exited).
    /// The child only makes async-signal-safe calls, as a child of a threaded process must.
    fn in_child(body: fn(libc::c_int)) -> (Vec<u8>, libc::c_int) {
        let mut fds = [0; 2];
        // SAFETY: pipe, fork, waitpid and read on descriptors we made; the child calls only
        // signal, raise, write and _exit (async-signal-safe) and atomics.
        unsafe {
            assert_eq!(libc::pipe(fds.as_mut_ptr()), 0);
            let pid = libc::fork();
            assert!(pid >= 0);
            if pid == 0 {
                libc::close(fds[0]);
                defer_while_setting_up();
                body(fds[1]);
                libc::_exit(0);
            }
            libc::close(fds[1]);
            let mut got = Vec::new();
            let mut buf = [0u8; 64];
            loop {
                let n = libc::read(fds[0], buf.as_mut_ptr().cast(), buf.len());
                if n <= 0 {
                    break;
                }
                got.extend_from_slice(&buf[..n as usize]);
            }
            libc::close(fds[0]);
            let mut status = 0;
            assert_eq!(libc::waitpid(pid, &mut status, 0), pid);
            let sig = if libc::WIFSIGNALED(status) {
                libc::WTERMSIG(status)
            } else {
                0
            };
            (got, sig)
        }
    }

    fn say(fd: libc::c_int, what: &[u8]) {
        // SAFETY: a write of a live slice.
        unsafe {
            libc::write(fd, what.as_ptr().cast(), what.len());
        }
    }

    #[test]
    fn a_termination_during_set_up_waits_for_its_end() {
        let (got, sig) = in_child(|fd| {
            setting_up(|| {
                // SAFETY: a signal to ourselves.
                unsafe { libc::raise(libc::SIGTERM) };
                say(fd, b"made;");
                setting_up(|| say(fd, b"nested;"));
                say(fd, b"still;");
            });
            say(fd, b"after");
        });
        assert_eq!(String::from_utf8_lossy(&got), "made;nested;still;");
        assert_eq!(sig, libc::SIGTERM);
    }

    #[test]
    fn outside_set_up_a_termination_ends_the_process_at_once() {
        let (got, sig) = in_child(|fd| {
            say(fd, b"before;");
            // SAFETY: a signal to ourselves.
            unsafe { libc::raise(libc::SIGINT) };
            say(fd, b"after");
        });
        assert_eq!(String::from_utf8_lossy(&got), "before;");
        assert_eq!(sig, libc::SIGINT);
    }
}
