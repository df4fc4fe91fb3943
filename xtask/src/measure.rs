//! `cargo xtask measure DIR`: the metrics of a stored run, recomputed from its snapshot files
//! (CSV or npz) and compared with those its run.json recorded at run time.

use anyhow::{Context, Result, ensure};
use std::path::Path;
use std::process::ExitCode;

use problems::Problem;

use crate::record::read_record;
use crate::snapshot_file;

/// Recompute and compare. Exit 0 when every recorded metric is reproduced bit for bit, 1 when
/// one differs (a changed metric definition, or files that do not belong to the record).
pub fn measure(dir: &Path) -> Result<ExitCode> {
    let rec = read_record(&dir.join("run.json"))?;
    ensure!(
        rec.snapshots.len() >= 2,
        "{}: the run has {} snapshot(s); its first (t = 0) and last are needed",
        dir.display(),
        rec.snapshots.len()
    );
    let problem = problems::lookup(&rec.spec.problem)?;
    let metrics = problems::with_problem!(&problem, p => recompute(p.as_ref(), dir, &rec))?;
    let mut differ = 0;
    println!("{:<28} {:>16} {:>16}", "metric", "from files", "recorded");
    for (k, v) in &metrics {
        let recorded = rec.metrics.get(k);
        let same = recorded.is_some_and(|r| r.to_bits() == v.to_bits());
        differ += usize::from(!same);
        let shown = recorded.map_or("-".into(), |r| format!("{r:.9e}"));
        println!(
            "{k:<28} {v:>16.9e} {shown:>16}{}",
            if same { "" } else { "  differs" }
        );
    }
    for k in rec.metrics.keys().filter(|k| !metrics.contains_key(*k)) {
        differ += 1;
        println!(
            "{k:<28} {:>16} {:>16.9e}  not measured",
            "-", rec.metrics[k]
        );
    }
    if differ == 0 {
        println!(
            "measure: all {} metrics reproduced bit for bit",
            metrics.len()
        );
        Ok(ExitCode::SUCCESS)
    } else {
        println!("measure: {differ} metric(s) differ from the record");
        Ok(ExitCode::from(1))
    }
}

fn recompute<const D: usize>(
    problem: &dyn Problem<D>,
    dir: &Path,
    rec: &crate::record::RunRecord,
) -> Result<problems::Metrics> {
    ensure!(
        rec.spec.dimension == D,
        "the record is {}D, {} is {D}D",
        rec.spec.dimension,
        rec.spec.problem
    );
    let load = |rel: &str| {
        snapshot_file::read::<D>(&dir.join(rel))
            .with_context(|| format!("snapshot {rel} of {}", dir.display()))
    };
    let start = load(&rec.snapshots[0])?;
    let end = load(rec.snapshots.last().expect("two or more snapshots"))?;
    ensure!(
        start.t == 0.0,
        "the first snapshot is at t = {}, not 0",
        start.t
    );
    // series come from every series time, not only the stored snapshots: take the record's
    Ok(crate::run::final_metrics(
        problem,
        &end,
        &start,
        &rec.series,
    ))
}
