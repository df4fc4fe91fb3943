//! Throughput of the per-step passes, for SSPH and GSPH: a whole force evaluation (neighbour
//! search, h solve, density, gradients, forces) and the force pass alone, reported as pair
//! interactions per second, and in 2D whole KDK steps (particle updates per second).

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use sph::{Domain, Particles, SchemeKind, Simulation, SolverConfig, Vector};

/// Perturbed lattice with `per_axis` particles per unit length in a periodic unit box.
fn lattice<const D: usize>(per_axis: usize) -> (Particles<D>, Domain<D>) {
    let n = per_axis.pow(D as u32);
    let dx = 1.0 / per_axis as f64;
    let mut p = Particles::default();
    let mut rng = sph::rng::Lcg(12345);
    let mut rnd = || rng.next_f64() - 0.5;
    for k in 0..n {
        let mut x = Vector::<D>::zeros();
        let mut rest = k;
        for a in 0..D {
            x[a] = ((rest % per_axis) as f64 + 0.5 + 0.2 * rnd()) * dx;
            rest /= per_axis;
        }
        let v = Vector::<D>::from_fn(|_, _| 0.1 * rnd());
        p.push(x, v, 1.0 / n as f64, 1.0, 0.0, 0);
    }
    (
        p,
        Domain::periodic(Vector::<D>::zeros(), Vector::<D>::repeat(1.0)),
    )
}

/// The force pass and the whole evaluation of `scheme` on a `per_axis`^D lattice; with `step`
/// also whole KDK steps (the state advances from one iteration to the next).
fn bench_dim<const D: usize>(
    c: &mut Criterion,
    scheme: SchemeKind,
    per_axis: usize,
    threads: usize,
    step: bool,
) {
    let (p, domain) = lattice::<D>(per_axis);
    let n = p.len();
    let cfg = SolverConfig {
        scheme,
        threads,
        ..Default::default()
    };
    let mut sim = Simulation::new(p, domain, 5.0 / 3.0, &cfg).expect("valid set-up");
    let pairs = sim.recompute_forces();
    let label = format!("{D}d_n{n}_t{threads}");
    let mut g = c.benchmark_group(scheme.name());
    g.throughput(Throughput::Elements(pairs));
    g.bench_function(BenchmarkId::new("force_pass", &label), |b| {
        b.iter(|| sim.recompute_forces())
    });
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function(BenchmarkId::new("full_evaluation_particles", &label), |b| {
        b.iter(|| sim.recompute().expect("healthy state"))
    });
    if step {
        g.bench_function(BenchmarkId::new("step_particles", &label), |b| {
            b.iter(|| {
                let t = sim.time() + sim.next_dt();
                sim.advance_to(t, &mut |_| {}).expect("healthy run")
            })
        });
    }
    g.finish();
}

fn benches(c: &mut Criterion) {
    for threads in [1, 2] {
        for scheme in [SchemeKind::Ssph, SchemeKind::Gsph] {
            bench_dim::<1>(c, scheme, 4096, threads, false);
            bench_dim::<2>(c, scheme, 96, threads, true);
            bench_dim::<3>(c, scheme, 24, threads, false);
        }
    }
}

criterion_group! {
    name = hot;
    config = Criterion::default().sample_size(20).warm_up_time(std::time::Duration::from_secs(1))
        .measurement_time(std::time::Duration::from_secs(3));
    targets = benches
}
criterion_main!(hot);
