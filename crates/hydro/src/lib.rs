//! Solver-neutral types of sphbench, shared by the particle solver (`sph`) and the mesh solver
//! (`fvm`) without either depending on the other: the domain, the snapshot a solver hands back,
//! conserved totals, progress and failure reports, the step loop, and the exact Riemann solver.

// `!(x > 0.0)` is deliberate: NaN must fail every health check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod diagnostics;
pub mod domain;
pub mod driver;
pub mod failure;
pub mod math;
pub mod riemann;
pub mod snapshot;

pub use diagnostics::Totals;
pub use domain::{Domain, Vector};
pub use driver::Stepper;
pub use failure::{Element, Failure, FailureReason, Status};
pub use snapshot::Snapshot;
