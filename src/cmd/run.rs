//! `circum run`: the mission executive of one vehicle (backseat computer).

use std::path::PathBuf;
use std::sync::Arc;
use std::time::SystemTime;

use anyhow::Context;

use super::flags;
use executive::core::clock::unix_s;
use executive::core::{Clock, ScaledUtc, SystemUtc};
use executive::{ExecutiveConfig, RunOptions};
use mission::config::MissionConfig;

/// Arguments of `circum run`.
#[derive(clap::Args)]
pub struct Args {
    /// The mission file (with an [executive] table).
    config: PathBuf,
    /// This vehicle's id in the mission.
    #[arg(long)]
    vehicle: u32,
    /// Mission seconds per wall second (match `circum uvc-sim --time-scale`).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    time_scale: f64,
    /// Stop after this many mission seconds (default: the mission's duration).
    #[arg(long, allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Write logs here instead of the config's directory.
    #[arg(long)]
    log_dir: Option<PathBuf>,
    /// The lab's simulated UTC clock: it reads this instant (Unix seconds) at this wall instant
    /// and runs at --time-scale from there. The simulator and every executive of a lab run share
    /// it. Default: the system's UTC at time scale 1; at another scale, a clock starting now.
    #[arg(long, allow_negative_numbers = true)]
    epoch_unix: Option<f64>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&args.config)
        .with_context(|| format!("cannot read {}", args.config.display()))?;
    let mission = MissionConfig::from_toml_str(&text)
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.config.display()))?;
    let exec = ExecutiveConfig::from_mission(&mission)
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.config.display()))?
        .ok_or_else(|| {
            anyhow::anyhow!(
                "{}: the mission has no [executive] table",
                args.config.display()
            )
        })?;
    flags::time_scale("--time-scale", args.time_scale)?;
    let clock: Arc<dyn Clock> = match args.epoch_unix {
        Some(s) => Arc::new(ScaledUtc::new(
            flags::epoch_unix("--epoch-unix", s)?,
            args.time_scale,
        )),
        None if args.time_scale == 1.0 => Arc::new(SystemUtc),
        None => Arc::new(ScaledUtc::new(unix_s(SystemTime::now()), args.time_scale)),
    };
    if let Some(d) = args.duration {
        flags::duration("--duration", d)?;
    }
    let options = RunOptions {
        vehicle: args.vehicle,
        time_scale: args.time_scale,
        duration: args.duration,
        log_dir: args.log_dir,
        config_text: text,
        clock,
    };
    let runtime = tokio::runtime::Runtime::new().context("cannot start the tokio runtime")?;
    let report = runtime.block_on(executive::run(
        &mission,
        &exec,
        options,
        super::signals::interrupted(),
    ))?;
    for f in &report.log.files {
        outln!("log {}", f.display())?;
    }
    outln!(
        "periods {} overruns {} messages {}",
        report.periods,
        report.overruns,
        report.log.messages
    )?;
    let mut latency = report.answer_to_command_s.clone();
    latency.sort_by(f64::total_cmp);
    if !latency.is_empty() {
        let at = |p: f64| latency[((latency.len() - 1) as f64 * p).round() as usize] * 1e3;
        outln!(
            "answer to command written: p50 {:.2} ms p99 {:.2} ms ({} commands)",
            at(0.5),
            at(0.99),
            latency.len()
        )?;
    }
    Ok(())
}
