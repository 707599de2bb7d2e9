//! The figures of a pure simulation (like the paper's Fig. 2 and 3): its output turned into the
//! figure descriptions [`crate::draw`] draws.

use crate::draw::{stride, Panel, PathSeries, Series, TrajectoryFigure};

/// Drawn points per vehicle path at most (a stride thins the kept samples further).
pub const MAX_PATH_POINTS: usize = 4000;

/// What a figure's title says when it draws one step in `stride`: "" when it draws every step.
pub fn decimation_note(stride: u64) -> String {
    match stride {
        0 | 1 => String::new(),
        k => format!(" (1 step in {k} drawn)"),
    }
}

/// The plan view of a simulation (like the paper's Fig. 2a and Fig. 3): paths, targets at start
/// (grey) and end (black) when they moved, cluster-centroid tracks, and each vehicle's circle
/// about its cluster centroid at the end when a cluster is a single target.
pub fn sim_trajectory_figure(out: &mission::sim::SimOutput, title: &str) -> TrajectoryFigure {
    // The kept samples are all as long; the paths thin them once more to MAX_PATH_POINTS.
    let kept_len = out.samples.vehicles.first().map_or(0, Vec::len);
    let path_stride = stride(kept_len, MAX_PATH_POINTS);
    let paths = out
        .summary
        .vehicles
        .iter()
        .zip(&out.samples.vehicles)
        .map(|(v, kept)| {
            let last = kept.len().saturating_sub(1);
            let drawn = kept
                .iter()
                .enumerate()
                .filter(|(k, _)| k % path_stride == 0 || *k == last)
                .map(|(_, p)| p);
            let (points, headings) = drawn.map(|p| ((p.x, p.y), p.theta)).unzip();
            PathSeries {
                label: format!("vehicle {}", v.id),
                points,
                headings,
            }
        })
        .collect();
    let moved = out
        .targets_start
        .iter()
        .zip(&out.targets_end)
        .any(|(a, b)| a.x != b.x || a.y != b.y);
    let xy = |ts: &[mission::targets::Target]| ts.iter().map(|t| (t.x, t.y)).collect::<Vec<_>>();
    let mut circles = Vec::new();
    for (c, cl) in out.allocation.clusters.iter().enumerate() {
        if cl.members.len() == 1 {
            let j = cl.members[0];
            if let Some(t) = out.targets_end.get(j) {
                let mut radii: Vec<f64> = out
                    .allocation
                    .assignments
                    .iter()
                    .zip(&out.radii)
                    .filter(|(a, _)| a.is_some_and(|a| a.cluster == c))
                    .map(|(_, &r)| r)
                    .collect();
                radii.sort_by(f64::total_cmp);
                radii.dedup();
                circles.extend(radii.into_iter().map(|r| ((t.x, t.y), r)));
            }
        }
    }
    let target_tracks = if moved {
        out.samples
            .centroid_tracks
            .iter()
            .map(|t| t.iter().step_by(path_stride).copied().collect())
            .collect()
    } else {
        Vec::new()
    };
    TrajectoryFigure {
        title: format!(
            "{title}{}",
            decimation_note(out.samples.stride * path_stride as u64)
        ),
        paths,
        targets_start: xy(&out.targets_start),
        targets_end: if moved {
            xy(&out.targets_end)
        } else {
            Vec::new()
        },
        target_tracks,
        circles,
        heading_every: None,
        heading_length: 0.0,
    }
}

/// The error panels of a simulation (like the paper's Fig. 2b): rho, beta and e against time,
/// one line per vehicle, gaps where a vehicle has no value (transit, first of the chain).
pub fn sim_error_panels(out: &mission::sim::SimOutput) -> Vec<Panel> {
    let legend = out.summary.vehicles.len() <= 10;
    let series = |f: &dyn Fn(&mission::sim::FigurePoint) -> f64| -> Vec<Series> {
        out.summary
            .vehicles
            .iter()
            .zip(&out.samples.vehicles)
            .map(|(v, kept)| Series {
                label: format!("vehicle {}", v.id),
                points: kept.iter().map(|p| (p.t, f(p))).collect(),
            })
            .collect()
    };
    vec![
        Panel {
            y_label: "ρ (m)".into(),
            series: series(&|p| p.rho),
            y_range: None,
            legend,
        },
        Panel {
            y_label: "β (rad)".into(),
            series: series(&|p| p.beta),
            y_range: None,
            legend: false,
        },
        Panel {
            y_label: "e (rad)".into(),
            series: series(&|p| p.e),
            y_range: None,
            legend: false,
        },
    ]
}
