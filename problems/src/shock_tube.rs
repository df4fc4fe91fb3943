//! 1D Riemann problems on a periodic tube with a mirrored second interface (physics.md §8.1-8.2):
//! the left state fills [a, x0), the right state [x0, b), and the seam b = a sits far enough
//! from x0 that its waves never reach the measured interval [0, 1] by t_end.

use sph::riemann::{ExactRiemann, Middle, Primitive, Wave};
use sph::{Domain, Particles, Snapshot, Vector};

use crate::lattice::{cubic, sample};
use crate::{Metrics, Problem, ProblemError, Profiles, Scene, State, mean_abs};

/// Particle tag of each side.
pub const TAG_LEFT: u32 = 0;
pub const TAG_RIGHT: u32 = 1;

#[derive(Clone, Debug)]
pub struct ShockTube {
    pub name: &'static str,
    pub summary: &'static str,
    pub left: Primitive,
    pub right: Primitive,
    pub gamma: f64,
    pub x0: f64,
    pub t_end: f64,
    /// Periodic tube [a, b).
    pub tube: (f64, f64),
    /// Also report the internal energy at the centre x0 against the exact value there.
    pub centre_metric: bool,
    pub exact: ExactRiemann,
}

impl ShockTube {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        name: &'static str,
        summary: &'static str,
        left: (f64, f64, f64),
        right: (f64, f64, f64),
        gamma: f64,
        t_end: f64,
        tube: (f64, f64),
        centre_metric: bool,
    ) -> Self {
        let left = Primitive {
            rho: left.0,
            u: left.1,
            p: left.2,
        };
        let right = Primitive {
            rho: right.0,
            u: right.1,
            p: right.2,
        };
        let exact = ExactRiemann::new(left, right, gamma).expect("built-in Riemann data are valid");
        Self {
            name,
            summary,
            left,
            right,
            gamma,
            x0: 0.5,
            t_end,
            tube,
            centre_metric,
            exact,
        }
    }

    /// Sod (1978): (1, 0, 1) | (0.125, 0, 0.1), gamma = 1.4, t = 0.2.
    pub fn sod() -> Self {
        Self::new(
            "sod",
            "Sod shock tube: rarefaction, contact and shock (gamma = 1.4, t = 0.2)",
            (1.0, 0.0, 1.0),
            (0.125, 0.0, 0.1),
            1.4,
            0.2,
            (-0.5, 1.5),
            false,
        )
    }

    /// Einfeldt et al. (1991) 123 problem: two strong rarefactions leave a near-vacuum centre.
    /// The seam at 1.5 = -0.5 (1.0 from x0) sends collision shocks that stay outside [0, 1]
    /// until t ~ 0.3 (physics.md §8.2).
    pub fn one_two_three() -> Self {
        Self::new(
            "123",
            "Einfeldt 123 problem: two rarefactions, near-vacuum centre (gamma = 1.4, t = 0.15)",
            (1.0, -2.0, 0.4),
            (1.0, 2.0, 0.4),
            1.4,
            0.15,
            (-0.5, 1.5),
            true,
        )
    }

    /// Toro (2009) §4.3 tests 1-5 with x0 = 0.5 and the chapter-4 output times. The tube is
    /// long enough that the seam's (mirrored) Riemann problem stays outside [0, 1]: test 5's
    /// seam is a pair of fast rarefactions that needs 1.5 on the left.
    pub fn toro(k: usize) -> Self {
        let (name, summary, l, r, t, tube) = match k {
            1 => (
                "toro1",
                "Toro test 1: Sod-like rarefaction, contact, shock (t = 0.25)",
                (1.0, 0.0, 1.0),
                (0.125, 0.0, 0.1),
                0.25,
                (-0.5, 1.5),
            ),
            2 => (
                "toro2",
                "Toro test 2: the 123 problem, near-vacuum centre (t = 0.15)",
                (1.0, -2.0, 0.4),
                (1.0, 2.0, 0.4),
                0.15,
                (-0.5, 1.5),
            ),
            3 => (
                "toro3",
                "Toro test 3: left blast wave, pressure ratio 1e5 (t = 0.012)",
                (1.0, 0.0, 1000.0),
                (1.0, 0.0, 0.01),
                0.012,
                (-0.5, 1.5),
            ),
            4 => (
                "toro4",
                "Toro test 4: right blast wave, pressure ratio 1e4 (t = 0.035)",
                (1.0, 0.0, 0.01),
                (1.0, 0.0, 100.0),
                0.035,
                (-0.5, 1.5),
            ),
            5 => (
                "toro5",
                "Toro test 5: collision of two strong shocks (t = 0.035)",
                (5.99924, 19.5975, 460.894),
                (5.99242, -6.19633, 46.0950),
                0.035,
                (-1.5, 1.5),
            ),
            _ => panic!("Toro's tests are numbered 1 to 5"),
        };
        Self::new(name, summary, l, r, 1.4, t, tube, k == 2)
    }

    fn denser(&self) -> f64 {
        self.left.rho.max(self.right.rho)
    }

    /// Particles left and right of the interface at resolution `n` (n per unit length on the
    /// denser side, equal masses).
    fn side_counts(&self, n: usize) -> (usize, usize) {
        let (a, b) = self.tube;
        let (len_l, len_r) = (self.x0 - a, b - self.x0);
        let per_len = |rho: f64| n as f64 * rho / self.denser();
        let n_l = (per_len(self.left.rho) * len_l).round() as usize;
        let n_r = (per_len(self.right.rho) * len_r).round() as usize;
        (n_l, n_r)
    }

    fn exact_at(&self, x: f64, t: f64) -> Primitive {
        if t <= 0.0 {
            return if x < self.x0 { self.left } else { self.right };
        }
        self.exact.sample((x - self.x0) / t)
    }

    fn energy(&self, s: &Primitive) -> f64 {
        if s.rho > 0.0 {
            s.p / ((self.gamma - 1.0) * s.rho)
        } else {
            0.0
        }
    }
}

/// Distance over which the particle density goes from 10% to 90% of a jump from `before`
/// (left) to `after` (right) near `at`, looking within `window` either side; None when the
/// profile never crosses both levels there (the jump is smeared beyond the window).
fn jump_width(snap: &Snapshot<1>, at: f64, before: f64, after: f64, window: f64) -> Option<f64> {
    let mut pts: Vec<(f64, f64)> = (0..snap.len())
        .map(|i| (snap.x[i][0], snap.rho[i]))
        .filter(|(x, _)| (x - at).abs() < window)
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let level = |frac: f64| before + frac * (after - before);
    let crossing = |frac: f64| {
        let y = level(frac);
        pts.windows(2).find_map(|w| {
            let ((x0, r0), (x1, r1)) = (w[0], w[1]);
            ((r0 - y) * (r1 - y) <= 0.0 && r0 != r1).then(|| x0 + (y - r0) / (r1 - r0) * (x1 - x0))
        })
    };
    Some((crossing(0.9)? - crossing(0.1)?).abs())
}

impl Problem<1> for ShockTube {
    fn name(&self) -> &'static str {
        self.name
    }

    fn summary(&self) -> &'static str {
        self.summary
    }

    fn resolution_meaning(&self) -> &'static str {
        "particles per unit length in the denser initial state (equal masses; --n 800 puts 400 particles in [0, 0.5] of Sod)"
    }

    fn default_n(&self) -> usize {
        800
    }

    fn small_n(&self) -> usize {
        400
    }

    fn convergence_metrics(&self) -> &'static [&'static str] {
        &["l1_rho", "l1_v", "l1_u"]
    }

    fn gamma(&self) -> f64 {
        self.gamma
    }

    fn domain(&self) -> Domain<1> {
        Domain::periodic(Vector::<1>::new(self.tube.0), Vector::<1>::new(self.tube.1))
    }

    fn t_end(&self) -> f64 {
        self.t_end
    }

    fn initial(&self, x: &Vector<1>) -> State<1> {
        let (s, tag) = if x[0] >= self.tube.0 && x[0] < self.x0 {
            (self.left, TAG_LEFT)
        } else {
            (self.right, TAG_RIGHT)
        };
        State {
            rho: s.rho,
            v: Vector::<1>::new(s.u),
            p: s.p,
            tag,
        }
    }

    fn check_resolution(&self, n: usize) -> Result<(), ProblemError> {
        let (n_l, n_r) = self.side_counts(n);
        if n_l < 8 || n_r < 8 {
            return Err(ProblemError::Resolution {
                problem: self.name,
                n: n as i64,
                need: format!(
                    "at least 8 particles per side (got {n_l} left, {n_r} right); raise n"
                ),
            });
        }
        Ok(())
    }

    fn scene(&self, n: usize) -> Result<Scene<1>, ProblemError> {
        self.check_resolution(n)?;
        let (n_l, n_r) = self.side_counts(n);
        let (a, b) = self.tube;
        let mut p = Particles::default();
        // masses match the density exactly on each side; they differ from each other only by
        // the rounding of the particle counts
        for (state, from, to, count) in [
            (&self.left, a, self.x0, n_l),
            (&self.right, self.x0, b, n_r),
        ] {
            let dx = (to - from) / count as f64;
            let points = cubic(Vector::<1>::new(from), Vector::<1>::new(to), [count]);
            sample(&mut p, self, &points, state.rho * dx, dx);
        }
        Ok(Scene {
            particles: p,
            domain: self.domain(),
            gamma: self.gamma,
            t_end: self.t_end,
        })
    }

    fn headline(&self) -> &'static [&'static str] {
        if self.centre_metric {
            &["l1_rho", "l1_u", "u_centre"]
        } else {
            &["l1_rho", "l1_u", "contact_width", "shock_width"]
        }
    }

    fn measure(&self, snap: &Snapshot<1>, _start: &Snapshot<1>) -> Metrics {
        let t = snap.t;
        let inside: Vec<usize> = (0..snap.len())
            .filter(|&i| (0.0..=1.0).contains(&snap.x[i][0]))
            .collect();
        let ex: Vec<Primitive> = inside
            .iter()
            .map(|&i| self.exact_at(snap.x[i][0], t))
            .collect();
        let l1 = |f: &dyn Fn(usize, &Primitive) -> (f64, f64)| {
            mean_abs(inside.iter().zip(&ex).map(|(&i, e)| f(i, e)))
        };
        let mut m = Metrics::new();
        m.insert("l1_rho".into(), l1(&|i, e| (snap.rho[i], e.rho)));
        m.insert("l1_v".into(), l1(&|i, e| (snap.v[i][0], e.u)));
        m.insert("l1_p".into(), l1(&|i, e| (snap.p[i], e.p)));
        m.insert("l1_u".into(), l1(&|i, e| (snap.u[i], self.energy(e))));
        m.insert("n_measured".into(), inside.len() as f64);
        // widths of the contact and of the shocks: numerical viscosity made visible
        let waves = self.exact.waves();
        let st = self.exact.star;
        let contact = match waves.middle {
            Middle::Contact { speed }
                if (st.rho_l - st.rho_r).abs() > 0.05 * st.rho_l.max(st.rho_r) =>
            {
                Some((speed, st.rho_l, st.rho_r))
            }
            _ => None,
        };
        let shock = |w: Wave, before: f64, after: f64| match w {
            Wave::Shock { speed } => Some((speed, before, after)),
            _ => None,
        };
        for (name, jump) in [
            ("contact_width", contact),
            ("shock_width", shock(waves.right, st.rho_r, self.right.rho)),
            (
                "shock_width_left",
                shock(waves.left, self.left.rho, st.rho_l),
            ),
        ] {
            if let Some((speed, a, b)) = jump
                && let Some(w) = jump_width(snap, self.x0 + speed * t, a, b, 0.05)
            {
                m.insert(name.into(), w);
            }
        }
        if self.centre_metric {
            // mean of the two particles nearest the centre (one each side for symmetric data)
            let mut by_dist: Vec<usize> = (0..snap.len()).collect();
            by_dist.sort_by(|&i, &j| {
                let di = (snap.x[i][0] - self.x0).abs();
                let dj = (snap.x[j][0] - self.x0).abs();
                di.total_cmp(&dj).then(i.cmp(&j))
            });
            let near = &by_dist[..2.min(by_dist.len())];
            let u_c = near.iter().map(|&i| snap.u[i]).sum::<f64>() / near.len() as f64;
            let u_ex = self.energy(&self.exact_at(self.x0, t));
            m.insert("u_centre".into(), u_c);
            m.insert("u_centre_exact".into(), u_ex);
            m.insert("u_centre_rel_err".into(), (u_c - u_ex) / u_ex);
            let rho_min = inside
                .iter()
                .map(|&i| snap.rho[i])
                .fold(f64::INFINITY, f64::min);
            m.insert("rho_min".into(), rho_min);
        }
        m
    }

    fn exact(&self, t: f64, samples: usize) -> Option<Profiles> {
        let samples = samples.max(2);
        let x: Vec<f64> = (0..samples)
            .map(|k| k as f64 / (samples - 1) as f64)
            .collect();
        let st: Vec<Primitive> = x.iter().map(|&x| self.exact_at(x, t)).collect();
        Some(Profiles {
            x_name: "x",
            x: x.clone(),
            columns: vec![
                ("rho", st.iter().map(|s| s.rho).collect()),
                ("vx", st.iter().map(|s| s.u).collect()),
                ("p", st.iter().map(|s| s.p).collect()),
                ("u", st.iter().map(|s| self.energy(s)).collect()),
            ],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sod_scene_has_the_requested_resolution() {
        let sod = ShockTube::sod();
        let s = sod.scene(800).unwrap();
        let left = s.particles.tag.iter().filter(|&&t| t == TAG_LEFT).count();
        let in_half = s
            .particles
            .x
            .iter()
            .filter(|x| (0.0..0.5).contains(&x[0]))
            .count();
        assert_eq!((left, s.particles.len(), in_half), (800, 900, 400));
        let mass: f64 = s.particles.m.iter().sum();
        assert!((mass - 1.125).abs() < 1e-12);
        assert!(sod.scene(10).is_err());
    }

    #[test]
    fn measuring_the_exact_solution_gives_zero_error() {
        let p = ShockTube::one_two_three();
        let s = p.scene(400).unwrap();
        let t = 0.1;
        let mut snap = Snapshot {
            t,
            ..Default::default()
        };
        for (i, x) in s.particles.x.iter().enumerate() {
            let e = p.exact_at(x[0], t);
            snap.x.push(*x);
            snap.v.push(Vector::<1>::new(e.u));
            snap.m.push(s.particles.m[i]);
            snap.rho.push(e.rho);
            snap.p.push(e.p);
            snap.u.push(p.energy(&e));
            snap.h.push(0.0);
            snap.tag.push(0);
        }
        let m = p.measure(&snap, &snap);
        for k in ["l1_rho", "l1_v", "l1_p", "l1_u"] {
            assert!(m[k] < 1e-14, "{k} = {}", m[k]);
        }
        // the two central particles sit symmetrically inside the star region
        assert!(m["u_centre_rel_err"].abs() < 1e-12);
        assert!((m["u_centre_exact"] - 0.00189387 / (0.4 * 0.0218521)).abs() < 1e-5);
    }
}

#[cfg(test)]
mod seam_tests {
    use super::*;
    use sph::riemann::ExactRiemann;

    /// Neither the seam's waves nor the main problem's reach where they must not by t_end.
    #[test]
    fn seams_stay_outside_the_measured_interval() {
        let mut tubes = vec![ShockTube::sod(), ShockTube::one_two_three()];
        tubes.extend((1..=5).map(ShockTube::toro));
        for p in tubes {
            let (a, b) = p.tube;
            let (lo, hi) = p.exact.waves().extent();
            let seam = ExactRiemann::new(p.right, p.left, p.gamma).unwrap();
            let (slo, shi) = seam.waves().extent();
            let t = p.t_end;
            assert!(
                a + shi * t < 0.0 && b + slo * t > 1.0,
                "{}: seam waves reach [0, 1]",
                p.name
            );
            assert!(
                p.x0 + lo * t > a && p.x0 + hi * t < b,
                "{}: waves reach the seam",
                p.name
            );
        }
    }
}
