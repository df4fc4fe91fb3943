//! All integration tests of this crate in one binary: one link of the solver's generic code
//! instead of one per file, which is most of the CI's build time.

mod blob;
mod common;
mod determinism;
mod lattice;
mod norms;
mod sedov;
mod symmetry;
