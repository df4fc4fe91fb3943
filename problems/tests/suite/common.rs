//! Helpers shared by the problem-level tests: run a problem's scene to a time and round metrics.
#![allow(dead_code)]

use std::collections::BTreeMap;

use problems::Problem;
use sph::{Combination, Failure, LimiterKind, Simulation, Snapshot, SolverConfig};

/// `x` rounded to `digits` significant digits, as a string (stable across platforms).
pub fn sig(x: f64, digits: usize) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    format!("{:.*e}", digits - 1, x)
}

/// Run `p` at resolution `n` to `t` and return the (t = 0, t) snapshots.
pub fn run<const D: usize, P: Problem<D>>(
    p: &P,
    n: usize,
    cfg: &SolverConfig,
    t: f64,
) -> Result<(Snapshot<D>, Snapshot<D>), Failure> {
    let scene = p.scene(n).unwrap();
    let mut sim = Simulation::new(scene.particles, scene.domain, scene.gamma, cfg).unwrap();
    let start = sim.snapshot();
    sim.advance_to(t, &mut |_| {})?;
    Ok((start, sim.snapshot()))
}

/// Metrics of a run to `t` rounded to 3 significant digits, or the failure (step, time, class):
/// a failure is a result too.
pub fn norms<const D: usize, P: Problem<D>>(
    p: &P,
    n: usize,
    cfg: &SolverConfig,
    t: f64,
    keep: impl Fn(&str) -> bool,
) -> BTreeMap<String, String> {
    match run(p, n, cfg, t) {
        Ok((start, end)) => p
            .measure(&end, &start)
            .into_iter()
            .filter(|(k, _)| keep(k))
            .map(|(k, v)| (k, sig(v, 3)))
            .collect(),
        Err(f) => {
            let at = format!("step {} t {} {}", f.step, sig(f.t, 3), f.reason.class());
            BTreeMap::from([("failed".to_string(), at)])
        }
    }
}

/// The snapshot-tested configurations: ssph and disph with each gradient, gsph with each
/// gradient and limiters none, minmod, van Leer.
pub fn configs() -> Vec<(String, SolverConfig)> {
    // GSPH with the most and least dissipative second-order limiters worth pinning and first
    // order; the other two limiters are covered by the conservation tests
    let pinned = [LimiterKind::None, LimiterKind::Minmod, LimiterKind::VanLeer];
    Combination::all()
        .into_iter()
        .filter(|c| c.limiter.is_none_or(|l| pinned.contains(&l)))
        .map(|c| (c.to_string(), c.config()))
        .collect()
}
