//! One Shu-Osher RK2 step (two flux passes per axis and two gathers) of the mesh solver in 2D
//! and 3D, on one and two threads. Throughput in cells per second = cell-updates per second
//! (one RK2 step updates each cell once); divide by the thread count for per core.

use hydro::math;
use std::f64::consts::PI;
use std::hint::black_box;
use std::ops::ControlFlow;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use fvm::{Config, Domain, Mesh, Stepper, Vector};

/// Kelvin-Helmholtz-like shear layers with a v_y seed: every face is a genuine Riemann problem.
fn kh2(n: usize, threads: usize) -> Mesh<2> {
    let d = Domain::periodic(Vector::<2>::zeros(), Vector::<2>::repeat(1.0));
    let cfg = Config {
        threads,
        ..Config::default()
    };
    Mesh::new(d, 5.0 / 3.0, n, &cfg, |x: &Vector<2>| {
        let dense = x[1] > 0.25 && x[1] < 0.75;
        let vy = 0.025 * math::sin(4.0 * PI * x[0]);
        let (rho, vx) = if dense { (2.0, 0.5) } else { (1.0, -0.5) };
        (rho, Vector::<2>::new(vx, vy), 2.5, dense as u32)
    })
    .unwrap()
}

/// A smooth 3D flow with density and pressure variations.
fn wave3(n: usize, threads: usize) -> Mesh<3> {
    let d = Domain::periodic(Vector::<3>::zeros(), Vector::<3>::repeat(1.0));
    let cfg = Config {
        threads,
        ..Config::default()
    };
    Mesh::new(d, 5.0 / 3.0, n, &cfg, |x: &Vector<3>| {
        let s = |k: usize| math::sin(2.0 * PI * x[k]);
        let rho = 1.0 + 0.3 * s(0) * s(1);
        let v = Vector::<3>::new(0.5 * s(2), -0.3 * s(0), 0.2 * s(1));
        (rho, v, 1.0 + 0.2 * s(2), 0)
    })
    .unwrap()
}

fn step<const D: usize>(m: &mut Mesh<D>) {
    let t = m.time() + m.next_dt();
    m.advance_until(t, &mut |_| ControlFlow::Continue(()))
        .unwrap();
    black_box(m.conserved()[0]);
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("rk2_step");
    g.sample_size(20);
    for threads in [1usize, 2] {
        let mut m = kh2(256, threads);
        g.throughput(Throughput::Elements(m.len() as u64));
        g.bench_function(format!("2d_256x256_t{threads}"), |b| {
            b.iter(|| step(&mut m))
        });
        let mut m = wave3(48, threads);
        g.throughput(Throughput::Elements(m.len() as u64));
        g.bench_function(format!("3d_48x48x48_t{threads}"), |b| {
            b.iter(|| step(&mut m))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
