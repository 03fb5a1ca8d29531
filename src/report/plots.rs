//! Figures: a small description (`Figure` of `Panel`s of `Series`, or a 3D path plot)
//! rendered by plotters to SVG text and PNG files, with an embedded DejaVu Sans font.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

use std::sync::Once;

/// Width of every figure (px).
pub const WIDTH: u32 = 1200;
/// Height of every figure (px).
pub const HEIGHT: u32 = 800;
/// The font family name registered for the figures.
const FONT: &str = "sans-serif";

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

/// One set of axes.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Panel title (may be empty).
    pub title: String,
    /// x-axis title with units.
    pub x_label: String,
    /// y-axis title with units.
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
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

/// What a figure shows.
#[derive(Debug, Clone)]
pub enum Content {
    /// Panels stacked vertically.
    Panels(Vec<Panel>),
    /// A 3D position plot.
    Position3d(Vec<Path3>),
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
    (lo - pad, hi + pad)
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

fn e2s<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

fn draw_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, p: &Panel) -> DrawResult {
    let (x0, x1) = bounds(p.series.iter().flat_map(|s| s.points.iter().map(|q| q.0)));
    let (y0, y1) = bounds(p.series.iter().flat_map(|s| s.points.iter().map(|q| q.1)));
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, (FONT, 24))
        .margin(14)
        .x_label_area_size(56)
        .y_label_area_size(104)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(e2s)?;
    chart
        .configure_mesh()
        .x_desc(p.x_label.as_str())
        .y_desc(p.y_label.as_str())
        .x_label_formatter(&|v| tick(*v, x1 - x0))
        .y_label_formatter(&|v| tick(*v, y1 - y0))
        .axis_desc_style((FONT, 22))
        .label_style((FONT, 18))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()
        .map_err(e2s)?;
    for s in &p.series {
        let style = ShapeStyle {
            color: s.color.to_rgba(),
            filled: false,
            stroke_width: 2,
        };
        let pts = decimate(&s.points, 1500);
        let color = s.color;
        let legend = move |(x, y): (i32, i32)| {
            PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(3))
        };
        if s.dashed {
            chart
                .draw_series(DashedLineSeries::new(pts.clone(), 10, 6, style))
                .map_err(e2s)?
                .label(s.label.as_str())
                .legend(legend);
        } else {
            chart
                .draw_series(LineSeries::new(pts.clone(), style))
                .map_err(e2s)?
                .label(s.label.as_str())
                .legend(legend);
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
    if p.series.iter().any(|s| !s.label.is_empty()) {
        chart
            .configure_series_labels()
            .position(emptiest_corner(p, (x0, x1), (y0, y1)))
            .label_font((FONT, 18))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .draw()
            .map_err(e2s)?;
    }
    Ok(())
}

/// The legend corner with the fewest data points near it.
fn emptiest_corner(p: &Panel, (x0, x1): (f64, f64), (y0, y1): (f64, f64)) -> SeriesLabelPosition {
    let corners = [
        (SeriesLabelPosition::UpperRight, 1.0, 1.0),
        (SeriesLabelPosition::UpperLeft, 0.0, 1.0),
        (SeriesLabelPosition::LowerRight, 1.0, 0.0),
        (SeriesLabelPosition::LowerLeft, 0.0, 0.0),
    ];
    let count = |cx: f64, cy: f64| {
        p.series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|(x, y)| {
                let u = (x - x0) / (x1 - x0);
                let v = (y - y0) / (y1 - y0);
                (u - cx).abs() < 0.3 && (v - cy).abs() < 0.35
            })
            .count()
    };
    let mut best = (SeriesLabelPosition::UpperRight, usize::MAX);
    for (pos, cx, cy) in corners {
        let n = count(cx, cy);
        if n < best.1 {
            best = (pos, n);
        }
    }
    best.0
}

fn draw_3d<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, paths: &[Path3]) -> DrawResult {
    let (x0, x1) = bounds(paths.iter().flat_map(|p| p.points.iter().map(|q| q.0)));
    let (y0, y1) = bounds(paths.iter().flat_map(|p| p.points.iter().map(|q| q.1)));
    let (z0, z1) = bounds(paths.iter().flat_map(|p| p.points.iter().map(|q| q.2)));
    // plotters' 3D y axis is vertical: map (x, y, z) -> (x, z, y).
    let mut chart = ChartBuilder::on(area)
        .margin(30)
        .build_cartesian_3d(x0..x1, z0..z1, y0..y1)
        .map_err(e2s)?;
    chart.with_projection(|mut pb| {
        pb.yaw = 0.6;
        pb.pitch = 0.35;
        pb.scale = 0.85;
        pb.into_matrix()
    });
    chart
        .configure_axes()
        .label_style((FONT, 16))
        .light_grid_style(RGBColor(225, 225, 225))
        .max_light_lines(4)
        .draw()
        .map_err(e2s)?;
    for p in paths {
        let style = ShapeStyle {
            color: p.color.to_rgba(),
            filled: false,
            stroke_width: 2,
        };
        let color = p.color;
        let legend = move |(x, y): (i32, i32)| {
            PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(3))
        };
        let step = (p.points.len() / 3000).max(1);
        let mut pts: Vec<(f64, f64, f64)> = p
            .points
            .iter()
            .step_by(step)
            .map(|&(x, y, z)| (x, z, y))
            .collect();
        if let Some(&(x, y, z)) = p.points.last() {
            pts.push((x, z, y));
        }
        if p.dashed {
            chart
                .draw_series(DashedLineSeries::new(pts, 10, 6, style))
                .map_err(e2s)?
                .label(p.label.as_str())
                .legend(legend);
        } else {
            chart
                .draw_series(LineSeries::new(pts, style))
                .map_err(e2s)?
                .label(p.label.as_str())
                .legend(legend);
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font((FONT, 18))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .draw()
        .map_err(e2s)?;
    // The 3D axes take no titles: name them in a corner note.
    area.draw_text(
        "axes: x (m), y (m), z (m, vertical)",
        &(FONT, 18).into_font().color(&RGBColor(60, 60, 60)),
        (20, area.dim_in_pixel().1 as i32 - 30),
    )
    .map_err(e2s)?;
    Ok(())
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, fig: &Figure) -> DrawResult {
    root.fill(&WHITE).map_err(e2s)?;
    let root = root.titled(&fig.title, (FONT, 28)).map_err(e2s)?;
    match &fig.content {
        Content::Panels(panels) => {
            let areas = root.split_evenly((panels.len().max(1), 1));
            for (a, p) in areas.iter().zip(panels) {
                draw_panel(a, p)?;
            }
        }
        Content::Position3d(paths) => draw_3d(&root, paths)?,
    }
    root.present().map_err(e2s)?;
    Ok(())
}

/// Renders a figure as SVG text.
pub fn render_svg(fig: &Figure) -> Result<String, PlotError> {
    register_fonts();
    let mut svg = String::new();
    {
        let backend = SVGBackend::with_string(&mut svg, (WIDTH, HEIGHT));
        draw(backend.into_drawing_area(), fig).map_err(|reason| PlotError {
            name: fig.name.clone(),
            reason,
        })?;
    }
    Ok(svg)
}

/// Renders a figure as an RGB pixel buffer (`WIDTH × HEIGHT × 3`).
pub fn render_rgb(fig: &Figure) -> Result<Vec<u8>, PlotError> {
    register_fonts();
    let mut buf = vec![255u8; (WIDTH * HEIGHT * 3) as usize];
    {
        let backend = BitMapBackend::with_buffer(&mut buf, (WIDTH, HEIGHT));
        draw(backend.into_drawing_area(), fig).map_err(|reason| PlotError {
            name: fig.name.clone(),
            reason,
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
}

/// Renders a figure as SVG and PNG; the caller writes them.
pub fn render(fig: &Figure) -> Result<Rendered, PlotError> {
    let svg = render_svg(fig)?;
    let rgb = render_rgb(fig)?;
    let png = encode_png(&rgb, WIDTH, HEIGHT).map_err(|reason| PlotError {
        name: fig.name.clone(),
        reason,
    })?;
    Ok(Rendered {
        name: fig.name.clone(),
        svg,
        png,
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
