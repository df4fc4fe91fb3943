//! Error against cost: per problem, one error measure of every finished run against its wall
//! seconds, with the Pareto front (no other run is both faster and more accurate).

use anyhow::Result;
use std::collections::BTreeSet;

use super::canvas::{Axis, Entry};
use super::colour::{self, Marker};
use super::data::Run;
use super::field::pareto_front;
use super::plot::{Plot, Series, Sheet};
use super::{Ctx, Made};
use crate::record::{read_record, workspace_root};

/// The error each problem's front uses, and how it is named on the axis.
pub enum Error {
    /// A metric of the run as it is.
    Metric(&'static str),
    /// |metric / reference - 1| against a committed mesh record.
    RelativeTo(&'static str, &'static str),
    /// |metric - reference| against a committed mesh record.
    AbsoluteTo(&'static str, &'static str),
}

/// The error measure of a problem: the first headline metric that is an error, where the
/// problem has one (L1 norms against exact solutions, the square's pressure scatter); for
/// KH and the blob, which have none, the distance from the committed mesh reference.
pub fn error_of(problem: &str) -> Error {
    match problem {
        "gresho" => Error::Metric("l1_vphi"),
        "square" => Error::Metric("sigma_p"),
        "kh" => Error::RelativeTo("growth_rate", "kh-fvm-n512.json"),
        "blob" => Error::AbsoluteTo("cloud_fraction_1tkh", "blob-fvm-n10.json"),
        _ => Error::Metric("l1_rho"),
    }
}

/// The reference value of `metric` in `reference/mesh/<file>`.
fn reference(file: &str, metric: &str) -> Option<f64> {
    let rec = read_record(&workspace_root().join("reference/mesh").join(file)).ok()?;
    rec.metrics.get(metric).copied().filter(|v| v.is_finite())
}

/// A run's error, where it has one.
type ErrorFn = Box<dyn Fn(&Run) -> Option<f64>>;

/// (the error of a run, the axis name), or why there is none.
fn measure(problem: &str) -> Result<(ErrorFn, String), String> {
    match error_of(problem) {
        Error::Metric(m) => Ok((
            Box::new(move |r: &Run| r.metric(m)),
            format!("{m} (code units)"),
        )),
        Error::RelativeTo(m, file) => {
            let Some(v) = reference(file, m) else {
                return Err(format!("reference/mesh/{file} has no {m}"));
            };
            Ok((
                Box::new(move |r: &Run| r.metric(m).map(|x| (x / v - 1.0).abs())),
                format!("|{m} / mesh reference - 1| ({m} = {v:.3}, {file})"),
            ))
        }
        Error::AbsoluteTo(m, file) => {
            let Some(v) = reference(file, m) else {
                return Err(format!("reference/mesh/{file} has no {m}"));
            };
            Ok((
                Box::new(move |r: &Run| r.metric(m).map(|x| (x - v).abs())),
                format!("|{m} - mesh reference| ({v:.3}, {file})"),
            ))
        }
    }
}

pub fn pareto(ctx: &Ctx, problem: &str) -> Result<Made> {
    let runs = ctx.runs.of(problem);
    if runs.is_empty() {
        return Ok(Made::skipped(format!("no runs for {problem}")));
    }
    let (error, ylabel) = match measure(problem) {
        Ok(x) => x,
        Err(why) => return Ok(Made::skipped(why)),
    };
    let ns: BTreeSet<usize> = runs.iter().map(|r| r.n()).collect();
    let name = |r: &Run| {
        if ns.len() > 1 {
            r.name()
        } else {
            r.label.clone()
        }
    };
    let mut points: Vec<(f64, f64)> = Vec::new();
    let mut who: Vec<&Run> = Vec::new();
    let mut left_out = Vec::new();
    for r in &runs {
        let e = if r.ok() { error(r) } else { None };
        match e {
            Some(e) if e > 0.0 && r.rec.wall_seconds > 0.0 => {
                points.push((r.rec.wall_seconds, e));
                who.push(r);
            }
            _ if !r.ok() => left_out.push(format!("{} failed", name(r))),
            Some(0.0) => left_out.push(format!("{}: error exactly 0 (off the log axis)", name(r))),
            _ => left_out.push(format!("{}: no error value", name(r))),
        }
    }
    if points.is_empty() {
        return Ok(Made::skipped(format!(
            "no finished {problem} run with an error value"
        )));
    }
    let front = pareto_front(&points);
    let (Some(x), Some(y)) = (
        Axis::fit(points.iter().map(|p| p.0), true, 0.12),
        Axis::fit(points.iter().map(|p| p.1), true, 0.1),
    ) else {
        return Ok(Made::skipped("no positive values to draw on log axes"));
    };
    let mut plot = Plot::new(
        "",
        x,
        y,
        "wall time (s, as recorded on the run's machine)",
        &ylabel,
    );
    plot.series.push(Series::new(
        Entry::line("Pareto front", colour::pale(colour::BLACK, 0.45), 3, false),
        front.iter().map(|&i| points[i]).collect(),
    ));
    let mut side = vec![Entry::line(
        "Pareto front",
        colour::pale(colour::BLACK, 0.45),
        3,
        false,
    )];
    let mut seen: Vec<String> = Vec::new();
    for (p, r) in points.iter().zip(&who) {
        let (c, m) = colour::method_look(&r.label);
        let mut s = Series::new(Entry::marker(r.label.clone(), c, m), vec![*p]);
        s.marker_size = 5;
        s.hidden = true;
        plot.series.push(s);
        if !seen.contains(&r.label) {
            seen.push(r.label.clone());
            side.push(Entry::marker(r.label.clone(), c, m));
        }
    }
    let mut labelled: Vec<usize> = front.clone();
    // where the mesh is on the front, also the particle methods' own front
    if front.iter().any(|&i| who[i].mesh()) {
        let sph: Vec<usize> = (0..points.len()).filter(|&i| !who[i].mesh()).collect();
        let sub: Vec<(f64, f64)> = sph.iter().map(|&i| points[i]).collect();
        let sph_front: Vec<usize> = pareto_front(&sub).into_iter().map(|k| sph[k]).collect();
        if !sph_front.is_empty() {
            let e = Entry::line(
                "Pareto front of the particle methods",
                colour::pale(colour::BLACK, 0.45),
                2,
                true,
            );
            side.insert(1, e.clone());
            plot.series.insert(
                1,
                Series::new(e, sph_front.iter().map(|&i| points[i]).collect()),
            );
            for i in sph_front {
                if !labelled.contains(&i) {
                    labelled.push(i);
                }
            }
        }
    }
    for &i in &labelled {
        plot.labels.push((points[i].0, points[i].1, name(who[i])));
    }
    if !left_out.is_empty() {
        plot.note = Some(format!("not shown: {}", left_out.join(", ")));
        if plot.note.as_ref().is_some_and(|n| n.len() > 130) {
            plot.note = Some(format!(
                "not shown: {} runs (failed or without the metric)",
                left_out.len()
            ));
        }
    }
    let _ = Marker::None;
    let fig = Sheet {
        title: format!(
            "{problem}: error against cost for every finished run; the Pareto front's runs are \
             labelled"
        ),
        size: (1200, 640),
        cols: 1,
        plots: vec![plot],
        side: Some((290, side)),
    };
    Ok(Made::Files(ctx.render(&fig, &format!("pareto-{problem}"))?))
}

/// `riemann-solvers`: GSPH i-IA van Leer with each Riemann solver (the preset group
/// `riemann` and the exact solver), error against wall time on Sod and KH, one line per
/// solver through its resolutions.
pub fn riemann_solvers(ctx: &Ctx) -> Result<Made> {
    let mut plots = Vec::new();
    let mut side: Vec<Entry> = Vec::new();
    let mut missing = Vec::new();
    for problem in ["sod", "kh"] {
        let (error, ylabel) = match measure(problem) {
            Ok(x) => x,
            Err(why) => {
                missing.push(why);
                continue;
            }
        };
        let runs: Vec<&Run> = ctx
            .runs
            .of(problem)
            .into_iter()
            .filter(|r| {
                let s = &r.rec.spec;
                r.ok()
                    && s.scheme == "gsph"
                    && s.gradient == "i-ia"
                    && s.limiter.as_deref() == Some("van-leer")
            })
            .collect();
        let mut lines: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
        for r in &runs {
            let Some(e) = error(r).filter(|&e| e > 0.0) else {
                continue;
            };
            let solver = r.rec.spec.riemann.clone().unwrap_or("exact".into());
            let at = (r.rec.wall_seconds, e);
            match lines.iter_mut().find(|l| l.0 == solver) {
                Some(l) => l.1.push(at),
                None => lines.push((solver, vec![at])),
            }
        }
        if lines.is_empty() {
            missing.push(format!("no finished GSPH i-IA van Leer {problem} run"));
            continue;
        }
        let all = || lines.iter().flat_map(|l| l.1.iter());
        let (Some(x), Some(y)) = (
            Axis::fit(all().map(|p| p.0), true, 0.12),
            Axis::fit(all().map(|p| p.1), true, 0.1),
        ) else {
            continue;
        };
        let title = format!("{problem}: GSPH i-IA van Leer by Riemann solver");
        let mut plot = Plot::new(title, x, y, "wall time (s, as recorded)", &ylabel);
        for (solver, mut pts) in lines {
            // through the resolutions in the order of their cost
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            let c = match solver.as_str() {
                "exact" => colour::limiter_colour("van-leer"),
                s => colour::riemann_colour(s),
            };
            let entry = Entry::line(solver.clone(), c, 2, false).with_marker(Marker::Square);
            if !side.iter().any(|e| e.label == solver) {
                side.push(entry.clone());
            }
            let last = *pts.last().expect("a line has a point");
            plot.labels.push((last.0, last.1, solver));
            plot.series.push(Series::new(entry, pts));
        }
        plots.push(plot);
    }
    if plots.is_empty() {
        return Ok(Made::skipped(missing.join("; ")));
    }
    let cols = plots.len();
    let fig = Sheet {
        title: "Riemann solvers of GSPH: error against cost (one point per resolution)".into(),
        size: (600 * cols as u32 + 200, 560),
        cols,
        plots,
        side: Some((170, side)),
    };
    Ok(Made::Files(ctx.render(&fig, "riemann-solvers")?))
}
