//! `cargo xtask figures`: paper-style figures (PNG and SVG) from stored matrix runs.
//!
//! Each figure reads the runs it needs from the `--runs` directories (what `cargo xtask
//! matrix --out DIR` wrote: one directory per case with run.json, snapshots/, exact/) and
//! the committed references (`reference/mesh/*.json`, `reference/verify.json`); a figure
//! whose runs are absent is skipped with a note. Text uses the bundled DejaVu Sans.

mod canvas;
mod colour;
mod data;
mod field;
mod gresho;
mod maps;
mod pareto;
mod plot;
mod png;
mod sedov;
mod series;
mod stability;
mod tubes;

use anyhow::{Result, bail};
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use crate::record::workspace_root;
use data::Runs;

#[derive(Args, Debug, Clone)]
#[command(after_help = FIGURE_HELP)]
pub struct FiguresArgs {
    /// A matrix output directory (one case directory per run); repeat to merge several (a
    /// case found twice is taken from the first).
    #[arg(long, value_name = "DIR", required = true)]
    pub runs: Vec<PathBuf>,
    /// Where the figures go (created if missing; default: reports/figures of the workspace).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Only these figures (names below; `pareto` and `convergence` stand for all of theirs).
    #[arg(long, value_name = "NAME", num_args = 1.., value_delimiter = ',')]
    pub only: Option<Vec<String>>,
}

const FIGURE_HELP: &str = "\
Figures (each written as NAME.png and NAME.svg):
  shocktube-123     123 problem: u(x) for std / j-IA / i-IA, SSPH and GSPH van Leer, vs exact
  sod-limiters      Sod: density with the four GSPH limiters (i-IA) vs exact, zoom panel
  gresho-vphi       Gresho vortex: binned v_phi(r) per combination vs exact
  convergence-P     L1 against resolution with fitted slopes, for sod, 123, gresho, sedov
                    (when the runs hold two or more resolutions)
  square-maps       hydrostatic square: density maps at the end, one panel per method
  kh-maps           Kelvin-Helmholtz: density maps near 1 and 2 tau_KH, runs and mesh
  kh-mode           Kelvin-Helmholtz: mode amplitude against t, the 512^2 mesh reference
                    and linear theory
  sedov-profiles    Sedov blast: rho(r), p(r), u(r) vs the similarity solution
  blob-fraction     blob: cloud mass fraction against t / tau_KH, runs and mesh references
  blob-slices       blob: density in the plane through the cloud's axis at a few times
  pareto-P          error against wall time per problem, with the Pareto front
  stability-map     problem x method: ok / over a verify bound / failed / not run
Maps are SPH interpolants with each particle's h (mesh cells painted as they are), in
viridis with a colour bar. Exit status: 0 when every figure was written or skipped for lack
of runs, 1 when a figure failed, 2 for bad input (a missing directory, no readable run).";

/// What the figures read.
pub struct Ctx {
    pub runs: Runs,
    pub out: PathBuf,
}

/// A figure's outcome.
pub enum Made {
    Files(Vec<PathBuf>),
    Skipped(String),
}

impl Made {
    pub fn skipped(why: impl Into<String>) -> Self {
        Self::Skipped(why.into())
    }
}

type Make = fn(&Ctx) -> Result<Made>;

/// A figure's name and its maker.
type Named = (String, Box<dyn Fn(&Ctx) -> Result<Made>>);

/// The single figures, in the order they are made.
fn singles() -> Vec<(&'static str, Make)> {
    vec![
        ("shocktube-123", tubes::shocktube_123 as Make),
        ("sod-limiters", tubes::sod_limiters),
        ("gresho-vphi", gresho::gresho_vphi),
        ("square-maps", maps::square_maps),
        ("kh-maps", maps::kh_maps),
        ("kh-mode", series::kh_mode),
        ("sedov-profiles", sedov::sedov_profiles),
        ("blob-fraction", series::blob_fraction),
        ("blob-slices", maps::blob_slices),
        ("stability-map", stability::stability_map),
    ]
}

/// Every figure name for these runs, in order, with its maker.
fn figures(ctx: &Ctx) -> Vec<Named> {
    let mut v: Vec<Named> = Vec::new();
    for (name, f) in singles() {
        v.push((name.to_string(), Box::new(f)));
    }
    for p in CONVERGENCE {
        v.push((
            format!("convergence-{p}"),
            Box::new(move |c: &Ctx| gresho::convergence(c, p)),
        ));
    }
    for p in ctx.runs.problems() {
        v.push((
            format!("pareto-{p}"),
            Box::new(move |c: &Ctx| pareto::pareto(c, &p)),
        ));
    }
    v
}

/// The names `--only` accepts.
fn known_names() -> Vec<String> {
    let mut v: Vec<String> = singles().iter().map(|s| s.0.to_string()).collect();
    v.extend(["pareto".to_string(), "convergence".to_string()]);
    v.extend(problems::names().iter().map(|p| format!("pareto-{p}")));
    v.extend(CONVERGENCE.iter().map(|p| format!("convergence-{p}")));
    v
}

/// The problems with a convergence figure.
pub const CONVERGENCE: [&str; 4] = ["sod", "123", "gresho", "sedov"];

fn selected(name: &str, only: &Option<Vec<String>>) -> bool {
    only.as_ref().is_none_or(|o| {
        o.iter().any(|w| {
            w == name
                || name.strip_prefix(w.as_str()).is_some_and(|rest| {
                    rest.starts_with('-') && (w == "pareto" || w == "convergence")
                })
        })
    })
}

pub fn figures_cmd(args: FiguresArgs) -> Result<ExitCode> {
    if let Some(only) = &args.only {
        let known = known_names();
        for w in only {
            if !known.contains(w) {
                bail!(
                    "--only {w}: no such figure (choose from: {})",
                    known.join(", ")
                );
            }
        }
    }
    let start = Instant::now();
    let runs = Runs::load(&args.runs)?;
    for n in &runs.notes {
        println!("note: {n}");
    }
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| workspace_root().join("reports/figures"));
    std::fs::create_dir_all(&out)
        .map_err(|e| anyhow::anyhow!("cannot create --out {}: {e}", out.display()))?;
    println!(
        "figures: {} runs from {}; writing to {}",
        runs.runs.len(),
        args.runs
            .iter()
            .map(|d| d.display().to_string())
            .collect::<Vec<_>>()
            .join(", "),
        out.display()
    );
    let ctx = Ctx { runs, out };
    let mut failed = 0;
    let mut wrote = 0;
    for (name, make) in figures(&ctx) {
        if !selected(&name, &args.only) {
            continue;
        }
        let t = Instant::now();
        match make(&ctx) {
            Ok(Made::Files(files)) => {
                wrote += 1;
                let list: Vec<String> = files
                    .iter()
                    .map(|f| {
                        let kb = std::fs::metadata(f).map_or(0, |m| m.len()) as f64 / 1024.0;
                        format!(
                            "{} ({kb:.0} kB)",
                            f.file_name().unwrap_or_default().to_string_lossy()
                        )
                    })
                    .collect();
                println!(
                    "{name:<22} {:>6.2} s  wrote {}",
                    t.elapsed().as_secs_f64(),
                    list.join(", ")
                );
            }
            Ok(Made::Skipped(why)) => {
                println!(
                    "{name:<22} {:>6.2} s  skipped: {why}",
                    t.elapsed().as_secs_f64()
                );
            }
            Err(e) => {
                failed += 1;
                println!(
                    "{name:<22} {:>6.2} s  FAILED: {e:#}",
                    t.elapsed().as_secs_f64()
                );
            }
        }
    }
    println!(
        "figures: {wrote} written, {failed} failed, in {:.1} s",
        start.elapsed().as_secs_f64()
    );
    Ok(if failed > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}
