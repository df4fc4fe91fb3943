//! Standard SPH, density-energy formulation with grad-h terms (Springel & Hernquist 2002;
//! physics.md §2.1) and signal-velocity viscosity with the Balsara switch.

use super::{Force, PairInput, Scheme, Viscosity, for_pairs};
use crate::gradient::PairGradient;

#[derive(Clone, Copy, Debug)]
pub struct Ssph<'a> {
    pub visc: Viscosity,
    /// f_i P_i / rho_i^2 per particle ([`Ssph::pressure_terms`]).
    pub pterm: &'a [f64],
}

impl Ssph<'_> {
    /// The per-particle factor f P / rho^2 of the pair terms, once per evaluation.
    pub fn pressure_terms(f: &[f64], p: &[f64], rho: &[f64], out: &mut Vec<f64>) {
        out.clear();
        out.extend((0..rho.len()).map(|i| f[i] * p[i] / (rho[i] * rho[i])));
    }
}

impl<const D: usize> Scheme<D> for Ssph<'_> {
    #[inline]
    fn force<G: PairGradient<D>>(&self, inp: &PairInput<'_, D>, grad: &G, i: usize) -> Force<D> {
        let (vi, hi, rhoi, ci, bi) = (inp.v[i], inp.h[i], inp.rho[i], inp.c[i], inp.balsara[i]);
        let pi_term = self.pterm[i];
        let mut acc = Force::<D>::at_rest(ci);
        let mut work = 0.0;
        for_pairs(inp, i, |j, dx, r| {
            acc.pairs += 1;
            let (gi, gj) = grad.pair(i, j, &dx, r, hi, inp.h[j]);
            let vij = vi - inp.v[j];
            let w = if r > 0.0 { vij.dot(&dx) / r } else { 0.0 };
            let rhoj = inp.rho[j];
            let pj_term = self.pterm[j];
            let cj = inp.c[j];
            let pi_ij = self
                .visc
                .pi(ci, cj, w, rhoi, rhoj, 0.5 * (bi + inp.balsara[j]));
            let gbar = (gi + gj) * 0.5;
            acc.a -= (gi * pi_term + gj * pj_term + gbar * pi_ij) * inp.m[j];
            work += inp.m[j] * (pi_term * vij.dot(&gi) + 0.5 * pi_ij * vij.dot(&gbar));
            // selected, not branched on (vsig >= 2 c_i > 0 ignores the 0)
            let s = if r < hi {
                self.visc.signal(ci, cj, w)
            } else {
                0.0
            };
            acc.vsig = acc.vsig.max(s);
        });
        acc.dudt = work;
        acc
    }
}
