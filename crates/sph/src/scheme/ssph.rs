//! Standard SPH, density-energy formulation with grad-h terms (Springel & Hernquist 2002;
//! physics.md §2.1) and signal-velocity viscosity with the Balsara switch.

use super::{Force, PairInput, Scheme, Viscosity, for_pairs};
use crate::gradient::PairGradient;

#[derive(Clone, Copy, Debug)]
pub struct Ssph {
    pub visc: Viscosity,
}

impl<const D: usize> Scheme<D> for Ssph {
    #[inline]
    fn force<G: PairGradient<D>>(&self, inp: &PairInput<'_, D>, grad: &G, i: usize) -> Force<D> {
        let (vi, hi, rhoi, ci, bi) = (inp.v[i], inp.h[i], inp.rho[i], inp.c[i], inp.balsara[i]);
        let pi_term = inp.f[i] * inp.p[i] / (rhoi * rhoi);
        let mut acc = Force::<D>::at_rest(ci);
        let mut work = 0.0;
        for_pairs(inp, i, |j, dx, r| {
            acc.pairs += 1;
            let (gi, gj) = grad.pair(i, j, &dx, r, hi, inp.h[j]);
            let vij = vi - inp.v[j];
            let w = if r > 0.0 { vij.dot(&dx) / r } else { 0.0 };
            let rhoj = inp.rho[j];
            let pj_term = inp.f[j] * inp.p[j] / (rhoj * rhoj);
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
