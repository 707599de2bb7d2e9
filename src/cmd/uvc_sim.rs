//! `circum uvc-sim`: serve simulated Iver2 frontseats on TCP ports (and pseudo-terminals).

use std::path::PathBuf;

use anyhow::Context;
use lab::truth::TruthLog;
use uvc_sim::{Fault, ServeOptions, Server, SimConfig};

use super::flags;

/// Arguments of `circum uvc-sim`.
#[derive(clap::Args)]
pub struct Args {
    /// Simulator TOML (`[[vehicle]]` tables); none: one Iver2-like vehicle with defaults.
    config: Option<PathBuf>,
    /// TCP port of the first vehicle on 127.0.0.1 (vehicle i gets PORT + i; 0: OS-assigned).
    #[arg(long)]
    port: Option<u16>,
    /// Simulation seconds per wall second (20: twenty times faster than real time).
    #[arg(long, allow_negative_numbers = true)]
    time_scale: Option<f64>,
    /// Also serve each vehicle on a pseudo-terminal (its path is printed).
    #[arg(long)]
    pty: bool,
    /// Write each vehicle's ground truth to DIR/<name>-truth.csv.
    #[arg(long)]
    truth_dir: Option<PathBuf>,
    /// Also log each vehicle's ground truth as MCAP (`/truth`) in DIR/<name>-truth_<UTC>.mcap.
    #[arg(long)]
    truth_mcap: Option<PathBuf>,
    /// A fault for every vehicle, as a TOML inline table, e.g.
    /// '{kind = "gps_dropout", start_s = 10.0, end_s = 20.0}' (repeatable).
    #[arg(long = "fault")]
    faults: Vec<String>,
    /// Start every vehicle with its backseat mission running (mode N) instead of none (S).
    #[arg(long)]
    start_in_mission: bool,
    /// Every vehicle's behaviour profile, by name (`park_ignore_by_name`, ...) or as a file
    /// `circum bench-check --profile-out` wrote (a value ending in .toml or holding a /);
    /// replaces the config's `[uvc]` and `[vehicle.uvc]` profiles.
    #[arg(long, value_name = "NAME_OR_FILE")]
    profile: Option<String>,
    /// Exit after this many wall-clock seconds (default: run until Ctrl-C).
    #[arg(long, allow_negative_numbers = true)]
    stop_after: Option<f64>,
}

#[derive(serde::Deserialize)]
struct FaultArg {
    fault: Fault,
}

/// One `--fault` value.
fn parse_fault(text: &str) -> anyhow::Result<Fault> {
    let wrapped: FaultArg =
        toml::from_str(&format!("fault = {text}")).with_context(|| format!("--fault {text:?}"))?;
    Ok(wrapped.fault)
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let config = read_config(&args)?;
    let faults = args
        .faults
        .iter()
        .map(|f| parse_fault(f))
        .collect::<anyhow::Result<Vec<_>>>()?;
    if let Some(s) = args.stop_after {
        flags::duration("--stop-after", s)?;
    }
    if let Some(scale) = args.time_scale {
        flags::time_scale("--time-scale", scale)?;
    }
    // Held to the end (see lock_truth_dirs).
    let _locks = lock_truth_dirs(&args, &config)?;
    let (truth_tx, truth_rx) = tokio::sync::mpsc::unbounded_channel();
    let truth_log = match &args.truth_mcap {
        Some(dir) => {
            let scale = args.time_scale.unwrap_or(config.time_scale);
            let log = TruthLog::create(dir, &config, std::time::SystemTime::now(), 0.5 * scale)
                .with_context(|| format!("creating truth logs in {}", dir.display()))?;
            Some(log)
        }
        None => None,
    };
    let options = ServeOptions {
        port: args.port,
        time_scale: args.time_scale,
        pty: args.pty,
        // In-memory listeners serve a backseat in this process only (the lab's virtual time).
        memory: false,
        truth_dir: args.truth_dir.clone(),
        faults,
        truth_tx: truth_log.as_ref().map(|_| truth_tx),
        // The animal's truth goes to CSV only for now (no /animal/truth MCAP writer yet).
        animal_tx: None,
    };
    let runtime = tokio::runtime::Runtime::new().context("starting the async runtime")?;
    runtime.block_on(serve(
        config,
        options,
        truth_log.map(|log| (log, truth_rx)),
        args.stop_after,
    ))
}

/// The simulator's config (the file, or the default), with --start-in-mission and --profile.
fn read_config(args: &Args) -> anyhow::Result<SimConfig> {
    let mut config = match &args.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            SimConfig::from_file_text(path, &text)
                .with_context(|| format!("in {}", path.display()))?
        }
        None => SimConfig::default(),
    };
    if args.start_in_mission {
        for v in &mut config.vehicle {
            v.start_in_mission = true;
        }
    }
    if let Some(value) = &args.profile {
        let profile = uvc_sim::BehaviourProfile::from_name_or_file(value)
            .with_context(|| format!("--profile {value}"))?;
        config.uvc.profile = None;
        config.uvc.profile_file = None;
        for v in &mut config.vehicle {
            v.uvc_table.profile = None;
            v.uvc_table.profile_file = None;
            v.uvc.profile = profile;
        }
    }
    Ok(config)
}

/// Creates and locks every directory that gets truth files (each once).
fn lock_truth_dirs(
    args: &Args,
    config: &SimConfig,
) -> anyhow::Result<Vec<telemetry::lock::DirLock>> {
    // Every directory that gets truth files is locked to the end: a second simulator writing
    // there is refused, so neither truncates the other's files.
    let mut truth_dirs: Vec<(&str, PathBuf)> = Vec::new();
    if let Some(d) = &args.truth_dir {
        truth_dirs.push(("--truth-dir", d.clone()));
    }
    if let Some(d) = &args.truth_mcap {
        truth_dirs.push(("--truth-mcap", d.clone()));
    }
    if args.truth_dir.is_none() {
        for v in &config.vehicle {
            if let Some(p) = &v.truth_csv {
                let parent = p.parent().filter(|p| !p.as_os_str().is_empty());
                truth_dirs.push((
                    "truth_csv",
                    parent.unwrap_or(std::path::Path::new(".")).into(),
                ));
            }
        }
    }
    let mut locks: Vec<telemetry::lock::DirLock> = Vec::new();
    let mut locked: Vec<PathBuf> = Vec::new();
    for (option, dir) in truth_dirs {
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("{option}: cannot create {}", dir.display()))?;
        let canonical = std::fs::canonicalize(&dir).unwrap_or(dir.clone());
        if locked.contains(&canonical) {
            continue;
        }
        locks.push(telemetry::lock::DirLock::acquire(&dir).context(option)?);
        locked.push(canonical);
    }
    Ok(locks)
}

/// The server's truth rows, and the MCAP logs they go to.
type TruthSink = (
    TruthLog,
    tokio::sync::mpsc::UnboundedReceiver<(usize, uvc_sim::TruthRow)>,
);

/// Serves until --stop-after, Ctrl-C or a failed server; then names the truth logs written.
async fn serve(
    config: SimConfig,
    options: ServeOptions,
    truth: Option<TruthSink>,
    stop_after: Option<f64>,
) -> anyhow::Result<()> {
    let server = Server::start(config, options).await?;
    let truth_task = truth.map(|(log, rx)| tokio::spawn(write_truth(log, rx)));
    // Each line goes out whole at its newline: a backseat waits for it.
    for endpoint in server.endpoints() {
        outln!("{}", endpoint.listening_line())?;
    }
    match stop_after {
        Some(s) => {
            tokio::select! {
                _ = tokio::time::sleep(std::time::Duration::from_secs_f64(s)) => {}
                _ = super::signals::interrupted() => {}
                _ = server.failed() => {}
            }
        }
        None => {
            tokio::select! {
                _ = super::signals::interrupted() => {}
                _ = server.failed() => {}
            }
        }
    }
    server.shutdown().await?;
    if let Some(task) = truth_task {
        for summary in task.await.context("truth logger")?? {
            for f in summary.files {
                outln!("truth {}", f.display())?;
            }
        }
    }
    Ok(())
}

/// Drains the server's truth rows into the MCAP logs until the server is gone.
async fn write_truth(
    mut log: TruthLog,
    mut rows: tokio::sync::mpsc::UnboundedReceiver<(usize, uvc_sim::TruthRow)>,
) -> anyhow::Result<Vec<telemetry::write::LogSummary>> {
    let mut latest = 0.0;
    while let Some((index, row)) = rows.recv().await {
        latest = row.state.t;
        log.write(index, &row)?;
        log.maybe_flush(latest)?;
    }
    log.maybe_flush(latest)?;
    Ok(log.finish()?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fault_argument_is_a_toml_inline_table() {
        let f = parse_fault("{kind = \"gps_dropout\", start_s = 10.0, end_s = 20.0}").unwrap();
        assert_eq!(
            f,
            Fault::GpsDropout {
                start_s: 10.0,
                end_s: 20.0
            }
        );
        assert!(parse_fault("{kind = \"gps_dropout\", start = 1.0}").is_err());
    }
}
