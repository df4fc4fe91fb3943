//! Convergence against exact solutions: Sod (first order in L1 through the discontinuities)
//! and an advected density sine (second order where the flow is smooth).

use crate::common;
use hydro::math;

use std::f64::consts::PI;

use common::{advance, mesh_of, slope};
use fvm::{Config, Domain, Mesh, Vector};
use problems::Problem;
use problems::shock_tube::ShockTube;

#[test]
fn sod_converges_at_first_order() {
    let sod = ShockTube::sod();
    let ns = [400usize, 800, 1600];
    let mut l1 = Vec::new();
    for &n in &ns {
        let mut m = mesh_of(&sod, n);
        let start = m.snapshot();
        advance(&mut m, sod.t_end());
        let metrics = sod.measure(&m.snapshot(), &start);
        assert_eq!(metrics["n_measured"], n as f64, "cells in [0, 1]");
        eprintln!(
            "sod n = {n}: L1(rho) = {:.4e}, L1(u) = {:.4e}, steps = {}, fallback faces = {}",
            metrics["l1_rho"],
            metrics["l1_u"],
            m.steps(),
            m.counters().fallback_faces
        );
        l1.push(metrics["l1_rho"]);
    }
    let k = slope(&ns.map(|n| n as f64), &l1);
    eprintln!("sod L1(rho) slope {k:.3}");
    assert!(l1[0] <= 0.01, "L1(rho) at 400 cells = {}", l1[0]);
    assert!(l1[0] > l1[1] && l1[1] > l1[2]);
    assert!((0.75..1.25).contains(&k), "slope {k}");
}

/// rho = 1 + 0.2 sin(2 pi x) carried at v = 1 through one period of a periodic box at p = 1.
fn sine_error(n: usize) -> f64 {
    let d = Domain::periodic(Vector::<1>::new(0.0), Vector::<1>::new(1.0));
    let rho = |x: f64| 1.0 + 0.2 * math::sin(2.0 * PI * x);
    let mut m = Mesh::new(d, 1.4, n, &Config::default(), |x: &Vector<1>| {
        (rho(x[0]), Vector::<1>::new(1.0), 1.0, 0)
    })
    .unwrap();
    advance(&mut m, 1.0);
    let s = m.snapshot();
    (0..s.len())
        .map(|i| (s.rho[i] - rho(s.x[i][0] - 1.0)).abs())
        .sum::<f64>()
        / s.len() as f64
}

#[test]
fn advected_sine_converges_at_second_order() {
    let ns = [64usize, 128, 256];
    let err: Vec<f64> = ns.iter().map(|&n| sine_error(n)).collect();
    let k = slope(&ns.map(|n| n as f64), &err);
    eprintln!("advected sine: L1(rho) {err:?} at n = {ns:?}, slope {k:.3}");
    assert!(k > 1.8 && k < 2.3, "slope {k}");
}

/// 2D: a sine advected along the diagonal, v = (1, 1), over a quarter period (n = 32 is not
/// yet asymptotic: 32 -> 64 gives 1.2, 64 -> 128 gives 1.8 over a whole period).
#[test]
fn diagonal_sine_converges_at_second_order_2d() {
    let err = |n: usize| {
        let d = Domain::periodic(Vector::<2>::zeros(), Vector::<2>::repeat(1.0));
        let rho = |x: &Vector<2>| 1.0 + 0.2 * math::sin(2.0 * PI * (x[0] + x[1]));
        let mut m = Mesh::new(d, 1.4, n, &Config::default(), |x: &Vector<2>| {
            (rho(x), Vector::<2>::new(1.0, 1.0), 1.0, 0)
        })
        .unwrap();
        advance(&mut m, 0.25);
        let s = m.snapshot();
        let shift = Vector::<2>::new(0.25, 0.25);
        (0..s.len())
            .map(|i| (s.rho[i] - rho(&(s.x[i] - shift))).abs())
            .sum::<f64>()
            / s.len() as f64
    };
    let ns = [64usize, 128];
    let e: Vec<f64> = ns.iter().map(|&n| err(n)).collect();
    let k = slope(&ns.map(|n| n as f64), &e);
    eprintln!("diagonal sine 2D: L1(rho) {e:?} at n = {ns:?}, slope {k:.3}");
    assert!(k > 1.7 && k < 2.4, "slope {k}");
}
