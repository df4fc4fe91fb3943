//! Gresho-Chan vortex (Gresho & Chan 1990; set-up of Springel 2010 with p0 = 5): a steady
//! rotating flow whose pressure gradient balances the centrifugal force exactly, on a periodic
//! unit square of uniform density. Any change of the profile is numerical. `docs/problems.md`.

use sph::math;
use std::f64::consts::PI;

use sph::{Domain, Particles, Snapshot, Vector};

use crate::lattice::{cubic, sample};
use crate::{Metrics, Problem, ProblemError, Profiles, Scene, State, kinetic_energy};

/// Radial bins of the binned L1 of v_phi on [0, R_BINS).
pub const BINS: usize = 50;
const R_BINS: f64 = 0.5;

#[derive(Clone, Debug)]
pub struct Gresho {
    pub gamma: f64,
    /// Background pressure.
    pub p0: f64,
    pub t_end: f64,
}

impl Default for Gresho {
    fn default() -> Self {
        Self {
            gamma: 5.0 / 3.0,
            p0: 5.0,
            t_end: 1.0,
        }
    }
}

impl Gresho {
    /// Azimuthal velocity: 5r, 2 - 5r, 0 on [0, 0.2), [0.2, 0.4), beyond.
    pub fn vphi(r: f64) -> f64 {
        if r < 0.2 {
            5.0 * r
        } else if r < 0.4 {
            2.0 - 5.0 * r
        } else {
            0.0
        }
    }

    /// Pressure in equilibrium with `vphi`: dp/dr = rho vphi^2 / r with rho = 1.
    pub fn pressure(&self, r: f64) -> f64 {
        let p0 = self.p0;
        if r < 0.2 {
            p0 + 12.5 * r * r
        } else if r < 0.4 {
            p0 + 4.0 + 12.5 * r * r - 20.0 * r + 4.0 * math::ln(5.0 * r)
        } else {
            p0 - 2.0 + 4.0 * math::ln(2f64)
        }
    }

    fn polar(x: &Vector<2>, v: &Vector<2>) -> (f64, f64) {
        let r = x.norm();
        let vphi = if r > 0.0 {
            (x[0] * v[1] - x[1] * v[0]) / r
        } else {
            0.0
        };
        (r, vphi)
    }
}

/// z angular momentum about the origin.
fn angular_momentum(s: &Snapshot<2>) -> f64 {
    (0..s.len())
        .map(|i| s.m[i] * (s.x[i][0] * s.v[i][1] - s.x[i][1] * s.v[i][0]))
        .sum()
}

impl Problem<2> for Gresho {
    fn name(&self) -> &'static str {
        "gresho"
    }

    fn summary(&self) -> &'static str {
        "Gresho-Chan vortex: steady rotation balanced by pressure (gamma = 5/3, p0 = 5, t = 1)"
    }

    fn resolution_meaning(&self) -> &'static str {
        "particles per side of the square lattice (--n 64 gives 4096 particles)"
    }

    fn default_n(&self) -> usize {
        64
    }

    fn small_n(&self) -> usize {
        32
    }

    fn convergence_metrics(&self) -> &'static [&'static str] {
        &["l1_vphi"]
    }

    fn gamma(&self) -> f64 {
        self.gamma
    }

    fn domain(&self) -> Domain<2> {
        Domain::periodic(Vector::<2>::repeat(-0.5), Vector::<2>::repeat(0.5))
    }

    fn t_end(&self) -> f64 {
        self.t_end
    }

    fn initial(&self, x: &Vector<2>) -> State<2> {
        let r = x.norm();
        let v = if r > 0.0 {
            Vector::<2>::new(-x[1], x[0]) * (Self::vphi(r) / r)
        } else {
            Vector::<2>::zeros()
        };
        State {
            rho: 1.0,
            v,
            p: self.pressure(r),
            tag: 0,
        }
    }

    fn check_resolution(&self, n: usize) -> Result<(), ProblemError> {
        if n < 16 {
            return Err(ProblemError::Resolution {
                problem: "gresho",
                n: n as i64,
                need: "at least 16 particles per side (the vortex must span several kernels)"
                    .into(),
            });
        }
        Ok(())
    }

    fn scene(&self, n: usize) -> Result<Scene<2>, ProblemError> {
        self.check_resolution(n)?;
        let d = self.domain();
        let dx = 1.0 / n as f64;
        let mut p = Particles::default();
        sample(&mut p, self, &cubic(d.lo, d.hi, [n, n]), dx * dx, dx);
        Ok(Scene {
            particles: p,
            domain: d,
            gamma: self.gamma,
            t_end: self.t_end,
        })
    }

    fn measure(&self, snap: &Snapshot<2>, start: &Snapshot<2>) -> Metrics {
        // per bin: sum of v_phi, of the exact v_phi at the same particles' radii, and count
        let mut sum = [0.0; BINS];
        let mut sum_exact = [0.0; BINS];
        let mut count = [0usize; BINS];
        let (mut per_particle, mut inside) = (0.0, 0usize);
        for i in 0..snap.len() {
            let (r, vphi) = Self::polar(&snap.x[i], &snap.v[i]);
            if r < R_BINS {
                let b = ((r / R_BINS * BINS as f64) as usize).min(BINS - 1);
                let exact = Self::vphi(r);
                sum[b] += vphi;
                sum_exact[b] += exact;
                count[b] += 1;
                per_particle += (vphi - exact).abs();
                inside += 1;
            }
        }
        let (mut l1, mut l1_centre, mut filled) = (0.0, 0.0, 0usize);
        // the same L1 restricted to the bins within 0.05 of each kink of v_phi
        let mut kinks = [(0.0, 0usize); 2];
        for b in 0..BINS {
            if count[b] > 0 {
                let k = count[b] as f64;
                let centre = (b as f64 + 0.5) * R_BINS / BINS as f64;
                let err = (sum[b] - sum_exact[b]).abs() / k;
                l1 += err;
                l1_centre += (sum[b] / k - Self::vphi(centre)).abs();
                filled += 1;
                for (kink, acc) in [0.2, 0.4].iter().zip(kinks.iter_mut()) {
                    if (centre - kink).abs() < 0.05 {
                        acc.0 += err;
                        acc.1 += 1;
                    }
                }
            }
        }
        let filled = filled.max(1) as f64;
        let kink = |k: usize| kinks[k].0 / kinks[k].1.max(1) as f64;
        let (ke0, l0) = (kinetic_energy(start), angular_momentum(start));
        Metrics::from([
            ("l1_vphi".into(), l1 / filled),
            ("l1_vphi_centre".into(), l1_centre / filled),
            (
                "l1_vphi_particle".into(),
                per_particle / inside.max(1) as f64,
            ),
            ("vphi_bins".into(), BINS as f64),
            ("l1_vphi_r02".into(), kink(0)),
            ("l1_vphi_r04".into(), kink(1)),
            ("ke_loss".into(), 1.0 - kinetic_energy(snap) / ke0),
            ("l_loss".into(), 1.0 - angular_momentum(snap) / l0),
        ])
    }

    fn exact(&self, _t: f64, samples: usize) -> Option<Profiles> {
        let samples = samples.max(2);
        let r: Vec<f64> = (0..samples)
            .map(|k| R_BINS * k as f64 / (samples - 1) as f64)
            .collect();
        let p: Vec<f64> = r.iter().map(|&r| self.pressure(r)).collect();
        let g1 = self.gamma - 1.0;
        Some(Profiles {
            x_name: "r",
            columns: vec![
                ("vphi", r.iter().map(|&r| Self::vphi(r)).collect()),
                ("p", p.clone()),
                ("rho", vec![1.0; samples]),
                ("u", p.iter().map(|p| p / g1).collect()),
            ],
            x: r,
        })
    }

    fn headline(&self) -> &'static [&'static str] {
        &["l1_vphi", "l1_vphi_r02", "l1_vphi_r04", "ke_loss"]
    }
}

/// Kinetic energy of the continuum vortex, int rho vphi^2 / 2 dA (for checks).
pub fn continuum_kinetic_energy() -> f64 {
    // int_0^0.2 12.5 r^2 2 pi r dr + int_0.2^0.4 (2 - 5r)^2 / 2 2 pi r dr
    let inner = 25.0 * PI * 0.2f64.powi(4) / 4.0;
    let outer = |r: f64| PI * (2.0 * r * r - 20.0 / 3.0 * r.powi(3) + 25.0 / 4.0 * r.powi(4));
    inner + outer(0.4) - outer(0.2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::exact_snapshot;

    #[test]
    fn pressure_balances_the_centrifugal_force() {
        let g = Gresho::default();
        // continuous at the kinks
        for r in [0.2, 0.4] {
            let (a, b) = (g.pressure(r - 1e-15), g.pressure(r));
            assert!((a - b).abs() < 1e-13, "jump {} at r = {r}", a - b);
        }
        // p(r_k) - p(r_k-1) = int vphi^2 / r dr on a grid (5-point Gauss-Legendre per cell,
        // whose error for these integrands is far below round-off); cells do not straddle
        // the kinks at 0.2 and 0.4
        let gl = [
            (0.0, 128.0 / 225.0),
            (-0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
            (0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
            (-0.906_179_845_938_664, 0.236_926_885_056_189_1),
            (0.906_179_845_938_664, 0.236_926_885_056_189_1),
        ];
        for k in 1..=200 {
            let (a, b) = (0.5 * (k - 1) as f64 / 200.0, 0.5 * k as f64 / 200.0);
            let integral: f64 = gl
                .iter()
                .map(|&(x, w)| {
                    let r = 0.5 * (a + b) + 0.5 * (b - a) * x;
                    0.5 * (b - a) * w * Gresho::vphi(r).powi(2) / r
                })
                .sum();
            let dp = g.pressure(b) - g.pressure(a);
            assert!(
                (dp - integral).abs() < 1e-14,
                "[{a}, {b}]: dp {dp} vs int rho vphi^2/r dr {integral}"
            );
        }
        assert!((g.pressure(0.45) - (3.0 + 4.0 * math::ln(2f64))).abs() < 1e-15);
    }

    #[test]
    fn exact_state_measures_zero_error() {
        let g = Gresho::default();
        let s = g.scene(64).unwrap();
        let snap = exact_snapshot(&g, &s.particles.x, &s.particles.m);
        let m = g.measure(&snap, &snap);
        assert!(m["l1_vphi_particle"] < 1e-15);
        assert_eq!(m["ke_loss"], 0.0);
        assert!(m["l1_vphi"] < 1e-15);
        // the bin-centre variant has a floor from the lattice's rings: their mean radius in a
        // bin is not the bin centre
        assert!(m["l1_vphi_centre"] > 1e-3 && m["l1_vphi_centre"] < 5e-3);
        assert_eq!(m["vphi_bins"], 50.0);
        // and the lattice holds the continuum kinetic energy to O(dx^2)
        let ke = kinetic_energy(&snap);
        assert!((ke / continuum_kinetic_energy() - 1.0).abs() < 1e-3);
    }
}
