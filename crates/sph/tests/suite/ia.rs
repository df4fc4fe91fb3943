//! Integral-approach gradients: exactness for linear fields, tau on a lattice, the i-IA
//! heating identity R_i = I at a density step (the seed's central claim), and frame
//! independence of GSPH's energy equation.

use sph::gradient::{Matrix, TauWeights, moments};
use sph::kernel::QuinticSpline;
use sph::neighbours::brute_force;
use sph::rng::Lcg;
use sph::smoothing::{Geometry, gather};
use sph::{
    Domain, GradientKind, LimiterKind, Particles, SchemeKind, Simulation, SolverConfig, Vector,
};

#[test]
fn ia_gradient_of_a_linear_field_is_exact_on_random_points() {
    let mut rng = Lcg(11);
    let n = 400;
    let x: Vec<Vector<2>> = (0..n)
        .map(|_| Vector::<2>::new(rng.next_f64(), rng.next_f64()))
        .collect();
    let m: Vec<f64> = (0..n).map(|_| 1.0 + rng.next_f64()).collect();
    let rho: Vec<f64> = (0..n).map(|_| 0.5 + rng.next_f64()).collect();
    let a = Vector::<2>::new(0.7, -1.3);
    let g = Matrix::<2>::new(0.3, -0.8, 1.1, 0.2);
    // linear fields: p = 2 + a.x, v = G x; rho is random (it only enters the weights)
    let p: Vec<f64> = x.iter().map(|x| 2.0 + a.dot(x)).collect();
    let v: Vec<Vector<2>> = x.iter().map(|x| g * x).collect();
    let domain = Domain::new(Vector::<2>::zeros(), Vector::<2>::repeat(1.0), [false; 2]);
    let h = 0.2;
    let list = brute_force(&x, &vec![h; n], &domain);
    let geo = Geometry::new(&x, &domain);
    let mut buf = Vec::new();
    for w in [TauWeights::Neighbour, TauWeights::Own] {
        for i in (0..n).step_by(7) {
            gather(i, &geo, &list, &mut buf);
            let mo = moments(&QuinticSpline, w, 1e8, geo, i, &buf, h, &m, &rho, &p, &v);
            assert!(mo.ok);
            assert!(
                (mo.grad_p - a).norm() < 1e-12,
                "{w:?} grad p {:?}",
                mo.grad_p
            );
            assert!(
                (mo.grad_v - g).norm() < 1e-12,
                "{w:?} grad v {:?}",
                mo.grad_v
            );
        }
    }
    // the kernel operator is not exact on a random set
    gather(0, &geo, &list, &mut buf);
    let k = moments(
        &QuinticSpline,
        TauWeights::Kernel,
        1e8,
        geo,
        0,
        &buf,
        h,
        &m,
        &rho,
        &p,
        &v,
    );
    assert!((k.grad_p - a).norm() > 1e-3);
}

#[test]
fn tau_on_a_lattice_is_c_d_h_squared() {
    let per = 32;
    let dx = 1.0 / per as f64;
    let mut x = Vec::new();
    for a in 0..per {
        for b in 0..per {
            x.push(Vector::<2>::new(
                (a as f64 + 0.5) * dx,
                (b as f64 + 0.5) * dx,
            ));
        }
    }
    let n = x.len();
    let domain = Domain::periodic(Vector::<2>::zeros(), Vector::<2>::repeat(1.0));
    let h = 3.192 * dx;
    let list = brute_force(&x, &vec![h; n], &domain);
    let m = vec![dx * dx; n];
    let rho = vec![1.0; n];
    let zeros = vec![0.0; n];
    let vz = vec![Vector::<2>::zeros(); n];
    let mut buf = Vec::new();
    gather(100, &Geometry::new(&x, &domain), &list, &mut buf);
    let mo = moments(
        &QuinticSpline,
        TauWeights::Neighbour,
        1e3,
        Geometry::new(&x, &domain),
        100,
        &buf,
        h,
        &m,
        &rho,
        &zeros,
        &vz,
    );
    let tau = mo.tau_inv.try_inverse().unwrap();
    let c2 = 0.053677 * h * h;
    assert!(
        (tau[(0, 0)] / c2 - 1.0).abs() < 0.02,
        "tau_xx / c_d h^2 = {}",
        tau[(0, 0)] / c2
    );
    assert!((tau[(1, 1)] / c2 - 1.0).abs() < 0.02);
    assert!(tau[(0, 1)].abs() < 1e-12 * c2);
    assert!(mo.kappa < 1.0 + 1e-9);
}

/// Two lattices (density 4 for x < 0.5, 1 above) in an open box, v = G x, alpha = 0.
fn step_lattice(gradient: GradientKind) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut p = Particles::<2>::default();
    let g = Matrix::<2>::new(0.3, 0.1, -0.2, 0.5);
    let coarse = 1.0 / 24.0;
    let mut add = |x0: f64, x1: f64, dx: f64| {
        let nx = ((x1 - x0) / dx).round() as usize;
        let ny = (1.0 / dx).round() as usize;
        for a in 0..nx {
            for b in 0..ny {
                let x = Vector::<2>::new(x0 + (a as f64 + 0.5) * dx, (b as f64 + 0.5) * dx);
                p.push(x, g * x, coarse * coarse, 1.0, 0.0, 0);
            }
        }
    };
    add(0.0, 0.5, coarse / 2.0);
    add(0.5, 1.0, coarse);
    let domain = Domain::new(Vector::<2>::zeros(), Vector::<2>::repeat(1.0), [false; 2]);
    let cfg = SolverConfig {
        gradient,
        alpha: 0.0,
        ..Default::default()
    };
    let xs: Vec<f64> = p.x.iter().map(|x| x[0]).collect();
    let sim = Simulation::new(p, domain, 5.0 / 3.0, &cfg).unwrap();
    let snap = sim.snapshot();
    let (_, dudt) = sim.rates();
    // exact compressional heating -(P/rho) div v
    let exact: Vec<f64> = (0..xs.len())
        .map(|i| -snap.p[i] / snap.rho[i] * g.trace())
        .collect();
    (xs, dudt, exact)
}

#[test]
fn i_ia_heating_is_exact_at_a_density_step_and_j_ia_is_not() {
    let (_, du, ex) = step_lattice(GradientKind::IIa);
    let worst = du
        .iter()
        .zip(&ex)
        .map(|(a, b)| ((a - b) / b).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-12, "i-IA: max relative heating error {worst:e}");

    let (x, du, ex) = step_lattice(GradientKind::JIa);
    let at_step = |i: usize| (x[i] - 0.5).abs() < 0.05;
    let err = |i: usize| ((du[i] - ex[i]) / ex[i]).abs();
    let step_err = (0..x.len())
        .filter(|&i| at_step(i))
        .map(err)
        .fold(0.0, f64::max);
    assert!(
        step_err > 0.05,
        "j-IA should miss the heating at the step: {step_err:e}"
    );

    let (x, du, ex) = step_lattice(GradientKind::Std);
    let step_err = (0..x.len())
        .filter(|&i| (x[i] - 0.5).abs() < 0.05)
        .map(|i| ((du[i] - ex[i]) / ex[i]).abs())
        .fold(0.0, f64::max);
    assert!(
        step_err > 1e-3,
        "the kernel gradient is not exact either: {step_err:e}"
    );
}

#[test]
fn gsph_energy_equation_is_frame_independent() {
    let boost = Vector::<2>::new(3.0, -2.0);
    for &gradient in GradientKind::ALL {
        for limiter in [LimiterKind::None, LimiterKind::VanLeer] {
            let rates = |v0: Vector<2>| {
                let mut rng = Lcg(5);
                let mut p = Particles::<2>::default();
                for k in 0..500 {
                    let x = Vector::<2>::new(
                        rng.next_f64(),
                        rng.next_f64() * if k % 3 == 0 { 0.5 } else { 1.0 },
                    );
                    let v = Vector::<2>::new(rng.next_f64() - 0.5, rng.next_f64() - 0.5) + v0;
                    p.push(x, v, 1.0 / 500.0, 1.0 + rng.next_f64(), 0.0, 0);
                }
                let domain = Domain::periodic(Vector::<2>::zeros(), Vector::<2>::repeat(1.0));
                let cfg = SolverConfig {
                    scheme: SchemeKind::Gsph,
                    gradient,
                    limiter: Some(limiter),
                    ..Default::default()
                };
                Simulation::new(p, domain, 1.4, &cfg).unwrap().rates()
            };
            let (a0, du0) = rates(Vector::<2>::zeros());
            let (a1, du1) = rates(boost);
            let scale = du0.iter().map(|d| d.abs()).fold(0.0, f64::max);
            let worst = du0
                .iter()
                .zip(&du1)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(
                worst < 1e-11 * scale,
                "{gradient} {limiter}: du/dt moved by {worst:e} of {scale:e}"
            );
            let amax = a0.iter().map(|a| a.norm()).fold(0.0, f64::max);
            let awor = a0
                .iter()
                .zip(&a1)
                .map(|(a, b)| (a - b).norm())
                .fold(0.0, f64::max);
            assert!(
                awor < 1e-11 * amax,
                "{gradient} {limiter}: a moved by {awor:e}"
            );
        }
    }
}

/// Collinear particles in 2D make tau singular: every particle must fall back to the kernel
/// gradient (counted), giving the standard-gradient forces, and nothing may go non-finite.
#[test]
fn singular_tau_falls_back_to_the_kernel_gradient() {
    let mut rng = Lcg(9);
    let mut p = Particles::<2>::default();
    for k in 0..300 {
        let x = Vector::<2>::new((k as f64 + 0.5 + 0.3 * (rng.next_f64() - 0.5)) / 300.0, 0.5);
        let v = Vector::<2>::new(rng.next_f64() - 0.5, 0.0);
        p.push(x, v, 1.0 / 300.0, 1.0 + rng.next_f64(), 0.0, 0);
    }
    let domain = Domain::new(
        Vector::<2>::zeros(),
        Vector::<2>::repeat(1.0),
        [true, false],
    );
    // with ia_gradh the only difference left between IA and std is the fallback itself
    let run = |gradient| {
        let ia_gradh = gradient != GradientKind::Std;
        let cfg = SolverConfig {
            gradient,
            ia_gradh,
            neighbours: Some(12.0),
            ..Default::default()
        };
        let sim = Simulation::new(p.clone(), domain, 1.4, &cfg).unwrap();
        (sim.rates(), sim.counters())
    };
    let ((a_std, du_std), _) = run(GradientKind::Std);
    for g in [GradientKind::JIa, GradientKind::IIa] {
        let ((a, du), c) = run(g);
        assert_eq!(
            c.ia_fallback_particles, 300,
            "{g}: every particle falls back"
        );
        assert_eq!(c.ia_fallback_steps, 1);
        let scale = a_std.iter().map(|a| a.norm()).fold(0.0, f64::max);
        for i in 0..a.len() {
            assert!(
                (a[i] - a_std[i]).norm() < 1e-12 * scale,
                "{g}: particle {i}"
            );
            assert!((du[i] - du_std[i]).abs() < 1e-12 * scale);
        }
    }
}
