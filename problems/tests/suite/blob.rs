//! Blob test set-up: counts, equal masses, pressure equilibrium, the time scales, and the cloud
//! mass fraction and its series metrics.

use sph::math;
use std::collections::BTreeMap;

use problems::blob::{Blob, TAG_CLOUD, TAG_WIND};
use problems::{Problem, Series, exact_snapshot};
use sph::Vector;

#[test]
fn counts_masses_and_time_scales() {
    let b = Blob::default();
    assert!((b.v_wind() - 3.485685).abs() < 1e-6, "{}", b.v_wind());
    assert!((b.tau_kh() - 2.903099).abs() < 1e-6, "{}", b.tau_kh());
    assert!((b.t_end - 4.0 * b.tau_kh()).abs() < 1e-12);
    let outputs = b.outputs(b.t_end);
    assert_eq!(outputs.len(), 9);
    assert_eq!(*outputs.last().unwrap(), b.t_end);
    // exact counts (regression) and their continuum estimates: the wind fills the box less
    // the sphere, the cloud holds chi times the sphere's share
    for (n, total, cloud) in [(2, 24_309, 341), (3, 82_005, 1141), (4, 194_328, 2608)] {
        let s = b.scene(n).unwrap();
        let p = &s.particles;
        let nc = p.tag.iter().filter(|&&t| t == TAG_CLOUD).count();
        assert_eq!((p.len(), nc), (total, cloud), "n = {n}");
        let n3 = (n * n * n) as f64;
        let sphere = 4.0 / 3.0 * std::f64::consts::PI * n3;
        assert!(((p.len() - nc) as f64 / (3000.0 * n3 - sphere) - 1.0).abs() < 1e-3);
        assert!((nc as f64 / (10.0 * sphere) - 1.0).abs() < 0.05);
        assert!(p.m.iter().all(|&m| m == p.m[0]), "equal masses");
        assert_eq!(p.m[0], 1.0 / n3);
        // every particle inside the box, the cloud's inside R_cl
        let c = b.centre();
        for i in 0..p.len() {
            assert!((0..3).all(|k| p.x[i][k] >= 0.0 && p.x[i][k] < b.size()[k]));
            assert_eq!((p.x[i] - c).norm() < 1.0, p.tag[i] == TAG_CLOUD);
        }
    }
    // the study's resolution: 1,555,408 particles there, 1,555,383 here
    let s = b.scene(8).unwrap();
    assert_eq!(s.particles.len(), 1_555_383);
    for n in [0, 1, 17] {
        assert!(b.scene(n).is_err(), "n = {n} must be refused");
    }
}

#[test]
fn pressure_equilibrium_across_the_cloud_surface() {
    let b = Blob::default();
    let s = b.scene(3).unwrap();
    let p = &s.particles;
    let g1 = b.gamma - 1.0;
    let (rho_cl, u_w) = (b.rho_cloud(), b.u_wind());
    for i in 0..p.len() {
        let rho = if p.tag[i] == TAG_CLOUD { rho_cl } else { 1.0 };
        let pressure = g1 * rho * p.u[i];
        assert!(
            (pressure - 1.0).abs() < 1e-12,
            "particle {i}: p = {pressure}"
        );
        // the temperature contrast: the cloud is 10 times colder
        let want = if p.tag[i] == TAG_CLOUD {
            u_w / 10.0
        } else {
            u_w
        };
        assert!((p.u[i] / want - 1.0).abs() < 1e-12);
    }
    // the pointwise state on both sides of the surface, in every direction
    let c = b.centre();
    for k in 0..64 {
        let (th, ph) = (k as f64 * 0.37, k as f64 * 1.13);
        let e = Vector::<3>::new(
            math::sin(th) * math::cos(ph),
            math::sin(th) * math::sin(ph),
            math::cos(th),
        );
        let (inner, outer) = (
            b.initial(&(c + e * 0.999_999)),
            b.initial(&(c + e * 1.000_001)),
        );
        assert_eq!((inner.tag, outer.tag), (TAG_CLOUD, TAG_WIND));
        assert_eq!(inner.rho / outer.rho, 10.0);
        assert!((inner.p - outer.p).abs() < 1e-12);
        // wind along +z at Mach 2.7 of its own sound speed; the perturbation is 1 % of v_w
        let c_w = (b.gamma * outer.p / outer.rho).sqrt();
        assert!((outer.v[2] / c_w - 2.7).abs() < 0.011 * 2.7);
        assert!(inner.v.norm() <= 0.01 * b.v_wind() + 1e-15);
    }
    // the perturbation is confined to the surface
    let far = b.initial(&(c + Vector::<3>::new(0.0, 3.0, 0.0)));
    assert_eq!(far.v, Vector::<3>::new(0.0, 0.0, b.v_wind()));
    assert_eq!(b.initial(&c).v, Vector::<3>::zeros());
}

#[test]
fn cloud_fraction_and_its_series_metrics() {
    let b = Blob::default();
    let s = b.scene(2).unwrap();
    let mut snap = exact_snapshot(&b, &s.particles.x, &s.particles.m);
    let m = b.series(&snap, &snap);
    assert_eq!(m["cloud_fraction"], 1.0);
    // on the target densities every cloud particle counts: 341 of the analytic (4/3) pi chi n^3
    let analytic = 341.0 / (4.0 / 3.0 * std::f64::consts::PI * 10.0 * 8.0);
    assert!((m["cloud_fraction_analytic"] - analytic).abs() < 1e-12);
    // heating the cloud particles in the upper half (z > z_c) above 0.9 T_w removes them
    let start = snap.clone();
    let zc = b.centre()[2];
    for i in 0..snap.len() {
        if snap.tag[i] == TAG_CLOUD && snap.x[i][2] > zc {
            snap.u[i] = 0.95 * b.u_wind();
        }
    }
    let f = b.series(&snap, &start)["cloud_fraction"];
    assert!(f > 0.4 && f < 0.6, "{f}");
    // series metrics pick the samples nearest 1..4 tau_KH and skip the missing ones
    let tau = b.tau_kh();
    let series: Series = BTreeMap::from([(
        "cloud_fraction".to_string(),
        (0..=25)
            .map(|k| (0.1 * k as f64 * tau, 1.0 - 0.01 * k as f64))
            .collect(),
    )]);
    let sm = b.series_metrics(&series);
    assert_eq!(sm["tau_kh"], tau);
    assert!((sm["cloud_fraction_1tkh"] - 0.9).abs() < 1e-12);
    assert!((sm["cloud_fraction_2tkh"] - 0.8).abs() < 1e-12);
    assert!(!sm.contains_key("cloud_fraction_3tkh"));
}
