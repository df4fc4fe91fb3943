//! Hydrostatic square (Saitoh & Makino 2013): a dense square in pressure equilibrium with a
//! light surrounding, equal masses. The exact solution is the initial state at rest; a scheme
//! with a spurious surface tension at the contact rounds the square into a disc.
//! `docs/problems.md`.

use sph::{Domain, Particles, Snapshot, Vector};

use crate::lattice::{cubic, fill, sample};
use crate::{Metrics, Problem, ProblemError, Profiles, Scene, State, kinetic_energy};

pub const TAG_LIGHT: u32 = 0;
pub const TAG_DENSE: u32 = 1;

/// Half side of the dense square.
const HALF: f64 = 0.25;

#[derive(Clone, Debug)]
pub struct Square {
    pub gamma: f64,
    pub p: f64,
    pub rho_dense: f64,
    pub rho_light: f64,
    pub t_end: f64,
}

impl Default for Square {
    fn default() -> Self {
        Self {
            gamma: 5.0 / 3.0,
            p: 2.5,
            rho_dense: 4.0,
            rho_light: 1.0,
            t_end: 2.0,
        }
    }
}

/// 4-fold moment of points about their centroid, normalised so that a uniformly filled
/// axis-aligned square gives 1 and a disc (or any shape with no 4-fold structure) gives 0:
/// S = -(7/3) sum (x^4 - 6 x^2 y^2 + y^4) / sum (x^2 + y^2)^2, i.e. -(7/3) <r^4 cos 4 theta> /
/// <r^4>. A square turned by 45 degrees gives -1.
pub fn squareness(points: &[Vector<2>]) -> f64 {
    let n = points.len().max(1) as f64;
    let c: Vector<2> = points.iter().sum::<Vector<2>>() / n;
    let (mut num, mut den) = (0.0, 0.0);
    for p in points {
        let (x, y) = (p[0] - c[0], p[1] - c[1]);
        let (x2, y2) = (x * x, y * y);
        num += x2 * x2 - 6.0 * x2 * y2 + y2 * y2;
        den += (x2 + y2) * (x2 + y2);
    }
    -7.0 / 3.0 * num / den
}

impl Problem<2> for Square {
    fn name(&self) -> &'static str {
        "square"
    }

    fn summary(&self) -> &'static str {
        "hydrostatic square: dense square (rho 4) at rest in light gas (rho 1), p = 2.5, t = 2"
    }

    fn resolution_meaning(&self) -> &'static str {
        "particles per side of the dense square; the light gas has the same count per unit length at twice the spacing (--n 64 gives 4096 + 3072 particles); even"
    }

    fn default_n(&self) -> usize {
        64
    }

    fn small_n(&self) -> usize {
        32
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
        let inside = x[0].abs() < HALF && x[1].abs() < HALF;
        State {
            rho: if inside {
                self.rho_dense
            } else {
                self.rho_light
            },
            v: Vector::<2>::zeros(),
            p: self.p,
            tag: if inside { TAG_DENSE } else { TAG_LIGHT },
        }
    }

    fn check_resolution(&self, n: usize) -> Result<(), ProblemError> {
        // equal masses need dx_light / dx_dense = sqrt(rho_dense / rho_light) = 2 on a lattice
        // that also fits the square: the dense lattice has n per side, the light one n per unit
        if n < 8 || !n.is_multiple_of(2) {
            return Err(ProblemError::Resolution {
                problem: "square",
                n: n as i64,
                need: "an even number of at least 8".into(),
            });
        }
        Ok(())
    }

    fn scene(&self, n: usize) -> Result<Scene<2>, ProblemError> {
        self.check_resolution(n)?;
        let d = self.domain();
        let dense_dx = 2.0 * HALF / n as f64;
        let light_dx = 1.0 / n as f64;
        let mass = self.rho_dense * dense_dx * dense_dx;
        let dense = cubic(
            Vector::<2>::repeat(-HALF),
            Vector::<2>::repeat(HALF),
            [n, n],
        );
        let light = fill(cubic(d.lo, d.hi, [n, n]), |x| {
            !(x[0].abs() < HALF && x[1].abs() < HALF)
        });
        let mut p = Particles::default();
        sample(&mut p, self, &dense, mass, dense_dx);
        sample(&mut p, self, &light, mass, light_dx);
        Ok(Scene {
            particles: p,
            domain: d,
            gamma: self.gamma,
            t_end: self.t_end,
        })
    }

    fn measure(&self, snap: &Snapshot<2>, _start: &Snapshot<2>) -> Metrics {
        let n = snap.len().max(1) as f64;
        let mean_p = snap.p.iter().sum::<f64>() / n;
        let var_p = snap.p.iter().map(|p| (p - mean_p).powi(2)).sum::<f64>() / n;
        let dense: Vec<Vector<2>> = (0..snap.len())
            .filter(|&i| snap.tag[i] == TAG_DENSE)
            .map(|i| snap.x[i])
            .collect();
        // half a dense spacing of slack: the initial lattice's outer rows sit half a spacing
        // inside the edge
        let dense_dx = 2.0 * HALF / (dense.len() as f64).sqrt();
        let limit = HALF + 0.5 * dense_dx;
        let outside = dense
            .iter()
            .filter(|x| x[0].abs() > limit || x[1].abs() > limit)
            .count();
        Metrics::from([
            ("sigma_p".into(), var_p.sqrt() / mean_p),
            (
                "dense_outside".into(),
                outside as f64 / dense.len().max(1) as f64,
            ),
            ("squareness".into(), squareness(&dense)),
            ("kinetic_energy".into(), kinetic_energy(snap)),
        ])
    }

    fn exact(&self, _t: f64, samples: usize) -> Option<Profiles> {
        // the state at rest along the x axis (y = 0)
        let samples = samples.max(2);
        let x: Vec<f64> = (0..samples)
            .map(|k| -0.5 + k as f64 / (samples - 1) as f64)
            .collect();
        let st: Vec<State<2>> = x
            .iter()
            .map(|&x| self.initial(&Vector::<2>::new(x, 0.0)))
            .collect();
        let g1 = self.gamma - 1.0;
        Some(Profiles {
            x_name: "x",
            columns: vec![
                ("rho", st.iter().map(|s| s.rho).collect()),
                ("vx", vec![0.0; samples]),
                ("vy", vec![0.0; samples]),
                ("p", st.iter().map(|s| s.p).collect()),
                ("u", st.iter().map(|s| s.p / (g1 * s.rho)).collect()),
            ],
            x,
        })
    }

    fn headline(&self) -> &'static [&'static str] {
        &["sigma_p", "dense_outside", "squareness"]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::exact_snapshot;

    #[test]
    fn counts_masses_and_the_initial_metrics() {
        let sq = Square::default();
        let s = sq.scene(64).unwrap();
        let dense = s.particles.tag.iter().filter(|&&t| t == TAG_DENSE).count();
        assert_eq!((dense, s.particles.len() - dense), (4096, 3072));
        assert!(s.particles.m.iter().all(|&m| m == s.particles.m[0]));
        let mass: f64 = s.particles.m.iter().sum();
        assert!((mass - 1.75).abs() < 1e-12, "total mass {mass}");
        let snap = exact_snapshot(&sq, &s.particles.x, &s.particles.m);
        let m = sq.measure(&snap, &snap);
        assert_eq!(m["sigma_p"], 0.0);
        assert_eq!(m["dense_outside"], 0.0);
        assert_eq!(m["kinetic_energy"], 0.0);
        // a lattice square is a square to O(dx^2)
        assert!((m["squareness"] - 1.0).abs() < 2e-3, "{}", m["squareness"]);
        assert!(sq.scene(63).is_err() && sq.scene(4).is_err());
    }

    #[test]
    fn squareness_separates_a_square_from_a_disc() {
        let grid = cubic(
            Vector::<2>::repeat(-0.5),
            Vector::<2>::repeat(0.5),
            [400, 400],
        );
        let disc = fill(grid.clone(), |x| x.norm() < 0.28);
        let square = fill(grid.clone(), |x| x[0].abs() < 0.25 && x[1].abs() < 0.25);
        let diamond = fill(grid, |x| x[0].abs() + x[1].abs() < 0.35);
        assert!(squareness(&disc).abs() < 1e-3, "{}", squareness(&disc));
        assert!((squareness(&square) - 1.0).abs() < 1e-4);
        assert!((squareness(&diamond) + 1.0).abs() < 1e-2);
        // a particle pushed out of an edge is counted by dense_outside
        let sq = Square::default();
        let s = sq.scene(16).unwrap();
        let mut snap = exact_snapshot(&sq, &s.particles.x, &s.particles.m);
        let k = snap.tag.iter().position(|&t| t == TAG_DENSE).unwrap();
        snap.x[k][0] = 0.3;
        let m = sq.measure(&snap, &snap);
        assert_eq!(m["dense_outside"], 1.0 / 256.0);
    }
}
