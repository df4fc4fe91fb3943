//! Where a simulation's parallel passes run.
//!
//! With several threads a simulation owns a rayon pool and hands each pass to it. With one
//! thread that hand-off is pure overhead: the calling thread waits on a latch while the pool's
//! one worker runs the pass, two context switches per pass (thousands in a short 1D run). So
//! when one thread is asked for and the calling thread is already the only worker of its own
//! rayon pool (see [`adopt_calling_thread`]), the passes run in place: a parallel iterator on
//! a one-worker pool's own thread splits into jobs that the same thread runs at once.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// A simulation's pool, or the calling thread's own one-worker pool, with the wall time spent
/// in its passes (the rest of a run's time is the calling thread working alone).
pub struct Pool {
    pool: Option<rayon::ThreadPool>,
    /// Nanoseconds inside [`Pool::install`].
    busy_ns: AtomicU64,
}

impl Pool {
    /// A pool of `threads` threads (0: one per core), or none when `threads == 1` and the
    /// calling thread is the sole worker of the pool it belongs to.
    pub fn new(threads: usize) -> Result<Self, rayon::ThreadPoolBuildError> {
        let pool = match threads == 1 && runs_in_place() {
            true => None,
            false => Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()?,
            ),
        };
        Ok(Self {
            pool,
            busy_ns: AtomicU64::new(0),
        })
    }

    /// Run the pass `f` on the pool (in place when there is none).
    #[inline]
    pub fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        let t0 = Instant::now();
        let r = match &self.pool {
            Some(p) => p.install(f),
            None => f(),
        };
        let ns = t0.elapsed().as_nanos().min(u128::from(u64::MAX)) as u64;
        self.busy_ns.fetch_add(ns, Ordering::Relaxed);
        r
    }

    /// Wall seconds spent in passes so far.
    pub fn pass_seconds(&self) -> f64 {
        self.busy_ns.load(Ordering::Relaxed) as f64 * 1e-9
    }

    pub fn current_num_threads(&self) -> usize {
        self.pool.as_ref().map_or(1, |p| p.current_num_threads())
    }

    /// Whether the passes run on the calling thread, without a hand-off.
    pub fn in_place(&self) -> bool {
        self.pool.is_none()
    }
}

/// Whether the calling thread is the only worker of its rayon pool, so that parallel
/// iterators started on it run on it.
pub fn runs_in_place() -> bool {
    rayon::current_thread_index().is_some() && rayon::current_num_threads() == 1
}

/// Make the calling thread the one worker of rayon's global pool, so that the one-thread
/// simulations it builds afterwards run in place. For a process that runs one simulation on
/// one thread (a command line's `--threads 1`); call it before anything else uses rayon.
/// False when the global pool already exists (the simulations then keep their own pools).
pub fn adopt_calling_thread() -> bool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .use_current_thread()
        .build_global()
        .is_ok()
        && runs_in_place()
}
