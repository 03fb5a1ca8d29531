//! Figures: a small description (`Figure` of `Panel`s of `Series`, or a 3D path plot beside
//! its top view and altitude) rendered by plotters to SVG text and PNG files, with an embedded
//! DejaVu Sans font.
//!
//! Both renderings draw the same decimated points with the same layout. Thick polylines are
//! drawn with round joins in both: the SVG gets `stroke-linejoin="round"`, and the PNG goes
//! through [`RoundJoin`], because plotters' bitmap rasterizer turns a thick polyline into one
//! polygon whose self-intersections (at every reversal of a min-max decimated trace) leave
//! holes and miter spikes far beyond the data.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingErrorKind,
};

use std::sync::Once;

/// Width of every figure (px).
pub const WIDTH: u32 = 1200;
/// Height of every figure (px).
pub const HEIGHT: u32 = 800;
/// The font family name registered for the figures.
const FONT: &str = "sans-serif";
/// Stroke width of traces (px).
pub const STROKE: u32 = 2;
/// Stroke width of a noisy trace overlaid with others (px): three 2 px noisy traces make one
/// block, 1 px ones stay apart.
pub const THIN_STROKE: u32 = 1;
/// Buckets of the min-max decimation of time series (about twice the plot width in px).
pub const BUCKETS: usize = 1500;
/// Points kept of a path that is not a function of time (3D paths, top views).
pub const PATH_POINTS: usize = 3000;

/// The palette (Okabe-Ito, colour-blind safe).
pub const PALETTE: [RGBColor; 6] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
];
/// Colour of reference lines.
pub const REFERENCE: RGBColor = RGBColor(90, 90, 90);
/// Colour of the traces that carry a claim (yaw, `τ_ψ`): drawn last, on top of the others.
pub const EMPHASIS: RGBColor = RGBColor(0, 0, 0);

/// A plotting failure.
#[derive(Debug, thiserror::Error)]
#[error("cannot draw figure {name}: {reason}")]
pub struct PlotError {
    /// Figure file stem.
    pub name: String,
    /// What failed.
    pub reason: String,
}

fn register_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bytes are DejaVu Sans from the `dejavu` crate: a valid font, so these succeed.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold());
    });
}

/// A line in a panel.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Colour.
    pub color: RGBColor,
    /// Dashed (references, second controller) or solid.
    pub dashed: bool,
    /// Draw markers at the points (for sweeps).
    pub markers: bool,
    /// The points.
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// A solid line without markers.
    pub fn line(label: &str, color: RGBColor, points: Vec<(f64, f64)>) -> Series {
        Series {
            label: label.to_string(),
            color,
            dashed: false,
            markers: false,
            points,
        }
    }
}

/// The smallest span a y axis may have, so that a change below a stated resolution is never
/// magnified to fill the panel: `max(relative · max|y|, absolute)`, centred on the data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MinSpan {
    /// Fraction of the largest magnitude of the data (e.g. 0.01 for 1 %).
    pub relative: f64,
    /// Absolute floor in the axis unit.
    pub absolute: f64,
}

/// One set of axes.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Panel title (may be empty).
    pub title: String,
    /// x-axis title with units.
    pub x_label: String,
    /// y-axis title with units.
    pub y_label: String,
    /// The lines, drawn in order (the last on top).
    pub series: Vec<Series>,
    /// The smallest y span, if any.
    pub min_span: Option<MinSpan>,
    /// Equal scales on both axes (a top view).
    pub equal_aspect: bool,
    /// A logarithmic x axis (for log-spaced sweeps; points with x ≤ 0 are not drawn).
    pub log_x: bool,
    /// Points marked with a cross (failed cells of a sweep), drawn over the series.
    pub marks: Vec<Mark>,
}

/// A point marked with a cross and a legend entry (markers sharing a label get one entry):
/// at `(x, y)`, or on the lower edge of the panel when `y` is absent (nothing to plot there,
/// e.g. every flight of the cell failed), so a missing point is never a silent gap.
#[derive(Debug, Clone)]
pub struct Mark {
    /// Legend label.
    pub label: String,
    /// Colour.
    pub color: RGBColor,
    /// x.
    pub x: f64,
    /// y, or `None` for the lower edge.
    pub y: Option<f64>,
}

impl Panel {
    /// A panel of time series.
    pub fn new(title: &str, x_label: &str, y_label: &str, series: Vec<Series>) -> Panel {
        Panel {
            title: title.to_string(),
            x_label: x_label.to_string(),
            y_label: y_label.to_string(),
            series,
            min_span: None,
            equal_aspect: false,
            log_x: false,
            marks: Vec::new(),
        }
    }
}

/// A 3D path.
#[derive(Debug, Clone)]
pub struct Path3 {
    /// Legend label.
    pub label: String,
    /// Colour.
    pub color: RGBColor,
    /// Dashed or solid.
    pub dashed: bool,
    /// Points `(x, y, z)` in m (z up).
    pub points: Vec<(f64, f64, f64)>,
}

/// Shape of a marker.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// A ring (start), open so that an end marker at the same place shows through.
    Circle,
    /// A filled triangle (end).
    Triangle,
    /// A cross (set-point).
    Cross,
}

/// A labelled point in 3D (start, end, set-point).
#[derive(Debug, Clone)]
pub struct Marker3 {
    /// Legend label (markers sharing a label get one legend entry).
    pub label: String,
    /// Colour.
    pub color: RGBColor,
    /// Shape.
    pub shape: Shape,
    /// The point `(x, y, z)` in m.
    pub point: (f64, f64, f64),
}

/// A 3D position plot with its side panels (top view, altitude, ...), stacked on the right.
#[derive(Debug, Clone)]
pub struct Position {
    /// The paths.
    pub paths: Vec<Path3>,
    /// Start, end and set-point markers.
    pub markers: Vec<Marker3>,
    /// Panels drawn to the right of the 3D plot, top to bottom.
    pub side: Vec<Panel>,
}

/// What a figure shows.
#[derive(Debug, Clone)]
pub enum Content {
    /// Panels stacked vertically.
    Panels(Vec<Panel>),
    /// A 3D position plot with side panels.
    Position(Position),
}

/// A figure: a file stem (`fig02_position_3d_energy`), a title and its content.
#[derive(Debug, Clone)]
pub struct Figure {
    /// File stem.
    pub name: String,
    /// Title drawn on top.
    pub title: String,
    /// Content.
    pub content: Content,
}

/// Where a panel's data landed in the image: the pixels of two data corners, from which any
/// value maps linearly (`px = px0 + (x − x0) (px1 − px0) / (x1 − x0)`, same for y).
#[derive(Debug, Clone, PartialEq)]
pub struct PanelGeometry {
    /// Panel title.
    pub title: String,
    /// x range of the axes `(x0, x1)`.
    pub x_range: (f64, f64),
    /// y range of the axes `(y0, y1)`.
    pub y_range: (f64, f64),
    /// Pixel of `(x0, y0)` (lower left).
    pub lower_left: (i32, i32),
    /// Pixel of `(x1, y1)` (upper right).
    pub upper_right: (i32, i32),
    /// The x axis is logarithmic: pixels are linear in `log10 x` between the corners.
    pub log_x: bool,
    /// The legend box `(upper left, lower right)` in pixels, if the panel has a legend.
    pub legend: Option<((i32, i32), (i32, i32))>,
    /// Length in pixels of the y title as drawn (rotated: along the plot's height).
    pub y_title_len: u32,
    /// Rows of pixels of the plot area.
    pub plot_rows: u32,
}

impl PanelGeometry {
    /// The data value of pixel row `py`.
    pub fn y_of_row(&self, py: f64) -> f64 {
        let (y0, y1) = self.y_range;
        let (r0, r1) = (self.lower_left.1 as f64, self.upper_right.1 as f64);
        y0 + (py - r0) * (y1 - y0) / (r1 - r0)
    }
    /// The pixel row of data value `y`.
    pub fn row_of_y(&self, y: f64) -> f64 {
        let (y0, y1) = self.y_range;
        let (r0, r1) = (self.lower_left.1 as f64, self.upper_right.1 as f64);
        r0 + (y - y0) * (r1 - r0) / (y1 - y0)
    }
    /// The pixel column of data value `x`.
    pub fn col_of_x(&self, x: f64) -> f64 {
        let (x0, x1) = self.x_range;
        let (x0, x1, x) = if self.log_x {
            (x0.log10(), x1.log10(), x.log10())
        } else {
            (x0, x1, x)
        };
        let (c0, c1) = (self.lower_left.0 as f64, self.upper_right.0 as f64);
        c0 + (x - x0) * (c1 - c0) / (x1 - x0)
    }
    /// Data units per pixel row.
    pub fn y_per_pixel(&self) -> f64 {
        (self.y_range.1 - self.y_range.0) / (self.lower_left.1 - self.upper_right.1) as f64
    }
}

/// Min-max decimation of a polyline to about `buckets` × 2 points, keeping each bucket's
/// extremes in time order, so peaks survive.
pub fn decimate(points: &[(f64, f64)], buckets: usize) -> Vec<(f64, f64)> {
    if points.len() <= 2 * buckets || buckets == 0 {
        return points.to_vec();
    }
    let size = points.len().div_ceil(buckets);
    let mut out = Vec::with_capacity(2 * buckets + 2);
    for chunk in points.chunks(size) {
        let (mut lo, mut hi) = (0, 0);
        for (i, p) in chunk.iter().enumerate() {
            if p.1 < chunk[lo].1 {
                lo = i;
            }
            if p.1 > chunk[hi].1 {
                hi = i;
            }
        }
        let (a, b) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        out.push(chunk[a]);
        if b != a {
            out.push(chunk[b]);
        }
    }
    if let (Some(last), Some(end)) = (out.last(), points.last())
        && last != end
    {
        out.push(*end);
    }
    out
}

/// Every `len / n`-th point and the last one (for paths that are not functions of time).
pub fn stride<T: Copy + PartialEq>(points: &[T], n: usize) -> Vec<T> {
    let step = (points.len() / n.max(1)).max(1);
    let mut out: Vec<T> = points.iter().step_by(step).copied().collect();
    if let Some(&last) = points.last()
        && out.last() != Some(&last)
    {
        out.push(last);
    }
    out
}

/// The points a series is drawn with: min-max decimated when x never decreases (a time
/// series), strided otherwise (a path); non-finite points dropped.
pub fn drawn_points(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let finite: Vec<(f64, f64)> = points
        .iter()
        .copied()
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect();
    if finite.windows(2).all(|w| w[1].0 >= w[0].0) {
        decimate(&finite, BUCKETS)
    } else {
        stride(&finite, PATH_POINTS)
    }
}

/// Whether drawn points are noise-like: more than 100 points and the direction of y reverses
/// at more than a quarter of them (a min-max decimated noisy trace reverses at nearly every
/// point; a smooth response a few times).
pub fn is_noisy(points: &[(f64, f64)]) -> bool {
    if points.len() <= 100 {
        return false;
    }
    let mut last = 0.0f64;
    let mut reversals = 0usize;
    for w in points.windows(2) {
        let d = w[1].1 - w[0].1;
        if d != 0.0 && d.is_finite() {
            if d * last < 0.0 {
                reversals += 1;
            }
            last = d;
        }
    }
    reversals * 4 > points.len()
}

/// The widest span an axis is drawn over: plotters' tick computation needs a finite span
/// (it loops forever on an infinite one, as `[-1e308, 1e308]` gives) with headroom for its
/// own arithmetic.
pub const MAX_AXIS_SPAN: f64 = 1e307;

/// An axis range safe to draw ([`guard_axis`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisRange {
    /// Lower end.
    pub lo: f64,
    /// Upper end, `lo < hi`, `hi − lo <= MAX_AXIS_SPAN`.
    pub hi: f64,
    /// Whether the data's range was wider than [`MAX_AXIS_SPAN`] and the axis was clipped
    /// (the panel says so in its title).
    pub clipped: bool,
}

/// `(lo, hi)` as an axis range safe to draw: finite ends with `lo < hi` and a span of at
/// most [`MAX_AXIS_SPAN`]. A wider range (its span overflowing, or simply too wide) is clipped
/// to `MAX_AXIS_SPAN` around its centre, and says so; non-finite or reversed ends are
/// replaced by finite ones around what is finite.
pub fn guard_axis(lo: f64, hi: f64) -> AxisRange {
    let (lo, hi) = (lo.clamp(-f64::MAX, f64::MAX), hi.clamp(-f64::MAX, f64::MAX));
    let (lo, hi) = match (lo.is_nan(), hi.is_nan()) {
        (false, false) => (lo.min(hi), lo.max(hi)),
        (true, false) => (hi, hi),
        (false, true) => (lo, lo),
        (true, true) => (-1.0, 1.0),
    };
    // The centre and the half-span without overflow.
    let half = 0.5 * hi - 0.5 * lo;
    let c = 0.5 * lo + 0.5 * hi;
    if half > 0.5 * MAX_AXIS_SPAN {
        return AxisRange {
            lo: c - 0.5 * MAX_AXIS_SPAN,
            hi: c + 0.5 * MAX_AXIS_SPAN,
            clipped: true,
        };
    }
    if hi > lo {
        return AxisRange {
            lo,
            hi,
            clipped: false,
        };
    }
    // An empty range: widen around the value (shifted inwards at ±f64::MAX).
    let pad = (0.5 * c.abs().max(1e-3)).min(0.25 * MAX_AXIS_SPAN);
    let lo = (c - pad).max(-f64::MAX);
    let hi = (lo + 2.0 * pad).min(f64::MAX);
    AxisRange {
        lo: hi - 2.0 * pad,
        hi,
        clipped: false,
    }
}

/// The range of the finite `values` with 6 % padding (computed without overflow; the caller
/// guards the result with [`guard_axis`]).
fn bounds(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let span = hi - lo;
    let pad = if span > 0.0 {
        0.06 * span
    } else {
        0.5 * lo.abs().max(1e-3)
    };
    let big = |v: f64| v.clamp(-f64::MAX, f64::MAX);
    (big(lo - pad), big(hi + pad))
}

/// Widens `(lo, hi)` around its centre to at least the panel's minimum span.
fn widen(lo: f64, hi: f64, min: Option<MinSpan>) -> (f64, f64) {
    let Some(m) = min else { return (lo, hi) };
    let need = (m.relative * lo.abs().max(hi.abs())).max(m.absolute);
    if hi - lo >= need {
        return (lo, hi);
    }
    let c = 0.5 * lo + 0.5 * hi;
    (c - 0.5 * need, c + 0.5 * need)
}

type DrawResult = Result<(), String>;

/// Tick label with as many decimals as the axis span needs (exponent form for large values).
fn tick(v: f64, span: f64) -> String {
    if v == 0.0 || v.abs() < span * 1e-9 {
        return "0".to_string();
    }
    if v.abs() >= 1e5 {
        return format!("{v:.3e}");
    }
    let digits = if span > 0.0 {
        (1.0 - span.log10().floor()).clamp(0.0, 8.0) as usize
    } else {
        2
    };
    format!("{v:.digits$}")
}

/// Tick label of a log axis at `v = log10 x`: `x` with up to 4 significant digits.
fn log_tick(v: f64) -> String {
    let x = 10f64.powf(v);
    if !(1e-4..1e6).contains(&x) {
        return format!("{x:.1e}");
    }
    let s = format!("{:.*}", (3 - v.floor() as i64).clamp(0, 8) as usize, x);
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

fn e2s<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    p: &Panel,
    geometry: &mut Vec<PanelGeometry>,
) -> DrawResult {
    // A log x axis is drawn as a linear axis of `log10 x`, labelled with `x` itself.
    let lx = |x: f64| if p.log_x { x.log10() } else { x };
    let drawn: Vec<Vec<(f64, f64)>> = p
        .series
        .iter()
        .map(|s| {
            let pts: Vec<(f64, f64)> = s.points.iter().map(|&(x, y)| (lx(x), y)).collect();
            drawn_points(&pts)
        })
        .collect();
    let marks: Vec<(f64, Option<f64>)> = p
        .marks
        .iter()
        .map(|m| (lx(m.x), m.y))
        .filter(|(x, _)| x.is_finite())
        .collect();
    let (mut x0, mut x1) = bounds(
        drawn
            .iter()
            .flatten()
            .map(|q| q.0)
            .chain(marks.iter().map(|m| m.0)),
    );
    let (y0, y1) = bounds(
        drawn
            .iter()
            .flatten()
            .map(|q| q.1)
            .chain(marks.iter().filter_map(|m| m.1)),
    );
    let (mut y0, mut y1) = widen(y0, y1, p.min_span);
    let (w, h) = area.dim_in_pixel();
    if p.equal_aspect {
        // Plot area is about (w − 118) × (h − 70 − caption) px: equal metres per pixel.
        let (pw, ph) = ((w as f64 - 132.0).max(1.0), (h as f64 - 100.0).max(1.0));
        let per = ((x1 - x0) / pw).max((y1 - y0) / ph);
        let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
        (x0, x1) = (cx - 0.5 * per * pw, cx + 0.5 * per * pw);
        (y0, y1) = (cy - 0.5 * per * ph, cy + 0.5 * per * ph);
    }
    let (xr, yr) = (guard_axis(x0, x1), guard_axis(y0, y1));
    let ((x0, x1), (y0, mut y1)) = ((xr.lo, xr.hi), (yr.lo, yr.hi));
    let caption = clipped_caption(&p.title, xr.clipped, yr.clipped);
    let small = h < 300;
    let legend_font = if small { 16 } else { 18 };
    // The plot area's size in pixels (it depends on the layout only, not on the ranges).
    let (pw, ph) = plot_size((w, h), &caption, small)?;
    // The y title at the largest size (down to 11 px) whose length fits the plot's height,
    // so it is never clipped at both ends ("otor speed").
    let mut desc_font = if small { 18 } else { 22 };
    let desc_len = |size: u32| {
        area.estimate_text_size(&p.y_label, &TextStyle::from((FONT, size).into_font()))
            .map(|d| d.0)
            .unwrap_or(0)
    };
    while desc_font > 11 && desc_len(desc_font) + 4 > ph {
        desc_font -= 1;
    }
    // The legend goes in a corner where no drawn point or segment is; when every corner holds
    // data, the y axis gets headroom above the data for it.
    let mut labels: Vec<&str> = p
        .series
        .iter()
        .map(|s| s.label.as_str())
        .filter(|l| !l.is_empty())
        .collect();
    for m in &p.marks {
        if !m.label.is_empty() && !labels[..].contains(&m.label.as_str()) {
            labels.push(m.label.as_str());
        }
    }
    // The legend: plotters' stacked box in a free corner; else a one-row box (drawn here) in a
    // free corner; else the one-row box (or the stacked one) above the data, with headroom
    // added to the y axis; else (a top view, or a legend taller than the panel allows) the
    // stacked box in the corner over the fewest points.
    let text_width = |l: &str| {
        area.estimate_text_size(l, &TextStyle::from((FONT, legend_font).into_font()))
            .map(|d| d.0 as i32)
            .unwrap_or(0)
    };
    let row_dim = {
        let items: i32 = labels.iter().map(|l| ROW_SWATCH + text_width(l)).sum();
        let gaps = ROW_GAP * (labels.len() as i32 - 1).max(0);
        ((items + gaps + 20).max(0) as u32, legend_font + 14)
    };
    let legend: Option<(SeriesLabelPosition, (u32, u32), bool)> = if labels.is_empty() {
        None
    } else {
        let dim = legend_size(&labels, legend_font)?;
        let mut pts: Vec<Vec<(f64, f64)>> = drawn.clone();
        pts.push(
            marks
                .iter()
                .map(|&(x, y)| (x, y.unwrap_or(y0 + 0.02 * (y1 - y0))))
                .collect(),
        );
        let (pos, free) = legend_corner(&pts, (x0, x1), (y0, y1), (pw, ph), dim);
        let row_fits = row_dim.0 + 10 <= pw;
        let (row_pos, row_free) = if row_fits {
            legend_corner(&pts, (x0, x1), (y0, y1), (pw, ph), row_dim)
        } else {
            (SeriesLabelPosition::UpperRight, false)
        };
        if free || p.equal_aspect {
            Some((pos, dim, false))
        } else if row_free {
            Some((row_pos, row_dim, true))
        } else {
            let (hdim, row) = if row_fits {
                (row_dim, true)
            } else {
                (dim, false)
            };
            let f = (hdim.1 as f64 + 5.0 + 2.0 * LEGEND_CLEARANCE) / ph as f64;
            let top = pts
                .iter()
                .flatten()
                .map(|q| q.1)
                .filter(|v| v.is_finite())
                .fold(f64::NEG_INFINITY, f64::max);
            if f < 0.6 && top.is_finite() {
                y1 = guard_axis(y0, (top - f * y0) / (1.0 - f)).hi.max(y1);
                Some((SeriesLabelPosition::UpperRight, hdim, row))
            } else {
                Some((pos, dim, false))
            }
        }
    };
    let mut chart = chart_builder(area, &caption, small)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(e2s)?;
    chart
        .configure_mesh()
        .x_desc(p.x_label.as_str())
        .y_desc(p.y_label.as_str())
        .x_label_formatter(&|v| {
            if p.log_x {
                log_tick(*v)
            } else {
                tick(*v, x1 - x0)
            }
        })
        .y_label_formatter(&|v| tick(*v, y1 - y0))
        .x_labels(if p.log_x && x1 - x0 >= 1.0 {
            // One label a decade (plotters then picks a step of 1 in log10 x).
            ((x1 - x0).floor() as usize + 1).clamp(2, 12)
        } else if small {
            6
        } else {
            10
        })
        .y_labels(if small { 5 } else { 10 })
        .axis_desc_style((FONT, desc_font))
        .label_style((FONT, if small { 16 } else { 18 }))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()
        .map_err(e2s)?;
    let area_px = chart.plotting_area();
    let base = area_px.get_base_pixel();
    let legend_box = legend.as_ref().map(|(pos, dim, _)| {
        let (lx, ly) = label_origin(pos, *dim, (pw, ph));
        (
            (base.0 + lx, base.1 + ly),
            (base.0 + lx + dim.0 as i32, base.1 + ly + dim.1 as i32),
        )
    });
    geometry.push(PanelGeometry {
        legend: legend_box,
        y_title_len: desc_len(desc_font),
        plot_rows: ph,
        title: p.title.clone(),
        x_range: if p.log_x {
            (10f64.powf(x0), 10f64.powf(x1))
        } else {
            (x0, x1)
        },
        y_range: (y0, y1),
        lower_left: area_px.map_coordinate(&(x0, y0)),
        upper_right: area_px.map_coordinate(&(x1, y1)),
        log_x: p.log_x,
    });
    let overlaid = p.series.len() > 1;
    for (s, pts) in p.series.iter().zip(&drawn) {
        let style = ShapeStyle {
            color: s.color.to_rgba(),
            filled: false,
            stroke_width: if overlaid && is_noisy(pts) {
                THIN_STROKE
            } else {
                STROKE
            },
        };
        let (color, dashed) = (s.color, s.dashed);
        let anno = if s.dashed {
            chart
                .draw_series(DashedLineSeries::new(pts.clone(), 10, 6, style))
                .map_err(e2s)?
        } else {
            chart
                .draw_series(LineSeries::new(pts.clone(), style))
                .map_err(e2s)?
        };
        if !s.label.is_empty() {
            // The swatch: two pieces of line, with a gap when the trace is dashed.
            let gap = if dashed { 5 } else { 0 };
            anno.label(s.label.as_str()).legend(move |c| {
                let st = Color::stroke_width(&color, 3);
                EmptyElement::at(c)
                    + PathElement::new(vec![(0, 0), (9, 0)], st)
                    + PathElement::new(vec![(9 + gap, 0), (24, 0)], st)
            });
        }
        if s.markers {
            chart
                .draw_series(
                    pts.iter()
                        .map(|&(x, y)| Circle::new((x, y), 4, color.filled())),
                )
                .map_err(e2s)?;
        }
    }
    let mut seen: Vec<&str> = Vec::new();
    for (m, &(x, y)) in p.marks.iter().filter(|m| lx(m.x).is_finite()).zip(&marks) {
        // On the lower edge (a little inside) when there is no value to mark.
        let at = (x, y.unwrap_or(y0 + 0.02 * (y1 - y0)));
        let color = m.color;
        let a = chart
            .draw_series(std::iter::once(Cross::new(
                at,
                9,
                Color::stroke_width(&color, 3),
            )))
            .map_err(e2s)?;
        if !m.label.is_empty() && !seen.contains(&m.label.as_str()) {
            seen.push(m.label.as_str());
            a.label(m.label.as_str())
                .legend(move |c| Cross::new((c.0 + 12, c.1), 7, Color::stroke_width(&color, 3)));
        }
    }
    match legend {
        Some((pos, _, false)) => {
            chart
                .configure_series_labels()
                .position(pos)
                .label_font((FONT, legend_font))
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(180, 180, 180))
                .draw()
                .map_err(e2s)?;
        }
        Some((pos, dim, true)) => {
            // One row: swatch, label, gap, ...
            let pa = chart.plotting_area().strip_coord_spec();
            let (lx, ly) = label_origin(&pos, dim, (pw, ph));
            let corners = [(lx, ly), (lx + dim.0 as i32, ly + dim.1 as i32)];
            pa.draw(&Rectangle::new(corners, WHITE.mix(0.85).filled()))
                .map_err(e2s)?;
            pa.draw(&Rectangle::new(corners, RGBColor(180, 180, 180)))
                .map_err(e2s)?;
            let mid = ly + dim.1 as i32 / 2;
            let mut x = lx + 10;
            let mut items: Vec<(&str, RGBColor, Option<bool>)> = p
                .series
                .iter()
                .filter(|s| !s.label.is_empty())
                .map(|s| (s.label.as_str(), s.color, Some(s.dashed)))
                .collect();
            for m in &p.marks {
                if !m.label.is_empty() && !items.iter().any(|i| i.0 == m.label) {
                    items.push((m.label.as_str(), m.color, None));
                }
            }
            let font = TextStyle::from((FONT, legend_font).into_font()).pos(
                plotters::style::text_anchor::Pos::new(
                    plotters::style::text_anchor::HPos::Left,
                    plotters::style::text_anchor::VPos::Center,
                ),
            );
            for (label, color, dashed) in items {
                let st = Color::stroke_width(&color, 3);
                match dashed {
                    Some(d) => {
                        let gap = if d { 5 } else { 0 };
                        pa.draw(&PathElement::new(vec![(x, mid), (x + 9, mid)], st))
                            .map_err(e2s)?;
                        pa.draw(&PathElement::new(
                            vec![(x + 9 + gap, mid), (x + 24, mid)],
                            st,
                        ))
                        .map_err(e2s)?;
                    }
                    None => {
                        pa.draw(&Cross::new((x + 12, mid), 7, st)).map_err(e2s)?;
                    }
                }
                pa.draw(&Text::new(label, (x + ROW_SWATCH, mid), font.clone()))
                    .map_err(e2s)?;
                x += ROW_SWATCH + text_width(label) + ROW_GAP;
            }
        }
        None => {}
    }
    Ok(())
}

/// Width of a one-row legend's swatch and the space after it (px).
const ROW_SWATCH: i32 = 30;
/// Space between the entries of a one-row legend (px).
const ROW_GAP: i32 = 14;

/// A panel's title, with a note for each axis clipped by [`guard_axis`].
fn clipped_caption(title: &str, x: bool, y: bool) -> String {
    let axes = match (x, y) {
        (false, false) => return title.to_string(),
        (true, false) => "x axis",
        (false, true) => "y axis",
        (true, true) => "x and y axes",
    };
    format!("{title} ({axes} clipped to a span of {MAX_AXIS_SPAN:e}: values beyond not shown)")
}

/// Pixels kept free between the legend box and any drawn point or segment.
const LEGEND_CLEARANCE: f64 = 6.0;

/// The chart layout of a 2D panel (the same for the dry run of [`plot_size`]).
fn chart_builder<'a, 'b, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    small: bool,
) -> ChartBuilder<'a, 'b, DB> {
    let mut b = ChartBuilder::on(area);
    b.caption(caption, (FONT, if small { 20 } else { 24 }))
        .margin(if small { 8 } else { 14 })
        .x_label_area_size(if small { 46 } else { 56 })
        .y_label_area_size(104);
    b
}

/// The plot area's size of a panel of `dim` pixels, from a dry run of the same layout.
fn plot_size(dim: (u32, u32), caption: &str, small: bool) -> Result<(u32, u32), String> {
    let mut scratch = String::new();
    let area = SVGBackend::with_string(&mut scratch, dim).into_drawing_area();
    let chart = chart_builder(&area, caption, small)
        .build_cartesian_2d(0.0..1.0, 0.0..1.0)
        .map_err(e2s)?;
    Ok(chart.plotting_area().dim_in_pixel())
}

/// The legend box's size in pixels, as plotters lays it out (text block, 30 px swatch area,
/// 10 px margins).
fn legend_size(labels: &[&str], font: u32) -> Result<(u32, u32), String> {
    let style: TextStyle = (FONT, font).into_font().into();
    let mut text = MultiLineText::<(i32, i32), &str>::new((0, 0), &style);
    for l in labels {
        text.push_line(*l);
    }
    let (w, h) = text.estimate_dimension().map_err(e2s)?;
    Ok(((w + 30 + 20).max(0) as u32, (h + 20).max(0) as u32))
}

/// The legend box's upper-left pixel in the plot area, as plotters places it.
fn label_origin(pos: &SeriesLabelPosition, dim: (u32, u32), (pw, ph): (u32, u32)) -> (i32, i32) {
    let (w, h) = (dim.0 as i32, dim.1 as i32);
    let right = pw as i32 - w - 5;
    let bottom = ph as i32 - h - 5;
    match pos {
        SeriesLabelPosition::UpperRight => (right, 5),
        SeriesLabelPosition::LowerRight => (right, bottom),
        SeriesLabelPosition::LowerLeft => (5, bottom),
        _ => (5, 5),
    }
}

/// Whether the segment `a`–`b` meets the rectangle `[l, r] × [t, btm]` (Liang–Barsky).
fn segment_meets(a: (f64, f64), b: (f64, f64), (l, t, r, btm): (f64, f64, f64, f64)) -> bool {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - l),
        (dx, r - a.0),
        (-dy, a.1 - t),
        (dy, btm - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return false;
            }
        } else {
            let u = q / p;
            if p < 0.0 {
                t0 = t0.max(u);
            } else {
                t1 = t1.min(u);
            }
            if t0 > t1 {
                return false;
            }
        }
    }
    true
}

/// The legend corner with the fewest drawn points and segments under the legend box (in the
/// order upper right, upper left, lower right, lower left), and whether it is free of them.
fn legend_corner(
    drawn: &[Vec<(f64, f64)>],
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    (pw, ph): (u32, u32),
    dim: (u32, u32),
) -> (SeriesLabelPosition, bool) {
    let px = |(x, y): (f64, f64)| {
        (
            (x - x0) / (x1 - x0) * pw as f64,
            (y1 - y) / (y1 - y0) * ph as f64,
        )
    };
    let drawn: Vec<Vec<(f64, f64)>> = drawn
        .iter()
        .map(|s| {
            s.iter()
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .map(|&p| px(p))
                .collect()
        })
        .collect();
    legend_corner_px(
        &drawn,
        (pw, ph),
        dim,
        &[
            SeriesLabelPosition::UpperRight,
            SeriesLabelPosition::UpperLeft,
            SeriesLabelPosition::LowerRight,
            SeriesLabelPosition::LowerLeft,
        ],
    )
}

/// [`legend_corner`] on polylines already in pixels of the plot area, trying the corners in
/// `order`: the first free one, else the one over the fewest segments.
fn legend_corner_px(
    drawn: &[Vec<(f64, f64)>],
    (pw, ph): (u32, u32),
    dim: (u32, u32),
    order: &[SeriesLabelPosition],
) -> (SeriesLabelPosition, bool) {
    let mut best = (order[0].clone(), usize::MAX);
    for pos in order.iter().cloned() {
        let (lx, ly) = label_origin(&pos, dim, (pw, ph));
        let c = LEGEND_CLEARANCE;
        let rect = (
            lx as f64 - c,
            ly as f64 - c,
            (lx + dim.0 as i32) as f64 + c,
            (ly + dim.1 as i32) as f64 + c,
        );
        let mut n = 0;
        for q in drawn {
            n += match q.as_slice() {
                [] => 0,
                [a] => usize::from(segment_meets(*a, *a, rect)),
                _ => q
                    .windows(2)
                    .filter(|w| segment_meets(w[0], w[1], rect))
                    .count(),
            };
        }
        if n == 0 {
            return (pos, true);
        }
        if n < best.1 {
            best = (pos, n);
        }
    }
    (best.0, false)
}

fn draw_3d<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    pos: &Position,
    legend_box: &mut Option<Legend3>,
) -> DrawResult {
    let all = || {
        pos.paths
            .iter()
            .flat_map(|p| p.points.iter().copied())
            .chain(pos.markers.iter().map(|m| m.point))
    };
    let guarded = |(lo, hi): (f64, f64)| guard_axis(lo, hi);
    let xr = guarded(bounds(all().map(|q| q.0)));
    let yr = guarded(bounds(all().map(|q| q.1)));
    let zr = guarded(bounds(all().map(|q| q.2)));
    let ((x0, x1), (y0, y1), (z0, z1)) = ((xr.lo, xr.hi), (yr.lo, yr.hi), (zr.lo, zr.hi));
    // plotters' 3D y axis is vertical: map (x, y, z) -> (x, z, y).
    let mut chart = ChartBuilder::on(area)
        .margin(40)
        .build_cartesian_3d(x0..x1, z0..z1, y0..y1)
        .map_err(e2s)?;
    chart.with_projection(|mut pb| {
        pb.yaw = 0.6;
        pb.pitch = 0.35;
        pb.scale = 0.8;
        pb.into_matrix()
    });
    let (sx, sy, sz) = (x1 - x0, y1 - y0, z1 - z0);
    chart
        .configure_axes()
        .label_style((FONT, 16))
        .light_grid_style(RGBColor(225, 225, 225))
        .max_light_lines(4)
        .x_labels(5)
        .y_labels(5)
        .z_labels(5)
        .x_formatter(&|v| tick(*v, sx))
        .y_formatter(&|v| tick(*v, sz))
        .z_formatter(&|v| tick(*v, sy))
        .draw()
        .map_err(e2s)?;
    for p in &pos.paths {
        let style = ShapeStyle {
            color: p.color.to_rgba(),
            filled: false,
            stroke_width: STROKE,
        };
        let pts: Vec<(f64, f64, f64)> = stride(&p.points, PATH_POINTS)
            .into_iter()
            .map(|(x, y, z)| (x, z, y))
            .collect();
        let anno = if p.dashed {
            chart
                .draw_series(DashedLineSeries::new(pts, 10, 6, style))
                .map_err(e2s)?
        } else {
            chart
                .draw_series(LineSeries::new(pts, style))
                .map_err(e2s)?
        };
        let (color, gap) = (p.color, if p.dashed { 5 } else { 0 });
        anno.label(p.label.as_str()).legend(move |c| {
            let st = Color::stroke_width(&color, 3);
            EmptyElement::at(c)
                + PathElement::new(vec![(0, 0), (9, 0)], st)
                + PathElement::new(vec![(9 + gap, 0), (24, 0)], st)
        });
    }
    let mut seen: Vec<&str> = Vec::new();
    for m in &pos.markers {
        let at = (m.point.0, m.point.2, m.point.1);
        let color = m.color;
        let first = !seen.contains(&m.label.as_str());
        seen.push(m.label.as_str());
        match m.shape {
            Shape::Circle => {
                let a = chart
                    .draw_series(std::iter::once(Circle::new(
                        at,
                        9,
                        Color::stroke_width(&color, 3),
                    )))
                    .map_err(e2s)?;
                if first {
                    a.label(m.label.as_str()).legend(move |c| {
                        Circle::new((c.0 + 12, c.1), 6, Color::stroke_width(&color, 3))
                    });
                }
            }
            Shape::Triangle => {
                let a = chart
                    .draw_series(std::iter::once(TriangleMarker::new(at, 9, color.filled())))
                    .map_err(e2s)?;
                if first {
                    a.label(m.label.as_str())
                        .legend(move |c| TriangleMarker::new((c.0 + 12, c.1), 8, color.filled()));
                }
            }
            Shape::Cross => {
                let a = chart
                    .draw_series(std::iter::once(Cross::new(
                        at,
                        8,
                        Color::stroke_width(&color, 3),
                    )))
                    .map_err(e2s)?;
                if first {
                    a.label(m.label.as_str()).legend(move |c| {
                        Cross::new((c.0 + 12, c.1), 7, Color::stroke_width(&color, 3))
                    });
                }
            }
        }
    }
    // The legend goes in the corner of the plot area where no projected point or segment
    // is (upper left first), else where the fewest are.
    let mut labels: Vec<&str> = pos
        .paths
        .iter()
        .map(|p| p.label.as_str())
        .filter(|l| !l.is_empty())
        .collect();
    for m in &pos.markers {
        if !m.label.is_empty() && !labels.contains(&m.label.as_str()) {
            labels.push(m.label.as_str());
        }
    }
    if !labels.is_empty() {
        let plot = chart.plotting_area();
        let (bx, by) = plot.get_base_pixel();
        let (pw, ph) = plot.dim_in_pixel();
        let project = |q: &(f64, f64, f64)| {
            let c = plot.map_coordinate(&(q.0, q.2, q.1));
            ((c.0 - bx) as f64, (c.1 - by) as f64)
        };
        let mut drawn: Vec<Vec<(f64, f64)>> = pos
            .paths
            .iter()
            .map(|p| stride(&p.points, PATH_POINTS).iter().map(project).collect())
            .collect();
        // A marker as a small square of its drawn size (radius 9 px).
        for m in &pos.markers {
            let (x, y) = project(&m.point);
            drawn.push(vec![(x - 9.0, y - 9.0), (x + 9.0, y + 9.0)]);
            drawn.push(vec![(x - 9.0, y + 9.0), (x + 9.0, y - 9.0)]);
        }
        let dim = legend_size(&labels, 17)?;
        let order = [
            SeriesLabelPosition::UpperLeft,
            SeriesLabelPosition::UpperRight,
            SeriesLabelPosition::LowerLeft,
            SeriesLabelPosition::LowerRight,
        ];
        let (corner, _) = legend_corner_px(&drawn, (pw, ph), dim, &order);
        let (lx, ly) = label_origin(&corner, dim, (pw, ph));
        *legend_box = Some(Legend3 {
            plot: ((bx, by), (bx + pw as i32, by + ph as i32)),
            legend: (
                (bx + lx, by + ly),
                (bx + lx + dim.0 as i32, by + ly + dim.1 as i32),
            ),
        });
        chart
            .configure_series_labels()
            .position(corner)
            .label_font((FONT, 17))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .draw()
            .map_err(e2s)?;
    }
    // The 3D axes take no titles: draw each beside the edge plotters labels (the lowest on
    // the screen of the axis' bottom edges; the leftmost vertical edge for z), pushed away
    // from the box's centre.
    let plot = chart.plotting_area();
    let px = |p: (f64, f64, f64)| {
        let q = plot.map_coordinate(&p);
        (q.0 as f64, q.1 as f64)
    };
    let base = area.get_base_pixel();
    let (xm, ym) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let centre = px((xm, z0, ym));
    let lowest = |a: (f64, f64), b: (f64, f64)| if a.1 >= b.1 { a } else { b };
    let x_edge = lowest(px((xm, z0, y0)), px((xm, z0, y1)));
    let y_edge = lowest(px((x0, z0, ym)), px((x1, z0, ym)));
    let away = |m: (f64, f64), d: f64| {
        let (dx, dy) = (m.0 - centre.0, m.1 - centre.1);
        let n = (dx * dx + dy * dy).sqrt().max(1e-9);
        (m.0 + d * dx / n, m.1 + d * dy / n)
    };
    let z_top = [
        px((x0, z1, y0)),
        px((x0, z1, y1)),
        px((x1, z1, y0)),
        px((x1, z1, y1)),
    ]
    .into_iter()
    .fold((f64::INFINITY, 0.0), |a, b| if b.0 < a.0 { b } else { a });
    let style = TextStyle::from((FONT, 20).into_font())
        .color(&RGBColor(40, 40, 40))
        .pos(plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Center,
            plotters::style::text_anchor::VPos::Center,
        ));
    let name = |axis: &str, r: AxisRange| {
        if r.clipped {
            format!("{axis} (m, clipped to a span of {MAX_AXIS_SPAN:e})")
        } else {
            format!("{axis} (m)")
        }
    };
    for (text, at) in [
        (name("x", xr), away(x_edge, 80.0)),
        (name("y", yr), away(y_edge, 80.0)),
        (name("z", zr), (z_top.0, z_top.1 - 28.0)),
    ] {
        area.draw_text(&text, &style, (at.0 as i32 - base.0, at.1 as i32 - base.1))
            .map_err(e2s)?;
    }
    Ok(())
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    fig: &Figure,
    geometry: &mut Vec<PanelGeometry>,
    position_legend: &mut Option<Legend3>,
) -> DrawResult {
    root.fill(&WHITE).map_err(e2s)?;
    let root = root.titled(&fig.title, (FONT, 28)).map_err(e2s)?;
    match &fig.content {
        Content::Panels(panels) => {
            // Five panels or more go in two columns, so each keeps the height its axis
            // titles and ticks need.
            let cols = if panels.len() >= 5 { 2 } else { 1 };
            let areas = root.split_evenly((panels.len().max(1).div_ceil(cols), cols));
            for (a, p) in areas.iter().zip(panels) {
                draw_panel(a, p, geometry)?;
            }
        }
        Content::Position(pos) => {
            if pos.side.is_empty() {
                draw_3d(&root, pos, position_legend)?;
            } else {
                let (left, right) = root.split_horizontally(WIDTH * 11 / 20);
                draw_3d(&left, pos, position_legend)?;
                let areas = right.split_evenly((pos.side.len(), 1));
                for (a, p) in areas.iter().zip(&pos.side) {
                    draw_panel(a, p, geometry)?;
                }
            }
        }
    }
    root.present().map_err(e2s)?;
    Ok(())
}

/// Gives every SVG polyline round joins and caps, as [`RoundJoin`] draws the PNG's.
fn round_svg_joins(svg: &str) -> String {
    svg.replace(
        "<polyline fill=\"none\"",
        "<polyline fill=\"none\" stroke-linejoin=\"round\" stroke-linecap=\"round\"",
    )
}

/// Renders a figure as SVG text, with the geometry of its panels.
pub fn render_svg_with_geometry(fig: &Figure) -> Result<(String, Vec<PanelGeometry>), PlotError> {
    render_svg_full(fig).map(|(s, g, _)| (s, g))
}

/// The 3D legend box `(upper left, lower right)` in pixels, if any.
type LegendBox = Option<Legend3>;

/// Where the 3D view's legend went: rectangles `(upper left, lower right)` in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Legend3 {
    /// The 3D plot area (the legend is placed in one of its corners, 5 px in).
    pub plot: ((i32, i32), (i32, i32)),
    /// The legend box.
    pub legend: ((i32, i32), (i32, i32)),
}

fn render_svg_full(fig: &Figure) -> Result<(String, Vec<PanelGeometry>, LegendBox), PlotError> {
    register_fonts();
    let mut svg = String::new();
    let mut geometry = Vec::new();
    let mut legend = None;
    {
        let backend = SVGBackend::with_string(&mut svg, (WIDTH, HEIGHT));
        draw(backend.into_drawing_area(), fig, &mut geometry, &mut legend).map_err(|reason| {
            PlotError {
                name: fig.name.clone(),
                reason,
            }
        })?;
    }
    Ok((round_svg_joins(&svg), geometry, legend))
}

/// Renders a figure as SVG text.
pub fn render_svg(fig: &Figure) -> Result<String, PlotError> {
    render_svg_with_geometry(fig).map(|(s, _)| s)
}

/// Renders a figure as an RGB pixel buffer (`WIDTH × HEIGHT × 3`).
pub fn render_rgb(fig: &Figure) -> Result<Vec<u8>, PlotError> {
    register_fonts();
    let mut buf = vec![255u8; (WIDTH * HEIGHT * 3) as usize];
    {
        let backend = RoundJoin(BitMapBackend::with_buffer(&mut buf, (WIDTH, HEIGHT)));
        draw(backend.into_drawing_area(), fig, &mut Vec::new(), &mut None).map_err(|reason| {
            PlotError {
                name: fig.name.clone(),
                reason,
            }
        })?;
    }
    Ok(buf)
}

/// A figure rendered both ways from the same data.
#[derive(Debug, Clone)]
pub struct Rendered {
    /// The figure's file stem.
    pub name: String,
    /// The SVG text (also inlined in reports).
    pub svg: String,
    /// The PNG bytes.
    pub png: Vec<u8>,
    /// Where each 2D panel's data landed (the same in both renderings).
    pub panels: Vec<PanelGeometry>,
    /// The 3D view's plot area and legend box, if it has a legend.
    pub position_legend: Option<Legend3>,
}

/// Renders a figure as SVG and PNG; the caller writes them.
pub fn render(fig: &Figure) -> Result<Rendered, PlotError> {
    let (svg, panels, position_legend) = render_svg_full(fig)?;
    let rgb = render_rgb(fig)?;
    let png = encode_png(&rgb, WIDTH, HEIGHT).map_err(|reason| PlotError {
        name: fig.name.clone(),
        reason,
    })?;
    Ok(Rendered {
        name: fig.name.clone(),
        svg,
        png,
        panels,
        position_legend,
    })
}

fn encode_png(rgb: &[u8], w: u32, h: u32) -> Result<Vec<u8>, String> {
    use image::ImageEncoder;
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(rgb, w, h, image::ColorType::Rgb8)
        .map_err(|e| e.to_string())?;
    Ok(out)
}

/// A bitmap backend that draws thick polylines as separate segments joined by filled discs
/// (round joins), instead of plotters' single polygon, whose self-intersections at the
/// reversals of a decimated trace leave gaps and spikes. Everything else is passed through.
pub struct RoundJoin<'a>(pub BitMapBackend<'a>);

type BmErr<'a> = DrawingErrorKind<<BitMapBackend<'a> as DrawingBackend>::ErrorType>;

impl<'a> DrawingBackend for RoundJoin<'a> {
    type ErrorType = <BitMapBackend<'a> as DrawingBackend>::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.0.get_size()
    }
    fn ensure_prepared(&mut self) -> Result<(), BmErr<'a>> {
        self.0.ensure_prepared()
    }
    fn present(&mut self) -> Result<(), BmErr<'a>> {
        self.0.present()
    }
    fn draw_pixel(&mut self, point: BackendCoord, color: BackendColor) -> Result<(), BmErr<'a>> {
        self.0.draw_pixel(point, color)
    }
    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), BmErr<'a>> {
        self.0.draw_line(from, to, style)
    }
    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), BmErr<'a>> {
        self.0.draw_rect(upper_left, bottom_right, style, fill)
    }
    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), BmErr<'a>> {
        let w = style.stroke_width();
        if w <= 1 {
            return self.0.draw_path(path, style);
        }
        let color = style.color();
        let r = w / 2;
        let mut prev: Option<BackendCoord> = None;
        for p in path {
            if let Some(a) = prev
                && a != p
            {
                self.0.draw_line(a, p, style)?;
            }
            if prev != Some(p) {
                self.0.draw_circle(p, r, &color, true)?;
            }
            prev = Some(p);
        }
        Ok(())
    }
    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), BmErr<'a>> {
        self.0.draw_circle(center, radius, style, fill)
    }
    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), BmErr<'a>> {
        self.0.fill_polygon(vert, style)
    }
    fn draw_text<T: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &T,
        pos: BackendCoord,
    ) -> Result<(), BmErr<'a>> {
        self.0.draw_text(text, style, pos)
    }
    fn estimate_text_size<T: BackendTextStyle>(
        &self,
        text: &str,
        style: &T,
    ) -> Result<(u32, u32), BmErr<'a>> {
        self.0.estimate_text_size(text, style)
    }
    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), BmErr<'a>> {
        self.0.blit_bitmap(pos, size, src)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drawable(r: AxisRange) -> bool {
        r.lo.is_finite() && r.hi.is_finite() && r.lo < r.hi && r.hi - r.lo <= MAX_AXIS_SPAN
    }

    /// Every range comes out finite, ordered, non-empty and at most `MAX_AXIS_SPAN` wide:
    /// what plotters' tick computation needs to end.
    #[test]
    fn guarded_axes_are_drawable() {
        let m = f64::MAX;
        let cases = [
            (-1e308, 1e308),
            (-m, m),
            (f64::NEG_INFINITY, f64::INFINITY),
            (0.0, m),
            (m, m),
            (-m, -m),
            (f64::NAN, 1.0),
            (2.0, f64::NAN),
            (f64::NAN, f64::NAN),
            (5.0, 5.0),
            (0.0, 0.0),
            (3.0, -3.0),
            (0.0, 2e307),
            (-1.0, 1.0),
        ];
        for (lo, hi) in cases {
            let r = guard_axis(lo, hi);
            assert!(drawable(r), "({lo}, {hi}) -> {r:?}");
        }
        // Ranges that fit are kept exactly and not marked.
        assert_eq!(
            guard_axis(-1.0, 2.5),
            AxisRange {
                lo: -1.0,
                hi: 2.5,
                clipped: false
            }
        );
        assert!(!guard_axis(-4e306, 4e306).clipped);
        // Wider ones are clipped around their centre, and marked.
        let r = guard_axis(-1e308, 1e308);
        assert!(r.clipped && r.lo == -0.5 * MAX_AXIS_SPAN && r.hi == 0.5 * MAX_AXIS_SPAN);
        let r = guard_axis(0.0, 1e308);
        assert!(r.clipped && (0.5 * r.lo + 0.5 * r.hi - 5e307).abs() < 1e292);
        // The padded bounds of extreme data never overflow to infinity.
        let (lo, hi) = bounds([-1e308, 1e308, f64::NAN, f64::INFINITY].into_iter());
        assert!(lo.is_finite() && hi.is_finite());
        let (lo, hi) = widen(
            lo,
            hi,
            Some(MinSpan {
                absolute: 1.0,
                relative: 0.5,
            }),
        );
        assert!(drawable(guard_axis(lo, hi)));
    }

    /// A figure whose data span more than `f64::MAX` is drawn (with clipped axes, said in
    /// the title), not left looping in the tick computation.
    #[test]
    fn figures_of_extreme_values_render() {
        let panel = Panel::new(
            "extreme",
            "t",
            "x",
            vec![Series::line(
                "x",
                PALETTE[0],
                vec![(0.0, -1e308), (1.0, 1e308), (2.0, 0.0)],
            )],
        );
        let fig = Figure {
            name: "extreme".into(),
            title: "extreme".into(),
            content: Content::Panels(vec![panel]),
        };
        let svg = render_svg(&fig).unwrap();
        assert!(
            svg.contains("clipped"),
            "the title says the axis is clipped"
        );
        let pos = Figure {
            name: "pos".into(),
            title: "pos".into(),
            content: Content::Position(Position {
                paths: vec![Path3 {
                    label: "p".into(),
                    color: PALETTE[0],
                    dashed: false,
                    points: vec![(0.0, 0.0, -1e308), (1.0, 1e308, 1e308)],
                }],
                markers: Vec::new(),
                side: Vec::new(),
            }),
        };
        assert!(render_svg(&pos).is_ok());
    }
}
