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

use rayon::prelude::*;

use super::{Force, PairInput, Scheme};
use crate::gradient::PairGradient;
use crate::limiter::{Limiter, reconstruct};
use crate::riemann::{Primitive, star_pu};

/// Riemann solution of one pair seen from its lower-index particle i (e from j to i):
/// p* and the contact velocity along e. From j's side it is (p*, -u*).
#[derive(Clone, Copy, Debug, Default)]
pub struct PairStar {
    pub p: f64,
    pub u: f64,
    /// The reconstruction went non-positive and the pair was done first order.
    pub first_order: bool,
}

#[derive(Clone, Copy, Debug)]
pub struct Gsph<'a, L> {
    pub limiter: L,
    /// Signal-velocity coefficient of the timestep estimate.
    pub beta: f64,
    /// Star states aligned with the pair list slots (filled by [`pair_states`] for i < j).
    pub star: &'a [PairStar],
    /// f_i / rho_i^2 per particle ([`Gsph::gradient_factors`]).
    pub frho2: &'a [f64],
}

impl<L> Gsph<'_, L> {
    /// The per-particle factor f / rho^2 of G_ij, once per evaluation.
    pub fn gradient_factors(f: &[f64], rho: &[f64], out: &mut Vec<f64>) {
        out.clear();
        out.extend((0..rho.len()).map(|i| f[i] / (rho[i] * rho[i])));
    }
}

/// Reconstructed states and the exact Riemann solution of the pair (i, j), in i's frame.
#[inline(always)]
fn solve_pair<L: Limiter, const D: usize>(
    lim: &L,
    inp: &PairInput<'_, D>,
    i: usize,
    j: usize,
    dx: &crate::domain::Vector<D>,
    r: f64,
) -> PairStar {
    let e = dx / r;
    let (ci, cj) = (inp.c[i], inp.c[j]);
    // right state = i, left state = j (e points from j to i)
    let mut right = Primitive {
        rho: inp.rho[i],
        u: inp.v[i].dot(&e),
        p: inp.p[i],
    };
    let mut left = Primitive {
        rho: inp.rho[j],
        u: inp.v[j].dot(&e),
        p: inp.p[j],
    };
    let mut first_order = false;
    if L::SECOND_ORDER {
        let (mi, mj) = (&inp.moments[i], &inp.moments[j]);
        let di = (0.5 * (1.0 - ci * inp.dt / r)).clamp(0.0, 0.5);
        let dj = (0.5 * (1.0 - cj * inp.dt / r)).clamp(0.0, 0.5);
        let (rho_r, rho_l) = reconstruct(
            lim,
            right.rho,
            left.rho,
            dx.dot(&mi.grad_rho),
            dx.dot(&mj.grad_rho),
            di,
            dj,
        );
        let (p_r, p_l) = reconstruct(
            lim,
            right.p,
            left.p,
            dx.dot(&mi.grad_p),
            dx.dot(&mj.grad_p),
            di,
            dj,
        );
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
            first_order = true;
        }
    }
    // the same sound-speed formula on both paths keeps first order bitwise identical
    let gamma = inp.gamma;
    let c_r = (gamma * right.p / right.rho).sqrt();
    let c_l = (gamma * left.p / left.rho).sqrt();
    let (p, u) = star_pu(left, c_l, right, c_r, gamma);
    PairStar { p, u, first_order }
}

/// Solve every interacting pair once, from its lower-index particle, into `out` (aligned with
/// the pair list slots; entries with j < i are left untouched and never read).
pub fn pair_states<L: Limiter, const D: usize>(
    pool: &rayon::ThreadPool,
    inp: &PairInput<'_, D>,
    lim: &L,
    out: &mut Vec<PairStar>,
) {
    let pairs = inp.pairs;
    out.resize(pairs.slots(), PairStar::default());
    // disjoint per-particle slices of the flat array, filled in parallel
    let mut slices: Vec<&mut [PairStar]> = Vec::with_capacity(pairs.len());
    let mut rest = &mut out[..];
    for i in 0..pairs.len() {
        let (head, tail) = rest.split_at_mut(pairs.start(i + 1) - pairs.start(i));
        slices.push(head);
        rest = tail;
    }
    pool.install(|| {
        slices
            .into_par_iter()
            .with_min_len(128)
            .enumerate()
            .for_each(|(i, dst)| {
                for (k, n) in pairs.of(i).iter().enumerate() {
                    let j = n.j as usize;
                    if j > i && n.r > 0.0 {
                        dst[k] = solve_pair(lim, inp, i, j, &n.dx, n.r);
                    }
                }
            });
    });
}

impl<L: Limiter, const D: usize> Scheme<D> for Gsph<'_, L> {
    #[inline]
    fn force<G: PairGradient<D>>(&self, inp: &PairInput<'_, D>, grad: &G, i: usize) -> Force<D> {
        let (vi, hi, ci) = (inp.v[i], inp.h[i], inp.c[i]);
        let fi = self.frho2[i];
        let mut acc = Force::<D>::at_rest(ci);
        let mut work = 0.0;
        let base = inp.pairs.start(i);
        for (k, n) in inp.pairs.of(i).iter().enumerate() {
            let (j, dx, r) = (n.j as usize, n.dx, n.r);
            if !(r > 0.0) {
                continue; // no axis for the Riemann problem, and no kernel gradient
            }
            acc.pairs += 1;
            let star = if i < j {
                let s = self.star[base + k];
                acc.first_order_pairs += s.first_order as u32;
                s
            } else {
                // the pair was solved from j's side, where e is reversed; lists are sorted
                let at = inp
                    .pairs
                    .of(j)
                    .binary_search_by_key(&(i as u32), |n| n.j)
                    .expect("symmetric lists");
                let s = self.star[inp.pairs.start(j) + at];
                PairStar {
                    p: s.p,
                    u: -s.u,
                    first_order: s.first_order,
                }
            };
            let (gi, gj) = grad.pair(i, j, &dx, r, hi, inp.h[j]);
            let e = dx / r;
            let (vj, cj) = (inp.v[j], inp.c[j]);
            let g = gi * fi + gj * self.frho2[j];
            let vbar = (vi + vj) * 0.5;
            let v_star = e * star.u + vbar - e * vbar.dot(&e);
            let mp = inp.m[j] * star.p;
            acc.a -= g * mp;
            work -= mp * g.dot(&(v_star - vi));
            let s = ci + cj - self.beta * (vi - vj).dot(&e);
            acc.vsig = acc.vsig.max(if r < hi { s } else { 0.0 });
        }
        acc.dudt = work;
        acc
    }
}
