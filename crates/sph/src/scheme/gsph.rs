//! Godunov SPH in the Cha & Whitworth (2003) form (physics.md §4.1): one 1D Riemann problem
//! per pair along e_ij, solved exactly, with MUSCL reconstruction of rho, P and v.e at the
//! pair midpoint (Murante et al. 2011 style, §4.3), and no artificial viscosity.
//!
//!   dv_i/dt = -sum_j m_j p*_ij G_ij,   du_i/dt = -sum_j m_j p*_ij G_ij.(V*_ij - v_i)
//!   G_ij = f_i gW(h_i)/rho_i^2 + f_j gW(h_j)/rho_j^2
//!
//! V*_ij is the Riemann contact velocity along e_ij plus the pair's mean transverse velocity,
//! which keeps du/dt frame independent when G_ij is not parallel to e_ij (IA gradients).
//! Every pair term is bitwise antisymmetric: the reconstruction, the limiters and the
//! Riemann solver all map (i, j) to (j, i) by exact negations.

use super::{Force, PairInput, Scheme, for_pairs};
use crate::gradient::PairGradient;
use crate::limiter::{Limiter, reconstruct};
use crate::riemann::{Primitive, star_pu};

#[derive(Clone, Copy, Debug)]
pub struct Gsph<L> {
    pub limiter: L,
    /// Signal-velocity coefficient of the timestep estimate.
    pub beta: f64,
}

impl<L: Limiter, const D: usize> Scheme<D> for Gsph<L> {
    #[inline]
    fn force<G: PairGradient<D>>(&self, inp: &PairInput<'_, D>, grad: &G, i: usize) -> Force<D> {
        let (vi, hi, rhoi, pi, ci) = (inp.v[i], inp.h[i], inp.rho[i], inp.p[i], inp.c[i]);
        let gamma = inp.gamma;
        let fi = inp.f[i] / (rhoi * rhoi);
        let mut acc = Force::<D>::at_rest(ci);
        let mut work = 0.0;
        for_pairs(inp, i, |j, dx, r| {
            if r == 0.0 {
                return; // no axis for the Riemann problem; the kernel gradient vanishes too
            }
            acc.pairs += 1;
            let (gi, gj) = grad.pair(i, j, &dx, r, hi, inp.h[j]);
            let e = dx / r;
            let (vj, rhoj, pj, cj) = (inp.v[j], inp.rho[j], inp.p[j], inp.c[j]);
            // right state = i, left state = j (e points from j to i)
            let mut right = Primitive {
                rho: rhoi,
                u: vi.dot(&e),
                p: pi,
            };
            let mut left = Primitive {
                rho: rhoj,
                u: vj.dot(&e),
                p: pj,
            };
            if L::SECOND_ORDER {
                let (mi, mj) = (&inp.moments[i], &inp.moments[j]);
                let di = (0.5 * (1.0 - ci * inp.dt / r)).clamp(0.0, 0.5);
                let dj = (0.5 * (1.0 - cj * inp.dt / r)).clamp(0.0, 0.5);
                let lim = &self.limiter;
                let (rho_r, rho_l) = reconstruct(
                    lim,
                    rhoi,
                    rhoj,
                    dx.dot(&mi.grad_rho),
                    dx.dot(&mj.grad_rho),
                    di,
                    dj,
                );
                let (p_r, p_l) =
                    reconstruct(lim, pi, pj, dx.dot(&mi.grad_p), dx.dot(&mj.grad_p), di, dj);
                let (u_r, u_l) = reconstruct(
                    lim,
                    right.u,
                    left.u,
                    e.dot(&(mi.grad_v * dx)),
                    e.dot(&(mj.grad_v * dx)),
                    di,
                    dj,
                );
                if rho_r > 0.0 && rho_l > 0.0 && p_r > 0.0 && p_l > 0.0 {
                    right = Primitive {
                        rho: rho_r,
                        u: u_r,
                        p: p_r,
                    };
                    left = Primitive {
                        rho: rho_l,
                        u: u_l,
                        p: p_l,
                    };
                } else {
                    acc.first_order_pairs += 1;
                }
            }
            // the same sound-speed formula on both paths keeps first order bitwise identical
            let c_r = (gamma * right.p / right.rho).sqrt();
            let c_l = (gamma * left.p / left.rho).sqrt();
            let (p_star, u_star) = star_pu(left, c_l, right, c_r, gamma);
            let g = gi * fi + gj * (inp.f[j] / (rhoj * rhoj));
            let vbar = (vi + vj) * 0.5;
            let v_star = e * u_star + vbar - e * vbar.dot(&e);
            let mp = inp.m[j] * p_star;
            acc.a -= g * mp;
            work -= mp * g.dot(&(v_star - vi));
            if r < hi {
                let w = (vi - vj).dot(&e);
                acc.vsig = acc.vsig.max(ci + cj - self.beta * w);
            }
        });
        acc.dudt = work;
        acc
    }
}
