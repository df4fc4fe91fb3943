//! One run: build a problem's scene, evolve it, write snapshots and the run record.

use anyhow::{Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::Path;
use std::time::Instant;

use problems::{AnyProblem, Problem};
use sph::{GradientKind, LimiterKind, SchemeKind, Simulation, SolverConfig};

use crate::record::{
    FailureRecord, RunRecord, RunSpec, git_commit, snapshot_csv, write_atomic, write_json,
};

/// What to run; validated choices only.
#[derive(Clone, Debug)]
pub struct RunOptions {
    pub problem: String,
    pub scheme: SchemeKind,
    pub gradient: GradientKind,
    /// GSPH limiter (None: the default, van Leer); must be None for other schemes.
    pub limiter: Option<LimiterKind>,
    /// Keep grad-h factors under IA gradients.
    pub ia_gradh: bool,
    /// GSPH grad-h (Omega) factors.
    pub gsph_gradh: bool,
    /// IA condition-number limit (None: the solver default).
    pub kappa_max: Option<f64>,
    pub n: usize,
    pub t_end: Option<f64>,
    pub threads: usize,
    /// Show a progress bar (only drawn on a terminal).
    pub progress: bool,
}

/// Run and, with `out`, write `out/snapshots/t<T>.csv` and `out/run.json`.
pub fn execute(opts: &RunOptions, out: Option<&Path>) -> Result<RunRecord> {
    let problem = problems::lookup(&opts.problem)?;
    match &problem {
        AnyProblem::D1(p) => run_dim::<1>(p.as_ref(), opts, out),
        AnyProblem::D2(p) => run_dim::<2>(p.as_ref(), opts, out),
        AnyProblem::D3(p) => run_dim::<3>(p.as_ref(), opts, out),
    }
}

fn run_dim<const D: usize>(
    problem: &dyn Problem<D>,
    opts: &RunOptions,
    out: Option<&Path>,
) -> Result<RunRecord> {
    let scene = problem.scene(opts.n)?;
    let t_end = opts.t_end.unwrap_or(scene.t_end);
    if !(t_end.is_finite() && t_end > 0.0) {
        bail!("t-end must be a positive number, got {t_end}");
    }
    let mut outputs: Vec<f64> = scene
        .outputs
        .iter()
        .copied()
        .filter(|&t| t < t_end)
        .collect();
    outputs.push(t_end);
    let cfg = SolverConfig {
        scheme: opts.scheme,
        gradient: opts.gradient,
        limiter: opts.limiter,
        ia_gradh: opts.ia_gradh,
        gsph_gradh: opts.gsph_gradh,
        threads: opts.threads,
        ..Default::default()
    };
    let cfg = SolverConfig {
        kappa_max: opts.kappa_max.unwrap_or(cfg.kappa_max),
        ..cfg
    };
    cfg.validate(D)?;
    let spec = RunSpec {
        problem: problem.name().to_string(),
        scheme: opts.scheme.to_string(),
        gradient: opts.gradient.to_string(),
        limiter: cfg.effective_limiter().map(|l| l.to_string()),
        kernel: "quintic".into(),
        n: opts.n,
        t_end,
        dimension: D,
        ia_gradh: cfg.ia_gradh,
        gsph_gradh: cfg.gsph_gradh,
        kappa_max: cfg.kappa_max,
    };
    if let Some(dir) = out {
        std::fs::create_dir_all(dir.join("snapshots")).map_err(|e| {
            anyhow::anyhow!("cannot create output directory {}: {e}", dir.display())
        })?;
    }
    let bar = progress_bar(opts.progress, &spec);
    let mut wall = 0.0;
    let clock = Instant::now();
    let mut sim = Simulation::new(scene.particles, scene.domain, scene.gamma, &cfg)?;
    wall += clock.elapsed().as_secs_f64();
    let start_totals = sim.totals();
    let mut snapshots = Vec::new();
    let mut metrics = Default::default();
    let mut failure = None;
    for &t_out in &outputs {
        let clock = Instant::now();
        let result = sim.advance_to(t_out, &mut |s| {
            bar.set_position((1000.0 * s.t / t_end) as u64);
            if s.step % 16 == 0 {
                bar.set_message(format!("step {} dt {:.2e}", s.step, s.dt));
            }
        });
        wall += clock.elapsed().as_secs_f64();
        if let Err(f) = result {
            // the state after a failed step is not a solution: record no metrics
            metrics = Default::default();
            failure = Some(FailureRecord {
                t: f.t,
                step: f.step,
                reason: f.reason.to_string(),
                class: f.reason.class().to_string(),
            });
            break;
        }
        let snap = sim.snapshot();
        metrics = problem.measure(&snap);
        // JSON has no NaN: a metric that could not be formed is left out
        metrics.retain(|_, v| v.is_finite());
        if let Some(dir) = out {
            let rel = format!("snapshots/t{t_out:.4}.csv");
            write_atomic(&dir.join(&rel), &snapshot_csv(&snap)?)?;
            snapshots.push(rel);
        }
    }
    bar.finish_and_clear();
    let end_totals = sim.totals();
    let c = sim.counters();
    let particles = sim.len();
    let threads = sim.threads();
    let record = RunRecord {
        spec,
        status: if failure.is_some() { "failed" } else { "ok" }.into(),
        failure,
        metrics,
        particles,
        steps: sim.steps(),
        t_reached: sim.time(),
        wall_seconds: wall,
        threads,
        particle_updates_per_second_per_core: particles as f64 * sim.steps() as f64
            / (wall * threads as f64),
        pair_interactions_per_second: c.pairs as f64 / wall,
        counters: c,
        energy_drift: Some((end_totals.energy - start_totals.energy) / start_totals.energy)
            .filter(|d| d.is_finite()),
        totals_start: start_totals,
        totals_end: Some(end_totals).filter(|t| {
            let v = [
                t.mass,
                t.energy,
                t.momentum[0],
                t.momentum[1],
                t.momentum[2],
            ];
            v.iter().all(|x| x.is_finite())
        }),
        crate_version: env!("CARGO_PKG_VERSION").into(),
        git_commit: git_commit(),
        snapshots,
    };
    if let Some(dir) = out {
        write_json(&dir.join("run.json"), &record)?;
    }
    Ok(record)
}

fn progress_bar(show: bool, spec: &RunSpec) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(1000);
    bar.set_style(
        ProgressStyle::with_template("{prefix} [{bar:30}] {percent:>3}% {elapsed} {msg}")
            .expect("static template")
            .progress_chars("=> "),
    );
    bar.set_prefix(format!(
        "{} {} {} n={}",
        spec.problem, spec.scheme, spec.gradient, spec.n
    ));
    bar
}
