//! Time-series figures: panels stacked on one time axis, a line per series, a zero line each.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{draw_err, series_color, titled_root, Fail, FigureError, FONT};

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
    let span = time_span(panels);
    let areas = root.split_evenly((panels.len(), 1));
    for (k, (panel, area)) in panels.iter().zip(areas.iter()).enumerate() {
        let last = k + 1 == panels.len();
        draw_panel(area, panel, span, x_label, last, &e)?;
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

/// The first and last finite time of any series (0 to 1 when there is no span).
fn time_span(panels: &[Panel]) -> (f64, f64) {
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
    (t0, t1)
}

/// One panel over `t0..t1` in `area`; the `last` (bottom) one labels the time axis `x_label`.
fn draw_panel(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    panel: &Panel,
    (t0, t1): (f64, f64),
    x_label: &str,
    last: bool,
    e: Fail,
) -> Result<(), FigureError> {
    let (y0, y1) = panel.y_range.unwrap_or_else(|| fit_range(panel));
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
    Ok(())
}

/// A y range holding all finite values of a panel, padded by 5 %, never empty.
pub(super) fn fit_range(panel: &Panel) -> (f64, f64) {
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
}
