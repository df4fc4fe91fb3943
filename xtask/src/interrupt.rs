//! SIGINT and SIGTERM (what Slurm sends before its time limit): the first one asks running
//! work to checkpoint and stop after its current step; a second one ends the process at once,
//! after writing the record of every run in progress into its staging directory (status
//! "interrupted", with the run's last periodic checkpoint if it has one, else none), and
//! exits with [`HARD_EXIT`].

use std::collections::BTreeMap;
use std::io::Read;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use crate::record::{RunRecord, write_json};

/// Exit status of a process that a second signal stopped at once.
pub const HARD_EXIT: u8 = 3;

static SIGNAL: std::sync::OnceLock<Arc<AtomicUsize>> = std::sync::OnceLock::new();

fn flag() -> &'static Arc<AtomicUsize> {
    SIGNAL.get_or_init(|| Arc::new(AtomicUsize::new(0)))
}

/// The runs in progress, by staging directory: what a hard exit records for each.
static LIVE: Mutex<BTreeMap<PathBuf, LiveRun>> = Mutex::new(BTreeMap::new());

struct LiveRun {
    out: PathBuf,
    record: RunRecord,
}

fn live() -> MutexGuard<'static, BTreeMap<PathBuf, LiveRun>> {
    LIVE.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Install the handlers (once, before any run starts).
pub fn install() -> std::io::Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let (mut rx, tx) = std::os::unix::net::UnixStream::pair()?;
    for sig in [SIGINT, SIGTERM] {
        signal_hook::flag::register_usize(sig, flag().clone(), sig as usize)?;
        // one byte per signal, counted by the thread below: a handler itself may do no I/O
        signal_hook::low_level::pipe::register(sig, tx.try_clone()?)?;
    }
    std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || {
            let mut seen = 0usize;
            let mut buf = [0u8; 16];
            while let Ok(n) = rx.read(&mut buf) {
                if n == 0 {
                    break;
                }
                seen += n;
                if seen >= 2 {
                    hard_exit();
                }
            }
        })?;
    Ok(())
}

/// Record every run in progress as it stood at its last output, say so, and exit.
fn hard_exit() -> ! {
    // waits for a checkpoint or a final record being written, so neither is left half done
    let runs = live();
    if runs.is_empty() {
        eprintln!("second signal: stopped at once; no run was writing its output");
    }
    for (staging, run) in runs.iter() {
        let mut rec = run.record.clone();
        let ckpt = staging.join(crate::run::CHECKPOINT);
        let resumable = ckpt.is_file();
        rec.checkpoint = resumable.then(|| crate::run::CHECKPOINT.to_string());
        let written = write_json(&staging.join("run.json"), &rec);
        let what = match (&written, resumable) {
            (Err(e), _) => format!("its record could not be written ({e:#})"),
            (Ok(()), true) => format!(
                "recorded in {} with its last periodic checkpoint (--resume {} continues \
                 from there)",
                staging.display(),
                run.out.display()
            ),
            (Ok(()), false) => format!(
                "recorded in {} without a checkpoint: it cannot be continued (--force reruns it)",
                staging.display()
            ),
        };
        eprintln!(
            "second signal: stopped {} at once after {} snapshot(s) (t = {}); {what}",
            run.out.display(),
            rec.snapshots.len(),
            rec.t_reached
        );
    }
    crate::lock::remove_held();
    std::process::exit(i32::from(HARD_EXIT))
}

/// A run in progress, known to the hard exit until it is dropped.
pub struct Live(PathBuf);

impl Live {
    /// Register the run writing into `staging` (to be published as `out`).
    pub fn begin(staging: PathBuf, out: PathBuf, record: RunRecord) -> Self {
        live().insert(staging.clone(), LiveRun { out, record });
        Self(staging)
    }

    /// What a hard exit now records for this run.
    pub fn update(&self, record: RunRecord) {
        if let Some(run) = live().get_mut(&self.0) {
            run.record = record;
        }
    }

    /// Run `f` (a checkpoint, the final record and the swap) with no hard exit in between.
    pub fn critical<R>(&self, f: impl FnOnce() -> R) -> R {
        let _guard = live();
        f()
    }

    /// Run `f` (the final record and the swap) and forget the run, with no hard exit in
    /// between: after the swap there is no staging directory to write into.
    pub fn finish<R>(self, f: impl FnOnce() -> R) -> R {
        let mut guard = live();
        let r = f();
        guard.remove(&self.0);
        r
    }
}

impl Drop for Live {
    fn drop(&mut self) {
        live().remove(&self.0);
    }
}

/// The signal that asked to stop, if any.
pub fn requested() -> Option<i32> {
    match flag().load(Ordering::Relaxed) {
        0 => None,
        s => Some(s as i32),
    }
}

/// Ask to stop as a SIGINT would (the `--interrupt-at-step` test hook).
pub fn request() {
    flag().store(signal_hook::consts::SIGINT as usize, Ordering::Relaxed);
}

/// Exit status of a process stopped by `sig`.
pub fn exit_status(sig: i32) -> u8 {
    (128 + sig).clamp(0, 255) as u8
}
