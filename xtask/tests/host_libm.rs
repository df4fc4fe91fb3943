//! Results do not depend on the host's libm: the same runs under glibc's FMA / AVX2 builds of
//! its functions and under its plain SSE2 builds (`GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA`,
//! what an older x86-64 CPU gets) give the same bits, snapshots and records alike.

mod common;

use std::fs;
use std::path::Path;
use std::process::Command;

/// Hides the CPU features glibc dispatches its libm on, as on a CPU without them.
const MASK: &str = "glibc.cpu.hwcaps=-AVX2,-FMA";

fn bin(masked: bool) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_xtask"));
    c.env_remove("RUST_BACKTRACE");
    if masked {
        c.env("GLIBC_TUNABLES", MASK);
    } else {
        c.env_remove("GLIBC_TUNABLES");
    }
    c
}

/// Every file of a run directory but the record, by relative path, with its bytes.
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.file_name().is_some_and(|n| n != "run.json") {
                let rel = p.strip_prefix(dir).unwrap().to_string_lossy().into_owned();
                out.push((rel, fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

/// What of a record the numerics decide (not wall time, host or rates).
fn numbers(dir: &Path) -> serde_json::Value {
    let r: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.join("run.json")).unwrap()).unwrap();
    let keep = [
        "status",
        "failure",
        "metrics",
        "series",
        "counters",
        "steps",
        "t_reached",
        "totals_start",
        "totals_end",
        "energy_drift",
        "snapshots",
    ];
    let obj = r.as_object().unwrap();
    let mut out = serde_json::Map::new();
    for k in keep {
        if let Some(v) = obj.get(k) {
            out.insert(k.to_string(), v.clone());
        }
    }
    assert!(
        out.contains_key("metrics") && out.contains_key("snapshots"),
        "{}: no metrics or snapshots in its record",
        dir.display()
    );
    serde_json::Value::Object(out)
}

/// The cases: GSPH with the exact Riemann solver (its exp / ln per pair) in 1D, in 2D with
/// i-IA on the Kelvin-Helmholtz set-up (sin and exp in its initial velocity) and j-IA on the
/// Gresho vortex, and in 3D on Sedov with i-IA (powf in h, the similarity solution's exp and
/// ln in the metrics); the mesh on Sedov and KH. Before `hydro::math` the four GSPH cases
/// and `exact sedov` gave other bits under the mask on this machine; the mesh's did not (its
/// HLLC solver calls no transcendental function) and stay as a guard.
const CASES: &[&str] = &[
    "123 --scheme gsph --gradient i-ia --limiter minmod --n 200",
    "kh --scheme gsph --gradient i-ia --n 32 --t-end 0.1",
    "gresho --scheme gsph --gradient j-ia --n 16 --t-end 0.2",
    "sedov --scheme gsph --gradient i-ia --n 10 --t-end 0.02",
    "sedov --scheme fvm --n 16 --t-end 0.01",
    "kh --scheme fvm --n 32 --t-end 0.2",
];

#[test]
fn runs_give_the_same_bits_under_the_fma_and_the_plain_builds_of_the_host_libm() {
    let d = common::scratch("sphbench-libm", "runs");
    for (k, case) in CASES.iter().enumerate() {
        let mut dirs = Vec::new();
        for masked in [false, true] {
            let out = d.join(format!(
                "case{k}-{}",
                if masked { "masked" } else { "plain" }
            ));
            let o = bin(masked)
                .arg("run")
                .args(case.split_whitespace())
                .args(["--threads", "1", "--out"])
                .arg(&out)
                .output()
                .unwrap();
            assert_eq!(
                o.status.code(),
                Some(0),
                "{case}: {}",
                String::from_utf8_lossy(&o.stderr)
            );
            dirs.push(out);
        }
        let (a, b) = (&dirs[0], &dirs[1]);
        assert_eq!(numbers(a), numbers(b), "{case}: the records differ");
        let (fa, fb) = (files(a), files(b));
        assert!(!fa.is_empty());
        assert_eq!(
            fa.iter().map(|f| &f.0).collect::<Vec<_>>(),
            fb.iter().map(|f| &f.0).collect::<Vec<_>>(),
            "{case}: different files"
        );
        for ((name, x), (_, y)) in fa.iter().zip(&fb) {
            assert!(x == y, "{case}: {name} differs under {MASK}");
        }
    }
}

#[test]
fn exact_solutions_give_the_same_bits_under_both_builds_of_the_host_libm() {
    for args in [
        "sedov --n 400",
        "riemann --left 1,0,1 --right 0.125,0,0.1 --t 0.2",
        "gresho --n 200",
    ] {
        let out: Vec<Vec<u8>> = [false, true]
            .map(|masked| {
                let o = bin(masked)
                    .arg("exact")
                    .args(args.split_whitespace())
                    .output()
                    .unwrap();
                assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
                o.stdout
            })
            .into();
        assert!(!out[0].is_empty());
        assert!(out[0] == out[1], "exact {args} differs under {MASK}");
    }
}

/// The glibc functions themselves over many arguments, hashed: what the test process prints
/// when run as a probe (see the next test).
#[test]
#[ignore = "a probe that the next test runs as a child process"]
#[allow(clippy::disallowed_methods)] // the host's libm is what it measures
fn host_libm_probe() {
    let mut s: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut h: u64 = 0;
    for _ in 0..100_000 {
        s = s
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        let x = 0.01 + 4.0 * (s >> 11) as f64 / (1u64 << 53) as f64;
        for v in [x.exp(), x.ln(), x.powf(0.2), x.sin()] {
            h = h.rotate_left(5) ^ v.to_bits();
        }
    }
    println!("host-libm-hash {h:016x}");
}

/// The test above has teeth only where the mask changes the host's libm: on this machine's
/// glibc (x86-64 with FMA) it does, and the standard library's `exp`, `ln`, `powf` and `sin`
/// then give other bits. Where the mask changes nothing (another libc, a CPU without FMA),
/// this says so and passes.
#[test]
fn the_mask_changes_the_host_libm_where_glibc_dispatches_on_fma() {
    let hash = |masked: bool| {
        let mut c = Command::new(std::env::current_exe().unwrap());
        c.args(["host_libm_probe", "--exact", "--ignored", "--nocapture"]);
        if masked {
            c.env("GLIBC_TUNABLES", MASK);
        } else {
            c.env_remove("GLIBC_TUNABLES");
        }
        let o = c.output().unwrap();
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        text.lines()
            .find_map(|l| l.strip_prefix("host-libm-hash ").map(str::to_string))
            .unwrap_or_else(|| panic!("the probe printed no hash: {text}"))
    };
    let (plain, masked) = (hash(false), hash(true));
    let fma = fs::read_to_string("/proc/cpuinfo").is_ok_and(|c| c.contains(" fma"));
    let glibc = cfg!(all(
        target_os = "linux",
        target_env = "gnu",
        target_arch = "x86_64"
    ));
    if fma && glibc {
        assert_ne!(
            plain, masked,
            "{MASK} no longer changes glibc's libm here: the bit-for-bit test lost its teeth"
        );
    } else {
        eprintln!("the mask does not apply here (fma: {fma}, x86-64 glibc: {glibc})");
    }
}
