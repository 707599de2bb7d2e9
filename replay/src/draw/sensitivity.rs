//! Sensitivity figures: a grid of small charts, a column per varied setting, a row per statistic.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::time_series::fit_range;
use super::{draw_err, series_color, titled_root, Fail, FigureError, Panel, Series, FONT};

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
        draw_cell(area, &columns[c], (r, c), row_labels, y_ranges[r], &e)?;
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

/// The chart of row `r` in column `c` (`column`) on the row's `(y0, y1)`; the first column
/// labels the rows, the last row the settings.
fn draw_cell(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    column: &SensitivityColumn,
    (r, c): (usize, usize),
    row_labels: &[String],
    (y0, y1): (f64, f64),
    e: Fail,
) -> Result<(), FigureError> {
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
    Ok(())
}
