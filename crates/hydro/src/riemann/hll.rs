//! HLL Riemann solver (Harten, Lax & van Leer 1983; Toro 2009, §10.3): the Riemann fan
//! replaced by one constant state between waves of speeds S_l < S_r ([`wave_speeds`]), the
//! state that conserves mass, momentum and energy over the fan (Toro 10.21):
//!
//!   U* = (S_r U_r - S_l U_l + F_l - F_r) / (S_r - S_l),
//!
//! U = (rho, rho u, E), F = (rho u, rho u^2 + p, u (E + p)). Godunov SPH takes the primitive
//! variables of U*: u* = (rho u)* / rho*, which is HLLC's contact speed S* (Batten et al.
//! 1997), and p* = (g - 1)(E* - (rho u)*^2 / (2 rho*)), the pressure of the fan averaged into
//! one state. That average is not the star pressure: a rarefaction's fan and the kinetic
//! energy of the waves are mixed into it (Sod: +23 %, Toro's test 3: +20 %), and where the
//! estimated wave speeds fall inside the true fan it can come out negative and is floored at
//! 0 (Toro's test 5). HLL is here as the simplest approximate solver, for comparison.
//!
//! [`wave_speeds`]: super::wave_speeds

use super::{Primitive, RiemannSolver, vacuum_star, wave_speeds};

/// [`RiemannSolver`] of Toro §10.3.
#[derive(Clone, Copy, Debug, Default)]
pub struct Hll;

impl RiemannSolver for Hll {
    const NAME: &'static str = "hll";

    #[inline]
    fn star(&self, l: Primitive, c_l: f64, r: Primitive, c_r: f64, gamma: f64) -> (f64, f64) {
        if let Some(v) = vacuum_star(l, c_l, r, c_r, gamma) {
            return v;
        }
        let gm1 = gamma - 1.0;
        let (s_l, s_r) = wave_speeds(l, c_l, r, c_r, gamma);
        // S_K U_K - F_K with (S_K - u_K) factored out: d_l < 0 < d_r
        let (d_l, d_r) = (s_l - l.u, s_r - r.u);
        let (a_l, a_r) = (l.rho * d_l, r.rho * d_r);
        let energy = |k: Primitive| k.p / gm1 + 0.5 * k.rho * (k.u * k.u);
        let (e_l, e_r) = (energy(l), energy(r));
        let inv = 1.0 / (s_r - s_l);
        // each grouped so that the mirrored pair gives the same rho* and E* and the negated
        // momentum, bit for bit
        let rho = (a_r - a_l) * inv;
        let mom = ((a_r * r.u - a_l * l.u) + (l.p - r.p)) * inv;
        let e = ((e_r * d_r - e_l * d_l) + (l.u * l.p - r.u * r.p)) * inv;
        let u = mom / rho;
        ((gm1 * (e - 0.5 * mom * u)).max(0.0), u)
    }
}
