//! Deterministic particle placements: rectangular and hexagonal lattices, regions cut out of
//! them, equal-mass two-density set-ups by spacing ratio, and particles sampling a problem's
//! pointwise initial state. The same `n` always gives the same particles in the same order.

use sph::kernel::ball_factor;
use sph::math;
use sph::{Particles, Vector, config::default_neighbours};

use crate::{Problem, State};

/// Points of a rectangular lattice with `counts[k]` points along axis k at the cell centres
/// of [lo, hi): x_k = lo_k + (i_k + 1/2) dx_k with dx_k = (hi_k - lo_k) / counts_k. Axis 0
/// varies fastest.
pub fn cubic<const D: usize>(lo: Vector<D>, hi: Vector<D>, counts: [usize; D]) -> Vec<Vector<D>> {
    let total: usize = counts.iter().product();
    let dx: [f64; D] = std::array::from_fn(|k| (hi[k] - lo[k]) / counts[k] as f64);
    let mut out = Vec::with_capacity(total);
    let mut idx = [0usize; D];
    for _ in 0..total {
        let mut x = Vector::<D>::zeros();
        for k in 0..D {
            x[k] = lo[k] + (idx[k] as f64 + 0.5) * dx[k];
        }
        out.push(x);
        for k in 0..D {
            idx[k] += 1;
            if idx[k] < counts[k] {
                break;
            }
            idx[k] = 0;
        }
    }
    out
}

/// Hexagonal (triangular) lattice in the rectangle [lo, hi): `ny` rows of `nx` points, rows
/// at the cell centres in y, every odd row shifted by half a spacing in x. With `ny` even the
/// pattern tiles a periodic box; it is equilateral when (hi - lo)_y / ny = sqrt(3)/2 (hi - lo)_x
/// / nx (see [`hexagonal_rows`]).
pub fn hexagonal(lo: Vector<2>, hi: Vector<2>, nx: usize, ny: usize) -> Vec<Vector<2>> {
    let (dx, dy) = ((hi[0] - lo[0]) / nx as f64, (hi[1] - lo[1]) / ny as f64);
    let mut out = Vec::with_capacity(nx * ny);
    for j in 0..ny {
        let shift = if j % 2 == 1 { 0.5 } else { 0.0 };
        for i in 0..nx {
            out.push(Vector::<2>::new(
                lo[0] + (i as f64 + 0.25 + shift) * dx,
                lo[1] + (j as f64 + 0.5) * dy,
            ));
        }
    }
    out
}

/// The even row count closest to an equilateral hexagonal lattice of `nx` points per row in a
/// `width` x `height` box.
pub fn hexagonal_rows(width: f64, height: f64, nx: usize) -> usize {
    let dy = 0.5 * 3f64.sqrt() * width / nx as f64;
    let rows = (height / dy / 2.0).round() as usize * 2;
    rows.max(2)
}

/// The points for which `keep` holds, in their original order.
pub fn fill<const D: usize>(
    points: Vec<Vector<D>>,
    keep: impl Fn(&Vector<D>) -> bool,
) -> Vec<Vector<D>> {
    points.into_iter().filter(|x| keep(x)).collect()
}

/// Ratio of lattice spacings that gives equal masses at two densities:
/// dx_light / dx_dense = (rho_dense / rho_light)^(1/d).
pub fn spacing_ratio(rho_dense: f64, rho_light: f64, d: usize) -> f64 {
    math::powf(rho_dense / rho_light, 1.0 / d as f64)
}

/// Smoothing-length guess (support radius) for a lattice of spacing `dx` in `D` dimensions
/// at the default neighbour number; the solver iterates from it.
pub fn h_guess<const D: usize>(dx: f64) -> f64 {
    math::powf(default_neighbours(D) / ball_factor(D), 1.0 / D as f64) * dx
}

/// Append particles of mass `mass` at `points`, sampling the problem's initial state there
/// (u = p / ((gamma - 1) rho)), with the h guess of lattice spacing `dx`.
pub fn sample<const D: usize, P: Problem<D> + ?Sized>(
    out: &mut Particles<D>,
    problem: &P,
    points: &[Vector<D>],
    mass: f64,
    dx: f64,
) {
    let g1 = problem.gamma() - 1.0;
    let h = h_guess::<D>(dx);
    for x in points {
        let State { rho, v, p, tag } = problem.initial(x);
        out.push(*x, v, mass, p / (g1 * rho), h, tag);
    }
}
