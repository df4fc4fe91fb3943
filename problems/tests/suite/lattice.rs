//! Lattice builders: counts, equal masses, and summation densities within 1 % of the target
//! away from interfaces once the solver has found h.

use problems::blob::Blob;
use problems::lattice::{cubic, hexagonal, hexagonal_rows};
use problems::sedov::Sedov;
use problems::square::Square;
use problems::{Problem, kelvin_helmholtz::KelvinHelmholtz};
use sph::math;
use sph::{Domain, Particles, Simulation, SolverConfig, Vector};

/// Summation densities of uniform-density particles at `points` in the unit periodic box.
fn densities<const D: usize>(points: &[Vector<D>]) -> Vec<f64> {
    let mut p = Particles::<D>::default();
    let m = 1.0 / points.len() as f64;
    for x in points {
        p.push(*x, Vector::<D>::zeros(), m, 1.0, 0.0, 0);
    }
    let domain = Domain::periodic(Vector::<D>::zeros(), Vector::<D>::repeat(1.0));
    let sim = Simulation::new(p, domain, 5.0 / 3.0, &SolverConfig::default()).unwrap();
    sim.snapshot().rho
}

fn assert_near_one(rho: &[f64], what: &str) {
    let worst = rho.iter().map(|r| (r - 1.0).abs()).fold(0.0, f64::max);
    assert!(worst < 0.01, "{what}: density off by {worst}");
}

#[test]
fn uniform_lattices_have_the_target_density() {
    let c1 = cubic(Vector::<1>::zeros(), Vector::<1>::repeat(1.0), [50]);
    assert_eq!(c1.len(), 50);
    assert!((c1[0][0] - 0.01).abs() < 1e-15 && (c1[49][0] - 0.99).abs() < 1e-15);
    assert_near_one(&densities(&c1), "1D lattice");
    let c2 = cubic(Vector::<2>::zeros(), Vector::<2>::repeat(1.0), [24, 24]);
    assert_eq!(c2.len(), 576);
    assert_near_one(&densities(&c2), "2D square lattice");
    let c3 = cubic(Vector::<3>::zeros(), Vector::<3>::repeat(1.0), [12, 12, 12]);
    assert_eq!(c3.len(), 1728);
    assert_near_one(&densities(&c3), "3D cubic lattice");
    let rows = hexagonal_rows(1.0, 1.0, 32);
    assert_eq!(rows % 2, 0);
    let hex = hexagonal(Vector::<2>::zeros(), Vector::<2>::repeat(1.0), 32, rows);
    assert_eq!(hex.len(), 32 * rows);
    // nearest neighbours of a hexagonal lattice: six at about the same distance
    let d = |a: &Vector<2>, b: &Vector<2>| (a - b).norm();
    let c = hex[5 * 32 + 10];
    let mut dist: Vec<f64> = hex.iter().map(|x| d(x, &c)).filter(|&r| r > 0.0).collect();
    dist.sort_by(f64::total_cmp);
    assert!(
        dist[5] / dist[0] < 1.05 && dist[6] / dist[0] > 1.5,
        "{:?}",
        &dist[..7]
    );
    assert_near_one(&densities(&hex), "hexagonal lattice");
}

/// Every particle farther than its h from an interface of `p` has a summation density within
/// 1 % of the initial state's; returns how many were checked.
fn check_two_density<P: Problem<2>>(p: &P, n: usize) -> usize {
    let scene = p.scene(n).unwrap();
    let m0 = scene.particles.m[0];
    assert!(scene.particles.m.iter().all(|&m| m == m0), "equal masses");
    let sim = Simulation::new(
        scene.particles,
        scene.domain,
        scene.gamma,
        &SolverConfig::default(),
    )
    .unwrap();
    let s = sim.snapshot();
    let mut checked = 0;
    for i in 0..s.len() {
        let want = p.initial(&s.x[i]).rho;
        let uniform = (0..32).all(|k| {
            let a = k as f64 * std::f64::consts::PI / 16.0;
            [0.5, 1.0].iter().all(|f| {
                let mut y = s.x[i] + Vector::<2>::new(math::cos(a), math::sin(a)) * (f * s.h[i]);
                scene.domain.wrap(&mut y);
                p.initial(&y).rho == want
            })
        });
        if uniform {
            checked += 1;
            assert!(
                (s.rho[i] / want - 1.0).abs() < 0.01,
                "{} particle {i} at {:?}: rho {} vs {want}",
                p.name(),
                s.x[i],
                s.rho[i]
            );
        }
    }
    checked
}

#[test]
fn two_density_setups_have_equal_masses_and_the_target_densities() {
    let sq = check_two_density(&Square::default(), 32);
    assert!(
        sq > 1000,
        "square: only {sq} particles away from the contact"
    );
    let kh = check_two_density(&KelvinHelmholtz::default(), 64);
    assert!(kh > 1000, "kh: only {kh} particles away from the contact");
}

#[test]
fn sedov_cube_is_uniform() {
    let p = Sedov::default();
    let scene = p.scene(12).unwrap();
    assert_eq!(scene.particles.len(), 1728);
    let sim = Simulation::new(
        scene.particles,
        scene.domain,
        scene.gamma,
        &SolverConfig::default(),
    )
    .unwrap();
    assert_near_one(&sim.snapshot().rho, "sedov lattice");
}

/// The blob's wind and cloud lattices: summation densities within 1 % of rho_w and rho_cl for
/// every particle farther than its h from the cloud surface.
#[test]
fn blob_has_equal_masses_and_the_target_densities() {
    let b = Blob::default();
    let scene = b.scene(3).unwrap();
    let m0 = scene.particles.m[0];
    assert!(scene.particles.m.iter().all(|&m| m == m0), "equal masses");
    let sim = Simulation::new(
        scene.particles,
        scene.domain,
        scene.gamma,
        &SolverConfig::default(),
    )
    .unwrap();
    let s = sim.snapshot();
    let c = b.centre();
    let (mut cloud, mut wind) = (0, 0);
    for i in 0..s.len() {
        if ((s.x[i] - c).norm() - b.r_cloud).abs() <= s.h[i] {
            continue;
        }
        let want = b.initial(&s.x[i]).rho;
        assert!(
            (s.rho[i] / want - 1.0).abs() < 0.01,
            "particle {i} at {:?}: rho {} vs {want}",
            s.x[i],
            s.rho[i]
        );
        if want > 1.0 { cloud += 1 } else { wind += 1 }
    }
    assert!(
        cloud > 50 && wind > 70_000,
        "checked {cloud} cloud, {wind} wind"
    );
    println!("checked {cloud} cloud and {wind} wind particles");
}
