//! Conserved totals: mass, momentum, angular momentum, energy.

use crate::domain::Vector;

#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Totals {
    pub mass: f64,
    /// Linear momentum (components beyond the dimension are zero).
    pub momentum: [f64; 3],
    /// Angular momentum about the origin (zero in 1D; only z in 2D).
    pub angular_momentum: [f64; 3],
    pub kinetic: f64,
    pub internal: f64,
    pub energy: f64,
}

impl Totals {
    /// Sums in particle order (deterministic).
    pub fn of<const D: usize>(x: &[Vector<D>], v: &[Vector<D>], m: &[f64], u: &[f64]) -> Self {
        let mut t = Totals::default();
        for i in 0..x.len() {
            t.mass += m[i];
            for (k, vk) in v[i].iter().enumerate() {
                t.momentum[k] += m[i] * vk;
            }
            let l = cross3(&x[i], &v[i]) * m[i];
            for k in 0..3 {
                t.angular_momentum[k] += l[k];
            }
            t.kinetic += 0.5 * m[i] * v[i].norm_squared();
            t.internal += m[i] * u[i];
        }
        t.energy = t.kinetic + t.internal;
        t
    }
}

/// Cross product with the vectors embedded in 3D (1D and 2D pad with zeros).
#[inline(always)]
pub fn cross3<const D: usize>(a: &Vector<D>, b: &Vector<D>) -> Vector<3> {
    let e = |v: &Vector<D>, k: usize| if k < D { v[k] } else { 0.0 };
    Vector::<3>::new(
        e(a, 1) * e(b, 2) - e(a, 2) * e(b, 1),
        e(a, 2) * e(b, 0) - e(a, 0) * e(b, 2),
        e(a, 0) * e(b, 1) - e(a, 1) * e(b, 0),
    )
}
