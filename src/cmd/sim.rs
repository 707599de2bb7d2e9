//! `circum sim`: run the pure simulation of a mission and write its CSV, summary, figures and
//! logs. What is written is `lab::sim_outputs`; here are the flags, the clock and the printing.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::SystemTime;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use lab::sim_log::{RunStamp, SimLogOptions};
use lab::sim_outputs::{self, LogPlan, SimJob};
use mission::config::MissionConfig;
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

/// A bar on a terminal for a long run; hidden otherwise.
fn progress_bar(config: &MissionConfig) -> ProgressBar {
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
    bar
}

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

    let bar = progress_bar(&config);
    let facts = config
        .check()
        .with_context(|| format!("{} is refused", args.config.display()))?;
    let log = if args.no_log {
        None
    } else {
        Some(LogPlan {
            origin: sim_outputs::origin(&config)
                .map_err(|e| anyhow::anyhow!("{}: {e}", args.config.display()))?,
            // Read here, not in lab: its tests fix the run and its start.
            stamp: RunStamp {
                start: SystemTime::now(),
                run_id: telemetry::write::new_run_id(),
            },
            options: SimLogOptions {
                compression: args.log_compression.into(),
                ..SimLogOptions::for_fleet(config.n())
            },
        })
    };
    let title = (!args.no_figures).then(|| sim_outputs::title(&config, &args.config));
    let job = SimJob {
        config: &config,
        config_text: &text,
        facts: &facts,
        figures: title.as_deref(),
        log: log.as_ref(),
    };
    let written = sim_outputs::write(&args.out, &job, |done, total| {
        if done < total {
            bar.set_position(done);
        } else if !bar.is_finished() {
            bar.finish_and_clear();
        }
    })?;
    for f in &written.logs {
        outln!("log {}", f.display())?;
    }

    let s = &written.summary;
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
