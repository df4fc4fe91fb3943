//! Neighbour-list construction (`build_lists`), 1 and 2 threads. Throughput is reported in list
//! entries found (each unordered pair counts twice).
//!
//! Uniform radii: jittered periodic lattices. Varying radii: a 1D Sod-like tube (density ratio 8,
//! radius ratio 8) and a 3D dense ball inside a sparse lattice (spacing and radius ratio 8).

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use sph::domain::{Domain, Vector};
use sph::neighbours::{CellGrid, NeighbourList, build_lists};

/// Deterministic uniform numbers in `[0, 1)` (64-bit LCG, high bits).
fn lcg() -> impl FnMut() -> f64 {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Jittered lattice of `n` points per axis, spacing 1, in the periodic box `[0, n)^D`, axis 0
/// fastest in memory. Jitter is up to +-0.1 spacing per axis (deterministic LCG).
fn lattice<const D: usize>(n: usize) -> (Vec<Vector<D>>, Domain<D>) {
    let mut next = lcg();
    let total = n.pow(D as u32);
    let mut x = Vec::with_capacity(total);
    for i in 0..total {
        let mut rem = i;
        let mut p = Vector::<D>::zeros();
        for k in 0..D {
            p[k] = (rem % n) as f64 + 0.5 + 0.2 * (next() - 0.5);
            rem /= n;
        }
        x.push(p);
    }
    let domain = Domain::periodic(Vector::<D>::zeros(), Vector::<D>::repeat(n as f64));
    (x, domain)
}

/// 1D Sod-like tube: 800 particles with spacing 1/800 on `[-0.5, 0.5)` and 100 with spacing
/// 1/100 on `[0.5, 1.5)`, periodic on `[-0.5, 1.5)`; radius `1.2 * 3.5 * local spacing`.
fn sod_tube() -> (Vec<Vector<1>>, Vec<f64>, Domain<1>) {
    let mut x = Vec::new();
    let mut r = Vec::new();
    for (n, lo) in [(800usize, -0.5), (100, 0.5)] {
        let dx = 1.0 / n as f64;
        for i in 0..n {
            x.push(Vector::<1>::new(lo + (i as f64 + 0.5) * dx));
            r.push(1.2 * 3.5 * dx);
        }
    }
    let domain = Domain::periodic(Vector::<1>::new(-0.5), Vector::<1>::new(1.5));
    (x, r, domain)
}

/// 3D dense ball in a sparse lattice: periodic box `[0, 16)^3`, jittered lattice of spacing 1
/// outside the ball of radius 2 at the box centre, lattice of spacing 1/8 inside (about 21k
/// particles in all). Radius `0.36` (2.88 dense spacings) inside the ball; outside it grows
/// linearly with the distance from the ball over 3 spacings to `2.88` (a ratio of 8).
fn ball_in_lattice() -> (Vec<Vector<3>>, Vec<f64>, Domain<3>) {
    const SIDE: usize = 16;
    const BALL: f64 = 2.0;
    let (r_dense, r_sparse) = (0.36, 2.88);
    let centre = Vector::<3>::repeat(SIDE as f64 / 2.0);
    let mut next = lcg();
    let mut x = Vec::new();
    let mut r = Vec::new();
    for i in 0..SIDE.pow(3) {
        let p = Vector::<3>::new(
            (i % SIDE) as f64 + 0.5 + 0.2 * (next() - 0.5),
            (i / SIDE % SIDE) as f64 + 0.5 + 0.2 * (next() - 0.5),
            (i / (SIDE * SIDE)) as f64 + 0.5 + 0.2 * (next() - 0.5),
        );
        let dist = (p - centre).norm();
        if dist >= BALL {
            let s = ((dist - BALL) / 3.0).min(1.0);
            x.push(p);
            r.push(r_dense + (r_sparse - r_dense) * s);
        }
    }
    let m = 2 * 8 * BALL as usize;
    for i in 0..m.pow(3) {
        let a = |c: usize| (c as f64 + 0.5) / 8.0 - BALL;
        let p = centre + Vector::<3>::new(a(i % m), a(i / m % m), a(i / (m * m)));
        if (p - centre).norm() < BALL {
            x.push(p);
            r.push(r_dense);
        }
    }
    let domain = Domain::periodic(Vector::<3>::zeros(), Vector::<3>::repeat(SIDE as f64));
    (x, r, domain)
}

/// Reorder particles by the cells of the search for these radii, as the solver does.
fn cell_ordered<const D: usize>(
    x: Vec<Vector<D>>,
    r: Vec<f64>,
    domain: &Domain<D>,
) -> (Vec<Vector<D>>, Vec<f64>) {
    let mut grid = CellGrid::<D>::new();
    grid.build_for(&x, &r, domain);
    let order = grid.cell_order();
    (
        order.iter().map(|&i| x[i as usize]).collect(),
        order.iter().map(|&i| r[i as usize]).collect(),
    )
}

fn bench_lists<const D: usize>(
    c: &mut Criterion,
    name: &str,
    x: &[Vector<D>],
    h: &[f64],
    domain: &Domain<D>,
) {
    let mut grid = CellGrid::<D>::new();
    let mut nl = NeighbourList::default();
    build_lists(&mut grid, x, h, domain, &mut nl);
    let pairs = nl.pairs() as u64;

    let mut group = c.benchmark_group(format!("build_lists/{name}"));
    group.throughput(Throughput::Elements(pairs));
    for threads in [1usize, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool");
        group.bench_function(BenchmarkId::new("threads", threads), |b| {
            pool.install(|| {
                b.iter(|| {
                    build_lists(&mut grid, black_box(x), h, domain, &mut nl);
                    black_box(nl.pairs())
                })
            })
        });
    }
    group.finish();
}

fn bench_lattice<const D: usize>(
    c: &mut Criterion,
    name: &str,
    n: usize,
    radius: f64,
    ordered: bool,
) {
    let (x, domain) = lattice::<D>(n);
    let h = vec![radius; x.len()];
    let (x, h) = if ordered {
        cell_ordered(x, h, &domain)
    } else {
        (x, h)
    };
    bench_lists(c, name, &x, &h, &domain);
}

fn neighbours(c: &mut Criterion) {
    bench_lattice::<1>(c, "1d_10k_r3.5", 10_000, 3.5, false);
    bench_lattice::<2>(c, "2d_128sq_r3.2", 128, 3.2, false);
    bench_lattice::<3>(c, "3d_32cube_r3.13", 32, 3.13, false);
    bench_lattice::<3>(c, "3d_32cube_r3.13_cell_ordered", 32, 3.13, true);

    let (x, h, domain) = sod_tube();
    bench_lists(c, "1d_sod_900_ratio8", &x, &h, &domain);
    let (x, h, domain) = ball_in_lattice();
    let (x, h) = cell_ordered(x, h, &domain);
    bench_lists(c, "3d_ball_in_lattice_ratio8_cell_ordered", &x, &h, &domain);
}

criterion_group!(benches, neighbours);
criterion_main!(benches);
