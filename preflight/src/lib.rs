//! The preflight: on the backseat computer, before `circum run`, says go or no-go for each thing
//! a launch needs: the mission and its stability margins, the envelope, the fleet key's
//! permissions, the clock's lock, the frontseat answering, the log directory's space and the
//! launch point inside the operating region. One [`Check`] per item (`GO`, `WARN` or `NO-GO`, its
//! name, the reason with the numbers); `circum preflight` prints them and fails on any NO-GO, so
//! systemd's `ExecStartPre` keeps a vehicle that is not ready from starting.
//!
//! The verdicts are pure functions ([`checks`], [`clock`]); `observe` reads files and runs
//! `chronyc`, `frontseat` listens to the frontseat through the executive's own
//! [`drivers::frontseat::FrontseatLink`], which sends only `$OSD` data requests, never a command.

pub mod checks;
pub mod clock;
mod frontseat;
mod observe;

use std::fmt;
use std::path::PathBuf;
use std::time::Duration;

use checks::FrontseatSeen;

/// One item's verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    Go,
    Warn,
    NoGo,
}

impl fmt::Display for Verdict {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // Padded so the names line up: `{:<5}` needs the text, not the enum.
        f.pad(match self {
            Verdict::Go => "GO",
            Verdict::Warn => "WARN",
            Verdict::NoGo => "NO-GO",
        })
    }
}

/// One item of the preflight: what was checked, the verdict and why, with the numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    pub name: &'static str,
    pub verdict: Verdict,
    pub reason: String,
}

impl Check {
    pub fn new(name: &'static str, verdict: Verdict, reason: String) -> Self {
        // One line per item, whatever an error's own text holds.
        let reason = reason.split_whitespace().collect::<Vec<_>>().join(" ");
        Check {
            name,
            verdict,
            reason,
        }
    }

    /// `VERDICT name: reason`, names aligned.
    pub fn line(&self) -> String {
        format!("{:<5} {:<15} {}", self.verdict, self.name, self.reason)
    }
}

/// What to check: the launch `circum run CONFIG --vehicle VEHICLE` will make.
#[derive(Debug, Clone)]
pub struct Request {
    /// The mission file (with an [executive] table).
    pub config: PathBuf,
    /// This vehicle's id in the mission.
    pub vehicle: u32,
    /// How long to listen to the frontseat, the connection included; None: do not open it.
    pub frontseat_wait: Option<Duration>,
    /// The log directory the run will write to (None: the config's).
    pub log_dir: Option<PathBuf>,
}

/// Why the preflight could not give its verdicts (a refused mission is a NO-GO, not this).
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("vehicle {0}'s frontseat disappeared after the config check")]
    NoFrontseat(u32),
    #[error("cannot start the tokio runtime: {0}")]
    Runtime(std::io::Error),
}

/// Every item, in the order printed.
pub fn gather(request: &Request) -> Result<Vec<Check>, Error> {
    let path = request.config.display().to_string();
    let loaded = std::fs::read_to_string(&request.config)
        .map_err(|e| format!("cannot read {path}: {e}"))
        .and_then(|text| observe::load(&text, request.vehicle));
    let l = match loaded {
        Ok(l) => l,
        Err(why) => {
            let mut checks = vec![Check::new("config", Verdict::NoGo, why)];
            checks.push(observe::clock_item(None));
            let rest = "not checked: the mission file is refused".to_string();
            for name in ["fleet key", "log dir", "frontseat", "region"] {
                checks.push(Check::new(name, Verdict::NoGo, rest.clone()));
            }
            return Ok(checks);
        }
    };
    let mut out = vec![
        checks::config_check(&path, &l),
        checks::stability_check(&l),
        checks::envelope_check(&l),
    ];
    out.extend(observe::key_items(&l));
    out.push(observe::clock_item(Some(&l.exec)));
    let log_dir = request
        .log_dir
        .clone()
        .unwrap_or_else(|| l.exec.log.dir.clone());
    out.push(checks::log_dir_check(
        &observe::observe_log_dir(&log_dir),
        l.mission.duration,
    ));
    let frontseat = l
        .exec
        .vehicle(l.vehicle)
        .ok()
        .and_then(|v| v.frontseat.clone())
        .ok_or(Error::NoFrontseat(l.vehicle))?;
    let seen = match request.frontseat_wait {
        Some(wait) => frontseat::listen_blocking(&frontseat, wait).map_err(Error::Runtime)?,
        None => FrontseatSeen::NotAsked,
    };
    out.push(checks::frontseat_check(
        &seen,
        &frontseat.link.mode_accepts_commands,
    ));
    // The units every $OMS goes out in, both from required settings: the crew checks them.
    out.push(Check::new("units", Verdict::Go, frontseat.link.units()));
    out.extend(checks::region_checks(&l, &seen));
    Ok(out)
}
