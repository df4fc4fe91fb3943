//! Density-independent SPH, pressure-energy formulation (Saitoh & Makino 2013) with the
//! number-density smoothing-length constraint and grad-h term of Hopkins (2013), as read in
//! sphcode (physics.md §3, variant a):
//!
//!   dv_i/dt = -sum_j (g-1)^2 m_j u_i u_j [f_ij/P_i gW(h_i) + f_ji/P_j gW(h_j)] - sum_j m_j Pi_ij gW_bar
//!   du_i/dt =  sum_j (g-1)^2 m_j u_i u_j f_ij/P_i v_ij.gW(h_i) + 1/2 sum_j m_j Pi_ij v_ij.gW_bar
//!
//! with f_ij = 1 - Gamma_i / U_j, U_j = m_j u_j, and P = (g-1) sum_j U_j W_ij(h_i).

use super::{
    DensityInput, DensityOut, Force, Formulation, PairInput, Scheme, Viscosity, for_pairs,
    gradh_under_gradient,
};
use crate::config::SolverConfig;
use crate::gradient::PairGradient;
use crate::kernel::Kernel;
use crate::smoothing::{Near, OMEGA_MIN, solve_h};

#[derive(Clone, Copy, Debug)]
pub struct Disph {
    pub visc: Viscosity,
}

/// Number-density h constraint, then the energy density at that h: P = (g-1) q with
/// q = sum_j U_j W_ij(h_i), and the grad-h numerator
/// Gamma_i = [(h/(d n)) dq/dh] / [1 + (h/(d n)) dn/dh].
impl<const D: usize> Formulation<D> for Disph {
    const VISCOUS: bool = true;

    #[inline(always)]
    fn density<K: Kernel>(
        kernel: &K,
        near: &[Near],
        i: usize,
        inp: &DensityInput<'_>,
    ) -> DensityOut {
        let (m, u) = (inp.m, inp.u);
        let d = solve_h::<K, D>(
            kernel,
            near,
            |_| 1.0,
            1.0,
            inp.h[i],
            inp.search[i],
            inp.n_ngb,
            inp.tol,
        );
        let h = d.h;
        let (w0, _, dh0) = kernel.all::<D>(0.0, h);
        let ui = m[i] * u[i];
        let (mut rho, mut q, mut dq) = (m[i] * w0, ui * w0, ui * dh0);
        for n in near.iter().filter(|n| n.r < h) {
            let j = n.j as usize;
            let (w, _, dh) = kernel.all::<D>(n.r, h);
            let uj = m[j] * u[j];
            rho += m[j] * w;
            q += uj * w;
            dq += uj * dh;
        }
        let k = h / (D as f64 * d.rho); // d.rho is the number density here
        DensityOut {
            d,
            rho,
            f: 1.0,
            q,
            // the same Omega floor as Density::gradh for near-empty supports
            disph_gamma: k * dq / (1.0 + k * d.drho_dh).max(OMEGA_MIN),
        }
    }

    #[inline]
    fn pressure(gamma: f64, o: &DensityOut, _u: f64) -> f64 {
        (gamma - 1.0) * o.q
    }

    fn keeps_gradh(cfg: &SolverConfig) -> bool {
        gradh_under_gradient(cfg)
    }

    /// None: the gather reads P, u and Gamma directly.
    fn pair_factors(_f: &[f64], _p: &[f64], _rho: &[f64], out: &mut Vec<f64>) {
        out.clear();
    }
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
            let (gi, gj) = grad.pair(i, j, &dx, r);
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
