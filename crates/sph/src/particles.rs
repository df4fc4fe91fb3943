//! Particle state handed to the solver, and (re-exported from `hydro`) the solver-neutral
//! snapshot it hands back.

use crate::domain::Vector;

pub use hydro::Snapshot;

/// Initial particle state (structure of arrays).
#[derive(Clone, Debug, Default)]
pub struct Particles<const D: usize> {
    pub x: Vec<Vector<D>>,
    pub v: Vec<Vector<D>>,
    pub m: Vec<f64>,
    /// Specific internal energy.
    pub u: Vec<f64>,
    /// First guess of the smoothing length (support radius); <= 0 asks the solver to estimate it.
    pub h: Vec<f64>,
    /// Free label carried through (material, region).
    pub tag: Vec<u32>,
}

impl<const D: usize> Particles<D> {
    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    pub fn push(&mut self, x: Vector<D>, v: Vector<D>, m: f64, u: f64, h: f64, tag: u32) {
        self.x.push(x);
        self.v.push(v);
        self.m.push(m);
        self.u.push(u);
        self.h.push(h);
        self.tag.push(tag);
    }

    /// Every array has one entry per particle, and values are finite and physical.
    pub fn check(&self) -> Result<(), String> {
        let n = self.x.len();
        for (name, len) in [
            ("v", self.v.len()),
            ("m", self.m.len()),
            ("u", self.u.len()),
            ("h", self.h.len()),
            ("tag", self.tag.len()),
        ] {
            if len != n {
                return Err(format!("{name} has {len} entries for {n} particles"));
            }
        }
        if n == 0 {
            return Err("no particles".into());
        }
        for i in 0..n {
            if !self.x[i]
                .iter()
                .chain(self.v[i].iter())
                .all(|c| c.is_finite())
            {
                return Err(format!("particle {i}: non-finite position or velocity"));
            }
            if !(self.m[i].is_finite() && self.m[i] > 0.0) {
                return Err(format!("particle {i}: mass {} is not positive", self.m[i]));
            }
            if !(self.u[i].is_finite() && self.u[i] > 0.0) {
                return Err(format!(
                    "particle {i}: internal energy {} is not positive",
                    self.u[i]
                ));
            }
            if !self.h[i].is_finite() {
                return Err(format!("particle {i}: non-finite h"));
            }
        }
        Ok(())
    }
}
