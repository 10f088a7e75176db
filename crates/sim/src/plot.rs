//! Figures with plotters (SVG): cost against k, agent paths over a
//! partition.

use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;
use swarmtrack_core::Area;

static FONT: Once = Once::new();

/// The bundled DejaVu Sans (see `assets/DejaVuSans-LICENSE.txt`), registered
/// as `sans-serif` for plotters' text layout.
fn ensure_font() {
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../assets/DejaVuSans.ttf");
        // registering a valid bundled font cannot fail; if it did, text
        // would be missing from the figures, not the run
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, bytes);
    });
}

/// An error while drawing a figure.
#[derive(Debug, thiserror::Error)]
#[error("plot {path}: {message}")]
pub struct PlotError {
    /// File being drawn.
    pub path: String,
    /// What went wrong.
    pub message: String,
}

fn err(path: &Path, e: impl std::fmt::Display) -> PlotError {
    PlotError { path: path.display().to_string(), message: e.to_string() }
}

/// A qualitative palette (distinct hues, readable on white).
pub const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Colour `i` of [`PALETTE`], cycling.
pub fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// One named line of a line chart.
pub struct Series<'a> {
    /// Legend label.
    pub label: &'a str,
    /// `(x, y)` points.
    pub points: &'a [(f64, f64)],
}

/// How a chart's axes are scaled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    /// Both linear.
    Linear,
    /// Logarithmic y.
    LogY,
    /// Both logarithmic.
    LogLog,
}

/// A line chart: one line per series (with point markers), legend, axis
/// labels, title. Points that a logarithmic axis cannot show are left out.
///
/// # Errors
/// [`PlotError`] if the file cannot be written.
pub fn line_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
    scale: Scale,
) -> Result<(), PlotError> {
    ensure_font();
    let (log_x, log_y) = match scale {
        Scale::Linear => (false, false),
        Scale::LogY => (false, true),
        Scale::LogLog => (true, true),
    };
    let shown = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite() && (!log_x || p.0 > 0.0) && (!log_y || p.1 > 0.0);
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for p in series.iter().flat_map(|s| s.points.iter()).filter(|p| shown(p)) {
        x0 = x0.min(p.0);
        x1 = x1.max(p.0);
        y0 = y0.min(p.1);
        y1 = y1.max(p.1);
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (1.0, 2.0, 1.0, 2.0);
    }
    if x1 <= x0 {
        x1 = if log_x { x0 * 10.0 } else { x0 + 1.0 };
    }
    if y1 <= y0 {
        y1 = if log_y { y0 * 10.0 } else { y0 + y0.abs().max(1.0) };
    }
    let (ylo, yhi) = if log_y { (y0 / 1.3, y1 * 1.3) } else { (y0 - 0.05 * (y1 - y0), y1 + 0.05 * (y1 - y0)) };
    let (xlo, xhi) = if log_x { (x0 / 1.15, x1 * 1.15) } else { (x0, x1) };
    let root = SVGBackend::new(path, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let mut builder = ChartBuilder::on(&root);
    builder.caption(title, ("sans-serif", 22)).margin(12).x_label_area_size(48).y_label_area_size(80);
    macro_rules! draw {
        ($chart:expr) => {{
            let mut chart = $chart.map_err(|e| err(path, e))?;
            chart
                .configure_mesh()
                .x_desc(x_label)
                .y_desc(y_label)
                .label_style(("sans-serif", 14))
                .draw()
                .map_err(|e| err(path, e))?;
            for (i, s) in series.iter().enumerate() {
                let c = colour(i);
                let line: Vec<(f64, f64)> = s.points.iter().copied().filter(|p| shown(p)).collect();
                chart
                    .draw_series(LineSeries::new(line.clone(), c.stroke_width(2)))
                    .map_err(|e| err(path, e))?
                    .label(s.label)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
                if line.len() <= 40 {
                    chart.draw_series(line.iter().map(|p| Circle::new(*p, 3, c.filled()))).map_err(|e| err(path, e))?;
                }
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 14))
                .draw()
                .map_err(|e| err(path, e))?;
        }};
    }
    match (log_x, log_y) {
        (false, false) => draw!(builder.build_cartesian_2d(xlo..xhi, ylo..yhi)),
        (false, true) => draw!(builder.build_cartesian_2d(xlo..xhi, (ylo..yhi).log_scale())),
        (true, false) => draw!(builder.build_cartesian_2d((xlo..xhi).log_scale(), ylo..yhi)),
        (true, true) => draw!(builder.build_cartesian_2d((xlo..xhi).log_scale(), (ylo..yhi).log_scale())),
    }
    root.present().map_err(|e| err(path, e))?;
    Ok(())
}

/// What a partition figure shows.
pub struct PartitionFigure<'a> {
    /// Title (names the scenario).
    pub title: &'a str,
    /// The rectangle `Q`.
    pub area: Area,
    /// Each agent's region as convex rings.
    pub regions: &'a [Vec<Vec<[f64; 2]>>],
    /// Each agent's path `[E, N, h]` (may be a single point).
    pub paths: &'a [Vec<[f64; 3]>],
    /// Target positions.
    pub targets: &'a [[f64; 2]],
    /// For each target, the region holding it (colours the marker).
    pub assignment: Option<&'a [Option<usize>]>,
}

/// Agent paths over the regions: regions filled in distinct colours with
/// their outlines, paths as lines (start: circle, end: triangle with the
/// agent's index), targets as crosses in the colour of their region.
///
/// # Errors
/// [`PlotError`] if the file cannot be written.
pub fn partition_figure(path: &Path, fig: &PartitionFigure<'_>) -> Result<(), PlotError> {
    ensure_font();
    let q = fig.area;
    let root = SVGBackend::new(path, (820, 820)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(fig.title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(56)
        .build_cartesian_2d(q.e_min..q.e_max, q.n_min..q.n_max)
        .map_err(|e| err(path, e))?;
    chart
        .configure_mesh()
        .x_desc("East E (m)")
        .y_desc("North N (m)")
        .label_style(("sans-serif", 14))
        .disable_mesh()
        .draw()
        .map_err(|e| err(path, e))?;
    for (i, region) in fig.regions.iter().enumerate() {
        let c = colour(i);
        for ring in region {
            let pts: Vec<(f64, f64)> = ring.iter().map(|p| (p[0], p[1])).collect();
            chart.draw_series(std::iter::once(Polygon::new(pts, c.mix(0.22).filled()))).map_err(|e| err(path, e))?;
        }
    }
    // region outlines: the pieces of a region dissolved into its border
    for (i, region) in fig.regions.iter().enumerate() {
        let c = colour(i);
        let outline = swarmtrack_assign::Region::from_rings(region).dissolved();
        for poly in &outline.0 {
            for ring in std::iter::once(poly.exterior()).chain(poly.interiors()) {
                let pts: Vec<(f64, f64)> = ring.0.iter().map(|p| (p.x, p.y)).collect();
                chart
                    .draw_series(std::iter::once(PathElement::new(pts, c.mix(0.9).stroke_width(2))))
                    .map_err(|e| err(path, e))?;
            }
        }
    }
    for (q_idx, t) in fig.targets.iter().enumerate() {
        let c = fig.assignment.and_then(|a| a.get(q_idx).copied().flatten()).map(colour).unwrap_or(BLACK);
        chart.draw_series(std::iter::once(Cross::new((t[0], t[1]), 4, c.stroke_width(2)))).map_err(|e| err(path, e))?;
    }
    for (i, p) in fig.paths.iter().enumerate() {
        let c = colour(i);
        let pts: Vec<(f64, f64)> = p.iter().map(|x| (x[0], x[1])).collect();
        chart.draw_series(LineSeries::new(pts.clone(), c.stroke_width(2))).map_err(|e| err(path, e))?;
        if let Some(s) = pts.first() {
            chart.draw_series(std::iter::once(Circle::new(*s, 5, c.stroke_width(2)))).map_err(|e| err(path, e))?;
        }
        if let Some(e) = pts.last() {
            chart.draw_series(std::iter::once(TriangleMarker::new(*e, 9, c.filled()))).map_err(|e| err(path, e))?;
            chart
                .draw_series(std::iter::once(TriangleMarker::new(*e, 9, BLACK.stroke_width(1))))
                .map_err(|e| err(path, e))?;
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("{i}"),
                    (e.0 + 0.012 * q.width(), e.1 + 0.012 * q.height()),
                    ("sans-serif", 15).into_font().color(&BLACK),
                )))
                .map_err(|e| err(path, e))?;
        }
    }
    root.present().map_err(|e| err(path, e))?;
    Ok(())
}
