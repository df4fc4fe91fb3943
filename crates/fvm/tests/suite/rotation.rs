//! The 2D Gresho and Kelvin-Helmholtz set-ups turned by 90 degrees give the same cells and the
//! same metrics to round-off: the unsplit scheme treats the axes alike.

use crate::common;

use common::advance;
use fvm::{Config, Mesh, Snapshot, Vector};
use problems::Problem;
use problems::gresho::Gresho;
use problems::kelvin_helmholtz::KelvinHelmholtz;

/// R (x, y) = (-y, x).
fn rot(x: &Vector<2>) -> Vector<2> {
    Vector::<2>::new(-x[1], x[0])
}

fn unrot(x: &Vector<2>) -> Vector<2> {
    Vector::<2>::new(x[1], -x[0])
}

/// Runs the problem and its rotated copy to `t`; returns both snapshots, the rotated one
/// turned back (cells matched by position, velocities rotated back), and the start.
fn both<P: Problem<2>>(p: &P, n: usize, t: f64) -> (Snapshot<2>, Snapshot<2>, Snapshot<2>) {
    let dom = p.domain();
    let cfg = Config::default();
    let mut a = Mesh::new(dom, p.gamma(), n, &cfg, |x: &Vector<2>| {
        let s = p.initial(x);
        (s.rho, s.v, s.p, s.tag)
    })
    .unwrap();
    let mut b = Mesh::new(dom, p.gamma(), n, &cfg, |x: &Vector<2>| {
        let mut y = unrot(x);
        dom.wrap(&mut y);
        let s = p.initial(&y);
        (s.rho, rot(&s.v), s.p, s.tag)
    })
    .unwrap();
    let start = a.snapshot();
    advance(&mut a, t);
    advance(&mut b, t);
    assert_eq!(a.steps(), b.steps());
    let (sa, sb) = (a.snapshot(), b.snapshot());
    // cell of b at R x for each cell of a
    let dx = a.cell_size();
    let [nx, _] = a.cells();
    let mut back = sa.clone();
    for i in 0..sa.len() {
        let mut y = rot(&sa.x[i]);
        dom.wrap(&mut y);
        let ix = ((y[0] - dom.lo[0]) / dx[0]).floor() as usize;
        let iy = ((y[1] - dom.lo[1]) / dx[1]).floor() as usize;
        let j = ix + nx * iy;
        assert!((sb.x[j] - y).norm() < 1e-9, "cell match");
        back.v[i] = unrot(&sb.v[j]);
        back.rho[i] = sb.rho[j];
        back.p[i] = sb.p[j];
        back.u[i] = sb.u[j];
        back.m[i] = sb.m[j];
    }
    (sa, back, start)
}

fn largest_difference(a: &Snapshot<2>, b: &Snapshot<2>) -> f64 {
    (0..a.len())
        .map(|i| {
            let dv = (a.v[i] - b.v[i]).norm();
            let dr = (a.rho[i] - b.rho[i]).abs() / a.rho[i];
            let dp = (a.p[i] - b.p[i]).abs() / a.p[i];
            dv.max(dr).max(dp)
        })
        .fold(0.0, f64::max)
}

fn compare<P: Problem<2>>(p: &P, n: usize, t: f64, tol: f64) {
    let (a, b, start) = both(p, n, t);
    let cells = largest_difference(&a, &b);
    let (ma, mb) = (p.measure(&a, &start), p.measure(&b, &start));
    let mut metrics = 0.0f64;
    for (k, va) in &ma {
        let vb = mb[k];
        let d = (va - vb).abs() / va.abs().max(1e-300);
        if va.is_finite() {
            metrics = metrics.max(d);
            assert!(d < tol.max(1e-9), "{}: metric {k}: {va} vs {vb}", p.name());
        }
    }
    eprintln!(
        "{} n = {n} to t = {t}: rotated run differs by {cells:.2e} (cells), {metrics:.2e} (relative, metrics)",
        p.name()
    );
    assert!(cells < tol, "{}: {cells:e}", p.name());
}

#[test]
fn gresho_rotated_by_90_degrees_is_the_same() {
    compare(&Gresho::default(), 64, 0.2, 1e-12);
}

#[test]
fn kelvin_helmholtz_rotated_by_90_degrees_is_the_same() {
    compare(&KelvinHelmholtz::default(), 64, 0.3, 1e-12);
}
