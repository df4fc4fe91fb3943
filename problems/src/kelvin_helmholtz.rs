//! Kelvin-Helmholtz instability, the study's set-up: Springel's (2010) sharp-interface shear
//! layers, densities 2 | 1, v_x = +-0.5, p = 2.5, with a Gaussian-localised single-mode v_y
//! perturbation of amplitude 0.025. Equal masses. The growth of the seeded mode is measured
//! against linear theory. `docs/problems.md`.

use sph::math;
use std::f64::consts::PI;

use sph::{Domain, Particles, Snapshot, Vector};

use crate::lattice::{cubic, sample};
use crate::{Metrics, Problem, ProblemError, Profiles, Scene, Series, State, every};

pub const TAG_LIGHT: u32 = 0;
pub const TAG_DENSE: u32 = 1;

#[derive(Clone, Debug)]
pub struct KelvinHelmholtz {
    pub gamma: f64,
    pub p: f64,
    pub rho_dense: f64,
    pub rho_light: f64,
    /// Shear speed of each layer (dense +v, light -v).
    pub v: f64,
    /// Amplitude of the v_y perturbation.
    pub amplitude: f64,
    /// Width of the Gaussians localising the perturbation at the interfaces.
    pub width: f64,
    /// Wavenumber of the seeded mode (two wavelengths across the box).
    pub k: f64,
    pub t_end: f64,
}

impl Default for KelvinHelmholtz {
    fn default() -> Self {
        let kh = Self {
            gamma: 5.0 / 3.0,
            p: 2.5,
            rho_dense: 2.0,
            rho_light: 1.0,
            v: 0.5,
            amplitude: 0.025,
            width: 0.05,
            k: 4.0 * PI,
            t_end: 0.0,
        };
        Self {
            t_end: 2.0 * kh.tau(),
            ..kh
        }
    }
}

/// How often the growth series is sampled (besides the snapshot outputs).
const SERIES_EVERY: f64 = 0.02;
/// Snapshot cadence.
const OUTPUT_EVERY: f64 = 0.1;

impl KelvinHelmholtz {
    /// Linear growth rate of a sharp, incompressible shear layer:
    /// omega = k dv sqrt(rho1 rho2) / (rho1 + rho2), dv = 2 v.
    pub fn omega(&self) -> f64 {
        let (a, b) = (self.rho_dense, self.rho_light);
        self.k * 2.0 * self.v * (a * b).sqrt() / (a + b)
    }

    /// tau_KH = 2 pi / omega = lambda (rho1 + rho2) / (sqrt(rho1 rho2) dv) = 1.061 here.
    pub fn tau(&self) -> f64 {
        2.0 * PI / self.omega()
    }

    fn dense(y: f64) -> bool {
        y > 0.25 && y < 0.75
    }

    /// Mode amplitude of McNally et al. (2012): the sin/cos(kx) projections of v_y weighted by
    /// exp(-k |distance to the nearer interface|), with the volumes m/rho.
    fn mode_amplitude(&self, s: &Snapshot<2>) -> f64 {
        let (mut sn, mut cs, mut d) = (0.0, 0.0, 0.0);
        for i in 0..s.len() {
            let (x, y) = (s.x[i][0], s.x[i][1]);
            let dist = if y < 0.5 {
                (y - 0.25).abs()
            } else {
                (0.75 - y).abs()
            };
            let w = s.m[i] / s.rho[i] * math::exp(-self.k * dist);
            let vy = s.v[i][1];
            sn += w * vy * math::sin(self.k * x);
            cs += w * vy * math::cos(self.k * x);
            d += w;
        }
        2.0 * ((sn / d).powi(2) + (cs / d).powi(2)).sqrt()
    }
}

/// Least-squares slope of ln(value) against t over the linear phase of a growth series.
///
/// The linear phase is chosen from the data: it starts at the first sample after t = 0.1
/// (the perturbation first adjusts to the eigenmode) and ends at the last sample below a third
/// of the series maximum (the mode saturates as the billows roll up), so that the fit sees
/// exponential growth only. Returns (rate, t_first, t_last, samples) or None with fewer than
/// three samples in that window or a non-positive value in it.
pub fn growth_fit(series: &[(f64, f64)]) -> Option<(f64, f64, f64, usize)> {
    let max = series.iter().map(|s| s.1).fold(f64::NEG_INFINITY, f64::max);
    let end = series
        .iter()
        .position(|&(t, v)| t > 0.1 && v >= max / 3.0)
        .unwrap_or(series.len());
    let pts: Vec<(f64, f64)> = series[..end]
        .iter()
        .filter(|s| s.0 > 0.1)
        .copied()
        .collect();
    if pts.len() < 3 || pts.iter().any(|s| s.1.is_nan() || s.1 <= 0.0) {
        return None;
    }
    let n = pts.len() as f64;
    let mt = pts.iter().map(|s| s.0).sum::<f64>() / n;
    let ml = pts.iter().map(|s| math::ln(s.1)).sum::<f64>() / n;
    let sxy: f64 = pts.iter().map(|s| (s.0 - mt) * (math::ln(s.1) - ml)).sum();
    let sxx: f64 = pts.iter().map(|s| (s.0 - mt).powi(2)).sum();
    Some((sxy / sxx, pts[0].0, pts[pts.len() - 1].0, pts.len()))
}

impl Problem<2> for KelvinHelmholtz {
    fn name(&self) -> &'static str {
        "kh"
    }

    fn summary(&self) -> &'static str {
        "Kelvin-Helmholtz instability: sharp shear layers rho 2 | 1, v_x = +-0.5, A = 0.025, to 2 tau_KH"
    }

    fn resolution_meaning(&self) -> &'static str {
        "particles per unit length of the dense layer's square lattice; the light layers hold a 45-degree lattice at half the density, 3/4 n^2 particles in all (--n 512 gives 196,608); a multiple of 4"
    }

    fn default_n(&self) -> usize {
        128
    }

    fn small_n(&self) -> usize {
        64
    }

    /// The study's meshes: 4096^2 for the paper; 512^2 is the stored reference here.
    fn default_mesh_n(&self) -> usize {
        512
    }

    fn gamma(&self) -> f64 {
        self.gamma
    }

    fn domain(&self) -> Domain<2> {
        Domain::periodic(Vector::<2>::zeros(), Vector::<2>::repeat(1.0))
    }

    fn t_end(&self) -> f64 {
        self.t_end
    }

    fn outputs(&self, t_end: f64) -> Vec<f64> {
        every(t_end, OUTPUT_EVERY)
    }

    fn series_times(&self, t_end: f64) -> Vec<f64> {
        every(t_end, SERIES_EVERY)
    }

    fn initial(&self, x: &Vector<2>) -> State<2> {
        let dense = Self::dense(x[1]);
        let g = |y0: f64| math::exp(-((x[1] - y0) / self.width).powi(2));
        let vy = self.amplitude * math::sin(self.k * x[0]) * (g(0.25) + g(0.75));
        State {
            rho: if dense {
                self.rho_dense
            } else {
                self.rho_light
            },
            v: Vector::<2>::new(if dense { self.v } else { -self.v }, vy),
            p: self.p,
            tag: if dense { TAG_DENSE } else { TAG_LIGHT },
        }
    }

    fn check_resolution(&self, n: usize) -> Result<(), ProblemError> {
        if n < 16 || !n.is_multiple_of(4) {
            return Err(ProblemError::Resolution {
                problem: "kh",
                n: n as i64,
                need: "a multiple of 4, at least 16".into(),
            });
        }
        Ok(())
    }

    fn scene(&self, n: usize) -> Result<Scene<2>, ProblemError> {
        self.check_resolution(n)?;
        let dx = 1.0 / n as f64;
        // dense band: square lattice of spacing dx, n x n/2 points
        let dense = cubic(
            Vector::<2>::new(0.0, 0.25),
            Vector::<2>::new(1.0, 0.75),
            [n, n / 2],
        );
        // light bands: rows dx apart, points 2 dx apart in a row, alternate rows shifted by
        // dx: a square lattice turned by 45 degrees with spacing sqrt(2) dx, density 1/2
        let mut light = Vec::with_capacity(n * n / 4);
        for j in (0..n / 4).chain(3 * n / 4..n) {
            let y = (j as f64 + 0.5) * dx;
            for i in 0..n / 2 {
                let x = (2 * i + j % 2) as f64 * dx + 0.5 * dx;
                light.push(Vector::<2>::new(x, y));
            }
        }
        let mass = self.rho_dense * dx * dx;
        let mut p = Particles::default();
        sample(&mut p, self, &dense, mass, dx);
        sample(&mut p, self, &light, mass, 2f64.sqrt() * dx);
        Ok(Scene {
            particles: p,
            domain: self.domain(),
            gamma: self.gamma,
            t_end: self.t_end,
        })
    }

    fn series(&self, snap: &Snapshot<2>, _start: &Snapshot<2>) -> Metrics {
        let vy_max = snap.v.iter().map(|v| v[1].abs()).fold(0.0, f64::max);
        let ke_y: f64 = (0..snap.len())
            .map(|i| 0.5 * snap.m[i] * snap.v[i][1].powi(2))
            .sum();
        Metrics::from([
            ("mode_amplitude".into(), self.mode_amplitude(snap)),
            ("vy_max".into(), vy_max),
            ("ke_y".into(), ke_y),
        ])
    }

    fn series_metrics(&self, series: &Series) -> Metrics {
        let mut m = Metrics::from([("omega_linear".into(), self.omega())]);
        // NaN where the series allows no fit: the names are always there (records drop NaN)
        let (rate, t0, t1, k) = series
            .get("mode_amplitude")
            .and_then(|s| growth_fit(s))
            .map_or((f64::NAN, f64::NAN, f64::NAN, f64::NAN), |(r, a, b, k)| {
                (r, a, b, k as f64)
            });
        m.insert("growth_rate".into(), rate);
        m.insert("growth_rate_rel".into(), rate / self.omega());
        m.insert("growth_fit_t0".into(), t0);
        m.insert("growth_fit_t1".into(), t1);
        m.insert("growth_fit_samples".into(), k);
        let last = series
            .get("mode_amplitude")
            .and_then(|s| s.last())
            .map_or(f64::NAN, |p| p.1);
        m.insert("mode_amplitude_end".into(), last);
        m
    }

    fn measure(&self, snap: &Snapshot<2>, start: &Snapshot<2>) -> Metrics {
        self.series(snap, start)
    }

    fn exact(&self, _t: f64, _samples: usize) -> Option<Profiles> {
        None
    }

    fn headline(&self) -> &'static [&'static str] {
        &["growth_rate", "growth_rate_rel", "mode_amplitude_end"]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::exact_snapshot;

    #[test]
    fn the_study_counts_and_linear_theory() {
        let kh = KelvinHelmholtz::default();
        assert!((kh.omega() - 5.924).abs() < 1e-3, "{}", kh.omega());
        assert!((kh.tau() - 1.061).abs() < 1e-3);
        for (n, total) in [(512, 196_608), (128, 12_288)] {
            let s = kh.scene(n).unwrap();
            assert_eq!(s.particles.len(), total);
            let dense = s.particles.tag.iter().filter(|&&t| t == TAG_DENSE).count();
            assert_eq!(dense, n * n / 2);
            let mass: f64 = s.particles.m.iter().sum();
            assert!((mass - 1.5).abs() < 1e-10);
            assert!(s.particles.m.iter().all(|&m| m == s.particles.m[0]));
        }
        assert!(kh.scene(130).is_err());
    }

    #[test]
    fn mode_amplitude_of_the_seed_and_the_growth_fit() {
        let kh = KelvinHelmholtz::default();
        let s = kh.scene(128).unwrap();
        let snap = exact_snapshot(&kh, &s.particles.x, &s.particles.m);
        let a0 = kh.mode_amplitude(&snap);
        // the weighted projection of A sin(kx) g(y) is of order A
        assert!(a0 > 0.2 * kh.amplitude && a0 < 2.0 * kh.amplitude, "{a0}");
        // a perturbation in cos(kx) has the same amplitude (phase invariance)
        let mut shifted = snap.clone();
        for i in 0..shifted.len() {
            shifted.x[i][0] = (shifted.x[i][0] + 0.125).rem_euclid(1.0);
        }
        assert!((kh.mode_amplitude(&shifted) / a0 - 1.0).abs() < 1e-3);
        // a synthetic exponential with saturation recovers its rate
        let series: Vec<(f64, f64)> = (0..=100)
            .map(|k| {
                let t = 0.02 * k as f64;
                (t, (0.01 * math::exp(5.0 * t)).min(0.2))
            })
            .collect();
        let (rate, t0, t1, k) = growth_fit(&series).unwrap();
        assert!(
            (rate - 5.0).abs() < 1e-9 && t0 > 0.1 && t1 < 0.4 && k >= 3,
            "{rate}"
        );
    }
}
