//! Axis-aligned box with optional periodicity per axis.

use nalgebra::SVector;

pub type Vector<const D: usize> = SVector<f64, D>;

/// Box `[lo, hi)`; periodic axes wrap, open axes are unbounded (lo/hi only bound the cell grid).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Domain<const D: usize> {
    pub lo: Vector<D>,
    pub hi: Vector<D>,
    pub periodic: [bool; D],
}

impl<const D: usize> Domain<D> {
    pub fn new(lo: Vector<D>, hi: Vector<D>, periodic: [bool; D]) -> Self {
        Self { lo, hi, periodic }
    }

    /// Fully periodic box.
    pub fn periodic(lo: Vector<D>, hi: Vector<D>) -> Self {
        Self::new(lo, hi, [true; D])
    }

    pub fn size(&self) -> Vector<D> {
        self.hi - self.lo
    }

    /// Volume (length in 1D, area in 2D).
    pub fn volume(&self) -> f64 {
        self.size().iter().product()
    }

    /// `a - b` under the minimum-image convention on periodic axes.
    #[inline(always)]
    pub fn separation(&self, a: &Vector<D>, b: &Vector<D>) -> Vector<D> {
        let mut d = a - b;
        for k in 0..D {
            if self.periodic[k] {
                let l = self.hi[k] - self.lo[k];
                if d[k] > 0.5 * l {
                    d[k] -= l;
                } else if d[k] < -0.5 * l {
                    d[k] += l;
                }
            }
        }
        d
    }

    /// Map a position back into the box on periodic axes.
    #[inline]
    pub fn wrap(&self, x: &mut Vector<D>) {
        for k in 0..D {
            if self.periodic[k] {
                let l = self.hi[k] - self.lo[k];
                if x[k] < self.lo[k] || x[k] >= self.hi[k] {
                    x[k] = self.lo[k] + (x[k] - self.lo[k]).rem_euclid(l);
                    // rem_euclid can round up to exactly l
                    if x[k] >= self.hi[k] {
                        x[k] = self.lo[k];
                    }
                }
            }
        }
    }

    /// Half the shortest periodic edge: the largest search radius minimum image supports.
    pub fn max_periodic_radius(&self) -> f64 {
        (0..D)
            .filter(|&k| self.periodic[k])
            .map(|k| 0.5 * (self.hi[k] - self.lo[k]))
            .fold(f64::INFINITY, f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimum_image_and_wrap() {
        let d = Domain::<2>::new(
            Vector::<2>::new(-0.5, 0.0),
            Vector::<2>::new(1.5, 1.0),
            [true, false],
        );
        let a = Vector::<2>::new(1.4, 0.9);
        let b = Vector::<2>::new(-0.4, 0.1);
        let s = d.separation(&a, &b);
        assert!((s[0] - (-0.2)).abs() < 1e-12);
        assert!((s[1] - 0.8).abs() < 1e-12);
        let mut x = Vector::<2>::new(1.7, 2.0);
        d.wrap(&mut x);
        assert!((x[0] - (-0.3)).abs() < 1e-12);
        assert_eq!(x[1], 2.0);
        assert_eq!(d.max_periodic_radius(), 1.0);
    }
}
