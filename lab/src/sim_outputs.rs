//! What `circum sim` writes into its output directory, as a library the tests call directly:
//! trajectory.csv (every row, streamed as the run makes it), summary.json, the figures
//! trajectories.png and errors.png, and one MCAP log per vehicle ([`crate::sim_log`]). The CLI
//! parses flags, reads the clock and prints; what is written, and in what order, is decided here.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use estimation::geodesy::Geodetic;
use executive::{ExecutiveConfig, ExecutiveConfigError};
use mission::config::{Facts, MissionConfig};
use mission::sim::{self, CsvWriter, SimError, SimOutput, Summary};
use replay::draw::{draw_time_series, draw_trajectories, FigureError};
use replay::sim_figures::{decimation_note, sim_error_panels, sim_trajectory_figure};

use crate::sim_log::{RunStamp, SimLog, SimLogError, SimLogOptions, DEFAULT_ORIGIN};

/// Every row of the run, one line per vehicle per step.
pub const TRAJECTORY_CSV: &str = "trajectory.csv";
/// The run's [`Summary`], pretty JSON.
pub const SUMMARY_JSON: &str = "summary.json";
pub const TRAJECTORIES_PNG: &str = "trajectories.png";
pub const ERRORS_PNG: &str = "errors.png";

/// Progress is reported about this many times a run.
const PROGRESS_REPORTS: u64 = 200;

/// The MCAP logs of a run: where on Earth, which run, how they are written.
#[derive(Debug, Clone, PartialEq)]
pub struct LogPlan {
    pub origin: Geodetic,
    pub stamp: RunStamp,
    pub options: SimLogOptions,
}

/// A checked mission and what to write of it.
#[derive(Debug, Clone, Copy)]
pub struct SimJob<'a> {
    pub config: &'a MissionConfig,
    /// The mission file's text, stored in every log.
    pub config_text: &'a str,
    /// What `config.check()` found: the allocation and the targets the logs start with.
    pub facts: &'a Facts,
    /// The figures' title ([`title`]); None: no figures.
    pub figures: Option<&'a str>,
    /// None: no logs.
    pub log: Option<&'a LogPlan>,
}

/// What a run wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct SimWritten {
    /// What summary.json holds.
    pub summary: Summary,
    /// The MCAP logs, in vehicle order (none without a [`LogPlan`]).
    pub logs: Vec<PathBuf>,
}

/// Why a run's outputs could not be written. Each says what it was writing, as the CLI prints it.
#[derive(Debug, thiserror::Error)]
pub enum SimOutputsError {
    /// Opening or finishing the logs.
    #[error(transparent)]
    Log(#[from] SimLogError),
    /// Logging a step.
    #[error("writing the simulation's MCAP logs")]
    LogStep(#[source] SimLogError),
    #[error("creating {}", .0.display())]
    Create(PathBuf, #[source] std::io::Error),
    #[error("writing {}", .0.display())]
    Write(PathBuf, #[source] std::io::Error),
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Summary(#[from] serde_json::Error),
    #[error(transparent)]
    Figure(#[from] FigureError),
}

fn write_error(path: &Path) -> impl Fn(std::io::Error) -> SimOutputsError + '_ {
    move |e| SimOutputsError::Write(path.to_path_buf(), e)
}

/// Where a simulation is placed on Earth: the mission's `[executive] origin`, else
/// [`DEFAULT_ORIGIN`].
pub fn origin(config: &MissionConfig) -> Result<Geodetic, ExecutiveConfigError> {
    Ok(ExecutiveConfig::from_mission(config)?
        .and_then(|e| e.origin)
        .unwrap_or(DEFAULT_ORIGIN))
}

/// The figures' title: the mission's name, else the stem of its file.
pub fn title(config: &MissionConfig, mission_file: &Path) -> String {
    config.name.clone().unwrap_or_else(|| {
        mission_file
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default()
    })
}

/// Simulates `job` into `dir` (which exists; the caller holds its lock): the CSV and the logs
/// as each step is made (only the summary and the figures' bounded samples stay in memory),
/// then summary.json, the figures, and last the logs' indexes, so the figures are drawn while
/// the writer threads finish. `progress(done, total)` about 200 times a run and at its end.
pub fn write(
    dir: &Path,
    job: &SimJob,
    progress: impl FnMut(u64, u64),
) -> Result<SimWritten, SimOutputsError> {
    let mut log = job.log.map(|plan| open_log(dir, job, plan)).transpose()?;
    let csv_path = dir.join(TRAJECTORY_CSV);
    let file = File::create(&csv_path).map_err(|e| SimOutputsError::Create(csv_path.clone(), e))?;
    let mut csv = CsvWriter::new(BufWriter::new(file)).map_err(write_error(&csv_path))?;
    let every = (job.config.steps() / PROGRESS_REPORTS).max(1);
    let out = sim::run_streaming(job.config, every, progress, |rows, targets| {
        csv.write_rows(rows).map_err(write_error(&csv_path))?;
        if let Some(l) = log.as_mut() {
            l.step(rows, targets).map_err(SimOutputsError::LogStep)?;
        }
        Ok::<(), SimOutputsError>(())
    })?;
    csv.finish().map_err(write_error(&csv_path))?;
    write_summary(&dir.join(SUMMARY_JSON), &out.summary)?;
    if let Some(title) = job.figures {
        draw_figures(dir, &out, title)?;
    }
    let logs = match log {
        Some(log) => log.finish()?,
        None => Vec::new(),
    };
    Ok(SimWritten {
        summary: out.summary,
        logs,
    })
}

/// The logs of `job`, opened with the targets at time 0.
fn open_log(dir: &Path, job: &SimJob, plan: &LogPlan) -> Result<SimLog, SimLogError> {
    let mut log = SimLog::create(
        dir,
        job.config,
        job.config_text,
        &job.facts.allocation,
        plan.origin,
        &plan.stamp,
        plan.options,
    )?;
    log.targets(0.0, &job.facts.targets)?;
    Ok(log)
}

fn write_summary(path: &Path, summary: &Summary) -> Result<(), SimOutputsError> {
    let json = serde_json::to_string_pretty(summary)?;
    std::fs::write(path, json + "\n").map_err(write_error(path))
}

/// trajectories.png (the paths, the targets, the circles) and errors.png (each error over time).
fn draw_figures(dir: &Path, out: &SimOutput, title: &str) -> Result<(), FigureError> {
    let plan = sim_trajectory_figure(out, title);
    draw_trajectories(&dir.join(TRAJECTORIES_PNG), &plan, (1000, 900))?;
    let panels = sim_error_panels(out);
    draw_time_series(
        &dir.join(ERRORS_PNG),
        &format!("{title}: errors{}", decimation_note(out.samples.stride)),
        "t (s)",
        &panels,
        (1100, 900),
    )
}

#[cfg(test)]
mod tests {
    use std::time::{Duration, UNIX_EPOCH};

    use telemetry::read::read_all;
    use telemetry::write::LogCompression;

    use super::*;

    /// A shipped mission's text.
    fn text(name: &str) -> String {
        let path = format!("{}/../configs/{name}.toml", env!("CARGO_MANIFEST_DIR"));
        std::fs::read_to_string(path).unwrap()
    }

    /// A shipped mission, cut to `seconds`: (text, config, facts).
    fn mission(name: &str, seconds: f64) -> (String, MissionConfig, Facts) {
        let text = text(name);
        let mut config = MissionConfig::from_toml_str(&text).unwrap();
        config.duration = seconds;
        let facts = config.check().unwrap();
        (text, config, facts)
    }

    fn plan() -> LogPlan {
        LogPlan {
            origin: DEFAULT_ORIGIN,
            stamp: RunStamp {
                run_id: "sim-outputs-test".into(),
                start: UNIX_EPOCH + Duration::from_secs(1_800_000_000),
            },
            options: SimLogOptions {
                threads: 2,
                compression: LogCompression::None,
            },
        }
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn the_csv_holds_every_row_as_the_in_memory_run_writes_it() {
        let (text, config, facts) = mission("fig2-ten-robots", 3.0);
        let dir = tempfile::tempdir().unwrap();
        let job = SimJob {
            config: &config,
            config_text: &text,
            facts: &facts,
            figures: None,
            log: None,
        };
        write(dir.path(), &job, |_, _| {}).unwrap();
        let csv = std::fs::read_to_string(dir.path().join(TRAJECTORY_CSV)).unwrap();
        let mut lines = csv.lines();
        assert_eq!(lines.next(), Some(sim::CSV_HEADER));
        let first: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(first.len(), sim::CSV_HEADER.split(',').count());
        assert_eq!(
            (first[0], first[1]),
            ("0", "0"),
            "t, vehicle of the first row"
        );
        assert_eq!(
            csv.lines().count(),
            1 + 30 * 10,
            "a header, 30 steps of 10 vehicles"
        );
        let mut expected = Vec::new();
        sim::write_csv(
            &mut expected,
            &sim::run(&config, 0, |_, _| {}).unwrap().rows,
        )
        .unwrap();
        assert!(
            csv.as_bytes() == expected,
            "streamed CSV differs from the in-memory one"
        );
    }

    #[test]
    fn the_summary_is_what_the_run_returns_in_pretty_json() {
        let (text, config, facts) = mission("fig2-ten-robots", 3.0);
        let dir = tempfile::tempdir().unwrap();
        let job = SimJob {
            config: &config,
            config_text: &text,
            facts: &facts,
            figures: None,
            log: None,
        };
        let mut reports = Vec::new();
        let written = write(dir.path(), &job, |done, total| reports.push((done, total))).unwrap();
        assert_eq!(reports.last(), Some(&(30, 30)), "the end is reported");
        assert!(written.logs.is_empty());
        assert_eq!(names(dir.path()), [SUMMARY_JSON, TRAJECTORY_CSV]);
        let json = std::fs::read_to_string(dir.path().join(SUMMARY_JSON)).unwrap();
        assert_eq!(
            json,
            serde_json::to_string_pretty(&written.summary).unwrap() + "\n"
        );
        let value: serde_json::Value = serde_json::from_str(&json).unwrap();
        assert_eq!(value["name"], "Fig. 2: ten robots, one target");
        assert_eq!(value["steps"], 30);
        assert_eq!(value["seed"], 2);
        assert_eq!(value["vehicles"].as_array().map(Vec::len), Some(10));
    }

    #[test]
    fn figures_and_one_readable_log_per_vehicle_with_the_callers_run() {
        let (text, config, facts) = mission("fig3-two-clusters", 2.0);
        let dir = tempfile::tempdir().unwrap();
        let plan = plan();
        let job = SimJob {
            config: &config,
            config_text: &text,
            facts: &facts,
            figures: Some("two clusters"),
            log: Some(&plan),
        };
        let written = write(dir.path(), &job, |_, _| {}).unwrap();
        for png in [TRAJECTORIES_PNG, ERRORS_PNG] {
            let bytes = std::fs::read(dir.path().join(png)).unwrap();
            assert!(bytes.starts_with(b"\x89PNG"), "{png}");
        }
        assert_eq!(written.logs.len(), config.n(), "one log per vehicle");
        for (log, vehicle) in written.logs.iter().zip(&config.vehicles) {
            let (info, messages, report) = read_all(log).unwrap();
            assert!(report.is_clean(), "{}: {report:?}", log.display());
            assert_eq!(info.run_id.as_deref(), Some("sim-outputs-test"));
            assert_eq!(info.start_unix_ns, Some(1_800_000_000 * 1_000_000_000));
            assert_eq!(info.vehicle, Some(vehicle.id.to_string()));
            assert_eq!(info.config_toml.as_deref(), Some(text.as_str()));
            assert_eq!(
                &*messages[0].topic, "/targets",
                "the targets at time 0 first"
            );
            let control = messages.iter().filter(|m| &*m.topic == "/control").count();
            assert_eq!(control, 20, "{}: one control state a step", log.display());
        }
    }

    #[test]
    fn a_csv_that_cannot_be_created_names_its_path() {
        let (text, config, facts) = mission("fig2-ten-robots", 1.0);
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("missing");
        let job = SimJob {
            config: &config,
            config_text: &text,
            facts: &facts,
            figures: None,
            log: None,
        };
        let e = write(&missing, &job, |_, _| {}).unwrap_err();
        let path = missing.join(TRAJECTORY_CSV);
        assert_eq!(e.to_string(), format!("creating {}", path.display()));
    }

    #[test]
    fn the_origin_is_the_executives_else_carnegie_lake() {
        let (_, fig2, _) = mission("fig2-ten-robots", 1.0);
        assert_eq!(
            origin(&fig2).unwrap(),
            DEFAULT_ORIGIN,
            "no [executive] table"
        );
        // 22 m north: the starts stay inside the mission's operating region.
        let moved = text("fig5-two-vehicles").replace("lat_deg = 40.3378", "lat_deg = 40.338");
        let config = MissionConfig::from_toml_str(&moved).unwrap();
        assert_eq!(origin(&config).unwrap().lat_deg, 40.338);
    }

    #[test]
    fn the_title_is_the_missions_name_else_its_files_stem() {
        let (_, mut config, _) = mission("fig2-ten-robots", 1.0);
        let file = Path::new("configs/fig2-ten-robots.toml");
        assert_eq!(title(&config, file), "Fig. 2: ten robots, one target");
        config.name = None;
        assert_eq!(title(&config, file), "fig2-ten-robots");
    }
}
