//! The exact Riemann solver (Toro 2009, ch. 4).
//!
//! * [`star_pu`]: hot path for Godunov SPH. Star pressure and contact velocity only, no
//!   allocation, bitwise antisymmetric under the mirror (L, R) -> (R', L').
//! * [`ExactRiemann`]: the full self-similar solution (star state, wave speeds, sampling) for
//!   exact profiles and error norms, including vacuum data and vacuum generation (Toro §4.6).
//!
//! The two use independent iterations (Newton in p with a y = p^z fallback vs. safeguarded
//! Newton in y = p^z), so the tests can cross-check them.

use super::Primitive;
use crate::math;

/// Default tolerance of the [`star_pu`] iteration on the relative error of p* (see
/// [`star_pu_tol`]): about 4,500 ulp, far below any SPH discretisation error.
pub const STAR_TOL: f64 = 1e-12;
/// Maximum number of Newton iterations in [`star_pu_tol`].
pub const STAR_MAX_ITER: u32 = 100;
/// Iteration cap of the reference solver used by [`ExactRiemann::new`].
const REF_MAX_ITER: u32 = 1000;
/// p >= p_max * 2^-900 keeps p/p_K far from underflow, so every (p/p_K)^z stays positive.
const FLOOR_REL: f64 = f64::from_bits((1023 - 900) << 52); // 2^-900

/// Star-region solution.
///
/// For vacuum cases (`vacuum == true`) `p = rho_l = rho_r = 0`; `u` is the vacuum-front speed
/// when one initial side is vacuum, and the mean of the two front speeds when vacuum is
/// generated (the same convention as [`star_pu`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Star {
    pub p: f64,
    /// Contact velocity.
    pub u: f64,
    /// Density left of the contact.
    pub rho_l: f64,
    /// Density right of the contact.
    pub rho_r: f64,
    pub vacuum: bool,
    /// Iterations of the reference solver (0 for vacuum).
    pub iterations: u32,
}

/// Result of [`star_pu_tol`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StarPu {
    pub p: f64,
    pub u: f64,
    /// The data generate vacuum; `p = 0` and `u` is the mean of the two front speeds.
    pub vacuum: bool,
    /// Newton iterations used (0 for vacuum, and for two rarefactions, whose star pressure
    /// has a closed form).
    pub iterations: u32,
    /// False only if [`STAR_MAX_ITER`] was reached; the last iterate is returned.
    pub converged: bool,
}

#[derive(Debug, thiserror::Error)]
pub enum RiemannError {
    #[error("adiabatic index must be finite and > 1, got gamma = {0}")]
    InvalidGamma(f64),
    #[error(
        "invalid {side} state (rho = {rho}, u = {u}, p = {p}): need finite rho > 0 and p > 0 \
         (or rho = p = 0 for vacuum) and finite u"
    )]
    InvalidState {
        side: &'static str,
        rho: f64,
        u: f64,
        p: f64,
    },
    #[error("both initial states are vacuum: nothing to solve")]
    BothVacuum,
    #[error(
        "star-pressure iteration did not converge in {iterations} iterations \
         (last p = {p}, relative change {change:e})"
    )]
    NotConverged {
        iterations: u32,
        p: f64,
        change: f64,
    },
}

/// Per-side constants of the pressure function f_K (Toro 4.6-4.8).
#[derive(Clone, Copy)]
struct Side {
    p: f64,
    /// A_K = 2 / ((g+1) rho_K)
    a: f64,
    /// B_K = (g-1)/(g+1) p_K
    b: f64,
    /// 2 c_K / (g-1)
    k: f64,
    /// c_K / g, so that p f_K'(p) = (c_K/g) (p/p_K)^z on the rarefaction branch
    d: f64,
}

impl Side {
    #[inline(always)]
    fn new(s: Primitive, c: f64, gp1: f64, mu2: f64, two_gm1: f64, inv_g: f64) -> Self {
        Self {
            p: s.p,
            a: 2.0 / (gp1 * s.rho),
            b: mu2 * s.p,
            k: two_gm1 * c,
            d: c * inv_g,
        }
    }

    /// (f_K(p), p f_K'(p)). The scaled derivative stays finite as p -> 0 and needs no second
    /// power: p f_K' = (c_K/g) q with q = (p/p_K)^z.
    #[inline(always)]
    fn eval(&self, p: f64, z: f64) -> (f64, f64) {
        if p > self.p {
            let inv = 1.0 / (p + self.b);
            let sq = (self.a * inv).sqrt();
            let dp = p - self.p;
            (dp * sq, p * sq * (1.0 - 0.5 * dp * inv))
        } else {
            // near p_K (a smooth flow's pairs) a short series in place of exp and ln
            let q = math::ratio_pow(p, self.p, z);
            (self.k * (q - 1.0), self.d * q)
        }
    }
}

/// Star pressure and contact velocity `(p*, u*)` for Godunov SPH, with tolerance [`STAR_TOL`].
///
/// `c_l`, `c_r` are the sound speeds of `l`, `r`. Vacuum-generating data
/// (2(c_l+c_r)/(g-1) <= u_r-u_l, Toro 4.40) give `p = 0` and the mean of the two vacuum-front
/// speeds. See [`star_pu_tol`] for the algorithm and the antisymmetry guarantee.
#[inline]
pub fn star_pu(l: Primitive, c_l: f64, r: Primitive, c_r: f64, gamma: f64) -> (f64, f64) {
    let s = star_pu_tol(l, c_l, r, c_r, gamma, STAR_TOL);
    (s.p, s.u)
}

/// [`star_pu`] with an explicit tolerance `tol` on the relative error of p*, at most
/// [`STAR_MAX_ITER`] iterations.
///
/// Algorithm: Toro's adaptive guess (PVRS 4.47 / two-rarefaction 4.46 / two-shock 4.48), then
/// Newton on f(p) = f_L + f_R + du (concave in p). A two-rarefaction value at or below both
/// pressures is the root itself and is returned at once (`iterations == 0`). A step that would
/// cut p by more than half or more than double it is taken in y = p^z instead: there
/// rarefaction branches are linear and shock branches convex (gamma <= 5/3), so the y-step never
/// goes below p* from the right (nor negative) and never beyond p_TR from the left. Plain Newton in p can go negative from the
/// right and crawls from far left (factor 1 - z in log p per step, slow for gamma near 1).
///
/// Stopping: Newton's error after a step of relative size s is e = R s^2 to leading order, with
/// R = p |f''| / (2 f'). On a rarefaction branch p |f_K''| / f_K' = 1 - z; on a shock branch,
/// with x = (p - p_K) / (p + B_K) in [0, 1), it is p / (p + B_K) (1 - 3x/4) / (1 - x/2); both
/// are at most 1, so R <= 1/2 for the sum, and the iteration stops once s^2 <= tol (error at
/// most about tol / 2). In a smooth flow the first guess is within ~1e-5 of the root, so one
/// step is enough, where stopping on the change (|s| < tol) always took one more.
/// p is floored at `max(p_max 2^-900, f64::MIN_POSITIVE)`. u* (Toro 4.9) uses f_K at the final
/// iterate through a first-order update from the last evaluation (error O(s^2), as p's), so
/// no extra power is evaluated.
///
/// Antisymmetry: `star_pu_tol(R', L')` with `R' = (rho_r, -u_r, p_r)`, `L' = (rho_l, -u_l, p_l)`
/// returns bitwise the same p and the negated u. Every left/right combination is a commutative
/// IEEE sum or product (`a + b == b + a` exactly), du = u_r - u_l is mirror-invariant exactly,
/// and negation is exact, so both orderings run the identical iteration. This requires the
/// caller to pass the same sound speeds and gamma, and relies on Rust not contracting to FMA.
#[inline]
pub fn star_pu_tol(l: Primitive, c_l: f64, r: Primitive, c_r: f64, gamma: f64, tol: f64) -> StarPu {
    let gm1 = gamma - 1.0;
    let two_gm1 = 2.0 / gm1;
    let du = r.u - l.u;
    // w > 0 is the pressure-positivity condition (Toro 4.40) times (g-1)/2.
    let w = (c_l + c_r) - 0.5 * gm1 * du;
    if w <= 0.0 || w.is_nan() {
        let u = 0.5 * ((l.u + two_gm1 * c_l) + (r.u - two_gm1 * c_r));
        return StarPu {
            p: 0.0,
            u,
            vacuum: true,
            iterations: 0,
            converged: true,
        };
    }
    let gp1 = gamma + 1.0;
    let inv_g = 1.0 / gamma;
    let z = 0.5 * gm1 * inv_g;
    let inv_z = 2.0 * gamma / gm1;
    let mu2 = gm1 / gp1;
    let sl = Side::new(l, c_l, gp1, mu2, two_gm1, inv_g);
    let sr = Side::new(r, c_r, gp1, mu2, two_gm1, inv_g);
    let p_min = l.p.min(r.p);
    let p_max = l.p.max(r.p);
    let p_floor = (p_max * FLOOR_REL).max(f64::MIN_POSITIVE);

    let ppv = (0.5 * (l.p + r.p) - 0.125 * du * (l.rho + r.rho) * (c_l + c_r)).max(0.0);
    let mut p = if p_max < 2.0 * p_min && ppv >= p_min && ppv <= p_max {
        ppv
    } else if ppv < p_min {
        // Toro 4.46 with p_lo^-z factored out, so that both powers are of ratios near 1 in a
        // smooth flow (math::ratio_pow's series); ordered by pressure, not by side, for the
        // mirror symmetry (at p_l = p_r the inner power is exactly 1 and the sum commutes)
        let left_lo = l.p <= r.p;
        let ((p_lo, c_lo, s_lo), (p_hi, c_hi, s_hi)) = if left_lo {
            ((l.p, c_l, &sl), (r.p, c_r, &sr))
        } else {
            ((r.p, c_r, &sr), (l.p, c_l, &sl))
        };
        let ratio = math::ratio_pow(p_lo, p_hi, z);
        let den = c_lo + c_hi * ratio;
        let p_tr = p_lo * math::ratio_pow(w, den, inv_z);
        if p_tr <= p_min && p_tr >= p_floor {
            // Two rarefactions: 4.46 is the root itself, with (p*/p_lo)^z = w / den and
            // (p*/p_hi)^z that times the ratio, so no iteration and no further power.
            let q_lo = w / den;
            let (f_lo, f_hi) = (s_lo.k * (q_lo - 1.0), s_hi.k * (q_lo * ratio - 1.0));
            let (fl, fr) = if left_lo { (f_lo, f_hi) } else { (f_hi, f_lo) };
            return StarPu {
                p: p_tr,
                u: 0.5 * (l.u + r.u) + 0.5 * (fr - fl),
                vacuum: false,
                iterations: 0,
                converged: true,
            };
        }
        p_tr
    } else {
        let gl = (sl.a / (ppv + sl.b)).sqrt();
        let gr = (sr.a / (ppv + sr.b)).sqrt();
        (gl * l.p + gr * r.p - du) / (gl + gr)
    };
    p = p.max(p_floor);

    let mut it = 0;
    loop {
        it += 1;
        let (fl, dl) = sl.eval(p, z);
        let (fr, dr) = sr.eval(p, z);
        let f = fl + fr + du;
        // Relative Newton step; dl + dr > 0 for all p > 0.
        let step = -f / (dl + dr);
        let p_new = if (-0.5..=1.0).contains(&step) {
            p + p * step
        } else {
            p * math::powf((1.0 + z * step).max(0.0), inv_z)
        }
        .max(p_floor);
        // Newton's relative error after a relative step s is R s^2, R = p |f''| / (2 f') at
        // the root; R <= 1/2 on both branches (see the doc comment), so s^2 <= tol leaves at
        // most about tol / 2. A p held at the floor has converged too.
        let converged = step * step <= tol || p_new == p;
        if converged || it >= STAR_MAX_ITER {
            let rel = (p_new - p) / p;
            let u = 0.5 * (l.u + r.u) + 0.5 * ((fr + dr * rel) - (fl + dl * rel));
            return StarPu {
                p: p_new,
                u,
                vacuum: false,
                iterations: it,
                converged,
            };
        }
        p = p_new;
    }
}

/// A wave of the left or right family.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Wave {
    Shock {
        speed: f64,
    },
    /// `head`: edge next to the undisturbed state; `tail`: edge next to the star region, or the
    /// vacuum front (then the gas velocity there equals `tail`).
    Rarefaction {
        head: f64,
        tail: f64,
    },
    /// This side of the initial data is vacuum.
    Absent,
}

/// What separates the left and right waves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Middle {
    Contact {
        speed: f64,
    },
    /// Vacuum for `left < s < right`; an edge is infinite when that initial side is vacuum.
    Vacuum {
        left: f64,
        right: f64,
    },
}

/// Wave pattern of a Riemann problem, as speeds s = (x - x0)/t.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Waves {
    pub left: Wave,
    pub middle: Middle,
    pub right: Wave,
}

impl Waves {
    /// Slowest and fastest speeds of the disturbed region: outside it the solution equals the
    /// initial data.
    pub fn extent(&self) -> (f64, f64) {
        let lo = match (self.left, self.middle) {
            (Wave::Shock { speed }, _) => speed,
            (Wave::Rarefaction { head, .. }, _) => head,
            (Wave::Absent, Middle::Vacuum { right, .. }) => right,
            (Wave::Absent, Middle::Contact { speed }) => speed,
        };
        let hi = match (self.right, self.middle) {
            (Wave::Shock { speed }, _) => speed,
            (Wave::Rarefaction { head, .. }, _) => head,
            (Wave::Absent, Middle::Vacuum { left, .. }) => left,
            (Wave::Absent, Middle::Contact { speed }) => speed,
        };
        (lo, hi)
    }
}

/// Exact solution of a 1D ideal-gas Riemann problem.
#[derive(Clone, Copy, Debug)]
pub struct ExactRiemann {
    pub left: Primitive,
    pub right: Primitive,
    pub gamma: f64,
    pub star: Star,
}

fn check_state(side: &'static str, s: Primitive) -> Result<bool, RiemannError> {
    let finite = s.rho.is_finite() && s.u.is_finite() && s.p.is_finite();
    if finite && s.is_vacuum() {
        Ok(true)
    } else if finite && s.rho > 0.0 && s.p > 0.0 {
        Ok(false)
    } else {
        Err(RiemannError::InvalidState {
            side,
            rho: s.rho,
            u: s.u,
            p: s.p,
        })
    }
}

/// Reference star solution: Newton in y = p^z from the two-rarefaction root, safeguarded by a
/// bisection bracket. Rarefaction branches are linear in y (f_K = k_K (y/y_K - 1)) and shock
/// branches convex (gamma <= 5/3), so the iteration decreases monotonically to the root.
/// Returns (p*, u*, rho*_L, rho*_R, iterations).
fn reference_star(
    l: Primitive,
    c_l: f64,
    r: Primitive,
    c_r: f64,
    g: f64,
) -> Result<(f64, f64, f64, f64, u32), RiemannError> {
    let gm1 = g - 1.0;
    let z = gm1 / (2.0 * g);
    let n = 1.0 / z;
    let mu2 = gm1 / (g + 1.0);
    let du = r.u - l.u;
    let yl = math::powf(l.p, z);
    let yr = math::powf(r.p, z);
    let side = |y: f64, s: Primitive, c: f64, ys: f64| -> (f64, f64) {
        // (f_K, df_K/dy)
        if y > ys {
            let p = math::powf(y, n);
            let a = 2.0 / ((g + 1.0) * s.rho);
            let b = mu2 * s.p;
            let sq = (a / (p + b)).sqrt();
            let df_dp = sq * (1.0 - (p - s.p) / (2.0 * (b + p)));
            ((p - s.p) * sq, df_dp * n * p / y)
        } else {
            let k = 2.0 * c / gm1;
            (k * (y / ys - 1.0), k / ys)
        }
    };
    let w = c_l + c_r - 0.5 * gm1 * du;
    let mut y = w / (c_l / yl + c_r / yr);
    let (mut lo, mut hi) = (0.0_f64, f64::INFINITY);
    let mut change = f64::INFINITY;
    let mut done = None;
    for it in 1..=REF_MAX_ITER {
        let (fl, dl) = side(y, l, c_l, yl);
        let (fr, dr) = side(y, r, c_r, yr);
        let f = fl + fr + du;
        if f == 0.0 {
            done = Some((y, it));
            break;
        }
        if f > 0.0 {
            hi = y;
        } else {
            lo = y;
        }
        let mut y_new = y - f / (dl + dr);
        if !(y_new >= lo && y_new <= hi) {
            y_new = if hi.is_finite() {
                0.5 * (lo + hi)
            } else {
                2.0 * y
            };
        }
        let prev = change;
        change = (y_new - y).abs() / y;
        y = y_new;
        // Stop at 1e-15, or once Newton stalls at the round-off level of f.
        let stalled = change < 1e-10 && change >= prev;
        if change <= 1e-15 || stalled || (hi.is_finite() && hi - lo <= 1e-15 * hi) {
            done = Some((y, it));
            break;
        }
    }
    let Some((y, it)) = done else {
        return Err(RiemannError::NotConverged {
            iterations: REF_MAX_ITER,
            p: math::powf(y, n),
            change,
        });
    };
    let p = math::powf(y, n);
    let (fl, _) = side(y, l, c_l, yl);
    let (fr, _) = side(y, r, c_r, yr);
    let u = 0.5 * (l.u + r.u) + 0.5 * (fr - fl);
    let rho_star = |s: Primitive, ys: f64| {
        if y > ys {
            let x = p / s.p;
            s.rho * (x + mu2) / (mu2 * x + 1.0)
        } else {
            // (p/p_K)^(1/g) = (y/y_K)^(2/(g-1))
            s.rho * math::powf(y / ys, 2.0 / gm1)
        }
    };
    Ok((p, u, rho_star(l, yl), rho_star(r, yr), it))
}

impl ExactRiemann {
    /// Solves the Riemann problem. A side may be vacuum (`rho = p = 0`), not both.
    pub fn new(left: Primitive, right: Primitive, gamma: f64) -> Result<Self, RiemannError> {
        if !(gamma.is_finite() && gamma > 1.0) {
            return Err(RiemannError::InvalidGamma(gamma));
        }
        let lv = check_state("left", left)?;
        let rv = check_state("right", right)?;
        let two_gm1 = 2.0 / (gamma - 1.0);
        let c_l = left.sound_speed(gamma);
        let c_r = right.sound_speed(gamma);
        let vac = |u| Star {
            p: 0.0,
            u,
            rho_l: 0.0,
            rho_r: 0.0,
            vacuum: true,
            iterations: 0,
        };
        let star = match (lv, rv) {
            (true, true) => return Err(RiemannError::BothVacuum),
            (false, true) => vac(left.u + two_gm1 * c_l),
            (true, false) => vac(right.u - two_gm1 * c_r),
            (false, false) => {
                // same test as star_pu, so both agree on which data generate vacuum
                if (c_l + c_r) - 0.5 * (gamma - 1.0) * (right.u - left.u) <= 0.0 {
                    vac(0.5 * ((left.u + two_gm1 * c_l) + (right.u - two_gm1 * c_r)))
                } else {
                    let (p, u, rho_l, rho_r, iterations) =
                        reference_star(left, c_l, right, c_r, gamma)?;
                    Star {
                        p,
                        u,
                        rho_l,
                        rho_r,
                        vacuum: false,
                        iterations,
                    }
                }
            }
        };
        Ok(Self {
            left,
            right,
            gamma,
            star,
        })
    }

    /// Wave speeds (Toro 4.52, 4.54-4.55 and mirrors; vacuum fronts u_L + 2c_L/(g-1),
    /// u_R - 2c_R/(g-1)).
    pub fn waves(&self) -> Waves {
        let g = self.gamma;
        let st = self.star;
        let (l, r) = (self.left, self.right);
        let two_gm1 = 2.0 / (g - 1.0);
        let (c_l, c_r) = (l.sound_speed(g), r.sound_speed(g));
        let fan_l = |tail| Wave::Rarefaction {
            head: l.u - c_l,
            tail,
        };
        let fan_r = |tail| Wave::Rarefaction {
            head: r.u + c_r,
            tail,
        };
        if st.vacuum {
            let left = if l.is_vacuum() {
                Wave::Absent
            } else {
                fan_l(l.u + two_gm1 * c_l)
            };
            let right = if r.is_vacuum() {
                Wave::Absent
            } else {
                fan_r(r.u - two_gm1 * c_r)
            };
            let edge = |w: Wave, inf: f64| match w {
                Wave::Rarefaction { tail, .. } => tail,
                _ => inf,
            };
            let middle = Middle::Vacuum {
                left: edge(left, f64::NEG_INFINITY),
                right: edge(right, f64::INFINITY),
            };
            return Waves {
                left,
                middle,
                right,
            };
        }
        let left = left_wave(l, c_l, st.p, st.u, g);
        let right = match left_wave(r.mirrored(), c_r, st.p, -st.u, g) {
            Wave::Shock { speed } => Wave::Shock { speed: -speed },
            Wave::Rarefaction { head, tail } => Wave::Rarefaction {
                head: -head,
                tail: -tail,
            },
            Wave::Absent => Wave::Absent,
        };
        Waves {
            left,
            middle: Middle::Contact { speed: st.u },
            right,
        }
    }

    /// The self-similar solution at s = (x - x0)/t (Toro §4.5, §4.6). In vacuum it returns
    /// `rho = p = 0` and `u = s`, which makes u continuous at the vacuum fronts.
    pub fn sample(&self, s: f64) -> Primitive {
        let g = self.gamma;
        let st = self.star;
        let (l, r) = (self.left, self.right);
        let (c_l, c_r) = (l.sound_speed(g), r.sound_speed(g));
        if st.vacuum {
            let two_gm1 = 2.0 / (g - 1.0);
            let front_l = if l.is_vacuum() {
                f64::NEG_INFINITY
            } else {
                l.u + two_gm1 * c_l
            };
            let front_r = if r.is_vacuum() {
                f64::INFINITY
            } else {
                r.u - two_gm1 * c_r
            };
            return if s <= front_l {
                sample_vacuum_fan(l, c_l, front_l, s, g)
            } else if s >= front_r {
                sample_vacuum_fan(r.mirrored(), c_r, -front_r, -s, g).mirrored()
            } else {
                Primitive::new(0.0, s, 0.0)
            };
        }
        if s <= st.u {
            sample_left(l, c_l, st.p, st.u, st.rho_l, s, g)
        } else {
            sample_left(r.mirrored(), c_r, st.p, -st.u, st.rho_r, -s, g).mirrored()
        }
    }

    /// The solution at position `x` and time `t` for a discontinuity at `x0`
    /// (the initial data for `t <= 0`).
    pub fn sample_xt(&self, x: f64, x0: f64, t: f64) -> Primitive {
        if t > 0.0 {
            self.sample((x - x0) / t)
        } else if x < x0 {
            self.left
        } else {
            self.right
        }
    }
}

/// Left-family wave for non-vacuum star data; the right family is obtained by mirroring.
fn left_wave(k: Primitive, c: f64, p_star: f64, u_star: f64, g: f64) -> Wave {
    if p_star > k.p {
        let speed =
            k.u - c * ((g + 1.0) / (2.0 * g) * (p_star / k.p) + (g - 1.0) / (2.0 * g)).sqrt();
        Wave::Shock { speed }
    } else {
        let c_star = c * math::powf(p_star / k.p, (g - 1.0) / (2.0 * g));
        Wave::Rarefaction {
            head: k.u - c,
            tail: u_star - c_star,
        }
    }
}

/// Left side (s <= u*) of a non-vacuum solution.
fn sample_left(
    k: Primitive,
    c: f64,
    p_star: f64,
    u_star: f64,
    rho_star: f64,
    s: f64,
    g: f64,
) -> Primitive {
    let star = Primitive::new(rho_star, u_star, p_star);
    match left_wave(k, c, p_star, u_star, g) {
        Wave::Shock { speed } => {
            if s <= speed {
                k
            } else {
                star
            }
        }
        Wave::Rarefaction { head, tail } => {
            if s <= head {
                k
            } else if s >= tail {
                star
            } else if p_star > 0.0 && rho_star > 0.0 {
                fan(star, (g * p_star / rho_star).sqrt(), tail, s, g)
            } else {
                // star state underflowed: anchor at the undisturbed state instead
                fan_from_front(k, c, s, g)
            }
        }
        Wave::Absent => k,
    }
}

/// Left rarefaction into vacuum (front at `front`, s <= front).
fn sample_vacuum_fan(k: Primitive, c: f64, front: f64, s: f64, g: f64) -> Primitive {
    let head = k.u - c;
    if s <= head {
        k
    } else if s >= front {
        Primitive::new(0.0, s, 0.0)
    } else {
        fan_from_front(k, c, s, g)
    }
}

/// Inside a left fan (Toro 4.56), anchored at the tail state `a` (sound speed `c_a`, at speed
/// `tail`): c and u are linear in s, so writing them relative to the tail avoids cancellation
/// when the tail is near vacuum and makes the fan exactly continuous at the tail.
fn fan(a: Primitive, c_a: f64, tail: f64, s: f64, g: f64) -> Primitive {
    let c = c_a + (g - 1.0) / (g + 1.0) * (tail - s);
    let u = a.u + 2.0 / (g + 1.0) * (s - tail);
    isentrope(a, c_a, c, u, g)
}

/// Inside a left fan, Toro 4.56 written relative to the vacuum front
/// c = (g-1)/(g+1) (u_K + 2 c_K/(g-1) - s), exact at the front and precise near it.
fn fan_from_front(k: Primitive, c_k: f64, s: f64, g: f64) -> Primitive {
    let front = k.u + 2.0 / (g - 1.0) * c_k;
    let c = ((g - 1.0) / (g + 1.0) * (front - s)).max(0.0);
    let u = 2.0 / (g + 1.0) * (c_k + 0.5 * (g - 1.0) * k.u + s);
    isentrope(k, c_k, c, u, g)
}

/// State with sound speed `c` and velocity `u` on the isentrope through `a`.
fn isentrope(a: Primitive, c_a: f64, c: f64, u: f64, g: f64) -> Primitive {
    let x = c / c_a;
    let wr = math::powf(x, 2.0 / (g - 1.0));
    Primitive::new(a.rho * wr, u, a.p * wr * x * x)
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    const G: f64 = 1.4;

    fn solve(l: (f64, f64, f64), r: (f64, f64, f64), g: f64) -> ExactRiemann {
        ExactRiemann::new(
            Primitive::new(l.0, l.1, l.2),
            Primitive::new(r.0, r.1, r.2),
            g,
        )
        .unwrap()
    }

    fn fast(e: &ExactRiemann) -> StarPu {
        let g = e.gamma;
        star_pu_tol(
            e.left,
            e.left.sound_speed(g),
            e.right,
            e.right.sound_speed(g),
            g,
            STAR_TOL,
        )
    }

    /// |v - printed| <= half a unit in the last printed digit ("1.23", "8.32302e-5").
    #[track_caller]
    fn assert_printed(what: &str, v: f64, printed: &str) {
        let (mant, exp) = match printed.split_once('e') {
            Some((m, e)) => (m, e.parse::<i32>().unwrap()),
            None => (printed, 0),
        };
        let decimals = mant.split_once('.').map_or(0, |(_, d)| d.len()) as i32;
        let tol = 0.5 * 10f64.powi(exp - decimals) * (1.0 + 1e-9);
        let want: f64 = printed.parse().unwrap();
        assert!(
            (v - want).abs() <= tol,
            "{what}: got {v:.12e}, printed {printed} (tol {tol:e})"
        );
    }

    #[track_caller]
    fn assert_rel(what: &str, v: f64, want: f64, tol: f64) {
        assert!(
            (v - want).abs() <= tol * want.abs(),
            "{what}: got {v:.12e}, want {want:.12e}, rel err {:e} > {tol:e}",
            ((v - want) / want).abs()
        );
    }

    fn speeds(w: Wave) -> (f64, f64) {
        match w {
            Wave::Shock { speed } => (speed, speed),
            Wave::Rarefaction { head, tail } => (head, tail),
            Wave::Absent => panic!("absent wave"),
        }
    }

    fn is_shock(w: Wave) -> bool {
        matches!(w, Wave::Shock { .. })
    }

    fn contact(w: &Waves) -> f64 {
        match w.middle {
            Middle::Contact { speed } => speed,
            Middle::Vacuum { .. } => panic!("vacuum"),
        }
    }

    type Case = ((f64, f64, f64), (f64, f64, f64), [&'static str; 4]);
    const TORO: [Case; 5] = [
        (
            (1.0, 0.0, 1.0),
            (0.125, 0.0, 0.1),
            ["0.30313", "0.92745", "0.42632", "0.26557"],
        ),
        (
            (1.0, -2.0, 0.4),
            (1.0, 2.0, 0.4),
            ["0.00189", "0.0", "0.02185", "0.02185"],
        ),
        (
            (1.0, 0.0, 1000.0),
            (1.0, 0.0, 0.01),
            ["460.894", "19.5975", "0.57506", "5.99924"],
        ),
        (
            (1.0, 0.0, 0.01),
            (1.0, 0.0, 100.0),
            ["46.0950", "-6.19633", "5.99242", "0.57511"],
        ),
        (
            (5.99924, 19.5975, 460.894),
            (5.99242, -6.19633, 46.0950),
            ["1691.64", "8.68975", "14.2823", "31.0426"],
        ),
    ];

    #[test]
    fn toro_tests_1_to_4_star_values_to_printed_digits() {
        for (i, (l, r, want)) in TORO.iter().take(4).enumerate() {
            let e = solve(*l, *r, G);
            let s = e.star;
            assert!(!s.vacuum);
            let t = format!("Toro test {}", i + 1);
            assert_printed(&format!("{t} p*"), s.p, want[0]);
            assert_printed(&format!("{t} u*"), s.u, want[1]);
            assert_printed(&format!("{t} rho*L"), s.rho_l, want[2]);
            assert_printed(&format!("{t} rho*R"), s.rho_r, want[3]);
            let f = fast(&e);
            assert_printed(&format!("{t} star_pu p*"), f.p, want[0]);
            assert_printed(&format!("{t} star_pu u*"), f.u, want[1]);
        }
    }

    #[test]
    fn toro_test_5_from_rounded_inputs() {
        let (l, r, want) = TORO[4];
        let e = solve(l, r, G);
        for (v, w) in [e.star.p, e.star.u, e.star.rho_l, e.star.rho_r]
            .into_iter()
            .zip(want)
        {
            assert_rel("test 5", v, w.parse().unwrap(), 2e-5);
        }
        // the rounded inputs give these values to the printed digits
        assert_printed("test 5 p*", e.star.p, "1691.65");
        assert_printed("test 5 u*", e.star.u, "8.68977");
        let f = fast(&e);
        assert_rel("test 5 star_pu p", f.p, e.star.p, 1e-13);
    }

    #[test]
    fn toro_wave_speeds() {
        let w = solve(TORO[0].0, TORO[0].1, G).waves();
        let (h, t) = speeds(w.left);
        assert_printed("T1 head", h, "-1.183216");
        assert_printed("T1 tail", t, "-0.070273");
        assert!(is_shock(w.right));
        assert_printed("T1 shock", speeds(w.right).0, "1.752156");

        let w = solve(TORO[1].0, TORO[1].1, G).waves();
        let ((hl, tl), (hr, tr)) = (speeds(w.left), speeds(w.right));
        assert_printed("T2 left head", hl, "-2.748331");
        assert_printed("T2 left tail", tl, "-0.348331");
        assert_printed("T2 right head", hr, "2.748331");
        assert_printed("T2 right tail", tr, "0.348331");

        let w = solve(TORO[2].0, TORO[2].1, G).waves();
        let (h, t) = speeds(w.left);
        assert_printed("T3 head", h, "-37.4166");
        assert_printed("T3 tail", t, "-13.8996");
        assert_printed("T3 shock", speeds(w.right).0, "23.5175");

        let w = solve(TORO[3].0, TORO[3].1, G).waves();
        assert!(is_shock(w.left));
        assert_printed("T4 shock", speeds(w.left).0, "-7.4375");
        let (h, t) = speeds(w.right);
        assert_printed("T4 tail", t, "4.3966");
        assert_printed("T4 head", h, "11.8322");

        let w = solve(TORO[4].0, TORO[4].1, G).waves();
        assert!(is_shock(w.left) && is_shock(w.right));
        assert_rel("T5 left shock", speeds(w.left).0, 0.789594, 2e-5);
        assert_rel("T5 right shock", speeds(w.right).0, 12.250778, 2e-5);
    }

    #[test]
    fn sod_wave_positions_at_t_0_2() {
        let e = solve((1.0, 0.0, 1.0), (0.125, 0.0, 0.1), G);
        let w = e.waves();
        let x = |s: f64| 0.5 + 0.2 * s;
        let (h, t) = speeds(w.left);
        assert_printed("head", x(h), "0.26336");
        assert_printed("tail", x(t), "0.48595");
        assert_printed("contact", x(contact(&w)), "0.68549");
        assert_printed("shock", x(speeds(w.right).0), "0.85043");
        // the sampled profile switches state at those positions
        let at = |x: f64| e.sample_xt(x, 0.5, 0.2);
        assert_eq!(at(0.2633), e.left);
        assert!(at(0.2635).rho < 1.0);
        assert_eq!(at(0.4860).rho, e.star.rho_l);
        assert_eq!(at(0.6854).rho, e.star.rho_l);
        assert_eq!(at(0.6856).rho, e.star.rho_r);
        assert_eq!(at(0.8504).rho, e.star.rho_r);
        assert_eq!(at(0.8505), e.right);
    }

    #[test]
    fn hk89_sod() {
        let e = solve((1.0, 0.0, 1.0), (0.25, 0.0, 0.1795), G);
        assert_printed("p*", e.star.p, "0.429346");
        assert_printed("u*", e.star.u, "0.673103");
        assert_printed("rho*L", e.star.rho_l, "0.546663");
        assert_printed("rho*R", e.star.rho_r, "0.457328");
        let w = e.waves();
        let (h, t) = speeds(w.left);
        assert_printed("head", h, "-1.183216");
        assert_printed("tail", t, "-0.375493");
        assert_printed("shock", speeds(w.right).0, "1.484743");
        let (p, u) = star_pu(
            e.left,
            1.4f64.sqrt(),
            e.right,
            (1.4f64 * 0.1795 / 0.25).sqrt(),
            G,
        );
        assert_printed("star_pu p*", p, "0.429346");
        assert_printed("star_pu u*", u, "0.673103");
    }

    #[test]
    fn gamma_five_thirds_reference_values() {
        let g = 5.0 / 3.0;
        let cases = [
            (
                (1.0, 0.0, 1.0),
                (0.125, 0.0, 0.1),
                ["0.293945", "0.841195", "0.479689", "0.229806"],
            ),
            (
                (1.0, -2.0, 0.4),
                (1.0, 2.0, 0.4),
                ["8.32302e-5", "0", "0.0061792", "0.0061792"],
            ),
            (
                (1.0, 0.0, 1.0),
                (0.25, 0.0, 0.1795),
                ["0.421735", "0.614215", "0.595695", "0.409402"],
            ),
        ];
        for (l, r, want) in cases {
            let s = solve(l, r, g).star;
            assert_printed("p*", s.p, want[0]);
            assert_printed("u*", s.u, want[1]);
            assert_printed("rho*L", s.rho_l, want[2]);
            assert_printed("rho*R", s.rho_r, want[3]);
        }
    }

    #[test]
    fn problem_123() {
        let e = solve((1.0, -2.0, 0.4), (1.0, 2.0, 0.4), G);
        let s = e.star;
        assert_printed("p*", s.p, "0.00189387");
        assert_printed("rho*L", s.rho_l, "0.0218521");
        assert_printed("rho*R", s.rho_r, "0.0218521");
        assert_eq!(s.rho_l, s.rho_r);
        assert!(s.u.abs() < 1e-15);
        let f = fast(&e);
        assert_rel("star_pu p", f.p, s.p, 1e-14);
        assert!(f.u.abs() < 1e-15);

        // analytic: symmetric rarefactions, p* = p (1 - du/du_crit)^(2g/(g-1))
        let c = (G * 0.4f64).sqrt();
        let p_exact = 0.4 * math::powf(1.0 - 4.0 / (4.0 * c / (G - 1.0)), 2.0 * G / (G - 1.0));
        assert_rel("analytic p*", s.p, p_exact, 1e-14);

        // centre: internal energy equals the star value
        let mid = e.sample(0.0);
        let e_mid = mid.p / ((G - 1.0) * mid.rho);
        let e_star = s.p / ((G - 1.0) * s.rho_l);
        assert_eq!(e_mid, e_star);
        assert_rel("e(0) vs table", e_mid, 0.00189387 / (0.4 * 0.0218521), 1e-5);
        // and equals c*^2/(g(g-1)) with c* = c (1 - du/du_crit)
        let c_star = c * (1.0 - 4.0 * (G - 1.0) / (4.0 * c));
        assert_rel(
            "e* analytic",
            e_mid,
            c_star * c_star / (G * (G - 1.0)),
            1e-13,
        );

        // positions at t = 0.15
        let w = e.waves();
        let x = |s: f64| 0.5 + 0.15 * s;
        let ((hl, tl), (hr, tr)) = (speeds(w.left), speeds(w.right));
        // physics.md prints 0.0877 for 0.087750 (truncated); allow one unit of the 4th decimal
        assert!((x(hl) - 0.0877).abs() < 1e-4);
        assert_printed("x head L", x(hl), "0.08775");
        assert_printed("x tail L", x(tl), "0.4478");
        assert_printed("x tail R", x(tr), "0.5522");
        assert!((x(hr) - 0.9123).abs() < 1e-4); // 0.912250 exactly, see above
        assert_printed("x head R", x(hr), "0.91225");

        // the fan is continuous at head and tail and matches Toro 4.56 inside
        for edge in [hl, tl, tr, hr] {
            let d = 1e-12 * edge.abs();
            let (a, b) = (e.sample(edge - d), e.sample(edge + d));
            for (qa, qb, scale) in [(a.rho, b.rho, 1.0), (a.u, b.u, 2.0), (a.p, b.p, 0.4)] {
                assert!(
                    (qa - qb).abs() < 1e-10 * scale,
                    "jump at {edge}: {qa} vs {qb}"
                );
            }
        }
        for k in 1..10 {
            let sv = hl + (tl - hl) * k as f64 / 10.0;
            let got = e.sample(sv);
            let cc = 2.0 / (G + 1.0) * (c + 0.5 * (G - 1.0) * (-2.0 - sv));
            let uu = 2.0 / (G + 1.0) * (c + 0.5 * (G - 1.0) * -2.0 + sv);
            assert_rel(
                "fan rho",
                got.rho,
                math::powf(cc / c, 2.0 / (G - 1.0)),
                1e-13,
            );
            assert_rel(
                "fan p",
                got.p,
                0.4 * math::powf(cc / c, 2.0 * G / (G - 1.0)),
                1e-13,
            );
            assert_rel("fan u", got.u, uu, 1e-13);
            assert!(
                (got.u - got.sound_speed(G) - sv).abs() < 1e-14,
                "u - c != s"
            );
        }
    }

    #[test]
    fn near_vacuum_symmetric_rarefactions_full_precision() {
        let c = (G * 0.4f64).sqrt();
        let crit = 4.0 * c / (G - 1.0);
        for frac in [0.99, 0.999, 0.9999] {
            let uu = 0.5 * frac * crit;
            let e = solve((1.0, -uu, 0.4), (1.0, uu, 0.4), G);
            let q = 1.0 - 2.0 * uu / crit;
            let p_exact = 0.4 * math::powf(q, 2.0 * G / (G - 1.0));
            // cancellation in 1 - du/du_crit is inherent: allow eps/(1-frac) * exponent
            let tol = 1e-14 / (1.0 - frac);
            assert_rel("p*", e.star.p, p_exact, tol);
            assert_rel("rho*", e.star.rho_l, math::powf(q, 2.0 / (G - 1.0)), tol);
            let f = fast(&e);
            assert!(f.converged && !f.vacuum);
            assert_rel("star_pu p*", f.p, p_exact, tol);
            let mid = e.sample(0.0);
            let e_mid = mid.p / ((G - 1.0) * mid.rho);
            assert_rel("e(0)", e_mid, (c * q).powi(2) / (G * (G - 1.0)), tol);
        }
    }

    #[test]
    fn vacuum_generation() {
        let l = Primitive::new(1.0, -5.0, 0.4);
        let r = Primitive::new(1.0, 5.0, 0.4);
        let c = l.sound_speed(G);
        let s = star_pu_tol(l, c, r, c, G, STAR_TOL);
        assert!(s.vacuum);
        assert_eq!(s.p, 0.0);
        assert_eq!(s.u, 0.0);
        let (p, u) = star_pu(l, c, r, c, G);
        assert_eq!((p, u), (0.0, 0.0));

        // asymmetric: u* is the mean of the front speeds
        let r2 = Primitive::new(0.5, 7.0, 0.1);
        let c2 = r2.sound_speed(G);
        let (p, u) = star_pu(l, c, r2, c2, G);
        let fronts = (-5.0 + 5.0 * c, 7.0 - 5.0 * c2);
        assert_eq!(p, 0.0);
        assert_rel("u mean", u, 0.5 * (fronts.0 + fronts.1), 1e-15);

        let e = ExactRiemann::new(l, r, G).unwrap();
        assert!(e.star.vacuum);
        let front = -5.0 + 2.0 * c / (G - 1.0);
        let Middle::Vacuum { left, right } = e.waves().middle else {
            panic!("no vacuum")
        };
        assert_rel("left front", left, front, 1e-15);
        assert_rel("right front", right, -front, 1e-15);
        let mid = e.sample(0.0);
        assert_eq!((mid.rho, mid.p), (0.0, 0.0));
        for i in 0..=2000 {
            let sv = -10.0 + 0.01 * i as f64;
            let q = e.sample(sv);
            assert!(
                q.rho.is_finite() && q.u.is_finite() && q.p.is_finite(),
                "NaN at {sv}"
            );
            assert!(q.rho >= 0.0 && q.p >= 0.0);
            if sv.abs() < front.abs() {
                assert_eq!((q.rho, q.p), (0.0, 0.0));
            }
        }
        // density vanishes continuously at the front, like (front - s)^(2/(g-1))
        let near = e.sample(front - 1e-3);
        let cc = (G - 1.0) / (G + 1.0) * 1e-3;
        assert_rel(
            "rho near front",
            near.rho,
            math::powf(cc / c, 2.0 / (G - 1.0)),
            1e-9,
        );
    }

    #[test]
    fn vacuum_right_and_left_states() {
        let l = Primitive::new(1.0, 0.3, 1.0);
        let vac = Primitive::new(0.0, 0.0, 0.0);
        let c = l.sound_speed(G);
        let front = 0.3 + 2.0 * c / (G - 1.0);
        assert_printed("front", front - 0.3, "5.91608");
        let e = ExactRiemann::new(l, vac, G).unwrap();
        assert!(e.star.vacuum);
        assert_eq!(e.star.u, front);
        let w = e.waves();
        assert_eq!(
            w.left,
            Wave::Rarefaction {
                head: 0.3 - c,
                tail: front
            }
        );
        assert_eq!(w.right, Wave::Absent);
        assert_eq!(w.extent(), (0.3 - c, front));
        // a centred left fan carries u - c = s; at s = u_L, c = 2 c_L/(g+1)
        for k in 1..20 {
            let sv = 0.3 - c + (front - 0.3 + c) * k as f64 / 20.0;
            let q = e.sample(sv);
            assert!(
                (q.u - q.sound_speed(G) - sv).abs() < 1e-14,
                "u - c != s at {sv}"
            );
            // isentropic: p/rho^g unchanged
            assert_rel("entropy", q.p / math::powf(q.rho, G), 1.0, 1e-12);
        }
        assert_rel(
            "c at s = u_L",
            e.sample(0.3).sound_speed(G),
            2.0 / (G + 1.0) * c,
            1e-14,
        );
        assert!(e.sample(front - 1e-9).rho > 0.0);
        assert_eq!(e.sample(front + 1e-9).rho, 0.0);
        assert_eq!(e.sample(-10.0), l);

        // mirrored problem: vacuum on the left
        let m = ExactRiemann::new(vac, l.mirrored(), G).unwrap();
        assert_eq!(m.star.u, -front);
        assert_eq!(m.waves().left, Wave::Absent);
        for i in 0..200 {
            let sv = -8.0 + 0.08 * i as f64;
            let (a, b) = (e.sample(sv), m.sample(-sv));
            assert_eq!(a, b.mirrored(), "mirror at {sv}");
        }
    }

    #[test]
    fn mirror_symmetry_bitwise() {
        let states = [
            ((1.0, 0.0, 1.0), (0.125, 0.0, 0.1)),
            ((1.0, -2.0, 0.4), (1.0, 2.0, 0.4)),
            ((1.0, 0.0, 1000.0), (1.0, 0.0, 0.01)),
            ((5.99924, 19.5975, 460.894), (5.99242, -6.19633, 46.0950)),
            ((0.3, 1.7, 2.0), (2.1, -0.4, 2.05)),
            ((1.0, 0.1, 1.0), (1.0, 0.1, 1.0)),
            ((1e-3, 30.0, 1e-4), (10.0, -20.0, 1e4)),
        ];
        let mut rng = Lcg(7);
        let mut all: Vec<_> = states
            .iter()
            .map(|&(a, b)| (Primitive::new(a.0, a.1, a.2), Primitive::new(b.0, b.1, b.2)))
            .collect();
        for _ in 0..500 {
            all.push((rng.state(1e4, 50.0), rng.state(1e4, 50.0)));
        }
        for g in [1.4, 5.0 / 3.0, 1.1] {
            for &(l, r) in &all {
                let (cl, cr) = (l.sound_speed(g), r.sound_speed(g));
                let a = star_pu_tol(l, cl, r, cr, g, STAR_TOL);
                let b = star_pu_tol(r.mirrored(), cr, l.mirrored(), cl, g, STAR_TOL);
                assert_eq!(a.p.to_bits(), b.p.to_bits(), "{l:?} {r:?}");
                assert_eq!(a.u, -b.u, "{l:?} {r:?}");
                assert_eq!(a.iterations, b.iterations);
            }
        }
        // the exact solution is mirror-symmetric too
        for &(l, r) in all.iter().take(7) {
            let e = ExactRiemann::new(l, r, G).unwrap();
            let m = ExactRiemann::new(r.mirrored(), l.mirrored(), G).unwrap();
            assert_rel("mirror p*", m.star.p, e.star.p, 1e-14);
            let (lo, hi) = e.waves().extent();
            for k in 0..=100 {
                let sv = lo - 1.0 + (hi - lo + 2.0) * k as f64 / 100.0;
                let (a, b) = (e.sample(sv), m.sample(-sv).mirrored());
                for (x, y) in [(a.rho, b.rho), (a.u, b.u), (a.p, b.p)] {
                    assert!(
                        (x - y).abs() <= 1e-12 * (x.abs() + y.abs()) + 1e-300,
                        "{a:?} {b:?}"
                    );
                }
            }
        }
    }

    /// Gauss-Legendre 5 points on [-1, 1] (exact to degree 9; the gamma = 1.4 fan is polynomial
    /// of degree <= 7 in s).
    const GL5: [(f64, f64); 5] = [
        (-0.906_179_845_938_664, 0.236_926_885_056_189_1),
        (-0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
        (0.0, 0.568_888_888_888_888_9),
        (0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
        (0.906_179_845_938_664, 0.236_926_885_056_189_1),
    ];

    fn conserved(w: Primitive, g: f64) -> [f64; 3] {
        [
            w.rho,
            w.rho * w.u,
            0.5 * w.rho * w.u * w.u + w.p / (g - 1.0),
        ]
    }

    fn flux(w: Primitive, g: f64) -> [f64; 3] {
        let e = conserved(w, g)[2];
        [w.rho * w.u, w.rho * w.u * w.u + w.p, w.u * (e + w.p)]
    }

    #[test]
    fn conservation_of_sampled_solution() {
        let cases = [
            ((1.0, 0.0, 0.25), (0.125, 0.0, 0.025)), // scaled Sod
            ((1.0, 0.3, 0.2), (0.5, -0.3, 0.1)),     // two shocks, moving
            ((1.0, -0.3, 0.1), (1.0, 0.3, 0.1)),     // two rarefactions
            ((1.0, 0.0, 0.01), (0.0, 0.0, 0.0)),     // rarefaction into vacuum
            ((1.0, -0.7, 0.01), (1.0, 0.7, 0.01)),   // vacuum generation
            ((0.2, 0.1, 0.05), (1.0, 0.05, 0.3)),    // left shock, right rarefaction
        ];
        let t = 1.0;
        for (l, r) in cases {
            let e = solve(l, r, G);
            let w = e.waves();
            let (lo, hi) = w.extent();
            assert!(lo > -1.0 && hi < 1.0, "waves leave the domain: {w:?}");
            let mut cuts = vec![-1.0, 1.0, lo, hi];
            for wave in [w.left, w.right] {
                if let Wave::Rarefaction { head, tail } = wave {
                    cuts.extend([head, tail]);
                }
            }
            match w.middle {
                Middle::Contact { speed } => cuts.push(speed),
                Middle::Vacuum { left, right } => cuts.extend([left, right]),
            }
            cuts.retain(|x| x.abs() <= 1.0);
            cuts.sort_by(f64::total_cmp);
            let mut total = [0.0; 3];
            for seg in cuts.windows(2) {
                let m = 16;
                let hseg = (seg[1] - seg[0]) / m as f64;
                for j in 0..m {
                    let a = seg[0] + j as f64 * hseg;
                    for (xi, wi) in GL5 {
                        let x = a + 0.5 * hseg * (xi + 1.0);
                        let u = conserved(e.sample_xt(x, 0.0, t), G);
                        for k in 0..3 {
                            total[k] += 0.5 * hseg * wi * u[k];
                        }
                    }
                }
            }
            let (ul, ur) = (conserved(e.left, G), conserved(e.right, G));
            let (fl, fr) = (flux(e.left, G), flux(e.right, G));
            for k in 0..3 {
                let want = ul[k] + ur[k] + t * (fl[k] - fr[k]);
                let scale = ul[k].abs() + ur[k].abs() + t * (fl[k].abs() + fr[k].abs());
                assert!(
                    (total[k] - want).abs() <= 1e-10 * scale,
                    "case {l:?}|{r:?} component {k}: {} vs {want}",
                    total[k]
                );
            }
        }
    }

    /// Knuth MMIX LCG.
    pub(in crate::riemann) struct Lcg(pub(in crate::riemann) u64);

    impl Lcg {
        pub(in crate::riemann) fn uniform(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
        fn log_uniform(&mut self, range: f64) -> f64 {
            math::powf(range, 2.0 * self.uniform() - 1.0)
        }
        /// rho, p log-uniform in [1/range, range], u uniform in [-umax, umax]
        pub(in crate::riemann) fn state(&mut self, range: f64, umax: f64) -> Primitive {
            let rho = self.log_uniform(range);
            let p = self.log_uniform(range);
            let u = umax * (2.0 * self.uniform() - 1.0);
            Primitive::new(rho, u, p)
        }
    }

    fn check_agreement(l: Primitive, r: Primitive, g: f64, tol: f64) -> bool {
        let e = ExactRiemann::new(l, r, g).unwrap();
        let f = fast(&e);
        assert_eq!(f.vacuum, e.star.vacuum, "{l:?} {r:?}");
        assert!(f.converged, "{l:?} {r:?} {f:?}");
        let scale = l.u.abs() + r.u.abs() + l.sound_speed(g) + r.sound_speed(g);
        if f.vacuum {
            assert_eq!(f.p, 0.0);
            assert!((f.u - e.star.u).abs() <= 1e-15 * scale);
        } else {
            assert!(
                (f.p - e.star.p).abs() <= tol * e.star.p,
                "p: {} vs {} ({l:?} {r:?})",
                f.p,
                e.star.p
            );
            assert!(
                (f.u - e.star.u).abs() <= tol * scale,
                "u: {} vs {} ({l:?} {r:?})",
                f.u,
                e.star.u
            );
        }
        f.vacuum
    }

    #[test]
    fn star_pu_agrees_with_exact_on_random_states() {
        let mut rng = Lcg(12345);
        let mut n_vac = 0;
        for i in 0..600 {
            let g = [1.4, 5.0 / 3.0, 1.2][i % 3];
            let (l, r) = (rng.state(10.0, 3.0), rng.state(10.0, 3.0));
            n_vac += check_agreement(l, r, g, STAR_TOL) as usize;
        }
        assert!(n_vac < 100);
    }

    /// Neighbours in a smooth flow (relative jumps up to 1e-3 in rho and p, velocity jumps up
    /// to 1e-3 sound speeds): within the tolerance of the reference, and one Newton step (or
    /// the two-rarefaction closed form) is enough, the stopping rule's point.
    #[test]
    fn star_pu_near_equal_states_take_one_step() {
        let mut rng = Lcg(77);
        let mut steps = [0usize; 3];
        for i in 0..3000 {
            let g = [1.4, 5.0 / 3.0][i % 2];
            let l = rng.state(10.0, 3.0);
            let c = l.sound_speed(g);
            let mut jump = || 1e-3 * (2.0 * rng.uniform() - 1.0);
            let (a, b, d) = (jump(), jump(), jump());
            let r = Primitive::new(l.rho * (1.0 + a), l.u + b * c, l.p * (1.0 + d));
            check_agreement(l, r, g, STAR_TOL);
            let s = star_pu_tol(l, c, r, r.sound_speed(g), g, STAR_TOL);
            steps[(s.iterations as usize).min(2)] += 1;
        }
        assert_eq!(steps[2], 0, "solves by iterations 0 / 1 / more: {steps:?}");
        assert!(steps[0] > 0 && steps[1] > 0, "{steps:?}");
    }

    #[test]
    fn star_pu_extreme_states_finite_and_accurate() {
        let mut rng = Lcg(99);
        let mut iters = 0;
        for i in 0..20000 {
            let g = [1.4, 5.0 / 3.0, 1.1, 3.0][i % 4];
            let (l, r) = (rng.state(1e4, 50.0), rng.state(1e4, 50.0));
            let (cl, cr) = (l.sound_speed(g), r.sound_speed(g));
            let s = star_pu_tol(l, cl, r, cr, g, STAR_TOL);
            assert!(
                s.p.is_finite() && s.p >= 0.0 && s.u.is_finite(),
                "{l:?} {r:?} {s:?}"
            );
            assert!(s.converged, "{l:?} {r:?} {s:?}");
            iters = iters.max(s.iterations);
            if i % 20 == 0 {
                check_agreement(l, r, g, 1e-11);
            }
        }
        assert!(iters < 30, "max iterations {iters}");
        // absurd but positive finite inputs never give NaN
        let tiny = f64::MIN_POSITIVE;
        for (l, r) in [
            ((1e-300, 0.0, 1e-300), (1e300, 0.0, 1e300)),
            ((1.0, 0.0, tiny), (1.0, 0.0, 1e300)),
            ((1e10, -1e5, 1e-10), (1e-10, 1e5, 1e10)),
            ((1.0, 1e6, 1.0), (1.0, -1e6, 1.0)),
            ((1.0, -3.74, 0.4), (1.0, 3.74, 0.4)),
        ] {
            let (l, r) = (Primitive::new(l.0, l.1, l.2), Primitive::new(r.0, r.1, r.2));
            for g in [1.4, 1.01, 5.0] {
                let (p, u) = star_pu(l, l.sound_speed(g), r, r.sound_speed(g), g);
                assert!(
                    !p.is_nan() && !u.is_nan() && p >= 0.0,
                    "{l:?} {r:?} -> {p} {u}"
                );
            }
        }
    }

    #[test]
    fn star_pu_residual_is_zero() {
        // independent check of the root with the textbook formulas (Toro 4.6-4.7, 4.37): a
        // relative error e in p* leaves a residual f(p*) of about e p* f'(p*), so within the
        // tolerance |f(p*)| <= STAR_TOL p* f'(p*) plus round-off
        let mut rng = Lcg(5);
        for _ in 0..300 {
            let g = 1.4;
            let (l, r) = (rng.state(1e3, 10.0), rng.state(1e3, 10.0));
            let (cl, cr) = (l.sound_speed(g), r.sound_speed(g));
            let s = star_pu_tol(l, cl, r, cr, g, STAR_TOL);
            if s.vacuum {
                assert!(2.0 * (cl + cr) / (g - 1.0) <= r.u - l.u);
                continue;
            }
            // (f_K(p*), p* f_K'(p*))
            let fk = |k: Primitive, c: f64| {
                if s.p > k.p {
                    let a = 2.0 / ((g + 1.0) * k.rho);
                    let b = (g - 1.0) / (g + 1.0) * k.p;
                    let sq = (a / (s.p + b)).sqrt();
                    let df = sq * (1.0 - (s.p - k.p) / (2.0 * (s.p + b)));
                    ((s.p - k.p) * sq, s.p * df)
                } else {
                    let q = s.p / k.p;
                    let f = 2.0 * c / (g - 1.0) * (math::powf(q, (g - 1.0) / (2.0 * g)) - 1.0);
                    let df = math::powf(q, -(g + 1.0) / (2.0 * g)) / (k.rho * c);
                    (f, s.p * df)
                }
            };
            let ((fl, dl), (fr, dr)) = (fk(l, cl), fk(r, cr));
            let scale = fl.abs() + fr.abs() + (r.u - l.u).abs();
            let allowed = |d: f64| STAR_TOL * d + 1e-13 * scale;
            assert!(
                (fl + fr + r.u - l.u).abs() <= allowed(dl + dr),
                "{l:?} {r:?}"
            );
            // u* from either side (Toro 4.9)
            assert!((s.u - (l.u - fl)).abs() <= allowed(dl), "{l:?} {r:?}");
            assert!((s.u - (r.u + fr)).abs() <= allowed(dr), "{l:?} {r:?}");
        }
    }

    #[test]
    fn star_pu_identical_states_and_small_jumps() {
        let l = Primitive::new(1.3, 0.7, 2.2);
        let c = l.sound_speed(G);
        let s = star_pu_tol(l, c, l, c, G, STAR_TOL);
        assert_eq!((s.p, s.u, s.iterations), (2.2, 0.7, 1));
        // weak waves: acoustic limit p* ~ mean p - rho c du / 2
        let r = Primitive::new(1.3, 0.7 + 1e-6, 2.2);
        let (p, u) = star_pu(l, c, r, c, G);
        assert_rel("acoustic p*", p, 2.2 - 0.5 * 1.3 * c * 1e-6, 1e-12);
        assert_rel("acoustic u*", u, 0.7 + 0.5e-6, 1e-15);
    }

    /// Two rarefactions take the closed form (no iteration), and it is the root: Toro's test 2
    /// (the 123 problem, p* = 0.00189 in his table 4.3), mirrored, and random pairs of
    /// separating states against the reference iteration.
    #[test]
    fn two_rarefactions_take_the_closed_form() {
        let g = 1.4;
        let (l, r) = (
            Primitive::new(1.0, -2.0, 0.4),
            Primitive::new(1.0, 2.0, 0.4),
        );
        let c = l.sound_speed(g);
        let s = star_pu_tol(l, c, r, c, g, STAR_TOL);
        assert_eq!(s.iterations, 0);
        assert_rel("123 p*", s.p, 0.00189, 3e-3);
        assert_eq!(s.u, 0.0);
        let mut rng = Lcg(77);
        let mut closed = 0;
        for _ in 0..2000 {
            let (mut l, mut r) = (rng.state(5.0, 1.0), rng.state(5.0, 1.0));
            (l.u, r.u) = (-l.u.abs(), r.u.abs());
            let (cl, cr) = (l.sound_speed(g), r.sound_speed(g));
            let s = star_pu_tol(l, cl, r, cr, g, STAR_TOL);
            if s.vacuum || s.iterations > 0 {
                continue;
            }
            closed += 1;
            assert!(s.p <= l.p.min(r.p), "{l:?} {r:?} {s:?}");
            let e = ExactRiemann::new(l, r, g).unwrap();
            assert_rel("closed-form p*", s.p, e.star.p, 1e-13);
            let scale = l.u.abs() + r.u.abs() + cl + cr;
            assert!((s.u - e.star.u).abs() <= 1e-13 * scale, "{l:?} {r:?}");
            // the mirrored pair: the same p, the opposite u, bit for bit
            let m = star_pu_tol(r.mirrored(), cr, l.mirrored(), cl, g, STAR_TOL);
            assert_eq!(
                (m.p.to_bits(), (-m.u).to_bits()),
                (s.p.to_bits(), s.u.to_bits())
            );
        }
        assert!(
            closed > 500,
            "{closed} of 2000 separating pairs took the closed form"
        );
    }

    #[test]
    fn invalid_input_errors() {
        let ok = Primitive::new(1.0, 0.0, 1.0);
        let err = |l, r, g| ExactRiemann::new(l, r, g).unwrap_err();
        assert!(matches!(err(ok, ok, 1.0), RiemannError::InvalidGamma(_)));
        assert!(matches!(
            err(ok, ok, f64::NAN),
            RiemannError::InvalidGamma(_)
        ));
        let bad = [
            Primitive::new(-1.0, 0.0, 1.0),
            Primitive::new(1.0, 0.0, 0.0),
            Primitive::new(0.0, 0.0, 1.0),
            Primitive::new(1.0, f64::NAN, 1.0),
            Primitive::new(f64::INFINITY, 0.0, 1.0),
        ];
        for b in bad {
            let e = err(ok, b, G);
            assert!(
                matches!(e, RiemannError::InvalidState { side: "right", .. }),
                "{e}"
            );
            assert!(e.to_string().contains("right state"));
            let e = err(b, ok, G);
            assert!(matches!(e, RiemannError::InvalidState { side: "left", .. }));
        }
        let v = Primitive::new(0.0, 0.0, 0.0);
        assert!(matches!(err(v, v, G), RiemannError::BothVacuum));
        assert!(err(ok, ok, 0.5).to_string().contains("gamma = 0.5"));
    }
}
