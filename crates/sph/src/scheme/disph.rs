//! Density-independent SPH, pressure-energy formulation (Saitoh & Makino 2013) with the
//! number-density smoothing-length constraint and grad-h term of Hopkins (2013), as read in
//! sphcode (physics.md §3, variant a):
//!
//!   dv_i/dt = -sum_j (g-1)^2 m_j u_i u_j [f_ij/P_i gW(h_i) + f_ji/P_j gW(h_j)] - sum_j m_j Pi_ij gW_bar
//!   du_i/dt =  sum_j (g-1)^2 m_j u_i u_j f_ij/P_i v_ij.gW(h_i) + 1/2 sum_j m_j Pi_ij v_ij.gW_bar
//!
//! with f_ij = 1 - Gamma_i / U_j, U_j = m_j u_j, and P = (g-1) sum_j U_j W_ij(h_i).

use super::{Force, PairInput, Scheme, Viscosity, for_pairs};
use crate::gradient::PairGradient;

#[derive(Clone, Copy, Debug)]
pub struct Disph {
    pub visc: Viscosity,
}

impl<const D: usize> Scheme<D> for Disph {
    #[inline]
    fn force<G: PairGradient<D>>(&self, inp: &PairInput<'_, D>, grad: &G, i: usize) -> Force<D> {
        let (vi, hi, rhoi, ci, bi) = (inp.v[i], inp.h[i], inp.rho[i], inp.c[i], inp.balsara[i]);
        let g1 = inp.gamma - 1.0;
        let (ui, pi) = (inp.u[i], inp.p[i]);
        let gam_i = inp.disph_gamma[i];
        let mut acc = Force::<D>::at_rest(ci);
        let mut work = 0.0;
        for_pairs(inp, i, |j, dx, r| {
            acc.pairs += 1;
            let (gi, gj) = grad.pair(i, j, &dx, r, hi, inp.h[j]);
            let (mj, uj, pj) = (inp.m[j], inp.u[j], inp.p[j]);
            let f_ij = 1.0 - gam_i / (mj * uj);
            let f_ji = 1.0 - inp.disph_gamma[j] / (inp.m[i] * ui);
            let k = g1 * g1 * ui * uj;
            let ti = k * f_ij / pi;
            let tj = k * f_ji / pj;
            let vij = vi - inp.v[j];
            let w = if r > 0.0 { vij.dot(&dx) / r } else { 0.0 };
            let cj = inp.c[j];
            let pi_ij = self
                .visc
                .pi(ci, cj, w, rhoi, inp.rho[j], 0.5 * (bi + inp.balsara[j]));
            let gbar = (gi + gj) * 0.5;
            acc.a -= (gi * ti + gj * tj + gbar * pi_ij) * mj;
            work += mj * (ti * vij.dot(&gi) + 0.5 * pi_ij * vij.dot(&gbar));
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
