//! Quantities over time: the KH mode amplitude and the blob's cloud mass fraction, with the
//! committed mesh references (`reference/mesh/`).

use anyhow::Result;
use hydro::math;
use plotters::style::RGBColor;
use std::path::PathBuf;

use super::canvas::{Axis, Entry};
use super::colour::{self, Marker};
use super::data::Run;
use super::plot::{Plot, Series, Sheet};
use super::{Ctx, Made};
use crate::record::{self, workspace_root};

/// The committed mesh records of a problem, by n: `reference/mesh/<problem>-fvm-n<N>.json`.
fn mesh_references(problem: &str) -> Vec<(usize, PathBuf, Option<Run>)> {
    let dir = workspace_root().join("reference/mesh");
    let prefix = format!("{problem}-fvm-n");
    let mut v: Vec<(usize, PathBuf, Option<Run>)> = std::fs::read_dir(&dir)
        .into_iter()
        .flatten()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter_map(|p| {
            let name = p.file_name()?.to_str()?.to_string();
            let n = name
                .strip_prefix(&prefix)?
                .strip_suffix(".json")?
                .parse()
                .ok()?;
            let run = record::read_record(&p)
                .ok()
                .map(|rec| Run::from_record(dir.clone(), rec));
            Some((n, p, run))
        })
        .collect();
    v.sort_by_key(|x| x.0);
    v
}

/// The k-th run's colour among time series: distinct per run; the matrix's own mesh grey.
fn look(k: usize, run: &Run) -> RGBColor {
    if run.mesh() {
        colour::GREY
    } else {
        colour::categorical(k)
    }
}

/// The legend entries of a plot's shown series.
fn entries(p: &Plot) -> Vec<Entry> {
    p.series
        .iter()
        .filter(|s| !s.hidden)
        .map(|s| s.entry.clone())
        .collect()
}

pub fn kh_mode(ctx: &Ctx) -> Result<Made> {
    let runs = ctx.runs.of("kh");
    if runs.is_empty() {
        return Ok(Made::skipped("no runs for kh"));
    }
    let mut plot = Plot::new(
        "",
        Axis::lin(0.0, 1.0),
        Axis::log(1e-3, 1.0),
        "t (code units; tau_KH = 1.061)",
        "mode amplitude M (code units of velocity)",
    );
    let mut all: Vec<f64> = Vec::new();
    let mut t_max: f64 = 0.0;
    let mut omega = None;
    let mut notes = Vec::new();
    let references = mesh_references("kh");
    // the growth rate fitted over the linear phase, against the finest mesh's (the matrix's
    // own mesh runs or the committed references, whichever is finer)
    let finest = runs
        .iter()
        .filter(|r| r.mesh())
        .map(|r| (r.n(), r.metric("growth_rate")))
        .chain(
            references
                .iter()
                .filter_map(|(n, _, r)| r.as_ref().map(|r| (*n, r.metric("growth_rate")))),
        )
        .filter_map(|(n, g)| g.map(|g| (n, g)))
        .max_by_key(|x| x.0);
    let rate = |run: &Run| -> String {
        match (run.metric("growth_rate"), finest) {
            (Some(g), Some((n, g0))) if !(run.mesh() && run.n() == n) => {
                format!(", rate {g:.2} ({:.2} x {n}^2)", g / g0)
            }
            (Some(g), _) => format!(", rate {g:.2}"),
            _ => String::new(),
        }
    };
    for (k, run) in runs.iter().enumerate() {
        let c = look(k, run);
        let pts: Vec<(f64, f64)> = run
            .series("mode_amplitude")
            .unwrap_or(&[])
            .iter()
            .copied()
            .filter(|p| p.1 > 0.0 && p.1.is_finite())
            .collect();
        if pts.is_empty() {
            notes.push(format!("{}: no mode amplitude series", run.name()));
            continue;
        }
        omega = omega.or(run.metric("omega_linear"));
        all.extend(pts.iter().map(|p| p.1));
        t_max = t_max.max(run.rec.spec.t_end);
        let mut label = run.name() + &rate(run);
        if let Some(t) = run.failed_at() {
            label += &format!(": failed at t = {t:.2}");
        }
        let mut s = Series::new(Entry::line(label, c, 2, run.mesh()), pts.clone());
        if run.failed_at().is_some() {
            s.entry.marker = Marker::Cross;
        }
        plot.series.push(s);
        if run.failed_at().is_some() {
            let mut end = Series::new(
                Entry::marker("", c, Marker::Cross),
                vec![*pts.last().unwrap()],
            );
            end.hidden = true;
            end.marker_size = 6;
            plot.series.push(end);
        }
    }
    let mut anchor = None;
    let mut through_note = None;
    for (n, path, run) in references {
        let Some(run) = run else {
            notes.push(format!("{} is not a readable record", path.display()));
            continue;
        };
        let pts: Vec<(f64, f64)> = run
            .series("mode_amplitude")
            .unwrap_or(&[])
            .iter()
            .copied()
            .filter(|p| p.1 > 0.0)
            .collect();
        omega = omega.or(run.metric("omega_linear"));
        let t0 = run.metric("growth_fit_t0").unwrap_or(0.12);
        if anchor.is_none() {
            anchor = pts
                .iter()
                .min_by(|a, b| (a.0 - t0).abs().total_cmp(&(b.0 - t0).abs()))
                .map(|&p| (p, n));
        }
        all.extend(pts.iter().map(|p| p.1));
        t_max = t_max.max(run.rec.spec.t_end);
        plot.series.push(Series::new(
            Entry::line(
                format!("fvm {n}^2 mesh (reference/mesh){}", rate(&run)),
                colour::BLACK,
                3,
                false,
            ),
            pts,
        ));
    }
    let Some(y) = Axis::fit(all.iter().copied(), true, 0.05) else {
        return Ok(Made::skipped("no mode amplitude series in the kh runs"));
    };
    plot.y = y;
    plot.x = Axis::lin(0.0, t_max.max(0.1));
    if let Some(omega) = omega {
        // linear theory through the reference (else the first run) where its fit starts
        let ((t0, a0), through) = match anchor {
            Some((p, n)) => (p, format!("the {n}^2 mesh")),
            None => {
                let s = plot
                    .series
                    .first()
                    .map(|s| s.points.clone())
                    .unwrap_or_default();
                let p = s
                    .iter()
                    .copied()
                    .min_by(|a, b| (a.0 - 0.12).abs().total_cmp(&(b.0 - 0.12).abs()))
                    .unwrap_or((0.0, 1e-2));
                (p, "the first run".into())
            }
        };
        let pts: Vec<(f64, f64)> = (0..=200)
            .map(|k| {
                let t = t_max * k as f64 / 200.0;
                (t, a0 * math::exp(omega * (t - t0)))
            })
            .filter(|p| p.1 <= 10.0 * y.hi)
            .collect();
        plot.series.push(Series::new(
            Entry::line(
                format!("linear theory exp(omega t), omega = {omega:.3}"),
                RGBColor(200, 0, 0),
                2,
                true,
            ),
            pts,
        ));
        through_note = Some(format!("    (through {through} at t = {t0:.2})"));
    }
    if !notes.is_empty() {
        plot.note = Some(notes.join("; "));
    }
    let mut side = entries(&plot);
    if let Some(t) = through_note {
        side.push(Entry::line(t, colour::BLACK, 0, false));
    }
    let fig = Sheet {
        title: "Kelvin-Helmholtz instability: amplitude of the seeded mode (McNally et al. 2012); \
                rate: the fitted linear-phase growth rate, against the finest mesh's"
            .into(),
        size: (1400, 620),
        cols: 1,
        plots: vec![plot],
        side: Some((520, side)),
    };
    Ok(Made::Files(ctx.render(&fig, "kh-mode")?))
}

pub fn blob_fraction(ctx: &Ctx) -> Result<Made> {
    let runs = ctx.runs.of("blob");
    let refs = mesh_references("blob");
    if runs.is_empty() {
        return Ok(Made::skipped("no runs for blob"));
    }
    let default_tau = problems::blob::Blob::default().tau_kh();
    let mut plot = Plot::new(
        "",
        Axis::lin(0.0, 4.0),
        Axis::lin(0.0, 1.05),
        "t / tau_KH",
        "cloud mass fraction (rho > 0.64 rho_cl, T < 0.9 T_w)",
    );
    let mut t_max: f64 = 0.0;
    for (k, run) in runs.iter().enumerate() {
        let c = look(k, run);
        let tau = run.metric("tau_kh").unwrap_or(default_tau);
        let pts = fraction_points(run, tau);
        t_max = t_max.max(run.rec.spec.t_end / tau);
        let mut label = run.name();
        if let Some(t) = run.failed_at() {
            label += &format!(": failed at t / tau_KH = {:.2}", t / tau);
        }
        let last = pts.last().copied();
        plot.series
            .push(Series::new(Entry::line(label, c, 2, run.mesh()), pts));
        if let (Some(p), true) = (last, run.failed_at().is_some()) {
            let mut end = Series::new(Entry::marker("", c, Marker::Cross), vec![p]);
            end.hidden = true;
            end.marker_size = 7;
            plot.series.push(end);
        }
    }
    for (k, (n, path, run)) in refs.iter().enumerate() {
        let Some(run) = run else {
            plot.note = Some(format!("{} is not a readable record", path.display()));
            continue;
        };
        let tau = run.metric("tau_kh").unwrap_or(default_tau);
        let pts = fraction_points(run, tau);
        t_max = t_max.max(run.rec.spec.t_end / tau);
        let cells = format!("{} x {} x {}", 10 * n, 10 * n, 30 * n);
        plot.series.push(Series::new(
            Entry::line(
                format!("fvm n={n} mesh, {cells} (reference/mesh)"),
                colour::BLACK,
                3,
                k % 2 == 1,
            ),
            pts,
        ));
    }
    plot.x = Axis::lin(0.0, t_max.max(0.5));
    // an SPH cloud's summation density can first rise above the start's: keep it in view
    let top = plot
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .fold(1.0, f64::max);
    plot.y = Axis::lin(0.0, 1.05 * top);
    let side = entries(&plot);
    let fig = Sheet {
        title: "Blob test (Agertz et al. 2007): cloud mass fraction against time".into(),
        size: (1200, 600),
        cols: 1,
        plots: vec![plot],
        side: Some((400, side)),
    };
    Ok(Made::Files(ctx.render(&fig, "blob-fraction")?))
}

/// A blob run's cloud mass fraction against t / tau_KH (finite samples only).
fn fraction_points(run: &Run, tau: f64) -> Vec<(f64, f64)> {
    run.series("cloud_fraction")
        .unwrap_or(&[])
        .iter()
        .map(|&(t, f)| (t / tau, f))
        .filter(|p| p.1.is_finite())
        .collect()
}
