//! Standard SPH, density-energy formulation with grad-h terms (Springel & Hernquist 2002;
//! physics.md §2.1) and signal-velocity viscosity with the Balsara switch.

use super::{Force, PairInput, Viscosity};
use crate::gradient::PairGradient;

/// Acceleration, du/dt and signal velocity of particle i, gathered over its neighbours.
#[inline]
pub fn force<G: PairGradient<D>, const D: usize>(
    inp: &PairInput<'_, D>,
    grad: &G,
    visc: &Viscosity,
    i: usize,
) -> Force<D> {
    let (xi, vi, hi, rhoi, ci, bi) = (
        inp.x[i],
        inp.v[i],
        inp.h[i],
        inp.rho[i],
        inp.c[i],
        inp.balsara[i],
    );
    let pi_term = inp.f[i] * inp.p[i] / (rhoi * rhoi);
    let mut acc = Force::<D>::at_rest(ci);
    let mut work = 0.0;
    for &j in inp.list.of(i) {
        let j = j as usize;
        let dx = inp.domain.separation(&xi, &inp.x[j]);
        let r = dx.norm();
        let hj = inp.h[j];
        if r >= hi.max(hj) {
            continue;
        }
        acc.pairs += 1;
        let (gi, gj) = grad.pair(i, j, &dx, r, hi, hj);
        let vij = vi - inp.v[j];
        let w = if r > 0.0 { vij.dot(&dx) / r } else { 0.0 };
        let rhoj = inp.rho[j];
        let pj_term = inp.f[j] * inp.p[j] / (rhoj * rhoj);
        let cj = inp.c[j];
        let pi_ij = visc.pi(ci, cj, w, rhoi, rhoj, 0.5 * (bi + inp.balsara[j]));
        let gbar = (gi + gj) * 0.5;
        acc.a -= (gi * pi_term + gj * pj_term + gbar * pi_ij) * inp.m[j];
        work += inp.m[j] * (pi_term * vij.dot(&gi) + 0.5 * pi_ij * vij.dot(&gbar));
        if r < hi {
            acc.vsig = acc.vsig.max(visc.signal(ci, cj, w));
        }
    }
    acc.dudt = work;
    acc
}
