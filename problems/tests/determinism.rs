//! The same problem run with 1 and 2 threads gives bit-identical snapshots, for every scheme.

use problems::Problem;
use problems::shock_tube::ShockTube;
use sph::{LimiterKind, SchemeKind, Simulation, SolverConfig};

fn run(threads: usize, scheme: SchemeKind) -> sph::Snapshot<1> {
    let p = ShockTube::sod();
    let scene = p.scene(400).unwrap();
    let cfg = SolverConfig {
        scheme,
        limiter: (scheme == SchemeKind::Gsph).then_some(LimiterKind::VanLeer),
        threads,
        ..Default::default()
    };
    let mut sim = Simulation::new(scene.particles, scene.domain, scene.gamma, &cfg).unwrap();
    sim.advance_to(0.05, &mut |_| {}).unwrap();
    sim.snapshot()
}

#[test]
fn sod_snapshots_identical_for_one_and_two_threads() {
    for &scheme in SchemeKind::ALL {
        let (a, b) = (run(1, scheme), run(2, scheme));
        assert!(!a.is_empty() && a.t == 0.05);
        assert_eq!(a, b, "{scheme}: 1 and 2 threads differ");
    }
}
