//! One run: build a problem's scene, evolve it, write snapshots and the run record.

use anyhow::{Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::Path;
use std::time::Instant;

use problems::Problem;
use sph::{GradientKind, KernelKind, LimiterKind, SchemeKind, Simulation, SolverConfig};

use crate::record::{
    FailureRecord, RunRecord, RunSpec, git_commit, profiles_csv, snapshot_csv, write_atomic,
    write_json,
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
    /// Neighbour number (None: 7 / 32 / 128 by dimension).
    pub neighbours: Option<f64>,
    pub kernel: KernelKind,
    pub n: usize,
    pub t_end: Option<f64>,
    /// K evenly spaced snapshots plus the end (None: the problem's output times).
    pub outputs: Option<usize>,
    pub threads: usize,
    /// Show a progress bar (only drawn on a terminal).
    pub progress: bool,
}

impl RunOptions {
    /// The problem's defaults for everything but the combination and the resolution.
    pub fn new(
        problem: &str,
        scheme: SchemeKind,
        gradient: GradientKind,
        limiter: Option<LimiterKind>,
        n: usize,
    ) -> Self {
        Self {
            problem: problem.to_string(),
            scheme,
            gradient,
            limiter,
            ia_gradh: false,
            gsph_gradh: false,
            kappa_max: None,
            neighbours: None,
            kernel: KernelKind::Quintic,
            n,
            t_end: None,
            outputs: None,
            threads: 0,
            progress: false,
        }
    }
}

/// Run and, with `out`, write `out/snapshots/*.csv`, `out/exact/*.csv` and `out/run.json`.
pub fn execute(opts: &RunOptions, out: Option<&Path>) -> Result<RunRecord> {
    let problem = problems::lookup(&opts.problem)?;
    problems::with_problem!(&problem, p => run_dim(p.as_ref(), opts, out))
}

/// File name shared by a snapshot and its exact curves: output index, then the time at full
/// precision, so that names are unique and sort in time order.
fn output_name(k: usize, t: f64) -> String {
    format!("{k:04}-t{t}.csv")
}

fn run_dim<const D: usize>(
    problem: &dyn Problem<D>,
    opts: &RunOptions,
    out: Option<&Path>,
) -> Result<RunRecord> {
    let scene = problem.scene(opts.n)?;
    let t_end = opts.t_end.unwrap_or(scene.t_end);
    if !(t_end.is_finite() && t_end > 0.0) {
        bail!("--t-end must be a positive number, got {t_end}");
    }
    let outputs = match opts.outputs {
        Some(0) => bail!("--outputs must be at least 1"),
        Some(k) => problems::even_outputs(t_end, k),
        None => problem.outputs(t_end),
    };
    // every stop of the run: outputs and series times, ascending, without repeats
    let mut stops: Vec<(f64, bool)> = outputs.iter().map(|&t| (t, true)).collect();
    stops.extend(problem.series_times(t_end).into_iter().map(|t| (t, false)));
    stops.sort_by(|a, b| a.0.total_cmp(&b.0).then(b.1.cmp(&a.1)));
    stops.dedup_by(|b, a| {
        let same = (a.0 - b.0).abs() <= 1e-12 * t_end;
        a.1 |= same && b.1;
        same
    });
    let cfg = SolverConfig {
        scheme: opts.scheme,
        gradient: opts.gradient,
        limiter: opts.limiter,
        ia_gradh: opts.ia_gradh,
        gsph_gradh: opts.gsph_gradh,
        neighbours: opts.neighbours,
        kernel: opts.kernel,
        threads: opts.threads,
        ..Default::default()
    };
    let cfg = SolverConfig {
        kappa_max: opts.kappa_max.unwrap_or(cfg.kappa_max),
        ..cfg
    };
    let neighbours = cfg.validate(D)?;
    let spec = RunSpec {
        problem: problem.name().to_string(),
        scheme: opts.scheme.to_string(),
        gradient: opts.gradient.to_string(),
        limiter: cfg.effective_limiter().map(|l| l.to_string()),
        kernel: cfg.kernel.to_string(),
        neighbours,
        n: opts.n,
        t_end,
        outputs: opts.outputs,
        dimension: D,
        ia_gradh: cfg.ia_gradh,
        gsph_gradh: cfg.gsph_gradh,
        kappa_max: cfg.kappa_max,
    };
    if let Some(dir) = out {
        for sub in ["snapshots", "exact"] {
            std::fs::create_dir_all(dir.join(sub)).map_err(|e| {
                anyhow::anyhow!("cannot create output directory {}: {e}", dir.display())
            })?;
        }
    }
    let bar = progress_bar(opts.progress, &spec);
    let mut wall = 0.0;
    let clock = Instant::now();
    let mut sim = Simulation::new(scene.particles, scene.domain, scene.gamma, &cfg)?;
    wall += clock.elapsed().as_secs_f64();
    let start_totals = sim.totals();
    let start = sim.snapshot();
    let mut snapshots = Vec::new();
    let mut exact_files = Vec::new();
    let mut metrics = Default::default();
    let mut series = problems::Series::new();
    let mut failure = None;
    for &(t_stop, is_output) in &stops {
        let clock = Instant::now();
        let result = sim.advance_to(t_stop, &mut |s| {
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
        for (k, v) in problem.series(&snap, &start) {
            series.entry(k).or_default().push((snap.t, v));
        }
        if t_stop == t_end {
            metrics = problem.measure(&snap, &start);
            metrics.extend(problem.series_metrics(&series));
            // JSON has no NaN: a metric that could not be formed is left out
            metrics.retain(|_, v| v.is_finite());
        }
        if is_output && let Some(dir) = out {
            let name = output_name(snapshots.len(), t_stop);
            let rel = format!("snapshots/{name}");
            write_atomic(&dir.join(&rel), &snapshot_csv(&snap)?)?;
            snapshots.push(rel);
            if let Some(prof) = problem.exact(t_stop, EXACT_SAMPLES) {
                let rel = format!("exact/{name}");
                write_atomic(&dir.join(&rel), &profiles_csv(&prof)?)?;
                exact_files.push(rel);
            }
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
        series: series
            .into_iter()
            .map(|(k, v)| (k, v.into_iter().filter(|p| p.1.is_finite()).collect()))
            .collect(),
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
        exact: exact_files,
    };
    if let Some(dir) = out {
        write_json(&dir.join("run.json"), &record)?;
    }
    Ok(record)
}

/// Points of the exact curves written beside each snapshot.
const EXACT_SAMPLES: usize = 1001;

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
