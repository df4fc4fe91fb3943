//! `cargo xtask figures`: paper-style figures (PNG and SVG) from stored matrix runs.
//!
//! Each figure reads the runs it needs from the `--runs` directories (what `cargo xtask
//! matrix --out DIR` wrote: one directory per case with run.json, snapshots/, exact/) and
//! the committed references (`reference/mesh/*.json`, `reference/verify.json`); a figure
//! whose runs are absent is skipped with a note. With `--preset`, each figure also names in
//! a strip under it the preset's runs of its problem that are not (yet) in `--runs`, and a
//! figure none of whose runs exist is drawn as that list alone. A strip also names the
//! machines when a figure's runs were made on more than one. Text uses the bundled DejaVu
//! Sans.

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

use crate::cases::{self, Case, Filter, Preset};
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
    /// The preset the runs were made for (quick, standard, paper or a TOML file): each figure
    /// then lists the preset's runs of its problem that are missing from --runs, and a figure
    /// with none of its runs is drawn as that list instead of being skipped.
    #[arg(long, value_name = "NAME|FILE")]
    pub preset: Option<String>,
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
  riemann-solvers   Sod and KH: GSPH i-IA van Leer's error against wall time, one line per
                    Riemann solver (--riemann) through its resolutions
Maps are SPH interpolants with each particle's h (mesh cells painted as they are), in
viridis with a colour bar. Exit status: 0 when every figure was written or skipped for lack
of runs, 1 when a figure failed, 2 for bad input (a missing directory, no readable run).";

/// What the figures read.
pub struct Ctx {
    pub runs: Runs,
    pub out: PathBuf,
    /// Lines under the figure being made (see [`footnotes`]).
    pub footer: Vec<String>,
}

impl Ctx {
    /// Write a figure as `out/name.png` and `.svg`, with the current footer under it.
    pub fn render(&self, fig: &impl canvas::Figure, name: &str) -> Result<Vec<PathBuf>> {
        let noted = canvas::Footnoted {
            fig,
            lines: &self.footer,
        };
        canvas::render(&noted, &self.out, name)
    }
}

/// Characters per footnote line: the narrowest figures are about 900 pixels wide.
const FOOT_WIDTH: usize = 120;

/// What a figure of `problem` (None: every problem) says under it: the `expected` cases that
/// `runs` lacks (interrupted runs are not read, so they count as missing), and the machines
/// its runs were made on when there were several.
pub fn footnotes(
    runs: &Runs,
    expected: &[Case],
    problem: Option<&str>,
    preset: &str,
) -> Vec<String> {
    let of = |p: &str| problem.is_none_or(|q| q == p);
    let have: std::collections::BTreeSet<String> = runs
        .runs
        .iter()
        .filter(|r| of(r.problem()))
        .filter_map(|r| Case::from_spec(&r.rec.spec).map(|c| c.id()))
        .collect();
    let missing: Vec<String> = expected
        .iter()
        .filter(|c| of(&c.problem) && !have.contains(&c.id()))
        .map(|c| c.id())
        .collect();
    let mut lines = Vec::new();
    if !missing.is_empty() {
        lines.extend(canvas::wrap(
            &format!(
                "Not in these runs ({} of the {preset} preset's {} runs{}): {}",
                missing.len(),
                expected.iter().filter(|c| of(&c.problem)).count(),
                if problem.is_some() {
                    " of this figure's problem"
                } else {
                    ""
                },
                missing.join(", ")
            ),
            FOOT_WIDTH,
        ));
    }
    let mut hosts: std::collections::BTreeMap<String, (usize, usize)> = Default::default();
    for r in runs.runs.iter().filter(|r| of(r.problem())) {
        for s in &r.rec.made_on {
            let e = hosts.entry(s.host.clone()).or_insert((s.machine_cores, 0));
            e.1 += 1;
        }
    }
    if hosts.len() > 1 {
        let list: Vec<String> = hosts
            .iter()
            .map(|(h, (cores, k))| format!("{h} ({cores} cores, {k} run segments)"))
            .collect();
        lines.extend(canvas::wrap(
            &format!(
                "Runs made on {} machines (wall times compare only within one): {}",
                hosts.len(),
                list.join(", ")
            ),
            FOOT_WIDTH,
        ));
    }
    lines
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

/// A figure's name, the problem it shows (None: every problem) and its maker.
type Named = (String, Option<String>, Box<dyn Fn(&Ctx) -> Result<Made>>);

/// The single figures, in the order they are made, with the problem each shows (None: all).
fn singles() -> Vec<(&'static str, Option<&'static str>, Make)> {
    vec![
        ("shocktube-123", Some("123"), tubes::shocktube_123 as Make),
        ("sod-limiters", Some("sod"), tubes::sod_limiters),
        ("gresho-vphi", Some("gresho"), gresho::gresho_vphi),
        ("square-maps", Some("square"), maps::square_maps),
        ("kh-maps", Some("kh"), maps::kh_maps),
        ("kh-mode", Some("kh"), series::kh_mode),
        ("sedov-profiles", Some("sedov"), sedov::sedov_profiles),
        ("blob-fraction", Some("blob"), series::blob_fraction),
        ("blob-slices", Some("blob"), maps::blob_slices),
        ("stability-map", None, stability::stability_map),
        ("riemann-solvers", None, pareto::riemann_solvers),
    ]
}

/// Every figure for these runs (and the preset's problems), in order: name, problem, maker.
fn figures(ctx: &Ctx, expected: &[Case]) -> Vec<Named> {
    let mut v: Vec<Named> = Vec::new();
    for (name, p, f) in singles() {
        v.push((name.to_string(), p.map(String::from), Box::new(f)));
    }
    for p in CONVERGENCE {
        v.push((
            format!("convergence-{p}"),
            Some(p.to_string()),
            Box::new(move |c: &Ctx| gresho::convergence(c, p)),
        ));
    }
    let mut problems = ctx.runs.problems();
    for c in expected {
        if !problems.contains(&c.problem) {
            problems.push(c.problem.clone());
        }
    }
    problems.sort_by_key(|p| problems::names().iter().position(|q| q == p));
    for p in problems {
        let q = p.clone();
        v.push((
            format!("pareto-{p}"),
            Some(q),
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
    let (preset_name, expected) = match &args.preset {
        Some(p) => {
            let preset = Preset::load(p)?;
            let cases = cases::select(&preset, &Filter::default())?;
            (preset.name.clone(), cases)
        }
        None => (String::new(), Vec::new()),
    };
    let mut ctx = Ctx {
        runs,
        out,
        footer: Vec::new(),
    };
    let mut failed = 0;
    let mut wrote = 0;
    for (name, problem, make) in figures(&ctx, &expected) {
        if !selected(&name, &args.only) {
            continue;
        }
        let t = Instant::now();
        ctx.footer = footnotes(&ctx.runs, &expected, problem.as_deref(), &preset_name);
        let made = match make(&ctx) {
            // a figure the preset asks for but whose runs are all missing: say so in its place
            Ok(Made::Skipped(why)) if !ctx.footer.is_empty() && !expected.is_empty() => {
                let stand_in = canvas::Placeholder {
                    title: format!("{name}: not drawn ({why})"),
                    width: 1000,
                };
                ctx.render(&stand_in, &name).map(Made::Files)
            }
            other => other,
        };
        match made {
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
