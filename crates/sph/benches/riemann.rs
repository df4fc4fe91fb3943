//! Throughput of GSPH's pair Riemann solver (`star_pu`) on three families of pair states, in
//! solves per second: neighbours of a smooth flow (relative jumps of 1e-3, like Gresho's),
//! moderate jumps (10 %), and strong shocks and rarefactions (density and pressure ratios up
//! to 1e3 and velocity jumps up to twice the sound speed, like a blast front's pairs). Each family is a fixed list of 4096 pairs, so the numbers compare
//! builds directly.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use sph::riemann::{Primitive, star_pu};

/// (left, c_left, right, c_right) for `n` pairs of states around rho = 1, p = 1 (gamma = 5/3),
/// the right state's density and pressure those of the left one times a factor log-uniform in
/// [1 / (1 + jump), 1 + jump], its velocity up to `mach` sound speeds from the left one's.
fn pairs(n: usize, jump: f64, mach: f64, seed: u64) -> Vec<(Primitive, f64, Primitive, f64)> {
    let gamma = 5.0 / 3.0;
    let mut rng = sph::rng::Lcg(seed);
    let factor = |r: &mut sph::rng::Lcg| {
        let s = 2.0 * r.next_f64() - 1.0;
        sph::math::powf(1.0 + jump, s)
    };
    (0..n)
        .map(|_| {
            let l = Primitive::new(factor(&mut rng), 0.0, factor(&mut rng));
            let c_l = (gamma * l.p / l.rho).sqrt();
            let du = mach * c_l * (2.0 * rng.next_f64() - 1.0);
            let r = Primitive::new(l.rho * factor(&mut rng), du, l.p * factor(&mut rng));
            let c_r = (gamma * r.p / r.rho).sqrt();
            (l, c_l, r, c_r)
        })
        .collect()
}

fn riemann(c: &mut Criterion) {
    let gamma = 5.0 / 3.0;
    let mut g = c.benchmark_group("star_pu");
    for (name, jump, mach) in [
        ("smooth_1e-3", 1e-3, 1e-3),
        ("moderate_0.1", 0.1, 0.1),
        ("strong_1e3", 1e3, 2.0),
    ] {
        let set = pairs(4096, jump, mach, 2024);
        g.throughput(Throughput::Elements(set.len() as u64));
        g.bench_function(BenchmarkId::new("solves", name), |b| {
            b.iter(|| {
                let mut acc = 0.0;
                for &(l, c_l, r, c_r) in &set {
                    let (p, u) = star_pu(
                        std::hint::black_box(l),
                        c_l,
                        std::hint::black_box(r),
                        c_r,
                        gamma,
                    );
                    acc += p + u;
                }
                acc
            })
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).warm_up_time(std::time::Duration::from_secs(1))
        .measurement_time(std::time::Duration::from_secs(3));
    targets = riemann
}
criterion_main!(benches);
