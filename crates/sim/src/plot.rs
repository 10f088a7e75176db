//! Figures with plotters, as SVG or PNG (chosen by the file's extension):
//! line charts (cost or H against k for several runs on one axis, study
//! curves on linear or logarithmic axes), grouped bar charts, and agent
//! paths over a partition (regions filled per agent, targets and agents
//! marked), for the final partition or any chosen step.

use plotters::coord::Shift;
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

/// The file formats a figure can be written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Scalable vector graphics (`.svg`).
    Svg,
    /// Portable network graphics (`.png`), rendered at 1x.
    Png,
}

impl Format {
    /// The format named by `path`'s extension.
    ///
    /// # Errors
    /// [`PlotError`] for any other extension.
    pub fn of(path: &Path) -> Result<Self, PlotError> {
        match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
            Some("svg") => Ok(Format::Svg),
            Some("png") => Ok(Format::Png),
            _ => Err(err(path, "a figure is written as .svg or .png")),
        }
    }
}

/// Draws with `$draw(root, path, args...)` on the backend `path`'s
/// extension names.
macro_rules! on_backend {
    ($path:expr, $size:expr, $draw:ident $(, $arg:expr)*) => {{
        let path: &Path = $path;
        match Format::of(path)? {
            Format::Svg => $draw(SVGBackend::new(path, $size).into_drawing_area(), path $(, $arg)*),
            Format::Png => $draw(BitMapBackend::new(path, $size).into_drawing_area(), path $(, $arg)*),
        }
    }};
}

/// Colour `i` of the shared palette ([`crate::palette::RGB`]), cycling.
pub fn colour(i: usize) -> RGBColor {
    let (r, g, b) = crate::palette::RGB[i % crate::palette::RGB.len()];
    RGBColor(r, g, b)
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
/// SVG or PNG by `path`'s extension.
///
/// # Errors
/// [`PlotError`] if the file cannot be written or its extension is neither.
pub fn line_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
    scale: Scale,
) -> Result<(), PlotError> {
    ensure_font();
    on_backend!(path, (900, 560), draw_line_chart, title, x_label, y_label, series, scale)
}

/// The figure most runs and studies draw: [`line_chart`] of the cost J-bar
/// (2.8) against the time step `k`, linear axes.
///
/// # Errors
/// As [`line_chart`].
pub fn cost_chart(path: &Path, title: &str, series: &[Series<'_>]) -> Result<(), PlotError> {
    line_chart(path, title, "time step k", "cost J-bar (m^2)", series, Scale::Linear)
}

fn draw_line_chart<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
    scale: Scale,
) -> Result<(), PlotError> {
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
                    .draw_series(segments(&line, c.stroke_width(2)))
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
    /// For each agent, whether it is out of the team at the figure's step
    /// (departed or not yet arrived); empty: every agent is in.
    pub away: &'a [bool],
}

/// Agent paths over the regions: regions filled in distinct colours with
/// their outlines, paths as lines (start: circle, end: triangle with the
/// agent's index), targets as crosses in the colour of their region. An
/// agent away from the team ends in a hollow grey square, its path faded,
/// and its label says "away". SVG or PNG by `path`'s extension.
///
/// # Errors
/// [`PlotError`] if the file cannot be written or its extension is neither.
pub fn partition_figure(path: &Path, fig: &PartitionFigure<'_>) -> Result<(), PlotError> {
    ensure_font();
    on_backend!(path, (820, 820), draw_partition, fig)
}

fn draw_partition<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    path: &Path,
    fig: &PartitionFigure<'_>,
) -> Result<(), PlotError> {
    let q = fig.area;
    // about two pixels of the 820 x 820 figure, in metres
    let px = 2.5 * q.width().max(q.height()) / 760.0;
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
                let pts = thin(ring.0.iter().map(|p| (p.x, p.y)), px);
                chart.draw_series(segments(&pts, c.mix(0.9).stroke_width(2))).map_err(|e| err(path, e))?;
            }
        }
    }
    for (q_idx, t) in fig.targets.iter().enumerate() {
        let c = fig.assignment.and_then(|a| a.get(q_idx).copied().flatten()).map(colour).unwrap_or(BLACK);
        chart.draw_series(std::iter::once(Cross::new((t[0], t[1]), 4, c.stroke_width(2)))).map_err(|e| err(path, e))?;
    }
    for (i, p) in fig.paths.iter().enumerate() {
        let c = colour(i);
        let away = fig.away.get(i).copied().unwrap_or(false);
        let pts = thin(p.iter().map(|x| (x[0], x[1])), px);
        let line = if away { c.mix(0.35).stroke_width(1) } else { c.stroke_width(2) };
        chart.draw_series(segments(&pts, line)).map_err(|e| err(path, e))?;
        if let Some(s) = pts.first() {
            chart.draw_series(std::iter::once(Circle::new(*s, 5, c.stroke_width(2)))).map_err(|e| err(path, e))?;
        }
        if let Some(e) = pts.last() {
            let grey = RGBColor(110, 110, 110);
            let (label, colour) = if away {
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(e.0 - 2.2 * px, e.1 - 2.2 * px), (e.0 + 2.2 * px, e.1 + 2.2 * px)],
                        grey.stroke_width(2),
                    )))
                    .map_err(|e| err(path, e))?;
                (format!("{i} away"), grey)
            } else {
                // a black triangle under a smaller coloured one: an outline
                // that both backends draw alike
                chart
                    .draw_series(std::iter::once(TriangleMarker::new(*e, 11, BLACK.filled())))
                    .map_err(|e| err(path, e))?;
                chart.draw_series(std::iter::once(TriangleMarker::new(*e, 8, c.filled()))).map_err(|e| err(path, e))?;
                (format!("{i}"), BLACK)
            };
            chart
                .draw_series(std::iter::once(Text::new(
                    label,
                    (e.0 + 0.012 * q.width(), e.1 + 0.012 * q.height()),
                    ("sans-serif", 15).into_font().color(&colour),
                )))
                .map_err(|e| err(path, e))?;
        }
    }
    root.present().map_err(|e| err(path, e))?;
    Ok(())
}

/// One group of bars: a value per category.
pub struct BarGroup<'a> {
    /// Legend label.
    pub label: &'a str,
    /// One value per category (NaN: no bar).
    pub values: &'a [f64],
}

/// A grouped bar chart: one cluster per category, one bar per group in
/// the group's colour, with a legend. SVG or PNG by `path`'s extension.
///
/// # Errors
/// [`PlotError`] if the file cannot be written or its extension is neither.
pub fn bar_chart(
    path: &Path,
    title: &str,
    y_label: &str,
    categories: &[&str],
    groups: &[BarGroup<'_>],
) -> Result<(), PlotError> {
    ensure_font();
    on_backend!(path, (900, 560), draw_bar_chart, title, y_label, categories, groups)
}

fn draw_bar_chart<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    path: &Path,
    title: &str,
    y_label: &str,
    categories: &[&str],
    groups: &[BarGroup<'_>],
) -> Result<(), PlotError> {
    let top = groups.iter().flat_map(|g| g.values.iter()).copied().filter(|v| v.is_finite()).fold(0.0, f64::max);
    let bottom = groups.iter().flat_map(|g| g.values.iter()).copied().filter(|v| v.is_finite()).fold(0.0, f64::min);
    let (y0, y1) = if top > bottom { (bottom, top * 1.1 - bottom * 0.1) } else { (0.0, 1.0) };
    let n = categories.len().max(1);
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d(-0.5..(n as f64 - 0.5), y0..y1)
        .map_err(|e| err(path, e))?;
    let names: Vec<String> = categories.iter().map(|c| c.to_string()).collect();
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n)
        .x_label_formatter(&|x| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 {
                names.get(i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_desc(y_label)
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|e| err(path, e))?;
    let width = 0.8 / groups.len().max(1) as f64;
    for (g, group) in groups.iter().enumerate() {
        let c = colour(g);
        let bars = group.values.iter().enumerate().filter(|(_, v)| v.is_finite()).map(|(i, &v)| {
            let x0 = i as f64 - 0.4 + g as f64 * width;
            Rectangle::new([(x0, 0.0_f64.max(y0)), (x0 + 0.9 * width, v)], c.filled())
        });
        chart
            .draw_series(bars)
            .map_err(|e| err(path, e))?
            .label(group.label)
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 16, y + 6)], c.filled()));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(|e| err(path, e))?;
    root.present().map_err(|e| err(path, e))?;
    Ok(())
}

/// A polyline as separate two-point segments. plotters' wide-line
/// rasteriser joins consecutive segments by intersecting their offset
/// edges, which at a near-reversal lands far from the line and draws a
/// spike across a bitmap; single segments have no joins.
fn segments(pts: &[(f64, f64)], style: ShapeStyle) -> impl Iterator<Item = PathElement<(f64, f64)>> + '_ {
    pts.windows(2).map(move |w| PathElement::new(vec![w[0], w[1]], style))
}

/// Drops points closer than `min_step` to the last kept one (the last point
/// is always kept): plotters' wide-line rasteriser divides by the length of
/// each segment in pixels, so a segment shorter than a pixel draws a stray
/// line across a bitmap.
fn thin(points: impl Iterator<Item = (f64, f64)>, min_step: f64) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    let mut last_dropped = None;
    for p in points.filter(|p| p.0.is_finite() && p.1.is_finite()) {
        match out.last() {
            Some(q) if (p.0 - q.0).hypot(p.1 - q.1) < min_step => last_dropped = Some(p),
            _ => {
                out.push(p);
                last_dropped = None;
            }
        }
    }
    if let Some(p) = last_dropped {
        // keep the end: replace the last kept point when they are too close
        if out.len() > 1 {
            out.pop();
        }
        out.push(p);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thinning_keeps_ends_and_drops_sub_pixel_steps() {
        let pts = [(0.0, 0.0), (0.1, 0.0), (1.0, 0.0), (1.05, 0.0), (2.0, 0.0), (2.01, 0.0)];
        let t = thin(pts.into_iter(), 0.5);
        assert_eq!(t, vec![(0.0, 0.0), (1.0, 0.0), (2.01, 0.0)]);
        for w in t.windows(2) {
            assert!((w[1].0 - w[0].0).hypot(w[1].1 - w[0].1) >= 0.5);
        }
        assert_eq!(thin([(3.0, 3.0)].into_iter(), 1.0), vec![(3.0, 3.0)]);
    }

    #[test]
    fn format_follows_the_extension() {
        assert_eq!(Format::of(Path::new("a/b.svg")).unwrap(), Format::Svg);
        assert_eq!(Format::of(Path::new("b.PNG")).unwrap(), Format::Png);
        let e = Format::of(Path::new("b.jpg")).unwrap_err();
        assert!(e.to_string().contains("b.jpg"), "{e}");
    }
}
