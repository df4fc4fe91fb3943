//! Riemann solvers for the 1D Euler equations of an ideal gas.
//!
//! * [`exact`]: the exact solver (Toro 2009, ch. 4): [`star_pu`] for Godunov SPH's pairs and
//!   [`ExactRiemann`], the full self-similar solution, for exact profiles and error norms.
//! * [`hllc`], [`hll`], [`pvrs`], [`trrs`], [`tsrs`]: approximate solvers (Toro chs. 9-10),
//!   each giving what Godunov SPH needs of a pair, the star pressure and contact velocity.
//!
//! All of them implement [`RiemannSolver`]. Each maps the mirrored pair (L, R) -> (R', L')
//! (`Primitive::mirrored`, sides swapped) to the same p* and the negated u*, bit for bit: every
//! left/right combination in them is a commutative IEEE sum or product, or a difference that
//! the mirror negates exactly. The accuracy of each on Toro's tests is tabulated in
//! `docs/methods.md` §6.5 and asserted by the tests below.

pub mod exact;
pub mod hll;
pub mod hllc;
pub mod pvrs;
pub mod trrs;
pub mod tsrs;

pub use exact::*;
pub use hll::Hll;
pub use hllc::Hllc;
pub use pvrs::Pvrs;
pub use trrs::Trrs;
pub use tsrs::Tsrs;

/// Primitive state of a 1D ideal gas.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Primitive {
    pub rho: f64,
    pub u: f64,
    pub p: f64,
}

impl Primitive {
    pub const fn new(rho: f64, u: f64, p: f64) -> Self {
        Self { rho, u, p }
    }

    /// The same state seen in a mirrored frame (x -> -x).
    pub fn mirrored(self) -> Self {
        Self { u: -self.u, ..self }
    }

    /// Adiabatic sound speed sqrt(gamma p / rho); 0 for vacuum.
    pub fn sound_speed(self, gamma: f64) -> f64 {
        if self.rho > 0.0 {
            (gamma * self.p / self.rho).sqrt()
        } else {
            0.0
        }
    }

    /// `rho == 0 && p == 0`.
    pub fn is_vacuum(self) -> bool {
        self.rho == 0.0 && self.p == 0.0
    }
}

/// What Godunov SPH asks of a Riemann solver: the star pressure p* and the contact velocity
/// u* of the problem with `l` on the left and `r` on the right.
///
/// `c_l`, `c_r` are the states' sound speeds, passed in because the caller has them. States
/// must have finite rho > 0, p > 0 and u. Every solver returns a finite p* >= 0 and u* for
/// them: data that generate vacuum (2 (c_l + c_r) / (g - 1) <= u_r - u_l, Toro 4.40) give
/// p* = 0 and the mean of the two vacuum-front speeds, as the exact solution does, and an
/// approximate p* that comes out negative is floored at 0.
pub trait RiemannSolver: Copy + Send + Sync {
    /// The solver's name, as `--riemann` takes it.
    const NAME: &'static str;

    /// `(p*, u*)`.
    fn star(&self, l: Primitive, c_l: f64, r: Primitive, c_r: f64, gamma: f64) -> (f64, f64);
}

/// The exact solver ([`star_pu`], tolerance [`STAR_TOL`]).
#[derive(Clone, Copy, Debug, Default)]
pub struct Exact;

impl RiemannSolver for Exact {
    const NAME: &'static str = "exact";

    #[inline]
    fn star(&self, l: Primitive, c_l: f64, r: Primitive, c_r: f64, gamma: f64) -> (f64, f64) {
        star_pu(l, c_l, r, c_r, gamma)
    }
}

/// The exact answer for data that generate vacuum (Toro 4.40; the same test and front speeds
/// as [`star_pu_tol`]), None otherwise.
#[inline(always)]
fn vacuum_star(l: Primitive, c_l: f64, r: Primitive, c_r: f64, gamma: f64) -> Option<(f64, f64)> {
    let gm1 = gamma - 1.0;
    let w = (c_l + c_r) - 0.5 * gm1 * (r.u - l.u);
    if w <= 0.0 || w.is_nan() {
        let k = 2.0 / gm1;
        Some((0.0, 0.5 * ((l.u + k * c_l) + (r.u - k * c_r))))
    } else {
        None
    }
}

/// The primitive-variable estimate of p* (Toro 9.20, not floored):
/// (p_l + p_r) / 2 - (u_r - u_l) rho_bar c_bar / 2, written with the sums as the exact solver's
/// first guess writes them.
#[inline(always)]
fn pvrs_pressure(l: Primitive, c_l: f64, r: Primitive, c_r: f64) -> f64 {
    0.5 * (l.p + r.p) - 0.125 * (r.u - l.u) * (l.rho + r.rho) * (c_l + c_r)
}

/// Toro's adaptive estimate of p* (Toro 2009, §9.5.2), the exact solver's first guess: the
/// primitive-variable value where the pressures are within a factor 2 and it lies between
/// them, the two-rarefaction value ([`Trrs`]) where it lies below both, and the two-shock
/// value ([`Tsrs`]) otherwise. Not floored; `w` > 0 (no vacuum).
#[inline(always)]
fn adaptive_pressure(l: Primitive, c_l: f64, r: Primitive, c_r: f64, gamma: f64) -> f64 {
    let ppv = pvrs_pressure(l, c_l, r, c_r);
    let (p_min, p_max) = (l.p.min(r.p), l.p.max(r.p));
    if p_max < 2.0 * p_min && ppv >= p_min && ppv <= p_max {
        ppv
    } else if ppv < p_min {
        Trrs.star(l, c_l, r, c_r, gamma).0
    } else {
        Tsrs.star(l, c_l, r, c_r, gamma).0
    }
}

/// Speeds (S_l, S_r) of the two outer waves for HLL and HLLC: Toro's pressure-based estimate
/// (Toro 2009, §10.5.2, 10.59-10.61) with p_0 the adaptive estimate of p*
/// ([`adaptive_pressure`], floored at 0): S_l = u_l - c_l q_l and S_r = u_r + c_r q_r, where
/// q_K = 1 if p_0 <= p_K (a rarefaction, whose head moves at the sound speed) and
/// q_K = sqrt(1 + (g + 1) / (2 g) (p_0 / p_K - 1)) otherwise (a shock's speed from its
/// pressure ratio). In a smooth flow p_0 is the primitive-variable value and costs one
/// multiply-add; the wave speeds then bound the exact ones closely, where the Davis estimates
/// min(u_l - c_l, u_r - c_r) miss a shock's speed by its Mach number.
#[inline(always)]
fn wave_speeds(l: Primitive, c_l: f64, r: Primitive, c_r: f64, gamma: f64) -> (f64, f64) {
    let p0 = adaptive_pressure(l, c_l, r, c_r, gamma).max(0.0);
    let k = 0.5 * (gamma + 1.0) / gamma;
    let q = |p: f64| {
        if p0 <= p {
            1.0
        } else {
            (1.0 + k * (p0 / p - 1.0)).sqrt()
        }
    };
    (l.u - c_l * q(l.p), r.u + c_r * q(r.p))
}

#[cfg(test)]
mod tests {
    use super::exact::tests::Lcg;
    use super::*;

    type StarFn = fn(Primitive, f64, Primitive, f64, f64) -> (f64, f64);

    fn of<S: RiemannSolver + Default>() -> (&'static str, StarFn) {
        (S::NAME, |l, cl, r, cr, g| {
            S::default().star(l, cl, r, cr, g)
        })
    }

    /// Every solver, by name.
    fn solvers() -> [(&'static str, StarFn); 6] {
        [
            of::<Exact>(),
            of::<Hllc>(),
            of::<Hll>(),
            of::<Pvrs>(),
            of::<Trrs>(),
            of::<Tsrs>(),
        ]
    }

    fn state((rho, u, p): (f64, f64, f64)) -> Primitive {
        Primitive::new(rho, u, p)
    }

    /// (rho, u, p)
    type State = (f64, f64, f64);

    /// Toro's tests 1, 3, 4 and 5 (2009, table 4.1; test 2 is below): gamma = 1.4.
    const TORO: [(usize, State, State); 4] = [
        (1, (1.0, 0.0, 1.0), (0.125, 0.0, 0.1)),
        (3, (1.0, 0.0, 1000.0), (1.0, 0.0, 0.01)),
        (4, (1.0, 0.0, 0.01), (1.0, 0.0, 100.0)),
        (5, (5.99924, 19.5975, 460.894), (5.99242, -6.19633, 46.0950)),
    ];

    /// The documented accuracy of each approximate solver (docs/methods.md §6.5): per Toro
    /// test, bounds on |p* - p*_exact| / p*_exact and |u* - u*_exact| / (c_l + c_r), the
    /// measured errors rounded up in their second digit.
    const BOUNDS: [(&str, [(f64, f64); 4]); 5] = [
        (
            "hllc",
            [(0.20, 0.13), (0.17, 0.086), (0.17, 0.085), (0.12, 0.026)],
        ),
        (
            "hll",
            [(0.39, 0.13), (0.22, 0.086), (0.22, 0.085), (0.61, 0.026)],
        ),
        (
            "pvrs",
            [(0.82, 0.096), (0.085, 0.19), (0.085, 0.19), (0.54, 0.23)],
        ),
        (
            "trrs",
            [(0.012, 0.0038), (0.98, 0.46), (0.81, 0.39), (0.38, 0.19)],
        ),
        (
            "tsrs",
            [
                (0.041, 0.085),
                (0.0070, 0.018),
                (0.0070, 0.018),
                (0.27, 0.072),
            ],
        ),
    ];

    #[test]
    fn toro_tests_within_each_solvers_documented_error() {
        let g = 1.4;
        for (name, f) in solvers() {
            let bounds = BOUNDS.iter().find(|b| b.0 == name).map(|b| b.1);
            for (k, &(test, l, r)) in TORO.iter().enumerate() {
                let (l, r) = (state(l), state(r));
                let (cl, cr) = (l.sound_speed(g), r.sound_speed(g));
                let e = ExactRiemann::new(l, r, g).unwrap().star;
                let (p, u) = f(l, cl, r, cr, g);
                let (ep, eu) = ((p - e.p).abs() / e.p, (u - e.u).abs() / (cl + cr));
                let (bp, bu) = bounds.map_or((1e-12, 1e-14), |b| b[k]);
                assert!(
                    ep <= bp && eu <= bu,
                    "{name} on Toro {test}: p* {p} (error {ep:.3e} > {bp}?), u* {u} (error \
                     {eu:.3e} > {bu}?)"
                );
            }
        }
    }

    /// Toro's test 2 (the 123 problem: two strong rarefactions, p* = 0.00189 near vacuum):
    /// the two-rarefaction solver is exact there; the others are finite, not above the initial
    /// pressure but for HLL (its averaged state keeps the kinetic energy of the two streams),
    /// and give u* = 0 by symmetry.
    #[test]
    fn toro_test_2_near_vacuum() {
        let g = 1.4;
        let (l, r) = (state((1.0, -2.0, 0.4)), state((1.0, 2.0, 0.4)));
        let c = l.sound_speed(g);
        let exact = ExactRiemann::new(l, r, g).unwrap().star;
        for (name, f) in solvers() {
            let (p, u) = f(l, c, r, c, g);
            assert!(p.is_finite() && p >= 0.0 && u == 0.0, "{name}: {p} {u}");
            match name {
                "exact" | "trrs" => assert!((p - exact.p).abs() <= 1e-12 * exact.p, "{name} {p}"),
                "hll" => assert!(p < 0.6, "{name} {p}"),
                _ => assert!(p <= exact.p, "{name} {p}"),
            }
        }
    }

    /// Each solver maps the mirrored pair to the same p* and the negated u*, bit for bit, and
    /// gives a finite p* >= 0 for any positive states, vacuum-generating ones included.
    #[test]
    fn mirror_antisymmetric_bitwise_and_never_nan() {
        let mut rng = Lcg(2024);
        for i in 0..20000 {
            let g = [1.4, 5.0 / 3.0, 1.1, 3.0][i % 4];
            let (range, umax) = if i % 2 == 0 { (10.0, 3.0) } else { (1e4, 50.0) };
            let (l, r) = (rng.state(range, umax), rng.state(range, umax));
            let (cl, cr) = (l.sound_speed(g), r.sound_speed(g));
            for (name, f) in solvers() {
                let (p, u) = f(l, cl, r, cr, g);
                assert!(
                    p.is_finite() && p >= 0.0 && u.is_finite(),
                    "{name} {l:?} {r:?}"
                );
                let (pm, um) = f(r.mirrored(), cr, l.mirrored(), cl, g);
                assert_eq!(
                    (pm.to_bits(), um.to_bits()),
                    (p.to_bits(), (-u).to_bits()),
                    "{name}: {l:?} {r:?}"
                );
            }
        }
    }

    /// Vacuum-generating data give the exact answer (p* = 0, the mean of the two fronts).
    #[test]
    fn vacuum_generation_is_exact_for_every_solver() {
        for g in [1.4, 5.0 / 3.0] {
            let (l, r) = (state((1.0, -5.0, 0.4)), state((0.5, 6.0, 0.2)));
            let (cl, cr) = (l.sound_speed(g), r.sound_speed(g));
            let e = ExactRiemann::new(l, r, g).unwrap().star;
            assert!(e.vacuum);
            for (name, f) in solvers() {
                let (p, u) = f(l, cl, r, cr, g);
                assert_eq!(p, 0.0, "{name}");
                assert!(
                    (u - e.u).abs() <= 1e-14 * (cl + cr),
                    "{name}: {u} vs {}",
                    e.u
                );
            }
        }
    }

    /// Identical states are the solution (to round-off), and weak waves are solved to second
    /// order in the jump: a jump ten times smaller has an error at most about a hundred times
    /// smaller, as a smooth flow's neighbours need.
    #[test]
    fn consistent_and_second_order_in_weak_waves() {
        let g = 1.4;
        let mut rng = Lcg(7);
        for (name, f) in solvers() {
            let mut worst = [0.0f64; 2];
            for _ in 0..200 {
                let l = rng.state(10.0, 3.0);
                let c = l.sound_speed(g);
                let (p, u) = f(l, c, l, c, g);
                // HLL recovers p from the total energy: round-off of the kinetic part too
                let scale = l.p + (g - 1.0) * l.rho * l.u * l.u;
                assert!(
                    (p - l.p).abs() <= 4.0 * f64::EPSILON * scale,
                    "{name} {l:?} {p}"
                );
                assert!(
                    (u - l.u).abs() <= 4.0 * f64::EPSILON * (l.u.abs() + c),
                    "{name}"
                );
                let dir = [
                    2.0 * rng.uniform() - 1.0,
                    2.0 * rng.uniform() - 1.0,
                    2.0 * rng.uniform() - 1.0,
                ];
                for (k, eps) in [1e-2, 1e-3].into_iter().enumerate() {
                    let r = Primitive::new(
                        l.rho * (1.0 + eps * dir[0]),
                        l.u + eps * dir[1] * c,
                        l.p * (1.0 + eps * dir[2]),
                    );
                    let cr = r.sound_speed(g);
                    let e = ExactRiemann::new(l, r, g).unwrap().star;
                    let (p, u) = f(l, c, r, cr, g);
                    let err = ((p - e.p) / e.p).abs().max((u - e.u).abs() / c);
                    worst[k] = worst[k].max(err);
                }
            }
            if name == "exact" {
                assert!(worst[0] <= 1e-12 && worst[1] <= 1e-12, "{worst:?}");
            } else {
                assert!(worst[1] <= 0.012 * worst[0], "{name}: errors {worst:?}");
            }
        }
    }
}
