//! Exact solutions as CSV.

use anyhow::{Context, Result, ensure};
use clap::Subcommand;
use std::io::Write;

use sph::riemann::{ExactRiemann, Primitive};

#[derive(Subcommand)]
pub enum ExactCmd {
    /// Exact Riemann problem (ideal gas): columns x,rho,vx,p,u with u the specific internal
    /// energy and vx the velocity.
    Riemann {
        /// Left state RHO,U,P.
        #[arg(long, allow_hyphen_values = true)]
        left: String,
        /// Right state RHO,U,P.
        #[arg(long, allow_hyphen_values = true)]
        right: String,
        #[arg(long, default_value_t = 1.4, allow_negative_numbers = true, value_parser = crate::args::finite)]
        gamma: f64,
        /// Initial discontinuity position.
        #[arg(long, default_value_t = 0.5, allow_negative_numbers = true, value_parser = crate::args::finite)]
        x0: f64,
        /// Time.
        #[arg(long, allow_negative_numbers = true, value_parser = crate::args::finite)]
        t: f64,
        /// Number of evenly spaced points, ends included.
        #[arg(long, default_value_t = 101, allow_negative_numbers = true, value_parser = crate::args::count)]
        n: usize,
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true, value_parser = crate::args::finite)]
        xmin: f64,
        #[arg(long, default_value_t = 1.0, allow_negative_numbers = true, value_parser = crate::args::finite)]
        xmax: f64,
    },
    /// Sedov-Taylor blast (similarity solution, Kamm & Timmes 2007 form): two comment lines
    /// `# r_shock=...` and `# alpha=...`, then columns r,rho,vr,p,u at N points (cell
    /// centres) on [0, 1.2 r_shock]; the ambient gas is cold (p = u = 0).
    Sedov {
        /// Geometry: 1 planar, 2 cylindrical, 3 spherical.
        #[arg(long, default_value_t = 3, allow_negative_numbers = true, value_parser = crate::args::count)]
        j: usize,
        #[arg(long, default_value_t = 5.0 / 3.0, allow_negative_numbers = true, value_parser = crate::args::positive)]
        gamma: f64,
        /// Blast energy.
        #[arg(long, default_value_t = 1.0, allow_negative_numbers = true, value_parser = crate::args::positive)]
        e0: f64,
        /// Ambient density.
        #[arg(long, default_value_t = 1.0, allow_negative_numbers = true, value_parser = crate::args::positive)]
        rho0: f64,
        /// Time.
        #[arg(long, default_value_t = 0.05, allow_negative_numbers = true, value_parser = crate::args::positive)]
        t: f64,
        /// Number of points.
        #[arg(long, default_value_t = 200, allow_negative_numbers = true, value_parser = crate::args::positive_int)]
        n: usize,
    },
    /// Gresho-Chan vortex (p0 = 5, steady): columns r,vphi,p on [0, 0.5].
    Gresho {
        /// Number of evenly spaced radii, ends included.
        #[arg(long, default_value_t = 101, allow_negative_numbers = true, value_parser = crate::args::count)]
        n: usize,
    },
}

fn state(s: &str, side: &str) -> Result<Primitive> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("--{side} '{s}': expected three numbers RHO,U,P"))?;
    ensure!(
        v.len() == 3,
        "--{side} '{s}': expected three numbers RHO,U,P, got {}",
        v.len()
    );
    ensure!(
        v.iter().all(|x| x.is_finite()) && v[0] >= 0.0 && v[2] >= 0.0,
        "--{side} '{s}': RHO, U, P must be finite, with RHO >= 0 and P >= 0"
    );
    Ok(Primitive {
        rho: v[0],
        u: v[1],
        p: v[2],
    })
}

/// The most points `exact sedov` writes (400 MB of profile in memory).
const SEDOV_MAX_POINTS: usize = 10_000_000;

pub fn exact(cmd: ExactCmd) -> Result<()> {
    match cmd {
        ExactCmd::Riemann {
            left,
            right,
            gamma,
            x0,
            t,
            n,
            xmin,
            xmax,
        } => {
            let (l, r) = (state(&left, "left")?, state(&right, "right")?);
            ensure!(gamma > 1.0, "--gamma must be above 1, got {gamma}");
            ensure!(
                t.is_finite() && t >= 0.0,
                "--t must be a non-negative time, got {t}"
            );
            ensure!(n >= 2, "--n must be at least 2, got {n}");
            ensure!(
                xmin.is_finite() && xmax.is_finite() && xmax > xmin,
                "need --xmin < --xmax"
            );
            let sol = ExactRiemann::new(l, r, gamma)?;
            let mut out = std::io::BufWriter::new(std::io::stdout().lock());
            writeln!(out, "x,rho,vx,p,u")?;
            for k in 0..n {
                let x = xmin + (xmax - xmin) * k as f64 / (n - 1) as f64;
                let s = if t > 0.0 {
                    sol.sample((x - x0) / t)
                } else if x < x0 {
                    l
                } else {
                    r
                };
                let e = if s.rho > 0.0 {
                    s.p / ((gamma - 1.0) * s.rho)
                } else {
                    0.0
                };
                writeln!(out, "{x},{},{},{},{e}", s.rho, s.u, s.p)?;
            }
            out.flush()?;
            Ok(())
        }
        ExactCmd::Sedov {
            j,
            gamma,
            e0,
            rho0,
            t,
            n,
        } => {
            // the profile is built whole before the first line: 40 bytes a point
            ensure!(
                n <= SEDOV_MAX_POINTS,
                "--n must be at most {SEDOV_MAX_POINTS}, got {n}"
            );
            let j = u32::try_from(j).unwrap_or(u32::MAX);
            let sol = problems::sedov_exact::SedovSolution::new(j, gamma, e0, rho0)
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            let r_shock = sol.shock_radius(t);
            let rows = sol.sample(t, n);
            // near gamma = 1 the inner density underflows to 0 (and u = p / ((g-1) rho) to
            // inf); extreme E0 / t overflow p: refused rather than printed as inf
            let bad = rows
                .iter()
                .find(|q| ![q.r, q.rho, q.vr, q.p, q.u].iter().all(|x| x.is_finite()));
            if let Some(q) = bad.filter(|_| r_shock.is_finite()) {
                anyhow::bail!(
                    "the similarity solution at --gamma {gamma} --e0 {e0} --rho0 {rho0} --t {t} \
                     is not representable in double precision: at r = {:e} it has rho = {:e}, \
                     vr = {:e}, p = {:e}, u = {:e}",
                    q.r,
                    q.rho,
                    q.vr,
                    q.p,
                    q.u
                );
            }
            ensure!(
                r_shock.is_finite() && r_shock > 0.0 && bad.is_none(),
                "the shock radius at --e0 {e0} --rho0 {rho0} --t {t} is {r_shock:e}"
            );
            let mut out = std::io::BufWriter::new(std::io::stdout().lock());
            writeln!(out, "# r_shock={r_shock}")?;
            writeln!(out, "# alpha={}", sol.alpha())?;
            writeln!(out, "r,rho,vr,p,u")?;
            for q in rows {
                writeln!(out, "{},{},{},{},{}", q.r, q.rho, q.vr, q.p, q.u)?;
            }
            out.flush()?;
            Ok(())
        }
        ExactCmd::Gresho { n } => {
            ensure!(n >= 2, "--n must be at least 2, got {n}");
            let g = problems::gresho::Gresho::default();
            let mut out = std::io::BufWriter::new(std::io::stdout().lock());
            writeln!(out, "r,vphi,p")?;
            for k in 0..n {
                let r = 0.5 * k as f64 / (n - 1) as f64;
                writeln!(
                    out,
                    "{r},{},{}",
                    problems::gresho::Gresho::vphi(r),
                    g.pressure(r)
                )?;
            }
            out.flush()?;
            Ok(())
        }
    }
}
