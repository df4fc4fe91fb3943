//! A per-case lock file in the output directory.

use anyhow::{Context, Result};
use std::fs;
use std::path::{Path, PathBuf};

/// A lock on one case, so that two matrix processes on one directory never run it at once.
/// The file holds the owner's pid and host; a lock whose process is gone (same host) is stale
/// and taken over.
pub(super) struct CaseLock(PathBuf);

pub(super) fn host() -> String {
    fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown".into())
}

impl CaseLock {
    /// Ok(None) when another live process holds it.
    pub(super) fn take(out: &Path, id: &str) -> Result<std::result::Result<Self, String>> {
        let path = out.join(format!(".{id}.lock"));
        let me = format!("{} {}\n", std::process::id(), host());
        for _ in 0..2 {
            match fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    use std::io::Write;
                    f.write_all(me.as_bytes())
                        .with_context(|| format!("cannot write {}", path.display()))?;
                    return Ok(Ok(Self(path)));
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let holder = fs::read_to_string(&path).unwrap_or_default();
                    let mut it = holder.split_whitespace();
                    let (pid, h) = (it.next().unwrap_or(""), it.next().unwrap_or(""));
                    let alive = h != host() || Path::new("/proc").join(pid).exists();
                    if alive && !pid.is_empty() {
                        return Ok(Err(format!("running in process {pid} on {h}")));
                    }
                    let _ = fs::remove_file(&path); // stale
                }
                Err(e) => {
                    return Err(anyhow::Error::from(e)
                        .context(format!("cannot create the lock {}", path.display())));
                }
            }
        }
        Ok(Err(format!("cannot take the lock {}", path.display())))
    }
}

impl Drop for CaseLock {
    fn drop(&mut self) {
        let _ = fs::remove_file(&self.0);
    }
}
