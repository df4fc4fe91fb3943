//! `cargo xtask converge PROBLEM`: the L1 error norms of one problem against resolution for
//! every method of a preset, with the fitted power law and its standard error, as Markdown
//! and CSV under `reports/`. The runs are the matrix's (same directory, same records): those
//! already done are reused, the others run first.

use anyhow::{Context, Result, bail};
use clap::Args;
use hydro::math;
use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use crate::cases::{self, Case};
use crate::matrix::{self, Execution, MatrixArgs, Outcome, Row, Selection};
use crate::record::{workspace_root, write_atomic};

#[derive(Args, Debug, Clone)]
#[command(after_help = "\
Writes OUT/convergence-<problem>.md and .csv (OUT defaults to reports/). Each row is one
method and metric: its error at every resolution of the preset and the slope s of the
least-squares fit log L1 = a + s log n, with its standard error when there are three or more
resolutions. Runs that failed are listed with their failure and left out of the fit.")]
pub struct ConvergeArgs {
    /// The problem (one with convergence metrics: sod, 123, gresho, sedov).
    pub problem: String,
    /// Only these metrics (comma-separated; default: the problem's L1 norms).
    #[arg(long, value_delimiter = ',')]
    pub metrics: Option<Vec<String>>,
    #[command(flatten)]
    pub select: Selection,
    #[command(flatten)]
    pub exec: Execution,
    /// The runs' directory (default: the matrix's, reports/runs/matrix-<preset>).
    #[arg(long)]
    pub runs: Option<PathBuf>,
    /// Where the tables go (default: reports/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Tabulate the records already in the runs' directory, whichever code version made them,
    /// and run nothing (for runs made by another build, or on a cluster and merged).
    #[arg(long)]
    pub stored: bool,
}

/// The least-squares slope of `ln y` against `ln x`, and its standard error (None for two
/// points).
pub fn fit(points: &[(f64, f64)]) -> Option<(f64, Option<f64>)> {
    if points.len() < 2 {
        return None;
    }
    let k = points.len() as f64;
    let xs: Vec<(f64, f64)> = points
        .iter()
        .map(|&(x, y)| (math::ln(x), math::ln(y)))
        .collect();
    let (mx, my) = xs
        .iter()
        .fold((0.0, 0.0), |(a, b), &(x, y)| (a + x / k, b + y / k));
    let sxx: f64 = xs.iter().map(|&(x, _)| (x - mx) * (x - mx)).sum();
    let sxy: f64 = xs.iter().map(|&(x, y)| (x - mx) * (y - my)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let slope = sxy / sxx;
    let se = (points.len() > 2).then(|| {
        let ssr: f64 = xs
            .iter()
            .map(|&(x, y)| {
                let r = y - (my + slope * (x - mx));
                r * r
            })
            .sum();
        (ssr / (k - 2.0) / sxx).sqrt()
    });
    Some((slope, se))
}

/// One method's errors for one metric.
struct Line {
    label: String,
    metric: String,
    /// Per resolution: the value, or why there is none.
    cells: Vec<Result<f64, String>>,
    fit: Option<(f64, Option<f64>)>,
}

/// Each method's line per metric, from the current record of each case (any record when
/// `any_version`).
fn lines(
    rows: &[Row],
    cases: &[Case],
    ns: &[usize],
    metrics: &[String],
    any_version: bool,
) -> Vec<Line> {
    let mut labels: Vec<String> = Vec::new();
    for c in cases {
        if !labels.contains(&c.label()) {
            labels.push(c.label());
        }
    }
    let mut out = Vec::new();
    for label in &labels {
        for metric in metrics {
            let cells: Vec<Result<f64, String>> = ns
                .iter()
                .map(|&n| {
                    let case = cases.iter().find(|c| c.label() == *label && c.n == n);
                    let Some(case) = case else {
                        return Err("-".into());
                    };
                    let row = rows
                        .iter()
                        .find(|r| r.case == *case && (r.current || any_version));
                    match row.map(|r| (&r.outcome, r.metric(metric))) {
                        None => Err("not run".into()),
                        Some((Outcome::Error(_), _)) => Err("error".into()),
                        Some((Outcome::Done(r), _)) if r.status != "ok" => Err(match &r.failure {
                            Some(f) => format!("{} at t = {:.3}", r.status, f.t),
                            None => r.status.clone(),
                        }),
                        Some((_, Some(v))) if v.is_finite() && v > 0.0 => Ok(v),
                        Some((_, v)) => Err(format!("{v:?}")),
                    }
                })
                .collect();
            let points: Vec<(f64, f64)> = ns
                .iter()
                .zip(&cells)
                .filter_map(|(&n, c)| c.as_ref().ok().map(|&v| (n as f64, v)))
                .collect();
            out.push(Line {
                label: label.clone(),
                metric: metric.clone(),
                cells,
                fit: fit(&points),
            });
        }
    }
    out
}

/// The command that reproduces the table.
fn command(args: &ConvergeArgs) -> String {
    let mut c = format!(
        "cargo xtask converge {} --preset {}",
        args.problem, args.select.preset
    );
    let lists = [
        ("--metrics", &args.metrics),
        ("--schemes", &args.select.schemes),
        ("--gradients", &args.select.gradients),
        ("--limiters", &args.select.limiters),
        ("--riemann", &args.select.riemann),
    ];
    for (flag, v) in lists {
        if let Some(v) = v {
            let _ = write!(c, " {flag} {}", v.join(","));
        }
    }
    if args.select.first_order {
        c += " --first-order";
    }
    if let Some(r) = &args.runs {
        let _ = write!(c, " --runs {}", r.display());
    }
    if args.stored {
        c += " --stored";
    }
    c
}

fn markdown(
    problem: &str,
    preset: &str,
    command: &str,
    versions: &[String],
    ns: &[usize],
    lines: &[Line],
) -> String {
    let mut s = format!(
        "# Convergence: {problem} (preset {preset})\n\nL1 error norms against the resolution n \
         and the fitted slope s of L1 ~ n^s (least squares in log-log, +- its standard error \
         with three or more points). Made by `{command}` from runs of commit {}.\n\n",
        if versions.is_empty() {
            "(none)".to_string()
        } else {
            versions.join(", ")
        }
    );
    s += "| method | metric |";
    for n in ns {
        let _ = write!(s, " n = {n} |");
    }
    s += " slope |\n|---|---|";
    s += &"---|".repeat(ns.len() + 1);
    s += "\n";
    for l in lines {
        let _ = write!(s, "| {} | {} |", l.label, l.metric);
        for c in &l.cells {
            match c {
                Ok(v) => write!(s, " {v:.4e} |"),
                Err(why) => write!(s, " {why} |"),
            }
            .expect("writing to a String");
        }
        let _ = match l.fit {
            Some((m, Some(se))) => writeln!(s, " {m:.2} +- {se:.2} |"),
            Some((m, None)) => writeln!(s, " {m:.2} |"),
            None => writeln!(s, " - |"),
        };
    }
    s
}

fn csv(ns: &[usize], lines: &[Line]) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut header = vec!["method".to_string(), "metric".into()];
    header.extend(ns.iter().map(|n| format!("n{n}")));
    header.extend(["slope".into(), "slope_se".into(), "points".into()]);
    w.write_record(&header)?;
    for l in lines {
        let mut rec = vec![l.label.clone(), l.metric.clone()];
        rec.extend(l.cells.iter().map(|c| match c {
            Ok(v) => format!("{v:e}"),
            Err(_) => String::new(),
        }));
        let (m, se) = match l.fit {
            Some((m, se)) => (
                format!("{m}"),
                se.map(|x| format!("{x}")).unwrap_or_default(),
            ),
            None => (String::new(), String::new()),
        };
        rec.extend([
            m,
            se,
            l.cells.iter().filter(|c| c.is_ok()).count().to_string(),
        ]);
        w.write_record(&rec)?;
    }
    w.into_inner().context("csv buffer")
}

pub fn converge(args: ConvergeArgs) -> Result<ExitCode> {
    if args.select.problems.is_some() {
        bail!("converge takes one problem as its argument, not --problems");
    }
    let problem = problems::lookup(&args.problem)?;
    let known = problem.convergence_metrics();
    if known.is_empty() {
        bail!(
            "{} has no convergence study (converge: {})",
            args.problem,
            problems::registry()
                .iter()
                .filter(|p| !p.convergence_metrics().is_empty())
                .map(|p| p.name())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let metrics: Vec<String> = match &args.metrics {
        None => known.iter().map(|s| s.to_string()).collect(),
        Some(m) => {
            for x in m {
                if !known.contains(&x.as_str()) {
                    bail!(
                        "unknown metric '{x}' for {} (choose: {})",
                        args.problem,
                        known.join(", ")
                    );
                }
            }
            m.clone()
        }
    };
    let select = Selection {
        problems: Some(vec![args.problem.clone()]),
        ..args.select.clone()
    };
    let (preset, cases) = select.select()?;
    let ns: Vec<usize> = cases
        .iter()
        .map(|c| c.n)
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    if ns.len() < 2 {
        bail!(
            "preset {preset} has {} resolution(s) of {}: a convergence study needs two or more \
             (give a preset with a list n = [..])",
            ns.len(),
            args.problem
        );
    }
    let runs = args
        .runs
        .clone()
        .unwrap_or_else(|| cases::default_out(&preset));
    let code = if args.stored {
        if !runs.is_dir() {
            bail!("--stored: {} is not a directory", runs.display());
        }
        ExitCode::SUCCESS
    } else {
        matrix::matrix(MatrixArgs {
            select: select.clone(),
            shard: None,
            exec: args.exec.clone(),
            out: Some(runs.clone()),
            force: false,
            interrupt_at_step: None,
        })?
    };
    let rows = matrix::rows_on_disk(&[runs.as_path()], &cases)?;
    let lines = lines(&rows, &cases, &ns, &metrics, args.stored);
    let versions: Vec<String> = rows
        .iter()
        .filter(|r| cases.contains(&r.case) && (r.current || args.stored))
        .filter_map(|r| match &r.outcome {
            Outcome::Done(rec) => Some(rec.git_commit.chars().take(12).collect()),
            Outcome::Error(_) => None,
        })
        .collect::<BTreeSet<String>>()
        .into_iter()
        .collect();
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| workspace_root().join("reports"));
    std::fs::create_dir_all(&out)
        .with_context(|| format!("cannot create output directory {}", out.display()))?;
    let md = markdown(
        &args.problem,
        &preset.name,
        &command(&args),
        &versions,
        &ns,
        &lines,
    );
    let stem = out.join(format!("convergence-{}", args.problem));
    write_atomic(&stem.with_extension("md"), md.as_bytes())?;
    write_atomic(&stem.with_extension("csv"), &csv(&ns, &lines)?)?;
    println!("\n{md}");
    println!(
        "wrote {} and {}",
        stem.with_extension("md").display(),
        stem.with_extension("csv").display()
    );
    Ok(code)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_recovers_a_power_law_and_its_scatter() {
        let exact: Vec<(f64, f64)> = [32.0, 64.0, 128.0]
            .iter()
            .map(|&n: &f64| (n, 3.0 * math::powf(n, -0.8)))
            .collect();
        let (m, se) = fit(&exact).unwrap();
        assert!((m + 0.8).abs() < 1e-12, "{m}");
        assert!(se.unwrap() < 1e-12);
        // two points: a slope, no error; one point: nothing
        let (m, se) = fit(&exact[..2]).unwrap();
        assert!((m + 0.8).abs() < 1e-12 && se.is_none());
        assert!(fit(&exact[..1]).is_none());
        // scatter: points off the line by factors 1.1, 1/1.1, 1.1 around slope -1
        let p = [
            (10.0, 1.1 / 10.0),
            (20.0, 1.0 / 1.1 / 20.0),
            (40.0, 1.1 / 40.0),
        ];
        let (m, se) = fit(&p).unwrap();
        assert!((m + 1.0).abs() < 1e-12, "{m}");
        // residuals +-2/3 ln 1.1 ... : se = sqrt(SSR / 1 / Sxx), Sxx = 2 ln^2 2
        let r = math::ln(1.1f64);
        let ssr = (r - r / 3.0).powi(2) * 2.0 + (-r - r / 3.0).powi(2);
        let want = (ssr / (2.0 * math::ln(2f64).powi(2))).sqrt();
        assert!((se.unwrap() - want).abs() < 1e-12, "{se:?} {want}");
    }
}
