//! `cargo xtask matrix`: the cases of a preset ([`crate::cases`]: per problem, combinations x
//! resolutions and the mesh), one run directory per case, resumable, shardable; and
//! `cargo xtask collect`, which tabulates the records of several directories as one.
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
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::collections::BTreeSet;
use std::fs;
use std::io::IsTerminal;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use crate::cases::{self, Case, Filter, Preset};
use crate::checkpoint::Checkpoint;
use crate::interrupt;
use crate::record::{RunRecord, read_record, write_atomic, write_json};
use crate::run::{self, RunOptions, execute};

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

/// Run the cases of a preset (per problem: combinations x resolutions, and the mesh).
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
    #[command(flatten)]
    pub select: Selection,
    /// Run only shard K of N (1-based), chosen by a stable hash (FNV-1a) of the case id.
    /// Without it, a SLURM array job takes shard SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN + 1
    /// of SLURM_ARRAY_TASK_COUNT.
    #[arg(long, value_parser = parse_shard, value_name = "K/N")]
    pub shard: Option<Shard>,
    #[command(flatten)]
    pub exec: Execution,
    /// Output directory (default: reports/runs/matrix-<preset>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Re-run finished cases too (each keeps its previous record until the new run ends).
    #[arg(long)]
    pub force: bool,
    /// Test hook: every case acts as if SIGINT arrived during step K.
    #[arg(long, hide = true, value_name = "K")]
    pub interrupt_at_step: Option<u64>,
}

/// How the cases run (the matrix's and `converge`'s).
#[derive(Args, Debug, Clone)]
pub struct Execution {
    /// Cases run in parallel; with more than one, each run uses --threads (default 1).
    #[arg(long, default_value_t = 1, allow_negative_numbers = true, value_parser = crate::args::positive_int)]
    pub jobs: usize,
    /// Threads per run (0 = all cores). Default: 0 with --jobs 1, else 1.
    #[arg(long, allow_negative_numbers = true, value_parser = crate::args::count)]
    pub threads: Option<usize>,
}

/// Which cases: a preset, narrowed by the options.
#[derive(Args, Debug, Clone)]
pub struct Selection {
    /// Preset: quick, standard or paper (reference/presets/NAME.toml), or a TOML file of the
    /// same form. A preset names per problem the combinations and resolutions to run.
    #[arg(long, default_value = "quick", value_name = "NAME|FILE")]
    pub preset: String,
    /// Only these problems of the preset (comma-separated; default: all of them).
    #[arg(long, value_delimiter = ',')]
    pub problems: Option<Vec<String>>,
    /// One resolution for every problem (particles and mesh), instead of the preset's.
    #[arg(long, allow_negative_numbers = true, value_parser = crate::args::positive_int)]
    pub n: Option<usize>,
    /// Only these schemes (comma-separated: ssph, disph, gsph, fvm). The mesh (fvm) runs at
    /// the preset's mesh resolutions, and is left out when --gradients, --limiters or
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

    pub fn metric(&self, name: &str) -> Option<f64> {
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

/// Every case recorded in the directories `outs` (a run.json, or an error.txt of a case in
/// `selection`): the selection's cases first in its order, then the others by directory name.
/// A case recorded in several directories appears once: its first current record, else its
/// first record.
pub fn rows_on_disk(outs: &[&Path], selection: &[Case]) -> Result<Vec<Row>> {
    let mut names: Vec<(String, PathBuf)> = Vec::new();
    for out in outs {
        let entries =
            fs::read_dir(out).with_context(|| format!("cannot read {}", out.display()))?;
        names.extend(
            entries
                .filter_map(|e| e.ok())
                .filter(|e| e.path().is_dir())
                .filter_map(|e| e.file_name().to_str().map(String::from))
                .filter(|n| !n.starts_with('.'))
                .map(|n| (n.clone(), out.join(n))),
        );
    }
    let rank = |name: &str| {
        selection
            .iter()
            .position(|c| c.id() == name)
            .unwrap_or(usize::MAX)
    };
    // stable: directories in the order given for one name
    names.sort_by(|a, b| (rank(&a.0), &a.0).cmp(&(rank(&b.0), &b.0)));
    let mut rows: Vec<Row> = Vec::new();
    for (name, dir) in names {
        let chosen = selection.iter().find(|c| c.id() == name);
        let row = if let Ok(rec) = read_record(&dir.join(RUN_JSON))
            && let Some(case) = Case::from_spec(&rec.spec)
        {
            let current = chosen.unwrap_or(&case).is_current(&rec);
            Row {
                case,
                outcome: Outcome::Done(Box::new(rec)),
                current,
            }
        } else if let (Some(case), Ok(msg)) = (chosen, fs::read_to_string(dir.join(ERROR_TXT))) {
            Row {
                case: case.clone(),
                outcome: Outcome::Error(msg.trim().to_string()),
                current: true,
            }
        } else {
            continue;
        };
        match rows.iter_mut().find(|r| r.case == row.case) {
            Some(old) if !old.current && row.current => *old = row,
            Some(_) => {}
            None => rows.push(row),
        }
    }
    Ok(rows)
}

/// results.csv and results.json of `rows` into `out`.
fn write_results(out: &Path, rows: &[Row]) -> Result<()> {
    write_atomic(&out.join("results.csv"), &results_csv(rows)?)?;
    write_json(&out.join("results.json"), &results_json(rows)?)?;
    println!(
        "wrote {} and {}",
        out.join("results.csv").display(),
        out.join("results.json").display()
    );
    Ok(())
}

/// Merge the records of several matrix output directories (the shards of one selection, say)
/// into one results table, as one unsharded matrix would have written it.
#[derive(Args, Debug, Clone)]
pub struct CollectArgs {
    /// Matrix output directories.
    #[arg(required = true, num_args = 1..)]
    pub dirs: Vec<PathBuf>,
    /// Where results.csv and results.json go.
    #[arg(long)]
    pub out: PathBuf,
    /// The selection that orders the table (as given to the matrix runs).
    #[command(flatten)]
    pub select: Selection,
}

pub fn collect(args: CollectArgs) -> Result<ExitCode> {
    let (_, all) = args.select.select()?;
    for d in &args.dirs {
        if !d.is_dir() {
            bail!("{} is not a directory", d.display());
        }
    }
    let dirs: Vec<&Path> = args.dirs.iter().map(PathBuf::as_path).collect();
    let rows = rows_on_disk(&dirs, &all)?;
    let missing = all
        .iter()
        .filter(|c| !rows.iter().any(|r| r.case == **c))
        .count();
    fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create output directory {}", args.out.display()))?;
    write_results(&args.out, &rows)?;
    println!(
        "collect: {} record(s) from {} director{}; {missing} of the selection's {} case(s) \
         have none",
        rows.len(),
        dirs.len(),
        if dirs.len() == 1 { "y" } else { "ies" },
        all.len()
    );
    Ok(ExitCode::SUCCESS)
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
    interrupt_at_step: Option<u64>,
) -> Result<String, String> {
    let clock = Instant::now();
    let resume = resumable(dir, case);
    let result = catch_unwind(AssertUnwindSafe(|| {
        if resume {
            run::resume(dir, threads, false, None)
        } else {
            let opts = RunOptions {
                force: true,
                interrupt_at_step,
                ..case.options(threads, false)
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

/// Cases done / total with the time left, drawn on a terminal only.
fn matrix_bar(terminal: bool, total: usize) -> ProgressBar {
    if !terminal {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(total as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "matrix [{bar:30}] {pos}/{len} cases, {elapsed} elapsed, about {eta} left; {wide_msg}",
        )
        .expect("static template")
        .progress_chars("=> "),
    );
    bar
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

impl Selection {
    fn filter(&self) -> Filter {
        Filter {
            problems: self.problems.clone(),
            schemes: self.schemes.clone(),
            gradients: self.gradients.clone(),
            limiters: self.limiters.clone(),
            first_order: self.first_order,
            n: self.n,
        }
    }

    /// The preset's cases that the options keep, ignoring the shard.
    pub fn select(&self) -> Result<(Preset, Vec<Case>)> {
        let preset = Preset::load(&self.preset)?;
        let cases = cases::select(&preset, &self.filter())?;
        Ok((preset, cases))
    }
}

/// `--shard`, else the shard of a SLURM array task (1-based from the array's first index).
fn shard_from(arg: Option<Shard>, env: impl Fn(&str) -> Option<String>) -> Result<Option<Shard>> {
    if arg.is_some() {
        return Ok(arg);
    }
    let Some(id) = env("SLURM_ARRAY_TASK_ID") else {
        return Ok(None);
    };
    let num = |name: &str| -> Result<Option<u64>> {
        env(name)
            .map(|v| {
                v.trim()
                    .parse::<u64>()
                    .map_err(|_| anyhow::anyhow!("{name} = '{v}' is not a whole number"))
            })
            .transpose()
    };
    let id: u64 = id
        .trim()
        .parse()
        .map_err(|_| anyhow::anyhow!("SLURM_ARRAY_TASK_ID = '{id}' is not a whole number"))?;
    let count = num("SLURM_ARRAY_TASK_COUNT")?
        .context("SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not")?;
    let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
    let index = id
        .checked_sub(min)
        .map(|k| k + 1)
        .filter(|&k| k <= count)
        .with_context(|| {
            format!("SLURM array task {id} is outside {min} .. {min} + {count} - 1")
        })?;
    Ok(Some(Shard { index, count }))
}

pub fn matrix(args: MatrixArgs) -> Result<ExitCode> {
    let (preset, all) = args.select.select()?;
    let shard = shard_from(args.shard, |k| std::env::var(k).ok())?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| cases::default_out(&preset));
    fs::create_dir_all(&out)
        .with_context(|| format!("cannot create output directory {}", out.display()))?;
    let mine: Vec<&Case> = all
        .iter()
        .filter(|c| shard.is_none_or(|s| s.contains(&c.id())))
        .collect();
    let total = mine.len();
    let threads = args
        .exec
        .threads
        .unwrap_or(if args.exec.jobs == 1 { 0 } else { 1 });
    // one bar for the whole matrix on a terminal (the runs draw none), plain lines elsewhere
    let terminal = std::io::stderr().is_terminal();
    let bar = matrix_bar(terminal, total);
    eprintln!(
        "matrix: {total} case(s){} in {}",
        match shard {
            Some(s) => format!(" (shard {}/{} of {})", s.index, s.count, all.len()),
            None => String::new(),
        },
        out.display()
    );

    // Skip finished cases up front; the rest go to the workers in order.
    let done = AtomicUsize::new(0);
    let report = |id: &str, text: &str| {
        let k = done.fetch_add(1, Ordering::Relaxed) + 1;
        let line = format!("[{k}/{total}] {id}: {text}");
        if terminal {
            bar.println(line);
        } else {
            eprintln!("{line}");
        }
        bar.inc(1);
    };
    let in_flight: Mutex<Vec<String>> = Mutex::new(Vec::new());
    let flying = |id: &str, on: bool| {
        let mut v = in_flight.lock().unwrap();
        if on {
            v.push(id.to_string());
        } else {
            v.retain(|x| x != id);
        }
        bar.set_message(v.join(", "));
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
    bar.reset_eta();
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
            flying(&id, true);
            let result = run_case(case, &dir, threads, args.interrupt_at_step);
            flying(&id, false);
            match result {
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
    let jobs = args.exec.jobs.min(todo.len()).max(1);
    if jobs == 1 {
        worker();
    } else {
        std::thread::scope(|s| {
            for _ in 0..jobs {
                s.spawn(worker);
            }
        });
    }
    bar.finish_and_clear();
    let errors = errors.into_inner().unwrap();

    // Results over every case recorded in the directory (all shards, earlier selections),
    // with this invocation's errors in place of what is on disk for those cases.
    let mut rows = rows_on_disk(&[out.as_path()], &all)?;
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
    write_results(&out, &rows)?;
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
    use crate::record::code_version;
    use crate::solver::Method;
    use sph::{GradientKind, LimiterKind, SchemeKind};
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
            t_end: None,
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

    fn select(a: &MatrixArgs) -> Result<Vec<Case>> {
        a.select.select().map(|(_, c)| c)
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
    fn presets_expand_to_their_cases() {
        // the quick preset: sod with the study's 18 combinations and the mesh
        let sod = select(&args(&["--problems", "sod"])).unwrap();
        assert_eq!(sod.len(), 19);
        assert_eq!(sod[0].id(), "sod-ssph-std-n400");
        assert_eq!(sod.last().unwrap().id(), "sod-fvm-n400");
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
        // the blob runs only what its figure shows
        let blob = select(&args(&["--preset", "standard", "--problems", "blob"])).unwrap();
        let ids: Vec<String> = blob.iter().map(Case::id).collect();
        assert_eq!(
            ids,
            [
                "blob-ssph-std-n2",
                "blob-disph-std-n2",
                "blob-gsph-std-van-leer-n2",
                "blob-gsph-j-ia-van-leer-n2",
                "blob-gsph-i-ia-van-leer-n2",
                "blob-fvm-n5"
            ]
        );
        // a preset's end time reaches the case, its id and its run
        let quick = select(&args(&["--problems", "blob", "--schemes", "ssph"])).unwrap();
        assert_eq!(quick[0].id(), "blob-ssph-std-n2-t2.903");
        assert_eq!(quick[0].options(1, false).spec().unwrap().t_end, 2.903);
        let rec = record(&quick[0], &[], None);
        assert_eq!(Case::from_spec(&rec.spec).as_ref(), Some(&quick[0]));
        let whole = Case { t_end: None, ..quick[0].clone() };
        let rec = record(&whole, &[], None);
        assert_eq!(rec.spec.t_end, problems::lookup("blob").unwrap().t_end());
        assert_eq!(Case::from_spec(&rec.spec), Some(whole));
        // several resolutions, each with its combinations; --n replaces them
        let paper = select(&args(&["--preset", "paper", "--problems", "123"])).unwrap();
        assert_eq!(paper.len(), 4 * (21 + 1));
        assert!(paper.iter().any(|c| c.n == 3200 && c.scheme == Method::Fvm));
        let one = select(&args(&[
            "--preset",
            "paper",
            "--problems",
            "123",
            "--n",
            "50",
        ]))
        .unwrap();
        assert_eq!(one.len(), 22);
        assert!(one.iter().all(|c| c.n == 50));
        assert!(select(&args(&["--schemes", "sphh"])).is_err());
        let e = select(&args(&["--problems", "nope"]))
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown problem 'nope'"), "{e}");
        let e = select(&args(&["--preset", "nope"])).unwrap_err();
        assert!(
            format!("{e:#}").contains("cannot read preset 'nope'"),
            "{e:#}"
        );
    }

    #[test]
    fn shipped_presets_are_valid_and_agree_with_the_run_defaults() {
        for name in cases::NAMED {
            let p = Preset::load(name).unwrap();
            assert_eq!(p.name, name);
            let cases = cases::select(&p, &Filter::default()).unwrap();
            let ids: BTreeSet<String> = cases.iter().map(Case::id).collect();
            assert_eq!(ids.len(), cases.len(), "{name}: a case twice");
            // every problem is in every preset
            for problem in problems::registry() {
                if problem.name().starts_with("toro") {
                    continue;
                }
                let e = p.entries.iter().find(|e| e.problem == problem.name());
                let e = e.unwrap_or_else(|| panic!("{name} lacks {}", problem.name()));
                // the standard preset holds the sizes a single run defaults to, but for the
                // blob: its default (n = 4) costs hours per case here
                if name == "standard" && problem.name() != "blob" {
                    assert!(e.n.contains(&problem.default_n()), "{}", problem.name());
                    assert!(
                        e.mesh.contains(&problem.default_mesh_n()),
                        "{}",
                        problem.name()
                    );
                }
            }
        }
        // the study's sizes in the paper preset: Gresho 128^2, KH 512 (196,608 particles),
        // Sedov 64^3, blob n = 8, the mesh KH 4096^2 and blob 200 x 200 x 600
        let paper = Preset::load("paper").unwrap();
        let entry = |p: &str| paper.entries.iter().find(|e| e.problem == p).unwrap();
        assert!(entry("gresho").n.contains(&128));
        assert!(entry("kh").n.contains(&512) && entry("kh").mesh.contains(&4096));
        assert!(entry("sedov").n.contains(&64));
        assert!(entry("blob").n.contains(&8) && entry("blob").mesh.contains(&20));
    }

    #[test]
    fn preset_files_with_mistakes_are_refused_with_the_reason() {
        let bad = [
            ("description = 'x'", "no [[problem]]"),
            (
                "description = 'x'\n[[problem]]\nname = 'sodd'\nn = [4]",
                "unknown problem",
            ),
            (
                "description = 'x'\n[[problem]]\nname = 'sod'\nn = [-4]",
                "not a positive",
            ),
            (
                "description = 'x'\n[[problem]]\nname = 'sod'\nn = [0]",
                "not a positive",
            ),
            (
                "description = 'x'\n[[problem]]\nname = 'sod'\nn = [4]\ncombinations = ['gsph-std']",
                "unknown combination 'gsph-std'",
            ),
            (
                "description = 'x'\n[[problem]]\nname = 'sod'",
                "run nothing",
            ),
            (
                "description = 'x'\n[[problem]]\nname = 'sod'\nmesh = [4]\ncombinations = ['ssph-std']",
                "no particle resolution",
            ),
            (
                "description = 'x'\n[[problem]]\nname = 'sod'\nn = [4]\n[[problem]]\nname = 'sod'\nn = [8]",
                "twice",
            ),
            (
                "description = 'x'\n[[problem]]\nname = 'sod'\nnn = [4]",
                "unknown field",
            ),
            (
                "description = 'x'\n[[problem]]\nname = 'sod'\nn = [4]\nt_end = -0.1",
                "t_end = -0.1 is not a positive number",
            ),
            ("description = 'x'\n[[problem]\n", "TOML"),
        ];
        for (text, want) in bad {
            let e = format!("{:#}", Preset::parse("t", text).unwrap_err());
            assert!(
                e.contains(want) || (want == "TOML" && !e.is_empty()),
                "{text}: {e}"
            );
        }
        let ok = Preset::parse(
            "mine",
            "description = 'x'\n[[problem]]\nname = 'gresho'\nn = [16, 24]\n\
             combinations = ['ssph-i-ia', 'first-order']\n",
        )
        .unwrap();
        let ids: Vec<String> = cases::select(&ok, &Filter::default())
            .unwrap()
            .iter()
            .map(Case::id)
            .collect();
        assert_eq!(ids.len(), 8);
        assert_eq!(ids[0], "gresho-ssph-i-ia-n16");
        assert_eq!(ids[7], "gresho-gsph-i-ia-none-n24");
        assert_eq!(cases::default_out(&ok).file_name().unwrap(), "matrix-mine");
    }

    #[test]
    fn slurm_array_tasks_map_to_shards() {
        let env = |vars: &'static [(&'static str, &'static str)]| {
            move |k: &str| vars.iter().find(|v| v.0 == k).map(|v| v.1.to_string())
        };
        let arg = Some(Shard { index: 2, count: 3 });
        assert_eq!(
            shard_from(arg, env(&[("SLURM_ARRAY_TASK_ID", "0")])).unwrap(),
            arg
        );
        assert_eq!(shard_from(None, env(&[])).unwrap(), None);
        let v = &[
            ("SLURM_ARRAY_TASK_ID", "0"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ];
        assert_eq!(
            shard_from(None, env(v)).unwrap(),
            Some(Shard { index: 1, count: 4 })
        );
        let v = &[
            ("SLURM_ARRAY_TASK_ID", "7"),
            ("SLURM_ARRAY_TASK_MIN", "5"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
        ];
        assert_eq!(
            shard_from(None, env(v)).unwrap(),
            Some(Shard { index: 3, count: 3 })
        );
        for v in [
            &[("SLURM_ARRAY_TASK_ID", "1")][..],
            &[
                ("SLURM_ARRAY_TASK_ID", "x"),
                ("SLURM_ARRAY_TASK_COUNT", "2"),
            ],
            &[
                ("SLURM_ARRAY_TASK_ID", "4"),
                ("SLURM_ARRAY_TASK_COUNT", "2"),
            ],
        ] {
            let vars: &'static [(&'static str, &'static str)] =
                Box::leak(v.to_vec().into_boxed_slice());
            assert!(shard_from(None, env(vars)).is_err(), "{v:?}");
        }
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
                // with a hundred-odd ids, no shard of at most four should be empty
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
            let rows = rows_on_disk(&[root.as_path()], std::slice::from_ref(&c)).unwrap();
            assert_eq!(rows.len(), 1);
            assert!(!rows[0].current);
        }
        // A corrupt record is not finished; an error.txt is an error.
        write_atomic(&dir.join(RUN_JSON), b"{ not json").unwrap();
        assert!(finished(&dir, &c).is_none());
        write_atomic(&dir.join(ERROR_TXT), b"boom\n").unwrap();
        let rows = rows_on_disk(&[root.as_path()], std::slice::from_ref(&c)).unwrap();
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
}
