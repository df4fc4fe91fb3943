//! The Gresho vortex's v_phi(r), and convergence of the L1 norms with resolution.

use anyhow::{Context, Result};
use std::collections::BTreeSet;

use super::canvas::{Axis, Entry};
use super::colour;
use super::data::Run;
use super::field::binned_means;
use super::plot::{Plot, Series, Sheet};
use super::tubes::exact_profile;
use super::{Ctx, Made};

/// The binned mean v_phi(r) of a Gresho run at its end: 50 bins on [0, 0.5) about the box
/// centre, as the l1_vphi metric bins.
fn vphi_profile(run: &Run) -> Result<Vec<(f64, f64)>> {
    let (_, path) = run.final_snapshot().context("no final snapshot")?;
    let s = crate::snapshot_file::read::<2>(&path)?;
    let (mut r, mut v) = (Vec::with_capacity(s.len()), Vec::with_capacity(s.len()));
    for (x, u) in s.x.iter().zip(&s.v) {
        let rr = (x[0] * x[0] + x[1] * x[1]).sqrt();
        if rr > 0.0 {
            r.push(rr);
            v.push((x[0] * u[1] - x[1] * u[0]) / rr);
        }
    }
    Ok(binned_means(&r, &v, 0.0, 0.5, problems::gresho::BINS))
}

pub fn gresho_vphi(ctx: &Ctx) -> Result<Made> {
    let runs = ctx.runs.of("gresho");
    let Some(n) = runs.iter().filter(|r| !r.mesh()).map(|r| r.n()).max() else {
        return Ok(Made::skipped("no particle runs for gresho"));
    };
    let at_n: Vec<&Run> = runs.iter().copied().filter(|r| r.n() == n).collect();
    let exact = at_n
        .iter()
        .find_map(|r| exact_profile(r, "r", "vphi"))
        .unwrap_or_else(|| {
            (0..=500)
                .map(|k| {
                    let r = k as f64 / 1000.0;
                    (r, problems::gresho::Gresho::vphi(r))
                })
                .collect()
        });
    let mesh = at_n.iter().find(|r| r.mesh());
    let groups: [(&str, Vec<(String, plotters::style::RGBColor)>); 4] = [
        (
            "SSPH",
            ["std", "j-ia", "i-ia"]
                .map(|g| (format!("ssph-{g}"), colour::gradient_colour(g)))
                .to_vec(),
        ),
        (
            "DISPH",
            ["std", "j-ia", "i-ia"]
                .map(|g| (format!("disph-{g}"), colour::gradient_colour(g)))
                .to_vec(),
        ),
        (
            "GSPH, van Leer",
            ["std", "j-ia", "i-ia"]
                .map(|g| (format!("gsph-{g}-van-leer"), colour::gradient_colour(g)))
                .to_vec(),
        ),
        (
            "GSPH with i-IA: limiters",
            ["minmod", "van-albada", "van-leer", "superbee"]
                .map(|l| (format!("gsph-i-ia-{l}"), colour::limiter_colour(l)))
                .to_vec(),
        ),
    ];
    let mut plots = Vec::new();
    for (title, members) in groups {
        let mut p = Plot::new(
            title,
            Axis::lin(0.0, 0.5),
            Axis::lin(-0.02, 1.1),
            "r (code units)",
            "v_phi, binned mean (code units)",
        );
        p.series.push(Series::new(
            Entry::line("exact", colour::BLACK, 2, false),
            exact.clone(),
        ));
        if let Some(Ok(pts)) = mesh.map(|m| vphi_profile(m)) {
            p.series.push(Series::new(
                Entry::line(format!("fvm (mesh {n}^2)"), colour::GREY, 2, true),
                pts,
            ));
        }
        let mut any = false;
        for (label, c) in members {
            let Some(run) = at_n.iter().find(|r| r.label == label) else {
                continue;
            };
            any = true;
            match (run.failed_at(), vphi_profile(run)) {
                (Some(t), _) => p.series.push(Series::new(
                    Entry::line(format!("{label}: failed at t = {t:.3}"), c, 2, false),
                    Vec::new(),
                )),
                (None, Ok(pts)) => p
                    .series
                    .push(Series::new(Entry::line(label, c, 2, false), pts)),
                (None, Err(e)) => p.series.push(Series::new(
                    Entry::line(format!("{label}: unreadable ({e})"), c, 2, false),
                    Vec::new(),
                )),
            }
        }
        if any {
            p.legend = Some((1.0, true));
            plots.push(p);
        }
    }
    if plots.is_empty() {
        return Ok(Made::skipped("no gresho runs of the plotted combinations"));
    }
    let cols = if plots.len() > 1 { 2 } else { 1 };
    let rows = plots.len().div_ceil(cols) as u32;
    let fig = Sheet {
        title: format!(
            "Gresho-Chan vortex at t = 1, {n}^2 particles: azimuthal velocity in 50 radial bins"
        ),
        size: (560 * cols as u32, 40 + 420 * rows),
        cols,
        plots,
        side: None,
    };
    Ok(Made::Files(ctx.render(&fig, "gresho-vphi")?))
}

pub fn convergence(ctx: &Ctx, problem: &str) -> Result<Made> {
    let p = problems::lookup(problem)?;
    let metrics = p.convergence_metrics();
    let runs = ctx.runs.of(problem);
    let ns: BTreeSet<usize> = runs.iter().map(|r| r.n()).collect();
    if runs.is_empty() {
        return Ok(Made::skipped(format!("no runs for {problem}")));
    }
    if ns.len() < 2 {
        return Ok(Made::skipped(format!(
            "runs for {problem} at one resolution only (n = {}): convergence needs two or more",
            ns.iter()
                .map(|n| n.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    let mut labels: Vec<String> = Vec::new();
    for r in &runs {
        if !labels.contains(&r.label) {
            labels.push(r.label.clone());
        }
    }
    let mut plots = Vec::new();
    let mut side: Vec<Entry> = Vec::new();
    for (k, metric) in metrics.iter().enumerate() {
        let mut all = Vec::new();
        let mut series = Vec::new();
        for label in &labels {
            let pts: Vec<(f64, f64)> = runs
                .iter()
                .filter(|r| r.label == *label && r.ok())
                .filter_map(|r| Some((r.n() as f64, r.metric(metric).filter(|v| *v > 0.0)?)))
                .collect();
            let failed: Vec<String> = runs
                .iter()
                .filter(|r| r.label == *label && !r.ok())
                .map(|r| format!("n={} failed", r.n()))
                .collect();
            all.extend(pts.iter().copied());
            let (c, m) = colour::method_look(label);
            let slope = crate::converge::fit(&pts);
            let mut text = match slope {
                Some((s, Some(se))) => format!("{label}: {s:.2} +- {se:.2}"),
                Some((s, None)) => format!("{label}: {s:.2}"),
                None => format!("{label}: -"),
            };
            if !failed.is_empty() {
                text += &format!(" ({})", failed.join(", "));
            }
            let dashed = label == "fvm";
            let entry = Entry::line(text, c, 2, dashed).with_marker(m);
            if k == 0 {
                side.push(entry.clone());
            }
            series.push(Series::new(entry, pts));
        }
        let (Some(x), Some(y)) = (
            Axis::fit(ns.iter().map(|&n| n as f64), true, 0.08),
            Axis::fit(all.iter().map(|p| p.1), true, 0.08),
        ) else {
            continue;
        };
        let mut plot = Plot::new(
            metric.to_string(),
            x,
            y,
            "N_1D = n (particles, or cells, per unit length)",
            &format!("{metric} (code units)"),
        );
        plot.series = series;
        plots.push(plot);
    }
    if plots.is_empty() {
        return Ok(Made::skipped(format!(
            "no finite positive L1 norms for {problem}"
        )));
    }
    let cols = plots.len();
    let fig = Sheet {
        title: format!(
            "Convergence, {problem}: L1 against N_1D; legend: slope s of L1 ~ N^s (+- s.e.)"
        ),
        size: (400 * cols as u32 + 360, 560),
        cols,
        plots,
        side: Some((360, side)),
    };
    Ok(Made::Files(
        ctx.render(&fig, &format!("convergence-{problem}"))?,
    ))
}
