//! The simulation driver: neighbour search, density, forces, KDK leap-frog, health checks.

use rayon::prelude::*;
use std::fmt;

use crate::config::{ConfigError, GradientKind, SchemeKind, SolverConfig};
use crate::diagnostics::Totals;
use crate::domain::{Domain, Vector};
use crate::gradient::KernelGradient;
use crate::kernel::{Kernel, QuinticSpline, ball_factor};
use crate::neighbours::{CellGrid, NeighbourList, build_lists};
use crate::particles::{Particles, Snapshot};
use crate::scheme::{Force, PairInput, Viscosity, ssph, viscosity};
use crate::smoothing::{Density, HStatus, Near, gather, solve_h};

/// Why a run stopped early.
#[derive(Clone, Debug, PartialEq)]
pub enum FailureReason {
    NonFinite {
        field: &'static str,
        particle: usize,
    },
    NonPositiveDensity {
        particle: usize,
        value: f64,
    },
    NonPositiveEnergy {
        particle: usize,
        value: f64,
    },
    TimestepCollapse {
        dt: f64,
    },
    SmoothingLength {
        particle: usize,
        detail: String,
    },
}

impl fmt::Display for FailureReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NonFinite { field, particle } => {
                write!(f, "non-finite {field} at particle {particle}")
            }
            Self::NonPositiveDensity { particle, value } => {
                write!(f, "non-positive density {value:e} at particle {particle}")
            }
            Self::NonPositiveEnergy { particle, value } => {
                write!(
                    f,
                    "non-positive internal energy {value:e} at particle {particle}"
                )
            }
            Self::TimestepCollapse { dt } => write!(f, "timestep collapsed to {dt:e}"),
            Self::SmoothingLength { particle, detail } => {
                write!(f, "smoothing length of particle {particle}: {detail}")
            }
        }
    }
}

impl FailureReason {
    /// Short machine-readable class for tables.
    pub fn class(&self) -> &'static str {
        match self {
            Self::NonFinite { .. } => "nan",
            Self::NonPositiveDensity { .. } => "negative-density",
            Self::NonPositiveEnergy { .. } => "negative-energy",
            Self::TimestepCollapse { .. } => "dt-collapse",
            Self::SmoothingLength { .. } => "h-solve",
        }
    }
}

/// A run that stopped: time reached before the failing step, that step's number, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct Failure {
    pub t: f64,
    pub step: u64,
    pub reason: FailureReason,
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "step {} at t = {}: {}", self.step, self.t, self.reason)
    }
}

impl std::error::Error for Failure {}

/// Progress report after each step.
#[derive(Clone, Copy, Debug)]
pub struct Status {
    pub t: f64,
    pub step: u64,
    pub dt: f64,
    pub target: f64,
}

/// Work counters of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Counters {
    /// Force evaluations (one per step, plus the initial one).
    pub evaluations: u64,
    /// Pair interactions evaluated in force passes: ordered pairs (i, j), so each particle pair
    /// counts twice (the gather visits it from both sides).
    pub pairs: u64,
    /// Newton iterations of the h solve, summed over particles.
    pub h_iterations: u64,
    /// Neighbour searches redone because some h outgrew its search radius.
    pub researches: u64,
}

/// Ratio of the neighbour search radius to the last smoothing length.
const SEARCH_FACTOR: f64 = 1.2;
/// Reorder particles by cell this often (steps) for memory locality.
const REORDER_EVERY: u64 = 16;

pub struct Simulation<const D: usize> {
    cfg: SolverConfig,
    n_ngb: f64,
    gamma: f64,
    domain: Domain<D>,
    kernel: QuinticSpline,
    pool: rayon::ThreadPool,
    threads: usize,
    // evolved state (v, u hold the half-step values between the two kicks)
    x: Vec<Vector<D>>,
    v: Vec<Vector<D>>,
    u: Vec<f64>,
    m: Vec<f64>,
    h: Vec<f64>,
    tag: Vec<u32>,
    id: Vec<u32>,
    // predicted velocity and energy used by the force evaluation
    vp: Vec<Vector<D>>,
    up: Vec<f64>,
    // derived
    rho: Vec<f64>,
    p: Vec<f64>,
    c: Vec<f64>,
    f: Vec<f64>,
    balsara: Vec<f64>,
    force: Vec<Force<D>>,
    dens: Vec<Density>,
    search: Vec<f64>,
    grid: CellGrid<D>,
    list: NeighbourList,
    t: f64,
    step: u64,
    dt_next: f64,
    counters: Counters,
}

impl<const D: usize> Simulation<D> {
    /// Validate the configuration and state, then evaluate forces at t = 0.
    pub fn new(
        state: Particles<D>,
        domain: Domain<D>,
        gamma: f64,
        cfg: &SolverConfig,
    ) -> Result<Self, ConfigError> {
        let n_ngb = cfg.validate(D)?;
        if (cfg.scheme, cfg.gradient) != (SchemeKind::Ssph, GradientKind::Std) {
            return Err(ConfigError::Combination(format!(
                "{} with the {} gradient is not implemented yet",
                cfg.scheme, cfg.gradient
            )));
        }
        if !(gamma.is_finite() && gamma > 1.0) {
            return Err(ConfigError::Invalid {
                name: "gamma",
                value: gamma,
                need: "gamma > 1",
            });
        }
        state.check().map_err(ConfigError::State)?;
        let n = state.len();
        if n > u32::MAX as usize {
            return Err(ConfigError::State("too many particles".into()));
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(cfg.threads)
            .build()
            .map_err(|e| ConfigError::State(format!("thread pool: {e}")))?;
        let threads = pool.current_num_threads();
        // first guess of h from the mean number density where none is given
        let mean_h = (n_ngb * domain.volume() / (ball_factor(D) * n as f64)).powf(1.0 / D as f64);
        let h: Vec<f64> = state
            .h
            .iter()
            .map(|&h| if h > 0.0 { h } else { mean_h })
            .collect();
        let mut sim = Self {
            cfg: cfg.clone(),
            n_ngb,
            gamma,
            domain,
            kernel: QuinticSpline,
            pool,
            threads,
            vp: state.v.clone(),
            up: state.u.clone(),
            x: state.x,
            v: state.v,
            u: state.u,
            m: state.m,
            h,
            tag: state.tag,
            id: (0..n as u32).collect(),
            rho: vec![0.0; n],
            p: vec![0.0; n],
            c: vec![0.0; n],
            f: vec![1.0; n],
            balsara: vec![1.0; n],
            force: Vec::with_capacity(n),
            dens: Vec::with_capacity(n),
            search: vec![0.0; n],
            grid: CellGrid::new(),
            list: NeighbourList::default(),
            t: 0.0,
            step: 0,
            dt_next: 0.0,
            counters: Counters::default(),
        };
        for x in &mut sim.x {
            sim.domain.wrap(x);
        }
        sim.evaluate()
            .map_err(|r| ConfigError::State(format!("initial state: {r}")))?;
        Ok(sim)
    }

    pub fn time(&self) -> f64 {
        self.t
    }

    pub fn steps(&self) -> u64 {
        self.step
    }

    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    pub fn threads(&self) -> usize {
        self.threads
    }

    pub fn counters(&self) -> Counters {
        self.counters
    }

    pub fn config(&self) -> &SolverConfig {
        &self.cfg
    }

    /// Timestep the next step would take (before clipping to an output time).
    pub fn next_dt(&self) -> f64 {
        self.dt_next
    }

    /// Advance to time `target` exactly, reporting after every step.
    pub fn advance_to(
        &mut self,
        target: f64,
        progress: &mut dyn FnMut(&Status),
    ) -> Result<(), Failure> {
        let floor = self.cfg.dt_floor * target.abs().max(f64::MIN_POSITIVE);
        while self.t < target {
            let (t0, step0) = (self.t, self.step + 1);
            let fail = |reason| Failure {
                t: t0,
                step: step0,
                reason,
            };
            let mut dt = self.dt_next;
            if !(dt >= floor) {
                return Err(fail(FailureReason::TimestepCollapse { dt }));
            }
            // land on the target without leaving a sliver step
            let remaining = target - self.t;
            if dt >= remaining || remaining - dt < 1e-3 * dt {
                dt = remaining;
            }
            self.kdk(dt).map_err(fail)?;
            self.step += 1;
            if target - self.t <= 1e-14 * target.abs() || dt == remaining {
                self.t = target;
            } else {
                self.t += dt;
            }
            progress(&Status {
                t: self.t,
                step: self.step,
                dt,
                target,
            });
        }
        Ok(())
    }

    /// Leap-frog in kick-drift-kick form with a predictor for velocity-dependent forces.
    fn kdk(&mut self, dt: f64) -> Result<(), FailureReason> {
        let domain = self.domain;
        let half = 0.5 * dt;
        for i in 0..self.x.len() {
            let Force { a, dudt, .. } = self.force[i];
            self.vp[i] = self.v[i] + a * dt;
            self.up[i] = self.u[i] + dudt * dt;
            self.v[i] += a * half;
            self.u[i] += dudt * half;
            self.x[i] += self.v[i] * dt;
            domain.wrap(&mut self.x[i]);
        }
        self.check_state("position", true)?;
        self.evaluate()?;
        for i in 0..self.x.len() {
            let Force { a, dudt, .. } = self.force[i];
            self.v[i] += a * half;
            self.u[i] += dudt * half;
        }
        self.check_state("velocity", false)
    }

    fn check_state(&self, what: &'static str, predicted: bool) -> Result<(), FailureReason> {
        let u = if predicted { &self.up } else { &self.u };
        for i in 0..self.x.len() {
            if !self.x[i]
                .iter()
                .chain(self.v[i].iter())
                .all(|c| c.is_finite())
            {
                return Err(FailureReason::NonFinite {
                    field: what,
                    particle: i,
                });
            }
            if !u[i].is_finite() {
                return Err(FailureReason::NonFinite {
                    field: "internal energy",
                    particle: i,
                });
            }
            if u[i] <= 0.0 {
                return Err(FailureReason::NonPositiveEnergy {
                    particle: i,
                    value: u[i],
                });
            }
        }
        Ok(())
    }

    /// Neighbours, h and density, equation of state, forces and the next timestep, all from
    /// the current positions and the predicted velocities and energies.
    fn evaluate(&mut self) -> Result<(), FailureReason> {
        if self.step % REORDER_EVERY == 0 {
            self.reorder();
        }
        self.density()?;
        let g1 = self.gamma - 1.0;
        for i in 0..self.x.len() {
            self.p[i] = g1 * self.rho[i] * self.up[i];
            self.c[i] = (self.gamma * g1 * self.up[i]).sqrt();
        }
        self.forces();
        self.counters.evaluations += 1;
        let mut dt = f64::INFINITY;
        for i in 0..self.x.len() {
            let Force { a, dudt, vsig, .. } = self.force[i];
            if !(a.iter().all(|c| c.is_finite()) && dudt.is_finite()) {
                return Err(FailureReason::NonFinite {
                    field: "force",
                    particle: i,
                });
            }
            dt = dt.min(self.h[i] / vsig);
        }
        self.dt_next = self.cfg.cfl * dt;
        Ok(())
    }

    /// Sort particles by grid cell so that neighbours sit close in memory.
    fn reorder(&mut self) {
        let hmax = self.h.iter().fold(0.0f64, |a, &b| a.max(b));
        self.grid.build(&self.x, SEARCH_FACTOR * hmax, &self.domain);
        let order: Vec<usize> = self.grid.cell_order().iter().map(|&i| i as usize).collect();
        fn permute<T: Copy>(v: &mut Vec<T>, order: &[usize]) {
            let new: Vec<T> = order.iter().map(|&i| v[i]).collect();
            *v = new;
        }
        permute(&mut self.x, &order);
        permute(&mut self.v, &order);
        permute(&mut self.u, &order);
        permute(&mut self.m, &order);
        permute(&mut self.h, &order);
        permute(&mut self.tag, &order);
        permute(&mut self.id, &order);
        permute(&mut self.vp, &order);
        permute(&mut self.up, &order);
    }

    /// Solve every h, redoing the neighbour search for particles whose h outgrew its radius.
    fn density(&mut self) -> Result<(), FailureReason> {
        let rmax = self.domain.max_periodic_radius();
        for (s, &h) in self.search.iter_mut().zip(&self.h) {
            *s = SEARCH_FACTOR * h;
        }
        for attempt in 0..8 {
            if let Some(i) = self.search.iter().position(|&s| !(s < rmax)) {
                return Err(FailureReason::SmoothingLength {
                    particle: i,
                    detail: format!(
                        "search radius {} exceeds half the periodic box",
                        self.search[i]
                    ),
                });
            }
            let smax = self.search.iter().fold(0.0f64, |a, &b| a.max(b));
            self.grid.build(&self.x, smax, &self.domain);
            build_lists(
                &mut self.grid,
                &self.x,
                &self.search,
                &self.domain,
                &mut self.list,
            );
            let (x, m, h, search, list, domain, kernel) = (
                &self.x,
                &self.m,
                &self.h,
                &self.search,
                &self.list,
                &self.domain,
                &self.kernel,
            );
            let (n_ngb, tol) = (self.n_ngb, self.cfg.h_tolerance);
            let dens = &mut self.dens;
            self.pool.install(|| {
                (0..x.len())
                    .into_par_iter()
                    .with_min_len(128)
                    .map_init(Vec::new, |buf: &mut Vec<Near<D>>, i| {
                        gather(i, x, list, domain, buf);
                        solve_h(kernel, buf, |j| m[j], m[i], h[i], search[i], n_ngb, tol)
                    })
                    .collect_into_vec(dens);
            });
            let mut again = false;
            for (i, d) in self.dens.iter().enumerate() {
                match d.status {
                    HStatus::Converged => {}
                    HStatus::NeedsRadius(r) => {
                        self.search[i] = r;
                        again = true;
                    }
                    HStatus::NoConvergence => {
                        return Err(FailureReason::SmoothingLength {
                            particle: i,
                            detail: "Newton-bisection did not converge".into(),
                        });
                    }
                }
            }
            if !again {
                self.counters.researches += attempt;
                for (i, d) in self.dens.iter().enumerate() {
                    self.counters.h_iterations += d.iterations as u64;
                    self.h[i] = d.h;
                    self.rho[i] = d.rho;
                    self.f[i] = d.gradh::<D>();
                    if !(d.rho > 0.0) {
                        return Err(FailureReason::NonPositiveDensity {
                            particle: i,
                            value: d.rho,
                        });
                    }
                }
                self.velocity_switch();
                return Ok(());
            }
        }
        let i = self
            .dens
            .iter()
            .position(|d| d.status != HStatus::Converged)
            .unwrap_or(0);
        Err(FailureReason::SmoothingLength {
            particle: i,
            detail: "search radius still too small after 8 enlargements".into(),
        })
    }

    /// Balsara factors from div v and curl v at the final h (B = 1 in 1D or when disabled).
    fn velocity_switch(&mut self) {
        if D == 1 || !self.cfg.balsara {
            self.balsara.iter_mut().for_each(|b| *b = 1.0);
            return;
        }
        let (x, v, m, h, rho, list, domain, kernel) = (
            &self.x,
            &self.vp,
            &self.m,
            &self.h,
            &self.rho,
            &self.list,
            &self.domain,
            &self.kernel,
        );
        let c_of = |u: f64| (self.gamma * (self.gamma - 1.0) * u).sqrt();
        let up = &self.up;
        self.pool.install(|| {
            self.balsara
                .par_iter_mut()
                .with_min_len(128)
                .enumerate()
                .for_each(|(i, b)| {
                    let (mut div, mut curl) = (0.0, Vector::<3>::zeros());
                    for &j in list.of(i) {
                        let j = j as usize;
                        let dx = domain.separation(&x[i], &x[j]);
                        let r = dx.norm();
                        if r >= h[i] || r == 0.0 {
                            continue;
                        }
                        let g = dx * (kernel.dw_dr::<D>(r, h[i]) / r);
                        let vij = v[i] - v[j];
                        div -= m[j] * vij.dot(&g);
                        curl -= cross3(&vij, &g) * m[j];
                    }
                    *b = viscosity::balsara(div / rho[i], curl.norm() / rho[i], c_of(up[i]), h[i]);
                });
        });
    }

    /// Redo the whole evaluation (neighbours, h, density, forces) at the current state.
    pub fn recompute(&mut self) -> Result<(), FailureReason> {
        self.evaluate()
    }

    /// Redo only the force pass on the current neighbour lists and densities; returns the
    /// pair interactions it evaluated (for benchmarks).
    pub fn recompute_forces(&mut self) -> u64 {
        let before = self.counters.pairs;
        self.forces();
        self.counters.pairs - before
    }

    fn forces(&mut self) {
        let inp = PairInput {
            x: &self.x,
            v: &self.vp,
            m: &self.m,
            h: &self.h,
            rho: &self.rho,
            p: &self.p,
            c: &self.c,
            f: &self.f,
            balsara: &self.balsara,
            list: &self.list,
            domain: &self.domain,
        };
        let visc = Viscosity {
            alpha: self.cfg.alpha,
            beta: self.cfg.beta,
        };
        let out = &mut self.force;
        // one match per pass; the loop below is monomorphised per combination
        match (self.cfg.scheme, self.cfg.gradient) {
            (SchemeKind::Ssph, GradientKind::Std) => {
                let grad = KernelGradient(self.kernel);
                self.pool.install(|| {
                    (0..inp.x.len())
                        .into_par_iter()
                        .with_min_len(128)
                        .map(|i| ssph::force(&inp, &grad, &visc, i))
                        .collect_into_vec(out);
                });
            }
            _ => unreachable!("rejected in Simulation::new"),
        }
        self.counters.pairs += self.force.iter().map(|f| f.pairs as u64).sum::<u64>();
    }

    /// Current fields in the particles' original order.
    pub fn snapshot(&self) -> Snapshot<D> {
        let n = self.x.len();
        let mut at = vec![0usize; n];
        for (i, &id) in self.id.iter().enumerate() {
            at[id as usize] = i;
        }
        let g1 = self.gamma - 1.0;
        Snapshot {
            t: self.t,
            x: at.iter().map(|&i| self.x[i]).collect(),
            v: at.iter().map(|&i| self.v[i]).collect(),
            m: at.iter().map(|&i| self.m[i]).collect(),
            rho: at.iter().map(|&i| self.rho[i]).collect(),
            p: at.iter().map(|&i| g1 * self.rho[i] * self.u[i]).collect(),
            u: at.iter().map(|&i| self.u[i]).collect(),
            h: at.iter().map(|&i| self.h[i]).collect(),
            tag: at.iter().map(|&i| self.tag[i]).collect(),
        }
    }

    /// Conserved totals of the current state.
    pub fn totals(&self) -> Totals {
        Totals::of(&self.x, &self.v, &self.m, &self.u)
    }

    /// Accelerations and du/dt of the last force evaluation, in the particles' original order
    /// (for conservation tests).
    pub fn rates(&self) -> (Vec<Vector<D>>, Vec<f64>) {
        let mut a = vec![Vector::<D>::zeros(); self.x.len()];
        let mut du = vec![0.0; self.x.len()];
        for (i, &id) in self.id.iter().enumerate() {
            a[id as usize] = self.force[i].a;
            du[id as usize] = self.force[i].dudt;
        }
        (a, du)
    }
}

/// Cross product with the vectors embedded in 3D (1D and 2D pad with zeros).
#[inline(always)]
pub(crate) fn cross3<const D: usize>(a: &Vector<D>, b: &Vector<D>) -> Vector<3> {
    let e = |v: &Vector<D>, k: usize| if k < D { v[k] } else { 0.0 };
    Vector::<3>::new(
        e(a, 1) * e(b, 2) - e(a, 2) * e(b, 1),
        e(a, 2) * e(b, 0) - e(a, 0) * e(b, 2),
        e(a, 0) * e(b, 1) - e(a, 1) * e(b, 0),
    )
}
