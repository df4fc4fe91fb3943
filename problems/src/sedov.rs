//! Sedov-Taylor point blast in 3D (Sedov 1959): E0 = 1 deposited with the quintic kernel around
//! the centre of a periodic unit cube of rho0 = 1 on a cubic lattice; measured at t = 0.05
//! against the similarity solution (`sedov_exact`). `docs/problems.md`.

use sph::kernel::{Kernel, QuinticSpline};
use sph::{Domain, Particles, Snapshot, Vector};

use crate::lattice::{cubic, h_guess};
use crate::sedov_exact::SedovSolution;
use crate::{Metrics, Problem, ProblemError, Profiles, Scene, State, even_outputs};

/// Radial bins on [0, 1.2 R(t)] for the binned profiles.
pub const BINS: usize = 50;
/// Tag of the particles that received part of E0.
pub const TAG_DEPOSIT: u32 = 1;
const N_MIN: usize = 8;
const N_MAX: usize = 1024;

#[derive(Clone, Debug)]
pub struct Sedov {
    pub gamma: f64,
    pub rho0: f64,
    pub e0: f64,
    pub p_ambient: f64,
    pub t_end: f64,
    exact: SedovSolution,
}

impl Default for Sedov {
    fn default() -> Self {
        let (gamma, rho0, e0) = (5.0 / 3.0, 1.0, 1.0);
        Self {
            gamma,
            rho0,
            e0,
            p_ambient: 1e-5,
            t_end: 0.05,
            exact: SedovSolution::new(3, gamma, e0, rho0).expect("standard Sedov case"),
        }
    }
}

impl Sedov {
    pub fn solution(&self) -> &SedovSolution {
        &self.exact
    }

    /// Support radius of the energy deposit on the lattice of n^3: the h of the lattice at the
    /// default neighbour number.
    pub fn deposit_h(n: usize) -> f64 {
        h_guess::<3>(1.0 / n as f64)
    }

    /// The similarity solution at x and time t > 0 as a fluid state; the ambient gas keeps
    /// `p_ambient` (the solution's own is 0).
    pub fn exact_state(&self, x: &Vector<3>, t: f64) -> State<3> {
        let r = x.norm();
        let (rho, vr, p) = self.exact.profile(r, t);
        let v = if r > 0.0 {
            x * (vr / r)
        } else {
            Vector::<3>::zeros()
        };
        State {
            rho,
            v,
            p: if r >= self.exact.shock_radius(t) {
                self.p_ambient
            } else {
                p
            },
            tag: 0,
        }
    }

    /// Mass-weighted mean u inside radius `rc` of the similarity solution at t:
    /// int p / (gamma - 1) dV / int rho dV.
    pub fn exact_mean_u(&self, rc: f64, t: f64) -> f64 {
        let e = self.exact.shell_integral(rc, t, |_, _, p| p);
        let m = self.exact.shell_integral(rc, t, |rho, _, _| rho);
        e / ((self.gamma - 1.0) * m)
    }
}

fn total_energy(s: &Snapshot<3>) -> f64 {
    (0..s.len())
        .map(|i| s.m[i] * (0.5 * s.v[i].norm_squared() + s.u[i]))
        .sum()
}

/// Position of the maximum of a parabola through three equally spaced samples (offset in
/// units of the spacing from the middle one, in [-1/2, 1/2]).
fn vertex(a: f64, b: f64, c: f64) -> f64 {
    let den = a - 2.0 * b + c;
    if den < 0.0 {
        (0.5 * (a - c) / den).clamp(-0.5, 0.5)
    } else {
        0.0
    }
}

/// The metrics formed from the radial profiles (all but `energy_err` and `profile_bins`).
const PROFILE_METRICS: [&str; 14] = [
    "l1_rho",
    "l1_vr",
    "l1_p",
    "r_shock_exact",
    "r_shock_peak",
    "r_shock_peak_err",
    "r_shock_half",
    "r_shock_half_err",
    "rho_peak",
    "rho_peak_ratio",
    "rho_max",
    "u_inner",
    "u_inner_exact",
    "u_inner_rel_err",
];

impl Problem<3> for Sedov {
    fn name(&self) -> &'static str {
        "sedov"
    }

    fn summary(&self) -> &'static str {
        "Sedov-Taylor blast: E0 = 1 in rho0 = 1, gamma = 5/3, periodic unit cube, t = 0.05 (R = 0.3475)"
    }

    fn resolution_meaning(&self) -> &'static str {
        "particles per side of the cubic lattice, n^3 in all (--n 64 gives 262,144); 8 to 1024"
    }

    fn default_n(&self) -> usize {
        32
    }

    fn small_n(&self) -> usize {
        12
    }

    fn convergence_metrics(&self) -> &'static [&'static str] {
        &["l1_rho", "l1_vr", "l1_p"]
    }

    fn gamma(&self) -> f64 {
        self.gamma
    }

    fn domain(&self) -> Domain<3> {
        Domain::periodic(Vector::<3>::repeat(-0.5), Vector::<3>::repeat(0.5))
    }

    fn t_end(&self) -> f64 {
        self.t_end
    }

    fn outputs(&self, t_end: f64) -> Vec<f64> {
        even_outputs(t_end, 5)
    }

    /// Ambient gas plus the continuous kernel deposit u = E0 W(r, h) / rho0 with the standard
    /// lattice's h (the particle scene normalises the kernel weights of its own lattice).
    fn initial(&self, x: &Vector<3>) -> State<3> {
        let h = Self::deposit_h(self.default_n());
        let w = QuinticSpline.w::<3>(x.norm(), h);
        State {
            rho: self.rho0,
            v: Vector::<3>::zeros(),
            p: self.p_ambient + (self.gamma - 1.0) * self.e0 * w,
            tag: if w > 0.0 { TAG_DEPOSIT } else { 0 },
        }
    }

    fn check_resolution(&self, n: usize) -> Result<(), ProblemError> {
        if !(N_MIN..=N_MAX).contains(&n) {
            return Err(ProblemError::Resolution {
                problem: "sedov",
                n: n as i64,
                need: format!(
                    "{N_MIN} to {N_MAX} particles per side (the kernel must fit in the box)"
                ),
            });
        }
        Ok(())
    }

    fn scene(&self, n: usize) -> Result<Scene<3>, ProblemError> {
        self.check_resolution(n)?;
        let d = self.domain();
        let dx = 1.0 / n as f64;
        let points = cubic(d.lo, d.hi, [n, n, n]);
        let mass = self.rho0 * dx * dx * dx;
        let h = h_guess::<3>(dx);
        // kernel weights of the deposit, normalised so that sum m (u - u_ambient) = E0
        let hd = Self::deposit_h(n);
        let w: Vec<f64> = points
            .iter()
            .map(|x| QuinticSpline.w::<3>(x.norm(), hd))
            .collect();
        let wsum: f64 = w.iter().sum();
        let u0 = self.p_ambient / ((self.gamma - 1.0) * self.rho0);
        let mut p = Particles::default();
        for (x, &wi) in points.iter().zip(&w) {
            let tag = if wi > 0.0 { TAG_DEPOSIT } else { 0 };
            p.push(
                *x,
                Vector::<3>::zeros(),
                mass,
                u0 + self.e0 * wi / (mass * wsum),
                h,
                tag,
            );
        }
        Ok(Scene {
            particles: p,
            domain: d,
            gamma: self.gamma,
            t_end: self.t_end,
        })
    }

    fn measure(&self, snap: &Snapshot<3>, start: &Snapshot<3>) -> Metrics {
        let mut m = Metrics::from([
            (
                "energy_err".into(),
                total_energy(snap) / total_energy(start) - 1.0,
            ),
            ("profile_bins".into(), BINS as f64),
        ]);
        let t = snap.t;
        if t.is_nan() || t <= 0.0 {
            // no blast yet: the names still, so that bounds on them can be checked
            m.extend(PROFILE_METRICS.map(|k| (k.to_string(), f64::NAN)));
            return m;
        }
        let big_r = self.exact.shock_radius(t);
        let top = 1.2 * big_r;
        let width = top / BINS as f64;
        // per bin: sums of rho, v_r, p, and of the exact values at the same radii, and count
        let mut sum = [[0.0; 6]; BINS];
        let mut count = [0usize; BINS];
        let (mut mu, mut mass_in, mut rho_max) = (0.0, 0.0, 0.0f64);
        for i in 0..snap.len() {
            let x = &snap.x[i];
            let r = x.norm();
            rho_max = rho_max.max(snap.rho[i]);
            if r < 0.5 * big_r {
                mu += snap.m[i] * snap.u[i];
                mass_in += snap.m[i];
            }
            if r >= top {
                continue;
            }
            let b = ((r / width) as usize).min(BINS - 1);
            let vr = if r > 0.0 { snap.v[i].dot(x) / r } else { 0.0 };
            let e = self.exact_state(x, t);
            let evr = if r > 0.0 { e.v.dot(x) / r } else { 0.0 };
            for (k, q) in [snap.rho[i], vr, snap.p[i], e.rho, evr, e.p]
                .into_iter()
                .enumerate()
            {
                sum[b][k] += q;
            }
            count[b] += 1;
        }
        let mean = |b: usize, k: usize| sum[b][k] / count[b] as f64;
        let filled: Vec<usize> = (0..BINS).filter(|&b| count[b] > 0).collect();
        let nf = filled.len().max(1) as f64;
        for (name, k) in [("l1_rho", 0), ("l1_vr", 1), ("l1_p", 2)] {
            let l1: f64 = filled
                .iter()
                .map(|&b| (mean(b, k) - mean(b, k + 3)).abs())
                .sum();
            m.insert(
                name.into(),
                if filled.is_empty() { f64::NAN } else { l1 / nf },
            );
        }
        let centre = |b: usize| (b as f64 + 0.5) * width;
        // the binned density peak, refined by a parabola through its neighbours
        let (mut r_peak, mut rho_peak) = (f64::NAN, f64::NAN);
        if let Some(k) = (0..filled.len()).max_by(|&a, &b| {
            mean(filled[a], 0)
                .total_cmp(&mean(filled[b], 0))
                .then(b.cmp(&a))
        }) {
            let b = filled[k];
            rho_peak = mean(b, 0);
            r_peak = centre(b);
            if k > 0 && k + 1 < filled.len() && filled[k - 1] + 1 == b && filled[k + 1] == b + 1 {
                r_peak += width * vertex(mean(b - 1, 0), rho_peak, mean(b + 1, 0));
            }
        }
        // the outermost crossing of (rho0 + rho2) / 2, interpolated between bin centres
        let (rho2, _, _) = self.exact.post_shock(t);
        let half = 0.5 * (self.rho0 + rho2);
        let mut r_half = f64::NAN;
        for k in (0..filled.len()).rev() {
            let b = filled[k];
            if mean(b, 0) > half {
                r_half = match filled.get(k + 1) {
                    Some(&o) => {
                        let (ri, ro) = (mean(b, 0), mean(o, 0));
                        centre(b) + (centre(o) - centre(b)) * (ri - half) / (ri - ro)
                    }
                    None => centre(b),
                };
                break;
            }
        }
        let u_inner = mu / mass_in;
        let u_exact = self.exact_mean_u(0.5 * big_r, t);
        m.extend([
            ("r_shock_exact".into(), big_r),
            ("r_shock_peak".into(), r_peak),
            ("r_shock_peak_err".into(), r_peak / big_r - 1.0),
            ("r_shock_half".into(), r_half),
            ("r_shock_half_err".into(), r_half / big_r - 1.0),
            ("rho_peak".into(), rho_peak),
            ("rho_peak_ratio".into(), rho_peak / rho2),
            ("rho_max".into(), rho_max),
            ("u_inner".into(), u_inner),
            ("u_inner_exact".into(), u_exact),
            ("u_inner_rel_err".into(), u_inner / u_exact - 1.0),
        ]);
        m
    }

    fn exact(&self, t: f64, samples: usize) -> Option<Profiles> {
        if t.is_nan() || t <= 0.0 {
            return None;
        }
        let pts = self.exact.sample(t, samples.max(2));
        let big_r = self.exact.shock_radius(t);
        let g1 = self.gamma - 1.0;
        let p: Vec<f64> = pts
            .iter()
            .map(|q| if q.r >= big_r { self.p_ambient } else { q.p })
            .collect();
        let u = pts.iter().zip(&p).map(|(q, p)| p / (g1 * q.rho)).collect();
        Some(Profiles {
            x_name: "r",
            x: pts.iter().map(|q| q.r).collect(),
            columns: vec![
                ("rho", pts.iter().map(|q| q.rho).collect()),
                ("vr", pts.iter().map(|q| q.vr).collect()),
                ("p", p),
                ("u", u),
            ],
        })
    }

    fn headline(&self) -> &'static [&'static str] {
        &[
            "r_shock_peak_err",
            "rho_peak",
            "l1_rho",
            "l1_vr",
            "l1_p",
            "u_inner_rel_err",
            "energy_err",
        ]
    }
}
