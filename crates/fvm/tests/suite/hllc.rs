//! HLLC properties: physical flux for identical states, stationary contacts kept exactly.

use std::ops::ControlFlow;

use fvm::hllc::{face_flux, hllc};
use fvm::{Config, Domain, Gas, Mesh, Prim, Stepper, Vector};

const G: f64 = 1.4;

fn rel(a: f64, b: f64, scale: f64) -> f64 {
    (a - b).abs() / scale
}

#[test]
fn identical_states_give_the_physical_flux() {
    let states = [
        (1.0, [0.0, 0.0, 0.0], 1.0),
        (0.125, [0.3, -0.7, 2.0], 0.1),
        (2.0, [-0.9, 0.25, -0.5], 2.5),
        (1.0, [3.0, 1.0, -1.0], 1.0), // supersonic along x
        (1.0, [-3.0, 0.5, 0.2], 0.5), // supersonic against x
        (5.99924, [19.5975, -6.2, 1.0], 460.894),
    ];
    let mut worst = 0.0f64;
    for (rho, v, p) in states {
        let w = Prim::new(rho, Vector::<3>::from(v), p);
        for dir in 0..3 {
            let f = hllc(&w, &w, dir, &Gas::new(G));
            let exact = w.flux(w.energy(G), dir);
            let scale = 1.0 + exact.e.abs() + exact.m.norm() + exact.rho.abs();
            let err = [
                rel(f.rho, exact.rho, scale),
                rel(f.m[0], exact.m[0], scale),
                rel(f.m[1], exact.m[1], scale),
                rel(f.m[2], exact.m[2], scale),
                rel(f.e, exact.e, scale),
            ]
            .into_iter()
            .fold(0.0, f64::max);
            worst = worst.max(err);
            assert!(
                err < 1e-14,
                "state {rho} {v:?} {p} dir {dir}: {f:?} vs {exact:?}"
            );
            // the MUSCL face of a uniform stencil is the same
            let (g, fell) = face_flux(&w, &w, &w, &w, dir, &Gas::new(G));
            assert_eq!(g, f);
            assert!(!fell);
        }
    }
    eprintln!("identical states: largest relative flux error {worst:e}");
}

#[test]
fn stationary_contact_flux_is_pressure_only() {
    // density and tangential-velocity jump, u_n = 0, equal pressures: no mass, tangential
    // momentum or energy crosses, and the normal momentum flux is p, exactly
    let l = Prim::new(1.0, Vector::<2>::new(0.0, 0.5), 2.5);
    let r = Prim::new(0.125, Vector::<2>::new(0.0, -0.5), 2.5);
    for (a, b) in [(l, r), (r, l)] {
        let f = hllc(&a, &b, 0, &Gas::new(G));
        assert_eq!(f.rho, 0.0);
        assert_eq!(f.m[0], 2.5);
        assert_eq!(f.m[1], 0.0);
        assert_eq!(f.e, 0.0);
    }
}

/// A 1D stationary contact (and the periodic seam's) stays bitwise unchanged.
#[test]
fn stationary_contact_is_kept_exactly_1d() {
    let d = Domain::periodic(Vector::<1>::new(0.0), Vector::<1>::new(1.0));
    let init = |x: &Vector<1>| {
        let rho = if x[0] < 0.5 { 1.0 } else { 0.125 };
        (rho, Vector::<1>::zeros(), 1.0, 0)
    };
    let mut m = Mesh::new(d, G, 200, &Config::default(), init).unwrap();
    let start = m.conserved().to_vec();
    m.advance_until(0.5, &mut |_| ControlFlow::Continue(()))
        .unwrap();
    assert!(m.steps() > 100);
    assert_eq!(m.conserved(), &start[..]);
}

/// A 2D stationary contact with shear (a tangential-velocity jump) stays bitwise unchanged.
#[test]
fn stationary_shear_contact_is_kept_exactly_2d() {
    let d = Domain::periodic(Vector::<2>::zeros(), Vector::<2>::repeat(1.0));
    let init = |x: &Vector<2>| {
        let dense = x[0] > 0.25 && x[0] < 0.75;
        let (rho, vy) = if dense { (2.0, 0.5) } else { (1.0, -0.5) };
        (rho, Vector::<2>::new(0.0, vy), 2.5, 0)
    };
    let mut m = Mesh::new(d, 5.0 / 3.0, 32, &Config::default(), init).unwrap();
    let start = m.conserved().to_vec();
    m.advance_until(0.3, &mut |_| ControlFlow::Continue(()))
        .unwrap();
    assert!(m.steps() > 10);
    assert_eq!(m.conserved(), &start[..]);
}
