//! `circum replay`: the paper's tables (stats), figures (plot) and CSV exports from MCAP logs.

use std::collections::HashMap;
use std::fs::File;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use replay::export::{topic_file_name, Columns, CsvTable};
use replay::stats::{
    progress_bar, rows_to_json, rows_to_table, stats_from_logs, Convention, StatsOptions, TestRow,
    VehicleStats, Window,
};
use telemetry::read::LogReader;

use super::flags;

/// Arguments of `circum replay`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Subcommand)]
enum Command {
    /// Table 2/3 statistics (rho, beta, gamma) recomputed from what was logged.
    Stats(StatsArgs),
    /// PNG figures: trajectory with headings and targets, rho/beta/e against time, all vehicles.
    Plot(PlotArgs),
    /// One CSV per topic with flat columns.
    Export(ExportArgs),
    /// The tracker's estimate against the animal's truth: error over time (mean, median, 95th
    /// percentile), first convergence, 95 % ellipse coverage, each vehicle's closest approach.
    Tracking(TrackingArgs),
}

/// Which samples count: circumnavigation only (as `circum demo --settle`), within --from/--to
/// seconds of each log's start; --any-state drops the state test; --all takes everything.
#[derive(clap::Args)]
struct WindowArgs {
    /// Start of the window, seconds from the start of each log (circumnavigation only, as
    /// `circum demo --settle`, unless --any-state).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    from: Option<f64>,
    /// End of the window, seconds from the start of each log.
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    to: Option<f64>,
    /// Count the window whatever the mission state (transit and waiting too).
    #[arg(long)]
    any_state: bool,
    /// Take everything, whatever the mission state.
    #[arg(long, conflicts_with_all = ["from", "to", "any_state"])]
    all: bool,
}

impl WindowArgs {
    fn window(&self) -> anyhow::Result<Window> {
        Ok(match (self.all, self.from, self.to) {
            (true, _, _) => Window::All,
            (false, None, None) if !self.any_state => Window::Circumnavigating,
            (false, from, to) => {
                let from = from.map_or(Ok(0.0), |s| flags::offset("--from", s, f64::INFINITY))?;
                let to = match to {
                    Some(s) => flags::offset("--to", s, f64::INFINITY)?,
                    None => f64::INFINITY,
                };
                if from > to {
                    bail!(
                        "--from {} must not be after --to {}",
                        message_text::Num(from),
                        message_text::Num(to)
                    );
                }
                if self.any_state {
                    Window::Range { from, to }
                } else {
                    Window::CircumnavigatingBetween { from, to }
                }
            }
        })
    }
}

/// How Table 2/3 is signed: ours, or as the paper prints it (`--convention`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ConventionArg {
    /// Signed rho and beta; gamma = Delta gamma_des - e (+pi/2 on station at a pi/2 offset).
    Ours,
    /// As the paper's Tables 2 and 3: mean and sigma of |rho| and |beta|; gamma's sign flipped,
    /// e - Delta gamma_des (-1.5708 on station at pi/2). The table's header lists each difference.
    Paper,
}

impl ConventionArg {
    /// The engine's convention; `abs` (`--abs`) applies to ours only.
    pub fn convention(self, abs: bool) -> Convention {
        match (self, abs) {
            (ConventionArg::Paper, _) => Convention::Paper,
            (ConventionArg::Ours, true) => Convention::Absolute,
            (ConventionArg::Ours, false) => Convention::Signed,
        }
    }
}

#[derive(clap::Args)]
struct StatsArgs {
    /// Logs (one per vehicle; merged by time).
    #[arg(required = true)]
    logs: Vec<PathBuf>,
    /// Test name for the table: once for all logs, or once per log in order (default: file name).
    #[arg(long)]
    name: Vec<String>,
    /// Print {"tests":[...]} JSON instead of the table.
    #[arg(long)]
    json: bool,
    /// Average absolute values instead of signed ones (every column, gamma too).
    #[arg(long, conflicts_with = "convention")]
    abs: bool,
    /// Sign and average the columns as we do (`ours`) or as the paper's Tables 2 and 3 do
    /// (`paper`: |rho| and |beta|, gamma's sign flipped; the table's header lists every
    /// difference). --json gives the same numbers.
    #[arg(long, value_enum, default_value = "ours")]
    convention: ConventionArg,
    #[command(flatten)]
    window: WindowArgs,
}

#[derive(clap::Args)]
struct PlotArgs {
    #[arg(required = true)]
    logs: Vec<PathBuf>,
    /// Directory for the PNGs (created if missing).
    #[arg(long)]
    out: PathBuf,
    #[arg(long)]
    name: Vec<String>,
    /// Replace files of the same names in --out.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    window: WindowArgs,
}

#[derive(clap::Args)]
struct ExportArgs {
    #[arg(required = true)]
    logs: Vec<PathBuf>,
    /// Directory for the CSVs (one subdirectory per log when several are given).
    #[arg(long)]
    out: PathBuf,
    /// Replace files of the same names in --out.
    #[arg(long)]
    force: bool,
}

#[derive(clap::Args)]
struct TrackingArgs {
    /// Executive logs, one per vehicle.
    #[arg(required = true)]
    logs: Vec<PathBuf>,
    /// The animal's truth: its CSV (`t,x,y,...`), or the directory holding `animal1-truth.csv`
    /// (what `circum demo --out DIR` and `circum uvc-sim` write).
    #[arg(long)]
    truth: PathBuf,
    /// The UTC (Unix s) of the truth's time 0: the lab's `--epoch-unix` (`circum demo` prints
    /// it). Default: the earliest log's start, which trails it by the executives' start-up.
    #[arg(long, allow_negative_numbers = true)]
    epoch_unix: Option<f64>,
    /// Statistics from this many seconds of the truth's time on.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    from: f64,
    /// Write the figures here: `tracking-error.png` (error against time) and
    /// `tracking-paths.png` (paths, the animal, the estimate and its cloud every --cloud-every s).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Seconds between the clouds drawn in `tracking-paths.png`.
    #[arg(long, default_value_t = 60.0, allow_negative_numbers = true)]
    cloud_every: f64,
    /// Replace tracking-error.png and tracking-paths.png in --out.
    #[arg(long, requires = "out")]
    force: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        Command::Stats(a) => {
            let convention = a.convention.convention(a.abs);
            let options = StatsOptions {
                window: a.window.window()?,
                convention,
                ..StatsOptions::default()
            };
            let tests = compute(&a.logs, &a.name, options)?;
            let rows: Vec<TestRow> = tests
                .iter()
                .map(|(name, s)| TestRow::new(name, s))
                .collect();
            if a.json {
                outln!("{}", rows_to_json(&rows))?;
            } else {
                out!("{}", rows_to_table(&rows, convention))?;
            }
            Ok(())
        }
        Command::Plot(a) => {
            let options = StatsOptions {
                window: a.window.window()?,
                keep_samples: true,
                ..StatsOptions::default()
            };
            let tests = compute(&a.logs, &a.name, options)?;
            let inputs: Vec<replay::log_figures::PlotInput<'_>> = tests
                .iter()
                .map(|(test, stats)| replay::log_figures::PlotInput { test, stats })
                .collect();
            let names = replay::log_figures::figure_names(&inputs);
            super::output::fresh_files_in("--out", &a.out, &names, &a.logs, a.force)?;
            std::fs::create_dir_all(&a.out)
                .with_context(|| format!("creating {}", a.out.display()))?;
            let written = replay::log_figures::draw_all(&a.out, &inputs)?;
            if written.is_empty() {
                bail!("no samples to plot (try --all: by default only circumnavigation counts)");
            }
            for path in written {
                outln!("{}", path.display())?;
            }
            Ok(())
        }
        Command::Export(a) => export(&a.logs, &a.out, a.force),
        Command::Tracking(a) => tracking(&a),
    }
}

/// The names `circum replay tracking --out` writes.
const TRACKING_FIGURES: [&str; 2] = ["tracking-error.png", "tracking-paths.png"];

fn tracking(a: &TrackingArgs) -> anyhow::Result<()> {
    // Every flag is checked before anything is read or written.
    let from = flags::offset("--from", a.from, f64::INFINITY)?;
    let every = flags::duration("--cloud-every", a.cloud_every)?;
    let epoch = a
        .epoch_unix
        .map(|s| flags::epoch_unix("--epoch-unix", s))
        .transpose()?;
    let truth = if a.truth.is_dir() {
        a.truth.join("animal1-truth.csv")
    } else {
        a.truth.clone()
    };
    if let Some(dir) = &a.out {
        let mut inputs = a.logs.clone();
        inputs.push(truth.clone());
        let names = TRACKING_FIGURES.map(String::from);
        super::output::fresh_files_in("--out", dir, &names, &inputs, a.force)?;
    }
    let epoch = match epoch {
        Some(s) => s,
        None => earliest_start(&a.logs)?,
    };
    let tracks = replay::tracking::track_logs(&a.logs, &truth, epoch)?;
    if tracks.iter().all(|t| t.errors.is_empty()) {
        bail!(
            "no tracker estimate within {}'s time span (truth time 0 at UTC {epoch:.3}; \
             is --epoch-unix the run's?)",
            truth.display()
        );
    }
    outln!("truth time 0 at UTC {epoch:.3} s")?;
    out!("{}", replay::tracking::tracking_table(&tracks, from))?;
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let figure = dir.join(TRACKING_FIGURES[0]);
        replay::tracking::draw_errors(&figure, &tracks)?;
        outln!("{}", figure.display())?;
        let paths = dir.join(TRACKING_FIGURES[1]);
        let animal = replay::tracking::read_animal(&truth)?;
        replay::tracking::draw_paths(&paths, &tracks, &animal, from, every)?;
        outln!("{}", paths.display())?;
    }
    Ok(())
}

/// The earliest start (Unix s) the logs' metadata records.
fn earliest_start(logs: &[PathBuf]) -> anyhow::Result<f64> {
    let mut earliest: Option<u64> = None;
    for log in logs {
        let mut reader = LogReader::open(log).with_context(|| format!("{}", log.display()))?;
        // The metadata may follow the messages in a log written without seeking.
        while reader.info().start_unix_ns.is_none() && reader.next_message()?.is_some() {}
        if let Some(ns) = reader.info().start_unix_ns {
            earliest = Some(earliest.map_or(ns, |e| e.min(ns)));
        }
    }
    match earliest {
        Some(ns) => Ok(ns as f64 / 1e9),
        None => bail!("no log records its start; give --epoch-unix"),
    }
}

fn stem(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string())
}

fn total_bytes(logs: &[PathBuf]) -> u64 {
    logs.iter()
        .filter_map(|p| std::fs::metadata(p).ok())
        .map(|m| m.len())
        .sum()
}

/// Runs the stats over the logs and says on stderr what could not be used.
fn compute(
    logs: &[PathBuf],
    names: &[String],
    options: StatsOptions,
) -> anyhow::Result<Vec<(String, VehicleStats)>> {
    let found = stats_from_logs(logs, names, options, true)?;
    for report in &found.reports {
        if !report.is_clean() {
            eprintln!("{report}");
        }
    }
    if found.runs.len() > 1 {
        eprintln!(
            "warning: the logs come from {} different runs ({}): rows of one vehicle id merge across runs",
            found.runs.len(),
            found.runs.join(", ")
        );
    }
    for log in &found.without_origin {
        eprintln!("{log}: no ENU origin stored; used the logged /gps/enu fixes");
    }
    if found.undecodable > 0 {
        eprintln!(
            "{} messages did not decode and were skipped",
            found.undecodable
        );
    }
    for (test, s) in &found.tests {
        let k = s.skipped;
        if k.no_heading + k.no_targets + k.no_neighbour > 0 {
            eprintln!(
                "{test} {}: fixes without a heading {}, without targets {}; samples without a neighbour position {}",
                s.name, k.no_heading, k.no_targets, k.no_neighbour
            );
        }
    }
    Ok(found.tests)
}

/// One log's first pass: each topic's columns, and the messages that were not JSON.
struct Surveyed {
    columns: HashMap<String, Columns>,
    bad: u64,
}

/// Two passes per log: collect each topic's columns, then write the rows. Every log's first
/// pass comes before any file is written, so the files are known (and checked) first.
fn export(logs: &[PathBuf], out: &Path, force: bool) -> anyhow::Result<()> {
    let dir_of = |log: &Path| {
        if logs.len() > 1 {
            out.join(stem(log))
        } else {
            out.to_path_buf()
        }
    };
    let mut surveyed = Vec::new();
    for log in logs {
        let found = survey(log, &dir_of(log))?;
        let mut names: Vec<String> = found.columns.keys().map(|t| topic_file_name(t)).collect();
        names.sort();
        super::output::fresh_files_in("--out", &dir_of(log), &names, logs, force)?;
        surveyed.push(found);
    }
    for (log, found) in logs.iter().zip(surveyed) {
        write_tables(log, &dir_of(log), found, force)?;
    }
    Ok(())
}

/// The first pass over `log`: each topic's columns; none is an error (naming `dir`, where
/// nothing is then written).
fn survey(log: &Path, dir: &Path) -> anyhow::Result<Surveyed> {
    let mut columns: HashMap<String, Columns> = HashMap::new();
    let mut bad = 0u64;
    let mut reader = LogReader::open(log)?;
    let bar = progress_bar(total_bytes(&[log.to_path_buf()]));
    while let Some(m) = reader.next_message()? {
        match serde_json::from_slice::<serde_json::Value>(&m.data) {
            Ok(v) => columns.entry(m.topic.to_string()).or_default().observe(&v),
            Err(_) => bad += 1,
        }
        bar.set_position(reader.bytes_read());
    }
    bar.finish_and_clear();
    if !reader.report().is_clean() {
        eprintln!("{}", reader.report());
    }
    if columns.is_empty() {
        anyhow::bail!(
            "{}: no message could be read, nothing written to {} ({})",
            log.display(),
            dir.display(),
            reader.report()
        );
    }
    Ok(Surveyed { columns, bad })
}

/// The second pass over `log`: one CSV per topic in `dir`, each path printed once it is whole.
fn write_tables(
    log: &Path,
    dir: &Path,
    Surveyed { columns, bad }: Surveyed,
    force: bool,
) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut tables: HashMap<String, CsvTable<std::io::BufWriter<File>>> = HashMap::new();
    let mut reader = LogReader::open(log)?;
    let bar = progress_bar(total_bytes(&[log.to_path_buf()]));
    while let Some(m) = reader.next_message()? {
        let Ok(value) = serde_json::from_slice::<serde_json::Value>(&m.data) else {
            continue;
        };
        let topic = m.topic.to_string();
        if !tables.contains_key(&topic) {
            let path = dir.join(topic_file_name(&topic));
            let file = super::output::create(&path, force)
                .with_context(|| format!("creating {}", path.display()))?;
            let cols = columns.get(&topic).cloned().unwrap_or_default();
            tables.insert(
                topic.clone(),
                CsvTable::new(std::io::BufWriter::new(file), cols)?,
            );
        }
        if let Some(table) = tables.get_mut(&topic) {
            table.write_row(m.log_time_s(), &value)?;
        }
        bar.set_position(reader.bytes_read());
    }
    bar.finish_and_clear();
    if tables.is_empty() {
        anyhow::bail!(
            "{}: no message could be read, nothing written to {} ({})",
            log.display(),
            dir.display(),
            reader.report()
        );
    }
    let mut topics: Vec<String> = tables.keys().cloned().collect();
    topics.sort();
    for topic in topics {
        if let Some(table) = tables.remove(&topic) {
            table.finish()?;
            outln!("{}", dir.join(topic_file_name(&topic)).display())?;
        }
    }
    if bad > 0 {
        eprintln!(
            "{}: {bad} messages were not JSON and were skipped",
            log.display()
        );
    }
    Ok(())
}
