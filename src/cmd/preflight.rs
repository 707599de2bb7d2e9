//! `circum preflight CONFIG --vehicle ID`: on the backseat computer, before `circum run`, says
//! go or no-go for each thing a launch needs, one line per item (`GO`, `WARN` or `NO-GO`, its
//! name, the reason with the numbers); any NO-GO fails the command, so systemd's `ExecStartPre`
//! keeps a vehicle that is not ready from starting.
//!
//! The checks are the [`preflight`] crate's; this module takes the arguments, prints the items
//! and sets the exit status.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::bail;
use preflight::{Request, Verdict};

/// Arguments of `circum preflight`.
#[derive(clap::Args)]
pub struct Args {
    /// The mission file (with an [executive] table), as `circum run` will be given it.
    config: PathBuf,
    /// This vehicle's id in the mission.
    #[arg(long)]
    vehicle: u32,
    /// Seconds to wait for the frontseat's first `$C` and `$OSI` (polling with `$OSD`); 0: do
    /// not open it.
    #[arg(long, default_value_t = 5.0, allow_negative_numbers = true)]
    frontseat_wait_s: f64,
    /// The log directory `circum run --log-dir` will be given (default: the config's).
    #[arg(long)]
    log_dir: Option<PathBuf>,
}

/// The longest `--frontseat-wait-s`: a preflight that waits longer is a hung launch.
const MAX_FRONTSEAT_WAIT_S: f64 = 600.0;

pub fn run(args: Args) -> anyhow::Result<()> {
    let wait = args.frontseat_wait_s;
    if !(wait.is_finite() && (0.0..=MAX_FRONTSEAT_WAIT_S).contains(&wait)) {
        bail!(
            "--frontseat-wait-s {} must be a number of seconds in [0, {MAX_FRONTSEAT_WAIT_S}]",
            message_text::Num(wait)
        );
    }
    let checks = preflight::gather(&Request {
        config: args.config,
        vehicle: args.vehicle,
        frontseat_wait: (wait > 0.0).then(|| Duration::from_secs_f64(wait)),
        log_dir: args.log_dir,
    })?;
    for c in &checks {
        outln!("{}", c.line())?;
    }
    let no_go: Vec<&str> = checks
        .iter()
        .filter(|c| c.verdict == Verdict::NoGo)
        .map(|c| c.name)
        .collect();
    let warn = checks.iter().filter(|c| c.verdict == Verdict::Warn).count();
    if !no_go.is_empty() {
        bail!(
            "preflight: NO-GO on {} of {} item(s): {}",
            no_go.len(),
            checks.len(),
            no_go.join(", ")
        );
    }
    outln!(
        "preflight: GO ({} item(s), {warn} warning(s))",
        checks.len()
    )?;
    Ok(())
}
