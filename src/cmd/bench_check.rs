//! `circum bench-check`: a guided session against a real frontseat on the bench (props clear of
//! the water) that asks the vehicle what no public source says, one thing at a time, and writes
//! the behaviour profile its answers match as a file `circum uvc-sim` loads.
//!
//! The steps and their judgement are the sans-IO [`bench_check::BenchSession`]; this shell only
//! connects, moves bytes, reads the clock (scaled by `--time-scale`, for a lab run against
//! `circum uvc-sim`), waits for the operator's Enter, and records every byte in and out with the
//! session's events to MCAP (`/frontseat/rx`, `/frontseat/tx`, `/events`).

use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

use anyhow::{bail, Context};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::time::Instant;

use bench_check::{BenchPlan, BenchSession, Output, Report};
use drivers::transport::TransportConfig;
use telemetry::write::{Geodetic, LogConfig, LogWriter, RunInfo};
use telemetry::{Direction, FrontseatSentence, LogEvent, LogLevel};

/// Arguments of `circum bench-check`.
#[derive(clap::Args)]
pub struct Args {
    /// The frontseat over TCP, HOST:PORT (a serial-to-Ethernet bridge, or `circum uvc-sim`).
    #[arg(long, required_unless_present = "serial", conflicts_with = "serial")]
    tcp: Option<String>,
    /// The frontseat's serial port (8N1, no flow control), e.g. /dev/ttyUSB0.
    #[arg(long)]
    serial: Option<String>,
    /// The serial port's rate.
    #[arg(long, default_value_t = drivers::transport::DEFAULT_BAUD)]
    baud: u32,
    /// The mission file on the UVC that `$OMSTART` starts (a park-for-backseat mission).
    #[arg(long)]
    mission: String,
    /// Go on to each step without waiting for Enter.
    #[arg(long)]
    yes: bool,
    /// Where the MCAP record of every byte goes.
    #[arg(long, default_value = "logs/bench")]
    log_dir: PathBuf,
    /// The profile file to write (default: bench-profile.toml in --log-dir); `circum uvc-sim`
    /// loads it with `[uvc] profile_file = "..."` or `--profile`.
    #[arg(long)]
    profile_out: Option<PathBuf>,
    /// The small `$OMP`'s command timeout (s), the one the lapse step lets run out.
    #[arg(long, default_value_t = 3)]
    lapse_timeout_s: u32,
    /// The small `$OMP`'s motor byte, in hex (80 is neutral).
    #[arg(long, default_value = "90", value_parser = parse_motor_byte)]
    small_motor: u8,
    /// Vehicle seconds per wall second: only against `circum uvc-sim --time-scale` (the same).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    time_scale: f64,
    /// Seconds to wait for the connection.
    #[arg(long, default_value_t = 10.0)]
    connect_timeout_s: f64,
}

fn parse_motor_byte(text: &str) -> Result<u8, String> {
    let digits = text.trim_start_matches("0x").trim_start_matches("0X");
    u8::from_str_radix(digits, 16)
        .map_err(|e| format!("{text:?} is not a byte in hex (00 to FF): {e}"))
}

/// The vehicle's clock of the session: wall time since `start`, times the scale.
#[derive(Clone, Copy)]
struct SessionClock {
    start: Instant,
    scale: f64,
}

impl SessionClock {
    fn now(&self) -> f64 {
        self.start.elapsed().as_secs_f64() * self.scale
    }
    fn instant_of(&self, t: f64) -> Instant {
        self.start + Duration::from_secs_f64((t / self.scale).max(0.0))
    }
}

/// The session's MCAP log.
struct BenchLog {
    writer: LogWriter,
}

impl BenchLog {
    fn bytes(&mut self, t: f64, outgoing: bool, bytes: &[u8]) -> anyhow::Result<()> {
        let record = FrontseatSentence {
            direction: if outgoing {
                Direction::Tx
            } else {
                Direction::Rx
            },
            // every byte, exactly: printable ASCII as is, the rest (\r, \n, noise) escaped
            text: bytes.escape_ascii().to_string(),
        };
        Ok(self.writer.write_now(t, &record)?)
    }
    fn event(&mut self, t: f64, kind: &str, text: &str) -> anyhow::Result<()> {
        let record = LogEvent::new(t, LogLevel::Info, "bench-check", kind, text);
        Ok(self.writer.write_now(t, &record)?)
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    super::flags::time_scale("--time-scale", args.time_scale)?;
    let transport = transport_of(&args)?;
    let plan = plan_of(&args)?;
    let profile_out = args
        .profile_out
        .clone()
        .unwrap_or_else(|| args.log_dir.join("bench-profile.toml"));
    let mut log = open_log(&args, &transport, &plan)?;
    outln!(
        "circum bench-check: {transport}; {} steps, at most {:.0} s of the vehicle's time besides your Enter presses",
        12,
        plan.longest_session_s()
    )?;
    let runtime = tokio::runtime::Runtime::new().context("cannot start the tokio runtime")?;
    let connect_timeout = Duration::from_secs_f64(args.connect_timeout_s.clamp(0.1, 600.0));
    let result = runtime.block_on(async {
        let stream = transport.connect_stream(connect_timeout).await?;
        outln!("connected to {transport}")?;
        drive(stream, plan, args.time_scale, &mut log).await
    });
    let summary = log.writer.finish();
    let report = result?;
    let summary = summary.context("finishing the MCAP log")?;
    for f in &summary.files {
        outln!("log {}", f.display())?;
    }
    out!("{}", report.text())?;
    write_profile(&report, &profile_out)?;
    if !report.stopped {
        bail!("the last $OMSTOP was never acknowledged: stop the mission on the UVC");
    }
    Ok(())
}

/// The frontseat's link: --tcp or --serial, exactly one.
fn transport_of(args: &Args) -> anyhow::Result<TransportConfig> {
    Ok(match (&args.tcp, &args.serial) {
        (Some(address), None) => TransportConfig::Tcp {
            address: address.clone(),
        },
        (None, Some(path)) => TransportConfig::Serial {
            path: path.clone(),
            baud: args.baud,
        },
        _ => bail!("give one of --tcp or --serial"),
    })
}

/// The session's plan as the flags say, checked.
fn plan_of(args: &Args) -> anyhow::Result<BenchPlan> {
    let mut plan = BenchPlan::new(&args.mission);
    plan.interactive = !args.yes;
    plan.lapse_timeout_s = args.lapse_timeout_s;
    plan.small_motor = args.small_motor;
    plan.validate()
        .map_err(|e| anyhow::anyhow!("bench plan: {e}"))?;
    Ok(plan)
}

/// The session's MCAP log in --log-dir, its config the session's settings.
fn open_log(
    args: &Args,
    transport: &TransportConfig,
    plan: &BenchPlan,
) -> anyhow::Result<BenchLog> {
    let settings = format!(
        "# circum bench-check\ntransport = {:?}\nmission = {:?}\nlapse_timeout_s = {}\nsmall_motor = {}\ntime_scale = {}\n",
        transport.to_string(),
        plan.mission,
        plan.lapse_timeout_s,
        plan.small_motor,
        args.time_scale
    );
    let log_config = LogConfig {
        dir: args.log_dir.clone(),
        ..LogConfig::default()
    };
    let run = RunInfo {
        vehicle: "bench-check".into(),
        start: SystemTime::now(),
        config_toml: settings,
        // no mission origin on the bench
        origin: Geodetic {
            lat_deg: 0.0,
            lon_deg: 0.0,
            alt_m: 0.0,
        },
        run_id: telemetry::write::new_run_id(),
    };
    let writer = LogWriter::create(log_config, run)
        .with_context(|| format!("--log-dir {}", args.log_dir.display()))?;
    Ok(BenchLog { writer })
}

/// The profile the answers match, to --profile-out; none is an error.
fn write_profile(report: &Report, profile_out: &Path) -> anyhow::Result<()> {
    let Some(profile) = report.profile() else {
        bail!(
            "no profile written: the vehicle's answers leave a point undetermined (see the report above)"
        );
    };
    let header = format!(
        "A behaviour profile from circum bench-check: what this vehicle's UVC answered.\n\
         command timeout lapse: {}; repeated $OMSTART: {}; $OSD letters: {}\n\
         Load it with `circum uvc-sim --profile FILE` or [uvc] profile_file = \"FILE\".",
        profile.command_lapse.word(),
        profile.repeated_omstart.word(),
        profile.osd_letters.word()
    );
    if let Some(dir) = profile_out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    std::fs::write(profile_out, profile.to_toml(&header))
        .with_context(|| format!("--profile-out {}", profile_out.display()))?;
    outln!(
        "profile {} written to {}",
        profile.name(),
        profile_out.display()
    )?;
    Ok(())
}

/// Runs the session over `stream` until its report; Ctrl-C sends `$OMSTOP` and stops.
async fn drive(
    mut stream: Box<dyn drivers::transport::ByteStream>,
    plan: BenchPlan,
    scale: f64,
    log: &mut BenchLog,
) -> anyhow::Result<Report> {
    let clock = SessionClock {
        start: Instant::now(),
        scale,
    };
    let interactive = plan.interactive;
    let mut session = BenchSession::new(plan, clock.now());
    // Enter presses, read on a thread of their own (stdin blocks)
    let (enter_tx, mut enter_rx) = tokio::sync::mpsc::channel::<()>(4);
    if interactive {
        std::thread::spawn(move || {
            let mut line = String::new();
            while std::io::stdin().read_line(&mut line).is_ok_and(|n| n > 0) {
                line.clear();
                if enter_tx.blocking_send(()).is_err() {
                    break;
                }
            }
        });
    } else {
        drop(enter_tx);
    }
    let interrupted = super::signals::interrupted();
    tokio::pin!(interrupted);
    let mut buf = vec![0u8; 4096];
    let mut awaiting = false;
    loop {
        while let Some(output) = session.poll_output() {
            let now = clock.now();
            match output {
                Output::Send(bytes) => stream
                    .write_all(&bytes)
                    .await
                    .context("writing to the frontseat")?,
                Output::Say(text) => {
                    outln!("{text}")?;
                }
                Output::AwaitOperator => {
                    outln!("  press Enter to run this step (Ctrl-C stops: $OMSTOP is sent)")?;
                    awaiting = true;
                }
                Output::Bytes { outgoing, bytes } => log.bytes(now, outgoing, &bytes)?,
                Output::Event(kind, text) => log.event(now, kind, &text)?,
                Output::Done(report) => return Ok(report),
            }
        }
        let wake = session
            .poll_timeout()
            .map(|t| clock.instant_of(t))
            .unwrap_or_else(|| Instant::now() + Duration::from_secs(3600));
        tokio::select! {
            read = stream.read(&mut buf) => {
                let n = read.context("reading from the frontseat")?;
                if n == 0 {
                    bail!("the frontseat closed the connection");
                }
                session.handle_bytes(clock.now(), &buf[..n]);
            }
            _ = tokio::time::sleep_until(wake) => session.handle_timeout(clock.now()),
            enter = enter_rx.recv(), if awaiting => {
                if enter.is_none() {
                    bail!("standard input closed while waiting for Enter (use --yes to run unattended)");
                }
                awaiting = false;
                session.proceed(clock.now());
            }
            _ = &mut interrupted => {
                let stop = drivers::sentence::frame("OMSTOP,0");
                let _ = stream.write_all(stop.as_bytes()).await;
                log.bytes(clock.now(), true, stop.as_bytes())?;
                bail!("interrupted: $OMSTOP sent once; check the UVC is stopped");
            }
        }
    }
}

#[cfg(test)]
mod tests;
