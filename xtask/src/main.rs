//! sphbench command line: run problems, verify against exact solutions, print exact profiles.

mod exact;
mod matrix;
mod record;
mod run;
mod verify;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

use sph::{GradientKind, KernelKind, LimiterKind, SchemeKind};

#[derive(Parser)]
#[command(
    name = "cargo xtask",
    about = "sphbench: run, verify and benchmark SPH schemes",
    version
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run one problem with one scheme and write run.json plus snapshots.
    ///
    /// Exit status: 0 when the run finished, 1 when it failed numerically (the failure is
    /// recorded in run.json), 2 for bad input.
    #[command(after_help = problem_help())]
    Run {
        /// Problem name (see the list below).
        problem: String,
        /// Hydrodynamics scheme: ssph, disph or gsph.
        #[arg(long, default_value = "ssph")]
        scheme: String,
        /// Gradient operator: std, j-ia or i-ia.
        #[arg(long, default_value = "std")]
        gradient: String,
        /// GSPH MUSCL limiter: none (first order), minmod, van-albada, van-leer (default), superbee.
        #[arg(long)]
        limiter: Option<String>,
        /// Keep the grad-h factors f_i, f_j under an IA gradient (the seed slides' SSPH + IA
        /// equation of motion); off by default, since they spoil i-IA's exact heating.
        #[arg(long)]
        ia_gradh: bool,
        /// GSPH: include grad-h (Omega) factors in the pair terms.
        #[arg(long)]
        gsph_gradh: bool,
        /// IA: condition number of tau above which a particle uses the kernel gradient
        /// (default 1e3).
        #[arg(long)]
        kappa_max: Option<f64>,
        /// Resolution parameter; its meaning per problem is listed below. Default: the problem's.
        #[arg(long, allow_negative_numbers = true)]
        n: Option<i64>,
        /// Neighbour number of the smoothing-length constraint (default 7 / 32 / 128 in
        /// 1D / 2D / 3D, the study's).
        #[arg(long, allow_negative_numbers = true)]
        neighbours: Option<f64>,
        /// Smoothing kernel: quintic (default, the study's), cubic, wendland-c2, wendland-c4.
        #[arg(long, default_value = "quintic")]
        kernel: String,
        /// End time (default: the problem's).
        #[arg(long, allow_negative_numbers = true)]
        t_end: Option<f64>,
        /// Write K evenly spaced snapshots (t = k t_end / K, k = 0 .. K-1) plus the end,
        /// instead of the problem's output times.
        #[arg(long, value_name = "K")]
        outputs: Option<usize>,
        /// Threads (0 = all cores). Results do not depend on it.
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Output directory (created if missing).
        #[arg(long)]
        out: PathBuf,
    },
    /// Run the verification set, check error bounds from reference/verify.json, exit 1 on regression.
    Verify {
        /// The small CI set.
        #[arg(long)]
        quick: bool,
        /// Keep run directories here (default: a temporary directory that is removed).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Bounds file.
        #[arg(long, default_value = "reference/verify.json")]
        bounds: PathBuf,
    },
    /// Run the scheme x gradient x limiter matrix over problems (resumable; finished runs are skipped)
    Matrix(matrix::MatrixArgs),
    /// Print exact solutions as CSV on stdout.
    Exact {
        #[command(subcommand)]
        which: exact::ExactCmd,
    },
}

fn problem_help() -> String {
    let mut s = String::from("Problems (resolution --n):\n");
    for p in problems::registry() {
        s += &format!(
            "  {:<8} {}D  {}\n           --n: {} (default {})\n",
            p.name(),
            p.dim(),
            p.summary(),
            p.resolution_meaning(),
            p.default_n()
        );
    }
    s
}

/// Parse a resolution given on the command line.
fn resolution(n: Option<i64>, problem: &str) -> anyhow::Result<usize> {
    let p = problems::lookup(problem)?;
    match n {
        None => Ok(p.default_n()),
        Some(n) if n > 0 => Ok(n as usize),
        Some(n) => anyhow::bail!("resolution --n must be a positive integer, got {n}"),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.cmd {
        Cmd::Run {
            problem,
            scheme,
            gradient,
            limiter,
            ia_gradh,
            gsph_gradh,
            kappa_max,
            neighbours,
            kernel,
            n,
            t_end,
            outputs,
            threads,
            out,
        } => (|| {
            let opts = run::RunOptions {
                ia_gradh,
                gsph_gradh,
                kappa_max,
                neighbours,
                kernel: kernel.parse::<KernelKind>()?,
                t_end,
                outputs,
                threads,
                progress: true,
                ..run::RunOptions::new(
                    &problem,
                    scheme.parse::<SchemeKind>()?,
                    gradient.parse::<GradientKind>()?,
                    limiter.map(|l| l.parse::<LimiterKind>()).transpose()?,
                    resolution(n, &problem)?,
                )
            };
            let rec = run::execute(&opts, Some(&out))?;
            println!(
                "{} {} {} n={}: {} after {} steps, t = {}, {:.3} s, {:.3e} particle-updates/s/core",
                rec.spec.problem,
                rec.spec.scheme,
                rec.spec.gradient,
                rec.spec.n,
                rec.status,
                rec.steps,
                rec.t_reached,
                rec.wall_seconds,
                rec.particle_updates_per_second_per_core
            );
            for (k, v) in &rec.metrics {
                println!("  {k} = {v:.6e}");
            }
            if let Some(f) = &rec.failure {
                println!("  failed at step {} (t = {}): {}", f.step, f.t, f.reason);
                return Ok(ExitCode::from(1));
            }
            println!("  wrote {}", out.join("run.json").display());
            Ok(ExitCode::SUCCESS)
        })(),
        Cmd::Verify { quick, out, bounds } => verify::verify(quick, out.as_deref(), &bounds),
        Cmd::Matrix(args) => matrix::matrix(args),
        Cmd::Exact { which } => exact::exact(which).map(|()| ExitCode::SUCCESS),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
