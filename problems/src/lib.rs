//! sphbench test problems. Each problem lives in its own dimension, defines its initial state
//! pointwise (so that a particle set-up and a mesh sample the same fields), builds a particle
//! scene at a requested resolution, and measures snapshots against its exact or reference
//! solution. Set-ups and metric definitions: `docs/problems.md`.

use std::collections::BTreeMap;

use sph::{Domain, Particles, Snapshot, Vector};

pub mod blob;
pub mod gresho;
pub mod kelvin_helmholtz;
pub mod lattice;
pub mod sedov;
pub mod sedov_exact;
pub mod shock_tube;
pub mod square;

/// Named scalar results of a measurement (sorted, so records are stable).
pub type Metrics = BTreeMap<String, f64>;

/// Named time series: metric -> [(t, value)], in time order.
pub type Series = BTreeMap<String, Vec<(f64, f64)>>;

/// The fluid at one point: what `Problem::initial` returns.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State<const D: usize> {
    pub rho: f64,
    pub v: Vector<D>,
    pub p: f64,
    /// Region label carried by particles or cells (material, side, layer).
    pub tag: u32,
}

/// Everything a solver needs to run a problem.
#[derive(Clone, Debug)]
pub struct Scene<const D: usize> {
    pub particles: Particles<D>,
    pub domain: Domain<D>,
    pub gamma: f64,
    /// The problem's default end time.
    pub t_end: f64,
}

/// Exact or reference curves: one abscissa and named columns of the same length. Column
/// names follow the snapshots: `rho`, `vx`/`vy`/`vz` (or `vphi`, `vr`), `p`, `u` (internal
/// energy).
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
    /// The resolution of a single run when `--n` is not given (the matrix's sizes are data:
    /// `reference/presets/*.toml`).
    fn default_n(&self) -> usize;
    /// The smallest resolution whose measurements still mean something (tests, metric
    /// listings).
    fn small_n(&self) -> usize;
    /// The error norms whose convergence with resolution `cargo xtask converge` tabulates
    /// (none: the problem has no convergence study).
    fn convergence_metrics(&self) -> &'static [&'static str] {
        &[]
    }
    /// The mesh solver's default `n` (cells per unit length): by default the particles'
    /// (particles per unit length), overridden where the study's meshes are finer.
    fn default_mesh_n(&self) -> usize {
        self.default_n()
    }
    fn gamma(&self) -> f64;
    fn domain(&self) -> Domain<D>;
    fn t_end(&self) -> f64;
    /// Default snapshot times for a run to `t_end` (ascending, ending at `t_end`).
    fn outputs(&self, t_end: f64) -> Vec<f64> {
        vec![0.0, t_end]
    }
    /// Times (besides the outputs) at which `series` is measured; none by default.
    fn series_times(&self, _t_end: f64) -> Vec<f64> {
        Vec::new()
    }
    /// The fluid at point `x` at t = 0.
    fn initial(&self, x: &Vector<D>) -> State<D>;
    /// About how many particles `scene(n)` makes, found without building it (memory checks
    /// before allocating): by default n per unit length in each direction.
    fn particle_count(&self, n: usize) -> f64 {
        (n as f64).powi(D as i32) * self.domain().volume()
    }
    /// Whether `n` is a resolution the problem can be set up at (checked without building the
    /// scene, so that a matrix refuses a bad size before its first run); `scene` checks it too.
    fn check_resolution(&self, n: usize) -> Result<(), ProblemError>;
    /// Particles at resolution `n` sampling [`Problem::initial`].
    fn scene(&self, n: usize) -> Result<Scene<D>, ProblemError>;
    /// Metrics of a snapshot; `start` is the run's t = 0 snapshot.
    fn measure(&self, snap: &Snapshot<D>, start: &Snapshot<D>) -> Metrics;
    /// Quantities tracked over time (measured at every output and series time).
    fn series(&self, _snap: &Snapshot<D>, _start: &Snapshot<D>) -> Metrics {
        Metrics::new()
    }
    /// Metrics derived from the whole series (e.g. a fitted growth rate).
    fn series_metrics(&self, _series: &Series) -> Metrics {
        Metrics::new()
    }
    /// Exact curves at time t with about `samples` points, where the problem has them.
    fn exact(&self, t: f64, samples: usize) -> Option<Profiles>;
    /// The metrics that summarise a run in tables (matrix, verify), most important first.
    fn headline(&self) -> &'static [&'static str];
}

/// `K` evenly spaced snapshot times t_end k / K for k = 0 .. K-1, plus the end.
pub fn even_outputs(t_end: f64, k: usize) -> Vec<f64> {
    let k = k.max(1);
    let mut v: Vec<f64> = (0..k).map(|i| t_end * i as f64 / k as f64).collect();
    v.push(t_end);
    v
}

/// Times every `dt` from 0 up to (not including) `t_end`, then `t_end`.
pub fn every(t_end: f64, dt: f64) -> Vec<f64> {
    let count = ((t_end / dt) * (1.0 + 1e-12)).floor() as usize;
    let mut v: Vec<f64> = (0..=count)
        .map(|i| i as f64 * dt)
        .filter(|&t| t < t_end * (1.0 - 1e-12))
        .collect();
    v.push(t_end);
    v
}

/// A problem in its own dimension; the dimension is chosen once, here.
pub enum AnyProblem {
    D1(Box<dyn Problem<1>>),
    D2(Box<dyn Problem<2>>),
    D3(Box<dyn Problem<3>>),
}

/// Call the same expression on the problem whatever its dimension.
#[macro_export]
macro_rules! with_problem {
    ($any:expr, $p:ident => $body:expr) => {
        match $any {
            $crate::AnyProblem::D1($p) => $body,
            $crate::AnyProblem::D2($p) => $body,
            $crate::AnyProblem::D3($p) => $body,
        }
    };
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
        with_problem!(self, p => p.name())
    }

    pub fn summary(&self) -> &'static str {
        with_problem!(self, p => p.summary())
    }

    pub fn resolution_meaning(&self) -> &'static str {
        with_problem!(self, p => p.resolution_meaning())
    }

    pub fn convergence_metrics(&self) -> &'static [&'static str] {
        with_problem!(self, p => p.convergence_metrics())
    }

    pub fn small_n(&self) -> usize {
        with_problem!(self, p => p.small_n())
    }

    pub fn default_mesh_n(&self) -> usize {
        with_problem!(self, p => p.default_mesh_n())
    }

    pub fn default_n(&self) -> usize {
        with_problem!(self, p => p.default_n())
    }

    pub fn t_end(&self) -> f64 {
        with_problem!(self, p => p.t_end())
    }

    pub fn headline(&self) -> &'static [&'static str] {
        with_problem!(self, p => p.headline())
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
    v.push(AnyProblem::D2(Box::new(gresho::Gresho::default())));
    v.push(AnyProblem::D2(Box::new(square::Square::default())));
    v.push(AnyProblem::D2(Box::new(
        kelvin_helmholtz::KelvinHelmholtz::default(),
    )));
    v.push(AnyProblem::D3(Box::new(sedov::Sedov::default())));
    v.push(AnyProblem::D3(Box::new(blob::Blob::default())));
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

/// Kinetic energy sum_i m_i |v_i|^2 / 2 in particle order.
pub fn kinetic_energy<const D: usize>(s: &Snapshot<D>) -> f64 {
    (0..s.len())
        .map(|i| 0.5 * s.m[i] * s.v[i].norm_squared())
        .sum()
}

/// Snapshot of the initial state sampled at positions `x` with masses `m` and smoothing
/// lengths `h` (for tests of metrics: measuring the exact state must give zero error).
pub fn exact_snapshot<const D: usize, P: Problem<D> + ?Sized>(
    p: &P,
    x: &[Vector<D>],
    m: &[f64],
) -> Snapshot<D> {
    state_snapshot(p.gamma(), 0.0, x, m, |x| p.initial(x))
}

/// Snapshot at time `t` of the fluid `state` gives at positions `x`, with masses `m` (h = 0,
/// u = p / ((gamma - 1) rho)): for measuring an exact solution at a later time.
pub fn state_snapshot<const D: usize>(
    gamma: f64,
    t: f64,
    x: &[Vector<D>],
    m: &[f64],
    state: impl Fn(&Vector<D>) -> State<D>,
) -> Snapshot<D> {
    let g1 = gamma - 1.0;
    let mut s = Snapshot {
        t,
        ..Default::default()
    };
    for (k, xk) in x.iter().enumerate() {
        let st = state(xk);
        s.x.push(*xk);
        s.v.push(st.v);
        s.m.push(m[k]);
        s.rho.push(st.rho);
        s.p.push(st.p);
        s.u.push(st.p / (g1 * st.rho));
        s.h.push(0.0);
        s.tag.push(st.tag);
    }
    s
}
