//! Sedov-Taylor point-blast similarity solution (Sedov 1959) in the form of Kamm & Timmes (2007),
//! standard case only: uniform ambient density (omega = 0), geometry j = 1, 2, 3, and gamma with
//! v2 < v* (every gamma > 1 for j = 1, 2; gamma < 7 for j = 3), gamma != 2. Written from the
//! equations in `docs/methods.md` §10.
//!
//! The solution is parametrised by the similarity velocity V in (V0, V2]; everything is computed
//! from dV = V - V0 in log space so that the centre (dV -> 0) loses no digits.

use sph::math;
use std::f64::consts::PI;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SedovError {
    #[error("geometry j = {0} is not 1, 2 or 3")]
    Geometry(u32),
    #[error(
        "gamma = {0} is outside the standard case (need gamma > 1, gamma != 2, and gamma < 7 for j = 3)"
    )]
    Gamma(f64),
    #[error("{0} = {1} must be positive and finite")]
    Value(&'static str, f64),
}

/// One point of a sampled profile.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SedovPoint {
    pub r: f64,
    pub rho: f64,
    pub vr: f64,
    pub p: f64,
    /// Specific internal energy p / ((gamma - 1) rho); 0 in the (cold) ambient gas.
    pub u: f64,
}

#[derive(Clone, Debug)]
pub struct SedovSolution {
    j: u32,
    gamma: f64,
    e0: f64,
    rho0: f64,
    // Kamm & Timmes constants (omega = 0)
    a0: f64,
    a1: f64,
    a2: f64,
    a3: f64,
    a4: f64,
    a5: f64,
    a: f64,
    b: f64,
    c: f64,
    d: f64,
    e: f64,
    v0: f64,
    /// ln(V2 - V0): the shock in the dV parametrisation.
    ln_dv2: f64,
    alpha: f64,
}

/// Shape functions at one similarity velocity, as ratios to the post-shock values.
#[derive(Clone, Copy, Debug)]
struct Shape {
    ln_lambda: f64,
    /// d ln(lambda) / d ln(dV) (> 0).
    slope: f64,
    /// v / v2, rho / rho2, p / p2.
    f: f64,
    g: f64,
    h: f64,
}

/// Shell measure sigma_j: r^(j-1) dr times this is the volume element (one side for j = 1).
fn sigma(j: u32) -> f64 {
    match j {
        1 => 1.0,
        2 => 2.0 * PI,
        _ => 4.0 * PI,
    }
}

/// Tanh-sinh quadrature of f on (0, 1), given ln s and s, never at the end points; the step
/// halves until two levels agree to `tol` (relative). Returns the integral.
pub(crate) fn tanh_sinh(f: impl Fn(f64, f64) -> f64, tol: f64) -> f64 {
    // s = 1 / (1 + exp(-2u)), u = pi/2 sinh t, ds/dt = pi/4 cosh t / cosh^2 u; |t| <= 6.5
    // reaches s ~ 1e-600 (terms there underflow to zero).
    let node = |t: f64| -> f64 {
        let u = 0.5 * PI * math::sinh(t);
        let ln_s = if u >= 0.0 {
            -math::ln_1p(math::exp(-2.0 * u))
        } else {
            2.0 * u - math::ln_1p(math::exp(2.0 * u))
        };
        let w = 0.25 * PI * math::cosh(t) / math::cosh(u).powi(2);
        if w == 0.0 || !w.is_finite() {
            return 0.0;
        }
        w * f(ln_s, math::exp(ln_s))
    };
    let t_max = 6.5;
    let mut step = 0.5;
    let mut sum = node(0.0);
    let mut k = 1;
    while k as f64 * step <= t_max {
        sum += node(k as f64 * step) + node(-(k as f64) * step);
        k += 1;
    }
    let mut est = sum * step;
    for _ in 0..12 {
        // add the midpoints of the current level
        step *= 0.5;
        let mut k = 1;
        while k as f64 * step <= t_max {
            sum += node(k as f64 * step) + node(-(k as f64) * step);
            k += 2;
        }
        let next = sum * step;
        let done = (next - est).abs() <= tol * next.abs();
        est = next;
        if done {
            break;
        }
    }
    est
}

impl SedovSolution {
    pub fn new(j: u32, gamma: f64, e0: f64, rho0: f64) -> Result<Self, SedovError> {
        if !(1..=3).contains(&j) {
            return Err(SedovError::Geometry(j));
        }
        let jf = j as f64;
        let g = gamma;
        let standard = g.is_finite() && g > 1.0 && (g - 2.0).abs() > 1e-6 && (j < 3 || g < 7.0);
        if !standard {
            return Err(SedovError::Gamma(gamma));
        }
        for (name, x) in [("e0", e0), ("rho0", rho0)] {
            if !(x.is_finite() && x > 0.0) {
                return Err(SedovError::Value(name, x));
            }
        }
        let a = (jf + 2.0) * (g + 1.0) / 4.0;
        let b = (g + 1.0) / (g - 1.0);
        let c = (jf + 2.0) * g / 2.0;
        let d = (jf + 2.0) * (g + 1.0) / ((jf + 2.0) * (g + 1.0) - 2.0 * (2.0 + jf * (g - 1.0)));
        let e = (2.0 + jf * (g - 1.0)) / 2.0;
        let a0 = 2.0 / (jf + 2.0);
        let a2 = (1.0 - g) / (2.0 * (g - 1.0) + jf);
        let a1 = (jf + 2.0) * g / (2.0 + jf * (g - 1.0))
            * (2.0 * jf * (2.0 - g) / (g * (jf + 2.0).powi(2)) - a2);
        let a3 = jf / (2.0 * (g - 1.0) + jf);
        let a4 = a1 * (jf + 2.0) / (2.0 - g);
        let a5 = -2.0 / (2.0 - g);
        let v0 = 2.0 / ((jf + 2.0) * g);
        let v2 = 4.0 / ((jf + 2.0) * (g + 1.0));
        let mut s = Self {
            j,
            gamma,
            e0,
            rho0,
            a0,
            a1,
            a2,
            a3,
            a4,
            a5,
            a,
            b,
            c,
            d,
            e,
            v0,
            ln_dv2: math::ln(v2 - v0),
            alpha: 0.0,
        };
        s.alpha = s.energy_integral();
        Ok(s)
    }

    /// Shape functions at dV = exp(ln_dv).
    fn shape(&self, ln_dv: f64) -> Shape {
        let dv = math::exp(ln_dv);
        let v = self.v0 + dv;
        let ln_x1 = math::ln(self.a * v);
        // x2 = b (c V - 1) = b c dV since c V0 = 1
        let ln_x2 = math::ln(self.b * self.c) + ln_dv;
        let x3 = self.d * (1.0 - self.e * v);
        let ln_x3 = math::ln(x3);
        let ln_x4 = math::ln(self.b * (1.0 - self.c * v / self.gamma));
        let ln_lambda = -self.a0 * ln_x1 - self.a2 * ln_x2 - self.a1 * ln_x3;
        let slope = -self.a0 * dv / v - self.a2 + self.a1 * self.d * self.e * dv / x3;
        let jf = self.j as f64;
        Shape {
            ln_lambda,
            slope,
            f: math::exp(ln_x1 + ln_lambda),
            g: math::exp(self.a3 * ln_x2 + self.a4 * ln_x3 + self.a5 * ln_x4),
            h: math::exp(
                self.a0 * jf * ln_x1 + (self.a4 - 2.0 * self.a1) * ln_x3 + (1.0 + self.a5) * ln_x4,
            ),
        }
    }

    /// alpha = E0 t^2 / (rho0 R^(j+2)) = sigma_j 8 / ((j+2)^2 (gamma^2 - 1)) int_0^1 (g f^2 + h)
    /// lambda^(j-1) dlambda, integrated in s with dV = (V2 - V0) s^p, p = 1 / (-a2 j): the
    /// end-point singularity of the V integrand (dV^(-a2 j - 1) at V0) becomes a constant.
    fn energy_integral(&self) -> f64 {
        let jf = self.j as f64;
        let p = 1.0 / (-self.a2 * jf);
        let integral = tanh_sinh(
            |ln_s, _s| {
                let sh = self.shape(self.ln_dv2 + p * ln_s);
                // lambda^(j-1) dlambda = lambda^j slope p ds / s
                (sh.g * sh.f * sh.f + sh.h) * math::exp(jf * sh.ln_lambda - ln_s) * sh.slope * p
            },
            1e-15,
        );
        let g = self.gamma;
        sigma(self.j) * 8.0 / ((jf + 2.0).powi(2) * (g * g - 1.0)) * integral
    }

    /// ln(dV) at which lambda = r / R (0 < lambda < 1): safeguarded Newton in ln(dV).
    fn solve(&self, ln_lambda: f64) -> Shape {
        let (mut lo, mut hi) = (f64::NEG_INFINITY, self.ln_dv2);
        // near V0, ln(lambda) ~ -a2 ln(dV) + const: start there
        let at_top = self.shape(hi);
        let mut y = (hi + (ln_lambda - at_top.ln_lambda) / -self.a2).min(hi);
        for _ in 0..200 {
            let sh = self.shape(y);
            let res = sh.ln_lambda - ln_lambda;
            if res == 0.0 {
                return sh;
            }
            if res < 0.0 {
                lo = y;
            } else {
                hi = y;
            }
            let newton = y - res / sh.slope;
            if (newton - y).abs() <= 4.0 * f64::EPSILON * (1.0 + y.abs()) {
                return self.shape(newton);
            }
            y = if newton > lo && newton < hi {
                newton
            } else if lo.is_finite() {
                0.5 * (lo + hi)
            } else {
                hi - 2.0 * (1.0 + hi.abs())
            };
        }
        self.shape(y)
    }

    pub fn j(&self) -> u32 {
        self.j
    }

    pub fn gamma(&self) -> f64 {
        self.gamma
    }

    /// Dimensionless energy integral: E0 = alpha rho0 R^(j+2) / t^2 (j = 1: one side, x > 0).
    pub fn alpha(&self) -> f64 {
        self.alpha
    }

    /// xi0 = alpha^(-1/(j+2)): R = xi0 (E0 / rho0)^(1/(j+2)) t^(2/(j+2)).
    pub fn xi0(&self) -> f64 {
        math::powf(self.alpha, -1.0 / (self.j as f64 + 2.0))
    }

    pub fn shock_radius(&self, t: f64) -> f64 {
        let k = 1.0 / (self.j as f64 + 2.0);
        self.xi0() * math::powf(self.e0 / self.rho0, k) * math::powf(t, 2.0 * k)
    }

    /// Shock speed U_s = dR/dt = 2 R / ((j+2) t).
    pub fn shock_speed(&self, t: f64) -> f64 {
        2.0 * self.shock_radius(t) / ((self.j as f64 + 2.0) * t)
    }

    /// Post-shock (rho2, v2, p2) of the strong shock at time t.
    pub fn post_shock(&self, t: f64) -> (f64, f64, f64) {
        let (g, us) = (self.gamma, self.shock_speed(t));
        (
            self.rho0 * (g + 1.0) / (g - 1.0),
            2.0 * us / (g + 1.0),
            2.0 * self.rho0 * us * us / (g + 1.0),
        )
    }

    /// Ratios (v / v2, rho / rho2, p / p2) at lambda = r / R in [0, 1].
    pub fn ratios(&self, lambda: f64) -> (f64, f64, f64) {
        if lambda >= 1.0 {
            return (1.0, 1.0, 1.0);
        }
        if lambda <= 0.0 {
            let sh = self.shape(f64::NEG_INFINITY);
            return (0.0, 0.0, sh.h);
        }
        let sh = self.solve(math::ln(lambda));
        (sh.f, sh.g, sh.h)
    }

    /// (rho, v_r, p) at radius r >= 0 and time t > 0; the ambient gas is cold (p = 0).
    pub fn profile(&self, r: f64, t: f64) -> (f64, f64, f64) {
        let big_r = self.shock_radius(t);
        if r >= big_r {
            return (self.rho0, 0.0, 0.0);
        }
        let (rho2, v2, p2) = self.post_shock(t);
        let (f, g, h) = self.ratios(r / big_r);
        (rho2 * g, v2 * f, p2 * h)
    }

    /// The profile at one radius with u = p / ((gamma - 1) rho) (infinite at the centre).
    pub fn point(&self, r: f64, t: f64) -> SedovPoint {
        let (rho, vr, p) = self.profile(r, t);
        SedovPoint {
            r,
            rho,
            vr,
            p,
            u: p / ((self.gamma - 1.0) * rho),
        }
    }

    /// `n` points at the centres of n equal cells of [0, 1.2 R(t)] (so neither the centre,
    /// where u is infinite, nor the shock itself is sampled).
    pub fn sample(&self, t: f64, n: usize) -> Vec<SedovPoint> {
        let top = 1.2 * self.shock_radius(t);
        (0..n)
            .map(|k| self.point(top * (k as f64 + 0.5) / n as f64, t))
            .collect()
    }

    /// int_0^r sigma_j r'^(j-1) q(r') dr' of a function of (rho, v_r, p) of the profile at t,
    /// for r <= R (tanh-sinh in r; for checks and exact metrics).
    pub fn shell_integral(&self, r: f64, t: f64, q: impl Fn(f64, f64, f64) -> f64) -> f64 {
        let jf = self.j as f64;
        let r = r.min(self.shock_radius(t));
        sigma(self.j)
            * r
            * tanh_sinh(
                |_ln_s, s| {
                    let (rho, vr, p) = self.profile(s * r, t);
                    math::powf(s * r, jf - 1.0) * q(rho, vr, p)
                },
                1e-13,
            )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quadrature_of_end_point_singularities() {
        // int_0^1 s^-0.9 ds = 10 and int_0^1 ln s ds = -1
        let a = tanh_sinh(|ln_s, _| math::exp(-0.9 * ln_s), 1e-15);
        assert!((a - 10.0).abs() < 1e-10, "{a}");
        let b = tanh_sinh(|ln_s, _| ln_s, 1e-15);
        assert!((b + 1.0).abs() < 1e-13, "{b}");
    }

    #[test]
    fn bad_input_is_an_error() {
        assert_eq!(
            SedovSolution::new(4, 1.4, 1.0, 1.0).unwrap_err(),
            SedovError::Geometry(4)
        );
        assert!(SedovSolution::new(3, 7.5, 1.0, 1.0).is_err());
        assert!(SedovSolution::new(3, 2.0, 1.0, 1.0).is_err());
        assert!(SedovSolution::new(3, 1.0, 1.0, 1.0).is_err());
        assert!(SedovSolution::new(3, 1.4, -1.0, 1.0).is_err());
    }

    #[test]
    fn shape_functions_are_one_at_the_shock() {
        for j in 1..=3 {
            for g in [1.2, 1.4, 5.0 / 3.0, 3.0] {
                let s = SedovSolution::new(j, g, 1.0, 1.0).unwrap();
                let sh = s.shape(s.ln_dv2);
                for (name, x) in [
                    ("lambda", math::exp(sh.ln_lambda)),
                    ("f", sh.f),
                    ("g", sh.g),
                ] {
                    assert!((x - 1.0).abs() < 1e-14, "j {j} gamma {g}: {name} = {x}");
                }
                assert!((sh.h - 1.0).abs() < 1e-14);
            }
        }
    }
}
