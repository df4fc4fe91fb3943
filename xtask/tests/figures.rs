//! `cargo xtask figures` on a tiny runs directory made here: real short runs of a few
//! problems, a broken record beside them, then the figures and the bad-input paths.

mod common;

use std::fs;
use std::path::Path;
use std::process::{Command, Output};

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_xtask"));
    c.env_remove("RUST_BACKTRACE");
    c
}

fn scratch(name: &str) -> common::Scratch {
    common::scratch("sphbench-fig", name)
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// One short run into `runs/<id>`, named as the matrix names cases.
fn case(runs: &Path, id: &str, args: &[&str]) {
    let out = runs.join(id);
    let o = bin()
        .args(["run"])
        .args(args)
        .args(["--threads", "1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    // a numerical failure (exit 1) is a record too
    assert!(matches!(o.status.code(), Some(0 | 1)), "{id}: {}", text(&o));
}

fn nonempty(path: &Path) -> bool {
    fs::metadata(path).is_ok_and(|m| m.len() > 100)
}

#[test]
fn figures_from_a_tiny_runs_directory() {
    let root = scratch("runs");
    let runs = root.join("runs");
    fs::create_dir_all(&runs).unwrap();
    case(&runs, "sod-ssph-std-n60", &["sod", "--n", "60"]);
    case(
        &runs,
        "sod-gsph-i-ia-van-leer-n60",
        &["sod", "--scheme", "gsph", "--gradient", "i-ia", "--n", "60"],
    );
    case(
        &runs,
        "sod-gsph-i-ia-minmod-n60",
        &[
            "sod",
            "--scheme",
            "gsph",
            "--gradient",
            "i-ia",
            "--limiter",
            "minmod",
            "--n",
            "60",
        ],
    );
    case(
        &runs,
        "sod-gsph-i-ia-van-leer-hllc-n60",
        &[
            "sod",
            "--scheme",
            "gsph",
            "--gradient",
            "i-ia",
            "--riemann",
            "hllc",
            "--n",
            "60",
        ],
    );
    case(&runs, "sod-ssph-std-n120", &["sod", "--n", "120"]);
    case(
        &runs,
        "square-ssph-std-n8",
        &["square", "--n", "8", "--t-end", "0.05"],
    );
    case(
        &runs,
        "square-fvm-n8",
        &["square", "--scheme", "fvm", "--n", "8", "--t-end", "0.05"],
    );
    // a broken record is reported and skipped
    fs::create_dir_all(runs.join("sod-broken-n1")).unwrap();
    fs::write(runs.join("sod-broken-n1/run.json"), "{ not json").unwrap();

    let out = root.join("figs");
    let o = bin()
        .args(["figures", "--runs"])
        .arg(&runs)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let t = text(&o);
    assert_eq!(o.status.code(), Some(0), "{t}");
    assert!(t.contains("skipped sod-broken-n1"), "{t}");
    assert!(t.contains("skipped: no runs for kh"), "{t}");
    for name in [
        "sod-limiters",
        "convergence-sod",
        "square-maps",
        "pareto-sod",
        "pareto-square",
        "stability-map",
        "riemann-solvers",
    ] {
        for ext in ["png", "svg"] {
            let f = out.join(format!("{name}.{ext}"));
            assert!(nonempty(&f), "{} missing or empty\n{t}", f.display());
        }
        let png = fs::read(out.join(format!("{name}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{name}");
        let svg = fs::read_to_string(out.join(format!("{name}.svg"))).unwrap();
        assert!(svg.trim_end().ends_with("</svg>"), "{name}");
    }
    // one line per Riemann solver (the exact one and HLLC here); KH has no runs
    let svg = fs::read_to_string(out.join("riemann-solvers.svg")).unwrap();
    assert!(
        svg.contains("\nhllc\n") && svg.contains("\nexact\n"),
        "{svg}"
    );
    // the map embeds its bitmap in the SVG
    let svg = fs::read_to_string(out.join("square-maps.svg")).unwrap();
    assert!(svg.contains("data:image/png;base64,"));
    // no temporary files left behind
    for e in fs::read_dir(&out).unwrap() {
        let n = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!n.ends_with(".tmp"), "{n}");
    }

    // --only: one figure
    let only = root.join("only");
    let o = bin()
        .args(["figures", "--only", "pareto-sod", "--runs"])
        .arg(&runs)
        .arg("--out")
        .arg(&only)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let names: Vec<String> = fs::read_dir(&only)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");

    // --preset: the preset's runs that are missing are named under the figure, and a figure
    // with none of its runs is drawn as that list
    let preset = root.join("mine.toml");
    fs::write(
        &preset,
        "description = 'two problems'\n\
         [[problem]]\nname = 'sod'\nn = [60]\n\
         combinations = ['gsph-i-ia-van-leer', 'gsph-i-ia-superbee']\nmesh = []\n\
         [[problem]]\nname = 'kh'\nn = [64]\ncombinations = ['ssph-std']\nmesh = []\n",
    )
    .unwrap();
    let noted = root.join("noted");
    let o = bin()
        .args(["figures", "--only", "sod-limiters,kh-mode", "--preset"])
        .arg(&preset)
        .arg("--runs")
        .arg(&runs)
        .arg("--out")
        .arg(&noted)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let svg = fs::read_to_string(noted.join("sod-limiters.svg")).unwrap();
    assert!(svg.contains("sod-gsph-i-ia-superbee-n60"), "{svg}");
    assert!(!svg.contains("sod-gsph-i-ia-van-leer-n60"), "{svg}");
    let svg = fs::read_to_string(noted.join("kh-mode.svg")).unwrap();
    assert!(
        svg.contains("kh-ssph-std-n64") && svg.contains("not drawn"),
        "{svg}"
    );
}

#[test]
fn bad_input_is_refused_clearly() {
    let root = scratch("bad");
    let missing = root.join("nope");
    let o = bin()
        .args(["figures", "--runs"])
        .arg(&missing)
        .arg("--out")
        .arg(root.join("o"))
        .output()
        .unwrap();
    let t = text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    assert!(t.contains("no such directory"), "{t}");
    assert!(!t.contains("panicked"), "{t}");
    // a directory of broken records only
    fs::create_dir_all(root.join("runs/x")).unwrap();
    fs::write(root.join("runs/x/run.json"), "[]").unwrap();
    let o = bin()
        .args(["figures", "--runs"])
        .arg(root.join("runs"))
        .arg("--out")
        .arg(root.join("o"))
        .output()
        .unwrap();
    let t = text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    assert!(
        t.contains("skipped x") && t.contains("no readable runs"),
        "{t}"
    );
    let o = bin()
        .args(["figures", "--only", "nonsense", "--runs"])
        .arg(root.join("runs"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("no such figure"), "{}", text(&o));
}
