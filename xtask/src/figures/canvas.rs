//! Drawing: one figure is drawn twice, onto an in-memory bitmap (encoded as PNG here) and
//! onto an SVG string, with the bundled DejaVu Sans for every text (registered with
//! plotters' ab_glyph renderer, so no system font is read). Axes, ticks and text come from
//! plotters; data go through [`Frame`], which maps and clips them itself (plotters does not
//! clip) and knows log axes. Colour maps are [`Raster`]s: copied into the bitmap after
//! plotters has drawn, and embedded in the SVG as PNG images.

use anyhow::{Result, anyhow};
use hydro::math;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::{Path, PathBuf};

use super::colour::{self, Marker};
use super::field::Grid;
use super::png;
use crate::record::write_atomic;

/// The bundled font (DejaVu Sans; its licence is `xtask/assets/LICENSE-DejaVu.txt`).
const FONT_BYTES: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
pub const FAMILY: &str = "sans-serif";

/// Register the bundled font as plotters' sans-serif (once per process).
pub fn register_font() -> Result<()> {
    static DONE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        plotters::style::register_font(FAMILY, FontStyle::Normal, FONT_BYTES).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(anyhow!(
            "the bundled font DejaVuSans.ttf could not be loaded"
        ))
    }
}

/// plotters' errors as anyhow's.
pub trait Drawn<T> {
    fn drawn(self) -> Result<T>;
}

impl<T, E: std::fmt::Debug> Drawn<T> for std::result::Result<T, E> {
    fn drawn(self) -> Result<T> {
        self.map_err(|e| anyhow!("drawing failed: {e:?}"))
    }
}

pub fn font(size: f64) -> TextStyle<'static> {
    TextStyle::from((FAMILY, size).into_font()).color(&colour::BLACK)
}

/// A bitmap placed over a rectangle of the figure (absolute pixels, end exclusive); rows
/// top to bottom.
pub struct Raster {
    pub rect: (i32, i32, i32, i32),
    pub w: usize,
    pub h: usize,
    pub rgb: Vec<u8>,
}

impl Raster {
    /// A grid coloured by `paint`, for the rectangle of `frame`.
    pub fn of<DB: DrawingBackend>(
        frame: &Frame<DB>,
        grid: &Grid,
        paint: impl Fn(f64) -> [u8; 3],
    ) -> Self {
        let mut rgb = Vec::with_capacity(grid.nx * grid.ny * 3);
        for r in 0..grid.ny {
            let j = grid.ny - 1 - r;
            for i in 0..grid.nx {
                rgb.extend_from_slice(&paint(grid.v[j * grid.nx + i]));
            }
        }
        Self {
            rect: frame.rect(),
            w: grid.nx,
            h: grid.ny,
            rgb,
        }
    }

    /// Nearest-neighbour copy into an RGB buffer of `width` x `height`.
    fn blit(&self, buf: &mut [u8], width: usize, height: usize) {
        let (x0, y0, x1, y1) = self.rect;
        let (rw, rh) = ((x1 - x0).max(1) as f64, (y1 - y0).max(1) as f64);
        for py in y0.max(0)..y1.min(height as i32) {
            let sy = (((py - y0) as f64 + 0.5) / rh * self.h as f64) as usize;
            let sy = sy.min(self.h - 1);
            for px in x0.max(0)..x1.min(width as i32) {
                let sx = (((px - x0) as f64 + 0.5) / rw * self.w as f64) as usize;
                let s = (sy * self.w + sx.min(self.w - 1)) * 3;
                let d = (py as usize * width + px as usize) * 3;
                buf[d..d + 3].copy_from_slice(&self.rgb[s..s + 3]);
            }
        }
    }

    fn svg_image(&self) -> String {
        let (x0, y0, x1, y1) = self.rect;
        format!(
            "<image x=\"{x0}\" y=\"{y0}\" width=\"{}\" height=\"{}\" preserveAspectRatio=\"none\" \
             style=\"image-rendering:pixelated\" xlink:href=\"data:image/png;base64,{}\"/>\n",
            x1 - x0,
            y1 - y0,
            png::base64(&png::encode_rgb(self.w, self.h, &self.rgb))
        )
    }
}

/// A figure: its size and how to draw it (cheap: the data are read and interpolated before).
pub trait Figure {
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        rasters: &mut Vec<Raster>,
    ) -> Result<()>;
}

/// Lines of text in a strip under a figure (what the figure could not show: runs not yet
/// made, the machines its runs came from).
pub struct Footnoted<'a, F: Figure> {
    pub fig: &'a F,
    pub lines: &'a [String],
}

/// The height of one footnote line, in pixels.
const FOOT_LINE: u32 = 18;

impl<F: Figure> Figure for Footnoted<'_, F> {
    fn size(&self) -> (u32, u32) {
        let (w, h) = self.fig.size();
        if self.lines.is_empty() {
            return (w, h);
        }
        (w, h + 12 + FOOT_LINE * self.lines.len() as u32)
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        rasters: &mut Vec<Raster>,
    ) -> Result<()> {
        let (_, h) = self.fig.size();
        let (top, foot) = root.split_vertically(h);
        self.fig.draw(&top, rasters)?;
        for (k, line) in self.lines.iter().enumerate() {
            let y = 6 + FOOT_LINE as i32 * k as i32;
            foot.draw_text(
                line,
                &font(13.0).pos(Pos::new(HPos::Left, VPos::Top)),
                (10, y),
            )
            .drawn()?;
        }
        Ok(())
    }
}

/// A figure that stands in for one whose runs are all missing: its title and a list.
pub struct Placeholder {
    pub title: String,
    pub width: u32,
}

impl Figure for Placeholder {
    fn size(&self) -> (u32, u32) {
        (self.width, 60)
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        _: &mut Vec<Raster>,
    ) -> Result<()> {
        titled(root, &self.title).map(|_| ())
    }
}

/// `text` broken at spaces into lines of at most `width` characters.
pub fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    let mut cur = String::new();
    for word in text.split(' ') {
        if !cur.is_empty() && cur.chars().count() + 1 + word.chars().count() > width {
            lines.push(std::mem::take(&mut cur));
            cur.push_str("    ");
        } else if !cur.is_empty() && !cur.trim().is_empty() {
            cur.push(' ');
        }
        cur.push_str(word);
    }
    if !cur.trim().is_empty() {
        lines.push(cur);
    }
    lines
}

/// Write `dir/name.png` and `dir/name.svg` (each atomically); returns the files.
pub fn render(fig: &impl Figure, dir: &Path, name: &str) -> Result<Vec<PathBuf>> {
    register_font()?;
    let (w, h) = fig.size();
    let mut buf = vec![255u8; w as usize * h as usize * 3];
    let mut rasters = Vec::new();
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).drawn()?;
        fig.draw(&root, &mut rasters)?;
        root.present().drawn()?;
    }
    for r in &rasters {
        r.blit(&mut buf, w as usize, h as usize);
    }
    let png_path = dir.join(format!("{name}.png"));
    write_atomic(&png_path, &png::encode_rgb(w as usize, h as usize, &buf))?;
    let mut svg = String::new();
    let mut rasters = Vec::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        root.fill(&WHITE).drawn()?;
        fig.draw(&root, &mut rasters)?;
        root.present().drawn()?;
    }
    if !rasters.is_empty() {
        if !svg.contains("xmlns:xlink") {
            svg = svg.replacen(
                "<svg ",
                "<svg xmlns:xlink=\"http://www.w3.org/1999/xlink\" ",
                1,
            );
        }
        let images: String = rasters.iter().map(Raster::svg_image).collect();
        let end = svg
            .rfind("</svg>")
            .ok_or_else(|| anyhow!("SVG without </svg>"))?;
        svg.insert_str(end, &images);
    }
    let svg_path = dir.join(format!("{name}.svg"));
    write_atomic(&svg_path, svg.as_bytes())?;
    Ok(vec![png_path, svg_path])
}

/// One axis of a panel.
#[derive(Clone, Copy, Debug)]
pub struct Axis {
    pub lo: f64,
    pub hi: f64,
    pub log: bool,
}

impl Axis {
    pub fn lin(lo: f64, hi: f64) -> Self {
        let (lo, hi) = if hi > lo {
            (lo, hi)
        } else {
            (lo - 0.5, lo + 0.5)
        };
        Self { lo, hi, log: false }
    }

    pub fn log(lo: f64, hi: f64) -> Self {
        let (lo, hi) = if hi > lo {
            (lo, hi)
        } else {
            (lo / 2.0, lo * 2.0)
        };
        Self { lo, hi, log: true }
    }

    /// A range that holds `values` with a margin (in decades on a log axis); None without
    /// finite (and, on a log axis, positive) values.
    pub fn fit(values: impl IntoIterator<Item = f64>, log: bool, margin: f64) -> Option<Self> {
        let mut r: Option<(f64, f64)> = None;
        for v in values {
            if v.is_finite() && (!log || v > 0.0) {
                r = Some(r.map_or((v, v), |(a, b)| (a.min(v), b.max(v))));
            }
        }
        let (a, b) = r?;
        Some(if log {
            let (la, lb) = (math::log10(a), math::log10(b));
            let m = ((lb - la) * margin).max(0.1);
            Self::log(math::powf(10f64, la - m), math::powf(10f64, lb + m))
        } else {
            let m = ((b - a) * margin).max(1e-12 * a.abs().max(1.0));
            Self::lin(a - m, b + m)
        })
    }

    /// The position of v as a fraction of the axis (None for v <= 0 on a log axis).
    fn frac(&self, v: f64) -> Option<f64> {
        if !v.is_finite() {
            return None;
        }
        if self.log {
            (v > 0.0).then(|| {
                (math::log10(v) - math::log10(self.lo))
                    / (math::log10(self.hi) - math::log10(self.lo))
            })
        } else {
            Some((v - self.lo) / (self.hi - self.lo))
        }
    }
}

/// A tick label: short, without float noise.
pub fn tick(v: f64) -> String {
    if v.abs() < 1e-12 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e4).contains(&a) {
        let s = format!("{v:.0e}");
        // 1e-4 stays, 3e-5 stays; a fit like 2.5e-4 keeps a digit
        if ((s.parse::<f64>().unwrap_or(0.0) - v) / v).abs() < 1e-6 {
            return s;
        }
        return format!("{v:.1e}");
    }
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

/// What a panel's axes look like.
pub struct Axes<'a> {
    pub title: &'a str,
    pub x: Axis,
    pub y: Axis,
    pub xlabel: &'a str,
    pub ylabel: &'a str,
    /// Light grid lines.
    pub grid: bool,
    /// Pixels kept for the tick labels and axis name at the left and bottom.
    pub left: u32,
    pub bottom: u32,
    pub text: f64,
}

impl<'a> Axes<'a> {
    pub fn new(title: &'a str, x: Axis, y: Axis, xlabel: &'a str, ylabel: &'a str) -> Self {
        Self {
            title,
            x,
            y,
            xlabel,
            ylabel,
            grid: true,
            left: 64,
            bottom: 46,
            text: 14.0,
        }
    }
}

/// A panel's plotting rectangle with the data's coordinates.
pub struct Frame<DB: DrawingBackend> {
    area: DrawingArea<DB, Shift>,
    w: f64,
    h: f64,
    pub x: Axis,
    pub y: Axis,
}

/// Tick values of a log axis: powers of ten, with 2 and 5 times them when the axis spans
/// less than two decades, and every multiple 1 .. 9 when that still gives fewer than two.
/// (plotters labels only powers of ten, and none on an axis between two of them.)
pub fn log_ticks(axis: &Axis) -> Vec<f64> {
    let (lo, hi) = (axis.lo.min(axis.hi), axis.hi.max(axis.lo));
    if !(lo > 0.0 && hi.is_finite()) {
        return Vec::new();
    }
    let decades = math::log10(hi / lo);
    let sets: [&[f64]; 3] = [
        &[1.0],
        &[1.0, 2.0, 5.0],
        &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0],
    ];
    let start = if decades >= 2.0 { 0 } else { 1 };
    let mut out = Vec::new();
    for m in &sets[start..] {
        out.clear();
        let e0 = math::log10(lo).floor() as i32;
        let e1 = math::log10(hi).ceil() as i32;
        for e in e0..=e1 {
            for &k in m.iter() {
                let v = k * 10f64.powi(e);
                if v >= lo * (1.0 - 1e-9) && v <= hi * (1.0 + 1e-9) {
                    out.push(v);
                }
            }
        }
        if out.len() >= 2 {
            break;
        }
    }
    out
}

macro_rules! mesh {
    ($chart:expr, $a:expr) => {{
        // log axes get their labels and grid lines from `log_axis` below
        let fx = |v: &f64| if $a.x.log { String::new() } else { tick(*v) };
        let fy = |v: &f64| if $a.y.log { String::new() } else { tick(*v) };
        let mut m = $chart.configure_mesh();
        m.x_desc($a.xlabel)
            .y_desc($a.ylabel)
            .label_style(font($a.text - 1.0))
            .axis_desc_style(font($a.text))
            .x_label_formatter(&fx)
            .y_label_formatter(&fy)
            .x_labels(6)
            .y_labels(6)
            .max_light_lines(4)
            .light_line_style(RGBColor(243, 243, 243))
            .bold_line_style(RGBColor(222, 222, 222));
        if !$a.grid {
            m.disable_mesh();
        }
        m.draw().drawn()?;
        let pa = $chart.plotting_area();
        let (xr, yr) = pa.get_pixel_range();
        (pa.strip_coord_spec(), xr, yr)
    }};
}

/// Draw a panel's frame, ticks, labels and title into `area`; the data go on the result.
pub fn axes<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, a: &Axes) -> Result<Frame<DB>> {
    let mut b = ChartBuilder::on(area);
    b.margin(6)
        .margin_right(14)
        .x_label_area_size(a.bottom)
        .y_label_area_size(a.left);
    if !a.title.is_empty() {
        b.caption(a.title, font(a.text + 1.0));
    }
    let (x, y) = (a.x, a.y);
    let (pa, xr, yr) = match (x.log, y.log) {
        (false, false) => {
            let mut c = b.build_cartesian_2d(x.lo..x.hi, y.lo..y.hi).drawn()?;
            mesh!(c, a)
        }
        (true, false) => {
            let mut c = b
                .build_cartesian_2d((x.lo..x.hi).log_scale(), y.lo..y.hi)
                .drawn()?;
            mesh!(c, a)
        }
        (false, true) => {
            let mut c = b
                .build_cartesian_2d(x.lo..x.hi, (y.lo..y.hi).log_scale())
                .drawn()?;
            mesh!(c, a)
        }
        (true, true) => {
            let mut c = b
                .build_cartesian_2d((x.lo..x.hi).log_scale(), (y.lo..y.hi).log_scale())
                .drawn()?;
            mesh!(c, a)
        }
    };
    let f = Frame {
        area: pa,
        w: f64::from(xr.end - xr.start),
        h: f64::from(yr.end - yr.start),
        x,
        y,
    };
    let label = font(a.text - 1.0);
    if x.log {
        let style = label.pos(Pos::new(HPos::Center, VPos::Top));
        for t in log_ticks(&x) {
            let Some((px, _)) = f.px(t, y.lo.max(f64::MIN_POSITIVE)).or(f.px(t, 1.0)) else {
                continue;
            };
            let px = px.round() as i32;
            if a.grid {
                f.area
                    .draw(&PathElement::new(
                        vec![(px, 0), (px, f.h as i32)],
                        RGBColor(222, 222, 222),
                    ))
                    .drawn()?;
            }
            f.area
                .draw(&PathElement::new(
                    vec![(px, f.h as i32), (px, f.h as i32 + 5)],
                    colour::BLACK,
                ))
                .drawn()?;
            f.area
                .draw_text(&tick(t), &style, (px, f.h as i32 + 7))
                .drawn()?;
        }
    }
    if y.log {
        let style = label.pos(Pos::new(HPos::Right, VPos::Center));
        for t in log_ticks(&y) {
            let Some((_, py)) = f.px(x.lo.max(f64::MIN_POSITIVE), t).or(f.px(1.0, t)) else {
                continue;
            };
            let py = py.round() as i32;
            if a.grid {
                f.area
                    .draw(&PathElement::new(
                        vec![(0, py), (f.w as i32, py)],
                        RGBColor(222, 222, 222),
                    ))
                    .drawn()?;
            }
            f.area
                .draw(&PathElement::new(vec![(-5, py), (0, py)], colour::BLACK))
                .drawn()?;
            f.area.draw_text(&tick(t), &style, (-7, py)).drawn()?;
        }
    }
    Ok(f)
}

/// Clip the segment p-q to [0, w] x [0, h] (Liang-Barsky).
fn clip(p: (f64, f64), q: (f64, f64), w: f64, h: f64) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (q.0 - p.0, q.1 - p.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (pk, qk) in [(-dx, p.0), (dx, w - p.0), (-dy, p.1), (dy, h - p.1)] {
        if pk == 0.0 {
            if qk < 0.0 {
                return None;
            }
        } else {
            let r = qk / pk;
            if pk < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    (t0 <= t1).then_some((
        (p.0 + t0 * dx, p.1 + t0 * dy),
        (p.0 + t1 * dx, p.1 + t1 * dy),
    ))
}

impl<DB: DrawingBackend> Frame<DB> {
    /// The rectangle in absolute pixels (end exclusive).
    pub fn rect(&self) -> (i32, i32, i32, i32) {
        let (xr, yr) = self.area.get_pixel_range();
        (xr.start, yr.start, xr.end, yr.end)
    }

    /// A data point in the panel's pixels (None off a log axis' domain).
    pub fn px(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        Some((self.x.frac(x)? * self.w, (1.0 - self.y.frac(y)?) * self.h))
    }

    fn inside(&self, p: (f64, f64)) -> bool {
        p.0 >= -0.5 && p.0 <= self.w + 0.5 && p.1 >= -0.5 && p.1 <= self.h + 0.5
    }

    /// Fill the whole panel.
    pub fn fill(&self, c: [u8; 3]) -> Result<()> {
        self.area
            .draw(&Rectangle::new(
                [(0, 0), (self.w as i32, self.h as i32)],
                RGBColor(c[0], c[1], c[2]).filled(),
            ))
            .drawn()
    }

    /// A polyline through the data points, clipped to the panel; breaks at points that are
    /// not finite.
    pub fn line(&self, pts: &[(f64, f64)], c: RGBColor, width: u32, dashed: bool) -> Result<()> {
        let mapped: Vec<Option<(f64, f64)>> = pts.iter().map(|&(x, y)| self.px(x, y)).collect();
        let mut run: Vec<(i32, i32)> = Vec::new();
        let style = c.stroke_width(width);
        let flush = |run: &mut Vec<(i32, i32)>| -> Result<()> {
            if run.len() >= 2 {
                if dashed {
                    self.area
                        .draw(&DashedPathElement::new(run.clone(), 7, 5, style))
                        .drawn()?;
                } else {
                    self.area
                        .draw(&PathElement::new(run.clone(), style))
                        .drawn()?;
                }
            }
            run.clear();
            Ok(())
        };
        let round = |p: (f64, f64)| (p.0.round() as i32, p.1.round() as i32);
        for pair in mapped.windows(2) {
            match (pair[0], pair[1]) {
                (Some(p), Some(q)) => match clip(p, q, self.w, self.h) {
                    Some((a, b)) => {
                        if run.last() != Some(&round(a)) {
                            flush(&mut run)?;
                            run.push(round(a));
                        }
                        run.push(round(b));
                    }
                    None => flush(&mut run)?,
                },
                _ => flush(&mut run)?,
            }
        }
        flush(&mut run)
    }

    /// Markers at the data points inside the panel.
    pub fn markers(&self, pts: &[(f64, f64)], m: Marker, size: i32, c: RGBColor) -> Result<()> {
        for &(x, y) in pts {
            if let Some(p) = self.px(x, y).filter(|&p| self.inside(p)) {
                marker(
                    &self.area,
                    (p.0.round() as i32, p.1.round() as i32),
                    m,
                    size,
                    c,
                )?;
            }
        }
        Ok(())
    }

    /// Text at a data point, shifted by (dx, dy) pixels, anchored at its left middle.
    pub fn text(&self, x: f64, y: f64, (dx, dy): (i32, i32), s: &str, size: f64) -> Result<()> {
        if let Some(p) = self.px(x, y) {
            let style = font(size).pos(Pos::new(HPos::Left, VPos::Center));
            self.area
                .draw_text(s, &style, (p.0 as i32 + dx, p.1 as i32 + dy))
                .drawn()?;
        }
        Ok(())
    }

    /// Text at a fraction of the panel (0, 0 top left), anchored by `pos`.
    pub fn note(&self, fx: f64, fy: f64, s: &str, size: f64, pos: Pos) -> Result<()> {
        let p = ((fx * self.w) as i32, (fy * self.h) as i32);
        self.area.draw_text(s, &font(size).pos(pos), p).drawn()
    }

    /// A legend box at the top or bottom of the panel, at `fx` across it (0 left, 0.5
    /// centre, 1 right).
    pub fn legend(&self, entries: &[Entry], fx: f64, top: bool, size: f64) -> Result<()> {
        if entries.is_empty() {
            return Ok(());
        }
        let style = font(size);
        let row = (size * 1.35).ceil() as i32;
        let sample = 30;
        let width = entries
            .iter()
            .map(|e| {
                self.area
                    .estimate_text_size(&e.label, &style)
                    .map(|s| s.0 as i32)
            })
            .collect::<std::result::Result<Vec<_>, _>>()
            .drawn()?
            .into_iter()
            .max()
            .unwrap_or(0)
            + sample
            + 16;
        let height = row * entries.len() as i32 + 8;
        let x0 = (6.0 + fx * (self.w - f64::from(width) - 12.0)) as i32;
        let y0 = if top { 6 } else { self.h as i32 - height - 6 };
        self.area
            .draw(&Rectangle::new(
                [(x0, y0), (x0 + width, y0 + height)],
                WHITE.mix(0.88).filled(),
            ))
            .drawn()?;
        self.area
            .draw(&Rectangle::new(
                [(x0, y0), (x0 + width, y0 + height)],
                RGBColor(190, 190, 190).stroke_width(1),
            ))
            .drawn()?;
        draw_entries(&self.area, (x0 + 6, y0 + 4 + row / 2), entries, size)
    }
}

/// One line of a legend.
#[derive(Clone, Debug)]
pub struct Entry {
    pub label: String,
    pub colour: RGBColor,
    /// Line width (0: no line) and whether it is dashed.
    pub line: (u32, bool),
    pub marker: Marker,
}

impl Entry {
    pub fn line(label: impl Into<String>, colour: RGBColor, width: u32, dashed: bool) -> Self {
        Self {
            label: label.into(),
            colour,
            line: (width, dashed),
            marker: Marker::None,
        }
    }

    pub fn marker(label: impl Into<String>, colour: RGBColor, marker: Marker) -> Self {
        Self {
            label: label.into(),
            colour,
            line: (0, false),
            marker,
        }
    }

    pub fn with_marker(mut self, m: Marker) -> Self {
        self.marker = m;
        self
    }
}

/// Legend rows from `(x, y)` (the first row's vertical centre) downwards in `area`.
pub fn draw_entries<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    (x, y): (i32, i32),
    entries: &[Entry],
    size: f64,
) -> Result<()> {
    let row = (size * 1.35).ceil() as i32;
    let style = font(size).pos(Pos::new(HPos::Left, VPos::Center));
    for (k, e) in entries.iter().enumerate() {
        let yc = y + row * k as i32;
        let (w, dashed) = e.line;
        if w > 0 {
            let pts = vec![(x, yc), (x + 28, yc)];
            let s = e.colour.stroke_width(w);
            if dashed {
                area.draw(&DashedPathElement::new(pts, 6, 4, s)).drawn()?;
            } else {
                area.draw(&PathElement::new(pts, s)).drawn()?;
            }
        }
        if e.marker != Marker::None {
            marker(area, (x + 14, yc), e.marker, 4, e.colour)?;
        }
        area.draw_text(&e.label, &style, (x + 34, yc)).drawn()?;
    }
    Ok(())
}

/// One marker at pixel p.
pub fn marker<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    p: (i32, i32),
    m: Marker,
    size: i32,
    c: RGBColor,
) -> Result<()> {
    let s = size.max(1);
    match m {
        Marker::None => Ok(()),
        Marker::Dot => area
            .draw(&Circle::new(p, (s / 2).max(1), c.filled()))
            .drawn(),
        Marker::Circle => area.draw(&Circle::new(p, s, c.stroke_width(2))).drawn(),
        Marker::Triangle => area
            .draw(&TriangleMarker::new(p, s + 1, c.stroke_width(2)))
            .drawn(),
        Marker::Square => area
            .draw(&Rectangle::new(
                [(p.0 - s, p.1 - s), (p.0 + s, p.1 + s)],
                c.stroke_width(2),
            ))
            .drawn(),
        Marker::Cross => area.draw(&Cross::new(p, s, c.stroke_width(2))).drawn(),
    }
}

/// Round tick positions covering [lo, hi]: about `count` of them at 1, 2 or 5 times a power
/// of ten.
pub fn nice_ticks(lo: f64, hi: f64, count: usize) -> Vec<f64> {
    if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater)
        || !lo.is_finite()
        || !hi.is_finite()
    {
        return vec![lo];
    }
    let raw = (hi - lo) / count.max(1) as f64;
    let p = math::powf(10f64, math::log10(raw).floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * p)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * p);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

/// A vertical colour bar for viridis on [lo, hi] in `area`: the bar, ticks and their labels
/// on its right, and the quantity's name beside them.
pub fn colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    lo: f64,
    hi: f64,
    label: &str,
    rasters: &mut Vec<Raster>,
) -> Result<()> {
    let (w, h) = area.dim_in_pixel();
    let (bx0, bx1) = (10, 32);
    let (by0, by1) = (10, h as i32 - 10);
    let (ax, ay) = area.get_base_pixel();
    let steps = 256;
    let mut rgb = Vec::with_capacity(steps * 3);
    for r in 0..steps {
        rgb.extend_from_slice(&colour::viridis(1.0 - (r as f64 + 0.5) / steps as f64));
    }
    rasters.push(Raster {
        rect: (ax + bx0, ay + by0, ax + bx1, ay + by1),
        w: 1,
        h: steps,
        rgb,
    });
    area.draw(&Rectangle::new(
        [(bx0, by0), (bx1, by1)],
        colour::BLACK.stroke_width(1),
    ))
    .drawn()?;
    let style = font(12.0).pos(Pos::new(HPos::Left, VPos::Center));
    let span = (hi - lo).max(1e-300);
    for t in nice_ticks(lo, hi, 5) {
        let y = by1 - ((t - lo) / span * f64::from(by1 - by0)).round() as i32;
        area.draw(&PathElement::new(
            vec![(bx1, y), (bx1 + 5, y)],
            colour::BLACK,
        ))
        .drawn()?;
        area.draw_text(&tick(t), &style, (bx1 + 8, y)).drawn()?;
    }
    let name = font(13.0)
        .transform(FontTransform::Rotate270)
        .pos(Pos::new(HPos::Center, VPos::Center));
    area.draw_text(label, &name, (w as i32 - 14, (by0 + by1) / 2))
        .drawn()?;
    Ok(())
}

/// Split `area` into `rows` x `cols` panels, leaving `right` pixels on the right.
pub fn panels<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    rows: usize,
    cols: usize,
) -> Vec<DrawingArea<DB, Shift>> {
    area.split_evenly((rows, cols))
}

/// A title line across the top of `root`; returns the area below it.
pub fn titled<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
) -> Result<DrawingArea<DB, Shift>> {
    root.titled(title, font(17.0)).drawn()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_keeps_words_and_width() {
        let text = "not in these runs: kh gsph-i-ia-minmod n=512, kh fvm n=2048";
        let lines = wrap(text, 30);
        assert!(lines.iter().all(|l| l.chars().count() <= 30), "{lines:?}");
        let back: Vec<&str> = lines.iter().flat_map(|l| l.split_whitespace()).collect();
        assert_eq!(back, text.split(' ').collect::<Vec<_>>());
        assert!(lines[1].starts_with("    "));
        assert_eq!(wrap("", 10), Vec::<String>::new());
    }

    #[test]
    fn ticks_are_short() {
        assert_eq!(tick(0.30000000000000004), "0.3");
        assert_eq!(tick(2.0), "2");
        assert_eq!(tick(1e-4), "1e-4");
        assert_eq!(tick(0.0), "0");
        assert_eq!(tick(-0.25), "-0.25");
        assert_eq!(tick(25000.0), "2.5e4");
        assert_eq!(tick(-5.551115123125783e-17), "0");
    }

    #[test]
    fn log_ticks_suit_the_span() {
        let close = |a: &[f64], b: &[f64]| {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x / y - 1.0).abs() < 1e-12)
        };
        let t = log_ticks(&Axis::log(0.003, 0.04));
        assert!(close(&t, &[0.005, 0.01, 0.02]), "{t:?}");
        let t = log_ticks(&Axis::log(1e-5, 10.0));
        assert!(
            close(&t, &[1e-5, 1e-4, 1e-3, 1e-2, 0.1, 1.0, 10.0]),
            "{t:?}"
        );
        // between two round values: every multiple
        let t = log_ticks(&Axis::log(190.0, 420.0));
        assert!(close(&t, &[200.0, 300.0, 400.0]), "{t:?}");
    }

    #[test]
    fn nice_ticks_are_round() {
        assert_eq!(nice_ticks(0.93, 4.4, 5), vec![1.0, 2.0, 3.0, 4.0]);
        assert_eq!(nice_ticks(-0.1, 0.1, 4), vec![-0.1, -0.05, 0.0, 0.05, 0.1]);
    }

    #[test]
    fn clipping_keeps_the_inside_part() {
        let c = clip((-10.0, 5.0), (10.0, 5.0), 4.0, 10.0).unwrap();
        assert_eq!(c, ((0.0, 5.0), (4.0, 5.0)));
        assert!(clip((-10.0, -5.0), (-1.0, -1.0), 4.0, 4.0).is_none());
    }
}
