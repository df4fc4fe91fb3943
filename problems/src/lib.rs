//! sphbench test problems. Each problem lives in its own dimension, builds its initial state at
//! a requested resolution, and measures a snapshot against its exact or reference solution.

use std::collections::BTreeMap;

use sph::{Domain, Particles, Snapshot};

pub mod shock_tube;

/// Named scalar results of a measurement (sorted, so records are stable).
pub type Metrics = BTreeMap<String, f64>;

/// Everything a solver needs to run a problem.
#[derive(Clone, Debug)]
pub struct Scene<const D: usize> {
    pub particles: Particles<D>,
    pub domain: Domain<D>,
    pub gamma: f64,
    pub t_end: f64,
    /// Times at which snapshots are written, ascending, ending at `t_end`.
    pub outputs: Vec<f64>,
}

/// Exact or reference curves: one abscissa and named columns of the same length.
#[derive(Clone, Debug, Default)]
pub struct Profiles {
    pub x_name: &'static str,
    pub x: Vec<f64>,
    pub columns: Vec<(&'static str, Vec<f64>)>,
}

#[derive(Debug, thiserror::Error)]
pub enum ProblemError {
    #[error("unknown problem '{0}' (choose one of: {1})")]
    Unknown(String, String),
    #[error("resolution n = {n} is invalid for {problem}: {need}")]
    Resolution {
        problem: &'static str,
        n: i64,
        need: String,
    },
}

/// A test problem in `D` dimensions.
pub trait Problem<const D: usize>: Sync + Send {
    fn name(&self) -> &'static str;
    /// One line: what the problem tests.
    fn summary(&self) -> &'static str;
    /// What the resolution parameter `n` means for this problem.
    fn resolution_meaning(&self) -> &'static str;
    fn default_n(&self) -> usize;
    fn scene(&self, n: usize) -> Result<Scene<D>, ProblemError>;
    fn measure(&self, snap: &Snapshot<D>) -> Metrics;
    /// Exact curves at time t, where the problem has them.
    fn exact(&self, t: f64, samples: usize) -> Option<Profiles>;
}

/// A problem in its own dimension; the dimension is chosen once, here.
pub enum AnyProblem {
    D1(Box<dyn Problem<1>>),
    D2(Box<dyn Problem<2>>),
    D3(Box<dyn Problem<3>>),
}

impl AnyProblem {
    pub fn dim(&self) -> usize {
        match self {
            AnyProblem::D1(_) => 1,
            AnyProblem::D2(_) => 2,
            AnyProblem::D3(_) => 3,
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            AnyProblem::D1(p) => p.name(),
            AnyProblem::D2(p) => p.name(),
            AnyProblem::D3(p) => p.name(),
        }
    }

    pub fn summary(&self) -> &'static str {
        match self {
            AnyProblem::D1(p) => p.summary(),
            AnyProblem::D2(p) => p.summary(),
            AnyProblem::D3(p) => p.summary(),
        }
    }

    pub fn resolution_meaning(&self) -> &'static str {
        match self {
            AnyProblem::D1(p) => p.resolution_meaning(),
            AnyProblem::D2(p) => p.resolution_meaning(),
            AnyProblem::D3(p) => p.resolution_meaning(),
        }
    }

    pub fn default_n(&self) -> usize {
        match self {
            AnyProblem::D1(p) => p.default_n(),
            AnyProblem::D2(p) => p.default_n(),
            AnyProblem::D3(p) => p.default_n(),
        }
    }
}

/// Registry: every problem by its command-line name.
pub fn registry() -> Vec<AnyProblem> {
    let mut v = vec![
        AnyProblem::D1(Box::new(shock_tube::ShockTube::sod())),
        AnyProblem::D1(Box::new(shock_tube::ShockTube::one_two_three())),
    ];
    for k in 1..=5 {
        v.push(AnyProblem::D1(Box::new(shock_tube::ShockTube::toro(k))));
    }
    v
}

pub fn names() -> Vec<&'static str> {
    registry().iter().map(|p| p.name()).collect()
}

pub fn lookup(name: &str) -> Result<AnyProblem, ProblemError> {
    registry()
        .into_iter()
        .find(|p| p.name() == name)
        .ok_or_else(|| ProblemError::Unknown(name.to_string(), names().join(", ")))
}

/// Mean absolute difference over the selected entries; NaN when none are selected.
pub fn mean_abs(pairs: impl Iterator<Item = (f64, f64)>) -> f64 {
    let (mut s, mut k) = (0.0, 0usize);
    for (a, b) in pairs {
        s += (a - b).abs();
        k += 1;
    }
    if k == 0 { f64::NAN } else { s / k as f64 }
}
