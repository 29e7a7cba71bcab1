//! Helper threads that stay awake for a moment between calls, for [`crate::vector`].
//!
//! One vector step is 50 to 150 µs of work. A rayon worker parks after a very short spin, and
//! between two `step` calls from Python it usually has: waking it again (a futex wake, and on a
//! virtual machine the wake-up of a halted vCPU) costs tens of µs, a large part of the call.
//! The helpers here instead spin for up to [`SPIN`] after each call before they park, so a
//! training loop's next call finds them running. The calling thread takes part in every call;
//! a helper that has not started by the time the caller has finished is not waited for (the
//! call closes first), so a parked or descheduled helper never delays a call.
//!
//! `rayon` stays the reference implementation (`VectorEnv::new` with `spin = false`); a test
//! checks that both give the same trajectories.
//!
//! The one `unsafe` block is the job pointer: a call publishes a pointer to its closure, which
//! lives on the caller's stack, and [`SpinPool::run`] does not return before every helper that
//! entered the call has left it. Helpers only read the pointer after entering, and entering is
//! only possible while the call is open.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicPtr, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long a helper keeps spinning for the next call after finishing one.
pub const SPIN: Duration = Duration::from_micros(200);

/// The call's state: the number of helpers inside it, and [`CLOSED`] once the caller is done.
const CLOSED: usize = 1 << (usize::BITS - 1);

type Job<'a> = &'a (dyn Fn() + Sync);

struct Shared {
    /// Bumped by every call (and at shutdown): the helpers' wake-up signal.
    epoch: AtomicU64,
    /// Points at the current call's `Job`, on the caller's stack; only read by a helper that
    /// has entered the call (see [`Shared::state`]).
    job: AtomicPtr<()>,
    /// Helpers inside the current call, plus [`CLOSED`]. Between calls it is `CLOSED`.
    state: AtomicUsize,
    /// Helpers parked (or about to park) on `wake`.
    sleepers: AtomicUsize,
    lock: Mutex<()>,
    wake: Condvar,
    stop: AtomicBool,
    /// A job panicked on a helper; the caller panics in turn.
    panicked: AtomicBool,
}

/// `helpers` threads that run each [`SpinPool::run`] job beside the calling thread.
pub struct SpinPool {
    shared: Arc<Shared>,
    handles: Vec<JoinHandle<()>>,
}

impl SpinPool {
    pub fn new(helpers: usize) -> std::io::Result<Self> {
        let shared = Arc::new(Shared {
            epoch: AtomicU64::new(0),
            job: AtomicPtr::new(std::ptr::null_mut()),
            state: AtomicUsize::new(CLOSED),
            sleepers: AtomicUsize::new(0),
            lock: Mutex::new(()),
            wake: Condvar::new(),
            stop: AtomicBool::new(false),
            panicked: AtomicBool::new(false),
        });
        let mut pool = SpinPool {
            shared,
            handles: Vec::with_capacity(helpers),
        };
        for k in 0..helpers {
            let s = Arc::clone(&pool.shared);
            let h = std::thread::Builder::new()
                .name(format!("dlguard-vector-{k}"))
                .spawn(move || helper(&s))?;
            pool.handles.push(h);
        }
        Ok(pool)
    }

    /// Runs `f` on the calling thread and on every helper that wakes up before the calling
    /// thread's `f` returns; returns once all of them have. `f` must therefore be a loop that
    /// takes shared work until none is left (each run may find nothing to do).
    pub fn run(&self, f: &(dyn Fn() + Sync)) {
        let s = &*self.shared;
        let job: Job<'_> = f;
        // Publish the job while the call is still closed, then open it and wake the helpers.
        s.job
            .store(&job as *const Job<'_> as *mut (), Ordering::Release);
        s.state.store(0, Ordering::Release);
        s.epoch.fetch_add(1, Ordering::SeqCst);
        if s.sleepers.load(Ordering::SeqCst) > 0 {
            drop(s.lock.lock().unwrap_or_else(|e| e.into_inner()));
            s.wake.notify_all();
        }
        let mine = catch_unwind(AssertUnwindSafe(f));
        // Close the call and wait for the helpers inside it: after this no helper reads `job`.
        s.state.fetch_or(CLOSED, Ordering::AcqRel);
        while s.state.load(Ordering::Acquire) != CLOSED {
            std::hint::spin_loop();
        }
        s.job.store(std::ptr::null_mut(), Ordering::Relaxed);
        let helper_panicked = s.panicked.swap(false, Ordering::AcqRel);
        if let Err(p) = mine {
            std::panic::resume_unwind(p);
        }
        if helper_panicked {
            panic!("a vector worker thread panicked");
        }
    }
}

impl Drop for SpinPool {
    fn drop(&mut self) {
        let s = &*self.shared;
        s.stop.store(true, Ordering::SeqCst);
        s.epoch.fetch_add(1, Ordering::SeqCst);
        drop(s.lock.lock().unwrap_or_else(|e| e.into_inner()));
        s.wake.notify_all();
        for h in self.handles.drain(..) {
            let _ = h.join();
        }
    }
}

/// A helper's loop: wait for a new call, enter it if it is still open, run the job, leave.
/// It starts from epoch 0, the pool's at creation, so a call or a shutdown that comes before
/// the thread has started is not missed.
fn helper(s: &Shared) {
    let mut seen = 0;
    loop {
        seen = wait_for_call(s, seen);
        if s.stop.load(Ordering::SeqCst) {
            return;
        }
        let mut state = s.state.load(Ordering::Acquire);
        let entered = loop {
            if state & CLOSED != 0 {
                break false;
            }
            match s.state.compare_exchange_weak(
                state,
                state + 1,
                Ordering::AcqRel,
                Ordering::Acquire,
            ) {
                Ok(_) => break true,
                Err(now) => state = now,
            }
        };
        if !entered {
            continue;
        }
        let ptr = s.job.load(Ordering::Acquire) as *const Job<'static>;
        // SAFETY: the call is open and this helper is counted in `state`, so the caller is
        // still inside `run`, which keeps the closure alive and does not return before this
        // helper leaves (the decrement below); `run` stored the pointer before opening.
        let job: Job<'_> = unsafe { *ptr };
        if catch_unwind(AssertUnwindSafe(job)).is_err() {
            s.panicked.store(true, Ordering::Release);
        }
        s.state.fetch_sub(1, Ordering::AcqRel);
    }
}

/// Spins until the epoch moves past `seen` (or for [`SPIN`]), then parks until it does.
/// Shutdown bumps the epoch too.
fn wait_for_call(s: &Shared, seen: u64) -> u64 {
    let start = Instant::now();
    let mut spins = 0u32;
    loop {
        let e = s.epoch.load(Ordering::Acquire);
        if e != seen {
            return e;
        }
        std::hint::spin_loop();
        spins = spins.wrapping_add(1);
        if spins.is_multiple_of(256) && start.elapsed() >= SPIN {
            break;
        }
    }
    s.sleepers.fetch_add(1, Ordering::SeqCst);
    let mut guard = s.lock.lock().unwrap_or_else(|e| e.into_inner());
    let e = loop {
        let e = s.epoch.load(Ordering::SeqCst);
        if e != seen {
            break e;
        }
        guard = s.wake.wait(guard).unwrap_or_else(|e| e.into_inner());
    };
    drop(guard);
    s.sleepers.fetch_sub(1, Ordering::SeqCst);
    e
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every item is taken exactly once, over many calls, whichever threads take part.
    #[test]
    fn every_item_is_done_once_per_call() {
        let pool = SpinPool::new(3).expect("threads");
        for round in 0..2000usize {
            let n = 1 + round % 37;
            let next = AtomicUsize::new(0);
            let done: Vec<AtomicUsize> = (0..n).map(|_| AtomicUsize::new(0)).collect();
            pool.run(&|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(d) = done.get(i) else { break };
                d.fetch_add(1, Ordering::Relaxed);
            });
            assert!(
                done.iter().all(|d| d.load(Ordering::Relaxed) == 1),
                "round {round}"
            );
            if round % 500 == 0 {
                // Let the helpers park, so that the wake-up path is exercised too.
                std::thread::sleep(SPIN * 3);
            }
        }
    }

    /// A pool dropped before its threads have started, or right after one call, shuts down
    /// (a helper that read the epoch only once it ran would miss the shutdown and hang the join).
    #[test]
    fn pools_dropped_at_once_shut_down() {
        for k in 0..300 {
            let pool = SpinPool::new(2).expect("threads");
            if k % 2 == 1 {
                pool.run(&|| {});
            }
        }
    }

    /// A panic on the calling thread's share reaches the caller, and the pool still works.
    #[test]
    fn a_panicking_job_panics_the_caller_and_the_pool_recovers() {
        let pool = SpinPool::new(1).expect("threads");
        let r = catch_unwind(AssertUnwindSafe(|| pool.run(&|| panic!("boom"))));
        assert!(r.is_err());
        let count = AtomicUsize::new(0);
        let next = AtomicUsize::new(0);
        pool.run(&|| {
            while next.fetch_add(1, Ordering::Relaxed) < 10 {
                count.fetch_add(1, Ordering::Relaxed);
            }
        });
        assert_eq!(count.load(Ordering::Relaxed), 10);
    }
}
