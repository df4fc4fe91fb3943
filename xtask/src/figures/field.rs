//! Particle data on pixel grids and radial bins.
//!
//! Maps are SPH interpolants: A(x) = sum_j (m_j / rho_j) A_j W(|x - x_j|, h_j) with the
//! snapshot's own h (the kernel's support radius) and the run's kernel; the density map is
//! the summation density, sum_j m_j W. A 3D slice evaluates the 3D kernel at points of the
//! plane, so each particle contributes through the disc where its support cuts the plane.
//! Mesh snapshots (one row per cell, the cell size in h) are painted cell by cell instead.

use sph::KernelKind;
use sph::kernel::{CubicSpline, Kernel, QuinticSpline, WendlandC2, WendlandC4};

/// Values at pixel centres: `v[j * nx + i]` at x = x0 + (i + 1/2) dx, y = y0 + (j + 1/2) dy
/// (row 0 at the bottom). NaN marks a pixel without data.
#[derive(Clone, Debug)]
pub struct Grid {
    pub nx: usize,
    pub ny: usize,
    pub x: (f64, f64),
    pub y: (f64, f64),
    pub v: Vec<f64>,
}

impl Grid {
    pub fn new(nx: usize, ny: usize, x: (f64, f64), y: (f64, f64)) -> Self {
        Self {
            nx,
            ny,
            x,
            y,
            v: vec![0.0; nx * ny],
        }
    }

    fn dx(&self) -> f64 {
        (self.x.1 - self.x.0) / self.nx as f64
    }

    fn dy(&self) -> f64 {
        (self.y.1 - self.y.0) / self.ny as f64
    }

    /// The finite values' range.
    pub fn range(&self) -> Option<(f64, f64)> {
        let mut r: Option<(f64, f64)> = None;
        for &v in self.v.iter().filter(|v| v.is_finite()) {
            r = Some(r.map_or((v, v), |(a, b)| (a.min(v), b.max(v))));
        }
        r
    }

    /// Apply `f` to every value (e.g. log10).
    pub fn map(&mut self, f: impl Fn(f64) -> f64) {
        for v in &mut self.v {
            *v = f(*v);
        }
    }

    /// Add `weight W(r)` to the pixels within `h` of (px, py), with `r^2 = d^2 + dz2` and
    /// `d` the in-plane distance; `w` is the kernel.
    fn splat(&mut self, px: f64, py: f64, dz2: f64, h: f64, weight: f64, w: &impl Fn(f64) -> f64) {
        let (dx, dy) = (self.dx(), self.dy());
        let range = |c: f64, lo: f64, d: f64, n: usize| {
            let a = ((c - h - lo) / d - 0.5).ceil().max(0.0);
            let b = ((c + h - lo) / d - 0.5).floor().min(n as f64 - 1.0);
            (a as usize, b)
        };
        let (i0, i1) = range(px, self.x.0, dx, self.nx);
        let (j0, j1) = range(py, self.y.0, dy, self.ny);
        if i1 < i0 as f64 || j1 < j0 as f64 {
            return;
        }
        let (i1, j1) = (i1 as usize, j1 as usize);
        let h2 = h * h;
        for j in j0..=j1 {
            let yc = self.y.0 + (j as f64 + 0.5) * dy - py;
            let row = j * self.nx;
            for i in i0..=i1 {
                let xc = self.x.0 + (i as f64 + 0.5) * dx - px;
                let r2 = xc * xc + yc * yc + dz2;
                if r2 < h2 {
                    self.v[row + i] += weight * w(r2.sqrt());
                }
            }
        }
    }
}

/// The shifts by which a periodic axis of period `p` repeats a support [c - h, c + h] into
/// the window [lo, hi] (just 0 on an open axis).
fn images(c: f64, h: f64, lo: f64, hi: f64, p: Option<f64>) -> Vec<f64> {
    match p {
        None => vec![0.0],
        Some(p) => (-2..=2)
            .map(|k| k as f64 * p)
            .filter(|s| c + s + h > lo && c + s - h < hi)
            .collect(),
    }
}

/// Run `f` with the kernel `kind` as a function W(r, h) in D dimensions.
fn with_kernel<const D: usize, R>(
    kind: KernelKind,
    f: impl FnOnce(&dyn Fn(f64, f64) -> f64) -> R,
) -> R {
    match kind {
        KernelKind::Quintic => f(&|r, h| QuinticSpline.w::<D>(r, h)),
        KernelKind::Cubic => f(&|r, h| CubicSpline.w::<D>(r, h)),
        KernelKind::WendlandC2 => f(&|r, h| WendlandC2.w::<D>(r, h)),
        KernelKind::WendlandC4 => f(&|r, h| WendlandC4.w::<D>(r, h)),
    }
}

/// Particles in a plane: positions, supports and the weights (m_j / rho_j) A_j.
pub struct Particles2<'a> {
    pub x: &'a [[f64; 2]],
    pub h: &'a [f64],
    pub weight: &'a [f64],
}

/// Add the SPH interpolant of 2D particles to `grid`; `period` per axis for periodic boxes.
pub fn interpolate_2d(grid: &mut Grid, kind: KernelKind, p: &Particles2, period: [Option<f64>; 2]) {
    with_kernel::<2, _>(kind, |w| {
        for ((x, &h), &m) in p.x.iter().zip(p.h).zip(p.weight) {
            if !(h > 0.0 && h.is_finite() && m.is_finite()) {
                continue;
            }
            let kernel = |r: f64| w(r, h);
            for sx in images(x[0], h, grid.x.0, grid.x.1, period[0]) {
                for sy in images(x[1], h, grid.y.0, grid.y.1, period[1]) {
                    grid.splat(x[0] + sx, x[1] + sy, 0.0, h, m, &kernel);
                }
            }
        }
    });
}

/// A plane of a 3D box: the axis normal to it and its position there, and the two in-plane
/// axes that become the grid's x and y.
#[derive(Clone, Copy, Debug)]
pub struct Plane {
    pub normal: usize,
    pub at: f64,
    pub axes: (usize, usize),
}

/// Add the SPH interpolant of 3D particles on `plane` to `grid` (the 3D kernel evaluated in
/// the plane); `period` per axis.
pub fn slice_3d(
    grid: &mut Grid,
    kind: KernelKind,
    x: &[[f64; 3]],
    h: &[f64],
    weight: &[f64],
    plane: Plane,
    period: [Option<f64>; 3],
) {
    let (a, b) = plane.axes;
    with_kernel::<3, _>(kind, |w| {
        for ((x, &h), &m) in x.iter().zip(h).zip(weight) {
            if !(h > 0.0 && h.is_finite() && m.is_finite()) {
                continue;
            }
            let mut dz = x[plane.normal] - plane.at;
            if let Some(p) = period[plane.normal] {
                dz -= p * (dz / p).round();
            }
            if dz.abs() >= h {
                continue;
            }
            let kernel = |r: f64| w(r, h);
            for sa in images(x[a], h, grid.x.0, grid.x.1, period[a]) {
                for sb in images(x[b], h, grid.y.0, grid.y.1, period[b]) {
                    grid.splat(x[a] + sa, x[b] + sb, dz * dz, h, m, &kernel);
                }
            }
        }
    });
}

/// Paint mesh cells (centres `x`, edge `size`) with `value`: every pixel whose centre lies in
/// a cell takes its value; pixels no cell covers stay NaN. For a 3D mesh pass the in-plane
/// coordinates of the cells that the plane cuts.
pub fn paint_cells(grid: &mut Grid, x: &[[f64; 2]], size: &[f64], value: &[f64]) {
    grid.v.iter_mut().for_each(|v| *v = f64::NAN);
    let (dx, dy) = (grid.dx(), grid.dy());
    for ((c, &s), &v) in x.iter().zip(size).zip(value) {
        let half = 0.5 * s;
        let range = |c: f64, lo: f64, d: f64, n: usize| {
            let a = ((c - half - lo) / d - 0.5).ceil().max(0.0);
            let b = ((c + half - lo) / d - 0.5).ceil().min(n as f64);
            (a as usize, b.max(0.0) as usize)
        };
        let (i0, i1) = range(c[0], grid.x.0, dx, grid.nx);
        let (j0, j1) = range(c[1], grid.y.0, dy, grid.ny);
        for j in j0..j1 {
            for i in i0..i1 {
                grid.v[j * grid.nx + i] = v;
            }
        }
    }
}

/// Means of `v` in `bins` equal bins of `r` on [lo, hi): (bin centre, mean) of the non-empty
/// bins.
pub fn binned_means(r: &[f64], v: &[f64], lo: f64, hi: f64, bins: usize) -> Vec<(f64, f64)> {
    let mut sum = vec![0.0; bins];
    let mut count = vec![0usize; bins];
    let width = (hi - lo) / bins as f64;
    for (&r, &v) in r.iter().zip(v) {
        if !(r >= lo && r < hi && v.is_finite()) {
            continue;
        }
        let k = (((r - lo) / width) as usize).min(bins - 1);
        sum[k] += v;
        count[k] += 1;
    }
    (0..bins)
        .filter(|&k| count[k] > 0)
        .map(|k| (lo + (k as f64 + 0.5) * width, sum[k] / count[k] as f64))
        .collect()
}

/// Indices of the points on the Pareto front of minimising both coordinates (no other point
/// is at least as good in both and better in one), in increasing x.
pub fn pareto_front(points: &[(f64, f64)]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..points.len())
        .filter(|&i| points[i].0.is_finite() && points[i].1.is_finite())
        .collect();
    order.sort_by(|&a, &b| {
        points[a]
            .0
            .total_cmp(&points[b].0)
            .then(points[a].1.total_cmp(&points[b].1))
    });
    let mut front = Vec::new();
    let mut best = f64::INFINITY;
    for i in order {
        if points[i].1 < best {
            best = points[i].1;
            front.push(i);
        }
    }
    front
}

#[cfg(test)]
mod tests {
    use super::*;
    use hydro::math;

    /// A square lattice of spacing 1/n on the unit square, unit density, with the h that
    /// gives `neighbours` neighbours in 2D (pi h^2 n^2 = N).
    fn lattice(n: usize, neighbours: f64) -> (Vec<[f64; 2]>, Vec<f64>, Vec<f64>) {
        let dx = 1.0 / n as f64;
        let h = (neighbours / std::f64::consts::PI).sqrt() * dx;
        let x: Vec<[f64; 2]> = (0..n * n)
            .map(|k| [((k % n) as f64 + 0.5) * dx, ((k / n) as f64 + 0.5) * dx])
            .collect();
        let m = vec![dx * dx; x.len()];
        (x, vec![h; n * n], m)
    }

    #[test]
    fn a_uniform_lattice_interpolates_to_a_uniform_density() {
        for kind in [
            KernelKind::Quintic,
            KernelKind::Cubic,
            KernelKind::WendlandC2,
        ] {
            let (x, h, m) = lattice(40, 32.0);
            let p = Particles2 {
                x: &x,
                h: &h,
                weight: &m,
            };
            // open box: within 1 % wherever the pixel is more than h from an edge
            let mut g = Grid::new(97, 83, (0.0, 1.0), (0.0, 1.0));
            interpolate_2d(&mut g, kind, &p, [None, None]);
            let mut checked = 0;
            for j in 0..g.ny {
                for i in 0..g.nx {
                    let (xc, yc) = ((i as f64 + 0.5) / 97.0, (j as f64 + 0.5) / 83.0);
                    let edge = xc.min(1.0 - xc).min(yc).min(1.0 - yc);
                    if edge > h[0] {
                        let v = g.v[j * g.nx + i];
                        assert!((v - 1.0).abs() < 0.01, "{kind:?} ({xc}, {yc}): {v}");
                        checked += 1;
                    }
                }
            }
            assert!(checked > 4000, "{checked}");
            // periodic box: everywhere, edges included
            let mut g = Grid::new(64, 64, (0.0, 1.0), (0.0, 1.0));
            interpolate_2d(&mut g, kind, &p, [Some(1.0), Some(1.0)]);
            let (lo, hi) = g.range().unwrap();
            assert!(lo > 0.99 && hi < 1.01, "{kind:?} periodic: {lo} .. {hi}");
        }
    }

    #[test]
    fn a_slice_of_a_uniform_cube_is_uniform() {
        let n = 16;
        let dx = 1.0 / n as f64;
        let h = math::cbrt(128.0 / (4.0 / 3.0 * std::f64::consts::PI)) * dx;
        let x: Vec<[f64; 3]> = (0..n * n * n)
            .map(|k| {
                let c = |i: usize| (i as f64 + 0.5) * dx;
                [c(k % n), c(k / n % n), c(k / (n * n))]
            })
            .collect();
        let m = vec![dx.powi(3); x.len()];
        let hs = vec![h; x.len()];
        let mut g = Grid::new(50, 40, (0.0, 1.0), (0.0, 1.0));
        let plane = Plane {
            normal: 0,
            at: 0.37,
            axes: (2, 1),
        };
        slice_3d(
            &mut g,
            KernelKind::Quintic,
            &x,
            &hs,
            &m,
            plane,
            [Some(1.0); 3],
        );
        let (lo, hi) = g.range().unwrap();
        assert!(lo > 0.99 && hi < 1.01, "{lo} .. {hi}");
    }

    #[test]
    fn cells_paint_their_pixels() {
        // a 2 x 2 mesh over the unit square, painted onto 4 x 4 pixels
        let x = [[0.25, 0.25], [0.75, 0.25], [0.25, 0.75], [0.75, 0.75]];
        let mut g = Grid::new(4, 4, (0.0, 1.0), (0.0, 1.0));
        paint_cells(&mut g, &x, &[0.5; 4], &[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(
            g.v,
            [
                1., 1., 2., 2., 1., 1., 2., 2., 3., 3., 4., 4., 3., 3., 4., 4.
            ]
        );
    }

    #[test]
    fn bins_average_their_members() {
        let r = [0.05, 0.06, 0.55, 2.0];
        let v = [1.0, 3.0, 5.0, 7.0];
        let b = binned_means(&r, &v, 0.0, 1.0, 10);
        assert_eq!(b.len(), 2);
        assert!((b[0].0 - 0.05).abs() < 1e-12 && b[0].1 == 2.0);
        assert!((b[1].0 - 0.55).abs() < 1e-12 && b[1].1 == 5.0);
    }

    #[test]
    fn the_pareto_front_of_a_known_set() {
        // (seconds, error)
        let p = [
            (1.0, 10.0), // front: fastest
            (2.0, 5.0),  // front
            (2.5, 6.0),  // dominated by (2, 5)
            (3.0, 5.0),  // equal error, slower: dominated
            (4.0, 1.0),  // front
            (5.0, 1.0),  // dominated
            (0.5, f64::NAN),
            (6.0, 0.5), // front: most accurate
        ];
        assert_eq!(pareto_front(&p), vec![0, 1, 4, 7]);
        assert!(pareto_front(&[]).is_empty());
        // duplicates: one of them
        assert_eq!(pareto_front(&[(1.0, 1.0), (1.0, 1.0)]), vec![0]);
    }
}
