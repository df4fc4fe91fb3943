//! Cell states: primitive `W = (rho, v, p)` and conserved `U = (rho, rho v, E)` variables of an
//! ideal gas, and the physical flux normal to a coordinate direction.

use hydro::Vector;

/// Primitive variables.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Prim<const D: usize> {
    pub rho: f64,
    pub v: Vector<D>,
    pub p: f64,
}

/// Conserved variables per unit volume (also used for fluxes of them).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cons<const D: usize> {
    pub rho: f64,
    /// Momentum density rho v.
    pub m: Vector<D>,
    /// Total energy density E = p / (gamma - 1) + rho |v|^2 / 2.
    pub e: f64,
}

impl<const D: usize> Cons<D> {
    pub fn zero() -> Self {
        Self {
            rho: 0.0,
            m: Vector::<D>::zeros(),
            e: 0.0,
        }
    }

    /// `self + s * o`, componentwise.
    #[inline(always)]
    pub fn add_scaled(&self, s: f64, o: &Self) -> Self {
        Self {
            rho: self.rho + s * o.rho,
            m: self.m + o.m * s,
            e: self.e + s * o.e,
        }
    }

    /// `self - o`, componentwise.
    #[inline(always)]
    pub fn sub(&self, o: &Self) -> Self {
        Self {
            rho: self.rho - o.rho,
            m: self.m - o.m,
            e: self.e - o.e,
        }
    }

    /// Primitive variables; p = (gamma - 1)(E - |m|^2 / (2 rho)).
    #[inline(always)]
    pub fn prim(&self, gamma: f64) -> Prim<D> {
        let v = self.m / self.rho;
        Prim {
            rho: self.rho,
            v,
            p: (gamma - 1.0) * (self.e - 0.5 * self.m.dot(&v)),
        }
    }
}

impl<const D: usize> Prim<D> {
    pub fn new(rho: f64, v: Vector<D>, p: f64) -> Self {
        Self { rho, v, p }
    }

    /// Total energy density.
    #[inline(always)]
    pub fn energy(&self, gamma: f64) -> f64 {
        self.p / (gamma - 1.0) + 0.5 * self.rho * self.v.norm_squared()
    }

    #[inline(always)]
    pub fn cons(&self, gamma: f64) -> Cons<D> {
        Cons {
            rho: self.rho,
            m: self.v * self.rho,
            e: self.energy(gamma),
        }
    }

    #[inline(always)]
    pub fn sound_speed(&self, gamma: f64) -> f64 {
        (gamma * self.p / self.rho).sqrt()
    }

    /// Physical flux through a face normal to axis `dir`, given the total energy density `e`:
    /// `(rho u, rho u v + p e_dir, u (E + p))` with `u = v[dir]`.
    #[inline(always)]
    pub fn flux(&self, e: f64, dir: usize) -> Cons<D> {
        let un = self.v[dir];
        let mut m = self.v * (self.rho * un);
        m[dir] += self.p;
        Cons {
            rho: self.rho * un,
            m,
            e: un * (e + self.p),
        }
    }
}
