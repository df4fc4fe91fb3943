//! HLLC Riemann solver (Toro, Spruce & Speares 1994; Toro 2009, ch. 10): the Riemann fan
//! replaced by two waves of speeds S_l, S_r ([`wave_speeds`]: Toro's pressure-based estimate)
//! and a contact of speed S* between two constant star states. With a_K = rho_K (S_K - u_K),
//! momentum conservation across each outer wave gives (Toro 10.37, 10.36)
//!
//!   S* = (p_r - p_l + a_l u_l - a_r u_r) / (a_l - a_r),
//!   p* = p_K + a_K (S* - u_K)   (the same for K = l, r; the mean of the two is taken),
//!
//! and Godunov SPH takes u* = S*. Exact for an isolated shock or contact whose speeds the
//! estimate gets right; rarefactions are approximated by a single jump.
//!
//! [`wave_speeds`]: super::wave_speeds

use super::{Primitive, RiemannSolver, vacuum_star, wave_speeds};

/// [`RiemannSolver`] of Toro ch. 10.
#[derive(Clone, Copy, Debug, Default)]
pub struct Hllc;

impl RiemannSolver for Hllc {
    const NAME: &'static str = "hllc";

    #[inline]
    fn star(&self, l: Primitive, c_l: f64, r: Primitive, c_r: f64, gamma: f64) -> (f64, f64) {
        if let Some(v) = vacuum_star(l, c_l, r, c_r, gamma) {
            return v;
        }
        let (s_l, s_r) = wave_speeds(l, c_l, r, c_r, gamma);
        // a_l < 0 < a_r: the outer waves move away from the states they bound
        let a_l = l.rho * (s_l - l.u);
        let a_r = r.rho * (s_r - r.u);
        // grouped so that the mirrored pair (a_l, a_r) -> (-a_r, -a_l) negates S* exactly
        let s = ((r.p - l.p) + (a_l * l.u - a_r * r.u)) / (a_l - a_r);
        let p = 0.5 * ((l.p + a_l * (s - l.u)) + (r.p + a_r * (s - r.u)));
        (p.max(0.0), s)
    }
}
