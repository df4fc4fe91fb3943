//! Time a few RK2 steps of a 2D shear-layer mesh: `cargo run -p fvm --release --example steps -- N STEPS`.
use fvm::{Config, Domain, Mesh, Vector};
use std::f64::consts::PI;
fn main() {
    let a: Vec<usize> = std::env::args()
        .skip(1)
        .map(|s| s.parse().unwrap())
        .collect();
    let (n, steps) = (
        a.first().copied().unwrap_or(256),
        a.get(1).copied().unwrap_or(10),
    );
    let d = Domain::periodic(Vector::<2>::zeros(), Vector::<2>::repeat(1.0));
    let cfg = Config {
        threads: 1,
        ..Config::default()
    };
    let mut m = Mesh::new(d, 5.0 / 3.0, n, &cfg, |x: &Vector<2>| {
        let dense = x[1] > 0.25 && x[1] < 0.75;
        let (rho, vx) = if dense { (2.0, 0.5) } else { (1.0, -0.5) };
        (
            rho,
            Vector::<2>::new(vx, 0.025 * (4.0 * PI * x[0]).sin()),
            2.5,
            0,
        )
    })
    .unwrap();
    let t0 = std::time::Instant::now();
    for _ in 0..steps {
        let t = m.time() + m.next_dt();
        m.advance_to(t, &mut |_| {}).unwrap();
    }
    let s = t0.elapsed().as_secs_f64();
    println!(
        "{} cells x {} steps in {:.3} s: {:.3e} cell-updates/s",
        m.len(),
        steps,
        s,
        (m.len() * steps) as f64 / s
    );
}
