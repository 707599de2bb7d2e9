//! `circum sim`: run the pure simulation of a mission and write its CSV, summary and figures.

use std::fs::File;
use std::io::{BufWriter, IsTerminal};
use std::path::PathBuf;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use mission::config::MissionConfig;
use mission::sim;
use mission::sim_log::{SimLog, SimLogOptions};
use replay::draw::{draw_time_series, draw_trajectories};
use replay::sim_figures::{sim_error_panels, sim_trajectory_figure};
use telemetry::write::LogCompression;

/// Arguments of `circum sim`.
#[derive(clap::Args)]
pub struct Args {
    /// The mission file (TOML).
    pub config: PathBuf,
    /// Directory for trajectory.csv, summary.json, trajectories.png and errors.png.
    #[arg(long)]
    pub out: PathBuf,
    /// Skip the figures.
    #[arg(long)]
    pub no_figures: bool,
    /// Skip the MCAP logs (one per vehicle in DIR, the executive's topics, for replay).
    #[arg(long)]
    pub no_log: bool,
    /// The logs' chunk compression: none by default (fastest; the logs are made again from the
    /// config), lz4 about a third of the size, zstd about a fifth (Fig. 2: 55, 17 and 12 MB).
    #[arg(long, value_enum, default_value_t = Compression::None)]
    pub log_compression: Compression,
    /// Replace an earlier run's trajectory.csv, summary.json and figures in --out.
    #[arg(long)]
    pub force: bool,
}

/// `--log-compression`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Compression {
    None,
    Lz4,
    Zstd,
}

impl From<Compression> for LogCompression {
    fn from(c: Compression) -> Self {
        match c {
            Compression::None => LogCompression::None,
            Compression::Lz4 => LogCompression::Lz4,
            Compression::Zstd => LogCompression::Zstd,
        }
    }
}

/// Bytes of trajectory.csv per vehicle and step: 171 in configs/fig2-ten-robots.toml (10
/// vehicles), 172 in demo.toml, 156 in table2-single-target.toml (measured 2026-12-24).
const CSV_BYTES_PER_ROW: f64 = 175.0;
/// Bytes of the MCAP logs per vehicle and step, by `--log-compression`: fig2's ten logs were
/// 1827, 581 and 401 bytes per row uncompressed, with lz4 and with zstd (demo.toml's 1735
/// uncompressed; measured the same day).
fn log_bytes_per_row(c: Compression) -> f64 {
    match c {
        Compression::None => 1900.0,
        Compression::Lz4 => 600.0,
        Compression::Zstd => 420.0,
    }
}
/// The summary and the figures, whatever the duration (the figures' samples are bounded).
const FIXED_BYTES: f64 = 5e6;

/// Before anything is written: no earlier run's files replaced unasked, the config not written
/// over, and room for the whole run in --out (the estimate and the free space both said).
fn check_outputs(args: &Args, config: &MissionConfig) -> anyhow::Result<()> {
    let mut names = vec!["trajectory.csv".to_string(), "summary.json".to_string()];
    if !args.no_figures {
        names.extend(["trajectories.png".to_string(), "errors.png".to_string()]);
    }
    let inputs = [args.config.clone()];
    super::output::fresh_files_in("--out", &args.out, &names, &inputs, args.force)?;
    let rows = config.steps() as f64 * config.n() as f64;
    let per_row = CSV_BYTES_PER_ROW
        + if args.no_log {
            0.0
        } else {
            log_bytes_per_row(args.log_compression)
        };
    super::output::room_for(
        "--out",
        &args.out,
        rows * per_row + FIXED_BYTES,
        &format!(
            "{} steps x {} vehicle(s) x {} B",
            config.steps(),
            config.n(),
            message_text::Num(per_row)
        ),
    )
}

/// Runs shorter than this many vehicle-steps get no progress bar.
const PROGRESS_MIN: u64 = 200_000;

pub fn run(args: Args) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&args.config)
        .with_context(|| format!("reading {}", args.config.display()))?;
    let config = MissionConfig::from_toml_str(&text)
        .with_context(|| format!("{} is refused", args.config.display()))?;
    check_outputs(&args, &config)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    // Held to the end: a second run into --out is refused, not mixed with this one.
    let _lock = telemetry::lock::DirLock::acquire(&args.out).context("--out")?;

    let total = config.steps();
    let bar = if std::io::stderr().is_terminal() && total * config.n() as u64 >= PROGRESS_MIN {
        ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr())
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} steps ({eta} left)")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let facts = config
        .check()
        .with_context(|| format!("{} is refused", args.config.display()))?;
    let mut log = if args.no_log {
        None
    } else {
        let mut log = SimLog::create(
            &args.out,
            &config,
            &text,
            &facts.allocation,
            executive::ExecutiveConfig::from_mission(&config)
                .map_err(|e| anyhow::anyhow!("{}: {e}", args.config.display()))?
                .and_then(|e| e.origin)
                .unwrap_or(mission::sim_log::DEFAULT_ORIGIN),
            std::time::SystemTime::now(),
            SimLogOptions {
                compression: args.log_compression.into(),
                ..SimLogOptions::for_fleet(config.n())
            },
        )?;
        log.targets(0.0, &facts.targets)?;
        Some(log)
    };
    // Rows go to the CSV and the logs as each step makes them; only the summary and the
    // figures' bounded samples stay in memory.
    let csv_path = args.out.join("trajectory.csv");
    let file =
        File::create(&csv_path).with_context(|| format!("creating {}", csv_path.display()))?;
    let mut csv = sim::CsvWriter::new(BufWriter::new(file))
        .with_context(|| format!("writing {}", csv_path.display()))?;
    let out = sim::run_streaming(
        &config,
        (total / 200).max(1),
        |done, _| bar.set_position(done),
        |rows, targets| -> anyhow::Result<()> {
            csv.write_rows(rows)
                .with_context(|| format!("writing {}", csv_path.display()))?;
            if let Some(l) = log.as_mut() {
                l.step(rows, targets)
                    .context("writing the simulation's MCAP logs")?;
            }
            Ok(())
        },
    )?;
    bar.finish_and_clear();
    csv.finish()
        .with_context(|| format!("writing {}", csv_path.display()))?;

    let summary = args.out.join("summary.json");
    let json = serde_json::to_string_pretty(&out.summary)?;
    std::fs::write(&summary, json + "\n")
        .with_context(|| format!("writing {}", summary.display()))?;

    if !args.no_figures {
        let title = config.name.clone().unwrap_or_else(|| {
            args.config
                .file_stem()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_default()
        });
        let plan = sim_trajectory_figure(&out, &title);
        draw_trajectories(&args.out.join("trajectories.png"), &plan, (1000, 900))?;
        let panels = sim_error_panels(&out);
        draw_time_series(
            &args.out.join("errors.png"),
            &format!(
                "{title}: errors{}",
                replay::sim_figures::decimation_note(out.samples.stride)
            ),
            "t (s)",
            &panels,
            (1100, 900),
        )?;
    }

    // Last, so the figures are drawn while the writer threads finish the logs.
    if let Some(log) = log {
        for f in log.finish()? {
            outln!("log {}", f.display())?;
        }
    }

    let s = &out.summary;
    let settled = s
        .all_settled_at
        .map_or("not all vehicles settled".to_string(), |t| {
            format!("all vehicles settled by t = {t:.1} s")
        });
    outln!(
        "{} steps, {} vehicles: {settled}; wrote {}",
        s.steps,
        s.vehicles.len(),
        args.out.display()
    )?;
    Ok(())
}
