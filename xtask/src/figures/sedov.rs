//! The Sedov-Taylor blast's radial profiles against the similarity solution.

use anyhow::{Context, Result};

use super::canvas::{Axis, Entry};
use super::colour::{self, Marker};
use super::data::{Run, Table};
use super::field::binned_means;
use super::plot::{Plot, Series, Sheet};
use super::{Ctx, Made};

/// The methods shown when more ran (18 particle runs would hide each other).
const PREFERRED: [&str; 5] = [
    "ssph-std",
    "ssph-i-ia",
    "gsph-std-van-leer",
    "gsph-i-ia-van-leer",
    "fvm",
];

/// At most this many particles of a run are drawn as points (a stride through the snapshot;
/// the binned means use all).
const POINTS: usize = 3000;

pub fn sedov_profiles(ctx: &Ctx) -> Result<Made> {
    let runs = ctx.runs.of("sedov");
    let Some(n) = runs.iter().filter(|r| r.ok()).map(|r| r.n()).max() else {
        return Ok(Made::skipped("no finished runs for sedov"));
    };
    let at_n: Vec<&Run> = runs.iter().copied().filter(|r| r.n() == n).collect();
    let mut shown: Vec<&Run> = at_n
        .iter()
        .copied()
        .filter(|r| PREFERRED.contains(&r.label.as_str()))
        .collect();
    if shown.is_empty() {
        shown = at_n.iter().copied().take(4).collect();
    }
    let quantities = [
        ("rho", "rho (code units)", false),
        ("p", "p (code units)", false),
        ("u", "u, specific internal energy (code units)", true),
    ];
    let mut exact: Option<Table> = None;
    let mut data: Vec<(&Run, Vec<[f64; 4]>)> = Vec::new();
    let mut notes = Vec::new();
    for run in &shown {
        if let Some(t) = run.failed_at() {
            notes.push(format!("{}: failed at t = {t:.4}", run.label));
            continue;
        }
        let Some((_, path)) = run.final_snapshot() else {
            continue;
        };
        if exact.is_none() {
            exact = run.exact_for(&path).and_then(|p| Table::read(&p).ok());
        }
        let s =
            crate::snapshot_file::read::<3>(&path).with_context(|| path.display().to_string())?;
        let rows: Vec<[f64; 4]> = (0..s.len())
            .map(|i| [s.x[i].norm(), s.rho[i], s.p[i], s.u[i]])
            .collect();
        data.push((run, rows));
    }
    if data.is_empty() {
        return Ok(Made::skipped("no readable sedov snapshots"));
    }
    let exact = exact.context("no exact/ profile in the sedov runs")?;
    let r_max = 0.5;
    // bins about half a lattice spacing wide at low n (emptier bins would alternate), at
    // most 60
    let bins = (2 * n).clamp(10, 60);
    let mut plots = Vec::new();
    for (k, (q, label, log)) in quantities.iter().enumerate() {
        let mut e = exact.pairs("r", q)?;
        if let Some(&last) = e.last()
            && last.0 < r_max
        {
            e.push((r_max, last.1));
        }
        // the axis holds the runs (the exact u diverges at the centre, where rho -> 0)
        let mut values: Vec<f64> = if *log {
            Vec::new()
        } else {
            e.iter().map(|p| p.1).collect()
        };
        let mut series = Vec::new();
        for (j, (run, rows)) in data.iter().enumerate() {
            let c = if run.mesh() {
                colour::MESH
            } else {
                colour::categorical(j)
            };
            let stride = rows.len().div_ceil(POINTS).max(1);
            let pts: Vec<(f64, f64)> = rows
                .iter()
                .step_by(stride)
                .map(|r| (r[0], r[k + 1]))
                .collect();
            let r: Vec<f64> = rows.iter().map(|r| r[0]).collect();
            let v: Vec<f64> = rows.iter().map(|r| r[k + 1]).collect();
            let bins = binned_means(&r, &v, 0.0, r_max, bins);
            values.extend(bins.iter().map(|b| b.1));
            values.extend(pts.iter().map(|p| p.1));
            let mut dots = Series::new(Entry::marker("", colour::pale(c, 0.5), Marker::Dot), pts);
            dots.hidden = true;
            dots.marker_size = 3;
            series.push(dots);
            series.push(Series::new(
                Entry::line(run.label.clone(), c, 2, run.mesh()),
                bins,
            ));
        }
        series.push(Series::new(
            Entry::line("similarity solution", colour::BLACK, 2, false),
            e,
        ));
        let y = if *log {
            let hi = values
                .iter()
                .copied()
                .filter(|v| *v > 0.0)
                .fold(0.0, f64::max);
            Axis::log((hi * 1e-8).max(1e-6), hi * 3.0)
        } else {
            Axis::fit(values.iter().copied(), false, 0.05).unwrap_or(Axis::lin(0.0, 1.0))
        };
        let mut plot = Plot::new(
            q.to_string(),
            Axis::lin(0.0, r_max),
            y,
            "r (code units)",
            label,
        );
        plot.series = series;
        if k == 0 {
            plot.legend = Some((1.0, true));
            if !notes.is_empty() {
                plot.note = Some(notes.join("; "));
            }
        }
        plots.push(plot);
    }
    let t = shown[0].rec.spec.t_end;
    let fig = Sheet {
        title: format!(
            "Sedov-Taylor blast at t = {t}, {n}^3 particles: points are particles (at most \
             {POINTS} per run), lines their means in {bins} radial bins"
        ),
        size: (1350, 520),
        cols: 3,
        plots,
        side: None,
    };
    Ok(Made::Files(ctx.render(&fig, "sedov-profiles")?))
}
