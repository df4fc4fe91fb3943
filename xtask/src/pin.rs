//! The pinned error norms of `cargo xtask verify`: each run's values at full precision in
//! `reference/snapshots/verify-<set>.json`, compared one by one with a tolerance.
//!
//! Rounded strings were the earlier pin, and a value that sat near a rounding boundary
//! flipped its last digit on any change of 1e-12; a tolerance says instead how far a value
//! may move. The default (relative 1e-9) catches every real change of the numerics, since
//! results are bit for bit the same on every host and thread count; quantities that amplify
//! round-off (an instability past its growth, a conservation error at round-off level) get
//! their own tolerance or are left out, each with its reason, in the `snapshot` section of
//! `reference/verify.json`.

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;

use crate::record::{RunRecord, write_atomic};

/// How far the pinned values may move: `|now - pinned| <= rel |pinned| + abs`.
#[derive(Deserialize, Clone, Debug)]
#[serde(deny_unknown_fields)]
pub struct Policy {
    /// The relative tolerance of every value without a rule of its own.
    pub rel: f64,
    #[allow(dead_code)]
    pub rationale: String,
    /// Rules for single metrics, the first match wins.
    #[serde(default)]
    pub rules: Vec<Rule>,
}

/// A metric's own tolerance, or its exclusion from the pin (`skip`).
#[derive(Deserialize, Clone, Debug)]
#[serde(deny_unknown_fields)]
pub struct Rule {
    /// The problem it applies to (every problem when absent).
    #[serde(default)]
    pub problem: Option<String>,
    /// A metric name, or `failed` for the time of a recorded numerical failure.
    pub metric: String,
    #[serde(default)]
    pub rel: Option<f64>,
    #[serde(default)]
    pub abs: Option<f64>,
    /// Not pinned at all: nothing is stored or compared.
    #[serde(default)]
    pub skip: bool,
    pub rationale: String,
}

/// The tolerance of one value (see [`Policy::tolerance`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance {
    pub rel: f64,
    pub abs: f64,
}

impl Policy {
    /// Checks what the bounds file cannot type: finite, non-negative tolerances, a reason for
    /// each rule, and a rule that does something.
    pub fn validate(&self) -> Result<()> {
        let ok = |x: f64| x.is_finite() && x >= 0.0;
        anyhow::ensure!(
            ok(self.rel) && self.rel < 1.0,
            "snapshot: rel must be in [0, 1), got {}",
            self.rel
        );
        for r in &self.rules {
            let what = format!(
                "snapshot rule {}{}",
                r.problem
                    .as_deref()
                    .map_or(String::new(), |p| format!("{p} ")),
                r.metric
            );
            anyhow::ensure!(!r.rationale.trim().is_empty(), "{what}: empty rationale");
            anyhow::ensure!(
                r.skip != (r.rel.is_some() || r.abs.is_some()),
                "{what}: give either skip or a tolerance (rel and/or abs)"
            );
            for x in r.rel.iter().chain(&r.abs) {
                anyhow::ensure!(ok(*x), "{what}: a tolerance must be a number >= 0, got {x}");
            }
        }
        Ok(())
    }

    /// The tolerance of `problem`'s `metric`, or None when a rule leaves it out of the pin.
    pub fn tolerance(&self, problem: &str, metric: &str) -> Option<Tolerance> {
        let rule = self
            .rules
            .iter()
            .find(|r| r.metric == metric && r.problem.as_deref().is_none_or(|p| p == problem));
        match rule {
            Some(r) if r.skip => None,
            Some(r) => Some(Tolerance {
                rel: r.rel.unwrap_or(0.0),
                abs: r.abs.unwrap_or(0.0),
            }),
            None => Some(Tolerance {
                rel: self.rel,
                abs: 0.0,
            }),
        }
    }
}

/// A value as stored: a number, or the name of a non-finite one (JSON has no NaN).
fn stored(x: f64) -> Value {
    serde_json::Number::from_f64(x).map_or_else(|| Value::String(format!("{x}")), Value::Number)
}

fn number(v: &Value) -> Option<f64> {
    match v {
        Value::Number(n) => n.as_f64(),
        Value::String(s) => s.parse().ok().filter(|x: &f64| !x.is_finite()),
        _ => None,
    }
}

/// One run's pinned values: its metrics, or `failed` with the step, time and class of its
/// recorded failure.
pub type RunPin = BTreeMap<String, Value>;

/// A run's pinned values: the metrics the caller selected, without those the policy skips;
/// a failed run as its failure.
pub fn of_record(rec: &RunRecord, keep: impl Fn(&str) -> bool, policy: &Policy) -> RunPin {
    let problem = &rec.spec.problem;
    if let Some(f) = &rec.failure {
        let mut failed = serde_json::Map::new();
        failed.insert("step".into(), Value::from(f.step));
        if policy.tolerance(problem, "failed").is_some() {
            failed.insert("t".into(), stored(f.t));
        }
        failed.insert("class".into(), Value::from(f.class.clone()));
        return RunPin::from([("failed".to_string(), Value::Object(failed))]);
    }
    rec.metrics
        .iter()
        .filter(|(k, _)| keep(k) && policy.tolerance(problem, k).is_some())
        .map(|(k, &v)| (k.clone(), stored(v)))
        .collect()
}

/// The stored file.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    about: String,
    runs: BTreeMap<String, RunPin>,
}

pub fn load(path: &Path) -> Result<BTreeMap<String, RunPin>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read the pinned norms {}", path.display()))?;
    let f: File = serde_json::from_str(&text)
        .with_context(|| format!("{} is not a file of pinned norms", path.display()))?;
    Ok(f.runs)
}

pub fn save(path: &Path, about: &str, runs: &BTreeMap<String, RunPin>) -> Result<()> {
    let f = File {
        about: about.to_string(),
        runs: runs.clone(),
    };
    let mut text = serde_json::to_string_pretty(&f)?;
    text.push('\n');
    write_atomic(path, text.as_bytes())
}

/// One difference between the pinned and the new values, as a line for the report.
#[derive(Debug, PartialEq)]
pub struct Moved {
    pub run: String,
    pub what: String,
}

/// `(problem of a run id)`: the pin's keys are run ids, whose problem the caller knows.
pub fn compare(
    pinned: &BTreeMap<String, RunPin>,
    now: &BTreeMap<String, RunPin>,
    problem_of: impl Fn(&str) -> String,
    policy: &Policy,
) -> Vec<Moved> {
    let mut out = Vec::new();
    let mut say = |run: &str, what: String| {
        out.push(Moved {
            run: run.to_string(),
            what,
        })
    };
    for run in pinned.keys().filter(|k| !now.contains_key(*k)) {
        say(run, "pinned but not run now".into());
    }
    for (run, new) in now {
        let Some(old) = pinned.get(run) else {
            say(run, "not pinned (a new run)".into());
            continue;
        };
        let problem = problem_of(run);
        for k in old.keys().filter(|k| !new.contains_key(*k)) {
            say(run, format!("{k}: pinned {} but not measured now", old[k]));
        }
        for (k, v) in new {
            let Some(o) = old.get(k) else {
                say(run, format!("{k} = {v}: not pinned"));
                continue;
            };
            if k == "failed" {
                if let Some(why) = failure_moved(o, v, policy.tolerance(&problem, "failed")) {
                    say(run, why);
                }
                continue;
            }
            let tol = policy
                .tolerance(&problem, k)
                .unwrap_or(Tolerance { rel: 0.0, abs: 0.0 });
            if let Some(why) = value_moved(number(o), number(v), tol) {
                say(run, format!("{k}: {o} -> {v} ({why})"));
            }
        }
    }
    out
}

/// Why `now` is not within `tol` of `pinned`, or None.
fn value_moved(pinned: Option<f64>, now: Option<f64>, tol: Tolerance) -> Option<String> {
    let (Some(a), Some(b)) = (pinned, now) else {
        return Some("not a number".into());
    };
    if a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()) {
        return None;
    }
    let d = (b - a).abs();
    let allowed = tol.rel * a.abs() + tol.abs;
    if d <= allowed {
        None
    } else {
        let rel = if a != 0.0 { d / a.abs() } else { f64::INFINITY };
        Some(format!(
            "relative change {rel:.2e}, allowed {:.1e}{}",
            tol.rel,
            if tol.abs > 0.0 {
                format!(" + {:.1e}", tol.abs)
            } else {
                String::new()
            }
        ))
    }
}

fn failure_moved(pinned: &Value, now: &Value, tol: Option<Tolerance>) -> Option<String> {
    let field = |v: &Value, k: &str| v.get(k).cloned().unwrap_or(Value::Null);
    for k in ["step", "class"] {
        if field(pinned, k) != field(now, k) {
            return Some(format!(
                "failed: {k} {} -> {}",
                field(pinned, k),
                field(now, k)
            ));
        }
    }
    let tol = tol?;
    value_moved(number(&field(pinned, "t")), number(&field(now, "t")), tol).map(|why| {
        format!(
            "failed: t {} -> {} ({why})",
            field(pinned, "t"),
            field(now, "t")
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn policy() -> Policy {
        serde_json::from_str(
            r#"{"rel": 1e-9, "rationale": "deterministic",
                "rules": [
                  {"problem": "kh", "metric": "mode_amplitude_end", "rel": 0.3, "rationale": "chaotic"},
                  {"problem": "kh", "metric": "growth_rate", "skip": true, "rationale": "fit window"},
                  {"metric": "energy_err", "abs": 1e-12, "rationale": "round-off"}
                ]}"#,
        )
        .unwrap()
    }

    fn pin(run: &str, entries: &[(&str, Value)]) -> BTreeMap<String, RunPin> {
        BTreeMap::from([(
            run.to_string(),
            entries
                .iter()
                .map(|(k, v)| (k.to_string(), v.clone()))
                .collect(),
        )])
    }

    fn moved(a: &BTreeMap<String, RunPin>, b: &BTreeMap<String, RunPin>) -> Vec<String> {
        let problem = |run: &str| run.split('-').next().unwrap().to_string();
        compare(a, b, problem, &policy())
            .into_iter()
            .map(|m| format!("{} {}", m.run, m.what))
            .collect()
    }

    #[test]
    fn values_are_compared_with_their_tolerance() {
        let p = policy();
        p.validate().unwrap();
        let a = pin("sod-ssph-std-n400", &[("l1_rho", stored(6.126e-3))]);
        assert!(moved(&a, &a).is_empty());
        // 1e-12 relative: a change of the last bits, within 1e-9
        let b = pin(
            "sod-ssph-std-n400",
            &[("l1_rho", stored(6.126e-3 * (1.0 + 1e-12)))],
        );
        assert!(moved(&a, &b).is_empty());
        // what used to flip a rounded third digit: 8.585068e-3 -> 8.585099e-3 (3.6e-6)
        let c = pin(
            "sod-ssph-std-n400",
            &[("l1_rho", stored(6.126e-3 * (1.0 + 3.6e-6)))],
        );
        let m = moved(&a, &c);
        assert_eq!(m.len(), 1, "{m:?}");
        assert!(m[0].contains("l1_rho") && m[0].contains("3.60e-6"), "{m:?}");
        // the chaotic KH amplitude moves by its own tolerance; the skipped rate not at all
        let k = |amp: f64, rate: f64| {
            pin(
                "kh-ssph-std-n64",
                &[
                    ("mode_amplitude_end", stored(amp)),
                    ("growth_rate", stored(rate)),
                ],
            )
        };
        assert!(moved(&k(2.91e-2, 3.0), &k(3.08e-2, 3.0)).is_empty());
        assert_eq!(moved(&k(2.91e-2, 3.0), &k(4.0e-2, 3.0)).len(), 1);
        assert_eq!(p.tolerance("kh", "growth_rate"), None);
        assert!(p.tolerance("sod", "growth_rate").is_some());
        // a round-off-level conservation error: absolute 1e-12
        let e = |x: f64| pin("sedov-fvm-n32", &[("energy_err", stored(x))]);
        assert!(moved(&e(1.33e-14), &e(-2.1e-14)).is_empty());
        assert_eq!(moved(&e(1.33e-14), &e(5e-12)).len(), 1);
        // NaN equals NaN; a number does not equal NaN
        let n = |x: f64| pin("sod-ssph-std-n400", &[("l1_rho", stored(x))]);
        assert!(moved(&n(f64::NAN), &n(f64::NAN)).is_empty());
        assert_eq!(moved(&n(f64::NAN), &n(1.0)).len(), 1);
    }

    #[test]
    fn runs_and_metrics_that_appear_or_vanish_are_differences() {
        let a = pin(
            "sod-ssph-std-n400",
            &[("l1_rho", stored(1.0)), ("l1_u", stored(2.0))],
        );
        let fewer = pin("sod-ssph-std-n400", &[("l1_rho", stored(1.0))]);
        let m = moved(&a, &fewer);
        assert!(
            m.len() == 1 && m[0].contains("l1_u") && m[0].contains("not measured"),
            "{m:?}"
        );
        assert_eq!(moved(&fewer, &a).len(), 1);
        let other = pin("sod-ssph-std-n800", &[("l1_rho", stored(1.0))]);
        let m = moved(&a, &other);
        assert_eq!(m.len(), 2, "{m:?}");
        assert!(m.iter().any(|s| s.contains("not run now")));
        assert!(m.iter().any(|s| s.contains("a new run")));
    }

    #[test]
    fn a_failure_is_pinned_by_step_class_and_time() {
        let f = |step: u64, t: f64, class: &str| {
            let v = serde_json::json!({"step": step, "t": stored(t), "class": class});
            pin("sedov-gsph-std-superbee-n16", &[("failed", v)])
        };
        let a = f(170, 2.2e-2, "negative-energy");
        assert!(moved(&a, &a).is_empty());
        assert_eq!(moved(&a, &f(171, 2.2e-2, "negative-energy")).len(), 1);
        assert_eq!(moved(&a, &f(170, 2.2e-2, "nan")).len(), 1);
        assert_eq!(moved(&a, &f(170, 2.3e-2, "negative-energy")).len(), 1);
    }

    #[test]
    fn a_policy_without_reasons_or_with_bad_numbers_is_refused() {
        let bad = |s: &str| {
            serde_json::from_str::<Policy>(s)
                .unwrap()
                .validate()
                .is_err()
        };
        assert!(bad(r#"{"rel": -1, "rationale": "x"}"#));
        assert!(bad(
            r#"{"rel": 1e-9, "rationale": "x", "rules": [{"metric": "a", "rel": 0.1, "rationale": " "}]}"#
        ));
        assert!(bad(
            r#"{"rel": 1e-9, "rationale": "x", "rules": [{"metric": "a", "rationale": "r"}]}"#
        ));
        assert!(bad(
            r#"{"rel": 1e-9, "rationale": "x", "rules": [{"metric": "a", "skip": true, "rel": 1, "rationale": "r"}]}"#
        ));
        assert!(!bad(
            r#"{"rel": 1e-9, "rationale": "x", "rules": [{"metric": "a", "skip": true, "rationale": "r"}]}"#
        ));
    }

    #[test]
    fn a_pin_survives_its_file() {
        let d = std::env::temp_dir().join(format!("sphbench-pin-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let path = d.join("verify-unit.json");
        let a = pin(
            "sod-ssph-std-n400",
            &[
                ("l1_rho", stored(0.1 + 0.2)),
                ("x", stored(f64::NAN)),
                ("y", stored(f64::INFINITY)),
            ],
        );
        save(&path, "unit", &a).unwrap();
        let b = load(&path).unwrap();
        assert_eq!(b, a);
        assert_eq!(
            number(&b["sod-ssph-std-n400"]["l1_rho"]).unwrap().to_bits(),
            (0.1f64 + 0.2).to_bits()
        );
        std::fs::write(&path, "{").unwrap();
        assert!(load(&path).is_err());
        let _ = std::fs::remove_dir_all(&d);
    }
}
