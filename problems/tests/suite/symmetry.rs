//! A 2D problem with its axes swapped (x <-> y, a reflection about the diagonal) gives the same
//! metrics to round-off: the solver has no preferred axis and the metrics follow the state.

use problems::gresho::Gresho;
use problems::kelvin_helmholtz::KelvinHelmholtz;
use problems::square::Square;
use problems::{Metrics, Problem};
use sph::{GradientKind, LimiterKind, SchemeKind, Simulation, Snapshot, SolverConfig, Vector};

fn swap(v: &Vector<2>) -> Vector<2> {
    Vector::<2>::new(v[1], v[0])
}

fn swap_snapshot(s: &Snapshot<2>) -> Snapshot<2> {
    Snapshot {
        x: s.x.iter().map(swap).collect(),
        v: s.v.iter().map(swap).collect(),
        ..s.clone()
    }
}

/// Metrics after `steps` steps of the problem as set up, and of its mirror image (measured
/// after mirroring back).
fn both<P: Problem<2>>(p: &P, n: usize, cfg: &SolverConfig, steps: u64) -> (Metrics, Metrics) {
    let run = |mirror: bool| {
        let mut scene = p.scene(n).unwrap();
        if mirror {
            let q = &mut scene.particles;
            q.x.iter_mut().for_each(|x| *x = swap(x));
            q.v.iter_mut().for_each(|v| *v = swap(v));
            scene.domain.lo = swap(&scene.domain.lo);
            scene.domain.hi = swap(&scene.domain.hi);
        }
        let mut sim = Simulation::new(scene.particles, scene.domain, scene.gamma, cfg).unwrap();
        let start = sim.snapshot();
        // a fixed number of steps: the same dt sequence up to round-off
        let t = (0..steps).fold(0.0, |t, _| {
            let t = t + sim.next_dt();
            sim.advance_to(t, &mut |_| {}).unwrap();
            t
        });
        assert!(t > 0.0);
        let (start, end) = if mirror {
            (swap_snapshot(&start), swap_snapshot(&sim.snapshot()))
        } else {
            (start, sim.snapshot())
        };
        p.measure(&end, &start)
    };
    (run(false), run(true))
}

fn assert_close(a: &Metrics, b: &Metrics, what: &str) {
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    for (k, &x) in a {
        let y = b[k];
        // sums run in another order in the mirror image: round-off, grown over the steps
        // and by the cancellations in the metrics (differences of O(1) fields)
        assert!(
            (x - y).abs() <= 1e-9 * x.abs().max(y.abs()).max(1.0),
            "{what} {k}: {x} vs mirrored {y}"
        );
    }
}

#[test]
fn mirrored_problems_give_the_same_metrics() {
    let configs = [
        SolverConfig::default(),
        SolverConfig {
            scheme: SchemeKind::Gsph,
            gradient: GradientKind::IIa,
            limiter: Some(LimiterKind::VanLeer),
            ..Default::default()
        },
    ];
    for cfg in &configs {
        let what = format!("{} {}", cfg.scheme, cfg.gradient);
        let (a, b) = both(&Gresho::default(), 24, cfg, 10);
        assert_close(&a, &b, &format!("gresho {what}"));
        let (a, b) = both(&Square::default(), 16, cfg, 10);
        assert_close(&a, &b, &format!("square {what}"));
        let (a, b) = both(&KelvinHelmholtz::default(), 32, cfg, 10);
        assert_close(&a, &b, &format!("kh {what}"));
    }
}
