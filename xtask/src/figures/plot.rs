//! Line and scatter plots: panels of series in a grid, with legends in a corner of each
//! panel or in a column beside them.

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::canvas::{self, Axes, Axis, Entry, Figure, Raster};
use super::colour::Marker;

/// One curve or point set; its legend entry says how it is drawn.
pub struct Series {
    pub entry: Entry,
    pub points: Vec<(f64, f64)>,
    pub marker_size: i32,
    /// Leave it out of the legend (e.g. the particles behind a binned line).
    pub hidden: bool,
}

impl Series {
    pub fn new(entry: Entry, points: Vec<(f64, f64)>) -> Self {
        Self {
            entry,
            points,
            marker_size: 4,
            hidden: false,
        }
    }
}

/// One panel.
pub struct Plot {
    pub title: String,
    pub x: Axis,
    pub y: Axis,
    pub xlabel: String,
    pub ylabel: String,
    pub series: Vec<Series>,
    /// A legend box in the panel: across it (0 left .. 1 right), at the top (else bottom).
    pub legend: Option<(f64, bool)>,
    /// Text beside data points: (x, y, text).
    pub labels: Vec<(f64, f64, String)>,
    /// A line of text at the panel's bottom left.
    pub note: Option<String>,
}

impl Plot {
    pub fn new(title: impl Into<String>, x: Axis, y: Axis, xlabel: &str, ylabel: &str) -> Self {
        Self {
            title: title.into(),
            x,
            y,
            xlabel: xlabel.into(),
            ylabel: ylabel.into(),
            series: Vec::new(),
            legend: None,
            labels: Vec::new(),
            note: None,
        }
    }

    pub fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<()> {
        let mut axes = Axes::new(&self.title, self.x, self.y, &self.xlabel, &self.ylabel);
        axes.left = 70;
        let f = canvas::axes(area, &axes)?;
        for s in &self.series {
            let (w, dashed) = s.entry.line;
            if w > 0 {
                f.line(&s.points, s.entry.colour, w, dashed)?;
            }
            if s.entry.marker != Marker::None {
                f.markers(&s.points, s.entry.marker, s.marker_size, s.entry.colour)?;
            }
        }
        for (x, y, t) in &self.labels {
            f.text(*x, *y, (7, -9), t, 12.0)?;
        }
        if let Some(n) = &self.note {
            f.note(0.01, 0.98, n, 12.0, Pos::new(HPos::Left, VPos::Bottom))?;
        }
        if let Some((fx, top)) = self.legend {
            let entries: Vec<Entry> = self
                .series
                .iter()
                .filter(|s| !s.hidden)
                .map(|s| s.entry.clone())
                .collect();
            f.legend(&entries, fx, top, 13.0)?;
        }
        Ok(())
    }
}

/// Panels in a grid under a title, optionally with a legend column on the right.
pub struct Sheet {
    pub title: String,
    pub size: (u32, u32),
    pub cols: usize,
    pub plots: Vec<Plot>,
    /// Width and entries of a legend column.
    pub side: Option<(u32, Vec<Entry>)>,
}

impl Figure for Sheet {
    fn size(&self) -> (u32, u32) {
        self.size
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        _: &mut Vec<Raster>,
    ) -> Result<()> {
        let body = canvas::titled(root, &self.title)?;
        let (plots, side) = match &self.side {
            Some((w, _)) => {
                let (a, b) = body.split_horizontally(body.dim_in_pixel().0 - w);
                (a, Some(b))
            }
            None => (body, None),
        };
        let cols = self.cols.max(1);
        let rows = self.plots.len().div_ceil(cols).max(1);
        for (p, area) in self.plots.iter().zip(canvas::panels(&plots, rows, cols)) {
            p.draw(&area)?;
        }
        if let (Some(area), Some((_, entries))) = (side, &self.side) {
            canvas::draw_entries(&area, (8, 30), entries, 13.0)?;
        }
        Ok(())
    }
}
