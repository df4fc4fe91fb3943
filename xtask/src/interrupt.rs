//! SIGINT and SIGTERM (what Slurm sends before its time limit): the first one asks running
//! work to checkpoint and stop after its current step; a second one ends the process at once.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

static SIGNAL: std::sync::OnceLock<Arc<AtomicUsize>> = std::sync::OnceLock::new();

fn flag() -> &'static Arc<AtomicUsize> {
    SIGNAL.get_or_init(|| Arc::new(AtomicUsize::new(0)))
}

/// Install the handlers (once, before any run starts).
pub fn install() -> std::io::Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let f = flag();
    let pending = Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [SIGINT, SIGTERM] {
        // a signal while one is pending exits at once (128 + signal, as a shell reports it)
        signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, pending.clone())?;
        signal_hook::flag::register(sig, pending.clone())?;
        signal_hook::flag::register_usize(sig, f.clone(), sig as usize)?;
    }
    Ok(())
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
