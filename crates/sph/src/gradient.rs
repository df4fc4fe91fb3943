//! The operator that stands in for the kernel gradient inside pair terms.

use crate::domain::Vector;
use crate::kernel::Kernel;

/// Replacements for the two kernel gradients of a pair, both taken with respect to r_i:
/// `(∇_i W_ij(h_i), ∇_i W_ij(h_j))`. `dx = r_i - r_j` (minimum image), `r = |dx|`.
///
/// Pair terms built from these are antisymmetric as long as `pair(j, i)` returns the negated,
/// swapped result of `pair(i, j)`, which every implementation must guarantee.
pub trait PairGradient<const D: usize>: Sync {
    fn pair(
        &self,
        i: usize,
        j: usize,
        dx: &Vector<D>,
        r: f64,
        hi: f64,
        hj: f64,
    ) -> (Vector<D>, Vector<D>);
}

/// The analytic kernel gradient, dW/dr e_ij.
#[derive(Clone, Copy)]
pub struct KernelGradient<K>(pub K);

impl<K: Kernel, const D: usize> PairGradient<D> for KernelGradient<K> {
    #[inline(always)]
    fn pair(
        &self,
        _i: usize,
        _j: usize,
        dx: &Vector<D>,
        r: f64,
        hi: f64,
        hj: f64,
    ) -> (Vector<D>, Vector<D>) {
        if r == 0.0 {
            return (Vector::<D>::zeros(), Vector::<D>::zeros());
        }
        let inv_r = 1.0 / r;
        let gi = self.0.dw_dr::<D>(r, hi) * inv_r;
        let gj = self.0.dw_dr::<D>(r, hj) * inv_r;
        (dx * gi, dx * gj)
    }
}
