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
    let (metrics, mismatches) =
        problems::with_problem!(&problem, p => recompute(p.as_ref(), dir, &rec))?;
    let mut differ = mismatches.len();
    for m in &mismatches {
        println!("{m}");
    }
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
            "measure: all {} metrics reproduced bit for bit; {} snapshot(s) of {} particles, \
             their series values reproduced",
            metrics.len(),
            rec.snapshots.len(),
            rec.particles
        );
        Ok(ExitCode::SUCCESS)
    } else {
        println!("measure: {differ} metric(s), counts or series values differ from the record");
        Ok(ExitCode::from(1))
    }
}

fn recompute<const D: usize>(
    problem: &dyn Problem<D>,
    dir: &Path,
    rec: &crate::record::RunRecord,
) -> Result<(problems::Metrics, Vec<String>)> {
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
    ensure!(
        start.t == 0.0,
        "the first snapshot is at t = {}, not 0",
        start.t
    );
    // every snapshot: its particle count, and the series values the run recorded at its time
    let mut mismatches = Vec::new();
    let mut end = None;
    for rel in &rec.snapshots {
        let snap = if rel == &rec.snapshots[0] {
            start.clone()
        } else {
            load(rel)?
        };
        if snap.x.len() != rec.particles {
            mismatches.push(format!(
                "{rel}: {} particles, the record says {}  differs",
                snap.x.len(),
                rec.particles
            ));
        }
        for (k, v) in problem.series(&snap, &start) {
            let recorded = rec.series.get(&k).and_then(|s| {
                s.iter()
                    .find(|p| p.0.to_bits() == snap.t.to_bits())
                    .map(|p| p.1)
            });
            match recorded {
                Some(r) if r.to_bits() == v.to_bits() => {}
                // the record keeps finite values only
                None if !v.is_finite() => {}
                r => mismatches.push(format!(
                    "series {k} at t = {:?}: {v:.9e} from {rel}, recorded {}  differs",
                    snap.t,
                    r.map_or("-".into(), |r| format!("{r:.9e}"))
                )),
            }
        }
        end = Some(snap);
    }
    let end = end.expect("two or more snapshots");
    // series come from every series time, not only the stored snapshots: take the record's
    let metrics = crate::run::final_metrics(problem, &end, &start, &rec.series);
    Ok((metrics, mismatches))
}
