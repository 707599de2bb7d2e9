//! The plan view: vehicle paths with heading ticks, target points and tracks, reference circles.

use std::path::Path;

use plotters::prelude::*;

use super::{draw_err, ensure_font, series_color, stride, Chart, Fail, FigureError, FONT};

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
    draw_targets(&mut chart, fig, &e)?;

    let tick_len = if fig.heading_length > 0.0 {
        fig.heading_length
    } else {
        0.03 * (x1 - x0)
    };
    // One pixel in data units along each axis.
    let pixel = ((x1 - x0) / plot_w, (y1 - y0) / plot_h);
    for i in 0..fig.paths.len() {
        draw_path(&mut chart, fig, i, pixel, tick_len, &e)?;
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

/// The reference circles, then the targets where they start, their tracks and where they end.
fn draw_targets(chart: &mut Chart, fig: &TrajectoryFigure, e: Fail) -> Result<(), FigureError> {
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
    Ok(())
}

/// Path `i` of `fig`: its line (`pixel` in data units along each axis), legend entry, start and
/// end markers, and heading ticks `tick_len` long.
fn draw_path(
    chart: &mut Chart,
    fig: &TrajectoryFigure,
    i: usize,
    pixel: (f64, f64),
    tick_len: f64,
    e: Fail,
) -> Result<(), FigureError> {
    let path = &fig.paths[i];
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
        let ticks = path
            .points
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
