//! `cargo xtask verify`: run the verification set and check every bound in reference/verify.json.

use anyhow::{Context, Result};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;
use std::process::ExitCode;

use crate::run::{RunOptions, execute};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BoundsFile {
    #[allow(dead_code)]
    about: String,
    cases: Vec<Case>,
    #[serde(default)]
    claims: Vec<Claim>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Case {
    problem: String,
    scheme: String,
    gradient: String,
    /// GSPH limiter; absent for other schemes.
    limiter: Option<String>,
    n: usize,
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

/// A relation between two cases: metric(n_high) <= max_ratio * metric(n_low).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Claim {
    problem: String,
    scheme: String,
    gradient: String,
    metric: String,
    n_low: usize,
    n_high: usize,
    max_ratio: f64,
    rationale: String,
}

pub fn verify(quick: bool, out: Option<&Path>, bounds: &Path) -> Result<ExitCode> {
    let text = std::fs::read_to_string(bounds)
        .with_context(|| format!("cannot read bounds file {}", bounds.display()))?;
    let file: BoundsFile = serde_json::from_str(&text)
        .with_context(|| format!("{} is not a valid bounds file", bounds.display()))?;
    let cases: Vec<&Case> = file.cases.iter().filter(|c| c.quick || !quick).collect();
    anyhow::ensure!(!cases.is_empty(), "{}: no cases selected", bounds.display());
    println!(
        "{:<32} {:>6} {:>6} {:>8} {:>10}  headline metrics; verdict",
        "case (n)", "N", "steps", "seconds", "upd/s/core"
    );
    let mut failures = Vec::new();
    let mut results: BTreeMap<(String, String, String, usize), BTreeMap<String, f64>> =
        BTreeMap::new();
    for c in cases {
        let opts = RunOptions {
            progress: true,
            ..RunOptions::new(
                &c.problem,
                c.scheme.parse()?,
                c.gradient.parse()?,
                c.limiter.as_deref().map(str::parse).transpose()?,
                c.n,
            )
        };
        let label = match &c.limiter {
            Some(l) => format!("{}-{}-{}-{l}-n{}", c.problem, c.scheme, c.gradient, c.n),
            None => format!("{}-{}-{}-n{}", c.problem, c.scheme, c.gradient, c.n),
        };
        let dir = out.map(|o| o.join(&label));
        let rec = execute(&opts, dir.as_deref())?;
        let mut bad: Vec<String> = Vec::new();
        if let Some(f) = &rec.failure {
            bad.push(format!("run failed at t = {}: {}", f.t, f.reason));
        }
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
        let headline: Vec<String> = problems::lookup(&c.problem)?
            .headline()
            .iter()
            .filter_map(|k| rec.metrics.get(*k).map(|v| format!("{k} {v:.4e}")))
            .collect();
        println!(
            "{:<32} {:>6} {:>6} {:>8.3} {:>10.3e}  {}; {}",
            label,
            rec.particles,
            rec.steps,
            rec.wall_seconds,
            rec.particle_updates_per_second_per_core,
            headline.join(", "),
            if bad.is_empty() {
                "ok".to_string()
            } else {
                format!("FAIL: {}", bad.join("; "))
            }
        );
        if !bad.is_empty() {
            failures.push(format!("{label}: {}", bad.join("; ")));
        }
        if c.limiter.is_none() {
            results.insert(
                (c.problem.clone(), c.scheme.clone(), c.gradient.clone(), c.n),
                rec.metrics,
            );
        }
    }
    for cl in &file.claims {
        let key = |n| {
            (
                cl.problem.clone(),
                cl.scheme.clone(),
                cl.gradient.clone(),
                n,
            )
        };
        let (Some(lo), Some(hi)) = (results.get(&key(cl.n_low)), results.get(&key(cl.n_high)))
        else {
            continue; // not in this selection
        };
        let (a, b) = (
            lo.get(&cl.metric).copied().unwrap_or(f64::NAN),
            hi.get(&cl.metric).copied().unwrap_or(f64::NAN),
        );
        let ok = b <= cl.max_ratio * a;
        println!(
            "claim: {} {} {} {}(n={}) / {}(n={}) = {:.3} <= {} : {}  ({})",
            cl.problem,
            cl.scheme,
            cl.gradient,
            cl.metric,
            cl.n_high,
            cl.metric,
            cl.n_low,
            b / a,
            cl.max_ratio,
            if ok { "ok" } else { "FAIL" },
            cl.rationale
        );
        if !ok {
            failures.push(format!("claim on {} {} failed", cl.problem, cl.metric));
        }
    }
    if failures.is_empty() {
        println!("verify: all checks passed");
        Ok(ExitCode::SUCCESS)
    } else {
        println!("verify: {} regression(s):", failures.len());
        for f in &failures {
            println!("  {f}");
        }
        Ok(ExitCode::from(1))
    }
}
