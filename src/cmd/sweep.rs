//! `circum sweep`: a grid over the simulator's model, every point one lab run in virtual time
//! ([`lab::sweep`]), one table row per run and vehicle. This module parses the arguments and
//! prints; the lab does the work.

use std::path::PathBuf;
use std::time::Instant;

use super::flags;
use anyhow::{bail, Context};
use lab::sweep::{parse_grid, Sweep};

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
    let grid_text = std::fs::read_to_string(&grid)
        .with_context(|| format!("cannot read {}", grid.display()))?;
    let all = parse_grid(&grid_text, &base.model, mission.seed)
        .map_err(|e| anyhow::anyhow!("{}: {e}", grid.display()))?;
    let grid_points = all.len();
    let points: Vec<_> = match args.shard {
        Some(shard) => all.into_iter().filter(|p| shard.has(p.index)).collect(),
        None => all,
    };
    if points.is_empty() {
        bail!("--shard leaves no point of the grid's {grid_points} to this shard");
    }
    let keys: Vec<String> = points[0].settings.iter().map(|(k, _)| k.clone()).collect();

    // The key goes only into this process's environment, before the sweep's threads start.
    let exec = executive::ExecutiveConfig::from_mission(&mission)
        .map_err(|e| anyhow::anyhow!("{source}: {e}"))?;
    if let Some(name) = exec.and_then(|e| e.fleet).and_then(|f| f.key_env) {
        std::env::set_var(name, lab::demo::random_key());
    }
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
    let inputs: Vec<PathBuf> = [Some(&grid), args.config.as_ref(), args.sim_model.as_ref()]
        .into_iter()
        .flatten()
        .cloned()
        .collect();
    super::output::fresh_files_in("--out", &args.out, &names, &inputs, args.force)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    // Held to the end: a second sweep into --out is refused, not mixed with this one.
    let _lock = telemetry::lock::DirLock::acquire(&args.out).context("--out")?;

    let test = args
        .config
        .as_ref()
        .and_then(|p| p.file_stem())
        .map_or_else(|| "demo".to_string(), |s| s.to_string_lossy().into_owned());
    let sweep = Sweep {
        mission,
        test,
        duration,
        settle_s: args.settle,
        out: args.out.clone(),
        keep_logs: args.keep_logs,
        convention: args.convention.convention(false),
        actuator: base.actuator.clone(),
        uvc: base.uvc,
    };
    outln!(
        "circum sweep: {} runs of {source}, {duration} mission s each in virtual time",
        points.len()
    )?;
    if args.paper_faithful {
        outln!("--paper-faithful: {}", executive::config::PAPER_FAITHFUL)?;
    }
    let results = sweep.run(&points, jobs)?;
    let mut rows = Vec::new();
    let mut done = Vec::new();
    let mut failures = std::collections::BTreeMap::new();
    for (point, result) in points.iter().zip(results) {
        match result {
            Ok(r) => {
                rows.extend(r);
                done.push(point.index);
            }
            Err(e) => {
                eprintln!("circum sweep: run {} failed: {e}", point.index);
                failures.insert(point.index.to_string(), e.to_string());
            }
        }
    }
    let failed = failures.len();
    let convention = args.convention.convention(false);
    out!("{}", lab::sweep::table(&keys, &rows, convention))?;
    if let Some(shard) = args.shard {
        let csv_path = lab::shard::Manifest::csv_path(&args.out, shard);
        lab::sweep::write_file(&csv_path, &lab::sweep::csv(&keys, &rows))?;
        let manifest = lab::shard::Manifest {
            shard: shard.index,
            of: shard.count,
            points: grid_points,
            table_header: lab::sweep::table_header(convention),
            csv_header: lab::sweep::header(&keys).join(","),
            done,
            failed: failures,
        };
        let path = lab::shard::Manifest::path(&args.out, shard);
        let text = toml::to_string(&manifest).context("cannot write the shard's manifest")?;
        lab::sweep::write_file(&path, &text)?;
        outln!(
            "shard {} of {}: {} of the grid's {grid_points} points, {} rows in {}; manifest {}; \
             wall time {:.1} s",
            shard.index,
            shard.count,
            points.len(),
            rows.len(),
            csv_path.display(),
            path.display(),
            started.elapsed().as_secs_f64()
        )?;
        if failed > 0 {
            bail!("{failed} of {} runs failed (above)", points.len());
        }
        return Ok(());
    }
    let csv_path = args.out.join("sweep.csv");
    lab::sweep::write_file(&csv_path, &lab::sweep::csv(&keys, &rows))?;
    let curves = lab::sweep::curves(&keys, &rows, &base.model);
    if !curves.is_empty() {
        outln!(
            "\none at a time, around the base model (mean, and range over seeds and vehicles):"
        )?;
        out!("{}", lab::sweep::curves_table(&curves))?;
        let figure = args.out.join("sweep.png");
        lab::sweep::draw_curves(
            &figure,
            &format!("{} (one setting at a time)", sweep.test),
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
    if failed > 0 {
        bail!("{failed} of {} runs failed (above)", points.len());
    }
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
