//! The 1D tubes: the 123 problem's internal energy for each gradient, and Sod's density with
//! the four GSPH limiters.

use anyhow::{Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::canvas::{self, Axes, Axis, Entry, Figure, Raster};
use super::colour::{self, Marker};
use super::data::{Run, Table};
use super::{Ctx, Made};

/// One method's particles in a profile panel.
pub struct Curve {
    pub label: String,
    pub colour: RGBColor,
    pub points: Vec<(f64, f64)>,
    /// Why there are no points (a failed run).
    pub note: Option<String>,
}

/// Particles of a 1D run at its end: (x, value of `column`) for x in [lo, hi].
fn tube_points(run: &Run, column: &str, lo: f64, hi: f64) -> Result<Vec<(f64, f64)>> {
    let (_, path) = run.final_snapshot().context("no final snapshot")?;
    let s = crate::snapshot_file::read::<1>(&path)?;
    let v = match column {
        "rho" => &s.rho,
        "u" => &s.u,
        "p" => &s.p,
        _ => anyhow::bail!("unknown column {column}"),
    };
    let mut pts: Vec<(f64, f64)> =
        s.x.iter()
            .zip(v)
            .map(|(x, &v)| (x[0], v))
            .filter(|p| p.0 >= lo && p.0 <= hi)
            .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(pts)
}

/// The curve of a run, or its failure.
pub fn curve(run: &Run, label: &str, colour: RGBColor, column: &str) -> Curve {
    let (points, note) = if let Some(t) = run.failed_at() {
        (Vec::new(), Some(format!("failed at t = {t:.3}")))
    } else {
        match tube_points(run, column, 0.0, 1.0) {
            Ok(p) => (p, None),
            Err(e) => (Vec::new(), Some(format!("unreadable: {e:#}"))),
        }
    };
    Curve {
        label: label.to_string(),
        colour,
        points,
        note,
    }
}

/// The exact profile of a run at its end: its exact/ file, else the problem's exact().
pub fn exact_profile(run: &Run, x: &str, column: &str) -> Option<Vec<(f64, f64)>> {
    let t = run.rec.spec.t_end;
    if let Some(path) = run.final_snapshot().and_then(|(_, p)| run.exact_for(&p))
        && let Ok(t) = Table::read(&path)
        && let Ok(p) = t.pairs(x, column)
    {
        return Some(p);
    }
    let p = problems::lookup(run.problem()).ok()?;
    let prof = problems::with_problem!(&p, p => p.exact(t, 2000))?;
    let col = prof.columns.iter().find(|c| c.0 == column)?;
    Some(prof.x.iter().copied().zip(col.1.iter().copied()).collect())
}

/// A profile panel: the exact solution as a black line, each method as small markers joined
/// by a thin line.
pub struct Panel {
    pub title: String,
    pub x: Axis,
    pub y: Axis,
    pub xlabel: String,
    pub ylabel: String,
    pub exact: Vec<(f64, f64)>,
    pub curves: Vec<Curve>,
    /// Legend: across the panel (0 left .. 1 right), at the top (else the bottom).
    pub legend: (f64, bool),
    /// A rectangle to outline (a zoom's extent): x0, x1, y0, y1.
    pub outline: Option<(f64, f64, f64, f64)>,
}

impl Panel {
    pub fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<()> {
        let f = canvas::axes(
            area,
            &Axes::new(&self.title, self.x, self.y, &self.xlabel, &self.ylabel),
        )?;
        for c in &self.curves {
            f.line(&c.points, colour::pale(c.colour, 0.5), 1, false)?;
            f.markers(&c.points, Marker::Dot, 4, c.colour)?;
        }
        f.line(&self.exact, colour::BLACK, 2, false)?;
        if let Some((x0, x1, y0, y1)) = self.outline {
            f.line(
                &[(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)],
                colour::GREY,
                1,
                true,
            )?;
        }
        let mut entries = vec![Entry::line("exact", colour::BLACK, 2, false)];
        for c in &self.curves {
            let label = match &c.note {
                Some(n) => format!("{}: {n}", c.label),
                None => c.label.clone(),
            };
            entries.push(Entry::marker(label, c.colour, Marker::Dot));
        }
        f.legend(&entries, self.legend.0, self.legend.1, 13.0)
    }
}

/// Panels side by side under a title.
pub struct Panels {
    pub title: String,
    pub size: (u32, u32),
    pub panels: Vec<Panel>,
}

impl Figure for Panels {
    fn size(&self) -> (u32, u32) {
        self.size
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        _: &mut Vec<Raster>,
    ) -> Result<()> {
        let body = canvas::titled(root, &self.title)?;
        for (p, area) in self
            .panels
            .iter()
            .zip(canvas::panels(&body, 1, self.panels.len()))
        {
            p.draw(&area)?;
        }
        Ok(())
    }
}

/// The largest n at which any of `labels` ran `problem`.
fn common_n<'a>(ctx: &'a Ctx, problem: &str, labels: &[String]) -> Option<(usize, Vec<&'a Run>)> {
    let runs: Vec<&Run> = ctx
        .runs
        .of(problem)
        .into_iter()
        .filter(|r| labels.contains(&r.label))
        .collect();
    let n = runs.iter().map(|r| r.n()).max()?;
    Some((n, runs.into_iter().filter(|r| r.n() == n).collect()))
}

pub fn shocktube_123(ctx: &Ctx) -> Result<Made> {
    let schemes = [("ssph", "SSPH"), ("gsph", "GSPH, van Leer")];
    let label = |s: &str, g: &str| {
        if s == "gsph" {
            format!("gsph-{g}-van-leer")
        } else {
            format!("{s}-{g}")
        }
    };
    let gradients = ["std", "j-ia", "i-ia"];
    let labels: Vec<String> = schemes
        .iter()
        .flat_map(|(s, _)| gradients.map(|g| label(s, g)))
        .collect();
    let Some((n, runs)) = common_n(ctx, "123", &labels) else {
        return Ok(Made::skipped(
            "no runs for 123 with ssph or gsph-van-leer (std, j-ia, i-ia)",
        ));
    };
    let exact = runs
        .iter()
        .find_map(|r| exact_profile(r, "x", "u"))
        .context("no exact profile for 123")?;
    let emax = exact.iter().map(|p| p.1).fold(0.0, f64::max);
    let mut panels = Vec::new();
    for (s, title) in schemes {
        let curves: Vec<Curve> = gradients
            .iter()
            .filter_map(|g| {
                let l = label(s, g);
                let run = runs.iter().find(|r| r.label == l)?;
                Some(curve(run, &l, colour::gradient_colour(g), "u"))
            })
            .collect();
        let dmax = curves
            .iter()
            .flat_map(|c| c.points.iter().map(|p| p.1))
            .fold(0.0, f64::max);
        panels.push(Panel {
            title: title.to_string(),
            x: Axis::lin(0.0, 1.0),
            y: Axis::lin(0.0, 1.08 * emax.max(dmax.min(2.0 * emax))),
            xlabel: "x (code units)".into(),
            ylabel: "u, specific internal energy (code units)".into(),
            exact: exact.clone(),
            curves,
            legend: (0.5, true),
            outline: None,
        });
    }
    let fig = Panels {
        title: format!(
            "123 problem (Einfeldt et al. 1991) at t = 0.15, n = {n}: internal energy against \
             the exact solution"
        ),
        size: (1100, 560),
        panels,
    };
    Ok(Made::Files(ctx.render(&fig, "shocktube-123")?))
}

pub fn sod_limiters(ctx: &Ctx) -> Result<Made> {
    let limiters = ["minmod", "van-albada", "van-leer", "superbee"];
    let labels: Vec<String> = limiters.iter().map(|l| format!("gsph-i-ia-{l}")).collect();
    let Some((n, runs)) = common_n(ctx, "sod", &labels) else {
        return Ok(Made::skipped(
            "no runs for sod with gsph-i-ia and a limiter",
        ));
    };
    let exact = runs
        .iter()
        .find_map(|r| exact_profile(r, "x", "rho"))
        .context("no exact profile for sod")?;
    let curves = || -> Vec<Curve> {
        limiters
            .iter()
            .zip(&labels)
            .filter_map(|(l, label)| {
                let run = runs.iter().find(|r| r.label == *label)?;
                Some(curve(run, label, colour::limiter_colour(l), "rho"))
            })
            .collect()
    };
    // the contact (x = 0.685) and the shock (x = 0.850) at t = 0.2
    let zoom = (0.63, 0.91, 0.08, 0.48);
    let full = Panel {
        title: "density".into(),
        x: Axis::lin(0.0, 1.0),
        y: Axis::lin(0.0, 1.1),
        xlabel: "x (code units)".into(),
        ylabel: "rho (code units)".into(),
        exact: exact.clone(),
        curves: curves(),
        legend: (1.0, true),
        outline: Some(zoom),
    };
    let near = Panel {
        title: "zoom: contact and shock".into(),
        x: Axis::lin(zoom.0, zoom.1),
        y: Axis::lin(zoom.2, zoom.3),
        xlabel: "x (code units)".into(),
        ylabel: "rho (code units)".into(),
        exact,
        curves: curves(),
        legend: (1.0, true),
        outline: None,
    };
    let fig = Panels {
        title: format!(
            "Sod shock tube at t = 0.2, n = {n}: GSPH with i-IA and the four MUSCL limiters"
        ),
        size: (1100, 560),
        panels: vec![full, near],
    };
    Ok(Made::Files(ctx.render(&fig, "sod-limiters")?))
}
