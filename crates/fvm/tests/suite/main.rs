//! All integration tests of this crate in one binary: one link of the solver's generic code
//! instead of one per file, which is most of the CI's build time.

mod checkpoint;
mod common;
mod convergence;
mod hllc;
mod invariants;
mod reference;
mod rotation;
