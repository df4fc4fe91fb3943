//! The lock of a run directory: one process at a time writes a run (`run`, `run --resume`, a
//! matrix case), and no `--force` replaces a run that another process is still writing.
//!
//! The lock is an OS file lock (`flock` through `File::try_lock`) on `.NAME.lock` beside the
//! run directory `NAME`: the kernel releases it when its process ends, however it ends, so
//! there is no stale lock to judge. The file holds the owner's pid and host, for messages only.

use anyhow::{Context, Result};
use std::fs::{self, File};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The lock files this process holds, so that a hard exit (which runs no destructors) can
/// still remove them.
static HELD: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

fn held() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    HELD.lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Remove the files of every lock this process holds (it is about to exit; the kernel
/// releases the locks themselves).
pub fn remove_held() {
    for p in held().iter() {
        let _ = fs::remove_file(p);
    }
}

/// A held lock on one run directory; released (and its file removed) when dropped.
pub struct RunLock {
    path: PathBuf,
    /// Holds the lock for as long as it is open.
    _file: File,
}

pub fn host() -> String {
    fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown".into())
}

/// The lock file of run directory `dir`.
fn lock_path(dir: &Path) -> Result<PathBuf> {
    let dir = std::path::absolute(dir)
        .with_context(|| format!("{}: cannot resolve the path", dir.display()))?;
    let dir: PathBuf = dir.components().collect();
    let (Some(parent), Some(name)) = (dir.parent(), dir.file_name()) else {
        anyhow::bail!("{} must name a directory", dir.display());
    };
    Ok(parent.join(format!(".{}.lock", name.to_string_lossy())))
}

#[cfg(unix)]
fn same_file(a: &fs::Metadata, b: &fs::Metadata) -> bool {
    use std::os::unix::fs::MetadataExt;
    (a.dev(), a.ino()) == (b.dev(), b.ino())
}

#[cfg(not(unix))]
fn same_file(_: &fs::Metadata, _: &fs::Metadata) -> bool {
    true
}

impl RunLock {
    /// Take the lock of `dir`: Ok(Err(holder)) when another process holds it, where holder
    /// says which ("process 123 on node7").
    pub fn take(dir: &Path) -> Result<std::result::Result<Self, String>> {
        let path = lock_path(dir)?;
        if let Some(parent) = path.parent() {
            fs::create_dir_all(parent)
                .with_context(|| format!("cannot create {}", parent.display()))?;
        }
        loop {
            let file = fs::OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .with_context(|| format!("cannot open the lock {}", path.display()))?;
            match file.try_lock() {
                Ok(()) => {}
                Err(fs::TryLockError::WouldBlock) => {
                    // the holder writes its name just after it locks: it may not be there yet
                    let text = fs::read_to_string(&path).unwrap_or_default();
                    let mut it = text.split_whitespace();
                    return Ok(Err(match (it.next(), it.next()) {
                        (Some(pid), Some(h)) => format!("process {pid} on {h}"),
                        _ => "another process".to_string(),
                    }));
                }
                Err(fs::TryLockError::Error(e)) => {
                    return Err(
                        anyhow::Error::from(e).context(format!("cannot lock {}", path.display()))
                    );
                }
            }
            // A holder removes the file before it unlocks: a lock taken on a file that is no
            // longer at the path is worth nothing, so try again on the one that is.
            let here = file.metadata()?;
            if fs::metadata(&path).is_ok_and(|m| same_file(&here, &m)) {
                let mut file = file;
                file.set_len(0)?;
                write!(file, "{} {}", std::process::id(), host())?;
                held().push(path.clone());
                return Ok(Ok(Self { path, _file: file }));
            }
        }
    }

    /// Take the lock of `dir` or say who holds it, as an error that names `what`.
    pub fn acquire(dir: &Path, what: &str) -> Result<Self> {
        let taken =
            Self::take(dir).with_context(|| format!("cannot write to {what} {}", dir.display()))?;
        match taken {
            Ok(lock) => Ok(lock),
            Err(holder) => anyhow::bail!(
                "{what} {} is being written by {holder}: wait for it to end or stop it first \
                 (--force does not replace a run in progress)",
                dir.display()
            ),
        }
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        // removed while still held, so no other process can hold a lock on a file that is gone
        let _ = fs::remove_file(&self.path);
        held().retain(|p| *p != self.path);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_held_lock_refuses_a_second_taker_until_it_is_dropped() {
        let d = std::env::temp_dir().join(format!("sphbench-lock-{}", std::process::id()));
        let run = d.join("R");
        let first = RunLock::take(&run).unwrap().unwrap();
        let holder = RunLock::take(&run).unwrap().err().unwrap();
        assert!(holder.contains(&std::process::id().to_string()), "{holder}");
        drop(first);
        assert!(!d.join(".R.lock").exists());
        let again = RunLock::take(&run).unwrap();
        assert!(again.is_ok());
        drop(again);
        // the file a killed holder left (no process holds its lock any more) is taken over
        fs::write(d.join(".R.lock"), "999999999 elsewhere").unwrap();
        assert!(RunLock::take(&run).unwrap().is_ok());
        fs::remove_dir_all(&d).unwrap();
    }
}
