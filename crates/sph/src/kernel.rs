//! Smoothing kernels with `h` as the support radius (W = 0 for r >= h).

use std::f64::consts::PI;

/// A compactly supported radial kernel W(r, h) = norm_d(h) w(r/h), support radius h.
pub trait Kernel: Copy + Send + Sync {
    /// Shape function w(q) and dw/dq on q = r/h (zero for q >= 1).
    fn shape(&self, q: f64) -> (f64, f64);
    /// sigma_d h^-d.
    fn norm<const D: usize>(&self, h: f64) -> f64;

    /// W(r, h) in D dimensions.
    #[inline(always)]
    fn w<const D: usize>(&self, r: f64, h: f64) -> f64 {
        self.norm::<D>(h) * self.shape(r / h).0
    }
    /// dW/dr at (r, h); 0 at r = 0.
    #[inline(always)]
    fn dw_dr<const D: usize>(&self, r: f64, h: f64) -> f64 {
        self.norm::<D>(h) / h * self.shape(r / h).1
    }
    /// dW/dh at (r, h).
    #[inline(always)]
    fn dw_dh<const D: usize>(&self, r: f64, h: f64) -> f64 {
        self.all::<D>(r, h).2
    }
    /// W, dW/dr and dW/dh together.
    #[inline(always)]
    fn all<const D: usize>(&self, r: f64, h: f64) -> (f64, f64, f64) {
        let q = r / h;
        let (w, dw) = self.shape(q);
        let n = self.norm::<D>(h);
        let nh = n / h;
        (n * w, nh * dw, -nh * (D as f64 * w + q * dw))
    }
}

/// Schoenberg M6 quintic spline written on q = r/h in [0, 1] (physics.md §1).
#[derive(Clone, Copy, Debug, Default)]
pub struct QuinticSpline;

impl QuinticSpline {
    /// Normalisation of the support-h form: 243/40, 15309/(478 pi), 2187/(40 pi).
    pub const fn sigma(d: usize) -> f64 {
        match d {
            1 => 243.0 / 40.0,
            2 => 15309.0 / (478.0 * PI),
            3 => 2187.0 / (40.0 * PI),
            _ => panic!("QuinticSpline supports 1, 2 or 3 dimensions"),
        }
    }

    /// Shape function w(q) and its derivative w'(q).
    #[inline(always)]
    pub fn shape(q: f64) -> (f64, f64) {
        if q >= 1.0 {
            return (0.0, 0.0);
        }
        let a = 1.0 - q;
        let a2 = a * a;
        let a4 = a2 * a2;
        let mut w = a4 * a;
        let mut dw = -5.0 * a4;
        if q < 2.0 / 3.0 {
            let b = 2.0 / 3.0 - q;
            let b2 = b * b;
            let b4 = b2 * b2;
            w -= 6.0 * b4 * b;
            dw += 30.0 * b4;
            if q < 1.0 / 3.0 {
                let c = 1.0 / 3.0 - q;
                let c2 = c * c;
                let c4 = c2 * c2;
                w += 15.0 * c4 * c;
                dw -= 75.0 * c4;
            }
        }
        (w, dw)
    }
}

#[inline(always)]
fn inv_pow<const D: usize>(h: f64) -> f64 {
    let hi = 1.0 / h;
    match D {
        1 => hi,
        2 => hi * hi,
        _ => hi * hi * hi,
    }
}

impl Kernel for QuinticSpline {
    #[inline(always)]
    fn shape(&self, q: f64) -> (f64, f64) {
        Self::shape(q)
    }

    #[inline(always)]
    fn norm<const D: usize>(&self, h: f64) -> f64 {
        let sigma = const { QuinticSpline::sigma(D) };
        sigma * inv_pow::<D>(h)
    }
}

/// Volume factor A_d of a unit-support ball: N_ngb = A_d h^d n.
pub const fn ball_factor(d: usize) -> f64 {
    match d {
        1 => 2.0,
        2 => PI,
        3 => 4.0 * PI / 3.0,
        _ => panic!("1, 2 or 3 dimensions"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Radial integral of f(r) r^(d-1) over [0, 1] times the sphere surface, Gauss-Legendre on pieces.
    fn radial_integral<const D: usize>(f: impl Fn(f64) -> f64) -> f64 {
        // 5-point Gauss-Legendre, exact for degree 9; the integrand is piecewise polynomial of
        // degree <= 7 between the knots 0, 1/3, 2/3, 1, so the result is exact to round-off.
        let nodes = [
            (0.0, 128.0 / 225.0),
            (-0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
            (0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
            (-0.906_179_845_938_664, 0.236_926_885_056_189_1),
            (0.906_179_845_938_664, 0.236_926_885_056_189_1),
        ];
        let surface = match D {
            1 => 2.0,
            2 => 2.0 * PI,
            _ => 4.0 * PI,
        };
        let mut s = 0.0;
        for k in 0..3 {
            let (a, b) = (k as f64 / 3.0, (k + 1) as f64 / 3.0);
            for (x, wt) in nodes {
                let r = 0.5 * (a + b) + 0.5 * (b - a) * x;
                s += 0.5 * (b - a) * wt * f(r) * r.powi(D as i32 - 1);
            }
        }
        surface * s
    }

    fn check_dim<const D: usize>(c_d: f64, w0: f64) {
        let k = QuinticSpline;
        let h = 1.0;
        let norm = radial_integral::<D>(|r| k.w::<D>(r, h));
        assert!((norm - 1.0).abs() < 1e-10, "D={D}: integral {norm}");
        // second moment per axis: (1/D) int r^2 W
        let m2 = radial_integral::<D>(|r| r * r * k.w::<D>(r, h)) / D as f64;
        assert!(
            (m2 - c_d).abs() < 5e-7,
            "D={D}: second moment {m2} vs {c_d}"
        );
        assert!((k.w::<D>(0.0, 1.0) - w0).abs() < 1e-4);
        assert!(k.dw_dr::<D>(0.0, 1.0).abs() < 1e-13, "w'(0) = 0");
        assert_eq!(k.w::<D>(1.0, 1.0), 0.0);
        // derivatives against central differences, scaled h
        let h = 0.37;
        for i in 1..40 {
            let r = h * i as f64 / 40.0;
            let e = 1e-6;
            let fd_r = (k.w::<D>(r + e, h) - k.w::<D>(r - e, h)) / (2.0 * e);
            let fd_h = (k.w::<D>(r, h + e) - k.w::<D>(r, h - e)) / (2.0 * e);
            let (_, dr, dh) = k.all::<D>(r, h);
            let scale = k.w::<D>(0.0, h) / h;
            assert!((fd_r - dr).abs() < 1e-7 * scale, "dW/dr at r={r}");
            assert!((fd_h - dh).abs() < 1e-7 * scale, "dW/dh at r={r}");
            assert_eq!(dr, k.dw_dr::<D>(r, h));
            assert_eq!(dh, k.dw_dh::<D>(r, h));
        }
    }

    #[test]
    fn normalisation_moments_derivatives() {
        check_dim::<1>(1.0 / 18.0, 1.65);
        check_dim::<2>(0.053677, 2.7689);
        check_dim::<3>(0.051852, 4.7269);
    }

    #[test]
    fn shape_is_smooth_at_knots() {
        for q in [1.0 / 3.0, 2.0 / 3.0] {
            let (a, da) = QuinticSpline::shape(q - 1e-12);
            let (b, db) = QuinticSpline::shape(q + 1e-12);
            assert!((a - b).abs() < 1e-10 && (da - db).abs() < 1e-9);
        }
    }
}
