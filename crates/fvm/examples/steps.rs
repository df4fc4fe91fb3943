//! Time RK2 steps of the mesh solver and fingerprint the result:
//! `cargo run -p fvm --release --example steps -- DIM N STEPS THREADS`
//! (defaults `2 256 10 1`). DIM 2 is a Kelvin-Helmholtz-like shear layer on N^2 cells, DIM 3 a
//! smooth periodic flow on N^3. Prints the median time of one step over STEPS steps (after one
//! warm-up step), the cell-updates per second from it, and a hash of the bits of every conserved
//! value (equal hashes: bitwise equal results).

use hydro::math;
use std::f64::consts::PI;
use std::ops::ControlFlow;

use fvm::{Config, Domain, Mesh, Vector};
use hydro::Stepper;

fn kh2(n: usize, cfg: &Config) -> Mesh<2> {
    let d = Domain::periodic(Vector::<2>::zeros(), Vector::<2>::repeat(1.0));
    Mesh::new(d, 5.0 / 3.0, n, cfg, |x: &Vector<2>| {
        let dense = x[1] > 0.25 && x[1] < 0.75;
        let (rho, vx) = if dense { (2.0, 0.5) } else { (1.0, -0.5) };
        let vy = 0.025 * math::sin(4.0 * PI * x[0]);
        (rho, Vector::<2>::new(vx, vy), 2.5, dense as u32)
    })
    .unwrap()
}

fn wave3(n: usize, cfg: &Config) -> Mesh<3> {
    let d = Domain::periodic(Vector::<3>::zeros(), Vector::<3>::repeat(1.0));
    Mesh::new(d, 5.0 / 3.0, n, cfg, |x: &Vector<3>| {
        let s = |k: usize| math::sin(2.0 * PI * x[k]);
        let rho = 1.0 + 0.3 * s(0) * s(1);
        let v = Vector::<3>::new(0.5 * s(2), -0.3 * s(0), 0.2 * s(1));
        (rho, v, 1.0 + 0.2 * s(2), 0)
    })
    .unwrap()
}

fn run<const D: usize>(mut m: Mesh<D>, steps: usize) {
    let one = |m: &mut Mesh<D>| {
        let t = m.time() + m.next_dt();
        let t0 = std::time::Instant::now();
        m.advance_until(t, &mut |_| ControlFlow::Continue(()))
            .unwrap();
        t0.elapsed().as_secs_f64()
    };
    one(&mut m);
    let mut times: Vec<f64> = (0..steps).map(|_| one(&mut m)).collect();
    times.sort_by(f64::total_cmp);
    let med = times[times.len() / 2];
    // FNV-1a over the bits of every conserved value, in cell order
    let mut h = 0xcbf29ce484222325u64;
    for u in m.conserved() {
        for x in std::iter::once(u.rho)
            .chain(u.m.iter().copied())
            .chain([u.e])
        {
            h = (h ^ x.to_bits()).wrapping_mul(0x100000001b3);
        }
    }
    println!(
        "{}D {} cells, {} threads: median step {:.4} s (min {:.4}) = {:.3e} cell-updates/s; hash {h:016x}",
        D,
        m.len(),
        m.threads(),
        med,
        times[0],
        m.len() as f64 / med,
    );
}

fn main() {
    let a: Vec<usize> = std::env::args()
        .skip(1)
        .map(|s| s.parse().expect("integer arguments"))
        .collect();
    let arg = |i: usize, def: usize| a.get(i).copied().unwrap_or(def);
    let (dim, n, steps, threads) = (arg(0, 2), arg(1, 256), arg(2, 10), arg(3, 1));
    let cfg = Config {
        threads,
        ..Config::default()
    };
    match dim {
        2 => run(kh2(n, &cfg), steps),
        3 => run(wave3(n, &cfg), steps),
        _ => panic!("DIM is 2 or 3"),
    }
}
