//! Snapshot tests of error norms: short, deterministic shock-tube runs for every scheme, with
//! each metric rounded to 3 significant digits so that only a real change in the numerics
//! (not the last bits of a sum) shows up. Physics bounds live in reference/verify.json.

use std::collections::BTreeMap;

use problems::Problem;
use problems::shock_tube::ShockTube;
use sph::{GradientKind, LimiterKind, SchemeKind, Simulation, SolverConfig};

/// `x` rounded to `digits` significant digits, as a string (stable across platforms).
fn sig(x: f64, digits: usize) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    format!("{:.*e}", digits - 1, x)
}

fn norms(p: &ShockTube, n: usize, cfg: &SolverConfig) -> BTreeMap<String, String> {
    let scene = p.scene(n).unwrap();
    let mut sim = Simulation::new(scene.particles, scene.domain, scene.gamma, cfg).unwrap();
    if let Err(f) = sim.advance_to(scene.t_end, &mut |_| {}) {
        // a failure is a result too: which step, when, and its class
        let at = format!("step {} t {} {}", f.step, sig(f.t, 3), f.reason.class());
        return BTreeMap::from([("failed".to_string(), at)]);
    }
    p.measure(&sim.snapshot())
        .into_iter()
        .filter(|(k, _)| k.starts_with("l1_") || k.starts_with("u_centre"))
        .map(|(k, v)| (k, sig(v, 3)))
        .collect()
}

fn configs() -> Vec<(String, SolverConfig)> {
    let mut v = Vec::new();
    for &gradient in GradientKind::ALL {
        for scheme in [SchemeKind::Ssph, SchemeKind::Disph] {
            v.push((
                format!("{scheme}-{gradient}"),
                SolverConfig {
                    scheme,
                    gradient,
                    ..Default::default()
                },
            ));
        }
        for limiter in [LimiterKind::None, LimiterKind::Minmod, LimiterKind::VanLeer] {
            v.push((
                format!("gsph-{gradient}-{limiter}"),
                SolverConfig {
                    scheme: SchemeKind::Gsph,
                    gradient,
                    limiter: Some(limiter),
                    ..Default::default()
                },
            ));
        }
    }
    v
}

#[test]
fn sod_norms_n200() {
    let p = ShockTube::sod();
    let all: BTreeMap<String, _> = configs()
        .into_iter()
        .map(|(k, c)| (k, norms(&p, 200, &c)))
        .collect();
    insta::assert_json_snapshot!(all);
}

#[test]
fn one_two_three_norms_n200() {
    let p = ShockTube::one_two_three();
    // to t = 0.05: long enough for the centre to empty
    let p = ShockTube { t_end: 0.05, ..p };
    let all: BTreeMap<String, _> = configs()
        .into_iter()
        .map(|(k, c)| (k, norms(&p, 200, &c)))
        .collect();
    insta::assert_json_snapshot!(all);
}
