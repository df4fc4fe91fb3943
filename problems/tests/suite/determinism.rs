//! The same problem run with 1 and 2 threads gives bit-identical snapshots, for every scheme.

use crate::common;

use problems::Problem;
use problems::blob::Blob;
use problems::gresho::Gresho;
use problems::kelvin_helmholtz::KelvinHelmholtz;
use problems::sedov::Sedov;
use problems::shock_tube::ShockTube;
use problems::square::Square;
use sph::{LimiterKind, SchemeKind, SolverConfig};

fn snapshots<const D: usize, P: Problem<D>>(p: &P, n: usize, t: f64) {
    for &scheme in SchemeKind::ALL {
        let run = |threads| {
            let cfg = SolverConfig {
                scheme,
                limiter: (scheme == SchemeKind::Gsph).then_some(LimiterKind::VanLeer),
                threads,
                ..Default::default()
            };
            common::run(p, n, &cfg, t).unwrap().1
        };
        let (a, b) = (run(1), run(2));
        assert!(!a.is_empty() && a.t == t);
        assert_eq!(a, b, "{} {scheme}: 1 and 2 threads differ", p.name());
    }
}

#[test]
fn sod_snapshots_identical_for_one_and_two_threads() {
    snapshots(&ShockTube::sod(), 400, 0.05);
}

#[test]
fn two_dimensional_snapshots_identical_for_one_and_two_threads() {
    snapshots(&Gresho::default(), 24, 0.05);
    snapshots(&Square::default(), 16, 0.05);
    snapshots(&KelvinHelmholtz::default(), 32, 0.05);
}

#[test]
fn three_dimensional_snapshots_identical_for_one_and_two_threads() {
    // a few steps of the quick Sedov; one step of the smallest blob (24,309 particles)
    snapshots(&Sedov::default(), 12, 0.006);
    snapshots(&Blob::default(), 2, 0.01);
}
