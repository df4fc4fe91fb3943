//! Helpers shared by the mesh solver's tests.
#![allow(dead_code)]

use hydro::math;
use std::ops::ControlFlow;

use fvm::{Config, Mesh, Stepper, Vector};
use problems::Problem;

/// A mesh of problem `p` at `n` cells per unit length.
pub fn mesh_of<const D: usize, P: Problem<D> + ?Sized>(p: &P, n: usize) -> Mesh<D> {
    Mesh::new(
        p.domain(),
        p.gamma(),
        n,
        &Config::default(),
        |x: &Vector<D>| {
            let s = p.initial(x);
            (s.rho, s.v, s.p, s.tag)
        },
    )
    .expect("valid mesh")
}

/// Advance to `t`, panicking on failure.
pub fn advance<const D: usize>(m: &mut Mesh<D>, t: f64) {
    m.advance_until(t, &mut |_| ControlFlow::Continue(()))
        .expect("run succeeds");
}

/// Least-squares slope of ln(err) against ln(n).
pub fn slope(n: &[f64], err: &[f64]) -> f64 {
    let k = n.len() as f64;
    let (lx, ly): (Vec<f64>, Vec<f64>) = n
        .iter()
        .zip(err)
        .map(|(&a, &b)| (math::ln(a), math::ln(b)))
        .unzip();
    let mx = lx.iter().sum::<f64>() / k;
    let my = ly.iter().sum::<f64>() / k;
    let sxy: f64 = lx.iter().zip(&ly).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = lx.iter().map(|x| (x - mx).powi(2)).sum();
    -sxy / sxx
}
