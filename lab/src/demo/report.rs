//! What the demo prints after a run: replay's statistics, the ground-truth table, the tracking
//! table and the figures.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use replay::stats::{
    rows_to_table, stats_from_logs, Convention, StatsOptions, TestRow, VehicleStats, Window,
};

use super::{io, LabError};

/// Replay's Table 3-style statistics over the logs (circumnavigation only, from `settle_s` on,
/// signed as `convention` says), the truth table and the figures (written to `figures`), as the
/// text the demo prints.
pub fn replay_logs(
    logs: &[PathBuf],
    test: &str,
    figures: &Path,
    truth: &[(u32, PathBuf)],
    settle_s: f64,
    convention: Convention,
) -> Result<String, LabError> {
    let replay_error = |e: &dyn std::fmt::Display| LabError::Replay(e.to_string());
    let options = StatsOptions {
        window: if settle_s > 0.0 {
            Window::CircumnavigatingBetween {
                from: settle_s,
                to: f64::INFINITY,
            }
        } else {
            Window::Circumnavigating
        },
        convention,
        keep_samples: true,
        ..StatsOptions::default()
    };
    let found =
        stats_from_logs(logs, &[test.to_string()], options, false).map_err(|e| replay_error(&e))?;
    let mut text = String::new();
    for report in &found.reports {
        if !report.is_clean() {
            let _ = writeln!(text, "{report}");
        }
    }
    let rows: Vec<TestRow> = found
        .tests
        .iter()
        .map(|(name, s)| TestRow::new(name, s))
        .collect();
    let window = if settle_s > 0.0 {
        format!("circumnavigation from {settle_s} s on")
    } else {
        "circumnavigation only".to_string()
    };
    let _ = writeln!(text, "\nstatistics (replay, {window}):");
    text.push_str(&rows_to_table(&rows, convention));
    text.push_str(&truth_table(&found.tests, truth, settle_s)?);
    std::fs::create_dir_all(figures).map_err(io(format!("cannot create {}", figures.display())))?;
    let inputs: Vec<replay::log_figures::PlotInput<'_>> = found
        .tests
        .iter()
        .map(|(test, stats)| replay::log_figures::PlotInput { test, stats })
        .collect();
    let written = replay::log_figures::draw_all(figures, &inputs).map_err(|e| replay_error(&e))?;
    let _ = writeln!(text, "figures:");
    for path in written {
        let _ = writeln!(text, "  {}", path.display());
    }
    Ok(text)
}

/// Replay's samples against the simulator's ground truth ([`replay::truth`]): the same samples
/// and targets, the true pose at the fix's time of validity. (Sample times count from each log's
/// first record, a few milliseconds after the simulator's time 0: under a centimetre here.)
pub fn truth_table(
    tests: &[(String, VehicleStats)],
    truth: &[(u32, PathBuf)],
    settle_s: f64,
) -> Result<String, LabError> {
    let mut text = String::new();
    let _ = writeln!(
        text,
        "\nground truth (simulator), same samples and targets:\n{:<8} {:>8} {:>18} {:>16} {:>16} {:>18} {:>10}",
        "vehicle",
        "samples",
        "mean |rho| logged",
        "mean |rho| true",
        "sigma_rho true",
        "mean |beta| true",
        "mean |e|"
    );
    for (_, stats) in tests {
        let Some((_, path)) = truth.iter().find(|(id, _)| id.to_string() == stats.name) else {
            continue;
        };
        let track = replay::truth::TruthTrack::read_csv(path)
            .map_err(|e| LabError::Replay(e.to_string()))?;
        let c = replay::truth::compare(stats, &track, settle_s);
        let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
        let _ = writeln!(
            text,
            "{:<8} {:>8} {:>18} {:>16} {:>16} {:>18} {:>10}",
            stats.name,
            c.true_rho.count,
            f(c.logged_abs_rho.mean()),
            f(c.true_abs_rho.mean()),
            f(c.true_rho.std_population()),
            f(c.true_abs_beta.mean()),
            f(c.abs_phase_error.mean())
        );
    }
    Ok(text)
}

/// The tracking paths figure draws the cloud this often (s): sparse enough to see each one.
const CLOUD_EVERY_S: f64 = 60.0;

/// The tracking table (replay's estimate error against the animal truth, from `settle_s` on)
/// and the error figure, as the text the demo prints.
pub fn tracking_text(
    logs: &[PathBuf],
    animal_csv: &Path,
    sim_epoch_unix: f64,
    figures: &Path,
    settle_s: f64,
) -> Result<String, LabError> {
    let replay_error = |e: &dyn std::fmt::Display| LabError::Replay(e.to_string());
    let tracks = replay::tracking::track_logs(logs, animal_csv, sim_epoch_unix)
        .map_err(|e| replay_error(&e))?;
    let mut text = replay::tracking::tracking_table(&tracks, settle_s);
    let figure = figures.join("tracking-error.png");
    replay::tracking::draw_errors(&figure, &tracks).map_err(|e| replay_error(&e))?;
    let paths = figures.join("tracking-paths.png");
    let animal = replay::tracking::read_animal(animal_csv).map_err(|e| replay_error(&e))?;
    replay::tracking::draw_paths(&paths, &tracks, &animal, settle_s, CLOUD_EVERY_S)
        .map_err(|e| replay_error(&e))?;
    let _ = writeln!(
        text,
        "figures:\n  {}\n  {}",
        figure.display(),
        paths.display()
    );
    Ok(text)
}
