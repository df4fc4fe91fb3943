//! Uniform flow, conservation, thread-count independence, failure reports.

use crate::common;
use hydro::math;

use std::f64::consts::PI;
use std::ops::ControlFlow;

use common::{advance, mesh_of};
use fvm::{Config, Domain, Element, FailureReason, Mesh, Stepper, Totals, Vector};
use problems::kelvin_helmholtz::KelvinHelmholtz;
use problems::shock_tube::ShockTube;

/// Largest relative change of the cells' conserved variables from `start`.
fn max_change<const D: usize>(m: &Mesh<D>, start: &[fvm::Cons<D>]) -> f64 {
    m.conserved()
        .iter()
        .zip(start)
        .map(|(a, b)| {
            let dm = (a.m - b.m).norm() / (b.m.norm() + b.rho);
            ((a.rho - b.rho) / b.rho)
                .abs()
                .max(dm)
                .max(((a.e - b.e) / b.e).abs())
        })
        .fold(0.0, f64::max)
}

fn uniform<const D: usize>(v: [f64; 3], n: usize) -> f64 {
    let d = Domain::periodic(Vector::<D>::repeat(-0.5), Vector::<D>::repeat(0.5));
    let vel = Vector::<D>::from_fn(|k, _| v[k]);
    let mut m = Mesh::new(d, 1.4, n, &Config::default(), |_: &Vector<D>| {
        (1.3, vel, 0.7, 0)
    })
    .unwrap();
    let start = m.conserved().to_vec();
    advance(&mut m, 0.2);
    assert!(m.steps() > 5);
    max_change(&m, &start)
}

#[test]
fn uniform_flow_stays_uniform() {
    let e1 = uniform::<1>([0.7, 0.0, 0.0], 64);
    let e2 = uniform::<2>([0.7, -1.9, 0.0], 32);
    let e3 = uniform::<3>([0.7, -1.9, 0.3], 12);
    eprintln!("uniform flow: largest relative change 1D {e1:e}, 2D {e2:e}, 3D {e3:e}");
    for e in [e1, e2, e3] {
        assert!(e <= 1e-15, "{e}");
    }
}

#[track_caller]
fn assert_conserved(a: &Totals, b: &Totals, momentum_scale: f64, tol: f64) -> [f64; 3] {
    let dm = ((a.mass - b.mass) / b.mass).abs();
    let dp = (0..3)
        .map(|k| (a.momentum[k] - b.momentum[k]).abs() / momentum_scale)
        .fold(0.0, f64::max);
    let de = ((a.energy - b.energy) / b.energy).abs();
    assert!(
        dm < tol && dp < tol && de < tol,
        "mass {dm:e}, momentum {dp:e}, energy {de:e}"
    );
    [dm, dp, de]
}

/// Sum over cells of rho |v| times the cell volume: the scale of the momentum error.
fn momentum_scale<const D: usize>(m: &Mesh<D>) -> f64 {
    let vol: f64 = m.cell_size().iter().product();
    m.conserved().iter().map(|u| u.m.norm() * vol).sum()
}

#[test]
fn periodic_runs_conserve_mass_momentum_energy() {
    // 1D: the Sod tube (periodic, with its seam) through shocks and rarefactions
    let sod = ShockTube::sod();
    let mut m = mesh_of(&sod, 200);
    let t0 = m.totals();
    advance(&mut m, 0.2);
    let scale = momentum_scale(&m);
    let e1 = assert_conserved(&m.totals(), &t0, scale, 1e-13);
    // 2D: Kelvin-Helmholtz shear layers
    let kh = KelvinHelmholtz::default();
    let mut m = mesh_of(&kh, 64);
    let t0 = m.totals();
    advance(&mut m, 0.5);
    let e2 = assert_conserved(&m.totals(), &t0, momentum_scale(&m), 1e-13);
    // 3D: a moving density and pressure blob
    let d = Domain::periodic(Vector::<3>::zeros(), Vector::<3>::repeat(1.0));
    let mut m = Mesh::new(d, 5.0 / 3.0, 16, &Config::default(), |x: &Vector<3>| {
        let r2 = (x - Vector::<3>::repeat(0.5)).norm_squared();
        let bump = math::exp(-r2 / 0.02);
        (
            1.0 + 2.0 * bump,
            Vector::<3>::new(0.5, -0.2, 0.1),
            1.0 + 5.0 * bump,
            0,
        )
    })
    .unwrap();
    let t0 = m.totals();
    advance(&mut m, 0.3);
    let e3 = assert_conserved(&m.totals(), &t0, momentum_scale(&m), 1e-13);
    eprintln!("conservation (relative mass, momentum, energy): 1D {e1:?}, 2D {e2:?}, 3D {e3:?}");
}

fn kh_cells(threads: usize, ambient: Option<usize>) -> Vec<fvm::Cons<2>> {
    let kh = KelvinHelmholtz::default();
    let cfg = Config {
        threads,
        ..Config::default()
    };
    let run = || {
        let mut m = Mesh::new(kh_domain(&kh), 5.0 / 3.0, 128, &cfg, |x: &Vector<2>| {
            let s = problems::Problem::initial(&kh, x);
            (s.rho, s.v, s.p, s.tag)
        })
        .unwrap();
        advance(&mut m, 0.05);
        m.conserved().to_vec()
    };
    match ambient {
        Some(k) => rayon::ThreadPoolBuilder::new()
            .num_threads(k)
            .build()
            .unwrap()
            .install(run),
        None => run(),
    }
}

fn kh_domain(kh: &KelvinHelmholtz) -> Domain<2> {
    problems::Problem::domain(kh)
}

#[test]
fn one_and_two_threads_give_identical_cells() {
    // 128 rows in 4 tasks of 32
    let one = kh_cells(0, Some(1));
    let two = kh_cells(0, Some(2));
    assert!(one == two, "ambient pools of 1 and 2 threads differ");
    let own = kh_cells(2, None);
    assert!(one == own, "a mesh with its own 2-thread pool differs");
    // 3D as well (32^3: 1024 rows in 8 tasks of 128)
    let d = Domain::periodic(Vector::<3>::zeros(), Vector::<3>::repeat(1.0));
    let run = |k: usize| {
        let cfg = Config {
            threads: k,
            ..Config::default()
        };
        let mut m = Mesh::new(d, 1.4, 32, &cfg, |x: &Vector<3>| {
            let s = math::sin(2.0 * PI * x[0]) * math::cos(2.0 * PI * x[2]);
            (
                1.0 + 0.5 * s,
                Vector::<3>::new(0.1, s, -0.2),
                1.0 + 0.3 * s,
                0,
            )
        })
        .unwrap();
        advance(&mut m, 0.05);
        m.conserved().to_vec()
    };
    assert!(run(1) == run(2), "3D: 1 and 2 threads differ");
}

#[test]
fn open_axes_are_outflow_boundaries() {
    // a uniform flow through an open (non-periodic) box stays uniform
    let d = Domain::new(
        Vector::<2>::zeros(),
        Vector::<2>::new(1.0, 0.5),
        [false, true],
    );
    let mut m = Mesh::new(d, 1.4, 32, &Config::default(), |_: &Vector<2>| {
        (1.0, Vector::<2>::new(0.4, 0.2), 1.0, 0)
    })
    .unwrap();
    assert_eq!(m.cells(), [32, 16]);
    let start = m.conserved().to_vec();
    advance(&mut m, 0.5);
    assert!(max_change(&m, &start) <= 1e-15);
    // a Sod tube on an open [0, 1] leaves through the ends without reflections before the
    // waves reach them
    let sod = ShockTube::sod();
    let d1 = Domain::new(Vector::<1>::new(0.0), Vector::<1>::new(1.0), [false]);
    let mut m = Mesh::new(d1, 1.4, 400, &Config::default(), |x: &Vector<1>| {
        let s = problems::Problem::initial(&sod, x);
        (s.rho, s.v, s.p, s.tag)
    })
    .unwrap();
    let start = m.snapshot();
    advance(&mut m, 0.2);
    let l1 = problems::Problem::measure(&sod, &m.snapshot(), &start)["l1_rho"];
    assert!(l1 < 0.01, "{l1}");
}

#[test]
fn failures_and_bad_input_are_reported() {
    let d = Domain::periodic(Vector::<1>::new(0.0), Vector::<1>::new(1.0));
    let err = Mesh::new(d, 1.4, 16, &Config::default(), |x: &Vector<1>| {
        (
            if x[0] > 0.5 { -1.0 } else { 1.0 },
            Vector::<1>::zeros(),
            1.0,
            0,
        )
    })
    .err()
    .expect("negative density is rejected");
    assert!(err.to_string().contains("non-positive density"), "{err}");
    assert!(
        Mesh::new(d, 1.0, 16, &Config::default(), |_: &Vector<1>| {
            (1.0, Vector::<1>::zeros(), 1.0, 0)
        })
        .is_err()
    );
    // a violent collision with an absurd CFL number: the run stops with a cell-level reason
    let cfg = Config {
        cfl: 1.0,
        ..Config::default()
    };
    let mut m = Mesh::new(d, 1.4, 64, &cfg, |x: &Vector<1>| {
        let u = if x[0] < 0.5 { 1e3 } else { -1e3 };
        (1.0, Vector::<1>::new(u), 1e-6, 0)
    })
    .unwrap();
    let mut last = 0;
    let mut progress = |s: &fvm::Status| {
        last = s.step;
        ControlFlow::Continue(())
    };
    match m.advance_until(1.0, &mut progress) {
        Ok(_) => panic!("expected a failure"),
        Err(f) => {
            eprintln!("expected failure: {f}");
            assert_eq!(f.step, last + 1);
            assert_eq!(m.steps(), last);
            assert_eq!(m.time(), f.t);
            match f.reason {
                FailureReason::NonPositivePressure { at, .. }
                | FailureReason::NonPositiveDensity { at, .. }
                | FailureReason::NonFinite { at, .. } => assert!(matches!(at, Element::Cell(_))),
                r => panic!("unexpected reason {r}"),
            }
        }
    }
}
