//! Pure drawing: PNG figures with plotters and the embedded DejaVu Sans font (trajectories with
//! targets and heading ticks, time-series panels), from figure descriptions that know nothing of
//! logs, statistics or simulations.
//!
//! Nothing here reads system fonts: the font bytes are compiled in and registered with plotters'
//! `ab_glyph` backend on first use, so a fresh machine draws the same pixels.

use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

mod plan;
mod sensitivity;
mod time_series;

pub use plan::{draw_trajectories, PathSeries, TrajectoryFigure, MAX_DRAWN_TARGETS};
pub use sensitivity::{draw_sensitivity, SensitivityColumn};
pub use time_series::{draw_time_series, Panel, Series};

/// The family name the embedded font is registered under.
pub const FONT: &str = "sans-serif";

static FONT_BYTES: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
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

/// The step that thins `len` points to at most `max` drawn (1: keep all).
pub fn stride(len: usize, max: usize) -> usize {
    len.div_ceil(max.max(1)).max(1)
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

/// A chart with `f64` coordinates on both axes, drawn to a PNG.
type Chart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Turns a plotters error into the figure's [`FigureError`].
type Fail<'a> = &'a dyn Fn(&dyn std::fmt::Display) -> FigureError;

#[cfg(test)]
mod tests {
    use super::*;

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
