//! Density maps: the hydrostatic square and Kelvin-Helmholtz (2D, kernel-interpolated onto
//! pixels) and density slices of the blob (the 3D kernel in the plane through the cloud's
//! axis). Mesh runs are painted cell by cell.

use anyhow::{Context, Result};
use hydro::math;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::canvas::{self, Axes, Axis, Figure, Raster};
use super::colour;
use super::data::Run;
use super::field::{self, Grid, Particles2, Plane};
use super::{Ctx, Made};
use sph::KernelKind;

/// One map panel.
pub struct MapPanel {
    pub title: String,
    /// Values in the colour bar's quantity; NaN for no data (drawn grey).
    pub grid: Grid,
    /// A line over the map (e.g. why it is empty).
    pub note: Option<String>,
}

/// Maps in a grid with one shared colour bar.
pub struct Maps {
    pub title: String,
    pub size: (u32, u32),
    pub cols: usize,
    pub panels: Vec<MapPanel>,
    pub xlabel: String,
    pub ylabel: String,
    /// Colour bar range and quantity.
    pub bar: (f64, f64, String),
}

const BAR: u32 = 120;
const LEFT: u32 = 56;
const BOTTOM: u32 = 42;
const TEXT: f64 = 13.0;

impl Figure for Maps {
    fn size(&self) -> (u32, u32) {
        self.size
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        rasters: &mut Vec<Raster>,
    ) -> Result<()> {
        let body = canvas::titled(root, &self.title)?;
        let (maps, bar) = body.split_horizontally(body.dim_in_pixel().0 - BAR);
        let cols = self.cols.max(1);
        let rows = self.panels.len().div_ceil(cols).max(1);
        let (lo, hi, label) = &self.bar;
        let span = (hi - lo).max(1e-300);
        for (p, cell) in self.panels.iter().zip(canvas::panels(&maps, rows, cols)) {
            // keep the data's aspect: shrink the cell so that the plotting area (what is left
            // after plotters' margins of 6 + 14, the caption and the label areas) fits it
            let aspect = (p.grid.x.1 - p.grid.x.0) / (p.grid.y.1 - p.grid.y.0);
            let (cw, ch) = cell.dim_in_pixel();
            let caption = 22;
            let avail_w = f64::from(cw) - f64::from(LEFT) - 20.0;
            let avail_h = f64::from(ch) - f64::from(BOTTOM) - 12.0 - f64::from(caption);
            let (w, h) = if avail_w / avail_h > aspect {
                (avail_h * aspect, avail_h)
            } else {
                (avail_w, avail_w / aspect)
            };
            let extra_w = ((avail_w - w).max(0.0) / 2.0) as u32;
            let extra_h = ((avail_h - h).max(0.0) / 2.0) as u32;
            let area = cell.margin(extra_h, extra_h, extra_w, extra_w);
            let mut a = Axes::new(
                &p.title,
                Axis::lin(p.grid.x.0, p.grid.x.1),
                Axis::lin(p.grid.y.0, p.grid.y.1),
                &self.xlabel,
                &self.ylabel,
            );
            a.grid = false;
            a.left = LEFT;
            a.bottom = BOTTOM;
            a.text = TEXT;
            let f = canvas::axes(&area, &a)?;
            if p.grid.range().is_some() {
                rasters.push(Raster::of(&f, &p.grid, |v| {
                    if v.is_finite() {
                        colour::viridis((v - lo) / span)
                    } else {
                        colour::NO_DATA
                    }
                }));
            } else {
                // nothing to map: a grey panel (drawn now, so the note stays on top)
                f.fill(colour::NO_DATA)?;
            }
            if let Some(n) = &p.note {
                f.note(0.5, 0.5, n, 13.0, Pos::new(HPos::Center, VPos::Center))?;
            }
        }
        let (_, bh) = bar.dim_in_pixel();
        let bar = bar.margin(bh / 8, bh / 8, 10, 0);
        canvas::colour_bar(&bar, *lo, *hi, label, rasters)
    }
}

fn kernel(run: &Run) -> KernelKind {
    run.rec.spec.kernel.parse().unwrap_or(KernelKind::Quintic)
}

/// The density of a 2D snapshot on a grid over `extent` (periodic box of that size).
fn density_2d(
    run: &Run,
    path: &std::path::Path,
    nx: usize,
    ny: usize,
    extent: ((f64, f64), (f64, f64)),
) -> Result<Grid> {
    let s = crate::snapshot_file::read::<2>(path)?;
    let x: Vec<[f64; 2]> = s.x.iter().map(|v| [v[0], v[1]]).collect();
    let mut g = Grid::new(nx, ny, extent.0, extent.1);
    if run.mesh() {
        field::paint_cells(&mut g, &x, &s.h, &s.rho);
    } else {
        let p = Particles2 {
            x: &x,
            h: &s.h,
            weight: &s.m,
        };
        let period = [Some(extent.0.1 - extent.0.0), Some(extent.1.1 - extent.1.0)];
        field::interpolate_2d(&mut g, kernel(run), &p, period);
    }
    Ok(g)
}

/// The colour bar's range over every panel: from the `tail` quantile of all pixel values
/// to the 1 - `tail` one (0: the full range; a small tail keeps a few extreme pixels, such
/// as a near-empty wake in a 3D slice, from washing out the rest; values beyond it take the
/// end colours).
fn range(panels: &[MapPanel], tail: f64) -> (f64, f64) {
    let mut v: Vec<f64> = panels
        .iter()
        .flat_map(|p| p.grid.v.iter().copied())
        .filter(|v| v.is_finite())
        .collect();
    if v.is_empty() {
        return (0.0, 1.0);
    }
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    let (lo, hi) = (at(tail), at(1.0 - tail));
    if hi > lo {
        (lo, hi)
    } else {
        (lo - 0.5, lo + 0.5)
    }
}

/// Whether the plane at `at` cuts the cell of centre `c` and size `h`. A plane on a face
/// (the blob's x = 5 on an even mesh) belongs to the cell above it: the shift by a
/// millionth of a cell keeps the rounding of `c +- h/2` from leaving it in neither.
fn in_layer(c: f64, h: f64, at: f64) -> bool {
    let at = at + 1e-6 * h;
    c - 0.5 * h <= at && at < c + 0.5 * h
}

fn empty(nx: usize, ny: usize, x: (f64, f64), y: (f64, f64)) -> Grid {
    let mut g = Grid::new(nx, ny, x, y);
    g.map(|_| f64::NAN);
    g
}

pub fn square_maps(ctx: &Ctx) -> Result<Made> {
    let runs = ctx.runs.of("square");
    let Some(n) = runs.iter().filter(|r| !r.mesh()).map(|r| r.n()).max() else {
        return Ok(Made::skipped("no particle runs for square"));
    };
    let extent = ((-0.5, 0.5), (-0.5, 0.5));
    let mut panels = Vec::new();
    for run in runs.iter().filter(|r| r.n() == n) {
        let title = run.label.clone();
        let panel = if let Some(t) = run.failed_at() {
            MapPanel {
                title,
                grid: empty(8, 8, extent.0, extent.1),
                note: Some(format!("failed at t = {t:.3}")),
            }
        } else if let Some((_, path)) = run.final_snapshot() {
            MapPanel {
                title,
                grid: density_2d(run, &path, 300, 300, extent)
                    .with_context(|| run.dir.display().to_string())?,
                note: None,
            }
        } else {
            continue;
        };
        panels.push(panel);
    }
    if panels.is_empty() {
        return Ok(Made::skipped("no finished square runs"));
    }
    let cols = match panels.len() {
        1..=3 => panels.len(),
        4 => 2,
        5 | 6 | 9 => 3,
        _ => 4,
    };
    let rows = panels.len().div_ceil(cols) as u32;
    let (lo, hi) = range(&panels, 0.0);
    let fig = Maps {
        title: format!(
            "Hydrostatic square (Saitoh & Makino 2013) at t = 2, n = {n}: density, SPH \
             interpolant of the particles"
        ),
        size: (BAR + 330 * cols as u32, 40 + 340 * rows),
        cols,
        panels,
        xlabel: "x (code units)".into(),
        ylabel: "y (code units)".into(),
        bar: (lo, hi, "rho (code units)".into()),
    };
    Ok(Made::Files(ctx.render(&fig, "square-maps")?))
}

pub fn kh_maps(ctx: &Ctx) -> Result<Made> {
    let runs = ctx.runs.of("kh");
    if runs.is_empty() {
        return Ok(Made::skipped("no runs for kh"));
    }
    let tau = problems::kelvin_helmholtz::KelvinHelmholtz::default().tau();
    let extent = ((0.0, 1.0), (0.0, 1.0));
    // per run at its largest n: the outputs nearest 1 and 2 tau_KH, else its last two
    let mut chosen: Vec<&Run> = Vec::new();
    for r in &runs {
        if !chosen.iter().any(|c| c.label == r.label)
            && let Some(best) = ctx.runs.best("kh", &r.label)
        {
            chosen.push(best);
        }
    }
    let mut panels = Vec::new();
    for run in &chosen {
        let snaps = run.snapshots();
        let mut picks: Vec<(f64, std::path::PathBuf)> = [tau, 2.0 * tau]
            .iter()
            .filter_map(|&t| run.snapshot_near(t, 0.06))
            .collect();
        picks.dedup_by(|a, b| a.1 == b.1);
        if picks.len() < 2 {
            picks = snaps.iter().rev().take(2).rev().cloned().collect();
        }
        for (t, path) in picks {
            let grid = density_2d(run, &path, 300, 300, extent)
                .with_context(|| path.display().to_string())?;
            let mut title = format!(
                "{} n={}, t = {t:.2} ({:.1} tau_KH)",
                run.label,
                run.n(),
                t / tau
            );
            if let Some(f) = run.failed_at() {
                title += &format!(", failed at {f:.2}");
            }
            panels.push(MapPanel {
                title,
                grid,
                note: None,
            });
        }
    }
    if panels.is_empty() {
        return Ok(Made::skipped("no kh snapshots"));
    }
    let cols = if panels.len() >= 4 { 4 } else { panels.len() };
    let rows = panels.len().div_ceil(cols) as u32;
    let (lo, hi) = range(&panels, 0.0);
    let fig = Maps {
        title: "Kelvin-Helmholtz instability: density near 1 and 2 tau_KH (SPH interpolant; mesh \
                cells as they are)"
            .into(),
        size: (BAR + 330 * cols as u32, 40 + 340 * rows),
        cols,
        panels,
        xlabel: "x (code units)".into(),
        ylabel: "y (code units)".into(),
        bar: (lo, hi, "rho (code units)".into()),
    };
    Ok(Made::Files(ctx.render(&fig, "kh-maps")?))
}

pub fn blob_slices(ctx: &Ctx) -> Result<Made> {
    let runs = ctx.runs.of("blob");
    if runs.is_empty() {
        return Ok(Made::skipped("no runs for blob"));
    }
    let blob = problems::blob::Blob::default();
    let centre = blob.centre();
    let size = blob.size();
    // the plane x = x_cloud, which holds the wind axis; z across, y up, cropped about the
    // cloud's path
    let zr = (centre[2] - 3.0, centre[2] + 12.0);
    let yr = (centre[1] - 2.5, centre[1] + 2.5);
    let (nx, ny) = (450, 150);
    let plane = Plane {
        normal: 0,
        at: centre[0],
        axes: (2, 1),
    };
    let targets = [0.5, 1.0, 2.0];
    let mut chosen: Vec<&Run> = Vec::new();
    for r in &runs {
        if !chosen.iter().any(|c| c.label == r.label)
            && let Some(best) = ctx.runs.best("blob", &r.label)
        {
            chosen.push(best);
        }
    }
    let mut panels = Vec::new();
    for run in &chosen {
        let tau = run.metric("tau_kh").unwrap_or(blob.tau_kh());
        for &k in &targets {
            let title = format!("{} n={}, t = {k} tau_KH", run.label, run.n());
            let Some((t, path)) = run.snapshot_near(k * tau, 0.05 * tau) else {
                let why = match run.failed_at() {
                    Some(f) if f < k * tau => format!("failed at t = {:.2} tau_KH", f / tau),
                    _ => "no snapshot at this time".into(),
                };
                panels.push(MapPanel {
                    title,
                    grid: empty(8, 8, zr, yr),
                    note: Some(why),
                });
                continue;
            };
            let s = crate::snapshot_file::read::<3>(&path)
                .with_context(|| path.display().to_string())?;
            let x: Vec<[f64; 3]> = s.x.iter().map(|v| [v[0], v[1], v[2]]).collect();
            let mut g = Grid::new(nx, ny, zr, yr);
            if run.mesh() {
                let (mut c2, mut h2, mut v2) = (Vec::new(), Vec::new(), Vec::new());
                for ((p, &h), &rho) in x.iter().zip(&s.h).zip(&s.rho) {
                    if in_layer(p[plane.normal], h, plane.at) {
                        c2.push([p[2], p[1]]);
                        h2.push(h);
                        v2.push(rho);
                    }
                }
                field::paint_cells(&mut g, &c2, &h2, &v2);
            } else {
                let period = [Some(size[0]), Some(size[1]), Some(size[2])];
                field::slice_3d(&mut g, kernel(run), &x, &s.h, &s.m, plane, period);
            }
            g.map(|v| if v > 0.0 { math::log10(v) } else { f64::NAN });
            let _ = t;
            panels.push(MapPanel {
                title,
                grid: g,
                note: None,
            });
        }
    }
    let (lo, hi) = range(&panels, 0.002);
    let cols = targets.len();
    let rows = panels.len().div_ceil(cols) as u32;
    let fig = Maps {
        title: format!(
            "Blob test: density in the plane x = {} through the cloud's axis (wind along +z; \
             SPH: the 3D kernel in the plane; colours span 0.2-99.8 % of the pixels)",
            centre[0]
        ),
        size: (BAR + 420 * cols as u32, 40 + 190 * rows),
        cols,
        panels,
        xlabel: "z (code units, R_cl = 1)".into(),
        ylabel: "y (code units)".into(),
        bar: (lo, hi, "log10 rho (code units)".into()),
    };
    Ok(Made::Files(ctx.render(&fig, "blob-slices")?))
}

#[cfg(test)]
mod tests {
    use super::in_layer;

    /// The blob's slice plane lies on a cell face of every even mesh (x = 5 in a box of 10):
    /// exactly one layer of cells must be painted, at every resolution the presets use, and
    /// so for a plane inside a cell.
    #[test]
    fn a_plane_on_a_face_cuts_one_layer() {
        for cells in [40, 50, 80, 100, 200] {
            let h = 10.0 / cells as f64;
            for at in [5.0, 5.0 + 0.3 * h, 0.0] {
                let hit: Vec<usize> = (0..cells)
                    .filter(|&k| in_layer((k as f64 + 0.5) * h, h, at))
                    .collect();
                assert_eq!(hit.len(), 1, "{cells} cells, plane at {at}: {hit:?}");
            }
        }
    }
}
