//! Sedov-Taylor blast: the similarity solution against published constants, its mass and energy
//! integrals, and the 3D problem's set-up, metrics and a short run.

use problems::sedov_exact::SedovSolution;

#[test]
fn similarity_constants_match_kamm_timmes() {
    // alpha (gamma = 1.4, Kamm & Timmes 2007) and the standard xi0 (gamma = 5/3, 3D)
    let a3 = SedovSolution::new(3, 1.4, 1.0, 1.0).unwrap().alpha();
    let a2 = SedovSolution::new(2, 1.4, 1.0, 1.0).unwrap().alpha();
    assert!((a3 - 0.851072).abs() < 1e-6, "alpha j=3: {a3}");
    assert!((a2 - 0.984074).abs() < 1e-6, "alpha j=2: {a2}");
    let a1 = SedovSolution::new(1, 1.4, 1.0, 1.0).unwrap().alpha();
    assert!((a1 - 0.53874).abs() < 1e-5, "alpha j=1: {a1}");
    let s = SedovSolution::new(3, 5.0 / 3.0, 1.0, 1.0).unwrap();
    assert!((s.xi0() - 1.15167).abs() < 1e-5, "xi0 {}", s.xi0());
    assert!((s.alpha() - 0.49359).abs() < 1e-5);
    // the project's radius at t = 0.05
    assert!((s.shock_radius(0.05) - 0.347468).abs() < 1e-6);
    let (rho2, v2, p2) = s.post_shock(0.05);
    assert!((rho2 - 4.0).abs() < 1e-12);
    assert!(
        (v2 - 2.0848).abs() < 1e-4 && (p2 - 5.7952).abs() < 1e-4,
        "{v2} {p2}"
    );
    // table of physics.md §8.6: r/R, v/v2, rho/rho2, p/p2
    let table = [
        (0.5, 0.40127, 0.01531, 0.30977),
        (0.8, 0.68277, 0.15782, 0.39620),
        (0.9, 0.82028, 0.35628, 0.54466),
        (0.95, 0.90479, 0.57471, 0.70552),
        (0.99, 0.98018, 0.88868, 0.92510),
    ];
    for (l, v, rho, p) in table {
        let (f, g, h) = s.ratios(l);
        for (name, got, want) in [("v", f, v), ("rho", g, rho), ("p", h, p)] {
            // 4 significant digits
            assert!(
                (got / want - 1.0).abs() < 5e-4,
                "r/R = {l}: {name} ratio {got} vs {want}"
            );
        }
    }
    // the central pressure ratio
    let (_, _, h0) = s.ratios(0.0);
    assert!((h0 - 0.306).abs() < 1e-3, "{h0}");
}

#[test]
fn profiles_hold_the_swept_mass_and_the_blast_energy() {
    for j in 1..=3 {
        for gamma in [1.2, 1.4, 5.0 / 3.0, 3.0] {
            let (e0, rho0, t) = (2.5, 0.7, 0.3);
            let s = SedovSolution::new(j, gamma, e0, rho0).unwrap();
            let big_r = s.shock_radius(t);
            let mass = s.shell_integral(big_r, t, |rho, _, _| rho);
            let swept = rho0
                * big_r.powi(j as i32)
                * [1.0, std::f64::consts::PI, 4.0 / 3.0 * std::f64::consts::PI][j as usize - 1];
            let energy =
                s.shell_integral(big_r, t, |rho, v, p| 0.5 * rho * v * v + p / (gamma - 1.0));
            assert!(
                (mass / swept - 1.0).abs() < 1e-9,
                "j {j} gamma {gamma}: mass {mass} vs {swept}"
            );
            assert!(
                (energy / e0 - 1.0).abs() < 1e-9,
                "j {j} gamma {gamma}: energy {energy} vs {e0}"
            );
            println!(
                "j {j} gamma {gamma:.4}: mass err {:.1e}, energy err {:.1e}",
                mass / swept - 1.0,
                energy / e0 - 1.0
            );
        }
    }
}

#[test]
fn profiles_are_monotone_and_sampled_on_one_point_two_r() {
    let s = SedovSolution::new(3, 5.0 / 3.0, 1.0, 1.0).unwrap();
    let pts = s.sample(0.05, 240);
    assert_eq!(pts.len(), 240);
    let big_r = s.shock_radius(0.05);
    assert!(pts[0].r > 0.0 && pts[239].r < 1.2 * big_r);
    let inside: Vec<_> = pts.iter().filter(|p| p.r < big_r).collect();
    // density and velocity rise towards the shock; the ambient gas is at rest and cold
    for w in inside.windows(2) {
        assert!(w[1].rho > w[0].rho && w[1].vr > w[0].vr && w[1].p >= w[0].p * 0.999);
    }
    for p in pts.iter().filter(|p| p.r >= big_r) {
        assert_eq!((p.rho, p.vr, p.p, p.u), (1.0, 0.0, 0.0, 0.0));
    }
    // u = p / ((gamma - 1) rho), and the root finder inverts lambda(V) to round-off
    let q = pts[100];
    assert!((q.u - q.p / (2.0 / 3.0 * q.rho)).abs() < 1e-12 * q.u);
    for l in [1e-6, 1e-3, 0.1, 0.5, 0.999_999] {
        let (f, _, _) = s.ratios(l);
        // v / v2 = x1 lambda with x1 = V / V2 in (V0 / V2, 1]
        let x1 = f / l;
        assert!(x1 > 0.7 && x1 <= 1.0 + 1e-12, "lambda {l}: x1 {x1}");
    }
}

use problems::sedov::{BINS, Sedov, TAG_DEPOSIT};
use problems::{Problem, state_snapshot};
use sph::{LimiterKind, SchemeKind, Simulation, SolverConfig};

#[test]
fn scene_deposits_e0_with_the_kernel() {
    let s = Sedov::default();
    for n in [12, 13, 32] {
        let scene = s.scene(n).unwrap();
        let p = &scene.particles;
        assert_eq!(p.len(), n * n * n);
        assert!(p.m.iter().all(|&m| m == p.m[0]));
        assert!((p.m.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        let u0 = s.p_ambient / ((s.gamma - 1.0) * s.rho0);
        let deposited: f64 = (0..p.len()).map(|i| p.m[i] * (p.u[i] - u0)).sum();
        assert!(
            (deposited - s.e0).abs() < 1e-14,
            "n {n}: deposited {deposited}"
        );
        // the deposit covers the particles within the lattice's h of the centre (about the
        // neighbour number) and is centred: its first moment vanishes
        let hot = p.tag.iter().filter(|&&t| t == TAG_DEPOSIT).count();
        assert!((80..=140).contains(&hot), "n {n}: {hot} particles heated");
        let moment: f64 = (0..p.len())
            .map(|i| p.m[i] * (p.u[i] - u0) * (p.x[i][0] + 2.0 * p.x[i][1] + 3.0 * p.x[i][2]))
            .sum();
        assert!(moment.abs() < 1e-14, "n {n}: first moment {moment}");
    }
    for n in [0, 7, 2000] {
        assert!(s.scene(n).is_err(), "n = {n} must be refused");
    }
}

#[test]
fn the_exact_solution_measures_zero_profile_error() {
    let s = Sedov::default();
    let t = s.t_end;
    let scene = s.scene(32).unwrap();
    let x = &scene.particles.x;
    // masses of the lattice cells at the exact density, so that mass-weighted means integrate
    let cell = 1.0 / 32f64.powi(3);
    let m: Vec<f64> = x.iter().map(|x| s.exact_state(x, t).rho * cell).collect();
    let snap = state_snapshot(s.gamma, t, x, &m, |x| s.exact_state(x, t));
    let metrics = s.measure(&snap, &snap);
    for k in ["l1_rho", "l1_vr", "l1_p"] {
        assert!(metrics[k] < 1e-15, "{k} = {}", metrics[k]);
    }
    assert_eq!(metrics["energy_err"], 0.0);
    assert_eq!(metrics["profile_bins"], BINS as f64);
    assert!((metrics["r_shock_exact"] - 0.347468).abs() < 1e-6);
    // the shock radii are found to within a bin (1.2 R / 50)
    let bin = 1.2 / BINS as f64;
    for k in ["r_shock_peak_err", "r_shock_half_err"] {
        assert!(metrics[k].abs() < bin, "{k} = {}", metrics[k]);
    }
    // the binned peak of the exact density on a 32^3 lattice is close to rho2 = 4
    assert!(metrics["rho_peak"] > 3.0 && metrics["rho_peak"] <= 4.0);
    // mass-weighted mean u inside R/2 of the lattice-sampled solution against the integral
    assert!(
        metrics["u_inner_rel_err"].abs() < 0.05,
        "u_inner {} vs {}",
        metrics["u_inner"],
        metrics["u_inner_exact"]
    );
    println!("{metrics:?}");
    // t = 0 (before the blast) names the same metrics, so bounds files can be checked on it
    let start = state_snapshot(s.gamma, 0.0, x, &m, |x| s.exact_state(x, t));
    let names_then: Vec<_> = s.measure(&start, &start).into_keys().collect();
    assert_eq!(names_then, metrics.keys().cloned().collect::<Vec<_>>());
    // the exact profiles: ambient beyond R, rho2 just behind it
    let prof = s.exact(t, 120).unwrap();
    assert_eq!(prof.x.len(), 120);
    let rho = &prof.columns[0].1;
    assert_eq!(prof.columns[0].0, "rho");
    assert_eq!(*rho.last().unwrap(), 1.0);
    let peak = rho.iter().cloned().fold(0.0, f64::max);
    assert!(peak > 3.5 && peak < 4.0, "{peak}");
    assert!(s.exact(0.0, 10).is_none());
}

/// Energy error of a run of the quick Sedov to t = 0.01 (a few steps) at a CFL factor.
fn energy_error(cfg: &SolverConfig) -> (f64, u64) {
    let s = Sedov::default();
    let scene = s.scene(12).unwrap();
    let mut sim = Simulation::new(scene.particles, scene.domain, scene.gamma, cfg).unwrap();
    let e0 = sim.totals().energy;
    sim.advance_to(0.01, &mut |_| {}).unwrap();
    (sim.totals().energy / e0 - 1.0, sim.steps())
}

/// The pair terms conserve energy exactly (checked per force evaluation in `crates/sph`), so
/// what is left is the KDK integrator's error, which shrinks with the step: measured at the
/// default CFL factor (3-4 steps of the steep start) 1.1e-3 (SSPH), 2.5e-3 (DISPH), 2.2e-3
/// (GSPH), and at a quarter of it 1.7e-4, 9.7e-4, 3.2e-4. Bounds: below 3e-3, and a quarter of
/// the CFL factor reduces the error by more than 2x.
#[test]
fn total_energy_is_conserved_to_the_integrators_tolerance() {
    for scheme in [SchemeKind::Ssph, SchemeKind::Disph, SchemeKind::Gsph] {
        let cfg = SolverConfig {
            scheme,
            limiter: (scheme == SchemeKind::Gsph).then_some(LimiterKind::VanLeer),
            ..Default::default()
        };
        let (de, steps) = energy_error(&cfg);
        let (de4, steps4) = energy_error(&SolverConfig {
            cfl: 0.25 * cfg.cfl,
            ..cfg.clone()
        });
        println!("{scheme}: {steps} steps {de:.3e}; quarter CFL {steps4} steps {de4:.3e}");
        assert!(steps >= 3 && steps4 > 3 * steps);
        assert!(de.abs() < 3e-3, "{scheme}: {de}");
        assert!(
            (de / de4).abs() > 2.0,
            "{scheme}: error does not fall with dt: {de} then {de4}"
        );
    }
}

/// Every second-order limiter must survive the deposit's edge, where P jumps by eight decades
/// between neighbours. Before the crossing rule of `sph::limiter::reconstruct` (docs/methods.md
/// §6.2) superbee drove a cold particle's u negative at step 1 at each n tried (12, 16, 24, 32,
/// 64), and van Leer at step 2 at 64^3; at n = 12, to t = 0.002 (5 steps), all four now run, and
/// no particle ends colder than the ambient gas it started as (the blast only heats).
#[test]
fn every_limiter_survives_the_deposit_edge() {
    let s = Sedov::default();
    let u0 = s.p_ambient / ((s.gamma - 1.0) * s.rho0);
    for limiter in [
        LimiterKind::Minmod,
        LimiterKind::VanAlbada,
        LimiterKind::VanLeer,
        LimiterKind::Superbee,
    ] {
        let cfg = SolverConfig {
            scheme: SchemeKind::Gsph,
            limiter: Some(limiter),
            ..Default::default()
        };
        let scene = s.scene(12).unwrap();
        let mut sim = Simulation::new(scene.particles, scene.domain, scene.gamma, &cfg).unwrap();
        if let Err(f) = sim.advance_to(0.002, &mut |_| {}) {
            panic!("{limiter}: failed at {f}");
        }
        let u_min = sim
            .snapshot()
            .u
            .iter()
            .cloned()
            .fold(f64::INFINITY, f64::min);
        assert!(
            u_min > 0.99 * u0,
            "{limiter}: u_min {u_min} against ambient {u0}"
        );
    }
}
