//! Snapshot tests of error norms (and, in 1D, the widths of the contact and the shocks): short,
//! deterministic runs of every problem for every scheme, with each metric rounded to 3
//! significant digits so that only a real change in the numerics (not the last bits of a sum)
//! shows up. Physics bounds live in reference/verify.json.

use std::collections::BTreeMap;

use crate::common;

use problems::gresho::Gresho;
use problems::kelvin_helmholtz::KelvinHelmholtz;
use problems::shock_tube::ShockTube;
use problems::square::Square;
use sph::SolverConfig;

fn norms(p: &ShockTube, n: usize, cfg: &SolverConfig) -> BTreeMap<String, String> {
    common::norms(p, n, cfg, p.t_end, |k| {
        k.starts_with("l1_") || k.starts_with("u_centre") || k.ends_with("_width")
    })
}

#[test]
fn sod_norms_n200() {
    let p = ShockTube::sod();
    let all: BTreeMap<String, _> = common::configs()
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
    let all: BTreeMap<String, _> = common::configs()
        .into_iter()
        .map(|(k, c)| (k, norms(&p, 200, &c)))
        .collect();
    insta::assert_json_snapshot!(all);
}

/// Every configuration's 2D metrics of a short run, rounded.
fn all_norms_2d<P: problems::Problem<2>>(
    p: &P,
    n: usize,
    t: f64,
) -> BTreeMap<String, BTreeMap<String, String>> {
    common::configs()
        .into_iter()
        .map(|(k, c)| (k, common::norms(p, n, &c, t, |_| true)))
        .collect()
}

#[test]
fn gresho_norms_n16() {
    insta::assert_json_snapshot!(all_norms_2d(&Gresho::default(), 16, 0.2));
}

#[test]
fn square_norms_n16() {
    insta::assert_json_snapshot!(all_norms_2d(&Square::default(), 16, 0.3));
}

#[test]
fn kh_norms_n32() {
    // the series metrics need a whole run; the snapshot metrics of a short one guard the set-up
    insta::assert_json_snapshot!(all_norms_2d(&KelvinHelmholtz::default(), 32, 0.3));
}
