//! Hydrodynamics formulations behind one interface: each computes, for one particle, its
//! acceleration, du/dt and signal velocity from the fields of the current force evaluation.

pub mod ssph;
pub mod viscosity;

pub use viscosity::Viscosity;

use crate::domain::{Domain, Vector};
use crate::neighbours::NeighbourList;

/// Read-only fields of one force evaluation (predicted velocities and energies).
pub struct PairInput<'a, const D: usize> {
    pub x: &'a [Vector<D>],
    pub v: &'a [Vector<D>],
    pub m: &'a [f64],
    pub h: &'a [f64],
    pub rho: &'a [f64],
    pub p: &'a [f64],
    pub c: &'a [f64],
    /// Grad-h factors f_i.
    pub f: &'a [f64],
    pub balsara: &'a [f64],
    pub list: &'a NeighbourList,
    pub domain: &'a Domain<D>,
}

/// Per-particle output of a force pass.
#[derive(Clone, Copy, Debug)]
pub struct Force<const D: usize> {
    pub a: Vector<D>,
    pub dudt: f64,
    /// max(2 c_i, max_j v_sig,ij) over neighbours within h_i.
    pub vsig: f64,
    /// Pair interactions evaluated (r < max(h_i, h_j)).
    pub pairs: u32,
}

impl<const D: usize> Force<D> {
    pub fn at_rest(c: f64) -> Self {
        Self {
            a: Vector::<D>::zeros(),
            dudt: 0.0,
            vsig: 2.0 * c,
            pairs: 0,
        }
    }
}
