//! `circum sweep`: a grid over the simulator's model, every point one lab run in virtual time
//! ([`lab::sweep`]), one table row per run and vehicle. This module parses the arguments and
//! prints; the lab does the work.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use super::flags;
use anyhow::{bail, Context};
use lab::sweep::{parse_grid, Point, Row, Sweep};
use mission::config::MissionConfig;

/// Arguments of `circum sweep`.
#[derive(clap::Args)]
#[command(
    after_help = GRID_HELP,
    args_conflicts_with_subcommands = true,
    subcommand_negates_reqs = true
)]
pub struct Args {
    #[command(subcommand)]
    action: Option<Action>,
    /// The grid: a TOML file whose [grid] table lists values for uvc-sim's [vehicle.model]
    /// keys (and an optional `seeds` list); every combination is one run (see below).
    #[arg(required = true)]
    grid: Option<PathBuf>,
    /// Run only shard K of N (0 <= K < N): every N-th point from K on, as an array job's task K;
    /// its rows go to OUT/sweep-shard-K-of-N.csv with a manifest beside it, for `sweep merge`.
    #[arg(long, value_name = "K/N")]
    shard: Option<lab::shard::Shard>,
    /// The mission file with an [executive] table (default: the built-in configs/demo.toml).
    #[arg(long)]
    config: Option<PathBuf>,
    /// The base model the grid's values go into (a --sim-model file, as for circum demo);
    /// default: uvc-sim's defaults.
    #[arg(long)]
    sim_model: Option<PathBuf>,
    /// Directory for sweep.csv and the runs' logs (run-NNNN/, removed once read unless
    /// --keep-logs).
    #[arg(long, default_value = "logs/sweep")]
    out: PathBuf,
    /// Mission seconds each run lasts (default: the mission's duration).
    #[arg(long, allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Statistics only from this many mission seconds on (still only while circling).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    settle: f64,
    /// Runs at once, each on a thread of its own (0: one per core; at most 256).
    #[arg(long, default_value_t = 0)]
    jobs: u64,
    /// Keep every run's logs and ground truth under --out.
    #[arg(long)]
    keep_logs: bool,
    /// Replace an earlier sweep's sweep.csv, sweep.png and run-NNNN/ files in --out.
    #[arg(long)]
    force: bool,
    /// The statistics' signs: ours, or as the paper's Tables 2 and 3 (`paper`: |rho| and |beta|
    /// averaged, gamma's sign flipped), as `replay stats`.
    /// Run the executive as the paper's: v and omega from decaying weights, each fix taken as
    /// describing its arrival, no lag compensation, no current estimate (the mission's
    /// [executive] otherwise as written).
    #[arg(long)]
    paper_faithful: bool,
    #[arg(long, value_enum, default_value = "ours")]
    convention: super::replay::ConventionArg,
}

/// `circum sweep merge`.
#[derive(clap::Subcommand)]
enum Action {
    /// Join the shards of one sweep (`--shard K/N` runs, in one or more directories) into the
    /// table and sweep.csv one whole run would have written; names every point without rows
    /// and exits 1 if any is missing.
    Merge(MergeArgs),
}

#[derive(clap::Args)]
struct MergeArgs {
    /// Directories holding sweep-shard-*.toml and .csv files.
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Where sweep.csv goes (default: the first directory).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Replace an earlier sweep.csv there.
    #[arg(long)]
    force: bool,
}

const GRID_HELP: &str = "\
The grid file:
  seeds = [21, 22]                    # optional: every point once per mission seed
  vary = \"together\"                   # optional: every combination (the default), or
                                      # \"one_at_a_time\": each key alone, the others at the
                                      # base model's values (then also a table of rho_avg and
                                      # beta_avg per key and value, and OUT/sweep.png)
  [grid]                              # uvc-sim [vehicle.model] keys, each a list
  gps_latency_s = [0.0, 1.0, 2.0]
  turn_lag_s = [1.0, 3.0]
  current_mps = [[0.0, 0.0], [0.1, 0.0]]
Keys: speed_lag_s, turn_lag_s, current_mps, gps_period_s, gps_latency_s, gps_noise_m,
compass_noise_deg, compass_deviation_deg, turn_gain_scale, speed_gain_scale (every key of the model; one not in the grid keeps the base model's value).
Runs go in the grid's order: keys alphabetical, the last key fastest, then the seed
(one at a time: key by key, value by value, then the seed).
Each run is `circum demo --virtual` of the mission: the simulator, the executives and the
fleet link in one process on a paused clock, so a 600 s mission of three vehicles takes 0.55 s on
a quiet 2-core machine (bench/run, 2026-12-20).

Output: one row per run and vehicle, printed as a table and written to OUT/sweep.csv:
  run, the grid's keys, seed, vehicle, samples, rho_avg, abs_rho_avg, sigma_rho, beta_avg,
  sigma_beta, gamma_avg, sigma_gamma (replay's statistics, signed or as --convention says,
  while circling from --settle on), true_abs_rho_avg and true_sigma_gamma (the simulator's truth
  over the same samples: mean |rho|, and the phase error's spread with the true bearing).";

/// Most runs at once: each holds a mission's simulator and executives (tens of MB), and more
/// threads than this on any machine a lab has only wait for cores.
const MAX_JOBS: usize = 256;

pub fn run(args: Args) -> anyhow::Result<()> {
    if let Some(Action::Merge(m)) = args.action {
        return merge(m);
    }
    let Some(grid) = args.grid.clone() else {
        bail!("give a GRID file, or `circum sweep merge DIR...`");
    };
    let started = Instant::now();
    let plan = plan(&args, &grid)?;
    set_fleet_key(&plan.source, &plan.sweep.mission)?;
    // Held to the end: a second sweep into --out is refused, not mixed with this one.
    let _lock = claim_out(&args, &grid, &plan.points)?;
    outln!(
        "circum sweep: {} runs of {}, {} mission s each in virtual time",
        plan.points.len(),
        plan.source,
        plan.sweep.duration
    )?;
    if args.paper_faithful {
        outln!("--paper-faithful: {}", executive::config::PAPER_FAITHFUL)?;
    }
    let results = plan.sweep.run(&plan.points, plan.jobs)?;
    let outcome = gather(&plan.points, results);
    let failed = outcome.failures.len();
    let convention = args.convention.convention(false);
    out!(
        "{}",
        lab::sweep::table(&plan.keys, &outcome.rows, convention)
    )?;
    match args.shard {
        Some(shard) => write_shard(&args.out, shard, &plan, outcome, convention, started)?,
        None => write_whole(&args.out, &plan, &outcome.rows, started)?,
    }
    if failed > 0 {
        bail!("{failed} of {} runs failed (above)", plan.points.len());
    }
    Ok(())
}

/// A sweep as the arguments describe it, checked before any file is touched.
struct Plan {
    /// Where the mission came from, for messages.
    source: String,
    sweep: Sweep,
    jobs: usize,
    /// The base model the grid's values go into.
    model: uvc_sim::ModelParams,
    /// Points in the whole grid (a shard runs only some of them).
    grid_points: usize,
    /// The points this process runs, in the grid's order.
    points: Vec<Point>,
    /// The grid's keys, as the table's and the CSV's columns.
    keys: Vec<String>,
}

/// Reads the mission, the flags, the base model and the grid into a [`Plan`].
fn plan(args: &Args, grid: &Path) -> anyhow::Result<Plan> {
    let (source, mission, _) = flags::mission(args.config.as_deref(), args.paper_faithful)?;
    let duration = match args.duration {
        Some(d) => flags::duration("--duration", d)?,
        None => mission.duration,
    };
    flags::offset("--settle", args.settle, duration)?;
    let jobs = flags::count("--jobs", args.jobs, MAX_JOBS)?;
    let base = match &args.sim_model {
        Some(path) => lab::demo::read_sim_model(path)?,
        None => lab::demo::SimWorld::default(),
    };
    let (grid_points, points) = read_points(grid, args.shard, &base.model, mission.seed)?;
    let keys: Vec<String> = points[0].settings.iter().map(|(k, _)| k.clone()).collect();
    let lab::demo::SimWorld {
        model,
        actuator,
        uvc,
    } = base;
    let sweep = Sweep {
        mission,
        test: test_name(args),
        duration,
        settle_s: args.settle,
        out: args.out.clone(),
        keep_logs: args.keep_logs,
        convention: args.convention.convention(false),
        actuator,
        uvc,
    };
    Ok(Plan {
        source,
        sweep,
        jobs,
        model,
        grid_points,
        points,
        keys,
    })
}

/// The grid file's points (those of `shard` only, if given), and how many the whole grid has.
fn read_points(
    grid: &Path,
    shard: Option<lab::shard::Shard>,
    model: &uvc_sim::ModelParams,
    seed: u64,
) -> anyhow::Result<(usize, Vec<Point>)> {
    let grid_text =
        std::fs::read_to_string(grid).with_context(|| format!("cannot read {}", grid.display()))?;
    let all = parse_grid(&grid_text, model, seed)
        .map_err(|e| anyhow::anyhow!("{}: {e}", grid.display()))?;
    let grid_points = all.len();
    let points: Vec<_> = match shard {
        Some(shard) => all.into_iter().filter(|p| shard.has(p.index)).collect(),
        None => all,
    };
    if points.is_empty() {
        bail!("--shard leaves no point of the grid's {grid_points} to this shard");
    }
    Ok((grid_points, points))
}

/// The test's name in the figure's title: the mission file's stem, or `demo`.
fn test_name(args: &Args) -> String {
    args.config
        .as_ref()
        .and_then(|p| p.file_stem())
        .map_or_else(|| "demo".to_string(), |s| s.to_string_lossy().into_owned())
}

/// The fleet key the mission names, made up for this sweep.
fn set_fleet_key(source: &str, mission: &MissionConfig) -> anyhow::Result<()> {
    // The key goes only into this process's environment, before the sweep's threads start.
    let exec = executive::ExecutiveConfig::from_mission(mission)
        .map_err(|e| anyhow::anyhow!("{source}: {e}"))?;
    if let Some(name) = exec.and_then(|e| e.fleet).and_then(|f| f.key_env) {
        std::env::set_var(name, lab::demo::random_key());
    }
    Ok(())
}

/// Creates --out and locks it, once no earlier sweep's files there would be replaced unasked.
fn claim_out(
    args: &Args,
    grid: &Path,
    points: &[Point],
) -> anyhow::Result<telemetry::lock::DirLock> {
    // An earlier sweep's table, figure and runs are not replaced unasked.
    let mut names: Vec<String> = points
        .iter()
        .map(|p| format!("run-{:04}", p.index))
        .collect();
    match args.shard {
        Some(shard) => names.extend([
            format!("{}.csv", shard.name()),
            format!("{}.toml", shard.name()),
        ]),
        None => names.extend(["sweep.csv".to_string(), "sweep.png".to_string()]),
    }
    let inputs: Vec<PathBuf> = [
        Some(grid),
        args.config.as_deref(),
        args.sim_model.as_deref(),
    ]
    .into_iter()
    .flatten()
    .map(Path::to_path_buf)
    .collect();
    super::output::fresh_files_in("--out", &args.out, &names, &inputs, args.force)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    telemetry::lock::DirLock::acquire(&args.out).context("--out")
}

/// What the runs gave: every row, the points that ran, and why each other point failed.
struct Outcome {
    rows: Vec<Row>,
    done: Vec<usize>,
    /// By point index, as the shard's manifest keeps them.
    failures: BTreeMap<String, String>,
}

/// The runs' results joined, each failure reported on standard error as it is met.
fn gather(points: &[Point], results: Vec<Result<Vec<Row>, lab::demo::LabError>>) -> Outcome {
    let mut outcome = Outcome {
        rows: Vec::new(),
        done: Vec::new(),
        failures: BTreeMap::new(),
    };
    for (point, result) in points.iter().zip(results) {
        match result {
            Ok(r) => {
                outcome.rows.extend(r);
                outcome.done.push(point.index);
            }
            Err(e) => {
                eprintln!("circum sweep: run {} failed: {e}", point.index);
                outcome
                    .failures
                    .insert(point.index.to_string(), e.to_string());
            }
        }
    }
    outcome
}

/// A shard's rows and its manifest, for `sweep merge`.
fn write_shard(
    out: &Path,
    shard: lab::shard::Shard,
    plan: &Plan,
    outcome: Outcome,
    convention: replay::stats::Convention,
    started: Instant,
) -> anyhow::Result<()> {
    let csv_path = lab::shard::Manifest::csv_path(out, shard);
    lab::sweep::write_file(&csv_path, &lab::sweep::csv(&plan.keys, &outcome.rows))?;
    let manifest = lab::shard::Manifest {
        shard: shard.index,
        of: shard.count,
        points: plan.grid_points,
        table_header: lab::sweep::table_header(convention),
        csv_header: lab::sweep::header(&plan.keys).join(","),
        done: outcome.done,
        failed: outcome.failures,
    };
    let path = lab::shard::Manifest::path(out, shard);
    let text = toml::to_string(&manifest).context("cannot write the shard's manifest")?;
    lab::sweep::write_file(&path, &text)?;
    outln!(
        "shard {} of {}: {} of the grid's {} points, {} rows in {}; manifest {}; \
         wall time {:.1} s",
        shard.index,
        shard.count,
        plan.points.len(),
        plan.grid_points,
        outcome.rows.len(),
        csv_path.display(),
        path.display(),
        started.elapsed().as_secs_f64()
    )?;
    Ok(())
}

/// A whole sweep's sweep.csv and, when the grid varies one key at a time, its curves.
fn write_whole(out: &Path, plan: &Plan, rows: &[Row], started: Instant) -> anyhow::Result<()> {
    let csv_path = out.join("sweep.csv");
    lab::sweep::write_file(&csv_path, &lab::sweep::csv(&plan.keys, rows))?;
    let curves = lab::sweep::curves(&plan.keys, rows, &plan.model);
    if !curves.is_empty() {
        outln!(
            "\none at a time, around the base model (mean, and range over seeds and vehicles):"
        )?;
        out!("{}", lab::sweep::curves_table(&curves))?;
        let figure = out.join("sweep.png");
        lab::sweep::draw_curves(
            &figure,
            &format!("{} (one setting at a time)", plan.sweep.test),
            &curves,
        )?;
        outln!("figure: {}", figure.display())?;
    }
    outln!(
        "{} rows written to {}; wall time {:.1} s",
        rows.len(),
        csv_path.display(),
        started.elapsed().as_secs_f64()
    )?;
    Ok(())
}

/// `circum sweep merge DIR...`: the shards joined, printed and written as one run's.
fn merge(args: MergeArgs) -> anyhow::Result<()> {
    let merged = lab::shard::merge(&args.dirs)?;
    let out = args.out.clone().unwrap_or_else(|| args.dirs[0].clone());
    super::output::fresh_files_in("--out", &out, &["sweep.csv".to_string()], &[], args.force)?;
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    out!("{}", merged.table())?;
    let csv_path = out.join("sweep.csv");
    lab::sweep::write_file(&csv_path, &merged.csv())?;
    outln!(
        "merged {} shard(s): {} of {} points, {} rows written to {}",
        merged.shards,
        merged.points - merged.missing.len(),
        merged.points,
        merged.rows.len(),
        csv_path.display()
    )?;
    if !merged.missing.is_empty() {
        for (point, why) in &merged.missing {
            eprintln!("circum sweep merge: point {point} missing: {why}");
        }
        bail!(
            "{} of {} points have no rows (above)",
            merged.missing.len(),
            merged.points
        );
    }
    Ok(())
}
