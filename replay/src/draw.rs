//! Pure drawing: PNG figures with plotters and the embedded DejaVu Sans font (trajectories with
//! targets and heading ticks, time-series panels), from figure descriptions that know nothing of
//! logs, statistics or simulations.
//!
//! Nothing here reads system fonts: the font bytes are compiled in and registered with plotters'
//! `ab_glyph` backend on first use, so a fresh machine draws the same pixels.

use std::path::Path;
use std::sync::OnceLock;

use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

/// The family name the embedded font is registered under.
pub const FONT: &str = "sans-serif";

static FONT_BYTES: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static FONT_READY: OnceLock<bool> = OnceLock::new();

fn ensure_font() -> Result<(), FigureError> {
    let ok = *FONT_READY.get_or_init(|| register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok());
    if ok {
        Ok(())
    } else {
        Err(FigureError::Font)
    }
}

/// Why a figure could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    /// The embedded font did not load.
    #[error("the embedded font replay/assets/DejaVuSans.ttf could not be loaded")]
    Font,
    /// plotters failed (drawing or writing the PNG).
    #[error("drawing {path}: {message}")]
    Draw { path: String, message: String },
}

fn draw_err(path: &Path) -> impl Fn(String) -> FigureError + '_ {
    move |message| FigureError::Draw {
        path: path.display().to_string(),
        message,
    }
}

/// Ten well-separated colours (matplotlib's tab10), reused in order for vehicles.
const TAB10: [RGBColor; 10] = [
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

/// The colour of series `index` (the same vehicle gets the same colour in every figure).
pub fn series_color(index: usize) -> RGBColor {
    TAB10[index % TAB10.len()]
}

/// One vehicle's path: points and, optionally, the heading at each point.
#[derive(Debug, Clone, Default)]
pub struct PathSeries {
    /// Legend label.
    pub label: String,
    /// (x, y) in metres.
    pub points: Vec<(f64, f64)>,
    /// Yaw at each point (rad, counter-clockwise from east); empty for no heading ticks.
    pub headings: Vec<f64>,
}

/// A plan view: vehicle paths, target points, target tracks and reference circles.
#[derive(Debug, Clone, Default)]
pub struct TrajectoryFigure {
    /// Caption above the plot.
    pub title: String,
    /// The vehicles' paths.
    pub paths: Vec<PathSeries>,
    /// Target points where they start (drawn light).
    pub targets_start: Vec<(f64, f64)>,
    /// Target points where they end (drawn dark); leave empty when they do not move.
    pub targets_end: Vec<(f64, f64)>,
    /// Tracks of moving targets or group centroids.
    pub target_tracks: Vec<Vec<(f64, f64)>>,
    /// Reference circles (centre, radius), drawn thin and grey.
    pub circles: Vec<((f64, f64), f64)>,
    /// Draw a heading tick every this many points (like the paper's Fig. 4b); None for none.
    pub heading_every: Option<usize>,
    /// Length of a heading tick, m (0 picks 3 % of the plot width).
    pub heading_length: f64,
}

/// At most this many target points are drawn per set (a deterministic stride thins the rest).
pub const MAX_DRAWN_TARGETS: usize = 20_000;

/// The step that thins `len` points to at most `max` drawn (1: keep all).
pub fn stride(len: usize, max: usize) -> usize {
    len.div_ceil(max.max(1)).max(1)
}

fn thinned(points: &[(f64, f64)]) -> impl Iterator<Item = &(f64, f64)> {
    points
        .iter()
        .step_by(stride(points.len(), MAX_DRAWN_TARGETS))
}

/// Bounds (x0, x1, y0, y1) of everything in the figure, padded, with equal scales for the pixel size.
fn plan_bounds(fig: &TrajectoryFigure, plot_w: f64, plot_h: f64) -> (f64, f64, f64, f64) {
    let mut x0 = f64::INFINITY;
    let mut x1 = f64::NEG_INFINITY;
    let mut y0 = f64::INFINITY;
    let mut y1 = f64::NEG_INFINITY;
    let mut add = |x: f64, y: f64| {
        if x.is_finite() && y.is_finite() {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    };
    for p in &fig.paths {
        for &(x, y) in &p.points {
            add(x, y);
        }
    }
    for &(x, y) in fig.targets_start.iter().chain(&fig.targets_end) {
        add(x, y);
    }
    for t in &fig.target_tracks {
        for &(x, y) in t {
            add(x, y);
        }
    }
    for &((x, y), r) in &fig.circles {
        add(x - r, y - r);
        add(x + r, y + r);
    }
    if !x0.is_finite() {
        return (-1.0, 1.0, -1.0, 1.0);
    }
    let pad = 0.05 * (x1 - x0).max(y1 - y0).max(1.0);
    let (mut x0, mut x1, mut y0, mut y1) = (x0 - pad, x1 + pad, y0 - pad, y1 + pad);
    // Equal metres per pixel on both axes, so circles look round.
    let scale = ((x1 - x0) / plot_w).max((y1 - y0) / plot_h);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    x0 = cx - scale * plot_w / 2.0;
    x1 = cx + scale * plot_w / 2.0;
    y0 = cy - scale * plot_h / 2.0;
    y1 = cy + scale * plot_h / 2.0;
    (x0, x1, y0, y1)
}

/// Draws a plan view to a PNG of `size` pixels.
pub fn draw_trajectories(
    out: &Path,
    fig: &TrajectoryFigure,
    size: (u32, u32),
) -> Result<(), FigureError> {
    ensure_font()?;
    let err = draw_err(out);
    let e = |x: &dyn std::fmt::Display| err(x.to_string());
    let root = BitMapBackend::new(out, size).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;

    let label_area = 60u32;
    let caption = 30u32;
    let plot_w = size.0.saturating_sub(label_area + 20).max(10) as f64;
    let plot_h = size.1.saturating_sub(label_area + caption + 20).max(10) as f64;
    let (x0, x1, y0, y1) = plan_bounds(fig, plot_w, plot_h);

    let mut chart = ChartBuilder::on(&root)
        .caption(&fig.title, (FONT, 22))
        .margin(10)
        .x_label_area_size(label_area)
        .y_label_area_size(label_area)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .x_desc("x east (m)")
        .y_desc("y north (m)")
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 16))
        .max_light_lines(1)
        .light_line_style(RGBColor(242, 242, 242))
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()
        .map_err(|x| e(&x))?;

    for &((cx, cy), r) in &fig.circles {
        let circle: Vec<(f64, f64)> = (0..=180)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 180.0;
                (cx + r * a.cos(), cy + r * a.sin())
            })
            .collect();
        chart
            .draw_series(std::iter::once(PathElement::new(
                circle,
                RGBColor(160, 160, 160).stroke_width(1),
            )))
            .map_err(|x| e(&x))?;
    }

    let start_color = RGBColor(150, 150, 150);
    chart
        .draw_series(thinned(&fig.targets_start).map(|&p| Circle::new(p, 2, start_color.filled())))
        .map_err(|x| e(&x))?;
    for track in &fig.target_tracks {
        chart
            .draw_series(std::iter::once(PathElement::new(
                track.clone(),
                BLACK.stroke_width(1),
            )))
            .map_err(|x| e(&x))?;
    }
    chart
        .draw_series(thinned(&fig.targets_end).map(|&p| Circle::new(p, 2, BLACK.filled())))
        .map_err(|x| e(&x))?;

    let tick_len = if fig.heading_length > 0.0 {
        fig.heading_length
    } else {
        0.03 * (x1 - x0)
    };
    // One pixel in data units along each axis.
    let pixel = ((x1 - x0) / plot_w, (y1 - y0) / plot_h);
    for (i, path) in fig.paths.iter().enumerate() {
        let color = series_color(i);
        // One element per segment: plotters joins a wide polyline with unbounded miters, so a
        // noisy path that doubles back drew long spikes across the figure.
        let drawn = chart
            .draw_series(
                simplified(&path.points, pixel)
                    .windows(2)
                    .map(|w| PathElement::new(w.to_vec(), color.stroke_width(2))),
            )
            .map_err(|x| e(&x))?;
        if !path.label.is_empty() && fig.paths.len() <= 12 {
            drawn.label(path.label.clone()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
            });
        }
        if let Some(&first) = path.points.first() {
            chart
                .draw_series(std::iter::once(Circle::new(
                    first,
                    4,
                    color.stroke_width(2),
                )))
                .map_err(|x| e(&x))?;
        }
        if let Some(&last) = path.points.last() {
            chart
                .draw_series(std::iter::once(TriangleMarker::new(
                    last,
                    6,
                    color.filled(),
                )))
                .map_err(|x| e(&x))?;
        }
        if let Some(every) = fig.heading_every.filter(|&k| k > 0) {
            let ticks =
                path.points
                    .iter()
                    .zip(&path.headings)
                    .step_by(every)
                    .map(|(&(x, y), &th)| {
                        PathElement::new(
                            vec![(x, y), (x + tick_len * th.cos(), y + tick_len * th.sin())],
                            RED.stroke_width(1),
                        )
                    });
            chart.draw_series(ticks).map_err(|x| e(&x))?;
        }
    }
    if fig.paths.iter().any(|p| !p.label.is_empty()) && fig.paths.len() <= 12 {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(190, 190, 190))
            .label_font((FONT, 13))
            .draw()
            .map_err(|x| e(&x))?;
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

/// How far (pixels) a drawn path may pass from a point it skips.
const PATH_TOLERANCE_PX: f64 = 0.25;

/// At most this many points skipped per kept one, so a straight path costs O(n), not O(n^2).
const PATH_MAX_SKIP: usize = 64;

/// The points of a path that draw it to within [`PATH_TOLERANCE_PX`]: from each kept point, the
/// next kept one is the farthest whose chord passes that close to every point between (greedy,
/// in pixels of `pixel`, data units along each axis; at most [`PATH_MAX_SKIP`] points on). The
/// ends are kept. Each segment is a
/// polygon fill at a 2-pixel stroke, and a circling vehicle's path is thousands of short,
/// nearly straight ones: most of a figure's time for a long run.
fn simplified(points: &[(f64, f64)], (px, py): (f64, f64)) -> Vec<(f64, f64)> {
    let to_px = |&(x, y): &(f64, f64)| (x / px, y / py);
    let mut kept = Vec::new();
    let Some(&first) = points.first() else {
        return kept;
    };
    kept.push(first);
    let mut anchor = 0;
    while anchor + 1 < points.len() {
        let a = to_px(&points[anchor]);
        let mut next = anchor + 1;
        while next + 1 < points.len() && next - anchor <= PATH_MAX_SKIP {
            let b = to_px(&points[next + 1]);
            let within = points[anchor + 1..=next]
                .iter()
                .all(|p| distance_to_segment(to_px(p), a, b) <= PATH_TOLERANCE_PX);
            if !within {
                break;
            }
            next += 1;
        }
        kept.push(points[next]);
        anchor = next;
    }
    kept
}

/// The distance from `p` to the segment from `a` to `b`.
fn distance_to_segment(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let length2 = dx * dx + dy * dy;
    let s = if length2 > 0.0 {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / length2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p.0 - a.0 - s * dx).hypot(p.1 - a.1 - s * dy)
}

/// One line of a time-series panel; a non-finite y breaks the line.
#[derive(Debug, Clone, Default)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// (t, y) pairs.
    pub points: Vec<(f64, f64)>,
}

/// A panel of series sharing a y axis.
#[derive(Debug, Clone, Default)]
pub struct Panel {
    /// Axis label (e.g. "ρ (m)").
    pub y_label: String,
    /// The lines; series `k` gets `series_color(k)`.
    pub series: Vec<Series>,
    /// Fixed y range; None fits the data.
    pub y_range: Option<(f64, f64)>,
    /// Draw a legend for this panel (sensible for up to a dozen series).
    pub legend: bool,
}

fn segments(points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let mut cur = Vec::new();
    for &(t, y) in points {
        if t.is_finite() && y.is_finite() {
            cur.push((t, y));
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// A white PNG drawing area of `size` pixels at `out`, `title` across its top in `title_px`.
fn titled_root<'a>(
    out: &'a Path,
    title: &str,
    title_px: u32,
    size: (u32, u32),
) -> Result<DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>, FigureError> {
    ensure_font()?;
    let err = draw_err(out);
    let e = |x: &dyn std::fmt::Display| err(x.to_string());
    let root = BitMapBackend::new(out, size).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    root.titled(title, (FONT, title_px)).map_err(|x| e(&x))
}

/// Draws panels stacked vertically, sharing the time axis, to a PNG of `size` pixels.
pub fn draw_time_series(
    out: &Path,
    title: &str,
    x_label: &str,
    panels: &[Panel],
    size: (u32, u32),
) -> Result<(), FigureError> {
    let err = draw_err(out);
    let e = |x: &dyn std::fmt::Display| err(x.to_string());
    let root = titled_root(out, title, 22, size)?;
    if panels.is_empty() {
        root.present().map_err(|x| e(&x))?;
        return Ok(());
    }

    let mut t0 = f64::INFINITY;
    let mut t1 = f64::NEG_INFINITY;
    for p in panels {
        for s in &p.series {
            for &(t, _) in &s.points {
                if t.is_finite() {
                    t0 = t0.min(t);
                    t1 = t1.max(t);
                }
            }
        }
    }
    if !(t0.is_finite() && t1 > t0) {
        (t0, t1) = (0.0, 1.0);
    }

    let areas = root.split_evenly((panels.len(), 1));
    for (k, (panel, area)) in panels.iter().zip(areas.iter()).enumerate() {
        let (y0, y1) = panel.y_range.unwrap_or_else(|| fit_range(panel));
        let last = k + 1 == panels.len();
        let mut chart = ChartBuilder::on(area)
            .margin(8)
            .x_label_area_size(if last { 40 } else { 18 })
            .y_label_area_size(70)
            .build_cartesian_2d(t0..t1, y0..y1)
            .map_err(|x| e(&x))?;
        let mut mesh = chart.configure_mesh();
        mesh.y_desc(panel.y_label.as_str())
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 16))
            .max_light_lines(1)
            .light_line_style(RGBColor(242, 242, 242))
            .bold_line_style(RGBColor(215, 215, 215));
        if last {
            mesh.x_desc(x_label);
        }
        mesh.draw().map_err(|x| e(&x))?;
        // The zero line is what every error should settle on.
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(t0, 0.0), (t1, 0.0)],
                BLACK.mix(0.5).stroke_width(1),
            )))
            .map_err(|x| e(&x))?;
        for (i, s) in panel.series.iter().enumerate() {
            let color = series_color(i);
            let mut first = true;
            for seg in segments(&s.points) {
                let drawn = chart
                    .draw_series(LineSeries::new(seg, color.stroke_width(1)))
                    .map_err(|x| e(&x))?;
                if first && panel.legend && !s.label.is_empty() {
                    drawn.label(s.label.clone()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                    });
                }
                first = false;
            }
        }
        if panel.legend && panel.series.iter().any(|s| !s.label.is_empty()) {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(190, 190, 190))
                .label_font((FONT, 12))
                .draw()
                .map_err(|x| e(&x))?;
        }
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

/// One column of a sensitivity figure: one setting varied alone, its effect on each row's
/// statistic as (x, mean, least, greatest) over the runs at each value.
#[derive(Debug, Clone, Default)]
pub struct SensitivityColumn {
    /// The setting (the x axis).
    pub x_label: String,
    /// The base model's value, marked with a dashed line.
    pub base_x: Option<f64>,
    /// Per row of the figure, the points in x order.
    pub rows: Vec<Vec<(f64, f64, f64, f64)>>,
}

/// Draws a grid of small charts, one column per varied setting and one row per statistic
/// (`row_labels`), each row on one y range so the columns' effects compare: the mean as a line
/// with dots, the spread as a bar, the base value as a dashed vertical line.
pub fn draw_sensitivity(
    out: &Path,
    title: &str,
    row_labels: &[String],
    columns: &[SensitivityColumn],
    size: (u32, u32),
) -> Result<(), FigureError> {
    let err = draw_err(out);
    let e = |x: &dyn std::fmt::Display| err(x.to_string());
    let root = titled_root(out, title, 20, size)?;
    if columns.is_empty() || row_labels.is_empty() {
        root.present().map_err(|x| e(&x))?;
        return Ok(());
    }
    let y_ranges: Vec<(f64, f64)> = (0..row_labels.len())
        .map(|r| {
            let panel = Panel {
                series: columns
                    .iter()
                    .filter_map(|c| c.rows.get(r))
                    .map(|pts| Series {
                        label: String::new(),
                        points: pts.iter().flat_map(|p| [(p.0, p.2), (p.0, p.3)]).collect(),
                    })
                    .collect(),
                ..Panel::default()
            };
            fit_range(&panel)
        })
        .collect();
    let areas = root.split_evenly((row_labels.len(), columns.len()));
    for (k, area) in areas.iter().enumerate() {
        let (r, c) = (k / columns.len(), k % columns.len());
        let column = &columns[c];
        let points = column.rows.get(r).map_or(&[][..], Vec::as_slice);
        let (mut x0, mut x1) = points
            .iter()
            .map(|p| p.0)
            .chain(column.base_x)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(x), b.max(x))
            });
        if !(x0.is_finite() && x1 > x0) {
            (x0, x1) = (x0.min(0.0), x0.max(0.0) + 1.0);
        }
        let pad = 0.06 * (x1 - x0);
        let (y0, y1) = y_ranges[r];
        let last_row = r + 1 == row_labels.len();
        let mut chart = ChartBuilder::on(area)
            .margin(6)
            .x_label_area_size(if last_row { 36 } else { 18 })
            .y_label_area_size(if c == 0 { 56 } else { 34 })
            .build_cartesian_2d((x0 - pad)..(x1 + pad), y0..y1)
            .map_err(|x| e(&x))?;
        let mut mesh = chart.configure_mesh();
        mesh.label_style((FONT, 11))
            .axis_desc_style((FONT, 13))
            .x_labels(4)
            .y_labels(5)
            .max_light_lines(1)
            .light_line_style(RGBColor(242, 242, 242))
            .bold_line_style(RGBColor(215, 215, 215));
        if c == 0 {
            mesh.y_desc(row_labels[r].as_str());
        }
        if last_row {
            mesh.x_desc(column.x_label.as_str());
        }
        mesh.draw().map_err(|x| e(&x))?;
        if let Some(b) = column.base_x {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(b, y0), (b, y1)],
                    4,
                    3,
                    BLACK.mix(0.4).stroke_width(1),
                ))
                .map_err(|x| e(&x))?;
        }
        let color = series_color(r);
        chart
            .draw_series(points.iter().map(|p| {
                PathElement::new(vec![(p.0, p.2), (p.0, p.3)], color.mix(0.5).stroke_width(3))
            }))
            .map_err(|x| e(&x))?;
        chart
            .draw_series(LineSeries::new(
                points.iter().map(|p| (p.0, p.1)),
                color.stroke_width(1),
            ))
            .map_err(|x| e(&x))?;
        chart
            .draw_series(
                points
                    .iter()
                    .map(|p| Circle::new((p.0, p.1), 3, color.filled())),
            )
            .map_err(|x| e(&x))?;
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

/// A y range holding all finite values of a panel, padded by 5 %, never empty.
fn fit_range(panel: &Panel) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for s in &panel.series {
        for &(_, y) in &s.points {
            if y.is_finite() {
                lo = lo.min(y);
                hi = hi.max(y);
            }
        }
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    lo = lo.min(0.0);
    hi = hi.max(0.0);
    let pad = 0.05 * (hi - lo).max(1e-6);
    (lo - pad, hi + pad)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_break_at_gaps() {
        let pts = [(0.0, 1.0), (1.0, f64::NAN), (2.0, 2.0), (3.0, 3.0)];
        let segs = segments(&pts);
        assert_eq!(segs, vec![vec![(0.0, 1.0)], vec![(2.0, 2.0), (3.0, 3.0)]]);
    }

    #[test]
    fn a_simplified_path_keeps_its_ends_and_passes_within_the_tolerance_of_every_point() {
        let pixel = (0.1, 0.2);
        // A circle of 40 px radius, 2000 points, three laps: a circling vehicle.
        let circle: Vec<(f64, f64)> = (0..2000)
            .map(|k| {
                let a = k as f64 * 3.0 * std::f64::consts::TAU / 1999.0;
                (4.0 * a.cos(), 8.0 * a.sin())
            })
            .collect();
        let kept = simplified(&circle, pixel);
        assert_eq!(kept.first(), circle.first());
        assert_eq!(kept.last(), circle.last());
        // Chords with a sagitta of 0.25 px on a 40 px radius are about 9 px long: ~85 a lap.
        assert!(kept.len() < 400, "{} points kept", kept.len());
        let to_px = |&(x, y): &(f64, f64)| (x / pixel.0, y / pixel.1);
        for p in &circle {
            let nearest = kept
                .windows(2)
                .map(|w| distance_to_segment(to_px(p), to_px(&w[0]), to_px(&w[1])))
                .fold(f64::INFINITY, f64::min);
            assert!(
                nearest <= PATH_TOLERANCE_PX,
                "{p:?} is {nearest} px from the path"
            );
        }
        // A turn back is kept, however short: a path that doubles back draws where it went.
        let back = [(0.0, 0.0), (1.0, 0.0), (2.0, 0.0), (1.5, 0.0)];
        assert_eq!(simplified(&back, pixel).last(), Some(&(1.5, 0.0)));
        assert!(simplified(&back, pixel).contains(&(2.0, 0.0)));
        // A straight line is a chord per PATH_MAX_SKIP + 1 points.
        let line: Vec<(f64, f64)> = (0..1000).map(|k| (k as f64, 0.0)).collect();
        assert_eq!(
            simplified(&line, pixel).len(),
            1 + 999usize.div_ceil(PATH_MAX_SKIP + 1)
        );
        assert!(simplified(&[], pixel).is_empty());
        assert_eq!(simplified(&[(1.0, 2.0)], pixel), vec![(1.0, 2.0)]);
    }

    #[test]
    fn plan_bounds_have_equal_scales() {
        let fig = TrajectoryFigure {
            paths: vec![PathSeries {
                points: vec![(0.0, 0.0), (100.0, 10.0)],
                ..Default::default()
            }],
            ..Default::default()
        };
        let (x0, x1, y0, y1) = plan_bounds(&fig, 800.0, 400.0);
        assert!(((x1 - x0) / 800.0 - (y1 - y0) / 400.0).abs() < 1e-9);
        assert!(x0 < 0.0 && x1 > 100.0 && y0 < 0.0 && y1 > 10.0);
    }

    #[test]
    fn draws_pngs_with_the_embedded_font() {
        let dir = tempfile::tempdir().unwrap();
        let plan = dir.path().join("plan.png");
        let fig = TrajectoryFigure {
            title: "ρ test".into(),
            paths: vec![PathSeries {
                label: "vehicle 0".into(),
                points: (0..50)
                    .map(|k| (k as f64, (k as f64 * 0.2).sin()))
                    .collect(),
                headings: vec![0.3; 50],
            }],
            targets_start: vec![(10.0, 0.0)],
            circles: vec![((10.0, 0.0), 8.0)],
            heading_every: Some(10),
            ..Default::default()
        };
        draw_trajectories(&plan, &fig, (400, 300)).unwrap();
        let series = dir.path().join("series.png");
        let panel = Panel {
            y_label: "β (rad)".into(),
            series: vec![Series {
                label: "a".into(),
                points: vec![(0.0, 1.0), (1.0, 0.0)],
            }],
            legend: true,
            ..Default::default()
        };
        draw_time_series(
            &series,
            "errors",
            "t (s)",
            &[panel.clone(), panel],
            (400, 300),
        )
        .unwrap();
        for p in [plan, series] {
            let bytes = std::fs::read(&p).unwrap();
            assert_eq!(&bytes[1..4], b"PNG", "{} is not a PNG", p.display());
        }
    }
}
