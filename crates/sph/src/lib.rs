//! sphbench particle solver: Standard SPH with grad-h, a run-time choice of kernel (quintic
//! spline by default, cubic spline, Wendland C2 or C4), constant neighbour number, KDK
//! leap-frog, and an exact Riemann solver.
//!
//! Results do not depend on the thread count: every pass is a per-particle gather over a
//! neighbour list in fixed order, and reductions run sequentially in particle order.

// `!(x > 0.0)` is deliberate throughout: NaN must fail every health check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod block;
pub mod config;
pub mod gradient;
pub mod integrate;
pub mod kernel;
pub mod limiter;
pub mod neighbours;
pub mod particles;
pub mod pool;
pub mod rng;
pub mod scheme;
pub mod smoothing;
pub mod subset;

// Solver-neutral types live in `hydro` (shared with the mesh solver) and keep their `sph` paths.
pub use hydro::{
    Element, Failure, FailureReason, Status, Stepper, diagnostics, domain, math, riemann,
};

pub use config::{
    Combination, ConfigError, GradientKind, KernelKind, LimiterKind, RiemannKind, SchemeKind,
    SolverConfig, TimeStepping,
};
pub use diagnostics::Totals;
pub use domain::{Domain, Vector};
pub use integrate::{BlockState, Counters, SimState, Simulation};
pub use particles::{Particles, Snapshot};
