//! Neighbour-list construction (`build_lists`) on jittered periodic lattices, 1 and 2 threads.
//! Throughput is reported in list entries found (each unordered pair counts twice).

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use sph::domain::{Domain, Vector};
use sph::neighbours::{CellGrid, NeighbourList, build_lists};

/// Jittered lattice of `n` points per axis, spacing 1, in the periodic box `[0, n)^D`, axis 0
/// fastest in memory. Jitter is up to +-0.1 spacing per axis (deterministic LCG).
fn lattice<const D: usize>(n: usize) -> (Vec<Vector<D>>, Domain<D>) {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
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

fn bench_case<const D: usize>(
    c: &mut Criterion,
    name: &str,
    n: usize,
    radius: f64,
    cell_ordered: bool,
) {
    let (mut x, domain) = lattice::<D>(n);
    let mut grid = CellGrid::<D>::new();
    if cell_ordered {
        grid.build(&x, radius, &domain);
        x = grid.cell_order().iter().map(|&i| x[i as usize]).collect();
    }
    let h = vec![radius; x.len()];
    let mut nl = NeighbourList::default();
    build_lists(&mut grid, &x, &h, &domain, &mut nl);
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
                    build_lists(&mut grid, black_box(&x), &h, &domain, &mut nl);
                    black_box(nl.pairs())
                })
            })
        });
    }
    group.finish();
}

fn neighbours(c: &mut Criterion) {
    bench_case::<1>(c, "1d_10k_r3.5", 10_000, 3.5, false);
    bench_case::<2>(c, "2d_128sq_r3.2", 128, 3.2, false);
    bench_case::<3>(c, "3d_32cube_r3.13", 32, 3.13, false);
    bench_case::<3>(c, "3d_32cube_r3.13_cell_ordered", 32, 3.13, true);
}

criterion_group!(benches, neighbours);
criterion_main!(benches);
