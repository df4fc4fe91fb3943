//! `cargo xtask verify`: run the verification set and check every bound in reference/verify.json,
//! then its runs' error norms against the values pinned for the set
//! (`reference/snapshots/verify-quick.json` or `verify-full.json`), each within its tolerance
//! (`crate::pin`).

use anyhow::{Context, Result};
use serde::Deserialize;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::ExitCode;

use crate::cases::{self, Preset};
use crate::matrix::{self, Execution, Outcome};
use crate::pin::{self, Policy, RunPin};
use crate::record::{RunRecord, workspace_root};
use crate::run::NOT_APPLICABLE;
use crate::solver::Method;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BoundsFile {
    #[allow(dead_code)]
    about: String,
    cases: Vec<Case>,
    #[serde(default)]
    claims: Vec<Claim>,
    /// How far the pinned norms may move (required in the shipped file, whose runs are
    /// pinned; a file of your own pins nothing).
    #[serde(default)]
    snapshot: Option<Policy>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Case {
    problem: String,
    scheme: String,
    /// Absent for the mesh (fvm).
    #[serde(default = "not_applicable")]
    gradient: String,
    /// GSPH limiter; absent for other schemes.
    limiter: Option<String>,
    /// GSPH Riemann solver; absent for the exact one and for other schemes.
    #[serde(default)]
    riemann: Option<String>,
    n: usize,
    /// End time, when not the problem's (a short run of an expensive scene).
    #[serde(default)]
    t_end: Option<f64>,
    /// "global" (absent) or "block" time steps.
    #[serde(default)]
    timestep: Option<String>,
    /// Part of the quick (CI) set.
    quick: bool,
    /// Upper bounds on metrics.
    max: BTreeMap<String, f64>,
    /// Lower bounds on metrics.
    #[serde(default)]
    min: BTreeMap<String, f64>,
    #[allow(dead_code)]
    rationale: String,
}

/// A relation between two runs, `metric(a) <= max_ratio * metric(b)`: either convergence of
/// one method (`n_low`, `n_high`: a is the method at n_high, b at n_low) or one method
/// against another at the same resolution (`n` and `than`: a is the method, b the `than`
/// method). Its runs happen whenever the claim is selected (`quick` claims under --quick),
/// listed as cases or not; a run that failed or lacks the metric fails the claim.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Claim {
    problem: String,
    scheme: String,
    #[serde(default = "not_applicable")]
    gradient: String,
    #[serde(default)]
    limiter: Option<String>,
    #[serde(default)]
    riemann: Option<String>,
    metric: String,
    #[serde(default)]
    n_low: Option<usize>,
    #[serde(default)]
    n_high: Option<usize>,
    #[serde(default)]
    n: Option<usize>,
    #[serde(default)]
    than: Option<Than>,
    max_ratio: f64,
    #[serde(default)]
    quick: bool,
    rationale: String,
}

/// The method a comparison claim measures against.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Than {
    scheme: String,
    #[serde(default = "not_applicable")]
    gradient: String,
    #[serde(default)]
    limiter: Option<String>,
    #[serde(default)]
    riemann: Option<String>,
}

/// A run of the verification set: what a matrix case is, with the end time when it is not
/// the problem's (a short run of an expensive scene).
type Run = crate::cases::Case;

fn not_applicable() -> String {
    NOT_APPLICABLE.into()
}

/// The run a bounds-file entry names, checked without running it.
fn run_of(
    problem: &str,
    scheme: &str,
    gradient: &str,
    (limiter, riemann): (&Option<String>, &Option<String>),
    n: usize,
    t_end: Option<f64>,
) -> Result<Run> {
    anyhow::ensure!(
        t_end.is_none_or(|t| t.is_finite() && t > 0.0),
        "t_end must be a positive number"
    );
    anyhow::ensure!(n > 0, "resolution n must be positive");
    let scheme: Method = scheme.parse()?;
    let gradient = match (scheme, gradient) {
        (Method::Fvm, NOT_APPLICABLE) => None,
        (Method::Fvm, g) => anyhow::bail!("gradient '{g}' does not apply to the mesh (fvm)"),
        (Method::Sph(_), NOT_APPLICABLE) => anyhow::bail!("an SPH case needs a gradient"),
        (Method::Sph(_), g) => Some(g.parse()?),
    };
    let run = Run {
        problem: problem.to_string(),
        scheme,
        gradient,
        limiter: limiter.as_deref().map(str::parse).transpose()?,
        riemann: riemann
            .as_deref()
            .map(str::parse)
            .transpose()?
            .unwrap_or_default(),
        n,
        t_end,
        timestep: sph::TimeStepping::Global,
    };
    // the resolution, times and memory need, and the options the method takes (a Riemann
    // solver for gsph only), as a run would check them before starting
    run.options(0, true).check()?;
    Ok(run)
}

/// Every metric name a problem's runs can record: those of a measurement of its initial
/// state and of the series metrics formed from it (a problem names each metric it can form,
/// with NaN where it cannot).
fn known_metrics(problem: &str) -> Result<BTreeSet<String>> {
    let p = problems::lookup(problem)?;
    problems::with_problem!(&p, p => {
        let p = p.as_ref();
        let scene = p.scene(p.small_n())?;
        let s0 = problems::exact_snapshot(p, &scene.particles.x, &scene.particles.m);
        let mut names: BTreeSet<String> = p.measure(&s0, &s0).into_keys().collect();
        let mut series = problems::Series::new();
        for t in [0.0, 0.5 * p.t_end(), p.t_end()] {
            for (k, v) in p.series(&s0, &s0) {
                series.entry(k).or_default().push((t, v));
            }
        }
        names.extend(p.series_metrics(&series).into_keys());
        Ok(names)
    })
}

/// Check the whole file before the first run: every problem, combination and metric exists,
/// every bound is a finite number, every case has a bound, every claim is well formed.
fn validate(file: &BoundsFile) -> Result<()> {
    let mut metrics: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut known = |problem: &str, metric: &str, what: &str| -> Result<()> {
        if !metrics.contains_key(problem) {
            metrics.insert(problem.to_string(), known_metrics(problem)?);
        }
        let names = &metrics[problem];
        anyhow::ensure!(
            names.contains(metric),
            "{what}: {problem} has no metric '{metric}' (it has: {})",
            names.iter().cloned().collect::<Vec<_>>().join(", ")
        );
        Ok(())
    };
    anyhow::ensure!(!file.cases.is_empty(), "the file lists no cases");
    // bounds by run and metric, so that a run listed twice cannot bound one metric two ways
    let mut seen: BTreeMap<(String, &str, &str), f64> = BTreeMap::new();
    for c in &file.cases {
        let run = c
            .run()
            .with_context(|| format!("case {} {} n={}", c.problem, c.scheme, c.n))?;
        let what = format!("case {}", run.id());
        anyhow::ensure!(
            !(c.max.is_empty() && c.min.is_empty()),
            "{what}: no bound in 'max' or 'min' (a case must check something)"
        );
        for (k, v) in c.max.iter().chain(&c.min) {
            anyhow::ensure!(v.is_finite(), "{what}: the bound on {k} is not a number");
            known(&c.problem, k, &what)?;
        }
        for (k, &hi) in &c.max {
            // an L1 norm is never negative: a negative upper bound could never be met
            anyhow::ensure!(
                !(k.starts_with("l1_") && hi < 0.0),
                "{what}: max {k} = {hi}, but an L1 norm is never negative"
            );
            if let Some(&lo) = c.min.get(k) {
                anyhow::ensure!(lo <= hi, "{what}: min {k} = {lo} is above max {k} = {hi}");
            }
        }
        for (side, bounds) in [("max", &c.max), ("min", &c.min)] {
            for (k, &v) in bounds {
                match seen.insert((run.id(), side, k.as_str()), v) {
                    Some(old) if old != v => anyhow::bail!(
                        "{what} is listed twice with different bounds: {side} {k} = {old} and {v}"
                    ),
                    _ => {}
                }
            }
        }
        anyhow::ensure!(!c.rationale.trim().is_empty(), "{what}: empty rationale");
    }
    for cl in &file.claims {
        let what = format!("claim on {}", cl.describe());
        let (a, b) = cl.sides().with_context(|| what.clone())?;
        anyhow::ensure!(a != b, "{what}: it compares a run with itself");
        anyhow::ensure!(
            cl.max_ratio.is_finite() && cl.max_ratio > 0.0,
            "{what}: max_ratio must be a positive number"
        );
        known(&cl.problem, &cl.metric, &what)?;
        anyhow::ensure!(!cl.rationale.trim().is_empty(), "{what}: empty rationale");
    }
    if let Some(p) = &file.snapshot {
        p.validate()?;
        // a rule for every problem names no problem to check its metric against
        for r in p.rules.iter().filter(|r| r.metric != "failed") {
            if let Some(problem) = &r.problem {
                known(
                    problem,
                    &r.metric,
                    &format!("snapshot rule {problem} {}", r.metric),
                )?;
            }
        }
    }
    Ok(())
}

impl Case {
    fn run(&self) -> Result<Run> {
        let run = run_of(
            &self.problem,
            &self.scheme,
            &self.gradient,
            (&self.limiter, &self.riemann),
            self.n,
            self.t_end,
        )?;
        let Some(t) = &self.timestep else {
            return Ok(run);
        };
        let t = t.parse::<sph::TimeStepping>()?;
        anyhow::ensure!(
            run.scheme != Method::Fvm || t == sph::TimeStepping::Global,
            "timestep '{t}' does not apply to the mesh (fvm)"
        );
        Ok(run.stepping(t))
    }
}

fn method(scheme: &str, gradient: &str, (limiter, riemann): Variant) -> String {
    let mut s = scheme.to_string();
    for part in [
        Some(gradient).filter(|g| *g != NOT_APPLICABLE),
        limiter.as_deref(),
        riemann.as_deref().filter(|r| *r != "exact"),
    ]
    .into_iter()
    .flatten()
    {
        s += &format!(" {part}");
    }
    s
}

/// A GSPH method's limiter and Riemann solver, as a bounds file names them.
type Variant<'a> = (&'a Option<String>, &'a Option<String>);

impl Claim {
    fn run(&self, scheme: &str, gradient: &str, variant: Variant, n: usize) -> Result<Run> {
        run_of(&self.problem, scheme, gradient, variant, n, None)
    }

    /// The runs of the ratio: (numerator, denominator).
    fn sides(&self) -> Result<(Run, Run)> {
        let me = |n| {
            let variant = (&self.limiter, &self.riemann);
            self.run(&self.scheme, &self.gradient, variant, n)
        };
        match (self.n_low, self.n_high, self.n, &self.than) {
            (Some(lo), Some(hi), None, None) => {
                anyhow::ensure!(
                    lo < hi,
                    "n_low ({lo}) must be below n_high ({hi}): a convergence claim compares a \
                     finer run with a coarser one"
                );
                Ok((me(hi)?, me(lo)?))
            }
            (None, None, Some(n), Some(t)) => {
                let variant = (&t.limiter, &t.riemann);
                Ok((me(n)?, self.run(&t.scheme, &t.gradient, variant, n)?))
            }
            _ => anyhow::bail!(
                "give either n_low and n_high (convergence) or n and than (one method against \
                 another)"
            ),
        }
    }

    fn describe(&self) -> String {
        let me = method(&self.scheme, &self.gradient, (&self.limiter, &self.riemann));
        match (&self.than, self.n, self.n_low, self.n_high) {
            (Some(t), Some(n), ..) => format!(
                "{} {}: {me} / {} at n={n}",
                self.problem,
                self.metric,
                method(&t.scheme, &t.gradient, (&t.limiter, &t.riemann))
            ),
            (_, _, Some(lo), Some(hi)) => {
                format!("{} {}: {me} n={hi} / n={lo}", self.problem, self.metric)
            }
            _ => format!("{} {} {me}", self.problem, self.metric),
        }
    }
}

/// A run's pinned values: the metrics its cases bound, its problem's headline metrics, every
/// L1 norm and every width (of a contact or shock), less those the policy leaves out; a failed
/// run as its step, time and class.
fn norms(rec: &RunRecord, bounded: &BTreeSet<&str>, policy: &Policy) -> RunPin {
    let headline = problems::lookup(&rec.spec.problem).map_or(&[][..], |p| p.headline());
    let keep = |k: &str| {
        k.starts_with("l1_")
            || k.ends_with("_width")
            || bounded.contains(k)
            || headline.contains(&k)
    };
    pin::of_record(rec, keep, policy)
}

/// The norms of every run against `reference/snapshots/verify-<set>.json`: None when each is
/// within its tolerance (or `accept` wrote the new values), else the reason, after a line per
/// moved value. A mismatch also leaves the new values in `verify-<set>.json.new` beside it.
fn check_norms(
    dir: &Path,
    set: &str,
    all: &BTreeMap<String, RunPin>,
    problem_of: &BTreeMap<String, String>,
    policy: &Policy,
    accept: bool,
) -> Option<String> {
    let path = dir.join(format!("verify-{set}.json"));
    let flag = if set == "quick" { " --quick" } else { "" };
    let about = format!(
        "cargo xtask verify{flag}: each run's bounded and headline metrics, L1 norms and widths \
         (or its recorded failure) at full precision, compared with the tolerances of the \
         'snapshot' section of reference/verify.json; an intended change is accepted with \
         `cargo xtask verify{flag} --accept`"
    );
    let pinned = match pin::load(&path) {
        Ok(p) => p,
        Err(e) if accept => {
            println!("norms: {e:#}; writing it anew");
            BTreeMap::new()
        }
        Err(e) => return Some(format!("{e:#}")),
    };
    let problem = |run: &str| problem_of.get(run).cloned().unwrap_or_default();
    let moved = pin::compare(&pinned, all, problem, policy);
    for m in &moved {
        println!("  moved: {} {}", m.run, m.what);
    }
    if accept {
        return match pin::save(&path, &about, all) {
            Ok(()) => {
                println!(
                    "norms: accepted {} moved value(s) into {}",
                    moved.len(),
                    path.display()
                );
                None
            }
            Err(e) => Some(format!("cannot write {}: {e:#}", path.display())),
        };
    }
    if moved.is_empty() {
        return None;
    }
    let new = dir.join(format!("verify-{set}.json.new"));
    let kept = match pin::save(&new, &about, all) {
        Ok(()) => format!("; the new values are in {}", new.display()),
        Err(_) => String::new(),
    };
    Some(format!(
        "{} value(s) moved beyond their tolerance from {}{kept}; if the change is intended, \
         accept it with `cargo xtask verify{flag} --accept`",
        moved.len(),
        path.display()
    ))
}

/// A scratch directory for verify's runs, removed when verify ends.
struct Scratch(std::path::PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Run the verification set (`quick`: its CI part) with `jobs` runs at a time into `out` (a
/// temporary directory when None) and check it; with the shipped bounds file the set includes
/// every case of the quick preset, whose norms the snapshot pins.
pub fn verify(
    quick: bool,
    check: bool,
    accept: bool,
    out: Option<&Path>,
    bounds: &Path,
    jobs: usize,
) -> Result<ExitCode> {
    let text = std::fs::read_to_string(bounds)
        .with_context(|| format!("cannot read bounds file {}", bounds.display()))?;
    let file: BoundsFile = serde_json::from_str(&text)
        .with_context(|| format!("{} is not a valid bounds file", bounds.display()))?;
    validate(&file).with_context(|| format!("{} is not a valid bounds file", bounds.display()))?;
    if check {
        println!(
            "verify: {} is valid ({} cases, {} claims)",
            bounds.display(),
            file.cases.len(),
            file.claims.len()
        );
        return Ok(ExitCode::SUCCESS);
    }
    let cases: Vec<&Case> = file.cases.iter().filter(|c| c.quick || !quick).collect();
    let claims: Vec<&Claim> = file.claims.iter().filter(|c| c.quick || !quick).collect();
    anyhow::ensure!(!cases.is_empty(), "{}: no cases selected", bounds.display());
    let shipped = workspace_root().join("reference/verify.json");
    let own_file = std::fs::canonicalize(bounds).ok() != std::fs::canonicalize(&shipped).ok();
    anyhow::ensure!(
        own_file || file.snapshot.is_some(),
        "{}: no 'snapshot' section (the tolerances of the pinned norms)",
        bounds.display()
    );
    anyhow::ensure!(
        !(accept && own_file),
        "--accept writes the pinned norms of the shipped bounds file; a file of your own pins \
         nothing"
    );
    // the runs: the selected cases, what the selected claims need beyond them, then (for the
    // shipped file) the rest of the quick preset
    let mut runs: Vec<Run> = Vec::new();
    let sides: Vec<(Run, Run)> = claims.iter().map(|c| c.sides()).collect::<Result<_>>()?;
    let own: Vec<Run> = cases.iter().map(|c| c.run()).collect::<Result<_>>()?;
    let preset = if own_file {
        Vec::new()
    } else {
        cases::select(&Preset::load("quick")?, &Default::default())?
    };
    for k in own
        .iter()
        .cloned()
        .chain(sides.iter().flat_map(|(a, b)| [a.clone(), b.clone()]))
        .chain(preset)
    {
        if !runs.contains(&k) {
            runs.push(k);
        }
    }
    let must_succeed: Vec<bool> = runs
        .iter()
        .map(|r| own.contains(r) || sides.iter().any(|(a, b)| a == r || b == r))
        .collect();
    // removed on every way out when verify made it
    let _scratch;
    let dir = match out {
        Some(o) => o.to_path_buf(),
        None => {
            let d = std::env::temp_dir().join(format!("sphbench-verify-{}", std::process::id()));
            _scratch = Scratch(d.clone());
            d
        }
    };
    let refs: Vec<&Run> = runs.iter().collect();
    let exec = Execution {
        jobs,
        threads: None,
        checkpoint_every: None,
    };
    let ran = matrix::run_cases(&refs, &dir, &exec, false, None, "verify")?;
    if let Some(sig) = crate::interrupt::requested() {
        println!("verify: interrupted");
        return Ok(ExitCode::from(crate::interrupt::exit_status(sig)));
    }
    let rows = matrix::rows_on_disk(&[dir.as_path()], &runs)?;
    let width = runs.iter().map(|r| r.id().len()).max().unwrap_or(8).max(8);
    println!(
        "{:<width$} {:>7} {:>6} {:>8} {:>10}  headline metrics; verdict",
        "case", "N", "steps", "seconds", "upd/s/core"
    );
    let mut failures = Vec::new();
    let mut results: BTreeMap<String, BTreeMap<String, f64>> = BTreeMap::new();
    let mut pinned: BTreeMap<String, RunPin> = BTreeMap::new();
    let policy = file.snapshot.clone().unwrap_or(Policy {
        rel: 0.0,
        rationale: String::new(),
        rules: Vec::new(),
    });
    for (key, &strict) in runs.iter().zip(&must_succeed) {
        let label = key.id();
        let row = rows.iter().find(|r| r.case == *key && r.current);
        let rec = match row.map(|r| &r.outcome) {
            Some(Outcome::Done(rec)) => rec.as_ref().clone(),
            other => {
                let why = match (other, ran.errors.iter().find(|(c, _)| c == key)) {
                    (_, Some((_, msg))) | (Some(Outcome::Error(msg)), _) => msg.clone(),
                    _ => "no record".to_string(),
                };
                println!("{label:<width$} could not run: {why}; FAIL");
                failures.push(format!("{label}: could not run: {why}"));
                results.insert(label, BTreeMap::new());
                continue;
            }
        };
        let mut bad: Vec<String> = Vec::new();
        // a numerical failure of a preset run is a result (the snapshot pins it); of a
        // checked run, a regression
        if let Some(f) = &rec.failure
            && strict
        {
            bad.push(format!("run failed at t = {}: {}", f.t, f.reason));
        }
        if rec.status == "interrupted" {
            bad.push("interrupted".into());
        }
        for (c, _) in cases.iter().zip(&own).filter(|(_, r)| *r == key) {
            for (k, &limit) in &c.max {
                match rec.metrics.get(k) {
                    Some(&v) if v <= limit => {}
                    Some(&v) => bad.push(format!("{k} = {v:.4e} > {limit:.4e}")),
                    None => bad.push(format!("metric {k} missing")),
                }
            }
            for (k, &limit) in &c.min {
                match rec.metrics.get(k) {
                    Some(&v) if v >= limit => {}
                    Some(&v) => bad.push(format!("{k} = {v:.4e} < {limit:.4e}")),
                    None => bad.push(format!("metric {k} missing")),
                }
            }
        }
        let headline: Vec<String> = problems::lookup(&key.problem)?
            .headline()
            .iter()
            .filter_map(|k| rec.metrics.get(*k).map(|v| format!("{k} {v:.4e}")))
            .collect();
        println!(
            "{:<width$} {:>7} {:>6} {:>8.3} {:>10.3e}  {}; {}",
            label,
            rec.particles,
            rec.steps,
            rec.wall_seconds,
            rec.particle_updates_per_second_per_core,
            headline.join(", "),
            if bad.is_empty() {
                match &rec.failure {
                    Some(f) => format!("failed at t = {:.4} as recorded before", f.t),
                    None => "ok".to_string(),
                }
            } else {
                format!("FAIL: {}", bad.join("; "))
            }
        );
        if !bad.is_empty() {
            failures.push(format!("{label}: {}", bad.join("; ")));
        }
        let bounded: BTreeSet<&str> = cases
            .iter()
            .zip(&own)
            .filter(|(_, r)| *r == key)
            .flat_map(|(c, _)| c.max.keys().chain(c.min.keys()).map(String::as_str))
            .collect();
        pinned.insert(label.clone(), norms(&rec, &bounded, &policy));
        // a failed or interrupted run has nothing a claim may use
        let usable = rec.failure.is_none() && rec.status == "ok";
        results.insert(label, if usable { rec.metrics } else { BTreeMap::new() });
    }
    for (cl, (a, b)) in claims.iter().zip(&sides) {
        let (x, y) = (
            results[&a.id()].get(&cl.metric).copied(),
            results[&b.id()].get(&cl.metric).copied(),
        );
        let ratio = x.zip(y).map(|(x, y)| x / y);
        // a metric that is missing (a failed run) fails the claim
        let ok = ratio.is_some_and(|r| r <= cl.max_ratio);
        println!(
            "claim: {} = {} <= {} : {}  ({})",
            cl.describe(),
            ratio.map_or("missing".into(), |r| format!("{r:.3}")),
            cl.max_ratio,
            if ok { "ok" } else { "FAIL" },
            cl.rationale
        );
        if !ok {
            failures.push(format!("claim on {} failed", cl.describe()));
        }
    }
    let set = if quick { "quick" } else { "full" };
    let snapshots = workspace_root().join("reference/snapshots");
    let problem_of: BTreeMap<String, String> =
        runs.iter().map(|r| (r.id(), r.problem.clone())).collect();
    match if own_file {
        None
    } else {
        check_norms(&snapshots, set, &pinned, &problem_of, &policy, accept)
    } {
        None if own_file => println!("norms: not snapshot-checked (a bounds file of your own)"),
        None => println!(
            "norms: {} runs' error norms within their tolerances of \
             reference/snapshots/verify-{set}.json",
            pinned.len()
        ),
        Some(why) => {
            println!("norms: {why}");
            failures.push(format!("snapshot verify-{set}: {why}"));
        }
    }
    let skipped = file.claims.len() - claims.len();
    if skipped > 0 {
        println!("({skipped} claim(s) belong to the full set only: run without --quick)");
    }
    if failures.is_empty() {
        println!(
            "verify: all checks passed ({} runs, {} claims)",
            runs.len(),
            claims.len()
        );
        Ok(ExitCode::SUCCESS)
    } else {
        println!("verify: {} regression(s):", failures.len());
        for f in &failures {
            println!("  {f}");
        }
        Ok(ExitCode::from(1))
    }
}
