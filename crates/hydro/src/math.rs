//! The transcendental functions every solver, problem and measure of the workspace calls.
//!
//! `f64::exp`, `ln`, `powf`, `sin` and the rest call the platform's C library. On glibc
//! (x86-64) each of them is chosen at load time from several builds by the CPU's features
//! (FMA, AVX2), and the builds differ in the last bit for some arguments. One ulp in the
//! exact Riemann solver's `exp` or in the smoothing length's `powf` then grows through a
//! run, so that the same binary gave different error norms on two hosts (or under
//! `GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA`). The functions here are pure Rust (the
//! `libm` crate, a port of FreeBSD's msun, with no run-time dispatch): plain IEEE arithmetic
//! that Rust never contracts to FMA, so one build gives the same bits on every x86-64 host.
//! `sqrt` and `powi` need no wrapper: `sqrt` is one correctly rounded instruction and `powi`
//! is the compiler's own repeated multiplication.
//!
//! The workspace's `clippy.toml` forbids the `f64` methods these replace, so a new call of
//! the host's libm is a lint error, not a silent change of results.

/// e^x.
#[inline]
pub fn exp(x: f64) -> f64 {
    libm::exp(x)
}

/// e^x - 1, accurate for small x.
#[inline]
pub fn exp_m1(x: f64) -> f64 {
    libm::expm1(x)
}

/// Natural logarithm.
#[inline]
pub fn ln(x: f64) -> f64 {
    libm::log(x)
}

/// ln(1 + x), accurate for small x.
#[inline]
pub fn ln_1p(x: f64) -> f64 {
    libm::log1p(x)
}

/// Base-10 logarithm.
#[inline]
pub fn log10(x: f64) -> f64 {
    libm::log10(x)
}

/// x^y.
#[inline]
pub fn powf(x: f64, y: f64) -> f64 {
    libm::pow(x, y)
}

/// Cube root.
#[inline]
pub fn cbrt(x: f64) -> f64 {
    libm::cbrt(x)
}

/// Sine (radians).
#[inline]
pub fn sin(x: f64) -> f64 {
    libm::sin(x)
}

/// Cosine (radians).
#[inline]
pub fn cos(x: f64) -> f64 {
    libm::cos(x)
}

/// (sin x, cos x).
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    libm::sincos(x)
}

/// Arc cosine, in [0, pi].
#[inline]
pub fn acos(x: f64) -> f64 {
    libm::acos(x)
}

/// The angle of (x, y), in (-pi, pi]; the argument order is `y.atan2(x)`'s.
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    libm::atan2(y, x)
}

/// Hyperbolic sine.
#[inline]
pub fn sinh(x: f64) -> f64 {
    libm::sinh(x)
}

/// Hyperbolic cosine.
#[inline]
pub fn cosh(x: f64) -> f64 {
    libm::cosh(x)
}

/// Largest |t| = |a - b| / (a + b) that [`ratio_pow`] takes by its series: a / b in
/// [0.905, 1.105].
const RATIO_SERIES_T: f64 = 0.05;
/// Largest |y| = |z ln(a / b)| whose exponential [`ratio_pow`] sums as a series.
const RATIO_SERIES_Y: f64 = 0.05;

/// (a / b)^z for a, b > 0, within 4 ulp of the exact value for |z| <= 8.
///
/// The exact Riemann solver needs this in each Newton step on a rarefaction side
/// (z = (γ-1)/(2γ)) and in its two-rarefaction first guess (also 1/z), where in a smooth flow
/// the two pressures are close. There, with t = (a - b)/(a + b), ln(a/b) = 2 atanh t =
/// 2t (1 + t²/3 + t⁴/5 + ...) summed to t^11 (the rest is below 2e-17 relative at |t| = 0.05),
/// and e^y, y = z ln(a/b), is summed to y^8 / 8! (the rest is below 6e-18 at |y| = 0.05) or is
/// [`exp`]: one division and about twenty multiplies and adds, where `powf` costs several
/// times that. Farther from a = b it is [`powf`]. a = b gives exactly 1.
#[inline]
pub fn ratio_pow(a: f64, b: f64, z: f64) -> f64 {
    let t = (a - b) / (a + b);
    if !(t.abs() <= RATIO_SERIES_T) {
        return powf(a / b, z);
    }
    // Estrin's scheme: the powers first, so that the additions do not wait on one another as
    // the steps of a Horner chain do
    let t2 = t * t;
    let t4 = t2 * t2;
    let t8 = t4 * t4;
    // 2 atanh(t) / (2t) = sum t^(2k) / (2k + 1), k = 0..5
    let s = (1.0 + t2 * (1.0 / 3.0))
        + t4 * ((1.0 / 5.0) + t2 * (1.0 / 7.0))
        + t8 * ((1.0 / 9.0) + t2 * (1.0 / 11.0));
    let y = z * (2.0 * t * s);
    if !(y.abs() <= RATIO_SERIES_Y) {
        return exp(y);
    }
    // (e^y - 1) / y = sum y^k / (k + 1)!, k = 0..7 (the next term is below 6e-18)
    let y2 = y * y;
    let y4 = y2 * y2;
    let e = ((1.0 + y * (1.0 / 2.0)) + y2 * ((1.0 / 6.0) + y * (1.0 / 24.0)))
        + y4 * (((1.0 / 120.0) + y * (1.0 / 720.0)) + y2 * ((1.0 / 5040.0) + y * (1.0 / 40320.0)));
    1.0 + y * e
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against `pow` over the whole series range and both sides of its edges, for the
    /// solver's exponents z and 1/z (γ = 1.4, 5/3, 2): within 4 ulp, and exactly 1 at a = b.
    /// The denominators are powers of two, so that a / b, and with it `pow`'s answer, is exact
    /// to its own last bit.
    #[test]
    fn ratio_pow_is_within_four_ulp_of_pow() {
        let ulp = |x: f64| f64::from_bits(x.to_bits() + 1) - x;
        let mut worst: f64 = 0.0;
        for z in [
            1.0 / 7.0,
            0.2,
            0.25,
            1.0 / 3.0,
            0.5,
            -0.2,
            4.0,
            5.0,
            7.0,
            8.0,
        ] {
            assert_eq!(ratio_pow(2.5, 2.5, z), 1.0);
            for k in 0..=40_000 {
                let x = 0.85 + 0.3 * f64::from(k) / 40_000.0;
                for b in [0.5f64.powi(20), 0.5, 4.0, 2f64.powi(19)] {
                    let a = x * b;
                    let want = powf(a / b, z);
                    let got = ratio_pow(a, b, z);
                    let err = (got - want).abs() / ulp(want);
                    worst = worst.max(err);
                    assert!(
                        err <= 4.0,
                        "({a} / {b})^{z}: {got} against {want}, {err} ulp"
                    );
                }
            }
        }
        // the series is taken at all (a difference from pow shows somewhere) and is accurate
        assert!(worst > 0.0 && worst <= 4.0, "worst {worst} ulp");
        println!("ratio_pow: worst {worst:.2} ulp");
    }

    /// Values whose correctly rounded results are known exactly or to the last digit: the
    /// wrappers call the functions they name, with the argument order of the std methods.
    #[test]
    fn the_wrappers_compute_what_they_name() {
        let close = |a: f64, b: f64| (a - b).abs() <= 2.0 * f64::EPSILON * b.abs().max(1e-300);
        assert!(close(exp(1.0), std::f64::consts::E));
        assert!(close(ln(std::f64::consts::E), 1.0));
        assert!(close(exp_m1(1e-10), 1.00000000005e-10));
        assert!(close(ln_1p(1e-10), 9.9999999995e-11));
        assert_eq!(log10(1000.0), 3.0);
        assert_eq!(powf(2.0, 10.0), 1024.0);
        assert!(close(powf(32.0, 0.2), 2.0));
        assert_eq!(cbrt(27.0), 3.0);
        assert!(close(sin(std::f64::consts::FRAC_PI_6), 0.5));
        assert!(close(cos(std::f64::consts::FRAC_PI_3), 0.5));
        let (s, c) = sin_cos(0.3);
        assert_eq!((s, c), (sin(0.3), cos(0.3)));
        assert!(close(acos(0.5), std::f64::consts::FRAC_PI_3));
        // atan2(y, x): the angle of (x, y) = (0, 1) is pi / 2, not 0
        assert!(close(atan2(1.0, 0.0), std::f64::consts::FRAC_PI_2));
        assert!(close(atan2(-1.0, -1.0), -3.0 * std::f64::consts::FRAC_PI_4));
        assert!(close(
            sinh(1.0),
            0.5 * (std::f64::consts::E - 1.0 / std::f64::consts::E)
        ));
        assert!(close(
            cosh(1.0),
            0.5 * (std::f64::consts::E + 1.0 / std::f64::consts::E)
        ));
    }
}
