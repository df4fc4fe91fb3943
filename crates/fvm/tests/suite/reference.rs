//! The mesh's vectorised row passes against a plain per-cell implementation of the same
//! scheme (the per-cell functions of `fvm::hllc` and `fvm::state`, one cell and one face at a
//! time): one RK2 step must agree in every bit, on meshes whose rows are not a multiple of the
//! vector width and with open and periodic axes mixed.

use fvm::hllc::{face_flux_sloped, half_slope, hllc};
use fvm::{Config, Cons, Domain, Gas, Mesh, Prim, Stepper, Vector};
use hydro::math;

/// Flat index of the cell at coordinates `i`.
fn index<const D: usize>(n: &[usize; D], i: &[usize; D]) -> usize {
    (0..D).rev().fold(0, |c, d| c * n[d] + i[d])
}

fn coords<const D: usize>(n: &[usize; D], mut c: usize) -> [usize; D] {
    std::array::from_fn(|d| {
        let i = c % n[d];
        c /= n[d];
        i
    })
}

/// One Shu-Osher RK2 step of `dt`, cell by cell, from the mesh's current state.
fn reference_step<const D: usize>(m: &Mesh<D>, dt: f64) -> Vec<Cons<D>> {
    let (n, periodic, gas) = (m.cells(), m.domain().periodic, Gas::new(m.gamma()));
    let inv_dx: [f64; D] = std::array::from_fn(|d| 1.0 / m.cell_size()[d]);
    let len = m.len();
    // coordinate i + off along d: wrapped (periodic) or clamped (open)
    let shift = |d: usize, i: usize, off: isize| {
        let (k, j) = (n[d] as isize, i as isize + off);
        if periodic[d] {
            j.rem_euclid(k) as usize
        } else {
            j.clamp(0, k - 1) as usize
        }
    };
    let moved = |c: usize, d: usize, off: isize| {
        let mut i = coords(&n, c);
        i[d] = shift(d, i[d], off);
        index(&n, &i)
    };
    let at_top = |c: usize, d: usize| !periodic[d] && coords(&n, c)[d] + 1 == n[d];
    // L(w): the change of each cell per unit time
    let rate = |w: &[Prim<D>]| -> Vec<Cons<D>> {
        // the flux through the lower face of each cell along each axis
        let lower: Vec<[Cons<D>; D]> = (0..len)
            .map(|c| {
                std::array::from_fn(|d| {
                    let (l, dl) = if d == 0 {
                        // along axis 0 the ghost below an open edge has its own (zero) slope
                        let i = coords(&n, c)[0];
                        let cell = |off: isize| {
                            let mut k = coords(&n, c);
                            k[0] = shift(0, i, off);
                            w[index(&n, &k)]
                        };
                        (cell(-1), half_slope(&cell(-2), &cell(-1), &cell(0)))
                    } else {
                        let m1 = moved(c, d, -1);
                        let s = half_slope(&w[moved(m1, d, -1)], &w[m1], &w[moved(m1, d, 1)]);
                        (w[m1], s)
                    };
                    let dr = half_slope(&w[moved(c, d, -1)], &w[c], &w[moved(c, d, 1)]);
                    face_flux_sloped(&l, &dl, &w[c], &dr, d, &gas).0
                })
            })
            .collect();
        (0..len)
            .map(|c| {
                let mut du = Cons::<D>::zero();
                for d in 0..D {
                    let hi = if at_top(c, d) {
                        hllc(&w[c], &w[c], d, &gas)
                    } else {
                        lower[moved(c, d, 1)][d]
                    };
                    du = du.add_scaled(-inv_dx[d], &hi.sub(&lower[c][d]));
                }
                du
            })
            .collect()
    };
    let (u0, w0) = (m.conserved(), m.primitives());
    let l0 = rate(&w0);
    let u1: Vec<Cons<D>> = (0..len).map(|c| u0[c].add_scaled(dt, &l0[c])).collect();
    let w1: Vec<Prim<D>> = u1.iter().map(|u| u.prim(m.gamma())).collect();
    let l1 = rate(&w1);
    (0..len)
        .map(|c| {
            let s = u1[c].add_scaled(dt, &l1[c]);
            Cons {
                rho: 0.5 * (u0[c].rho + s.rho),
                m: (u0[c].m + s.m) * 0.5,
                e: 0.5 * (u0[c].e + s.e),
            }
        })
        .collect()
}

fn bits<const D: usize>(u: &[Cons<D>]) -> Vec<u64> {
    u.iter()
        .flat_map(|u| {
            std::iter::once(u.rho)
                .chain(u.m.iter().copied())
                .chain([u.e])
        })
        .map(f64::to_bits)
        .collect()
}

/// A few steps of the mesh, each compared with the per-cell step from the same state.
fn agrees<const D: usize>(mut m: Mesh<D>, steps: usize) {
    for step in 0..steps {
        let dt = m.next_dt();
        let want = reference_step(&m, dt);
        Stepper::step(&mut m, dt).unwrap();
        assert_eq!(bits(&m.conserved()), bits(&want), "step {step}");
        let w: Vec<Prim<D>> = want.iter().map(|u| u.prim(m.gamma())).collect();
        assert_eq!(m.primitives(), w);
    }
}

/// A smooth state with waves along every axis, sheared, plus a jump (a shock tube along
/// axis 0 and a contact along the others).
fn state<const D: usize>(x: &Vector<D>) -> (f64, Vector<D>, f64, u32) {
    let s = |k: usize| math::sin(2.0 * std::f64::consts::PI * (x[k] + 0.1 * k as f64));
    let jump = x[0] > 0.45;
    let rho = if jump { 0.3 } else { 1.0 } + 0.2 * (0..D).map(s).sum::<f64>().abs();
    let v = Vector::<D>::from_fn(|k, _| 0.4 * s((k + 1) % D) - if k == 0 { 0.2 } else { 0.0 });
    let p = if jump { 0.2 } else { 1.0 } + 0.1 * s(D - 1);
    (rho, v, p, 0)
}

fn mesh<const D: usize>(n: usize, periodic: [bool; D], size: [f64; D]) -> Mesh<D> {
    let d = Domain::new(Vector::<D>::zeros(), Vector::<D>::from(size), periodic);
    Mesh::new(d, 1.4, n, &Config::default(), state::<D>).unwrap()
}

#[test]
fn rows_agree_with_the_per_cell_scheme_1d() {
    for periodic in [false, true] {
        for n in [1, 2, 3, 5, 37] {
            agrees(mesh::<1>(n, [periodic], [1.0]), 3);
        }
    }
}

#[test]
fn rows_agree_with_the_per_cell_scheme_2d() {
    for periodic in [[false, false], [true, false], [false, true], [true, true]] {
        agrees(mesh::<2>(10, periodic, [1.3, 0.7]), 3);
        agrees(mesh::<2>(3, periodic, [1.0, 1.0]), 2);
    }
}

#[test]
fn rows_agree_with_the_per_cell_scheme_3d() {
    for periodic in [[false, true, false], [true, false, true]] {
        agrees(mesh::<3>(6, periodic, [1.0, 0.9, 1.2]), 2);
    }
}

/// Meshes large enough that a stage splits into several parallel tasks (runs of 64 rows in 2D,
/// of 16 planes in 3D) and, in 3D, into blocks of a few rows along axis 1 (4 rows at 512 cells
/// per row, the last block here of one row): the faces on their borders are computed on both
/// sides and must still agree with the per-cell scheme, on open and periodic axes, with one and
/// with two threads.
#[test]
fn rows_agree_across_tasks_and_blocks() {
    fn cells<const D: usize>(n: [f64; D], periodic: [bool; D], threads: usize) -> Mesh<D> {
        let d = Domain::new(Vector::<D>::zeros(), Vector::<D>::from(n), periodic);
        let cfg = Config {
            threads,
            ..Config::default()
        };
        Mesh::new(d, 1.4, 1, &cfg, state::<D>).unwrap()
    }
    for periodic in [[false, true], [true, false]] {
        for threads in [1, 2] {
            agrees(cells::<2>([64.0, 131.0], periodic, threads), 2);
        }
    }
    for periodic in [[false, false, true], [true, true, false]] {
        agrees(cells::<3>([512.0, 9.0, 35.0], periodic, 2), 1);
    }
}
