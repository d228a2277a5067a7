//! Persistent worker threads for the compute crates.
//!
//! Starting threads per call costs ≈ 60 µs each, and worse: a new thread starts on its
//! parent's CPU and the scheduler may take milliseconds to move it, so two "parallel" halves
//! of a short layer run one after the other (measured on this project's 2-vCPU machines:
//! 5 ms + 5 ms of work in 9-10 ms, one run in two). Workers that stay alive keep their CPU.
//!
//! [`run`]`(threads, f)` calls `f(t)` for `t` in `0..threads`, `f(0)` on the caller, the rest
//! on workers of one process-wide pool (grown on demand, never shrunk), and returns when all
//! are done. Calls are serialised: a second caller waits for the first. Between jobs a worker
//! spins for a few microseconds (the next layer is usually that close), then sleeps, so an
//! idle pool takes no CPU from other processes. Threads are still an argument of every
//! compute function; this is only how they are provided.
//!
//! [`Barrier`] separates the phases of one job; [`Items`] hands a phase's work items to
//! whichever thread asks next; [`Disjoint`] hands them their parts of a shared output.

mod disjoint;

pub use disjoint::Disjoint;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Condvar, Mutex, OnceLock};
use std::time::{Duration, Instant};

/// The job being run: a type-erased `&(dyn Fn(usize) + Sync)` valid until every worker has
/// reported done (see [`run`]).
#[derive(Clone, Copy)]
struct Job {
    f: *const (dyn Fn(usize) + Sync + 'static),
    threads: usize,
}

// SAFETY: the pointee is Sync and outlives the job (run waits for every worker).
unsafe impl Send for Job {}

struct Pool {
    /// Serialises callers.
    caller: Mutex<()>,
    state: Mutex<State>,
    wake: Condvar,
    /// Bumped for every job (workers spin on it before sleeping).
    generation: AtomicU64,
    /// Workers still running the current job.
    busy: AtomicUsize,
    /// A worker's part of the current job panicked.
    failed: std::sync::atomic::AtomicBool,
    done: Condvar,
    done_lock: Mutex<()>,
}

struct State {
    job: Option<Job>,
    workers: usize,
}

/// How long an idle worker spins before it sleeps.
const SPIN: Duration = Duration::from_micros(50);

fn pool() -> &'static Pool {
    static POOL: OnceLock<Pool> = OnceLock::new();
    POOL.get_or_init(|| Pool {
        caller: Mutex::new(()),
        state: Mutex::new(State { job: None, workers: 0 }),
        wake: Condvar::new(),
        generation: AtomicU64::new(0),
        busy: AtomicUsize::new(0),
        failed: std::sync::atomic::AtomicBool::new(false),
        done: Condvar::new(),
        done_lock: Mutex::new(()),
    })
}

fn worker(index: usize) {
    let p = pool();
    let mut seen = 0u64;
    loop {
        // Spin a little on the generation, then sleep on the condition variable.
        let start = Instant::now();
        while p.generation.load(Ordering::Acquire) == seen && start.elapsed() < SPIN {
            std::hint::spin_loop();
        }
        let job = {
            let mut st = p.state.lock().expect("pool state");
            while p.generation.load(Ordering::Acquire) == seen {
                st = p.wake.wait(st).expect("pool state");
            }
            seen = p.generation.load(Ordering::Acquire);
            st.job
        };
        let Some(job) = job else { continue };
        if index < job.threads {
            // SAFETY: `run` keeps the closure alive until `busy` drops to zero.
            let f = unsafe { &*job.f };
            if std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(index))).is_err() {
                p.failed.store(true, Ordering::Release);
            }
            if p.busy.fetch_sub(1, Ordering::AcqRel) == 1 {
                let _g = p.done_lock.lock().expect("pool done");
                p.done.notify_all();
            }
        }
    }
}

/// Calls `f(t)` for every `t` in `0..threads` in parallel (see the crate doc).
pub fn run(threads: usize, f: &(dyn Fn(usize) + Sync)) {
    let threads = threads.max(1);
    if threads == 1 {
        return f(0);
    }
    let p = pool();
    let _caller = p.caller.lock().unwrap_or_else(|e| e.into_inner());
    {
        let mut st = p.state.lock().expect("pool state");
        while st.workers + 1 < threads {
            st.workers += 1;
            let index = st.workers;
            std::thread::Builder::new()
                .name(format!("vo-worker-{index}"))
                .spawn(move || worker(index))
                .expect("cannot start a worker thread");
        }
        p.busy.store(threads - 1, Ordering::Release);
        p.failed.store(false, Ordering::Release);
        // SAFETY: the lifetime is erased only until `busy` is zero again, below.
        let f: *const (dyn Fn(usize) + Sync + 'static) = unsafe { std::mem::transmute(f) };
        st.job = Some(Job { f, threads });
        p.generation.fetch_add(1, Ordering::AcqRel);
        p.wake.notify_all();
    }
    // The workers hold the closure until they are done: wait for them even if ours panics.
    let mine = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(0)));
    // Wait for the workers: spin briefly (they usually finish together), then sleep.
    let start = Instant::now();
    while p.busy.load(Ordering::Acquire) > 0 && start.elapsed() < SPIN {
        std::hint::spin_loop();
    }
    let mut g = p.done_lock.lock().expect("pool done");
    while p.busy.load(Ordering::Acquire) > 0 {
        g = p.done.wait_timeout(g, Duration::from_millis(10)).expect("pool done").0;
    }
    drop(g);
    if let Err(e) = mine {
        std::panic::resume_unwind(e);
    }
    if p.failed.swap(false, Ordering::AcqRel) {
        panic!("a worker thread panicked in vo_threads::run");
    }
}

/// A barrier for the `threads` participants of one [`run`]: spins briefly, then yields.
pub struct Barrier {
    threads: usize,
    count: AtomicUsize,
    generation: AtomicUsize,
}

impl Barrier {
    pub fn new(threads: usize) -> Self {
        Self {
            threads: threads.max(1),
            count: AtomicUsize::new(0),
            generation: AtomicUsize::new(0),
        }
    }

    pub fn wait(&self) {
        if self.threads == 1 {
            return;
        }
        let g = self.generation.load(Ordering::Acquire);
        if self.count.fetch_add(1, Ordering::AcqRel) + 1 == self.threads {
            self.count.store(0, Ordering::Release);
            self.generation.fetch_add(1, Ordering::AcqRel);
            return;
        }
        let start = Instant::now();
        while self.generation.load(Ordering::Acquire) == g {
            if start.elapsed() < SPIN {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
    }
}

/// Work items `0..n` handed out, `chunk` at a time, to whichever thread asks next: a thread
/// whose core another process is using takes fewer (static halves wait for the slower one).
/// Every item is taken once; one `Items` serves one phase.
#[derive(Debug, Default)]
pub struct Items(AtomicUsize);

impl Items {
    pub fn new() -> Self {
        Self::default()
    }

    /// Calls `f(i)` for each item of `0..n` this thread takes.
    pub fn each(&self, n: usize, chunk: usize, mut f: impl FnMut(usize)) {
        let chunk = chunk.max(1);
        loop {
            let i0 = self.0.fetch_add(chunk, Ordering::Relaxed);
            if i0 >= n {
                return;
            }
            (i0..(i0 + chunk).min(n)).for_each(&mut f);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_index_runs_once_and_barriers_order_the_phases() {
        for threads in [1, 2, 3, 5] {
            for _ in 0..50 {
                let hits: Vec<AtomicUsize> = (0..threads).map(|_| AtomicUsize::new(0)).collect();
                let phase = AtomicUsize::new(0);
                let b = Barrier::new(threads);
                run(threads, &|t| {
                    hits[t].fetch_add(1, Ordering::SeqCst);
                    b.wait();
                    // Everyone has counted before anyone goes on.
                    assert_eq!(hits.iter().map(|h| h.load(Ordering::SeqCst)).sum::<usize>(), threads);
                    phase.fetch_add(1, Ordering::SeqCst);
                    b.wait();
                    assert_eq!(phase.load(Ordering::SeqCst), threads);
                });
                assert!(hits.iter().all(|h| h.load(Ordering::SeqCst) == 1));
            }
        }
    }

    #[test]
    fn concurrent_callers_are_served_one_after_the_other() {
        let total = AtomicUsize::new(0);
        std::thread::scope(|s| {
            for _ in 0..4 {
                s.spawn(|| {
                    for _ in 0..20 {
                        run(2, &|_| {
                            total.fetch_add(1, Ordering::SeqCst);
                        });
                    }
                });
            }
        });
        assert_eq!(total.load(Ordering::SeqCst), 4 * 20 * 2);
    }

    #[test]
    fn items_are_each_taken_once_by_some_thread() {
        for (n, chunk, threads) in [(0, 4, 2), (1, 4, 3), (37, 4, 2), (100, 1, 3), (9, 0, 2)] {
            let hits: Vec<AtomicUsize> = (0..n).map(|_| AtomicUsize::new(0)).collect();
            let items = Items::new();
            run(threads, &|_| {
                items.each(n, chunk, |i| {
                    hits[i].fetch_add(1, Ordering::SeqCst);
                })
            });
            assert!(
                hits.iter().all(|h| h.load(Ordering::SeqCst) == 1),
                "{n} items, chunk {chunk}"
            );
        }
    }
}
