//! `circum station`: the shore station ([`station`]): listens to the fleet, shows it live, sends
//! the target feed, logs what it heard. This module parses the arguments and prints.

use std::path::PathBuf;

use anyhow::Context;

use super::flags;
use mission::config::MissionConfig;
use station::{StationConfig, StationOptions};

/// Arguments of `circum station`.
#[derive(clap::Args)]
pub struct Args {
    /// The station's file (it names the mission file the vehicles run).
    config: PathBuf,
    /// Mission seconds per wall second, as the executives run.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    time_scale: f64,
    /// The lab's simulated UTC start, as the executives' --epoch-unix (default: the system's UTC
    /// at time scale 1; at another scale, a clock starting now).
    #[arg(long, allow_negative_numbers = true)]
    epoch_unix: Option<f64>,
    /// Stop after this many mission seconds (default: at Ctrl-C or SIGTERM).
    #[arg(long, allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Write the log here instead of the station file's directory.
    #[arg(long)]
    log_dir: Option<PathBuf>,
    /// Serve the live view (Foxglove WebSocket) on this address, or `off`; default: as the
    /// station file's [live] says (off when it is absent).
    #[arg(long)]
    live: Option<String>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&args.config)
        .with_context(|| format!("cannot read {}", args.config.display()))?;
    let mut config = StationConfig::from_toml_str(&text)
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.config.display()))?;
    // As `circum run --live`: the address replaces the file's, its other settings stay.
    if let Some(value) = &args.live {
        config.live = flags::live("--live", value)?.map(|bind| match config.live.take() {
            Some(configured) => live::LiveConfig { bind, ..configured },
            None => live::LiveConfig::new(bind),
        });
    }
    let mission_path = config.mission_path(&args.config);
    let mission_text = std::fs::read_to_string(&mission_path)
        .with_context(|| format!("cannot read {}", mission_path.display()))?;
    let mission = MissionConfig::from_toml_str(&mission_text)
        .map_err(|e| anyhow::anyhow!("{}: {e}", mission_path.display()))?;
    flags::time_scale("--time-scale", args.time_scale)?;
    if let Some(d) = args.duration {
        flags::duration("--duration", d)?;
    }
    let clock = super::run::clock(
        args.epoch_unix,
        args.time_scale,
        args.duration.unwrap_or(mission.duration),
    )?;
    let runtime = tokio::runtime::Runtime::new().context("cannot start the tokio runtime")?;
    let (started_tx, started_rx) = tokio::sync::oneshot::channel();
    let options = StationOptions {
        clock,
        time_scale: args.time_scale,
        duration: args.duration,
        log_dir: args.log_dir,
        config_text: text,
        targets_file: config.targets_path(&args.config),
        started: Some(started_tx),
    };
    let report = runtime.block_on(async {
        let station = station::run(&config, &mission, options, super::signals::interrupted());
        tokio::pin!(station);
        tokio::select! {
            started = started_rx => {
                if let Ok(s) = started {
                    let live = s.live.map_or("off".to_string(), |a| format!("ws://{a}"));
                    // A closed stdout must not stop the station.
                    let _ = outln!("station listening: fleet udp={} live {live}", s.fleet);
                }
                station.await
            }
            done = &mut station => done,
        }
    })?;
    for f in &report.log.files {
        outln!("log {}", f.display())?;
    }
    outln!(
        "reports {:?} target sets sent {} silence warnings {}",
        report.reports,
        report.feeds_sent,
        report.silence_warnings
    )?;
    if let Some(l) = report.live {
        outln!("live: {l}")?;
    }
    Ok(())
}
