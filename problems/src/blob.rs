//! Blob test (Agertz et al. 2007): a cold, dense sphere (chi = 10) in pressure equilibrium with
//! a supersonic wind (v_w = 2.7 c_w) in a periodic 10 x 10 x 30 R_cl box. Equal masses; the
//! cloud lattice is the wind's shrunk by chi^(1/3). The cloud mass fraction is tracked over
//! time. `docs/problems.md`.

use sph::math;
use std::f64::consts::PI;

use sph::{Domain, Particles, Snapshot, Vector};

use crate::lattice::{cubic, fill, sample};
use crate::{Metrics, Problem, ProblemError, Profiles, Scene, Series, State, every};

pub const TAG_WIND: u32 = 0;
pub const TAG_CLOUD: u32 = 1;
const N_MIN: usize = 2;
const N_MAX: usize = 16;

#[derive(Clone, Debug)]
pub struct Blob {
    pub gamma: f64,
    /// Density contrast rho_cl / rho_w.
    pub chi: f64,
    /// Wind speed in units of the wind's own sound speed.
    pub mach: f64,
    pub rho_wind: f64,
    pub pressure: f64,
    pub r_cloud: f64,
    /// Amplitude of the surface velocity perturbation in units of v_w.
    pub perturbation: f64,
    pub t_end: f64,
}

impl Default for Blob {
    fn default() -> Self {
        let b = Self {
            gamma: 5.0 / 3.0,
            chi: 10.0,
            mach: 2.7,
            rho_wind: 1.0,
            pressure: 1.0,
            r_cloud: 1.0,
            perturbation: 0.01,
            t_end: 0.0,
        };
        Self {
            t_end: 4.0 * b.tau_kh(),
            ..b
        }
    }
}

/// Polar mode numbers of the perturbation (theta from the wind axis, phi about it) and the
/// half-width of the shell it lives in, in units of R_cl.
const MODE_THETA: f64 = 8.0;
const MODE_PHI: f64 = 4.0;
const SHELL: f64 = 0.3;

impl Blob {
    pub fn sound_speed_wind(&self) -> f64 {
        (self.gamma * self.pressure / self.rho_wind).sqrt()
    }

    /// v_w = Mach c_w with c_w = sqrt(gamma P / rho_w).
    pub fn v_wind(&self) -> f64 {
        self.mach * self.sound_speed_wind()
    }

    /// tau_KH = 1.6 tau_cr, tau_cr = 2 R_cl sqrt(chi) / v_w (Agertz et al. 2007).
    pub fn tau_kh(&self) -> f64 {
        1.6 * 2.0 * self.r_cloud * self.chi.sqrt() / self.v_wind()
    }

    pub fn size(&self) -> Vector<3> {
        Vector::<3>::new(10.0, 10.0, 30.0) * self.r_cloud
    }

    /// Cloud centre: on the box axis, 5 R_cl downstream of the upstream face z = 0.
    pub fn centre(&self) -> Vector<3> {
        Vector::<3>::new(5.0, 5.0, 5.0) * self.r_cloud
    }

    pub fn rho_cloud(&self) -> f64 {
        self.chi * self.rho_wind
    }

    /// Specific internal energy of the wind (T_w is proportional to it).
    pub fn u_wind(&self) -> f64 {
        self.pressure / ((self.gamma - 1.0) * self.rho_wind)
    }

    /// The wind lattice spacing for n wind particles per R_cl, and the cloud's.
    pub fn spacings(&self, n: usize) -> (f64, f64) {
        let dx = self.r_cloud / n as f64;
        (dx, dx / math::cbrt(self.chi))
    }

    /// Mass of the particles counted as cloud: rho > 0.64 rho_cl and u < 0.9 u_w.
    pub fn cloud_mass(&self, s: &Snapshot<3>) -> f64 {
        let (rho_min, u_max) = (0.64 * self.rho_cloud(), 0.9 * self.u_wind());
        (0..s.len())
            .filter(|&i| s.rho[i] > rho_min && s.u[i] < u_max)
            .map(|i| s.m[i])
            // from +0: an empty `sum` of f64 is -0, printed as a negative fraction
            .fold(0.0, |a, b| a + b)
    }

    /// Radial velocity perturbation at offset d from the cloud centre: eps v_w cos(8 theta)
    /// cos(4 phi) cos^2(pi/2 (r - R) / w) for |r - R| < w = 0.3 R_cl.
    fn perturbation(&self, d: &Vector<3>) -> Vector<3> {
        let r = d.norm();
        let s = (r - self.r_cloud) / (SHELL * self.r_cloud);
        if s.abs() >= 1.0 {
            return Vector::<3>::zeros();
        }
        let theta = math::acos((d[2] / r).clamp(-1.0, 1.0));
        let phi = math::atan2(d[1], d[0]);
        // compact cos^2 bump across the surface
        let shell = math::cos(0.5 * PI * s).powi(2);
        let a = self.perturbation
            * self.v_wind()
            * math::cos(MODE_THETA * theta)
            * math::cos(MODE_PHI * phi)
            * shell;
        d * (a / r)
    }
}

impl Problem<3> for Blob {
    fn name(&self) -> &'static str {
        "blob"
    }

    fn summary(&self) -> &'static str {
        "Blob test: chi = 10 cloud in a Mach 2.7 wind, 10 x 10 x 30 R_cl periodic box, to 4 tau_KH"
    }

    fn resolution_meaning(&self) -> &'static str {
        "wind particles per cloud radius (--n 8 gives 1,555,383 particles, the study's 1,555,408); 2 to 16"
    }

    fn default_n(&self) -> usize {
        4
    }

    fn small_n(&self) -> usize {
        2
    }

    /// Cells per cloud radius: the study's 200 x 200 x 600 mesh is 20; 10 (100 x 100 x 300) is
    /// the stored reference here.
    fn default_mesh_n(&self) -> usize {
        10
    }

    fn gamma(&self) -> f64 {
        self.gamma
    }

    fn domain(&self) -> Domain<3> {
        Domain::periodic(Vector::<3>::zeros(), self.size())
    }

    fn t_end(&self) -> f64 {
        self.t_end
    }

    fn outputs(&self, t_end: f64) -> Vec<f64> {
        every(t_end, 0.5 * self.tau_kh())
    }

    fn series_times(&self, t_end: f64) -> Vec<f64> {
        every(t_end, 0.1 * self.tau_kh())
    }

    fn initial(&self, x: &Vector<3>) -> State<3> {
        let d = x - self.centre();
        let cloud = d.norm() < self.r_cloud;
        let wind = if cloud {
            Vector::<3>::zeros()
        } else {
            Vector::<3>::new(0.0, 0.0, self.v_wind())
        };
        State {
            rho: if cloud {
                self.rho_cloud()
            } else {
                self.rho_wind
            },
            v: wind + self.perturbation(&d),
            p: self.pressure,
            tag: if cloud { TAG_CLOUD } else { TAG_WIND },
        }
    }

    fn check_resolution(&self, n: usize) -> Result<(), ProblemError> {
        if !(N_MIN..=N_MAX).contains(&n) {
            return Err(ProblemError::Resolution {
                problem: "blob",
                n: n as i64,
                need: format!("{N_MIN} to {N_MAX} wind particles per cloud radius"),
            });
        }
        Ok(())
    }

    fn scene(&self, n: usize) -> Result<Scene<3>, ProblemError> {
        self.check_resolution(n)?;
        let (dx, dxc) = self.spacings(n);
        let (c, rc) = (self.centre(), self.r_cloud);
        let wind = fill(
            cubic(Vector::<3>::zeros(), self.size(), [10 * n, 10 * n, 30 * n]),
            |x| (x - c).norm() >= rc,
        );
        // cloud lattice: cell centres of a cube of k^3 cells of edge dxc centred on the cloud
        let k = (2.0 * rc / dxc).ceil() as usize + 2;
        let half = Vector::<3>::repeat(0.5 * k as f64 * dxc);
        let cloud = fill(cubic(c - half, c + half, [k, k, k]), |x| {
            (x - c).norm() < rc
        });
        let mass = self.rho_wind * dx * dx * dx;
        let mut p = Particles::default();
        sample(&mut p, self, &wind, mass, dx);
        sample(&mut p, self, &cloud, mass, dxc);
        Ok(Scene {
            particles: p,
            domain: self.domain(),
            gamma: self.gamma,
            t_end: self.t_end,
        })
    }

    fn series(&self, snap: &Snapshot<3>, start: &Snapshot<3>) -> Metrics {
        let m0 = self.cloud_mass(start);
        let m = self.cloud_mass(snap);
        Metrics::from([
            ("cloud_fraction".into(), m / m0),
            (
                "cloud_fraction_analytic".into(),
                m / (4.0 / 3.0 * PI * self.r_cloud.powi(3) * self.rho_cloud()),
            ),
        ])
    }

    fn series_metrics(&self, series: &Series) -> Metrics {
        let tau = self.tau_kh();
        let mut m = Metrics::from([("tau_kh".into(), tau)]);
        if let Some(s) = series.get("cloud_fraction") {
            for k in 1..=4 {
                let target = k as f64 * tau;
                let near = s
                    .iter()
                    .min_by(|a, b| (a.0 - target).abs().total_cmp(&(b.0 - target).abs()));
                if let Some(&(t, f)) = near
                    && (t - target).abs() <= 0.05 * tau
                {
                    m.insert(format!("cloud_fraction_{k}tkh"), f);
                }
            }
        }
        m
    }

    fn measure(&self, snap: &Snapshot<3>, start: &Snapshot<3>) -> Metrics {
        let mut m = self.series(snap, start);
        m.insert("t_over_tau_kh".into(), snap.t / self.tau_kh());
        m
    }

    fn exact(&self, _t: f64, _samples: usize) -> Option<Profiles> {
        None
    }

    fn headline(&self) -> &'static [&'static str] {
        // the fraction at the run's end first: a short run reaches none of the tau_KH marks
        &[
            "cloud_fraction",
            "cloud_fraction_1tkh",
            "cloud_fraction_2tkh",
            "cloud_fraction_3tkh",
            "cloud_fraction_4tkh",
        ]
    }
}
