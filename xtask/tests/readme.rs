//! What the README promises a new user, checked against the files that keep the promise.

use std::fs;
use std::path::Path;

fn workspace_file(rel: &str) -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    fs::read_to_string(root.join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// The commands of the README's first code block, in order.
fn readme_commands() -> Vec<String> {
    let readme = workspace_file("README.md");
    let block = readme
        .split("```sh\n")
        .nth(1)
        .and_then(|b| b.split("```").next())
        .expect("the README starts with a sh block");
    block
        .lines()
        .map(|l| l.split('#').next().unwrap().trim().to_string())
        .filter(|l| !l.is_empty())
        .collect()
}

#[test]
fn ci_runs_exactly_the_readmes_two_commands() {
    let mut readme = readme_commands();
    assert_eq!(readme.len(), 2, "{readme:?}");
    assert!(readme[0].starts_with("cargo xtask verify"), "{readme:?}");
    let ci: Vec<String> = workspace_file(".ci/run")
        .lines()
        .map(str::trim)
        .filter(|l| l.starts_with("cargo "))
        .map(str::to_string)
        .collect();
    // CI runs the tests first; the same two commands, word for word
    readme.sort();
    let mut sorted = ci.clone();
    sorted.sort();
    assert_eq!(sorted, readme, ".ci/run runs {ci:?}");
}

/// Slurm sends `--signal=SIG@T` to the job's steps only; a matrix started from the batch
/// shell hears it only with `B:` and when it is that shell (`exec`), or as a step (`srun`).
#[test]
fn the_sbatch_example_delivers_its_early_signal_to_the_matrix() {
    let readme = workspace_file("README.md");
    let script = readme
        .split("```sh\n")
        .find(|b| b.trim_start().starts_with("#!/bin/bash") && b.contains("#SBATCH"))
        .and_then(|b| b.split("```").next())
        .expect("the README has an sbatch example");
    let lines: Vec<&str> = script.lines().map(str::trim).collect();
    let signal = lines
        .iter()
        .find(|l| l.starts_with("#SBATCH --signal="))
        .expect("the example asks for an early signal");
    let launch = lines
        .iter()
        .find(|l| l.contains("xtask matrix"))
        .expect("the example starts the matrix");
    let as_step = launch.starts_with("srun ");
    let as_shell = launch.starts_with("exec ") && signal.starts_with("#SBATCH --signal=B:");
    assert!(
        as_step || as_shell,
        "'{signal}' with '{launch}': the early signal reaches no process of the matrix"
    );
}
