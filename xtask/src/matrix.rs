//! `cargo xtask matrix`: every scheme x gradient x limiter combination over a set of problems at
//! a preset resolution, one run directory per case, resumable.
//!
//! A case lives in `OUT/<id>/` with `id = <problem>-<scheme>-<gradient>[-<limiter>]-n<N>`. It is
//! finished when `OUT/<id>/run.json` parses and describes the same case; finished cases are
//! skipped unless `--force`. A case whose run could not even start (bad input, a combination the
//! solver does not implement, an I/O error, a panic) is an *error*: the message goes to
//! `OUT/<id>/error.txt` and the case is retried on the next invocation. A numerical failure is a
//! result (status "failed" in run.json), not an error.
//!
//! After the runs, `OUT/results.csv` and `OUT/results.json` describe every case of the selection
//! (all shards) that has a run.json or an error.txt on disk, including earlier invocations' runs.

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use std::collections::BTreeSet;
use std::fmt;
use std::fs;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use sph::{GradientKind, LimiterKind, SchemeKind};

use crate::checkpoint::Checkpoint;
use crate::interrupt;
use crate::record::{
    RunRecord, RunSpec, code_version, read_record, workspace_root, write_atomic, write_json,
};
use crate::run::{self, RunOptions, execute};
use crate::solver::Method;

/// Resolution preset; each problem names its own `n` for each (`Problem::resolutions`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Preset {
    /// Small runs for a quick look and CI (sod 400, gresho 32, kh 64).
    Quick,
    /// What these machines run in reasonable time (sod 800, gresho 64, kh 128).
    Standard,
    /// The study's resolution (sod 3200, gresho 128, kh 512).
    Paper,
}

impl fmt::Display for Preset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Preset::Quick => "quick",
            Preset::Standard => "standard",
            Preset::Paper => "paper",
        })
    }
}

/// The problem's resolution for a preset.
fn preset_n(problem: &problems::AnyProblem, preset: Preset, scheme: Method) -> usize {
    let r = match scheme {
        Method::Sph(_) => problem.resolutions(),
        Method::Fvm => problem.mesh_resolutions(),
    };
    match preset {
        Preset::Quick => r.quick,
        Preset::Standard => r.standard,
        Preset::Paper => r.paper,
    }
}

/// Shard `index` (1-based) of `count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: u64,
    pub count: u64,
}

fn parse_shard(s: &str) -> std::result::Result<Shard, String> {
    let bad = || format!("--shard wants K/N with 1 <= K <= N, got '{s}'");
    let (k, n) = s.split_once('/').ok_or_else(bad)?;
    let index: u64 = k.trim().parse().map_err(|_| bad())?;
    let count: u64 = n.trim().parse().map_err(|_| bad())?;
    if count == 0 || index == 0 || index > count {
        return Err(bad());
    }
    Ok(Shard { index, count })
}

impl Shard {
    /// Whether the case `id` belongs to this shard (stable across runs and machines).
    pub fn contains(&self, id: &str) -> bool {
        fnv1a(id) % self.count == self.index - 1
    }
}

/// 64-bit FNV-1a of the bytes of `s`.
pub fn fnv1a(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// Run the scheme x gradient x limiter matrix over problems.
///
/// Cases run in order and finished ones are skipped, so an interrupted matrix continues where it
/// stopped. Exit status: 0 when every case ran (finished or failed numerically), 1 when any case
/// could not run (recorded in OUT/<id>/error.txt and retried next time), 2 for bad arguments.
#[derive(Args, Debug, Clone)]
#[command(after_help = "\
Each case runs in OUT/<problem>-<scheme>-<gradient>[-<limiter>]-n<N>/ and is skipped when its
run.json exists and matches. A case that cannot run (for example a combination the solver does
not implement) is recorded in its error.txt and retried next time. Results of the whole selection
go to OUT/results.csv and OUT/results.json.

Exit status: 0 when every case ran (ok or failed numerically), 1 when any case errored, 2 for bad
arguments.")]
pub struct MatrixArgs {
    /// Resolution preset: quick, standard or paper (each problem's n is listed by `run --help`).
    #[arg(long, value_enum, default_value_t = Preset::Quick)]
    pub preset: Preset,
    /// Comma-separated problems.
    #[arg(long, value_delimiter = ',', default_value = "sod,123")]
    pub problems: Vec<String>,
    /// Resolution for every problem, instead of the preset's.
    #[arg(long, allow_negative_numbers = true, value_parser = crate::args::positive_int)]
    pub n: Option<usize>,
    /// Only these schemes (comma-separated: ssph, disph, gsph, fvm). The mesh (fvm) runs once
    /// per problem and resolution, and is left out when --gradients, --limiters or
    /// --first-order narrow the selection to particle choices.
    #[arg(long, value_delimiter = ',')]
    pub schemes: Option<Vec<String>>,
    /// Only these gradients (comma-separated: std, j-ia, i-ia).
    #[arg(long, value_delimiter = ',')]
    pub gradients: Option<Vec<String>>,
    /// Only these GSPH limiters (comma-separated: minmod, van-albada, van-leer, superbee, none).
    /// Applies to gsph cases only; "none" implies --first-order.
    #[arg(long, value_delimiter = ',')]
    pub limiters: Option<Vec<String>>,
    /// Also run first-order GSPH (limiter none) with every gradient.
    #[arg(long)]
    pub first_order: bool,
    /// Run only shard K of N (1-based), chosen by a stable hash (FNV-1a) of the case id.
    #[arg(long, value_parser = parse_shard, value_name = "K/N")]
    pub shard: Option<Shard>,
    /// Cases run in parallel; with more than one, each run uses --threads (default 1) and no
    /// progress bar is drawn.
    #[arg(long, default_value_t = 1, allow_negative_numbers = true, value_parser = crate::args::positive_int)]
    pub jobs: usize,
    /// Threads per run (0 = all cores). Default: 0 with --jobs 1, else 1.
    #[arg(long, allow_negative_numbers = true, value_parser = crate::args::count)]
    pub threads: Option<usize>,
    /// Output directory (default: runs/matrix-<preset>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Re-run finished cases too (each keeps its previous record until the new run ends).
    #[arg(long)]
    pub force: bool,
    /// Test hook: every case acts as if SIGINT arrived during step K.
    #[arg(long, hide = true, value_name = "K")]
    pub interrupt_at_step: Option<u64>,
}

/// The second-order limiters of the matrix, in order of decreasing dissipation.
const MATRIX_LIMITERS: [LimiterKind; 4] = [
    LimiterKind::Minmod,
    LimiterKind::VanAlbada,
    LimiterKind::VanLeer,
    LimiterKind::Superbee,
];

/// Every combination of the matrix: ssph and disph with each gradient, and gsph with each gradient
/// and each second-order limiter (18 in all).
pub fn combinations() -> Vec<(SchemeKind, GradientKind, Option<LimiterKind>)> {
    let mut out = Vec::new();
    for &scheme in SchemeKind::ALL {
        for &gradient in GradientKind::ALL {
            if scheme == SchemeKind::Gsph {
                out.extend(MATRIX_LIMITERS.iter().map(|&l| (scheme, gradient, Some(l))));
            } else {
                out.push((scheme, gradient, None));
            }
        }
    }
    out
}

/// The extra cases of `--first-order`: gsph with limiter none, with each gradient (the gradient
/// also enters the first-order pair terms).
pub fn first_order_combinations() -> Vec<(SchemeKind, GradientKind, Option<LimiterKind>)> {
    GradientKind::ALL
        .iter()
        .map(|&g| (SchemeKind::Gsph, g, Some(LimiterKind::None)))
        .collect()
}

/// One run of the matrix.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Case {
    pub problem: String,
    pub scheme: Method,
    /// None for the mesh.
    pub gradient: Option<GradientKind>,
    /// gsph only.
    pub limiter: Option<LimiterKind>,
    pub n: usize,
}

impl Case {
    /// `<problem>-<scheme>[-<gradient>][-<limiter>]-n<N>`.
    pub fn id(&self) -> String {
        let mut id = format!("{}-{}", self.problem, self.scheme);
        if let Some(g) = self.gradient {
            id.push('-');
            id.push_str(g.name());
        }
        if let Some(l) = self.limiter {
            id.push('-');
            id.push_str(l.name());
        }
        id + &format!("-n{}", self.n)
    }

    /// The case a record describes (None for a spec this code cannot parse).
    fn from_spec(spec: &RunSpec) -> Option<Self> {
        Some(Self {
            problem: spec.problem.clone(),
            scheme: spec.scheme.parse().ok()?,
            gradient: match spec.gradient.as_str() {
                run::NOT_APPLICABLE => None,
                g => Some(g.parse().ok()?),
            },
            limiter: spec.limiter.as_deref().map(str::parse).transpose().ok()?,
            n: spec.n,
        })
    }

    /// Whether a stored record is this case's finished run: the same full spec (every option
    /// that changes the result) under the same code version.
    fn is_current(&self, rec: &RunRecord) -> bool {
        rec.status != "interrupted"
            && rec.git_commit == code_version()
            && self.options(0, false).spec().is_ok_and(|s| s == rec.spec)
    }

    fn options(&self, threads: usize, progress: bool) -> RunOptions {
        RunOptions {
            threads,
            progress,
            ..RunOptions::new(
                &self.problem,
                self.scheme,
                self.gradient.unwrap_or(GradientKind::Std),
                self.limiter,
                self.n,
            )
        }
    }
}

/// What is on disk for a case.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// run.json: status "ok" or "failed".
    Done(Box<RunRecord>),
    /// error.txt: the run could not be carried out.
    Error(String),
}

/// A case with its outcome: one row of the results.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub case: Case,
    pub outcome: Outcome,
    /// The record is this case's run under the current code version and spec (a stale
    /// record from an earlier version or other options is listed, but marked).
    pub current: bool,
}

impl Row {
    pub fn status(&self) -> &str {
        match &self.outcome {
            Outcome::Done(r) => &r.status,
            Outcome::Error(_) => "error",
        }
    }

    fn metric(&self, name: &str) -> Option<f64> {
        match &self.outcome {
            Outcome::Done(r) => r.metrics.get(name).copied(),
            Outcome::Error(_) => None,
        }
    }
}

const RUN_JSON: &str = "run.json";
const ERROR_TXT: &str = "error.txt";

/// A finished record of this case, if `dir` holds one.
fn finished(dir: &Path, case: &Case) -> Option<RunRecord> {
    read_record(&dir.join(RUN_JSON))
        .ok()
        .filter(|r| case.is_current(r))
}

/// Every case recorded in `out` (a run.json, or an error.txt of a case in `selection`):
/// the selection's cases first in its order, then the others by directory name.
fn rows_on_disk(out: &Path, selection: &[Case]) -> Result<Vec<Row>> {
    let mut names: Vec<String> = fs::read_dir(out)
        .with_context(|| format!("cannot read {}", out.display()))?
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_dir())
        .filter_map(|e| e.file_name().to_str().map(String::from))
        .filter(|n| !n.starts_with('.'))
        .collect();
    names.sort();
    let rank = |name: &str| {
        selection
            .iter()
            .position(|c| c.id() == name)
            .unwrap_or(usize::MAX)
    };
    names.sort_by_key(|n| rank(n));
    let mut rows = Vec::new();
    for name in names {
        let dir = out.join(&name);
        let chosen = selection.iter().find(|c| c.id() == name);
        if let Ok(rec) = read_record(&dir.join(RUN_JSON))
            && let Some(case) = Case::from_spec(&rec.spec)
        {
            let current = chosen.unwrap_or(&case).is_current(&rec);
            rows.push(Row {
                case,
                outcome: Outcome::Done(Box::new(rec)),
                current,
            });
        } else if let (Some(case), Ok(msg)) = (chosen, fs::read_to_string(dir.join(ERROR_TXT))) {
            rows.push(Row {
                case: case.clone(),
                outcome: Outcome::Error(msg.trim().to_string()),
                current: true,
            });
        }
    }
    Ok(rows)
}

/// The cases selected by the arguments, ignoring `--shard`.
fn select(args: &MatrixArgs) -> Result<Vec<Case>> {
    fn parse_list<T: std::str::FromStr>(list: &Option<Vec<String>>) -> Result<Option<Vec<T>>>
    where
        T::Err: Into<anyhow::Error>,
    {
        list.as_ref()
            .map(|v| {
                v.iter()
                    .map(|s| s.trim())
                    .filter(|s| !s.is_empty())
                    .map(|s| s.parse::<T>().map_err(Into::into))
                    .collect()
            })
            .transpose()
    }
    let schemes: Option<Vec<Method>> = parse_list(&args.schemes)?;
    let gradients: Option<Vec<GradientKind>> = parse_list(&args.gradients)?;
    let limiters: Option<Vec<LimiterKind>> = parse_list(&args.limiters)?;
    if args.n == Some(0) {
        bail!("--n must be a positive integer");
    }
    let mut combos = combinations();
    let first_order = args.first_order
        || limiters
            .as_ref()
            .is_some_and(|l| l.contains(&LimiterKind::None));
    if first_order {
        combos.extend(first_order_combinations());
    }
    combos.retain(|&(s, g, l)| {
        schemes.as_ref().is_none_or(|v| v.contains(&Method::Sph(s)))
            && gradients.as_ref().is_none_or(|v| v.contains(&g))
            && match (l, &limiters) {
                (Some(l), Some(v)) => v.contains(&l),
                _ => true,
            }
    });
    // the mesh reference, unless the selection names particle-only choices
    let mesh = schemes.as_ref().is_none_or(|v| v.contains(&Method::Fvm))
        && gradients.is_none()
        && limiters.is_none()
        && !args.first_order;
    let mut seen = BTreeSet::new();
    let mut cases = Vec::new();
    for name in args
        .problems
        .iter()
        .map(|p| p.trim())
        .filter(|p| !p.is_empty())
    {
        if !seen.insert(name.to_string()) {
            continue;
        }
        let problem = problems::lookup(name)?;
        let n = |scheme| {
            args.n
                .unwrap_or_else(|| preset_n(&problem, args.preset, scheme))
        };
        cases.extend(combos.iter().map(|&(scheme, gradient, limiter)| Case {
            problem: name.to_string(),
            scheme: scheme.into(),
            gradient: Some(gradient),
            limiter,
            n: n(scheme.into()),
        }));
        if mesh {
            cases.push(Case {
                problem: name.to_string(),
                scheme: Method::Fvm,
                gradient: None,
                limiter: None,
                n: n(Method::Fvm),
            });
        }
    }
    if cases.is_empty() {
        bail!("no cases selected (check --problems, --schemes, --gradients and --limiters)");
    }
    Ok(cases)
}

/// A lock on one case, so that two matrix processes on one directory never run it at once.
/// The file holds the owner's pid and host; a lock whose process is gone (same host) is stale
/// and taken over.
struct CaseLock(PathBuf);

fn host() -> String {
    fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown".into())
}

impl CaseLock {
    /// Ok(None) when another live process holds it.
    fn take(out: &Path, id: &str) -> Result<std::result::Result<Self, String>> {
        let path = out.join(format!(".{id}.lock"));
        let me = format!("{} {}\n", std::process::id(), host());
        for _ in 0..2 {
            match fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    use std::io::Write;
                    f.write_all(me.as_bytes())
                        .with_context(|| format!("cannot write {}", path.display()))?;
                    return Ok(Ok(Self(path)));
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let holder = fs::read_to_string(&path).unwrap_or_default();
                    let mut it = holder.split_whitespace();
                    let (pid, h) = (it.next().unwrap_or(""), it.next().unwrap_or(""));
                    let alive = h != host() || Path::new("/proc").join(pid).exists();
                    if alive && !pid.is_empty() {
                        return Ok(Err(format!("running in process {pid} on {h}")));
                    }
                    let _ = fs::remove_file(&path); // stale
                }
                Err(e) => {
                    return Err(anyhow::Error::from(e)
                        .context(format!("cannot create the lock {}", path.display())));
                }
            }
        }
        Ok(Err(format!("cannot take the lock {}", path.display())))
    }
}

impl Drop for CaseLock {
    fn drop(&mut self) {
        let _ = fs::remove_file(&self.0);
    }
}

/// Whether `dir` (or its staging directory) holds a checkpoint of an interrupted run of this
/// case, found where `run --resume` looks.
fn resumable(dir: &Path, case: &Case) -> bool {
    run::Dirs::locate(dir).is_ok_and(|(_, p)| {
        Checkpoint::read(&p).is_ok_and(|c| {
            case.options(0, false)
                .spec()
                .is_ok_and(|s| s == c.header.spec)
        })
    })
}

/// Run one case into `dir` (continuing its checkpoint where there is one), never panicking
/// out; returns the progress text, or the error that kept it from running.
fn run_case(
    case: &Case,
    dir: &Path,
    threads: usize,
    progress: bool,
    interrupt_at_step: Option<u64>,
) -> Result<String, String> {
    let clock = Instant::now();
    let resume = resumable(dir, case);
    let result = catch_unwind(AssertUnwindSafe(|| {
        if resume {
            run::resume(dir, threads, progress, None)
        } else {
            let opts = RunOptions {
                force: true,
                interrupt_at_step,
                ..case.options(threads, progress)
            };
            execute(&opts, Some(dir))
        }
    }))
    .unwrap_or_else(|payload| {
        let msg = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic payload".into());
        Err(anyhow::anyhow!("panic: {msg}"))
    });
    let seconds = clock.elapsed().as_secs_f64();
    let from = if resume { " (resumed)" } else { "" };
    match result {
        Ok(rec) => Ok(match &rec.failure {
            None => format!("{}{from} {seconds:.2} s", rec.status),
            Some(f) => format!(
                "{}{from} at t = {:.4} (step {}): {} {seconds:.2} s",
                rec.status, f.t, f.step, f.reason
            ),
        }),
        Err(e) => Err(format!("{e:#}")),
    }
}

/// Record a case's error in its directory where that is possible and it holds no run
/// (a previous good record stays); false when it could not be written.
fn record_error(dir: &Path, msg: &str) -> bool {
    if dir.join(RUN_JSON).is_file() {
        return true;
    }
    fs::create_dir_all(dir).is_ok()
        && write_atomic(&dir.join(ERROR_TXT), format!("{msg}\n").as_bytes()).is_ok()
}

pub fn matrix(args: MatrixArgs) -> Result<ExitCode> {
    let all = select(&args)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| workspace_root().join(format!("reports/runs/matrix-{}", args.preset)));
    fs::create_dir_all(&out)
        .with_context(|| format!("cannot create output directory {}", out.display()))?;
    let mine: Vec<&Case> = all
        .iter()
        .filter(|c| args.shard.is_none_or(|s| s.contains(&c.id())))
        .collect();
    let total = mine.len();
    let threads = args.threads.unwrap_or(if args.jobs == 1 { 0 } else { 1 });
    let progress = args.jobs == 1;
    eprintln!(
        "matrix: {total} case(s){} in {}",
        match args.shard {
            Some(s) => format!(" (shard {}/{} of {})", s.index, s.count, all.len()),
            None => String::new(),
        },
        out.display()
    );

    // Skip finished cases up front; the rest go to the workers in order.
    let done = AtomicUsize::new(0);
    let report = |id: &str, text: &str| {
        let k = done.fetch_add(1, Ordering::Relaxed) + 1;
        eprintln!("[{k}/{total}] {id}: {text}");
    };
    let mut todo = Vec::new();
    let mut skipped = 0usize;
    for &case in &mine {
        let id = case.id();
        if !args.force && finished(&out.join(&id), case).is_some() {
            report(&id, "skipped (done)");
            skipped += 1;
        } else {
            todo.push(case);
        }
    }
    let next = AtomicUsize::new(0);
    // this invocation's errors (also where they could not be written to disk) and cases
    // another process holds
    let errors: Mutex<Vec<(Case, String)>> = Mutex::new(Vec::new());
    let busy = AtomicUsize::new(0);
    let worker = || {
        while interrupt::requested().is_none() {
            let k = next.fetch_add(1, Ordering::Relaxed);
            let Some(&case) = todo.get(k) else { break };
            let id = case.id();
            let dir = out.join(&id);
            let lock = match CaseLock::take(&out, &id) {
                Ok(Ok(lock)) => lock,
                Ok(Err(holder)) => {
                    report(&id, &format!("skipped ({holder})"));
                    busy.fetch_add(1, Ordering::Relaxed);
                    continue;
                }
                Err(e) => {
                    let msg = format!("{e:#}");
                    report(&id, &format!("error: {msg}"));
                    errors.lock().unwrap().push((case.clone(), msg));
                    continue;
                }
            };
            match run_case(case, &dir, threads, progress, args.interrupt_at_step) {
                Ok(text) => report(&id, &text),
                Err(msg) => {
                    let kept = if record_error(&dir, &msg) {
                        ""
                    } else {
                        " (could not be written to the case directory)"
                    };
                    report(&id, &format!("error: {msg}{kept}"));
                    errors.lock().unwrap().push((case.clone(), msg));
                }
            }
            drop(lock);
        }
    };
    let jobs = args.jobs.min(todo.len()).max(1);
    if jobs == 1 {
        worker();
    } else {
        std::thread::scope(|s| {
            for _ in 0..jobs {
                s.spawn(worker);
            }
        });
    }
    let errors = errors.into_inner().unwrap();

    // Results over every case recorded in the directory (all shards, earlier selections),
    // with this invocation's errors in place of what is on disk for those cases.
    let mut rows = rows_on_disk(&out, &all)?;
    for (case, msg) in &errors {
        let row = Row {
            case: case.clone(),
            outcome: Outcome::Error(msg.clone()),
            current: true,
        };
        match rows.iter_mut().find(|r| r.case == *case) {
            Some(r) => *r = row,
            None => rows.push(row),
        }
    }
    write_atomic(&out.join("results.csv"), &results_csv(&rows)?)?;
    write_json(&out.join("results.json"), &results_json(&rows)?)?;

    // This invocation's cases.
    let mine_rows: Vec<&Row> = rows
        .iter()
        .filter(|r| mine.iter().any(|c| **c == r.case))
        .collect();
    print_table(&mine_rows);
    let ran: Vec<&Row> = mine_rows
        .iter()
        .copied()
        .filter(|r| todo.iter().any(|c| **c == r.case))
        .collect();
    let count = |s: &str| ran.iter().filter(|r| r.status() == s).count();
    println!(
        "{} ok, {} failed, {} interrupted, {} errors, {} skipped (done), {} running elsewhere",
        count("ok"),
        count("failed"),
        count("interrupted"),
        errors.len(),
        skipped,
        busy.load(Ordering::Relaxed),
    );
    println!(
        "wrote {} and {}",
        out.join("results.csv").display(),
        out.join("results.json").display()
    );
    if let Some(sig) = interrupt::requested() {
        eprintln!(
            "matrix interrupted: cases in flight were checkpointed; the same command continues"
        );
        return Ok(ExitCode::from(interrupt::exit_status(sig)));
    }
    if !errors.is_empty() {
        eprintln!("matrix: {} case(s) could not run:", errors.len());
        for (case, msg) in &errors {
            eprintln!("  {}: {msg}", case.id());
        }
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

/// The fixed leading columns of results.csv; metric columns follow, sorted by name.
pub const FIXED_COLUMNS: [&str; 17] = [
    "id",
    "problem",
    "scheme",
    "gradient",
    "limiter",
    "n",
    "t_end",
    "current",
    "git_commit",
    "particles",
    "status",
    "failure_t",
    "failure_step",
    "failure_reason",
    "steps",
    "wall_seconds",
    "particle_updates_per_second_per_core",
];

/// Header and cells of results.csv: fixed columns, then one column per metric present in any
/// row (sorted); a cell is empty where a row has no such value.
pub fn results_table(rows: &[Row]) -> (Vec<String>, Vec<Vec<String>>) {
    let metrics: BTreeSet<&str> = rows
        .iter()
        .filter_map(|r| match &r.outcome {
            Outcome::Done(rec) => Some(rec.metrics.keys().map(String::as_str)),
            Outcome::Error(_) => None,
        })
        .flatten()
        .collect();
    let mut header: Vec<String> = FIXED_COLUMNS.iter().map(|s| s.to_string()).collect();
    header.extend(metrics.iter().map(|s| s.to_string()));
    let cells = rows
        .iter()
        .map(|r| {
            let c = &r.case;
            let mut row = vec![
                c.id(),
                c.problem.clone(),
                c.scheme.to_string(),
                c.gradient.map(|g| g.to_string()).unwrap_or_default(),
                c.limiter.map(|l| l.to_string()).unwrap_or_default(),
                c.n.to_string(),
            ];
            match &r.outcome {
                Outcome::Done(rec) => {
                    let f = rec.failure.as_ref();
                    row.extend([
                        rec.spec.t_end.to_string(),
                        if r.current { "yes" } else { "no" }.to_string(),
                        rec.git_commit.clone(),
                        rec.particles.to_string(),
                        rec.status.clone(),
                        f.map(|f| f.t.to_string()).unwrap_or_default(),
                        f.map(|f| f.step.to_string()).unwrap_or_default(),
                        f.map(|f| f.reason.clone()).unwrap_or_default(),
                        rec.steps.to_string(),
                        rec.wall_seconds.to_string(),
                        rec.particle_updates_per_second_per_core.to_string(),
                    ]);
                }
                Outcome::Error(msg) => {
                    row.extend(
                        ["", "yes", "", "", "error", "", "", msg, "", "", ""].map(String::from),
                    );
                }
            }
            row.extend(
                metrics
                    .iter()
                    .map(|m| r.metric(m).map(|v| v.to_string()).unwrap_or_default()),
            );
            row
        })
        .collect();
    (header, cells)
}

fn results_csv(rows: &[Row]) -> Result<Vec<u8>> {
    let (header, cells) = results_table(rows);
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(&header)?;
    for row in &cells {
        w.write_record(row)?;
    }
    w.into_inner().map_err(|e| anyhow::anyhow!("csv: {e}"))
}

/// results.json: one object per row. A run is its run record plus "id"; an error is
/// `{"id", "status": "error", "spec": {problem, scheme, gradient, limiter, n}, "error"}`.
fn results_json(rows: &[Row]) -> Result<serde_json::Value> {
    let entries = rows
        .iter()
        .map(|r| {
            let id = r.case.id();
            Ok(match &r.outcome {
                Outcome::Done(rec) => {
                    let mut v = serde_json::to_value(rec.as_ref())?;
                    if let Some(obj) = v.as_object_mut() {
                        obj.insert("id".into(), id.into());
                    }
                    v
                }
                Outcome::Error(msg) => serde_json::json!({
                    "id": id,
                    "status": "error",
                    "spec": {
                        "problem": r.case.problem,
                        "scheme": r.case.scheme.to_string(),
                        "gradient": r.case.gradient.map(|g| g.name()),
                        "limiter": r.case.limiter.map(|l| l.name()),
                        "n": r.case.n,
                    },
                    "error": msg,
                }),
            })
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(serde_json::Value::Array(entries))
}

/// Metric columns of the table: the headline metrics of the rows' problems, in order.
fn headline_columns(rows: &[&Row]) -> Vec<&'static str> {
    let mut cols: Vec<&'static str> = Vec::new();
    for r in rows {
        if let Ok(p) = problems::lookup(&r.case.problem) {
            for &m in p.headline() {
                if !cols.contains(&m) {
                    cols.push(m);
                }
            }
        }
    }
    cols
}

fn print_table(rows: &[&Row]) {
    let cols = headline_columns(rows);
    let w = rows
        .iter()
        .map(|r| r.case.id().len())
        .max()
        .unwrap_or(2)
        .max(2);
    let num = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |v| format!("{v:.4e}"));
    let mut head = format!("{:<w$} {:<7}", "id", "status");
    for c in &cols {
        head += &format!(" {:>w2$}", c, w2 = c.len().max(11));
    }
    head += &format!(" {:>7} {:>9}", "steps", "seconds");
    println!("{head}");
    for r in rows {
        let mut line = format!("{:<w$} {:<7}", r.case.id(), r.status());
        for c in &cols {
            line += &format!(" {:>w2$}", num(r.metric(c)), w2 = c.len().max(11));
        }
        match &r.outcome {
            Outcome::Done(rec) => {
                line += &format!(" {:>7} {:>9.2}", rec.steps, rec.wall_seconds);
                if let Some(f) = &rec.failure {
                    line += &format!("  t = {:.4e}, step {}: {}", f.t, f.step, f.reason);
                }
            }
            Outcome::Error(msg) => {
                line += &format!(" {:>7} {:>9}  {msg}", "-", "-");
            }
        }
        println!("{line}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::FailureRecord;
    use std::collections::BTreeMap;

    fn case(
        problem: &str,
        s: SchemeKind,
        g: GradientKind,
        l: Option<LimiterKind>,
        n: usize,
    ) -> Case {
        Case {
            problem: problem.into(),
            scheme: s.into(),
            gradient: Some(g),
            limiter: l,
            n,
        }
    }

    fn record(c: &Case, metrics: &[(&str, f64)], failure: Option<FailureRecord>) -> RunRecord {
        let totals = sph::Totals {
            mass: 1.0,
            internal: 1.0,
            energy: 1.0,
            ..Default::default()
        };
        RunRecord {
            spec: c.options(0, false).spec().unwrap(),
            status: if failure.is_some() { "failed" } else { "ok" }.into(),
            failure,
            metrics: metrics
                .iter()
                .map(|&(k, v)| (k.to_string(), v))
                .collect::<BTreeMap<_, _>>(),
            series: Default::default(),
            particles: 450,
            steps: 123,
            t_reached: 0.2,
            wall_seconds: 1.5,
            threads: 1,
            cores_used: 1,
            particle_updates_per_second_per_core: 3.0e6,
            pair_interactions_per_second: 1.0e8,
            counters: Default::default(),
            energy_drift: Some(1e-9),
            totals_start: totals,
            totals_end: Some(totals),
            crate_version: "0.1.0".into(),
            git_commit: code_version(),
            snapshots: vec![],
            exact: vec![],
            checkpoint: None,
            peak_rss_bytes: None,
        }
    }

    fn args(extra: &[&str]) -> MatrixArgs {
        use clap::Parser;
        #[derive(Parser)]
        struct Wrap {
            #[command(flatten)]
            a: MatrixArgs,
        }
        let mut argv = vec!["matrix"];
        argv.extend_from_slice(extra);
        Wrap::try_parse_from(argv).expect("valid arguments").a
    }

    #[test]
    fn combination_counts() {
        let c = combinations();
        assert_eq!(c.len(), 18);
        let unique: BTreeSet<String> = c.iter().map(|x| format!("{x:?}")).collect();
        assert_eq!(unique.len(), 18);
        // A limiter exactly for gsph, never first order in the default set.
        for &(s, _, l) in &c {
            assert_eq!(l.is_some(), s == SchemeKind::Gsph);
            assert_ne!(l, Some(LimiterKind::None));
        }
        let gsph = c.iter().filter(|x| x.0 == SchemeKind::Gsph).count();
        assert_eq!(gsph, 12);
        let fo = first_order_combinations();
        assert_eq!(fo.len(), 3);
        assert!(fo.iter().all(|x| x.2 == Some(LimiterKind::None)));

        // 18 particle combinations and the mesh, per problem
        let sod = select(&args(&["--problems", "sod"])).unwrap();
        assert_eq!(sod.len(), 19);
        assert_eq!(sod.last().unwrap().id(), "sod-fvm-n400");
        assert_eq!(select(&args(&[])).unwrap().len(), 38);
        let mesh = select(&args(&["--problems", "sod", "--schemes", "fvm,ssph"])).unwrap();
        assert_eq!(mesh.len(), 4);
        assert_eq!(
            select(&args(&["--problems", "sod", "--first-order"]))
                .unwrap()
                .len(),
            21
        );
        let only = select(&args(&[
            "--problems",
            "sod",
            "--schemes",
            "gsph",
            "--limiters",
            "none,minmod",
            "--gradients",
            "std",
        ]))
        .unwrap();
        let ids: Vec<String> = only.iter().map(Case::id).collect();
        assert_eq!(ids, ["sod-gsph-std-minmod-n400", "sod-gsph-std-none-n400"]);
        let paper = select(&args(&["--preset", "paper", "--problems", "123"])).unwrap();
        assert!(paper.iter().all(|c| c.n == 3200 && c.problem == "123"));
        assert!(select(&args(&["--schemes", "sphh"])).is_err());
        assert!(select(&args(&["--problems", "nope"])).is_err());
    }

    #[test]
    fn case_ids() {
        use GradientKind::*;
        use SchemeKind::*;
        assert_eq!(case("sod", Ssph, Std, None, 400).id(), "sod-ssph-std-n400");
        assert_eq!(
            case("123", Disph, IIa, None, 3200).id(),
            "123-disph-i-ia-n3200"
        );
        assert_eq!(
            case("sod", Gsph, JIa, Some(LimiterKind::VanAlbada), 400).id(),
            "sod-gsph-j-ia-van-albada-n400"
        );
        assert_eq!(
            case("sod", Gsph, Std, Some(LimiterKind::None), 200).id(),
            "sod-gsph-std-none-n200"
        );
        // Every id of the full matrix is distinct.
        let all = select(&args(&["--first-order"])).unwrap();
        let ids: BTreeSet<String> = all.iter().map(Case::id).collect();
        assert_eq!(ids.len(), all.len());
    }

    #[test]
    fn fnv1a_reference_values() {
        assert_eq!(fnv1a(""), 0xcbf29ce484222325);
        assert_eq!(fnv1a("a"), 0xaf63dc4c8601ec8c);
        assert_eq!(fnv1a("foobar"), 0x85944171f73967e8);
    }

    #[test]
    fn shards_partition_the_cases() {
        let mut ids: Vec<String> = select(&args(&["--first-order"]))
            .unwrap()
            .iter()
            .map(Case::id)
            .collect();
        ids.extend(
            select(&args(&["--first-order", "--preset", "paper"]))
                .unwrap()
                .iter()
                .map(Case::id),
        );
        for count in 1..=9 {
            let shards: Vec<Shard> = (1..=count)
                .map(|k| parse_shard(&format!("{k}/{count}")).unwrap())
                .collect();
            for id in &ids {
                let owners = shards.iter().filter(|s| s.contains(id)).count();
                assert_eq!(owners, 1, "{id} is in {owners} of {count} shards");
            }
            if count <= 4 {
                // With 84 ids, no shard of at most four should be empty.
                for s in &shards {
                    assert!(ids.iter().any(|id| s.contains(id)), "{s:?} is empty");
                }
            }
        }
        for bad in ["0/3", "4/3", "1/0", "3", "a/b", ""] {
            assert!(parse_shard(bad).is_err(), "{bad}");
        }
        assert_eq!(parse_shard("2/5").unwrap(), Shard { index: 2, count: 5 });
    }

    #[test]
    fn csv_columns_cover_every_metric() {
        use GradientKind::*;
        use SchemeKind::*;
        let a = case("sod", Ssph, Std, None, 400);
        let b = case("123", Gsph, JIa, Some(LimiterKind::Minmod), 400);
        let e = case("sod", Disph, IIa, None, 400);
        let rows = vec![
            Row {
                outcome: Outcome::Done(Box::new(record(
                    &a,
                    &[("l1_u", 0.25), ("l1_rho", 0.5)],
                    None,
                ))),
                case: a,
                current: true,
            },
            Row {
                outcome: Outcome::Done(Box::new(record(
                    &b,
                    &[("u_centre", 0.75), ("l1_rho", 1.0)],
                    Some(FailureRecord {
                        t: 0.125,
                        step: 77,
                        reason: "negative pressure".into(),
                        class: "state".into(),
                    }),
                ))),
                case: b,
                current: true,
            },
            Row {
                case: e,
                outcome: Outcome::Error("disph is not implemented yet".into()),
                current: true,
            },
        ];
        let (header, cells) = results_table(&rows);
        assert_eq!(header.len(), FIXED_COLUMNS.len() + 3);
        assert_eq!(
            &header[..FIXED_COLUMNS.len()],
            FIXED_COLUMNS.map(String::from)
        );
        assert_eq!(
            &header[FIXED_COLUMNS.len()..],
            ["l1_rho", "l1_u", "u_centre"]
        );
        assert!(cells.iter().all(|r| r.len() == header.len()));
        let col = |name: &str| header.iter().position(|h| h == name).unwrap();
        let get = |row: usize, name: &str| cells[row][col(name)].as_str();
        assert_eq!(get(0, "id"), "sod-ssph-std-n400");
        assert_eq!(get(0, "l1_rho"), "0.5");
        assert_eq!(get(0, "l1_u"), "0.25");
        assert_eq!(get(0, "u_centre"), "");
        assert_eq!(get(0, "limiter"), "");
        assert_eq!(get(0, "status"), "ok");
        assert_eq!(get(0, "failure_reason"), "");
        assert_eq!(get(1, "limiter"), "minmod");
        assert_eq!(get(1, "status"), "failed");
        assert_eq!(get(1, "failure_t"), "0.125");
        assert_eq!(get(1, "failure_step"), "77");
        assert_eq!(get(1, "failure_reason"), "negative pressure");
        assert_eq!(get(1, "l1_u"), "");
        assert_eq!(get(1, "u_centre"), "0.75");
        assert_eq!(get(1, "particles"), "450");
        assert_eq!(get(2, "status"), "error");
        assert_eq!(get(2, "failure_reason"), "disph is not implemented yet");
        assert_eq!(get(2, "steps"), "");
        assert_eq!(get(2, "l1_rho"), "");

        // The CSV round-trips through a reader with the same shape, and the JSON has one entry
        // per row with its id.
        let bytes = results_csv(&rows).unwrap();
        let mut r = csv::Reader::from_reader(bytes.as_slice());
        assert_eq!(r.headers().unwrap().len(), header.len());
        assert_eq!(r.records().count(), 3);
        let json = results_json(&rows).unwrap();
        let arr = json.as_array().unwrap();
        assert_eq!(arr.len(), 3);
        assert_eq!(arr[1]["id"], "123-gsph-j-ia-minmod-n400");
        assert_eq!(arr[1]["failure"]["step"], 77);
        assert_eq!(arr[2]["status"], "error");
        assert_eq!(arr[2]["spec"]["scheme"], "disph");

        // No rows: just the fixed columns.
        assert_eq!(results_table(&[]).0.len(), FIXED_COLUMNS.len());
    }

    #[test]
    fn finished_cases_are_recognised_on_disk() {
        let root =
            std::env::temp_dir().join(format!("sphbench-matrix-test-{}", std::process::id()));
        let c = case(
            "sod",
            SchemeKind::Gsph,
            GradientKind::Std,
            Some(LimiterKind::VanLeer),
            400,
        );
        let dir = root.join(c.id());
        assert!(finished(&dir, &c).is_none());
        let good = record(&c, &[("l1_rho", 1.0)], None);
        write_json(&dir.join(RUN_JSON), &good).unwrap();
        assert!(finished(&dir, &c).is_some());
        // Same directory, other spec: not finished.
        let mut other = c.clone();
        other.n = 800;
        assert!(finished(&dir, &other).is_none());
        other = c.clone();
        other.limiter = Some(LimiterKind::Minmod);
        assert!(finished(&dir, &other).is_none());
        // Every option that changes the result counts, and so does the code version.
        let variants: [fn(&mut RunRecord); 6] = [
            |r| r.spec.t_end = 0.01,
            |r| r.spec.kappa_max = 10.0,
            |r| r.spec.gsph_gradh = true,
            |r| r.spec.neighbours = 9.0,
            |r| r.git_commit = "0123abc".into(),
            |r| r.status = "interrupted".into(),
        ];
        for change in variants {
            let mut r = good.clone();
            change(&mut r);
            write_json(&dir.join(RUN_JSON), &r).unwrap();
            assert!(finished(&dir, &c).is_none(), "{:?}", r.spec);
            // still listed in the results, marked as not current
            let rows = rows_on_disk(&root, std::slice::from_ref(&c)).unwrap();
            assert_eq!(rows.len(), 1);
            assert!(!rows[0].current);
        }
        // A corrupt record is not finished; an error.txt is an error.
        write_atomic(&dir.join(RUN_JSON), b"{ not json").unwrap();
        assert!(finished(&dir, &c).is_none());
        write_atomic(&dir.join(ERROR_TXT), b"boom\n").unwrap();
        let rows = rows_on_disk(&root, std::slice::from_ref(&c)).unwrap();
        assert_eq!(rows[0].outcome, Outcome::Error("boom".into()));
        let _ = fs::remove_dir_all(&root);
    }

    #[test]
    fn case_locks_exclude_a_second_holder_and_expire_with_their_process() {
        let root = std::env::temp_dir().join(format!("sphbench-lock-test-{}", std::process::id()));
        fs::create_dir_all(&root).unwrap();
        let a = CaseLock::take(&root, "x").unwrap().unwrap();
        assert!(CaseLock::take(&root, "x").unwrap().is_err());
        drop(a);
        let b = CaseLock::take(&root, "x").unwrap().unwrap();
        drop(b);
        // a lock left by a process that is gone is taken over
        write_atomic(
            &root.join(".x.lock"),
            format!("999999999 {}\n", host()).as_bytes(),
        )
        .unwrap();
        assert!(CaseLock::take(&root, "x").unwrap().is_ok());
        let _ = fs::remove_dir_all(&root);
    }

    #[test]
    fn preset_table() {
        let sph = Method::Sph(SchemeKind::Ssph);
        let n = |p: &str, preset, s| preset_n(&problems::lookup(p).unwrap(), preset, s);
        assert_eq!(n("sod", Preset::Quick, sph), 400);
        assert_eq!(n("123", Preset::Paper, sph), 3200);
        assert_eq!(n("gresho", Preset::Standard, sph), 64);
        assert_eq!(n("kh", Preset::Paper, sph), 512);
        // the study's meshes: KH 4096^2, blob 200 x 200 x 600 (20 cells per cloud radius)
        assert_eq!(n("kh", Preset::Paper, Method::Fvm), 4096);
        assert_eq!(n("blob", Preset::Paper, Method::Fvm), 20);
        assert_eq!(n("sod", Preset::Standard, Method::Fvm), 800);
        // presets grow with the preset's ambition for every problem
        for p in problems::registry() {
            for r in [p.resolutions(), p.mesh_resolutions()] {
                assert!(
                    r.quick <= r.standard && r.standard <= r.paper,
                    "{}",
                    p.name()
                );
            }
        }
    }
}
