//! `circum run`: the mission executive of one vehicle (backseat computer).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::SystemTime;

use anyhow::{bail, Context};

use super::flags;
use executive::core::clock::unix_s;
use executive::core::{Clock, ScaledUtc, SystemUtc};
use executive::{ExecutiveConfig, RunOptions, RunReport};
use message_text::Num;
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
    /// Start this mission file on the frontseat (`$OMSTART`, waiting for its acknowledgement,
    /// retrying) before taking the helm; a start that is never acknowledged ends the run.
    #[arg(long, value_name = "MISSION")]
    start_mission: Option<String>,
    /// Serve the live view (Foxglove WebSocket) on this address, or `off`; default: as
    /// [executive.live] says (off when it is absent).
    #[arg(long)]
    live: Option<String>,
    /// A calibration run (paper sec. 3): held motor and yaw-fin settings instead of the
    /// controller's commands ([executive.calibration], default: 16 settings of 45 s, always
    /// turning), the safety envelope on; the log is for `circum calibrate`. Without --duration
    /// the run lasts the schedule and a minute.
    #[arg(long)]
    calibration: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let (text, mission, mut exec) = read_config(&args.config)?;
    flags::time_scale("--time-scale", args.time_scale)?;
    if let Some(d) = args.duration {
        flags::duration("--duration", d)?;
    }
    // Held to the end: a second executive commanding the same frontseat is refused.
    let _frontseat_lock = frontseat_lock(&exec, args.vehicle)?;
    let clock = clock(
        args.epoch_unix,
        args.time_scale,
        args.duration.unwrap_or(mission.duration),
    )?;
    let run_id = run_id(args.epoch_unix);
    let duration = calibration_duration(&mut exec, &args)?;
    if let Some(value) = &args.live {
        exec.live = flags::live("--live", value)?.map(|bind| match exec.live.take() {
            Some(configured) => live::LiveConfig { bind, ..configured },
            None => live::LiveConfig::new(bind),
        });
    }
    let options = RunOptions {
        vehicle: args.vehicle,
        time_scale: args.time_scale,
        duration,
        log_dir: args.log_dir,
        config_text: text,
        clock,
        run_id,
        start_mission: args.start_mission,
        live: None,
        datagrams: executive::run::Datagrams::Udp,
    };
    let report = execute(&mission, &exec, options, args.vehicle)?;
    print_report(&report, args.vehicle)
}

/// The mission file's text, the mission, and its [executive] table (which it must have).
fn read_config(config: &Path) -> anyhow::Result<(String, MissionConfig, ExecutiveConfig)> {
    let text = std::fs::read_to_string(config)
        .with_context(|| format!("cannot read {}", config.display()))?;
    let mission = MissionConfig::from_toml_str(&text)
        .map_err(|e| anyhow::anyhow!("{}: {e}", config.display()))?;
    let exec = ExecutiveConfig::from_mission(&mission)
        .map_err(|e| anyhow::anyhow!("{}: {e}", config.display()))?
        .ok_or_else(|| {
            anyhow::anyhow!("{}: the mission has no [executive] table", config.display())
        })?;
    Ok((text, mission, exec))
}

/// The log's run id.
fn run_id(epoch_unix: Option<f64>) -> String {
    // Executives given one --epoch-unix are one lab run; each other start is its own.
    match epoch_unix {
        Some(s) => telemetry::write::epoch_run_id(
            std::time::UNIX_EPOCH + std::time::Duration::from_secs_f64(s.max(0.0)),
        ),
        None => telemetry::write::new_run_id(),
    }
}

/// The run's duration: --duration, or for a calibration run without it the schedule and a
/// minute (the schedule, default if absent, checked).
fn calibration_duration(exec: &mut ExecutiveConfig, args: &Args) -> anyhow::Result<Option<f64>> {
    let mut duration = args.duration;
    if args.calibration {
        let settings = exec.calibration.get_or_insert_with(Default::default);
        settings
            .validate()
            .map_err(|e| anyhow::anyhow!("{}: executive.{e}", args.config.display()))?;
        let schedule_s = settings.hold_s * settings.settings as f64;
        duration = duration.or(Some(schedule_s + 60.0));
    }
    Ok(duration)
}

/// Runs the executive to the end (Ctrl-C stops it), with the live view when one is configured.
fn execute(
    mission: &MissionConfig,
    exec: &ExecutiveConfig,
    mut options: RunOptions,
    vehicle: u32,
) -> anyhow::Result<RunReport> {
    let runtime = tokio::runtime::Runtime::new().context("cannot start the tokio runtime")?;
    runtime.block_on(async {
        let server = match exec.live.clone() {
            Some(config) => {
                let name = format!("circum vehicle {vehicle}");
                let server = executive::live_view::start_live(mission, exec, config, &name)
                    .await
                    .context("live view")?;
                // A closed stdout must not stop the vehicle.
                let _ = outln!("live view ws://{}", server.address());
                options.live = Some(server.tx());
                Some(server)
            }
            None => None,
        };
        let report = executive::run(mission, exec, options, super::signals::interrupted()).await;
        if let Some(server) = server {
            let counts = server.stop().await;
            let _ = outln!("live view: {counts}");
        }
        anyhow::Ok(report?)
    })
}

/// The run's logs and counts; a shortfall is an error, after them.
fn print_report(report: &RunReport, vehicle: u32) -> anyhow::Result<()> {
    for f in &report.log.files {
        outln!("log {}", f.display())?;
    }
    outln!(
        "periods {} late {} missed {} messages {}",
        report.periods,
        report.overruns,
        report.missed,
        report.log.messages
    )?;
    if report.frontseat_events_dropped > 0 {
        outln!(
            "frontseat events dropped {}",
            report.frontseat_events_dropped
        )?;
    }
    outln!(
        "commanded {} of {} periods, circling {}",
        report.progress.commanded,
        report.progress.periods,
        report.progress.circling
    )?;
    if let Some(short) = &report.shortfall {
        bail!("vehicle {vehicle}: {short}");
    }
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

/// Where the frontseat locks are: `$CIRCUM_LOCK_DIR` (the service unit's state directory, shared
/// by its instances and a shell), else the system's temporary directory.
fn lock_dir() -> PathBuf {
    std::env::var_os("CIRCUM_LOCK_DIR")
        .filter(|d| !d.is_empty())
        .map_or_else(std::env::temp_dir, PathBuf::from)
}

/// A serial device as the kernel names it: `/dev/serial/by-id/...` and `/dev/ttyUSB0` are one
/// frontseat (the path as written when it does not resolve).
fn canonical_device(path: &str) -> String {
    std::fs::canonicalize(path).map_or_else(|_| path.to_string(), |p| p.display().to_string())
}

/// A TCP address as the socket it reaches: `localhost:5000` and `127.0.0.1:5000` are one
/// frontseat (its first IPv4 address, else its first; as written when it does not resolve).
fn canonical_address(address: &str) -> String {
    use std::net::ToSocketAddrs as _;
    let Ok(resolved) = address.to_socket_addrs() else {
        return address.to_string();
    };
    let resolved: Vec<std::net::SocketAddr> = resolved.collect();
    resolved
        .iter()
        .find(|a| a.is_ipv4())
        .or(resolved.first())
        .map_or_else(|| address.to_string(), |a| a.to_string())
}

/// One executive per frontseat: a lock named for the vehicle's frontseat (its serial device or
/// the socket its address reaches), whichever vehicle id the run was given; the kernel's lock
/// goes with its holder, so a dead holder's lock file is taken over.
fn frontseat_lock(
    exec: &ExecutiveConfig,
    vehicle: u32,
) -> anyhow::Result<Option<telemetry::lock::DirLock>> {
    use drivers::transport::TransportConfig;
    let Some(frontseat) = exec
        .vehicles
        .iter()
        .find(|v| v.id == vehicle)
        .and_then(|v| v.frontseat.as_ref())
    else {
        // The run refuses an unknown or virtual vehicle with its own words.
        return Ok(None);
    };
    let target = match &frontseat.transport {
        TransportConfig::Serial { path, .. } => canonical_device(path),
        TransportConfig::Tcp { address } => canonical_address(address),
        TransportConfig::Memory { name } => name.clone(),
    };
    let key: String = target
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    let what = format!(
        "the frontseat {} (vehicle {vehicle} of this mission)",
        frontseat.transport
    );
    let name = format!("circum-frontseat-{key}.lock");
    let lock = telemetry::lock::DirLock::acquire_named(&lock_dir(), &name, &what)?;
    Ok(Some(lock))
}

/// The UTC clock of `--epoch-unix` and `--time-scale` (already checked): the lab's simulated
/// UTC from that start, the system's at time scale 1 without one, else one starting now. It
/// must read within 2000-2100 from now to the end of `mission_s` mission seconds: a log stamped
/// outside cannot be placed, and a year like 4249 saturates every log time.
pub fn clock(
    epoch_unix: Option<f64>,
    time_scale: f64,
    mission_s: f64,
) -> anyhow::Result<Arc<dyn Clock>> {
    let clock: Arc<dyn Clock> = match epoch_unix {
        Some(s) => Arc::new(ScaledUtc::new(
            flags::epoch_unix("--epoch-unix", s)?,
            time_scale,
        )),
        None if time_scale == 1.0 => Arc::new(SystemUtc),
        None => Arc::new(ScaledUtc::new(unix_s(SystemTime::now()), time_scale)),
    };
    let (start, end) = (clock.now(), clock.now() + mission_s);
    flags::utc_window(start, end).map_err(|why| {
        let given = match epoch_unix {
            Some(e) => format!(
                "--epoch-unix {} with --time-scale {}",
                Num(e),
                Num(time_scale)
            ),
            None => format!("the system clock with --time-scale {}", Num(time_scale)),
        };
        anyhow::anyhow!("{given}: {why}")
    })?;
    Ok(clock)
}
