//! The solver-neutral snapshot: what a particle or a mesh solver hands back at an output time.

use crate::domain::Vector;

/// Fields at one time, one entry per particle (or mesh cell), in a stable order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Snapshot<const D: usize> {
    pub t: f64,
    /// Particle positions (particles) or cell centres (mesh).
    pub x: Vec<Vector<D>>,
    pub v: Vec<Vector<D>>,
    /// Mass (particles) or cell mass (mesh).
    pub m: Vec<f64>,
    pub rho: Vec<f64>,
    pub p: Vec<f64>,
    pub u: Vec<f64>,
    /// Smoothing length (particles) or cell size (mesh).
    pub h: Vec<f64>,
    pub tag: Vec<u32>,
}

impl<const D: usize> Snapshot<D> {
    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
}
