//! `circum sweep` as a library: a grid over the simulator's model (uvc-sim's `[vehicle.model]`
//! keys), each point one virtual-time lab run ([`crate::demo::run_virtual`], on its own
//! current-thread runtime) on a rayon thread, and one table row per run and vehicle: the point,
//! replay's statistics and the simulator truth's mean |rho| over the same samples.
//!
//! A grid file:
//! ```toml
//! seeds = [21, 22, 23]              # optional: each point once per mission seed
//! [grid]                            # uvc-sim [vehicle.model] keys, each a list of values
//! gps_latency_s = [0.0, 1.0, 2.0]
//! turn_lag_s = [1.0, 3.0]
//! current_mps = [[0.0, 0.0], [0.1, 0.0]]
//! ```
//! The runs are every combination (keys in alphabetical order, the last varying fastest, then
//! the seed); a key not in the grid keeps the base model's value.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use drivers::uvc_sim::ModelParams;
use message_text::Num;
use mission::config::MissionConfig;
use rayon::prelude::*;
use replay::stats::{stats_from_logs, Convention, StatsOptions, TestRow, Window};

use crate::demo::{run_virtual, Demo, LabError, Pace};

/// Most runs one grid may ask for: a typo (a list of 1000 values) is refused before it runs for
/// hours.
pub const MAX_RUNS: usize = 10_000;

/// The grid file as written.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct GridFile {
    #[serde(default)]
    seeds: Vec<u64>,
    grid: toml::Table,
}

/// One run of the sweep: its settings, the mission seed and the model they make.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// Its place in the grid's order, from 0.
    pub index: usize,
    /// The grid's keys and this run's values, in the grid's key order.
    pub settings: Vec<(String, toml::Value)>,
    pub seed: u64,
    pub model: ModelParams,
}

/// Every run of the grid in `text` over the `base` model; a mission without `seeds` runs at
/// `mission_seed`.
pub fn parse_grid(
    text: &str,
    base: &ModelParams,
    mission_seed: u64,
) -> Result<Vec<Point>, LabError> {
    let bad = |m: String| LabError::Mission(format!("sweep grid: {m}"));
    let file: GridFile = toml::from_str(text).map_err(|e| bad(e.message().to_string()))?;
    let mut axes: Vec<(String, Vec<toml::Value>)> = Vec::new();
    for (key, values) in file.grid {
        let toml::Value::Array(values) = values else {
            return Err(bad(format!("[grid] {key} must be a list of values")));
        };
        if values.is_empty() {
            return Err(bad(format!("[grid] {key} is an empty list")));
        }
        axes.push((key, values));
    }
    axes.sort_by(|a, b| a.0.cmp(&b.0));
    if axes.is_empty() {
        return Err(bad("[grid] has no key".into()));
    }
    let seeds = if file.seeds.is_empty() {
        vec![mission_seed]
    } else {
        file.seeds
    };
    let runs = axes
        .iter()
        .try_fold(seeds.len(), |n, (_, v)| n.checked_mul(v.len()))
        .filter(|n| *n <= MAX_RUNS)
        .ok_or_else(|| bad(format!("more than {MAX_RUNS} runs")))?;
    let base_table = toml::Table::try_from(base)
        .map_err(|e| bad(format!("cannot write the base model: {e}")))?;
    let mut points = Vec::with_capacity(runs);
    for index in 0..runs {
        // Mixed radix, the seed fastest, then the last key.
        let mut rest = index;
        let seed = seeds[rest % seeds.len()];
        rest /= seeds.len();
        let mut settings = Vec::with_capacity(axes.len());
        for (key, values) in axes.iter().rev() {
            settings.push((key.clone(), values[rest % values.len()].clone()));
            rest /= values.len();
        }
        settings.reverse();
        let model = model_at(&base_table, &settings)?;
        points.push(Point {
            index,
            settings,
            seed,
            model,
        });
    }
    Ok(points)
}

/// The base model with `settings` put in, checked as a `--sim-model` file is.
fn model_at(
    base: &toml::Table,
    settings: &[(String, toml::Value)],
) -> Result<ModelParams, LabError> {
    let mut table = base.clone();
    for (key, value) in settings {
        table.insert(key.clone(), value.clone());
    }
    let point = settings_text(settings);
    let model: ModelParams = toml::Value::Table(table).try_into().map_err(|e| {
        LabError::Mission(format!(
            "sweep grid point {point}: not a simulator model: {}",
            e.message()
        ))
    })?;
    model.validate().map_err(|e| {
        LabError::Mission(format!(
            "sweep grid point {point}: bad simulator model: {e}"
        ))
    })?;
    Ok(model)
}

/// `key = value, ...` as the table and the errors show it.
fn settings_text(settings: &[(String, toml::Value)]) -> String {
    let parts: Vec<String> = settings
        .iter()
        .map(|(k, v)| format!("{k} = {}", value_text(v)))
        .collect();
    parts.join(", ")
}

/// A grid value as the table shows it: numbers through [`Num`], lists in brackets.
pub fn value_text(value: &toml::Value) -> String {
    match value {
        toml::Value::Float(x) => Num(*x).to_string(),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Array(items) => {
            let items: Vec<String> = items.iter().map(value_text).collect();
            format!("[{}]", items.join(" "))
        }
        other => other.to_string(),
    }
}

/// What every run of a sweep shares.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// The mission, with its `[executive]` table; each run gets its point's seed.
    pub mission: MissionConfig,
    /// The test name in the statistics (the mission file's stem).
    pub test: String,
    /// Mission seconds each run lasts.
    pub duration: f64,
    /// Statistics from this many mission seconds on (still only while circling).
    pub settle_s: f64,
    /// Each run's logs and truth go to `<out>/run-<index>/`.
    pub out: PathBuf,
    /// Keep each run's directory (else it is removed once its rows are taken).
    pub keep_logs: bool,
    /// How replay signs and averages the statistics (`Convention::Paper`: as Tables 2 and 3).
    pub convention: Convention,
}

/// One row of the sweep's table: a run's vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub index: usize,
    pub settings: Vec<(String, toml::Value)>,
    pub seed: u64,
    pub stats: RunStats,
}

/// One vehicle's statistics of a lab run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunStats {
    pub vehicle: String,
    pub samples: u64,
    pub rho_avg: Option<f64>,
    /// Mean |rho| over the same samples.
    pub abs_rho_avg: Option<f64>,
    pub sigma_rho: Option<f64>,
    pub beta_avg: Option<f64>,
    pub sigma_beta: Option<f64>,
    pub gamma_avg: Option<f64>,
    pub sigma_gamma: Option<f64>,
    /// The simulator's true mean |rho| over the same samples and targets.
    pub true_abs_rho_avg: Option<f64>,
}

impl Sweep {
    /// Runs `points` on `jobs` threads (0: one per core); each run's rows, or why it failed,
    /// in the points' order.
    pub fn run(
        &self,
        points: &[Point],
        jobs: usize,
    ) -> Result<Vec<Result<Vec<Row>, LabError>>, LabError> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(jobs)
            .build()
            .map_err(|e| LabError::Mission(format!("cannot start the sweep's threads: {e}")))?;
        Ok(pool.install(|| points.par_iter().map(|p| self.run_point(p)).collect()))
    }

    /// One point: its lab run in virtual time, then its rows.
    pub fn run_point(&self, point: &Point) -> Result<Vec<Row>, LabError> {
        let mut mission = self.mission.clone();
        mission.seed = point.seed;
        let facts = mission
            .check()
            .map_err(|e| LabError::Mission(e.to_string()))?;
        let demo = Demo::with_pace(mission, &facts, Pace::Virtual, point.model.clone())?;
        let dir = self.out.join(format!("run-{:04}", point.index));
        std::fs::create_dir_all(&dir).map_err(|source| LabError::Io {
            what: format!("cannot create {}", dir.display()),
            source,
        })?;
        let outcome = run_virtual(
            demo,
            &dir,
            self.duration,
            |_, _, _| {},
            std::future::pending(),
        )?;
        outcome.check_pace()?;
        let logs = outcome.logs();
        let rows = run_stats(
            &self.test,
            self.settle_s,
            self.convention,
            &logs,
            &outcome.truth,
        )?
        .into_iter()
        .map(|stats| Row {
            index: point.index,
            settings: point.settings.clone(),
            seed: point.seed,
            stats,
        })
        .collect();
        if !self.keep_logs {
            std::fs::remove_dir_all(&dir).map_err(|source| LabError::Io {
                what: format!("cannot remove {}", dir.display()),
                source,
            })?;
        }
        Ok(rows)
    }
}

/// Replay's statistics of a lab run's `logs` (named `test`, while circling from `settle_s` on,
/// signed as `convention` says), each vehicle's with the mean |rho| and, from its `truth` CSV, the true mean |rho| over the
/// very same samples ([`replay::truth::compare`]).
pub fn run_stats(
    test: &str,
    settle_s: f64,
    convention: Convention,
    logs: &[PathBuf],
    truth: &[(u32, PathBuf)],
) -> Result<Vec<RunStats>, LabError> {
    let replay_error = |e: &dyn std::fmt::Display| LabError::Replay(e.to_string());
    let window = if settle_s > 0.0 {
        Window::CircumnavigatingBetween {
            from: settle_s,
            to: f64::INFINITY,
        }
    } else {
        Window::Circumnavigating
    };
    let options = StatsOptions {
        window,
        keep_samples: true,
        convention,
        ..StatsOptions::default()
    };
    let found =
        stats_from_logs(logs, &[test.to_string()], options, false).map_err(|e| replay_error(&e))?;
    let mut all = Vec::new();
    for (name, stats) in &found.tests {
        let row = TestRow::new(name, stats);
        let (abs_rho, true_abs_rho) =
            match truth.iter().find(|(id, _)| id.to_string() == stats.name) {
                Some((_, path)) => {
                    let track =
                        replay::truth::TruthTrack::read_csv(path).map_err(|e| replay_error(&e))?;
                    let c = replay::truth::compare(stats, &track, settle_s);
                    (c.logged_abs_rho.mean(), c.true_abs_rho.mean())
                }
                None => (None, None),
            };
        all.push(RunStats {
            vehicle: row.vehicle,
            samples: row.samples,
            rho_avg: row.rho_avg,
            abs_rho_avg: abs_rho,
            sigma_rho: row.sigma_rho,
            beta_avg: row.beta_avg,
            sigma_beta: row.sigma_beta,
            gamma_avg: row.gamma_avg,
            sigma_gamma: row.sigma_gamma,
            true_abs_rho_avg: true_abs_rho,
        });
    }
    Ok(all)
}

/// The statistics' column names, after the run, the grid's keys and the seed.
pub const STAT_COLUMNS: [&str; 10] = [
    "vehicle",
    "samples",
    "rho_avg",
    "abs_rho_avg",
    "sigma_rho",
    "beta_avg",
    "sigma_beta",
    "gamma_avg",
    "sigma_gamma",
    "true_abs_rho_avg",
];

impl Row {
    /// The row's cells: run, the grid's values, seed, then [`STAT_COLUMNS`] (4 decimals; `-`
    /// where there is no value).
    pub fn cells(&self) -> Vec<String> {
        let stat = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |v| format!("{v:.4}"));
        let s = &self.stats;
        let mut cells = vec![self.index.to_string()];
        cells.extend(self.settings.iter().map(|(_, v)| value_text(v)));
        cells.push(self.seed.to_string());
        cells.push(s.vehicle.clone());
        cells.push(s.samples.to_string());
        cells.extend(
            [
                s.rho_avg,
                s.abs_rho_avg,
                s.sigma_rho,
                s.beta_avg,
                s.sigma_beta,
                s.gamma_avg,
                s.sigma_gamma,
                s.true_abs_rho_avg,
            ]
            .map(stat),
        );
        cells
    }
}

/// The header of a sweep over `keys`.
pub fn header(keys: &[String]) -> Vec<String> {
    let mut header = vec!["run".to_string()];
    header.extend(keys.iter().cloned());
    header.push("seed".into());
    header.extend(STAT_COLUMNS.iter().map(|c| c.to_string()));
    header
}

/// The rows as a table with aligned columns (a `#` line first says what the columns are).
pub fn table(keys: &[String], rows: &[Row]) -> String {
    let mut lines = vec![header(keys)];
    lines.extend(rows.iter().map(Row::cells));
    let widths: Vec<usize> = (0..lines[0].len())
        .map(|c| {
            lines
                .iter()
                .map(|l| l[c].chars().count())
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut out = String::from(
        "# signed averages; sigma = population standard deviation; abs_rho_avg and \
         true_abs_rho_avg (the simulator's truth) over the same samples\n",
    );
    for line in lines {
        let padded: Vec<String> = line
            .iter()
            .zip(&widths)
            .map(|(c, w)| format!("{c:<w$}"))
            .collect();
        let _ = writeln!(out, "{}", padded.join("  ").trim_end());
    }
    out
}

/// The rows as CSV (a list value's items are space-separated, so no cell holds a comma).
pub fn csv(keys: &[String], rows: &[Row]) -> String {
    let mut out = header(keys).join(",");
    out.push('\n');
    for row in rows {
        out.push_str(&row.cells().join(","));
        out.push('\n');
    }
    out
}

/// Writes `text` to `path`.
pub fn write_file(path: &Path, text: &str) -> Result<(), LabError> {
    std::fs::write(path, text).map_err(|source| LabError::Io {
        what: format!("cannot write {}", path.display()),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_is_every_combination_the_last_key_and_the_seed_fastest() {
        let text =
            "seeds = [1, 2]\n[grid]\nturn_lag_s = [1.0, 3.0]\ngps_latency_s = [0.0, 2.0, 4.0]\n";
        let points = parse_grid(text, &ModelParams::default(), 9).unwrap();
        assert_eq!(points.len(), 12);
        let keys: Vec<&str> = points[0].settings.iter().map(|(k, _)| k.as_str()).collect();
        assert_eq!(keys, ["gps_latency_s", "turn_lag_s"]);
        let seen: Vec<(f64, f64, u64)> = points
            .iter()
            .map(|p| (p.model.gps_latency_s, p.model.turn_lag_s, p.seed))
            .collect();
        assert_eq!(
            seen[..4],
            [(0.0, 1.0, 1), (0.0, 1.0, 2), (0.0, 3.0, 1), (0.0, 3.0, 2)]
        );
        assert_eq!(seen[11], (4.0, 3.0, 2));
        // Keys not in the grid keep the base model's values.
        assert!(points
            .iter()
            .all(|p| p.model.speed_lag_s == ModelParams::default().speed_lag_s));
        let one = parse_grid(
            "[grid]\ncurrent_mps = [[0.1, 0.0]]\n",
            &ModelParams::default(),
            9,
        )
        .unwrap();
        assert_eq!(
            (one.len(), one[0].seed, one[0].model.current_mps),
            (1, 9, [0.1, 0.0])
        );
        assert_eq!(value_text(&one[0].settings[0].1), "[0.1 0]");
    }

    #[test]
    fn a_bad_grid_is_refused_naming_the_key_and_the_value() {
        let base = ModelParams::default();
        let err = |text: &str| parse_grid(text, &base, 1).unwrap_err().to_string();
        assert!(
            err("[grid]\nturn_lag = [1.0]\n").contains("turn_lag"),
            "{}",
            err("[grid]\nturn_lag = [1.0]\n")
        );
        let negative = err("[grid]\ngps_latency_s = [1.0, -0.5]\n");
        assert!(negative.contains("gps_latency_s = -0.5"), "{negative}");
        assert!(err("[grid]\nturn_lag_s = 3.0\n").contains("must be a list"));
        assert!(err("[grid]\nturn_lag_s = []\n").contains("empty"));
        assert!(err("[grid]\n").contains("no key"));
        assert!(err("seeds = [1]\n").contains("grid"));
        let huge = format!(
            "[grid]\nturn_lag_s = [{}]\ngps_latency_s = [{}]\n",
            vec!["1.0"; 101].join(","),
            vec!["1.0"; 100].join(",")
        );
        assert!(err(&huge).contains("more than 10000 runs"));
    }
}
