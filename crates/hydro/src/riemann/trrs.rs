//! Two-rarefaction Riemann solver (Toro 2009, §9.4.1): both non-linear waves taken as
//! rarefactions, whose pressure functions f_K = 2 c_K / (g - 1) ((p / p_K)^z - 1),
//! z = (g - 1) / (2 g), make f_l + f_r + u_r - u_l = 0 solvable in closed form (Toro 4.46):
//!
//!   p* = [ (c_l + c_r - (g - 1)(u_r - u_l) / 2) / (c_l p_l^-z + c_r p_r^-z) ]^(1/z),
//!   u* = (u_l + u_r) / 2 + (f_r(p*) - f_l(p*)) / 2.
//!
//! Exact when both waves are rarefactions (the 123 problem); with a shock it underestimates
//! p* for weak and overestimates it for strong compressions (Toro's table 9.2). It represents
//! vacuum generation exactly, as the exact solver does.

use super::{Primitive, RiemannSolver, vacuum_star};
use crate::math;

/// [`RiemannSolver`] of Toro §9.4.1.
#[derive(Clone, Copy, Debug, Default)]
pub struct Trrs;

impl RiemannSolver for Trrs {
    const NAME: &'static str = "trrs";

    #[inline]
    fn star(&self, l: Primitive, c_l: f64, r: Primitive, c_r: f64, gamma: f64) -> (f64, f64) {
        if let Some(v) = vacuum_star(l, c_l, r, c_r, gamma) {
            return v;
        }
        let gm1 = gamma - 1.0;
        let z = 0.5 * gm1 / gamma;
        let w = (c_l + c_r) - 0.5 * gm1 * (r.u - l.u);
        // p_lo^-z factored out of the denominator, so that the one power taken is of a ratio
        // of pressures (near 1 in a smooth flow: math::ratio_pow's series); ordered by
        // pressure, not by side, so that the mirrored pair runs the same arithmetic
        let left_lo = l.p <= r.p;
        let ((p_lo, c_lo), (p_hi, c_hi)) = if left_lo {
            ((l.p, c_l), (r.p, c_r))
        } else {
            ((r.p, c_r), (l.p, c_l))
        };
        let ratio = math::ratio_pow(p_lo, p_hi, z);
        // (p* / p_lo)^z and (p* / p_hi)^z
        let q_lo = w / (c_lo + c_hi * ratio);
        let q_hi = q_lo * ratio;
        let p = p_lo * math::ratio_pow(w, c_lo + c_hi * ratio, 1.0 / z);
        let k = 2.0 / gm1;
        let (f_lo, f_hi) = (k * c_lo * (q_lo - 1.0), k * c_hi * (q_hi - 1.0));
        let (f_l, f_r) = if left_lo { (f_lo, f_hi) } else { (f_hi, f_lo) };
        (p, 0.5 * (l.u + r.u) + 0.5 * (f_r - f_l))
    }
}
