//! The figures of a pure simulation (like the paper's Fig. 2 and 3): its output turned into the
//! figure descriptions [`crate::draw`] draws.

use crate::draw::{stride, Panel, PathSeries, Series, TrajectoryFigure};

/// Drawn points per vehicle path at most (a stride thins long runs; the CSV keeps every row).
pub const MAX_PATH_POINTS: usize = 4000;

/// The plan view of a simulation (like the paper's Fig. 2a and Fig. 3): paths, targets at start
/// (grey) and end (black) when they moved, cluster-centroid tracks, and each vehicle's circle
/// about its cluster centroid at the end when a cluster is a single target.
pub fn sim_trajectory_figure(out: &mission::sim::SimOutput, title: &str) -> TrajectoryFigure {
    let ids: Vec<u32> = out.summary.vehicles.iter().map(|v| v.id).collect();
    let n = ids.len().max(1);
    let per_vehicle = out.rows.len() / n;
    let step = stride(per_vehicle, MAX_PATH_POINTS);
    let paths = ids
        .iter()
        .enumerate()
        .map(|(i, id)| {
            let rows = out.rows.iter().skip(i).step_by(n);
            let mut points = Vec::new();
            let mut headings = Vec::new();
            for (k, r) in rows.enumerate() {
                if k % step == 0 || (k + 1) * n >= out.rows.len() {
                    points.push((r.x, r.y));
                    headings.push(r.theta);
                }
            }
            PathSeries {
                label: format!("vehicle {id}"),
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
        out.centroid_tracks
            .iter()
            .map(|t| {
                t.iter()
                    .step_by(stride(t.len(), MAX_PATH_POINTS))
                    .copied()
                    .collect()
            })
            .collect()
    } else {
        Vec::new()
    };
    TrajectoryFigure {
        title: title.to_string(),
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
    let ids: Vec<u32> = out.summary.vehicles.iter().map(|v| v.id).collect();
    let n = ids.len().max(1);
    let per_vehicle = out.rows.len() / n;
    let step = stride(per_vehicle, 2 * MAX_PATH_POINTS);
    let legend = ids.len() <= 10;
    let series = |f: &dyn Fn(&mission::sim::Row) -> Option<f64>| -> Vec<Series> {
        ids.iter()
            .enumerate()
            .map(|(i, id)| Series {
                label: format!("vehicle {id}"),
                points: out
                    .rows
                    .iter()
                    .skip(i)
                    .step_by(n)
                    .step_by(step)
                    .map(|r| (r.t, f(r).unwrap_or(f64::NAN)))
                    .collect(),
            })
            .collect()
    };
    vec![
        Panel {
            y_label: "ρ (m)".into(),
            series: series(&|r| r.rho),
            y_range: None,
            legend,
        },
        Panel {
            y_label: "β (rad)".into(),
            series: series(&|r| r.beta),
            y_range: None,
            legend: false,
        },
        Panel {
            y_label: "e (rad)".into(),
            series: series(&|r| r.e),
            y_range: None,
            legend: false,
        },
    ]
}
