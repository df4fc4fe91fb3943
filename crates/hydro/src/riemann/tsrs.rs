//! Two-shock Riemann solver (Toro 2009, §9.4.2): both non-linear waves taken as shocks, with
//! the shock pressure functions f_K = (p - p_K) g_K(p), g_K = sqrt(A_K / (p + B_K)),
//! A_K = 2 / ((g + 1) rho_K), B_K = (g - 1) / (g + 1) p_K, linearised by evaluating g_K at
//! the primitive-variable estimate p_0 = max(0, p_pvrs) (Toro 9.42-9.43):
//!
//!   p* = (g_l p_l + g_r p_r - (u_r - u_l)) / (g_l + g_r),
//!   u* = (u_l + u_r) / 2 + ((p* - p_r) g_r - (p* - p_l) g_l) / 2.
//!
//! Accurate for two shocks (Toro's test 5) and, through p_0, for weak waves; a strong
//! rarefaction can make p* negative, where it is floored at 0 (documented fallback).

use super::{Primitive, RiemannSolver, pvrs_pressure, vacuum_star};

/// [`RiemannSolver`] of Toro §9.4.2.
#[derive(Clone, Copy, Debug, Default)]
pub struct Tsrs;

impl RiemannSolver for Tsrs {
    const NAME: &'static str = "tsrs";

    #[inline]
    fn star(&self, l: Primitive, c_l: f64, r: Primitive, c_r: f64, gamma: f64) -> (f64, f64) {
        if let Some(v) = vacuum_star(l, c_l, r, c_r, gamma) {
            return v;
        }
        let gp1 = gamma + 1.0;
        let mu2 = (gamma - 1.0) / gp1;
        let p0 = pvrs_pressure(l, c_l, r, c_r).max(0.0);
        let g_l = (2.0 / (gp1 * l.rho) / (p0 + mu2 * l.p)).sqrt();
        let g_r = (2.0 / (gp1 * r.rho) / (p0 + mu2 * r.p)).sqrt();
        let p = ((g_l * l.p + g_r * r.p - (r.u - l.u)) / (g_l + g_r)).max(0.0);
        let u = 0.5 * (l.u + r.u) + 0.5 * ((p - r.p) * g_r - (p - l.p) * g_l);
        (p, u)
    }
}
