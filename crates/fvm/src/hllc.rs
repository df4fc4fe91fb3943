//! The HLLC approximate Riemann solver (Toro, Spruce & Speares 1994; Toro 2009 §10.4) with
//! Toro's pressure-based wave-speed estimates (Toro 2009 §10.5.2), and the MUSCL face states
//! (primitive variables, minmod slopes) that feed it. `docs/fvm.md`.

use hydro::Vector;

use crate::state::{Cons, Prim};

/// Constants of the ideal-gas law used in the hot loops.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gas {
    pub gamma: f64,
    /// 1 / (gamma - 1).
    pub inv_g1: f64,
    /// (gamma + 1) / (2 gamma).
    pub shock: f64,
}

impl Gas {
    pub fn new(gamma: f64) -> Self {
        Self {
            gamma,
            inv_g1: 1.0 / (gamma - 1.0),
            shock: (gamma + 1.0) / (2.0 * gamma),
        }
    }

    /// Total energy density p / (gamma - 1) + rho |v|^2 / 2.
    #[inline(always)]
    pub fn energy<const D: usize>(&self, w: &Prim<D>) -> f64 {
        w.p * self.inv_g1 + 0.5 * w.rho * w.v.norm_squared()
    }
}

/// Wave-speed estimates S_L, S_R of the HLL family for a face normal to `dir`.
///
/// Pressure-based (Toro 2009, §10.5.2): the star pressure of the linearised (PVRS)
/// solver, `p* = max(0, (p_L + p_R)/2 - (u_R - u_L) rho_bar c_bar / 2)`, decides per side
/// whether that wave is a rarefaction (`q = 1`) or a shock
/// (`q = sqrt(1 + (gamma + 1)/(2 gamma) (p*/p_K - 1))`); `S_L = u_L - c_L q_L`,
/// `S_R = u_R + c_R q_R`.
#[inline(always)]
pub fn wave_speeds<const D: usize>(
    l: &Prim<D>,
    r: &Prim<D>,
    c_l: f64,
    c_r: f64,
    dir: usize,
    gas: &Gas,
) -> (f64, f64) {
    let (ul, ur) = (l.v[dir], r.v[dir]);
    let rho_bar = 0.5 * (l.rho + r.rho);
    let c_bar = 0.5 * (c_l + c_r);
    let p_star = (0.5 * (l.p + r.p) - 0.5 * (ur - ul) * rho_bar * c_bar).max(0.0);
    let k = gas.shock;
    let q = |pk: f64| {
        if p_star <= pk {
            1.0
        } else {
            (1.0 + k * (p_star / pk - 1.0)).sqrt()
        }
    };
    (ul - c_l * q(l.p), ur + c_r * q(r.p))
}

/// HLLC flux through a face normal to axis `dir` between the left state `l` and the right
/// state `r` (both with positive density and pressure).
#[inline(always)]
pub fn hllc<const D: usize>(l: &Prim<D>, r: &Prim<D>, dir: usize, gas: &Gas) -> Cons<D> {
    let c_l = l.sound_speed(gas.gamma);
    let c_r = r.sound_speed(gas.gamma);
    let (s_l, s_r) = wave_speeds(l, r, c_l, c_r, dir, gas);
    if s_l >= 0.0 {
        return l.flux(gas.energy(l), dir);
    }
    if s_r <= 0.0 {
        return r.flux(gas.energy(r), dir);
    }
    let (ul, ur) = (l.v[dir], r.v[dir]);
    // a_K = S_K - u_K: the mass flux through the K wave per unit density
    let (a_l, a_r) = (s_l - ul, s_r - ur);
    let s_star = (r.p - l.p + l.rho * ul * a_l - r.rho * ur * a_r) / (l.rho * a_l - r.rho * a_r);
    let (w, s_k, a_k) = if s_star >= 0.0 {
        (l, s_l, a_l)
    } else {
        (r, s_r, a_r)
    };
    star_flux(w, gas.energy(w), s_k, a_k, s_star, dir)
}

/// `F*_K = F_K + S_K (U*_K - U_K)` with
/// `U*_K = rho_K f (1, v with v[dir] = S*, E_K/rho_K + (S* - u_K)(S* + p_K/(rho_K a_K)))`,
/// `f = a_K / (S_K - S*)`. The energy is written as `f (E_K + (S* - u_K)(rho_K S* + p_K/a_K))`
/// so that a stationary contact (`u_K = S* = 0`, `f = 1`) gives `U* = U` exactly.
#[inline(always)]
fn star_flux<const D: usize>(
    w: &Prim<D>,
    e: f64,
    s_k: f64,
    a_k: f64,
    s_star: f64,
    dir: usize,
) -> Cons<D> {
    let un = w.v[dir];
    let f = a_k / (s_k - s_star);
    let rho_s = w.rho * f;
    let mut m_s = w.v * rho_s;
    m_s[dir] = rho_s * s_star;
    let e_s = f * (e + (s_star - un) * (w.rho * s_star + w.p / a_k));
    let fk = w.flux(e, dir);
    let u = w.cons_with_energy(e);
    Cons {
        rho: fk.rho + s_k * (rho_s - u.rho),
        m: fk.m + (m_s - u.m) * s_k,
        e: fk.e + s_k * (e_s - u.e),
    }
}

impl<const D: usize> Prim<D> {
    #[inline(always)]
    fn cons_with_energy(&self, e: f64) -> Cons<D> {
        Cons {
            rho: self.rho,
            m: self.v * self.rho,
            e,
        }
    }
}

/// minmod(a, b): the smaller slope when both have the same sign, else zero. Odd and symmetric:
/// `minmod(-a, -b) = -minmod(a, b)`, `minmod(a, b) = minmod(b, a)`, bitwise.
#[inline(always)]
pub fn minmod(a: f64, b: f64) -> f64 {
    // branch-free: the slopes' signs vary from face to face
    let m = a.abs().min(b.abs()).copysign(a);
    if (a > 0.0) == (b > 0.0) { m } else { 0.0 }
}

/// Half the limited slope of cell `c` from its neighbours `m` (below) and `p` (above).
#[inline(always)]
pub fn half_slope<const D: usize>(m: &Prim<D>, c: &Prim<D>, p: &Prim<D>) -> Prim<D> {
    Prim {
        rho: 0.5 * minmod(c.rho - m.rho, p.rho - c.rho),
        v: Vector::<D>::from_fn(|k, _| 0.5 * minmod(c.v[k] - m.v[k], p.v[k] - c.v[k])),
        p: 0.5 * minmod(c.p - m.p, p.p - c.p),
    }
}

/// Flux through the face between cells `l` and `r` along `dir`, with `ll` below `l` and `rr`
/// above `r`: MUSCL face states `W_l + slope_l / 2` and `W_r - slope_r / 2` with minmod
/// slopes of the primitive variables, falling back to the cell states (first order) when a
/// face state has a non-positive (or NaN) density or pressure. Returns the flux and whether it
/// fell back.
#[inline(always)]
pub fn face_flux<const D: usize>(
    ll: &Prim<D>,
    l: &Prim<D>,
    r: &Prim<D>,
    rr: &Prim<D>,
    dir: usize,
    gas: &Gas,
) -> (Cons<D>, bool) {
    face_flux_sloped(l, &half_slope(ll, l, r), r, &half_slope(l, r, rr), dir, gas)
}

/// [`face_flux`] with the half slopes `dl`, `dr` of the two cells given.
#[inline(always)]
pub fn face_flux_sloped<const D: usize>(
    l: &Prim<D>,
    dl: &Prim<D>,
    r: &Prim<D>,
    dr: &Prim<D>,
    dir: usize,
    gas: &Gas,
) -> (Cons<D>, bool) {
    let ql = Prim {
        rho: l.rho + dl.rho,
        v: l.v + dl.v,
        p: l.p + dl.p,
    };
    let qr = Prim {
        rho: r.rho - dr.rho,
        v: r.v - dr.v,
        p: r.p - dr.p,
    };
    // one inlined HLLC for both outcomes
    let fell = !(ql.rho > 0.0 && ql.p > 0.0 && qr.rho > 0.0 && qr.p > 0.0);
    let (a, b) = if fell { (*l, *r) } else { (ql, qr) };
    (hllc(&a, &b, dir, gas), fell)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minmod_is_odd_and_symmetric() {
        for (a, b) in [
            (1.0, 2.0),
            (-1.0, -0.5),
            (1.0, -1.0),
            (0.0, 3.0),
            (2.5, 2.5),
        ] {
            assert_eq!(minmod(a, b), minmod(b, a));
            assert_eq!(minmod(-a, -b), -minmod(a, b));
        }
        assert_eq!(minmod(1.0, 2.0), 1.0);
        assert_eq!(minmod(-3.0, -2.0), -2.0);
        assert_eq!(minmod(1.0, -2.0), 0.0);
        assert_eq!(minmod(0.0, -2.0), 0.0);
    }

    #[test]
    fn wave_speeds_bracket_the_exact_ones_for_sod() {
        let g = Gas::new(1.4);
        let l = Prim::new(1.0, Vector::<1>::new(0.0), 1.0);
        let r = Prim::new(0.125, Vector::<1>::new(0.0), 0.1);
        let (sl, sr) = wave_speeds(&l, &r, l.sound_speed(1.4), r.sound_speed(1.4), 0, &g);
        // exact: rarefaction head at -c_L = -1.1832, shock at 1.7522
        assert!((sl + 1.1832159566).abs() < 1e-9, "{sl}");
        // PVRS over-estimates p* (0.55 against 0.303), so S_R = 2.33 lies above the shock
        assert!(sr > 1.7522 && sr < 1.5 * 1.7522, "{sr}");
    }
}
