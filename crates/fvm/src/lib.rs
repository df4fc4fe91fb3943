//! sphbench reference mesh solver: a second-order finite-volume scheme for the Euler equations
//! of an ideal gas on a fixed Cartesian mesh in 1D, 2D or 3D (generic over `const D`).
//!
//! * MUSCL reconstruction of the primitive variables with minmod slopes per axis, first order
//!   at faces whose reconstructed density or pressure would be non-positive (counted);
//! * HLLC fluxes with Toro's pressure-based wave-speed estimates;
//! * unsplit Shu-Osher TVD RK2 with one CFL time step on the sum over axes (C = 0.4);
//! * periodic axes wrap; open axes have zero-gradient (outflow) ghost cells.
//!
//! The API mirrors `sph::Simulation` (`new`, `snapshot`, `totals`, `counters`); the step loop is
//! the shared [`hydro::Stepper::advance_until`], and reports use the solver-neutral types of
//! `hydro`. Results do not depend on the thread count. Method and sources: `docs/fvm.md`.

// `!(x > 0.0)` is deliberate: NaN must fail every health check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod hllc;
mod kernel;
pub mod mesh;
pub mod state;

pub use hllc::Gas;
pub use hydro::{
    Domain, Element, Failure, FailureReason, Snapshot, Status, Stepper, Totals, Vector,
};
pub use mesh::{Config, ConfigError, Counters, Mesh, MeshState};
pub use state::{Cons, Prim};
