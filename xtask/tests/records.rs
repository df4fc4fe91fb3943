//! Process-level tests of the built `xtask` binary: run directories, checkpoints and resume,
//! matrix case identity, verify validation, and input checks (issue: records you can trust).

mod common;

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_xtask"));
    c.env_remove("RUST_BACKTRACE");
    c
}

fn scratch(name: &str) -> common::Scratch {
    common::scratch("sphbench-xt", name)
}

fn run(args: &[&str], cwd: &Path) -> Output {
    bin().args(args).current_dir(cwd).output().unwrap()
}

/// `run` of a command line written as one string (arguments without spaces).
fn run_line(line: &str, cwd: &Path) -> Output {
    run(&line.split_whitespace().collect::<Vec<_>>(), cwd)
}

fn code(o: &Output) -> i32 {
    o.status.code().unwrap_or(-1)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn record(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&fs::read_to_string(dir.join("run.json")).unwrap()).unwrap()
}

/// Bad input: exit 2 with one clear line, never a panic.
fn assert_refused(o: &Output, needle: &str) {
    let e = stderr(o);
    assert_eq!(code(o), 2, "stderr: {e}");
    assert!(e.contains(needle), "expected '{needle}' in: {e}");
    assert!(!e.contains("panicked"), "{e}");
}

/// The snapshot files in `dir/snapshots`, sorted.
fn snapshot_files(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = fs::read_dir(dir.join("snapshots"))
        .unwrap()
        .map(|e| format!("snapshots/{}", e.unwrap().file_name().to_string_lossy()))
        .collect();
    v.sort();
    v
}

fn listed_snapshots(dir: &Path) -> Vec<String> {
    record(dir)["snapshots"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap().to_string())
        .collect()
}

fn last_snapshot(dir: &Path) -> Vec<u8> {
    let list = listed_snapshots(dir);
    fs::read(dir.join(list.last().unwrap())).unwrap()
}

#[test]
fn an_occupied_run_directory_is_refused_without_force_and_replaced_whole_with_it() {
    let d = scratch("occupied");
    assert_eq!(
        code(&run(&["run", "sod", "--n", "100", "--out", "D"], &d)),
        0
    );
    let before = fs::read(d.join("D/run.json")).unwrap();
    let o = run(&["run", "sod", "--n", "400", "--out", "D"], &d);
    assert_refused(&o, "--force");
    assert_eq!(fs::read(d.join("D/run.json")).unwrap(), before);
    let o = run(
        &[
            "run", "sod", "--n", "400", "--t-end", "0.1", "--out", "D", "--force",
        ],
        &d,
    );
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let rec = record(&d.join("D"));
    assert_eq!(rec["spec"]["n"], 400);
    // only the new run's files: every snapshot on disk is listed, and the reverse
    assert_eq!(snapshot_files(&d.join("D")), listed_snapshots(&d.join("D")));
    assert!(!d.join(".D.partial").exists());
}

#[test]
fn an_interrupted_forced_rerun_leaves_the_earlier_run_whole_and_resumes() {
    let d = scratch("rerun");
    assert_eq!(
        code(&run(&["run", "sod", "--n", "100", "--out", "D"], &d)),
        0
    );
    let before = fs::read(d.join("D/run.json")).unwrap();
    let o = run(
        &[
            "run",
            "sod",
            "--n",
            "400",
            "--out",
            "D",
            "--force",
            "--interrupt-at-step",
            "20",
        ],
        &d,
    );
    assert_eq!(code(&o), 130, "{}", stderr(&o));
    // the old run is untouched; the new one waits beside it
    assert_eq!(fs::read(d.join("D/run.json")).unwrap(), before);
    assert_eq!(snapshot_files(&d.join("D")), listed_snapshots(&d.join("D")));
    let staged = record(&d.join(".D.partial"));
    assert_eq!(staged["status"], "interrupted");
    let o = run(&["run", "--resume", "D"], &d);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let rec = record(&d.join("D"));
    assert_eq!(
        (rec["status"].as_str(), rec["spec"]["n"].as_u64()),
        (Some("ok"), Some(400))
    );
    assert_eq!(snapshot_files(&d.join("D")), listed_snapshots(&d.join("D")));
    assert!(!d.join("D/checkpoint.bin").exists() && !d.join(".D.partial").exists());
}

#[test]
fn snapshot_names_are_unique_and_sort_in_time_order() {
    let d = scratch("names");
    for (t_end, k) in [("0.00001", "4"), ("0.20001", "2")] {
        let out = format!("D{t_end}");
        let o = run(
            &[
                "run",
                "sod",
                "--n",
                "100",
                "--t-end",
                t_end,
                "--outputs",
                k,
                "--out",
                &out,
            ],
            &d,
        );
        assert_eq!(code(&o), 0, "{}", stderr(&o));
        let dir = d.join(&out);
        let listed = listed_snapshots(&dir);
        let k: usize = k.parse().unwrap();
        assert_eq!(listed.len(), k + 1, "{listed:?}");
        assert_eq!(
            snapshot_files(&dir),
            listed,
            "names collide or are out of order"
        );
        // the time in the name is the snapshot's time, in order
        let times: Vec<f64> = listed
            .iter()
            .map(|n| {
                n.split("-t")
                    .nth(1)
                    .unwrap()
                    .trim_end_matches(".csv")
                    .parse()
                    .unwrap()
            })
            .collect();
        assert!(times.windows(2).all(|w| w[0] < w[1]), "{times:?}");
        assert_eq!(times[k], t_end.parse::<f64>().unwrap());
    }
}

#[test]
fn an_unwritable_output_directory_is_found_before_the_first_step() {
    let d = scratch("unwritable");
    fs::write(d.join("file"), b"x").unwrap();
    // a run that would take hours: the check must come before it
    let clock = Instant::now();
    let o = run(
        &[
            "run", "gresho", "--n", "256", "--t-end", "100", "--out", "file/D",
        ],
        &d,
    );
    assert_refused(&o, "cannot write to --out");
    assert!(clock.elapsed() < Duration::from_secs(60));
    let o = run(&["run", "sod", "--n", "100", "--out", "file"], &d);
    assert_refused(&o, "not a directory");
}

/// Start a 2D run, stop it with `signal` once it has written its first snapshot, and return
/// the exit code.
fn signalled_run(d: &Path, signal: &str, extra: &[&str]) -> i32 {
    let mut args = vec![
        "run",
        "gresho",
        "--n",
        "32",
        "--t-end",
        "1",
        "--threads",
        "1",
        "--out",
        "G",
    ];
    args.extend_from_slice(extra);
    let mut child = bin()
        .args(&args)
        .current_dir(d)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let first = d.join(".G.partial/snapshots/0000-t0.csv");
    let clock = Instant::now();
    while !first.exists() && clock.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    let kill = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    child.wait().unwrap().code().unwrap_or(-1)
}

#[test]
fn sigint_and_sigterm_leave_an_interrupted_record_that_resumes_bit_for_bit() {
    let d = scratch("signals");
    let o = run(
        &[
            "run", "gresho", "--n", "32", "--t-end", "1", "--out", "whole",
        ],
        &d,
    );
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    for (signal, status) in [("-INT", 130), ("-TERM", 143)] {
        let _ = fs::remove_dir_all(d.join("G"));
        assert_eq!(signalled_run(&d, signal, &[]), status, "{signal}");
        let dir = d.join("G");
        let rec = record(&dir);
        assert_eq!(rec["status"], "interrupted", "{signal}");
        let (t, step) = (
            rec["t_reached"].as_f64().unwrap(),
            rec["steps"].as_u64().unwrap(),
        );
        assert!(t > 0.0 && t < 1.0 && step > 0, "t {t}, step {step}");
        assert!(rec["failure"].is_null());
        assert_eq!(snapshot_files(&dir), listed_snapshots(&dir));
        assert!(dir.join("checkpoint.bin").is_file());
        // resumed with another thread count and periodic checkpoints
        let o = run(
            &[
                "run",
                "--resume",
                "G",
                "--threads",
                "2",
                "--checkpoint-every",
                "0.0005",
            ],
            &d,
        );
        assert_eq!(code(&o), 0, "{}", stderr(&o));
        assert_eq!(record(&dir)["status"], "ok");
        assert_eq!(
            last_snapshot(&dir),
            last_snapshot(&d.join("whole")),
            "{signal}"
        );
        assert_eq!(record(&dir)["steps"], record(&d.join("whole"))["steps"]);
        // each process that ran part of it is named, with the step it started from
        let made_on = record(&dir)["made_on"].as_array().unwrap().clone();
        assert_eq!(made_on.len(), 2, "{signal}: {made_on:?}");
        assert_eq!(made_on[0]["from_step"], 0);
        assert_eq!(made_on[1]["from_step"].as_u64(), Some(step), "{signal}");
        assert_eq!(made_on[1]["threads"], 2);
        assert!(made_on.iter().all(|s| {
            s["host"].as_str().is_some_and(|h| !h.is_empty())
                && s["machine_cores"].as_u64().is_some_and(|c| c >= 1)
        }));
        assert_eq!(
            record(&d.join("whole"))["made_on"]
                .as_array()
                .unwrap()
                .len(),
            1
        );
    }
}

/// A step in 1 ..= max chosen afresh each time the tests run (max below the run's step
/// count: an interrupt during the last step finishes the run).
fn random_step(max: u64) -> u64 {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos() as u64;
    1 + (nanos / 1000) % max
}

#[test]
fn a_run_interrupted_at_a_random_step_resumes_bit_for_bit_in_1d_2d_and_3d() {
    let d = scratch("random-resume");
    for (problem, n, scheme, extra, steps) in [
        ("sod", "200", "gsph", vec!["--gradient", "i-ia"], 90),
        ("123", "200", "disph", vec![], 400),
        ("kh", "32", "ssph", vec!["--t-end", "0.2"], 35),
        (
            "square",
            "16",
            "gsph",
            vec!["--t-end", "0.3", "--limiter", "superbee"],
            25,
        ),
        ("sedov", "10", "ssph", vec!["--gradient", "i-ia"], 6),
        ("kh", "32", "fvm", vec!["--t-end", "0.2"], 30),
        ("sedov", "16", "fvm", vec!["--t-end", "0.01"], 20),
    ] {
        let k = random_step(steps);
        let mut base = vec!["run", problem, "--n", n, "--scheme", scheme];
        base.extend(extra.iter().copied());
        let whole = format!("{problem}-{scheme}-whole");
        let cut = format!("{problem}-{scheme}-cut");
        let mut a = base.clone();
        a.extend(["--out", &whole]);
        let o = run(&a, &d);
        assert_eq!(code(&o), 0, "{problem} {scheme}: {}", stderr(&o));
        let ks = k.to_string();
        let mut b = base.clone();
        b.extend(["--out", &cut, "--interrupt-at-step", &ks]);
        let o = run(&b, &d);
        assert_eq!(code(&o), 130, "{problem} step {k}: {}", stderr(&o));
        assert_eq!(record(&d.join(&cut))["steps"].as_u64(), Some(k));
        let o = run(&["run", "--resume", &cut], &d);
        assert_eq!(code(&o), 0, "{}", stderr(&o));
        assert_eq!(
            last_snapshot(&d.join(&cut)),
            last_snapshot(&d.join(&whole)),
            "{problem} interrupted at step {k}"
        );
        let (x, y) = (record(&d.join(&cut)), record(&d.join(&whole)));
        assert_eq!(x["series"], y["series"]);
        assert_eq!(x["metrics"], y["metrics"]);
        assert_eq!(x["counters"], y["counters"]);
    }
}

#[test]
fn paraview_files_are_listed_and_survive_an_interrupt() {
    let d = scratch("paraview");
    let base = [
        "run",
        "kh",
        "--n",
        "16",
        "--t-end",
        "0.2",
        "--outputs",
        "2",
        "--paraview",
    ];
    let o = run(&[&base[..], &["--out", "whole"]].concat(), &d);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let o = run(
        &[&base[..], &["--out", "cut", "--interrupt-at-step", "3"]].concat(),
        &d,
    );
    assert_eq!(code(&o), 130, "{}", stderr(&o));
    let o = run(&["run", "--resume", "cut"], &d);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let listed: Vec<String> = record(&d.join("whole"))["paraview"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap().to_string())
        .collect();
    let stems: Vec<String> = listed_snapshots(&d.join("whole"))
        .iter()
        .map(|s| s.replace("snapshots/", "paraview/").replace(".csv", ".vtu"))
        .chain(["paraview/series.pvd".to_string()])
        .collect();
    assert_eq!(listed, stems);
    assert_eq!(
        record(&d.join("cut"))["paraview"],
        record(&d.join("whole"))["paraview"]
    );
    for f in &listed {
        let (a, b) = (
            fs::read(d.join("whole").join(f)),
            fs::read(d.join("cut").join(f)),
        );
        assert_eq!(a.unwrap(), b.unwrap(), "{f}");
    }
    let pvd = fs::read_to_string(d.join("whole/paraview/series.pvd")).unwrap();
    assert_eq!(pvd.matches("<DataSet ").count(), listed.len() - 1);
    // without the flag there is neither the directory nor the field
    let o = run(
        &[
            "run", "kh", "--n", "16", "--t-end", "0.05", "--out", "plain",
        ],
        &d,
    );
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert!(!d.join("plain/paraview").exists());
    assert!(record(&d.join("plain")).get("paraview").is_none());
}

/// The header and arrays of a checkpoint, re-sealed with a valid checksum (the same hash as
/// the writer: FNV-1a over 8-byte words, then the length).
fn reseal(body: &[u8]) -> Vec<u8> {
    let prime = 0x0000_0100_0000_01b3u64;
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    let mut chunks = body.chunks_exact(8);
    for c in &mut chunks {
        h = (h ^ u64::from_le_bytes(c.try_into().unwrap())).wrapping_mul(prime);
    }
    let mut tail = [0u8; 8];
    tail[..chunks.remainder().len()].copy_from_slice(chunks.remainder());
    h = (h ^ u64::from_le_bytes(tail)).wrapping_mul(prime);
    h = (h ^ body.len() as u64).wrapping_mul(prime);
    let mut out = body.to_vec();
    out.extend_from_slice(&h.to_le_bytes());
    out
}

#[test]
fn corrupt_checkpoints_and_those_of_another_code_version_are_refused() {
    let d = scratch("bad-checkpoint");
    let o = run(
        &[
            "run",
            "sod",
            "--n",
            "100",
            "--out",
            "C",
            "--interrupt-at-step",
            "10",
        ],
        &d,
    );
    assert_eq!(code(&o), 130);
    let path = d.join("C/checkpoint.bin");
    let good = fs::read(&path).unwrap();
    let mut bad = good.clone();
    let mid = bad.len() / 2;
    bad[mid] ^= 1;
    fs::write(&path, &bad).unwrap();
    assert_refused(&run(&["run", "--resume", "C"], &d), "corrupt");
    fs::write(&path, &good[..good.len() - 100]).unwrap();
    assert_refused(&run(&["run", "--resume", "C"], &d), "corrupt");
    // another version: the header names a different code version, checksum intact
    let text = String::from_utf8_lossy(&good).into_owned();
    let at = text.find("\"code_version\":\"").unwrap() + "\"code_version\":\"".len();
    let mut other = good[..good.len() - 8].to_vec();
    other[at] = if other[at] == b'0' { b'1' } else { b'0' };
    fs::write(&path, reseal(&other)).unwrap();
    assert_refused(&run(&["run", "--resume", "C"], &d), "code version");
    // refusals leave the run directory as it was
    assert!(d.join("C/run.json").is_file() && !d.join(".C.partial").exists());
    fs::write(&path, &good).unwrap();
    assert_eq!(code(&run(&["run", "--resume", "C"], &d)), 0);
}

fn results_ids(out: &Path) -> Vec<String> {
    let mut r = csv::Reader::from_path(out.join("results.csv")).unwrap();
    let col = r.headers().unwrap().iter().position(|h| h == "id").unwrap();
    r.records().map(|x| x.unwrap()[col].to_string()).collect()
}

#[test]
fn a_matrix_case_is_done_only_with_the_same_full_spec() {
    let d = scratch("matrix-spec");
    // a t = 0.01 run where the full case belongs
    let o = run(
        &[
            "run",
            "sod",
            "--n",
            "100",
            "--t-end",
            "0.01",
            "--out",
            "M/sod-ssph-std-n100",
        ],
        &d,
    );
    assert_eq!(code(&o), 0);
    let m = [
        "matrix",
        "--problems",
        "sod",
        "--schemes",
        "ssph",
        "--gradients",
        "std",
        "--n",
        "100",
        "--out",
        "M",
    ];
    let o = run(&m, &d);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert!(!stderr(&o).contains("skipped (done)"), "{}", stderr(&o));
    assert_eq!(record(&d.join("M/sod-ssph-std-n100"))["spec"]["t_end"], 0.2);
    // now it is done
    let o = run(&m, &d);
    assert!(stderr(&o).contains("skipped (done)"), "{}", stderr(&o));
}

#[test]
fn results_hold_every_case_in_the_directory() {
    let d = scratch("matrix-results");
    let base = [
        "matrix",
        "--problems",
        "sod",
        "--gradients",
        "std",
        "--n",
        "100",
        "--out",
        "M",
    ];
    let mut a = base.to_vec();
    a.extend(["--schemes", "ssph"]);
    assert_eq!(code(&run(&a, &d)), 0);
    let mut b = base.to_vec();
    b.extend(["--schemes", "disph"]);
    assert_eq!(code(&run(&b, &d)), 0);
    let ids = results_ids(&d.join("M"));
    assert!(ids.contains(&"sod-ssph-std-n100".to_string()), "{ids:?}");
    assert!(ids.contains(&"sod-disph-std-n100".to_string()), "{ids:?}");
}

#[test]
fn a_forced_matrix_keeps_the_previous_record_until_the_new_run_finishes() {
    let d = scratch("matrix-force");
    let m = [
        "matrix",
        "--problems",
        "sod",
        "--schemes",
        "ssph",
        "--gradients",
        "std",
        "--n",
        "200",
        "--out",
        "M",
    ];
    assert_eq!(code(&run(&m, &d)), 0);
    let case = d.join("M/sod-ssph-std-n200");
    let before = fs::read(case.join("run.json")).unwrap();
    let mut forced = m.to_vec();
    forced.extend(["--force", "--interrupt-at-step", "30"]);
    let o = run(&forced, &d);
    assert_eq!(code(&o), 130, "{}", stderr(&o));
    assert_eq!(fs::read(case.join("run.json")).unwrap(), before);
    // forced again: the interrupted rerun continues from its checkpoint
    let mut again = m.to_vec();
    again.push("--force");
    let o = run(&again, &d);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert!(stderr(&o).contains("(resumed)"), "{}", stderr(&o));
    assert_eq!(record(&case)["status"], "ok");
}

#[test]
fn an_interrupted_matrix_case_resumes_from_its_checkpoint() {
    let d = scratch("matrix-resume");
    let m = [
        "matrix",
        "--problems",
        "123",
        "--schemes",
        "gsph",
        "--gradients",
        "i-ia",
        "--limiters",
        "van-leer",
        "--n",
        "200",
        "--out",
        "M",
    ];
    let mut cut = m.to_vec();
    cut.extend(["--interrupt-at-step", "40"]);
    let o = run(&cut, &d);
    assert_eq!(code(&o), 130, "{}", stderr(&o));
    let case = d.join("M/123-gsph-i-ia-van-leer-n200");
    assert_eq!(record(&case)["status"], "interrupted");
    let o = run(&m, &d);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert!(stderr(&o).contains("(resumed)"), "{}", stderr(&o));
    // results.csv says where the case was made: the resumed case has two segments on this
    // host, and the row names the host once
    let rec = record(&case);
    let segments = rec["made_on"].as_array().unwrap();
    assert_eq!(segments.len(), 2, "{segments:?}");
    assert!(segments[1]["from_step"].as_u64().is_some_and(|s| s > 0));
    let host = segments[0]["host"].as_str().unwrap().to_string();
    let table = fs::read_to_string(d.join("M/results.csv")).unwrap();
    let mut lines = table.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let at = |name: &str| header.iter().position(|h| *h == name).unwrap();
    assert_eq!(at("hosts"), at("code_version") + 1);
    let row: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(row[at("hosts")], host);
    assert_eq!(
        row[at("machine_cores")],
        segments[1]["machine_cores"].to_string()
    );
    assert_eq!(row[at("threads")], segments[1]["threads"].to_string());
    let o = run(
        &[
            "run",
            "123",
            "--scheme",
            "gsph",
            "--gradient",
            "i-ia",
            "--n",
            "200",
            "--out",
            "W",
        ],
        &d,
    );
    assert_eq!(code(&o), 0);
    assert_eq!(last_snapshot(&case), last_snapshot(&d.join("W")));
}

#[test]
fn a_case_that_cannot_be_recorded_is_an_error_and_the_matrix_goes_on() {
    let d = scratch("matrix-error");
    fs::create_dir_all(d.join("M")).unwrap();
    fs::write(
        d.join("M/sod-ssph-std-n100"),
        b"a file where a case directory belongs",
    )
    .unwrap();
    let o = run(
        &[
            "matrix",
            "--problems",
            "sod",
            "--schemes",
            "ssph,disph",
            "--gradients",
            "std",
            "--n",
            "100",
            "--out",
            "M",
        ],
        &d,
    );
    assert_eq!(code(&o), 1, "{}", stderr(&o));
    assert!(stderr(&o).contains("could not run"), "{}", stderr(&o));
    assert!(!stderr(&o).contains("panicked"));
    assert_eq!(record(&d.join("M/sod-disph-std-n100"))["status"], "ok");
    let ids = results_ids(&d.join("M"));
    assert!(ids.contains(&"sod-ssph-std-n100".to_string()), "{ids:?}");
}

#[test]
fn a_case_locked_by_a_live_process_is_not_run_twice() {
    let d = scratch("matrix-lock");
    fs::create_dir_all(d.join("M")).unwrap();
    // this test process holds the case's lock as a running matrix would
    let lock = fs::File::create(d.join("M/.sod-ssph-std-n100.lock")).unwrap();
    lock.try_lock().unwrap();
    fs::write(d.join("M/.sod-ssph-std-n100.lock"), "4242 node7").unwrap();
    let o = run_line(
        "matrix --problems sod --schemes ssph --gradients std --n 100 --out M",
        &d,
    );
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert!(
        stderr(&o).contains("skipped (process 4242 on node7)"),
        "{}",
        stderr(&o)
    );
    assert!(!d.join("M/sod-ssph-std-n100").exists());
    // a lock file left by a process that is gone (no lock held on it) does not stop the case
    drop(lock);
    let o = run_line(
        "matrix --problems sod --schemes ssph --gradients std --n 100 --out M",
        &d,
    );
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert_eq!(record(&d.join("M/sod-ssph-std-n100"))["status"], "ok");
    assert!(!d.join("M/.sod-ssph-std-n100.lock").exists());
}

fn bounds_file(d: &Path, claim_problem: &str, metric: &str, max: &str) -> PathBuf {
    let text = format!(
        r#"{{"about": "test", "cases": [
            {{"problem": "sod", "scheme": "ssph", "gradient": "std", "n": 100, "quick": true,
              "max": {max}, "rationale": "test"}}],
          "claims": [
            {{"problem": "{claim_problem}", "scheme": "ssph", "gradient": "std", "metric": "{metric}",
              "n_low": 100, "n_high": 200, "max_ratio": 0.8, "quick": true, "rationale": "test"}}]}}"#
    );
    let p = d.join(format!("bounds-{claim_problem}-{metric}.json"));
    fs::write(&p, text).unwrap();
    p
}

#[test]
fn verify_refuses_unknown_names_and_empty_bounds_before_running_anything() {
    let d = scratch("verify");
    for (problem, metric, max, needle) in [
        (
            "sdo",
            "l1_rho",
            r#"{"l1_rho": 1.0}"#,
            "unknown problem 'sdo'",
        ),
        (
            "sod",
            "l1_rhoo",
            r#"{"l1_rho": 1.0}"#,
            "no metric 'l1_rhoo'",
        ),
        ("sod", "l1_rho", r#"{}"#, "no bound"),
        ("sod", "l1_rho", r#"{"l1_pp": 1.0}"#, "no metric 'l1_pp'"),
    ] {
        let b = bounds_file(&d, problem, metric, max);
        let o = run(&["verify", "--quick", "--bounds", b.to_str().unwrap()], &d);
        assert_refused(&o, needle);
        assert!(!stdout(&o).contains("sod-ssph"), "ran before validating");
    }
    // a valid file: the claim's cases run although only one is listed
    let b = bounds_file(&d, "sod", "l1_rho", r#"{"l1_rho": 1.0}"#);
    let o = run(&["verify", "--quick", "--bounds", b.to_str().unwrap()], &d);
    assert_eq!(code(&o), 0, "{}{}", stdout(&o), stderr(&o));
    assert!(stdout(&o).contains("sod-ssph-std-n200"), "{}", stdout(&o));
    assert!(
        stdout(&o).contains("claim: sod l1_rho: ssph std n=200 / n=100 = "),
        "{}",
        stdout(&o)
    );
    // one method against another at one n; a claim of neither or both forms is refused
    let claim = |extra: &str, max: f64| {
        format!(
            r#"{{"about": "test", "cases": [
            {{"problem": "sod", "scheme": "ssph", "gradient": "std", "n": 100, "quick": true,
              "max": {{"l1_rho": 1.0}}, "rationale": "test"}}],
          "claims": [
            {{"problem": "sod", "scheme": "gsph", "gradient": "i-ia", "limiter": "van-leer",
              "metric": "l1_rho", {extra} "max_ratio": {max}, "quick": true, "rationale": "test"}}]}}"#
        )
    };
    let than = r#""n": 100, "than": {"scheme": "ssph", "gradient": "std"},"#;
    for (extra, max, status, needle) in [
        (
            than,
            1.0,
            0,
            "claim: sod l1_rho: gsph i-ia van-leer / ssph std at n=100 = ",
        ),
        (than, 0.01, 1, "FAIL"),
        ("", 1.0, 2, "give either n_low and n_high"),
        (
            r#""n": 100, "n_low": 100, "n_high": 200, "than": {"scheme": "ssph", "gradient": "std"},"#,
            1.0,
            2,
            "give either",
        ),
        (
            r#""n": 100, "than": {"scheme": "gsph", "gradient": "i-ia", "limiter": "van-leer"},"#,
            1.0,
            2,
            "compares a run with itself",
        ),
    ] {
        let b = d.join("bounds-than.json");
        fs::write(&b, claim(extra, max)).unwrap();
        let o = run(&["verify", "--quick", "--bounds", b.to_str().unwrap()], &d);
        let all = format!("{}{}", stdout(&o), stderr(&o));
        assert_eq!(code(&o), status, "{extra}: {all}");
        assert!(all.contains(needle), "{extra}: {all}");
    }
}

#[test]
fn inputs_are_checked_with_messages_that_name_the_flag() {
    let d = scratch("inputs");
    let cases: [(&[&str], &str); 13] = [
        (&["run", "sod", "--n", "1000000000", "--out", "D"], "memory"),
        (
            &[
                "exact",
                "riemann",
                "--left",
                "1,0,1",
                "--right",
                "0.125,0,0.1",
                "--t",
                "0.2",
                "--x0",
                "NaN",
            ],
            "--x0",
        ),
        (
            &[
                "exact", "riemann", "--left", "1,0,NaN", "--right", "1,0,1", "--t", "0.1",
            ],
            "--left",
        ),
        (&["run", "sod", "--t-end", "-1", "--out", "D"], "--t-end"),
        (
            &["run", "sod", "--outputs", "-0", "--out", "D"],
            "--outputs",
        ),
        (
            &["run", "sod", "--threads", "-2", "--out", "D"],
            "--threads",
        ),
        (
            &["run", "sod", "--kappa-max", "10", "--out", "D"],
            "--kappa-max",
        ),
        (
            &[
                "run",
                "sod",
                "--gradient",
                "i-ia",
                "--kappa-max",
                "0.5",
                "--out",
                "D",
            ],
            "--kappa-max",
        ),
        (
            &["run", "sod", "--neighbours", "3", "--out", "D"],
            "--neighbours",
        ),
        (&["matrix", "--jobs", "-1"], "--jobs"),
        (
            &[
                "run",
                "sod",
                "--scheme",
                "fvm",
                "--gradient",
                "std",
                "--out",
                "D",
            ],
            "--gradient",
        ),
        (
            &[
                "run",
                "sod",
                "--scheme",
                "fvm",
                "--limiter",
                "minmod",
                "--out",
                "D",
            ],
            "--limiter",
        ),
        (&["run", "sod", "--scheme", "mesh", "--out", "D"], "fvm"),
    ];
    for (args, needle) in cases {
        let o = run(args, &d);
        assert_refused(&o, needle);
        assert!(
            !stderr(&o).contains("unexpected argument"),
            "{}",
            stderr(&o)
        );
    }
    // nothing was left behind by the refused runs
    assert!(!d.join("D").exists() && !d.join(".D.partial").exists());
}

#[test]
fn too_many_threads_warn_and_the_per_core_figure_uses_the_cores_there_are() {
    let d = scratch("threads");
    let o = run(
        &["run", "sod", "--n", "100", "--threads", "64", "--out", "D"],
        &d,
    );
    assert_eq!(code(&o), 0);
    assert!(
        stderr(&o).contains("warning: --threads 64"),
        "{}",
        stderr(&o)
    );
    let rec = record(&d.join("D"));
    let cores = std::thread::available_parallelism().unwrap().get() as u64;
    assert_eq!(rec["cores_used"].as_u64(), Some(cores.min(64)));
    let per_core = rec["particle_updates_per_second_per_core"]
        .as_f64()
        .unwrap();
    let total = rec["particles"].as_f64().unwrap() * rec["steps"].as_f64().unwrap()
        / rec["wall_seconds"].as_f64().unwrap();
    assert!((per_core * cores as f64 / total - 1.0).abs() < 1e-9);
}

/// run.json's `phase_seconds` accounts for the solver's wall time: set-up plus the solver's
/// phases are the recorded `wall_seconds` (only the driver's loop between steps is in
/// neither), each phase's serial part is within it, and output is the harness's own.
#[test]
fn phase_seconds_account_for_the_run_time() {
    let d = scratch("phases");
    for threads in ["1", "2"] {
        let o = run(
            &[
                "run",
                "sod",
                "--n",
                "400",
                "--threads",
                threads,
                "--out",
                "D",
                "--force",
            ],
            &d,
        );
        assert_eq!(code(&o), 0, "{}", stderr(&o));
        let rec = record(&d.join("D"));
        let phases = rec["phase_seconds"].as_object().unwrap();
        let names: Vec<&str> = phases.keys().map(|k| k.as_str()).collect();
        assert_eq!(
            names,
            [
                "density",
                "forces",
                "gradients",
                "integrate",
                "output",
                "reorder",
                "search",
                "setup",
                "timestep"
            ]
        );
        let mut solver = 0.0;
        for (name, t) in phases {
            let (all, serial) = (
                t["seconds"].as_f64().unwrap(),
                t["serial_seconds"].as_f64().unwrap(),
            );
            assert!(all >= 0.0 && serial >= 0.0 && serial <= all, "{name}: {t}");
            if name != "output" {
                solver += all;
            }
        }
        assert!(phases["forces"]["seconds"].as_f64().unwrap() > 0.0);
        let wall = rec["wall_seconds"].as_f64().unwrap();
        assert!(
            solver <= wall * 1.001 && solver >= 0.9 * wall - 0.02,
            "threads {threads}: phases {solver} s against wall {wall} s"
        );
    }
}

#[test]
fn paths_and_the_recorded_commit_do_not_depend_on_the_working_directory() {
    let d = scratch("paths");
    // another git repository as the working directory
    let git = |args: &[&str]| {
        Command::new("git")
            .args(args)
            .current_dir(&d)
            .output()
            .unwrap()
    };
    git(&["init", "-q"]);
    git(&[
        "-c",
        "user.name=t",
        "-c",
        "user.email=t@t",
        "commit",
        "-q",
        "--allow-empty",
        "-m",
        "x",
    ]);
    let theirs = String::from_utf8(git(&["rev-parse", "HEAD"]).stdout).unwrap();
    let o = run(&["verify", "--check"], &d);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert_eq!(
        code(&run(&["run", "sod", "--n", "100", "--out", "D"], &d)),
        0
    );
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let ours = Command::new("git")
        .args(["rev-parse", "HEAD"])
        .current_dir(root)
        .output()
        .unwrap();
    let ours = String::from_utf8(ours.stdout).unwrap();
    let recorded = record(&d.join("D"))["git_commit"]
        .as_str()
        .unwrap()
        .to_string();
    assert!(recorded.starts_with(ours.trim()), "{recorded} vs {ours}");
    assert!(!recorded.starts_with(theirs.trim()));
}

#[test]
fn a_numerical_failure_is_one_line_on_stderr_and_a_record() {
    let d = scratch("failure");
    // 123 with j-IA GSPH is one of the study's known failures
    let o = run(
        &[
            "run",
            "123",
            "--scheme",
            "gsph",
            "--gradient",
            "j-ia",
            "--n",
            "200",
            "--out",
            "F",
        ],
        &d,
    );
    assert_eq!(code(&o), 1);
    let e = stderr(&o);
    let lines: Vec<&str> = e
        .lines()
        .filter(|l| l.contains("numerical failure"))
        .collect();
    assert_eq!(lines.len(), 1, "{e}");
    assert!(lines[0].contains("step") && lines[0].contains("t = "));
    let rec = record(&d.join("F"));
    assert_eq!(rec["status"], "failed");
    assert!(
        rec["failure"]["reason"]
            .as_str()
            .unwrap()
            .contains("internal energy")
    );
}

#[test]
fn npz_and_csv_snapshots_measure_back_to_the_recorded_metrics() {
    let d = scratch("formats");
    for format in ["npz", "csv"] {
        let args = [
            "run",
            "sedov",
            "--n",
            "10",
            "--t-end",
            "0.002",
            "--outputs",
            "2",
            "--format",
            format,
            "--threads",
            "1",
            "--out",
            format,
        ];
        let o = run(&args, &d);
        assert_eq!(code(&o), 0, "{}", stderr(&o));
        let dir = d.join(format);
        assert_eq!(record(&dir)["spec"]["snapshot_format"], format);
        let files = listed_snapshots(&dir);
        assert_eq!(files.len(), 3);
        assert!(
            files.iter().all(|f| f.ends_with(&format!(".{format}"))),
            "{files:?}"
        );
        assert_eq!(snapshot_files(&dir), files);
        let m = run(&["measure", format], &d);
        assert_eq!(code(&m), 0, "{}{}", stdout(&m), stderr(&m));
        assert!(
            stdout(&m).contains("reproduced bit for bit"),
            "{}",
            stdout(&m)
        );
    }
    // a snapshot that is not what the record says: measured, and the difference reported
    let list = listed_snapshots(&d.join("npz"));
    fs::copy(
        d.join("npz").join(&list[1]),
        d.join("npz").join(list.last().unwrap()),
    )
    .unwrap();
    let m = run(&["measure", "npz"], &d);
    assert_eq!(code(&m), 1, "{}", stdout(&m));
    assert!(stdout(&m).contains("differs"));
    // a broken file is an error naming it, not a panic
    fs::write(d.join("npz").join(&list[0]), b"PK\x03\x04 not really").unwrap();
    assert_refused(&run(&["measure", "npz"], &d), &list[0]);
}

#[test]
fn two_shards_and_collect_give_the_unsharded_results_table() {
    let d = scratch("shards");
    let sel = [
        "--problems",
        "sod,123",
        "--schemes",
        "ssph,gsph",
        "--gradients",
        "std,i-ia",
        "--limiters",
        "van-leer",
        "--riemann",
        "exact",
        "--n",
        "100",
    ];
    for (shard, out) in [("1/2", "A"), ("2/2", "B")] {
        let mut args = vec!["matrix", "--shard", shard, "--out", out];
        args.extend(sel);
        let o = run(&args, &d);
        assert_eq!(code(&o), 0, "{}", stderr(&o));
    }
    let (a, b) = (results_ids(&d.join("A")), results_ids(&d.join("B")));
    assert!(!a.is_empty() && !b.is_empty(), "{a:?} {b:?}");
    assert!(a.iter().all(|id| !b.contains(id)), "{a:?} {b:?}");
    let mut args = vec!["collect", "A", "B", "--out", "C"];
    args.extend(sel);
    let o = run(&args, &d);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert!(
        stdout(&o).contains("8 record(s) from 2 directories; 0 of"),
        "{}",
        stdout(&o)
    );
    // the same records in one directory: the matrix skips every case and tabulates them
    fs::create_dir_all(d.join("ALL")).unwrap();
    for id in a.iter().chain(&b) {
        let from = if a.contains(id) { "A" } else { "B" };
        fs::rename(d.join(from).join(id), d.join("ALL").join(id)).unwrap();
    }
    let mut args = vec!["matrix", "--out", "ALL"];
    args.extend(sel);
    let o = run(&args, &d);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert!(stderr(&o).contains("8/8]") && stderr(&o).contains("skipped (done)"));
    for f in ["results.csv", "results.json"] {
        assert_eq!(
            fs::read(d.join("C").join(f)).unwrap(),
            fs::read(d.join("ALL").join(f)).unwrap(),
            "{f}"
        );
    }
    let o = run(&["collect", "nowhere", "--out", "C"], &d);
    assert_eq!(code(&o), 2, "{}", stderr(&o));
    assert!(
        stderr(&o).contains("nowhere is not a directory"),
        "{}",
        stderr(&o)
    );
}

/// `exact` of any size has no checkpoint to write: SIGTERM ends it at once (the handlers of
/// the simulation commands used to swallow it, and a billion-point profile ran on).
#[test]
fn exact_ends_at_once_on_sigterm() {
    use std::os::unix::process::ExitStatusExt;
    let mut child = bin()
        .args(
            "exact riemann --left 1,0,1 --right 0.125,0,0.1 --t 0.2 --n 1000000000"
                .split_whitespace(),
        )
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let kill = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let clock = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if clock.elapsed() > Duration::from_secs(10) {
            child.kill().unwrap();
            panic!("exact still running 10 s after SIGTERM");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(status.signal(), Some(15), "{status:?}");
}

/// A size listed twice in a preset would run each of its cases twice: refused before any run.
#[test]
fn a_preset_listing_a_size_twice_is_refused_before_running() {
    let d = scratch("preset-twice");
    fs::write(
        d.join("twice.toml"),
        "description = \"x\"\n[[problem]]\nname = \"sod\"\nn = [100, 100]\n",
    )
    .unwrap();
    let o = run_line("matrix --preset twice.toml --out M", &d);
    assert_refused(&o, "n lists 100 twice");
    assert!(!d.join("M").exists(), "wrote before refusing");
}

/// The matrix warns of more threads than cores as `run` does.
#[test]
fn matrix_warns_of_more_threads_than_cores() {
    let d = scratch("matrix-threads");
    fs::write(
        d.join("one.toml"),
        "description = \"x\"\n[[problem]]\nname = \"sod\"\nn = [100]\ncombinations = [\"ssph-std\"]\n",
    )
    .unwrap();
    let o = run_line("matrix --preset one.toml --threads 64 --out M", &d);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert!(
        stderr(&o).contains("warning: --threads 64 is more than this machine's"),
        "{}",
        stderr(&o)
    );
}

/// `--checkpoint-every` checkpoints also when each output interval is a single step (the step
/// callback's break cannot stop a step short of its output there).
#[test]
fn periodic_checkpoints_happen_with_one_step_per_output() {
    let d = scratch("every-step");
    let o = run_line(
        "run sod --n 100 --outputs 400 --threads 1 --checkpoint-every 0.000001 --out S",
        &d,
    );
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let steps = record(&d.join("S"))["steps"].as_u64().unwrap();
    let outputs = listed_snapshots(&d.join("S")).len() as u64;
    assert!(steps < 2 * outputs, "{steps} steps for {outputs} outputs");
    let checkpoints = stderr(&o).matches("checkpoint at step").count();
    assert!(
        checkpoints > 10,
        "{checkpoints} checkpoints in {steps} steps: {}",
        stderr(&o)
    );
}

/// A stop asked for at the last step finds the run finished: exit 0, status ok, no hint to
/// resume (it used to exit 130 and point at a --resume that then refused the finished run).
#[test]
fn a_signal_at_the_last_step_leaves_a_finished_run() {
    let d = scratch("last-step");
    let o = run_line("run sod --n 100 --threads 1 --out W", &d);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let last = record(&d.join("W"))["steps"].as_u64().unwrap();
    let line = format!("run sod --n 100 --threads 1 --out L --interrupt-at-step {last}");
    let o = run_line(&line, &d);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert!(!stderr(&o).contains("--resume"), "{}", stderr(&o));
    assert_eq!(record(&d.join("L"))["status"], "ok");
    assert_eq!(last_snapshot(&d.join("L")), last_snapshot(&d.join("W")));
}

/// `exact sedov` refuses what it cannot write: a profile too large to hold, and parameters
/// whose solution overflows or underflows double precision (it printed rows of inf).
#[test]
fn exact_sedov_refuses_sizes_and_parameters_it_cannot_represent() {
    let d = scratch("exact-sedov");
    for (args, needle) in [
        ("--n 1000000000", "--n must be at most 10000000"),
        ("--n 0", "must be a whole number >= 1"),
        ("--gamma 1.0001", "not representable"),
        ("--e0 1e300 --t 1e-300", "not representable"),
        ("--t 0", "must be a positive number"),
    ] {
        let o = run_line(&format!("exact sedov {args}"), &d);
        assert_refused(&o, needle);
        assert!(o.stdout.is_empty(), "{args} wrote {}", stdout(&o));
    }
    let o = run_line("exact sedov --n 50", &d);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert!(!stdout(&o).contains("inf") && stdout(&o).lines().count() == 53);
}

/// A process killed while writing leaves `.NAME.PID.tmp` files; a resume removes them instead
/// of carrying them into the finished run.
#[test]
fn a_resume_drops_the_temporary_files_of_a_killed_writer() {
    let d = scratch("tmp-files");
    let o = run_line("run sod --n 100 --threads 1 --out W", &d);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let o = run_line(
        "run sod --n 100 --threads 1 --out C --interrupt-at-step 20",
        &d,
    );
    assert_eq!(code(&o), 130, "{}", stderr(&o));
    let c = d.join("C");
    let left = [
        c.join(".run.json.4242.tmp"),
        c.join("snapshots/.0003-t0.15.csv.4242.tmp"),
    ];
    for f in &left {
        fs::write(f, b"half written").unwrap();
    }
    let o = run_line("run --resume C", &d);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    for f in &left {
        assert!(!f.exists(), "{} was carried into the run", f.display());
    }
    assert_eq!(last_snapshot(&c), last_snapshot(&d.join("W")));
}

/// Wait (up to two minutes) until `path` exists.
fn wait_for(path: &Path) {
    let clock = Instant::now();
    while !path.exists() && clock.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(path.exists(), "{} never appeared", path.display());
}

fn spawn_line(line: &str, cwd: &Path) -> std::process::Child {
    bin()
        .args(line.split_whitespace())
        .current_dir(cwd)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Issue 28, items 1 and 6: a second process on a run directory that another is writing is
/// refused, `--force` included, and the live run finishes whole.
#[test]
fn a_run_directory_being_written_is_refused_even_with_force() {
    let d = scratch("live-force");
    let first = spawn_line(
        "run square --n 32 --scheme gsph --gradient i-ia --outputs 3 --threads 1 --out G",
        &d,
    );
    wait_for(&d.join(".G.partial/snapshots/0000-t0.csv"));
    let o = run_line("run sod --n 300 --threads 1 --force --out G", &d);
    assert_refused(&o, "is being written by process");
    assert!(stderr(&o).contains("--force does not replace a run in progress"));
    let o = run_line("run sod --n 300 --threads 1 --out G", &d);
    assert_refused(&o, "is being written by process");
    let out = first.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let g = d.join("G");
    assert_eq!(record(&g)["spec"]["problem"], "square");
    assert_eq!(listed_snapshots(&g), snapshot_files(&g));
    assert_eq!(listed_snapshots(&g).len(), 4);
    assert!(!d.join(".G.lock").exists());
}

/// Issue 28, item 2: two resumes of one interrupted run at once continue it once.
#[test]
fn two_resumes_at_once_continue_the_run_once() {
    let d = scratch("two-resumes");
    let o = run_line("run sod --n 2000 --outputs 4 --threads 1 --out W", &d);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let o = run_line(
        "run sod --n 2000 --outputs 4 --threads 1 --interrupt-at-step 100 --out G",
        &d,
    );
    assert_eq!(code(&o), 130, "{}", stderr(&o));
    let a = spawn_line("run --resume G --threads 1", &d);
    let b = spawn_line("run --resume G --threads 1", &d);
    let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    let mut codes = [a.status.code().unwrap(), b.status.code().unwrap()];
    codes.sort();
    let text = format!(
        "{}\n{}",
        String::from_utf8_lossy(&a.stderr),
        String::from_utf8_lossy(&b.stderr)
    );
    assert_eq!(codes, [0, 2], "{text}");
    // the loser either found the lock held or, later, nothing left to resume
    assert!(
        text.contains("is being written by") || text.contains("nothing to resume"),
        "{text}"
    );
    let g = d.join("G");
    assert_eq!(record(&g)["status"], "ok");
    assert_eq!(listed_snapshots(&g), snapshot_files(&g));
    assert_eq!(listed_snapshots(&g).len(), 5);
    assert_eq!(last_snapshot(&g), last_snapshot(&d.join("W")));
}

/// Issue 28, items 3 and 4: a checkpoint continues only its own run, beside the files it
/// wrote; a deleted or edited snapshot is noticed.
#[test]
fn a_checkpoint_resumes_only_beside_its_own_run_and_files() {
    let d = scratch("bound-checkpoint");
    let interrupted = |problem: &str, out: &str| {
        let _ = fs::remove_dir_all(d.join(out));
        let line = format!(
            "run {problem} --n 400 --outputs 4 --threads 1 --interrupt-at-step 60 --out {out}"
        );
        let o = run_line(&line, &d);
        assert_eq!(code(&o), 130, "{}", stderr(&o));
    };
    interrupted("123", "A");
    // another run's checkpoint beside a run.json
    interrupted("sod", "B");
    fs::copy(d.join("A/checkpoint.bin"), d.join("B/checkpoint.bin")).unwrap();
    assert_refused(&run_line("run --resume B", &d), "belongs to another run");
    // and without the run.json: the files it lists are not there
    fs::remove_file(d.join("B/run.json")).unwrap();
    assert_refused(
        &run_line("run --resume B", &d),
        "differs from the file the run wrote",
    );
    // a deleted snapshot, an edited one
    interrupted("sod", "B");
    let snap = d.join("B").join(&listed_snapshots(&d.join("B"))[1]);
    let bytes = fs::read(&snap).unwrap();
    fs::remove_file(&snap).unwrap();
    assert_refused(&run_line("run --resume B", &d), "is missing");
    let mut edited = bytes.clone();
    edited.extend_from_slice(b"0,0,0,0,0,0,0,0,0\n");
    fs::write(&snap, &edited).unwrap();
    assert_refused(
        &run_line("run --resume B", &d),
        "differs from the file the run wrote",
    );
    // restored, it resumes; a stray output file the checkpoint does not list is dropped
    fs::write(&snap, &bytes).unwrap();
    fs::write(d.join("B/snapshots/0009-t9.csv"), b"stray").unwrap();
    let o = run_line("run --resume B", &d);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let b = d.join("B");
    assert_eq!(listed_snapshots(&b), snapshot_files(&b));
    assert_eq!(code(&run_line("measure B", &d)), 0);
}

/// Issue 28, item 7: a second signal ends the run at once but leaves a record in the staging
/// directory, says so, and exits 3; resume and a new run say what is there.
#[test]
fn a_second_signal_leaves_a_record_and_says_so() {
    let d = scratch("second-signal");
    // Sedov 32^3 GSPH: a step takes far longer than the 10 ms between the two signals, so
    // the second finds the first still waiting for the step to end
    let mut hard = 0;
    for _ in 0..3 {
        let _ = fs::remove_dir_all(d.join("D"));
        let _ = fs::remove_dir_all(d.join(".D.partial"));
        let child = spawn_line(
            "run sedov --n 32 --scheme gsph --outputs 20 --threads 1 --out D",
            &d,
        );
        wait_for(
            &d.join(".D.partial/snapshots/0000-t0.npz")
                .with_extension("csv"),
        );
        std::thread::sleep(Duration::from_millis(200));
        for _ in 0..2 {
            let kill = Command::new("kill")
                .args(["-INT", &child.id().to_string()])
                .status()
                .unwrap();
            assert!(kill.success());
            std::thread::sleep(Duration::from_millis(10));
        }
        let out = child.wait_with_output().unwrap();
        let e = String::from_utf8_lossy(&out.stderr).into_owned();
        match out.status.code() {
            Some(3) => {
                hard += 1;
                assert!(e.contains("second signal: stopped"), "{e}");
                let staged = d.join(".D.partial");
                let rec = record(&staged);
                assert_eq!(rec["status"], "interrupted");
                assert!(rec["checkpoint"].is_null(), "{rec}");
                assert!(!listed_snapshots(&staged).is_empty());
                for f in listed_snapshots(&staged) {
                    assert!(staged.join(&f).is_file(), "{f} listed but missing");
                }
                assert!(!d.join(".D.lock").exists());
                let o = run_line("run --resume D", &d);
                assert_refused(&o, "stopped at once by a second signal");
                let o = run_line("run sedov --n 32 --scheme gsph --out D", &d);
                assert_refused(&o, "--force discards it");
            }
            // both signals came within the step's end: a clean checkpoint
            Some(130) => assert_eq!(record(&d.join("D"))["status"], "interrupted"),
            c => panic!("exit {c:?}: {e}"),
        }
    }
    assert!(hard > 0, "no second signal was taken as one");
}

/// Issue 28, item 5: two matrix processes on one directory run each case once.
#[test]
fn two_matrix_processes_run_each_case_once() {
    let d = scratch("two-matrices");
    let line = "matrix --preset quick --problems sod --jobs 1 --threads 1 --out M";
    let a = spawn_line(line, &d);
    std::thread::sleep(Duration::from_millis(100));
    let b = spawn_line(line, &d);
    let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&a.stderr),
        String::from_utf8_lossy(&b.stderr)
    );
    assert_eq!(a.status.code(), Some(0), "{text}");
    assert_eq!(b.status.code(), Some(0), "{text}");
    let mut ran: Vec<&str> = text
        .lines()
        .filter(|l| l.contains(": ok") || l.contains(": failed"))
        .filter_map(|l| l.split("] ").nth(1)?.split(':').next())
        .collect();
    let all = ran.len();
    ran.sort();
    ran.dedup();
    assert_eq!(all, ran.len(), "a case ran twice:\n{text}");
    assert_eq!(ran.len(), results_ids(&d.join("M")).len(), "{text}");
}

/// Issue 28, item 11: the code version is that of the binary's sources, not of the checkout:
/// a tree whose tracked files differ from its commit (here: an index that lists none) still
/// resumes the checkpoints and reuses the records made before.
#[test]
fn the_code_version_is_the_binarys_not_the_checkouts() {
    let d = scratch("code-version");
    let o = run_line(
        "run sod --n 200 --threads 1 --interrupt-at-step 20 --out C",
        &d,
    );
    assert_eq!(code(&o), 130, "{}", stderr(&o));
    let line = "matrix --problems sod --schemes ssph --gradients std --n 100 --out M";
    assert_eq!(code(&run_line(line, &d)), 0);
    let empty_index = d.join("empty-index");
    let changed = |line: &str| {
        bin()
            .args(line.split_whitespace())
            .current_dir(&*d)
            .env("GIT_INDEX_FILE", &empty_index)
            .output()
            .unwrap()
    };
    let o = changed("run --resume C");
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let rec = record(&d.join("C"));
    assert_eq!(
        rec["code_version"].as_str(),
        Some(env!("SPHBENCH_CODE_VERSION"))
    );
    assert!(
        rec["git_commit"].as_str().unwrap().ends_with("-dirty"),
        "{rec}"
    );
    let o = changed(line);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert!(stderr(&o).contains("skipped (done)"), "{}", stderr(&o));
}

/// Issue 28, item 12: every case's size is checked before the first run.
#[test]
fn a_matrix_refuses_sizes_its_problems_cannot_take_before_running() {
    let d = scratch("matrix-sizes");
    for (line, needle) in [
        (
            "--problems sedov --n 4",
            "sedov-ssph-std-n4: resolution n = 4",
        ),
        ("--problems kh --n 30", "a multiple of 4"),
        ("--problems sod --n 1000000000", "lower --n"),
    ] {
        let o = run_line(&format!("matrix --preset quick {line} --out M"), &d);
        assert_refused(&o, needle);
        assert!(stderr(&o).contains("nothing was run"));
        assert!(!d.join("M").exists(), "{line}: wrote before refusing");
    }
}

/// Issue 28, item 14: verify --check refuses bounds files that could never be checked.
#[test]
fn verify_check_refuses_ranges_that_cannot_hold() {
    let d = scratch("verify-ranges");
    let case = |n: u64, problem: &str, max: &str, min: &str| {
        format!(
            r#"{{"problem": "{problem}", "scheme": "ssph", "gradient": "std", "n": {n},
                "quick": true, "max": {max}, "min": {min}, "rationale": "t"}}"#
        )
    };
    let claim = |lo: u64, hi: u64| {
        format!(
            r#"{{"problem": "sod", "scheme": "ssph", "gradient": "std", "metric": "l1_rho",
                "n_low": {lo}, "n_high": {hi}, "max_ratio": 0.8, "quick": true,
                "rationale": "t"}}"#
        )
    };
    let ok = case(100, "sod", r#"{"l1_rho": 0.1}"#, "{}");
    for (k, (cases, claims, needle)) in [
        (
            format!(
                "[{}]",
                case(1_000_000_000, "sod", r#"{"l1_rho": 0.1}"#, "{}")
            ),
            String::new(),
            "lower --n",
        ),
        (
            format!("[{}]", case(4, "sedov", r#"{"l1_rho": 0.1}"#, "{}")),
            String::new(),
            "resolution n = 4",
        ),
        (
            format!("[{ok}]"),
            claim(200, 100),
            "n_low (200) must be below n_high (100)",
        ),
        (
            format!(
                "[{}]",
                case(100, "sod", r#"{"l1_rho": 0.1}"#, r#"{"l1_rho": 0.2}"#)
            ),
            String::new(),
            "is above max",
        ),
        (
            format!("[{}]", case(100, "sod", r#"{"l1_rho": -0.1}"#, "{}")),
            String::new(),
            "never negative",
        ),
        (
            format!("[{ok}, {}]", case(100, "sod", r#"{"l1_rho": 0.3}"#, "{}")),
            String::new(),
            "listed twice",
        ),
        ("[]".to_string(), String::new(), "lists no cases"),
    ]
    .into_iter()
    .enumerate()
    {
        let text = format!(r#"{{"about": "t", "cases": {cases}, "claims": [{claims}]}}"#);
        let p = d.join(format!("b{k}.json"));
        fs::write(&p, text).unwrap();
        let o = run(&["verify", "--check", "--bounds", p.to_str().unwrap()], &d);
        assert_refused(&o, needle);
    }
}

/// Issue 28, item 15: outputs, end times and names out of range are refused before any work;
/// a tiny end time names its snapshot with an exponent.
#[test]
fn outputs_end_times_and_names_out_of_range_are_refused() {
    let d = scratch("ranges");
    assert_refused(
        &run_line("run sod --outputs 100000 --out O", &d),
        "--outputs 100000 is more than 1000",
    );
    assert_refused(
        &run_line("run sod --t-end 1e300 --out O", &d),
        "--t-end 1e300 is more than 1000 times",
    );
    let long = "a".repeat(250);
    assert_refused(
        &run_line(&format!("run sod --out {long}"), &d),
        "use a name of at most 246 bytes",
    );
    assert!(!d.join("O").exists());
    assert_eq!(
        fs::read_dir(&*d).unwrap().count(),
        0,
        "wrote before refusing"
    );
    let o = run_line("run sod --n 100 --t-end 1e-240 --out T", &d);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert_eq!(
        listed_snapshots(&d.join("T")),
        ["snapshots/0000-t0.csv", "snapshots/0001-t1e-240.csv"]
    );
}

/// Issue 28, item 17: measure checks each snapshot's particle count against the record, and
/// the series values recorded at its time.
#[test]
fn measure_notices_a_missing_particle_and_a_changed_series() {
    let d = scratch("measure-count");
    let o = run_line("run sod --n 200 --threads 1 --out S", &d);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert_eq!(code(&run_line("measure S", &d)), 0);
    // the leftmost particle, far outside the region the metrics measure
    let end = d
        .join("S")
        .join(listed_snapshots(&d.join("S")).last().unwrap());
    let text = fs::read_to_string(&end).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines.remove(1);
    fs::write(&end, lines.join("\n") + "\n").unwrap();
    let o = run_line("measure S", &d);
    assert_eq!(code(&o), 1, "{}", stdout(&o));
    assert!(
        stdout(&o).contains("224 particles, the record says 225"),
        "{}",
        stdout(&o)
    );
    // a recorded series value changed by hand
    let o = run_line("run kh --n 32 --outputs 2 --threads 1 --out K", &d);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let path = d.join("K/run.json");
    let mut rec = record(&d.join("K"));
    let series = rec["series"].as_object_mut().unwrap();
    let (name, points) = series.iter_mut().next().unwrap();
    let name = name.clone();
    // its value at the end, where there is a snapshot to recompute it from
    let last = points.as_array_mut().unwrap().last_mut().unwrap();
    last[1] = serde_json::json!(last[1].as_f64().unwrap() * 1.5 + 1.0);
    fs::write(&path, serde_json::to_string_pretty(&rec).unwrap()).unwrap();
    let o = run_line("measure K", &d);
    assert_eq!(code(&o), 1, "{}", stdout(&o));
    assert!(
        stdout(&o).contains(&format!("series {name}")),
        "{}",
        stdout(&o)
    );
}

#[test]
fn block_steps_resume_bit_for_bit_and_refuse_bad_input() {
    let d = scratch("block");
    for (problem, n, scheme, extra, steps) in [
        ("sedov", "12", "gsph", vec!["--gradient", "i-ia"], 12),
        ("123", "200", "ssph", vec![], 300),
    ] {
        let k = random_step(steps);
        let mut base = vec!["run", problem, "--n", n, "--scheme", scheme];
        base.extend(extra.iter().copied());
        base.extend(["--timestep", "block"]);
        let (whole, cut) = (format!("{problem}-whole"), format!("{problem}-cut"));
        let o = run(&[&base[..], &["--out", &whole]].concat(), &d);
        assert_eq!(code(&o), 0, "{problem}: {}", stderr(&o));
        let ks = k.to_string();
        let o = run(
            &[&base[..], &["--out", &cut, "--interrupt-at-step", &ks]].concat(),
            &d,
        );
        assert_eq!(code(&o), 130, "{problem} step {k}: {}", stderr(&o));
        let o = run(&["run", "--resume", &cut], &d);
        assert_eq!(code(&o), 0, "{}", stderr(&o));
        assert_eq!(
            last_snapshot(&d.join(&cut)),
            last_snapshot(&d.join(&whole)),
            "{problem} interrupted at substep {k}"
        );
        let (x, y) = (record(&d.join(&cut)), record(&d.join(&whole)));
        assert_eq!(x["series"], y["series"]);
        assert_eq!(x["metrics"], y["metrics"]);
        assert_eq!(x["counters"], y["counters"]);
        assert_eq!(x["spec"]["timestep"], "block");
        let updates = x["counters"]["updates"].as_u64().unwrap();
        let n_steps = x["steps"].as_u64().unwrap() * x["particles"].as_u64().unwrap();
        assert!(
            updates < n_steps,
            "{problem}: {updates} updates, {n_steps} N x substeps"
        );
        assert!(
            x["counters"]["bin_steps"]
                .as_array()
                .is_some_and(|b| b.len() > 1)
        );
        let active = x["series"]["active_fraction"].as_array().unwrap();
        assert_eq!(active.len() as u64, x["steps"].as_u64().unwrap());
    }
    let o = run(&["run", "sod", "--timestep", "sometimes", "--out", "X"], &d);
    assert_eq!(code(&o), 2, "{}", stderr(&o));
    assert!(stderr(&o).contains("sometimes") && stderr(&o).contains("global, block"));
    let o = run(
        &[
            "run",
            "sod",
            "--scheme",
            "fvm",
            "--timestep",
            "block",
            "--out",
            "Y",
        ],
        &d,
    );
    assert_eq!(code(&o), 2, "{}", stderr(&o));
    assert!(stderr(&o).contains("--timestep block does not apply to --scheme fvm"));
    assert!(!d.join("X").exists() && !d.join("Y").exists());
}

#[test]
fn a_riemann_solver_is_recorded_with_gsph_and_refused_elsewhere() {
    let s = scratch("riemann");
    let d: &Path = &s;
    let base = ["run", "sod", "--n", "100", "--t-end", "0.05"];
    fn with<'a>(base: &[&'a str], extra: &[&'a str]) -> Vec<&'a str> {
        [base, extra].concat()
    }
    let o = run(
        &with(
            &base,
            &["--scheme", "gsph", "--riemann", "hllc", "--out", "H"],
        ),
        d,
    );
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let h = record(&d.join("H"));
    assert_eq!(h["spec"]["riemann"], "hllc");
    assert!(h["metrics"]["l1_rho"].as_f64().is_some_and(f64::is_finite));
    let o = run(&with(&base, &["--scheme", "gsph", "--out", "E"]), d);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let e = record(&d.join("E"));
    assert_eq!(e["spec"]["riemann"], "exact");
    // a different solver, a different (close) answer
    let (lh, le) = (
        h["metrics"]["l1_rho"].as_f64(),
        e["metrics"]["l1_rho"].as_f64(),
    );
    assert_ne!(lh, le);
    let o = run(&with(&base, &["--scheme", "ssph", "--out", "S"]), d);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert!(record(&d.join("S"))["spec"].get("riemann").is_none());
    for (scheme, needle) in [
        ("ssph", "(--riemann) only applies to gsph"),
        ("fvm", "--riemann does not apply to --scheme fvm"),
    ] {
        let o = run(
            &with(
                &base,
                &["--scheme", scheme, "--riemann", "hllc", "--out", "X"],
            ),
            d,
        );
        assert_eq!(code(&o), 2, "{}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{}", stderr(&o));
    }
    let o = run(
        &with(
            &base,
            &["--scheme", "gsph", "--riemann", "roe", "--out", "X"],
        ),
        d,
    );
    assert_eq!(code(&o), 2, "{}", stderr(&o));
    assert!(stderr(&o).contains("'roe'") && stderr(&o).contains("hllc, hll, pvrs, trrs, tsrs"));
    assert!(!d.join("X").exists());
}
