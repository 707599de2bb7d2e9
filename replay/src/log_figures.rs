//! Log-based figures like the paper's: trajectory with heading ticks and targets (Fig. 4b), rho, beta
//! and e against time (Fig. 2b, 4c), and all vehicles together (Fig. 5), from the samples the
//! statistics of logs keep ([`crate::stats::VehicleStats`]). Drawn with [`crate::draw`].

use std::path::{Path, PathBuf};

use crate::draw::{
    draw_time_series, draw_trajectories, FigureError, Panel, PathSeries, Series, TrajectoryFigure,
};
use crate::stats::VehicleStats;

/// Paths longer than this are thinned by a fixed stride before drawing.
pub const MAX_PATH_POINTS: usize = 20_000;

const PLAN_SIZE: (u32, u32) = (900, 900);
const SERIES_SIZE: (u32, u32) = (1100, 900);

fn stride(len: usize) -> usize {
    crate::draw::stride(len, MAX_PATH_POINTS)
}

fn path_of(stats: &VehicleStats, label: &str) -> PathSeries {
    let step = stride(stats.samples.len());
    let kept = stats.samples.iter().step_by(step);
    PathSeries {
        label: label.to_string(),
        points: kept.clone().map(|s| (s.x, s.y)).collect(),
        headings: kept.map(|s| s.yaw).collect(),
    }
}

fn target_track(stats: &VehicleStats) -> Vec<(f64, f64)> {
    let step = stride(stats.samples.len());
    let mut track: Vec<(f64, f64)> = Vec::new();
    for s in stats.samples.iter().step_by(step) {
        if track.last() != Some(&s.target) {
            track.push(s.target);
        }
    }
    track
}

fn circles(stats: &VehicleStats) -> Vec<((f64, f64), f64)> {
    stats
        .samples
        .last()
        .map(|s| vec![(s.target, stats.r_des)])
        .unwrap_or_default()
}

fn series(
    stats: &VehicleStats,
    label: &str,
    value: impl Fn(&crate::stats::Sample) -> Option<f64>,
) -> Series {
    let step = stride(stats.samples.len());
    Series {
        label: label.to_string(),
        points: stats
            .samples
            .iter()
            .step_by(step)
            .map(|s| (s.t, value(s).unwrap_or(f64::NAN)))
            .collect(),
    }
}

fn file_stem(test: &str, vehicle: &str) -> String {
    let raw = format!("{test}_{vehicle}");
    raw.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// One vehicle of one test, with the name of the test (log) it came from.
pub struct PlotInput<'a> {
    pub test: &'a str,
    pub stats: &'a VehicleStats,
}

/// The file names [`draw_all`] writes for `inputs`, in its order (a caller checks them first).
pub fn figure_names(inputs: &[PlotInput<'_>]) -> Vec<String> {
    let drawn: Vec<&PlotInput<'_>> = inputs
        .iter()
        .filter(|i| !i.stats.samples.is_empty())
        .collect();
    let mut names = Vec::new();
    for input in &drawn {
        let stem = file_stem(input.test, &input.stats.name);
        names.push(format!("{stem}_trajectory.png"));
        names.push(format!("{stem}_errors.png"));
    }
    if drawn.len() > 1 {
        names.push("all_trajectories.png".into());
        names.push("all_errors.png".into());
    }
    names
}

/// Draws every figure into `dir`; returns the files written.
/// Per vehicle: `<test>_<vehicle>_trajectory.png` (Fig. 4b) and `<test>_<vehicle>_errors.png`
/// (Fig. 4c); all together: `all_trajectories.png` and `all_errors.png` (Fig. 5).
pub fn draw_all(dir: &Path, inputs: &[PlotInput<'_>]) -> Result<Vec<PathBuf>, FigureError> {
    let mut written = Vec::new();
    for input in inputs {
        if input.stats.samples.is_empty() {
            continue;
        }
        written.extend(draw_vehicle(dir, input)?);
    }

    let drawn: Vec<&PlotInput<'_>> = inputs
        .iter()
        .filter(|i| !i.stats.samples.is_empty())
        .collect();
    if drawn.len() > 1 {
        written.extend(draw_together(dir, &drawn)?);
    }
    Ok(written)
}

/// One vehicle's trajectory (Fig. 4b) and errors (Fig. 4c); the files written.
fn draw_vehicle(dir: &Path, input: &PlotInput<'_>) -> Result<[PathBuf; 2], FigureError> {
    let stats = input.stats;
    let stem = file_stem(input.test, &stats.name);
    let track = target_track(stats);
    let trajectory = TrajectoryFigure {
        title: format!(
            "{} {}: trajectory, heading every 10 steps",
            input.test, stats.name
        ),
        paths: vec![path_of(stats, &stats.name)],
        targets_start: stats.first_targets.clone(),
        targets_end: if stats.last_targets != stats.first_targets {
            stats.last_targets.clone()
        } else {
            Vec::new()
        },
        target_tracks: if track.len() > 1 {
            vec![track]
        } else {
            Vec::new()
        },
        circles: circles(stats),
        heading_every: Some(10),
        heading_length: 0.0,
    };
    let plan = dir.join(format!("{stem}_trajectory.png"));
    draw_trajectories(&plan, &trajectory, PLAN_SIZE)?;

    let mut panels = vec![
        Panel {
            y_label: "ρ (m)".into(),
            series: vec![series(stats, "ρ", |s| Some(s.rho))],
            y_range: None,
            legend: false,
        },
        Panel {
            y_label: "β (rad)".into(),
            series: vec![series(stats, "β", |s| Some(s.beta))],
            y_range: None,
            legend: false,
        },
    ];
    if stats.samples.iter().any(|s| s.e.is_some()) {
        panels.push(Panel {
            y_label: "e (rad)".into(),
            series: vec![series(stats, "e", |s| s.e)],
            y_range: None,
            legend: false,
        });
    }
    let errors = dir.join(format!("{stem}_errors.png"));
    draw_time_series(
        &errors,
        &format!("{} {}: controller variables", input.test, stats.name),
        "t (s)",
        &panels,
        SERIES_SIZE,
    )?;
    Ok([plan, errors])
}

/// Every drawn vehicle together (Fig. 5): trajectories and errors; the files written.
fn draw_together(dir: &Path, drawn: &[&PlotInput<'_>]) -> Result<[PathBuf; 2], FigureError> {
    let label = |i: &PlotInput<'_>| format!("{} {}", i.test, i.stats.name);
    let mut targets: Vec<(f64, f64)> = Vec::new();
    let mut tracks = Vec::new();
    for i in drawn {
        for p in &i.stats.first_targets {
            if !targets.contains(p) {
                targets.push(*p);
            }
        }
        let track = target_track(i.stats);
        if track.len() > 1 {
            tracks.push(track);
        }
    }
    let all = TrajectoryFigure {
        title: "all vehicles".into(),
        paths: drawn.iter().map(|i| path_of(i.stats, &label(i))).collect(),
        targets_start: targets,
        targets_end: Vec::new(),
        target_tracks: tracks,
        circles: drawn.iter().flat_map(|i| circles(i.stats)).collect(),
        heading_every: None,
        heading_length: 0.0,
    };
    let plan = dir.join("all_trajectories.png");
    draw_trajectories(&plan, &all, PLAN_SIZE)?;
    let panel = |y_label: &str, value: fn(&crate::stats::Sample) -> Option<f64>| Panel {
        y_label: y_label.into(),
        series: drawn
            .iter()
            .map(|i| series(i.stats, &label(i), value))
            .collect(),
        y_range: None,
        legend: true,
    };
    let panels = vec![
        panel("ρ (m)", |s| Some(s.rho)),
        panel("β (rad)", |s| Some(s.beta)),
        panel("e (rad)", |s| s.e),
    ];
    let errors = dir.join("all_errors.png");
    draw_time_series(
        &errors,
        "all vehicles: controller variables",
        "t (s)",
        &panels,
        SERIES_SIZE,
    )?;
    Ok([plan, errors])
}
