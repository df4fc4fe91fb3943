//! Primitive-variable Riemann solver (Toro 2009, §9.3): the Riemann problem linearised about
//! the mean state, so that its waves are acoustic with impedance rho_bar c_bar,
//!
//!   p* = (p_l + p_r) / 2 - (u_r - u_l) rho_bar c_bar / 2,
//!   u* = (u_l + u_r) / 2 - (p_r - p_l) / (2 rho_bar c_bar),
//!
//! rho_bar = (rho_l + rho_r) / 2, c_bar = (c_l + c_r) / 2 (Toro 9.20). Exact to second order
//! in the jumps; a strong rarefaction can drive the linear p* negative, where it is floored
//! at 0 (documented fallback, `docs/methods.md` §6.5).

use super::{Primitive, RiemannSolver, pvrs_pressure, vacuum_star};

/// [`RiemannSolver`] of Toro §9.3.
#[derive(Clone, Copy, Debug, Default)]
pub struct Pvrs;

impl RiemannSolver for Pvrs {
    const NAME: &'static str = "pvrs";

    #[inline]
    fn star(&self, l: Primitive, c_l: f64, r: Primitive, c_r: f64, gamma: f64) -> (f64, f64) {
        if let Some(v) = vacuum_star(l, c_l, r, c_r, gamma) {
            return v;
        }
        let p = pvrs_pressure(l, c_l, r, c_r).max(0.0);
        // 1 / (2 rho_bar c_bar) = 2 / ((rho_l + rho_r)(c_l + c_r)); both sums commute, so the
        // mirrored pair gives the same bits (see the exact solver's note on antisymmetry)
        let u = 0.5 * (l.u + r.u) + 2.0 * (l.p - r.p) / ((l.rho + r.rho) * (c_l + c_r));
        (p, u)
    }
}
