//! All integration tests of this crate in one binary: one link of the solver's generic code
//! instead of one per file, which is most of the CI's build time.

mod block;
mod conservation;
mod ia;
