//! Embeds the code version: a hash of what builds this binary (the manifests, the lock file and
//! every file under the crates' `src/` and `xtask/assets/`), so that a record or a checkpoint
//! names the code that made it, and editing a report, a test or a doc changes nothing.

#[path = "src/fnv.rs"]
mod fnv;

use std::path::{Path, PathBuf};

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            files(&p, out);
        } else {
            out.push(p);
        }
    }
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask lives one level below the workspace root")
        .to_path_buf();
    let mut inputs = vec![
        root.join("Cargo.toml"),
        root.join("Cargo.lock"),
        root.join("xtask/build.rs"),
    ];
    let crates = [
        "crates/hydro",
        "crates/sph",
        "crates/fvm",
        "problems",
        "xtask",
    ];
    let mut dirs: Vec<PathBuf> = crates.iter().map(|c| root.join(c).join("src")).collect();
    dirs.push(root.join("xtask/assets"));
    inputs.extend(crates.iter().map(|c| root.join(c).join("Cargo.toml")));
    for d in &dirs {
        files(d, &mut inputs);
        println!("cargo::rerun-if-changed={}", d.display());
    }
    for f in &inputs {
        println!("cargo::rerun-if-changed={}", f.display());
    }
    // each file as its path relative to the root, a separator and its bytes, in path order
    let mut named: Vec<(String, &PathBuf)> = inputs
        .iter()
        .map(|p| {
            let rel = p.strip_prefix(&root).unwrap_or(p);
            (rel.to_string_lossy().replace('\\', "/"), p)
        })
        .collect();
    named.sort();
    let mut all = Vec::new();
    for (rel, p) in named {
        let bytes = std::fs::read(p).unwrap_or_default();
        all.extend_from_slice(rel.as_bytes());
        all.push(0);
        all.extend_from_slice(&(bytes.len() as u64).to_le_bytes());
        all.extend_from_slice(&bytes);
    }
    println!(
        "cargo::rustc-env=SPHBENCH_CODE_VERSION=src-{:016x}",
        fnv::hash(&all)
    );
}
