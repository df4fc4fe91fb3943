//! Per force evaluation, the pairwise schemes conserve momentum and total energy to round-off.

use sph::{Domain, Particles, Simulation, SolverConfig, Vector};

/// Deterministic uniform numbers in [0, 1).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Random positions in a periodic unit box, random velocities, energies and masses
/// (masses vary by 2x so that pair symmetry is not an accident of equal masses).
fn random_set<const D: usize>(n: usize, seed: u64) -> (Particles<D>, Domain<D>) {
    let mut rng = Lcg(seed);
    let mut p = Particles::default();
    for _ in 0..n {
        let x = Vector::<D>::from_fn(|_, _| rng.next());
        let v = Vector::<D>::from_fn(|_, _| rng.next() - 0.5);
        p.push(
            x,
            v,
            (1.0 + rng.next()) / n as f64,
            0.5 + rng.next(),
            0.0,
            0,
        );
    }
    (
        p,
        Domain::periodic(Vector::<D>::zeros(), Vector::<D>::repeat(1.0)),
    )
}

fn check<const D: usize>(n: usize, cfg: &SolverConfig) {
    let (p, domain) = random_set::<D>(n, 17 + D as u64);
    let (v, m) = (p.v.clone(), p.m.clone());
    let sim = Simulation::new(p, domain, 5.0 / 3.0, cfg).expect("valid set-up");
    let (a, dudt) = sim.rates();
    let mut mom = Vector::<D>::zeros();
    let mut mom_scale = 0.0;
    let (mut de, mut de_scale) = (0.0, 0.0);
    for i in 0..n {
        mom += a[i] * m[i];
        mom_scale += m[i] * a[i].norm();
        let work = m[i] * v[i].dot(&a[i]);
        de += work + m[i] * dudt[i];
        de_scale += work.abs() + (m[i] * dudt[i]).abs();
    }
    assert!(
        mom_scale > 0.0 && de_scale > 0.0,
        "forces vanish: test would be empty"
    );
    assert!(
        mom.norm() < 1e-13 * mom_scale,
        "D={D}: momentum {mom:?} vs {mom_scale}"
    );
    assert!(
        de.abs() < 1e-13 * de_scale,
        "D={D}: energy {de} vs {de_scale}"
    );
}

#[test]
fn ssph_conserves_momentum_and_energy() {
    let cfg = SolverConfig::default();
    check::<1>(200, &cfg);
    check::<2>(600, &cfg);
    check::<3>(1500, &cfg);
}

#[test]
fn results_independent_of_thread_count() {
    let run = |threads| {
        let (p, domain) = random_set::<2>(800, 5);
        let cfg = SolverConfig {
            threads,
            ..Default::default()
        };
        let mut sim = Simulation::new(p, domain, 1.4, &cfg).unwrap();
        sim.advance_to(0.02, &mut |_| {}).unwrap();
        sim.snapshot()
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a, b, "1 and 2 threads must agree bit for bit");
}
