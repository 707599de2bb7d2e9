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

use message_text::Num;
use mission::config::MissionConfig;
use rayon::prelude::*;
use replay::stats::{stats_from_logs, Convention, StatsOptions, TestRow, Window};
use uvc_sim::ModelParams;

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
    #[serde(default)]
    vary: Vary,
    grid: toml::Table,
}

/// Which runs a grid makes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Vary {
    /// Every combination of the keys' values.
    #[default]
    Together,
    /// Each key through its values alone, every other key at the base model's value: how each
    /// setting moves the statistics by itself (the sweep then also draws `sweep.png`).
    OneAtATime,
}

/// One run of the sweep: its settings, the mission seed and the model they make.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// Its place in the grid's order, from 0.
    pub index: usize,
    /// The grid's keys and this run's values, in the grid's key order.
    pub settings: Vec<(String, toml::Value)>,
    /// In a one-at-a-time grid, the index in `settings` of the key this run varies.
    pub varied: Option<usize>,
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
    let base_table = toml::Table::try_from(base)
        .map_err(|e| bad(format!("cannot write the base model: {e}")))?;
    if file.vary == Vary::OneAtATime {
        return one_at_a_time(&axes, &seeds, &base_table);
    }
    let runs = axes
        .iter()
        .try_fold(seeds.len(), |n, (_, v)| n.checked_mul(v.len()))
        .filter(|n| *n <= MAX_RUNS)
        .ok_or_else(|| bad(format!("more than {MAX_RUNS} runs")))?;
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
            varied: None,
            seed,
            model,
        });
    }
    Ok(points)
}

/// A one-at-a-time grid's runs: key by key (alphabetical), value by value, then the seed; every
/// other key at the base model's value.
fn one_at_a_time(
    axes: &[(String, Vec<toml::Value>)],
    seeds: &[u64],
    base: &toml::Table,
) -> Result<Vec<Point>, LabError> {
    let runs = axes.iter().map(|(_, v)| v.len()).sum::<usize>() * seeds.len();
    if runs > MAX_RUNS {
        return Err(LabError::Mission(format!(
            "sweep grid: more than {MAX_RUNS} runs"
        )));
    }
    let base_settings: Vec<(String, toml::Value)> = axes
        .iter()
        .map(|(key, values)| {
            let value = base.get(key).cloned().unwrap_or_else(|| values[0].clone());
            (key.clone(), value)
        })
        .collect();
    let mut points = Vec::with_capacity(runs);
    for (k, (_, values)) in axes.iter().enumerate() {
        for value in values {
            let mut settings = base_settings.clone();
            settings[k].1 = value.clone();
            let model = model_at(base, &settings)?;
            for &seed in seeds {
                points.push(Point {
                    index: points.len(),
                    settings: settings.clone(),
                    varied: Some(k),
                    seed,
                    model: model.clone(),
                });
            }
        }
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
    /// The simulated vehicles' true actuator map in every run (the grid varies the model).
    pub actuator: drivers::actuator::ActuatorMap,
    /// The simulated UVC's behaviour profile and settings in every run (the sim model's `[uvc]`).
    pub uvc: uvc_sim::UvcSettings,
}

/// One row of the sweep's table: a run's vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub index: usize,
    pub settings: Vec<(String, toml::Value)>,
    /// As the point's: the key a one-at-a-time run varies.
    pub varied: Option<usize>,
    pub seed: u64,
    pub stats: RunStats,
}

/// One vehicle's statistics of a lab run: replay's Table 2/3 row, and mean |rho| logged and true.
#[derive(Debug, Clone, PartialEq)]
pub struct RunStats {
    pub row: TestRow,
    /// Mean |rho| over the same samples.
    pub abs_rho_avg: Option<f64>,
    /// The simulator's true mean |rho| over the same samples and targets.
    pub true_abs_rho_avg: Option<f64>,
    /// The phase error's spread with the vehicle's true bearing (rad): sigma_gamma from the truth.
    pub true_sigma_gamma: Option<f64>,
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
        let world = crate::demo::SimWorld {
            model: point.model.clone(),
            actuator: self.actuator.clone(),
            uvc: self.uvc,
        };
        let demo = Demo::with_pace(mission, &facts, Pace::Virtual, world)?;
        let dir = self.out.join(format!("run-{:04}", point.index));
        std::fs::create_dir_all(&dir).map_err(|source| LabError::Io {
            what: format!("cannot create {}", dir.display()),
            source,
        })?;
        let outcome = run_virtual(demo, &dir, self.duration, |_| {}, std::future::pending())?;
        outcome.check_pace()?;
        outcome.check_progress()?;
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
            varied: point.varied,
            seed: point.seed,
            stats,
        })
        .collect();
        if !self.keep_logs {
            // Only what this run wrote: anything else in the directory is the user's.
            let truth = outcome.truth.iter().map(|(_, p)| p);
            let written = logs.iter().chain(truth).chain(&outcome.animal_truth);
            for path in written {
                std::fs::remove_file(path).map_err(|source| LabError::Io {
                    what: format!("cannot remove {}", path.display()),
                    source,
                })?;
            }
            // Left in place when it holds anything else.
            let _ = std::fs::remove_dir(&dir);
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
        let (abs_rho, true_abs_rho, true_sigma_gamma) =
            match truth.iter().find(|(id, _)| id.to_string() == stats.name) {
                Some((_, path)) => {
                    let track =
                        replay::truth::TruthTrack::read_csv(path).map_err(|e| replay_error(&e))?;
                    let c = replay::truth::compare(stats, &track, settle_s);
                    (
                        c.logged_abs_rho.mean(),
                        c.true_abs_rho.mean(),
                        c.true_phase_error.std_population(),
                    )
                }
                None => (None, None, None),
            };
        all.push(RunStats {
            row,
            abs_rho_avg: abs_rho,
            true_abs_rho_avg: true_abs_rho,
            true_sigma_gamma,
        });
    }
    Ok(all)
}

/// The statistics' column names, after the run, the grid's keys and the seed.
pub const STAT_COLUMNS: [&str; 11] = [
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
    "true_sigma_gamma",
];

impl Row {
    /// The row's cells: run, the grid's values, seed, then [`STAT_COLUMNS`] (4 decimals; `-`
    /// where there is no value).
    pub fn cells(&self) -> Vec<String> {
        let stat = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |v| format!("{v:.4}"));
        let (s, r) = (&self.stats, &self.stats.row);
        let mut cells = vec![self.index.to_string()];
        cells.extend(self.settings.iter().map(|(_, v)| value_text(v)));
        cells.push(self.seed.to_string());
        cells.push(r.vehicle.clone());
        cells.push(r.samples.to_string());
        cells.extend(
            [
                r.rho_avg,
                s.abs_rho_avg,
                r.sigma_rho,
                r.beta_avg,
                r.sigma_beta,
                r.gamma_avg,
                r.sigma_gamma,
                s.true_abs_rho_avg,
                s.true_sigma_gamma,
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

/// A grid value as a number for a figure's axis: a list's length as a vector (a current's speed).
pub fn value_number(value: &toml::Value) -> Option<f64> {
    match value {
        toml::Value::Float(x) => Some(*x),
        toml::Value::Integer(i) => Some(*i as f64),
        toml::Value::Array(items) => {
            let parts: Option<Vec<f64>> = items.iter().map(value_number).collect();
            parts.map(|p| p.iter().map(|x| x * x).sum::<f64>().sqrt())
        }
        _ => None,
    }
}

/// Mean, least and greatest of one statistic over the runs (seeds, vehicles) at one value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spread {
    pub mean: f64,
    pub min: f64,
    pub max: f64,
}

impl Spread {
    fn of(values: &[f64]) -> Option<Spread> {
        if values.is_empty() {
            return None;
        }
        let (min, max) = values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        Some(Spread {
            mean: values.iter().sum::<f64>() / values.len() as f64,
            min,
            max,
        })
    }
}

/// One value of a one-at-a-time key and what it gave.
#[derive(Debug, Clone, PartialEq)]
pub struct CurvePoint {
    pub value: toml::Value,
    pub rho_avg: Option<Spread>,
    pub beta_avg: Option<Spread>,
}

/// One key of a one-at-a-time sweep, its values in the grid's order.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    pub key: String,
    /// The base model's value (the other keys' runs are at it).
    pub base: toml::Value,
    pub points: Vec<CurvePoint>,
}

/// The curves of a one-at-a-time sweep's rows (empty for a grid of combinations).
pub fn curves(keys: &[String], rows: &[Row], base: &ModelParams) -> Vec<Curve> {
    let base_table = toml::Table::try_from(base).unwrap_or_default();
    let mut out = Vec::new();
    for (k, key) in keys.iter().enumerate() {
        let mine: Vec<&Row> = rows.iter().filter(|r| r.varied == Some(k)).collect();
        let mut points: Vec<CurvePoint> = Vec::new();
        for row in &mine {
            let value = &row.settings[k].1;
            if points.iter().any(|p| &p.value == value) {
                continue;
            }
            let at: Vec<&RunStats> = mine
                .iter()
                .filter(|r| &r.settings[k].1 == value)
                .map(|r| &r.stats)
                .collect();
            let stat = |f: fn(&RunStats) -> Option<f64>| {
                Spread::of(&at.iter().filter_map(|s| f(s)).collect::<Vec<_>>())
            };
            points.push(CurvePoint {
                value: value.clone(),
                rho_avg: stat(|s| s.row.rho_avg),
                beta_avg: stat(|s| s.row.beta_avg),
            });
        }
        let Some(first) = points.first() else {
            continue;
        };
        let base = base_table
            .get(key)
            .cloned()
            .unwrap_or_else(|| first.value.clone());
        out.push(Curve {
            key: key.clone(),
            base,
            points,
        });
    }
    out
}

/// The curves as a markdown table: each key's values with rho_avg and beta_avg (mean, and the
/// range over seeds and vehicles), the base model's value marked.
pub fn curves_table(curves: &[Curve]) -> String {
    let cell = |s: Option<Spread>| {
        s.map_or_else(
            || "-".to_string(),
            |s| format!("{:.2} ({:.2}-{:.2})", s.mean, s.min, s.max),
        )
    };
    let mut out =
        String::from("| setting | value | rho_avg (m) | beta_avg (rad) |\n|---|---|---|---|\n");
    for curve in curves {
        for p in &curve.points {
            let mark = if p.value == curve.base { " (base)" } else { "" };
            let _ = writeln!(
                out,
                "| {} | {}{mark} | {} | {} |",
                curve.key,
                value_text(&p.value),
                cell(p.rho_avg),
                cell(p.beta_avg)
            );
        }
    }
    out
}

/// Draws the curves to `path`: a column per key, rows rho_avg and beta_avg.
pub fn draw_curves(path: &Path, title: &str, curves: &[Curve]) -> Result<(), LabError> {
    use replay::draw::{draw_sensitivity, SensitivityColumn};
    let columns: Vec<SensitivityColumn> = curves
        .iter()
        .map(|c| {
            let row = |f: fn(&CurvePoint) -> Option<Spread>| {
                let mut pts: Vec<(f64, f64, f64, f64)> = c
                    .points
                    .iter()
                    .filter_map(|p| Some((value_number(&p.value)?, f(p)?)))
                    .map(|(x, s)| (x, s.mean, s.min, s.max))
                    .collect();
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                pts
            };
            let vector = matches!(c.base, toml::Value::Array(_));
            SensitivityColumn {
                x_label: if vector {
                    format!("|{}|", c.key)
                } else {
                    c.key.clone()
                },
                base_x: value_number(&c.base),
                rows: vec![row(|p| p.rho_avg), row(|p| p.beta_avg)],
            }
        })
        .collect();
    let labels = ["rho_avg (m)".to_string(), "beta_avg (rad)".to_string()];
    let width = 250 * columns.len().max(1) as u32 + 80;
    draw_sensitivity(path, title, &labels, &columns, (width, 520))
        .map_err(|e| LabError::Replay(e.to_string()))
}

/// The rows as a table with aligned columns (a `#` line first says what the columns are).
pub fn table(keys: &[String], rows: &[Row], convention: Convention) -> String {
    let cells = rows.iter().map(Row::cells).collect();
    table_of_cells(&table_header(convention), header(keys), cells)
}

/// The lines above a sweep's table: the convention's, and what the two |rho| columns are.
pub fn table_header(convention: Convention) -> String {
    let mut out = replay::stats::convention_header(convention);
    out.push_str(
        "# abs_rho_avg and true_abs_rho_avg (the simulator's truth): mean |rho| over the same \
         samples\n",
    );
    out
}

/// The table of `rows` (cells as in the CSV) under `header` cells, after `lines_above`.
pub fn table_of_cells(lines_above: &str, header: Vec<String>, rows: Vec<Vec<String>>) -> String {
    let mut lines = vec![header];
    lines.extend(rows);
    let widths: Vec<usize> = (0..lines[0].len())
        .map(|c| {
            lines
                .iter()
                .map(|l| l[c].chars().count())
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut out = lines_above.to_string();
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
    fn one_at_a_time_moves_each_key_alone_from_the_base_model() {
        let base = ModelParams {
            gps_latency_s: 4.0,
            ..ModelParams::default()
        };
        let text = "seeds = [1, 2]\nvary = \"one_at_a_time\"\n[grid]\nturn_lag_s = [1.0, 5.0]\ngps_latency_s = [0.0, 2.0, 6.0]\n";
        let points = parse_grid(text, &base, 9).unwrap();
        assert_eq!(points.len(), (3 + 2) * 2);
        let seen: Vec<(Option<usize>, f64, f64, u64)> = points
            .iter()
            .map(|p| (p.varied, p.model.gps_latency_s, p.model.turn_lag_s, p.seed))
            .collect();
        // Keys alphabetical: gps_latency_s (turn_lag_s at the base's 3 s), then turn_lag_s (the
        // latency at the base's 4 s).
        assert_eq!(seen[0], (Some(0), 0.0, 3.0, 1));
        assert_eq!(seen[5], (Some(0), 6.0, 3.0, 2));
        assert_eq!(seen[6], (Some(1), 4.0, 1.0, 1));
        assert_eq!(seen[9], (Some(1), 4.0, 5.0, 2));
        assert!(points.iter().enumerate().all(|(i, p)| p.index == i));
        let rows: Vec<Row> = points
            .iter()
            .map(|p| Row {
                index: p.index,
                settings: p.settings.clone(),
                varied: p.varied,
                seed: p.seed,
                stats: RunStats {
                    row: TestRow {
                        name: "t".into(),
                        vehicle: "0".into(),
                        samples: 10,
                        rho_avg: Some(p.model.gps_latency_s + p.seed as f64),
                        sigma_rho: None,
                        beta_avg: Some(p.model.turn_lag_s),
                        sigma_beta: None,
                        gamma_avg: None,
                        sigma_gamma: None,
                    },
                    abs_rho_avg: None,
                    true_abs_rho_avg: None,
                    true_sigma_gamma: None,
                },
            })
            .collect();
        let keys: Vec<String> = points[0].settings.iter().map(|(k, _)| k.clone()).collect();
        let curves = curves(&keys, &rows, &base);
        assert_eq!(curves.len(), 2);
        assert_eq!(curves[0].base, toml::Value::Float(4.0));
        let at_two = curves[0].points[1].rho_avg.unwrap();
        assert_eq!((at_two.mean, at_two.min, at_two.max), (3.5, 3.0, 4.0));
        let table = curves_table(&curves);
        assert!(
            table.contains("| gps_latency_s | 2 | 3.50 (3.00-4.00) | 3.00 (3.00-3.00) |"),
            "{table}"
        );
        assert!(
            table.contains("| turn_lag_s | 5 | 5.50 (5.00-6.00) | 5.00 (5.00-5.00) |"),
            "{table}"
        );
        // A combination grid has no curves.
        let together = parse_grid("[grid]\nturn_lag_s = [1.0]\n", &base, 9).unwrap();
        assert_eq!(together[0].varied, None);
        assert!(parse_grid(
            "vary = \"sideways\"\n[grid]\nturn_lag_s = [1.0]\n",
            &base,
            9
        )
        .is_err());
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
