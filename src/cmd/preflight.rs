//! `circum preflight CONFIG --vehicle ID`: on the backseat computer, before `circum run`, says
//! go or no-go for each thing a launch needs: the mission and its stability margins, the
//! envelope, the fleet key's permissions, the clock's lock, the frontseat answering, the log
//! directory's space and the launch point inside the operating region. One line per item
//! (`GO`, `WARN` or `NO-GO`, its name, the reason with the numbers); any NO-GO fails the command,
//! so systemd's `ExecStartPre` keeps a vehicle that is not ready from starting.
//!
//! The verdicts are pure functions ([`checks`], [`clock`]); this module only observes (reads
//! files, runs `chronyc`, opens the frontseat) and prints. Talking to the frontseat sends only
//! `$OSD` data requests, never a command.

mod checks;
mod clock;

use std::fmt;
use std::io::{Read as _, Write as _};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use drivers::fleet::{FleetConfig, KeySource};
use drivers::frontseat::FrontseatConfig;
use drivers::sentence::{DataRequest, Osd, Sentence};
use executive::ExecutiveConfig;
use futures::{SinkExt as _, StreamExt as _};
use mission::config::MissionConfig;

use checks::{FrontseatSeen, Heard, KeyFacts, Loaded, LogDirFacts};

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

/// How long `chronyc` or `timedatectl` may take before it counts as no answer.
const PROBE_LIMIT: Duration = Duration::from_secs(5);

/// A mission without a fleet link tolerates this clock error (s): half the fleet's default
/// `clock_skew_s` of 0.5 s, so two vehicles each this far off still agree.
const DEFAULT_MAX_CLOCK_ERROR_S: f64 = 0.25;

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

pub fn run(args: Args) -> anyhow::Result<()> {
    let wait = args.frontseat_wait_s;
    if !(wait.is_finite() && (0.0..=MAX_FRONTSEAT_WAIT_S).contains(&wait)) {
        bail!(
            "--frontseat-wait-s {} must be a number of seconds in [0, {MAX_FRONTSEAT_WAIT_S}]",
            message_text::Num(wait)
        );
    }
    let checks = gather(&args)?;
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

/// Every item, in the order printed.
fn gather(args: &Args) -> anyhow::Result<Vec<Check>> {
    let path = args.config.display().to_string();
    let loaded = std::fs::read_to_string(&args.config)
        .map_err(|e| format!("cannot read {path}: {e}"))
        .and_then(|text| load(&text, args.vehicle));
    let l = match loaded {
        Ok(l) => l,
        Err(why) => {
            let mut checks = vec![Check::new("config", Verdict::NoGo, why)];
            checks.push(clock_item(None));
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
    out.extend(key_items(&l));
    out.push(clock_item(Some(&l.exec)));
    let log_dir = args
        .log_dir
        .clone()
        .unwrap_or_else(|| l.exec.log.dir.clone());
    out.push(checks::log_dir_check(
        &observe_log_dir(&log_dir),
        l.mission.duration,
    ));
    let frontseat = l
        .exec
        .vehicle(l.vehicle)
        .ok()
        .and_then(|v| v.frontseat.clone())
        .context("the vehicle's frontseat disappeared after the config check")?;
    let seen = if args.frontseat_wait_s > 0.0 {
        listen_blocking(&frontseat, Duration::from_secs_f64(args.frontseat_wait_s))?
    } else {
        FrontseatSeen::NotAsked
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

/// The mission parsed, checked (values, stability) and its `[executive]` table validated, with
/// `vehicle` a real vehicle of it; else every problem in one reason.
fn load(text: &str, vehicle: u32) -> Result<Loaded, String> {
    let problems = |e: mission::config::ConfigError| {
        e.problems()
            .iter()
            .map(ToString::to_string)
            .collect::<Vec<_>>()
            .join("; ")
    };
    let mission = MissionConfig::from_toml_str(text).map_err(problems)?;
    let facts = mission.check().map_err(problems)?;
    // The starts are items of their own (`region_checks`).
    let exec = ExecutiveConfig::parse(&mission)
        .map_err(|e| e.to_string())?
        .ok_or("the mission has no [executive] table: `circum run` needs one")?;
    let ids: Vec<u32> = mission.vehicles.iter().map(|v| v.id).collect();
    exec.validate(&ids).map_err(|e| e.to_string())?;
    let me = exec.vehicle(vehicle).map_err(|e| e.to_string())?;
    if me.is_virtual {
        return Err(format!(
            "vehicle {vehicle} is virtual (simulated in-process by the real vehicles): it has no backseat"
        ));
    }
    Ok(Loaded {
        mission,
        facts,
        exec,
        vehicle,
    })
}

/// The fleet link's key and the target feed's, each read as `circum run` would.
fn key_items(l: &Loaded) -> Vec<Check> {
    let links = [
        ("fleet key", l.exec.fleet_link(l.vehicle)),
        ("feed key", l.exec.target_feed.clone()),
    ];
    let mut out: Vec<Check> = links
        .iter()
        .filter_map(|(name, fc)| fc.as_ref().map(|fc| (*name, fc)))
        .map(|(name, fc)| match observe_key(fc) {
            Ok(facts) => checks::key_check(name, &facts),
            Err(why) => Check::new(name, Verdict::NoGo, why),
        })
        .collect();
    if out.is_empty() {
        out.push(Check::new(
            "fleet key",
            Verdict::Go,
            "no fleet link and no target feed: no key is used".to_string(),
        ));
    }
    out
}

fn observe_key(fc: &FleetConfig) -> Result<KeyFacts, String> {
    let load = || fc.load_key().map(|k| k.len()).map_err(|e| e.to_string());
    Ok(match fc.key_source().map_err(|e| e.to_string())? {
        KeySource::File(path) => {
            use std::os::unix::fs::MetadataExt as _;
            let meta = std::fs::metadata(path)
                .map(|m| (m.mode(), m.uid()))
                .map_err(|e| e.to_string());
            KeyFacts::File {
                path: path.display().to_string(),
                load: if meta.is_ok() {
                    load()
                } else {
                    Err("no file".into())
                },
                meta,
                euid: nix::unistd::geteuid().as_raw(),
            }
        }
        KeySource::Env(name) => KeyFacts::Env {
            name: name.to_string(),
            load: load(),
        },
    })
}

/// chronyc, else timedatectl; the limit is the fleet's skew budget when the mission has one.
fn clock_item(exec: Option<&ExecutiveConfig>) -> Check {
    let fleet_skew = exec.and_then(|e| e.fleet.as_ref()).map(|f| f.clock_skew_s);
    let feed_skew = exec
        .and_then(|e| e.target_feed.as_ref())
        .and_then(|f| f.clock_skew_s);
    let utc_links = fleet_skew.is_some() || exec.is_some_and(|e| e.target_feed.is_some());
    let max_error_s = [fleet_skew, feed_skew]
        .into_iter()
        .flatten()
        .map(|s| s / 2.0)
        .fold(DEFAULT_MAX_CLOCK_ERROR_S, f64::min);
    let policy = clock::ClockPolicy {
        max_error_s,
        utc_links,
    };
    let chronyc = probe("chronyc", &["-c", "tracking"]);
    let timedatectl = probe("timedatectl", &["show", "-p", "NTPSynchronized", "--value"]);
    clock::clock_check(&chronyc, &timedatectl, policy)
}

/// Runs a program for at most [`PROBE_LIMIT`]: its standard output, or why there is none.
fn probe(program: &str, args: &[&str]) -> clock::Probe {
    use clock::Probe;
    let mut child = match Command::new(program)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
    {
        Ok(c) => c,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Probe::Failed(format!("{program} is not installed"))
        }
        Err(e) => return Probe::Failed(format!("cannot run {program}: {e}")),
    };
    let until = Instant::now() + PROBE_LIMIT;
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break status,
            Ok(None) if Instant::now() < until => std::thread::sleep(Duration::from_millis(20)),
            Ok(None) => {
                let _ = child.kill();
                let _ = child.wait();
                return Probe::Failed(format!(
                    "{program} gave no answer in {} s",
                    PROBE_LIMIT.as_secs()
                ));
            }
            Err(e) => return Probe::Failed(format!("waiting for {program}: {e}")),
        }
    };
    // Both outputs are a few lines: the pipes held them whole while it ran.
    let mut stdout = String::new();
    let mut stderr = String::new();
    if let Some(mut s) = child.stdout.take() {
        let _ = s.read_to_string(&mut stdout);
    }
    if let Some(mut s) = child.stderr.take() {
        let _ = s.read_to_string(&mut stderr);
    }
    if status.success() {
        Probe::Output(stdout)
    } else {
        let said = stderr.lines().chain(stdout.lines()).next().unwrap_or("");
        Probe::Failed(format!("{program} failed ({status}): {said}"))
    }
}

/// Whether the directory exists or can be made, takes a file, and how many bytes are free.
fn observe_log_dir(dir: &Path) -> LogDirFacts {
    let shown = dir.display().to_string();
    let created = !dir.exists();
    let free = (|| {
        std::fs::create_dir_all(dir).map_err(|e| format!("cannot create it: {e}"))?;
        let probe = dir.join(format!(".circum-preflight-{}", std::process::id()));
        let written = std::fs::File::create(&probe).and_then(|mut f| f.write_all(b"preflight"));
        let _ = std::fs::remove_file(&probe);
        written.map_err(|e| format!("not writable: {e}"))?;
        let s = nix::sys::statvfs::statvfs(dir).map_err(|e| format!("statvfs: {e}"))?;
        // f_bavail counts the blocks an unprivileged user may take, in units of f_frsize.
        Ok(s.blocks_available() as u64 * s.fragment_size() as u64)
    })();
    LogDirFacts {
        dir: shown,
        created,
        free,
    }
}

fn listen_blocking(frontseat: &FrontseatConfig, wait: Duration) -> anyhow::Result<FrontseatSeen> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("cannot start the tokio runtime")?;
    Ok(runtime.block_on(listen(frontseat, wait)))
}

/// Opens the frontseat, polls it with the link's `$OSD` at its poll period and takes the first
/// `$C`, `$OSI` and fix, for at most `wait` from the start (the connection included).
async fn listen(frontseat: &FrontseatConfig, wait: Duration) -> FrontseatSeen {
    let target = frontseat.transport.to_string();
    let started = tokio::time::Instant::now();
    let deadline = started + wait;
    let connect = Duration::from_secs_f64(frontseat.connect_timeout_s).min(wait);
    let mut framed = match frontseat
        .transport
        .connect_with_max_line(connect, frontseat.max_line)
        .await
    {
        Ok(f) => f,
        Err(e) => {
            return FrontseatSeen::Unreachable {
                target,
                why: e.to_string(),
            }
        }
    };
    framed.codec_mut().set_checksum_policy(frontseat.checksum);
    let osd = Sentence::Osd(Osd {
        requests: frontseat
            .link
            .osd_fields
            .iter()
            .map(|f| DataRequest::from_code(f))
            .collect(),
    });
    let poll = Duration::from_secs_f64(frontseat.link.poll_period_s);
    let mut heard = Heard::default();
    let mut next_poll = started;
    // Each pass reads a line, sends a poll or ends: bounded by the deadline.
    while !heard.complete() {
        let now = tokio::time::Instant::now();
        if now >= deadline {
            break;
        }
        if now >= next_poll {
            match tokio::time::timeout_at(deadline, framed.send(&osd)).await {
                Ok(Ok(())) => heard.polls += 1,
                Ok(Err(e)) => {
                    heard.ended = Some(format!("writing $OSD failed: {e}"));
                    break;
                }
                Err(_) => break,
            }
            next_poll = now + poll;
        }
        match tokio::time::timeout_at(next_poll.min(deadline), framed.next()).await {
            Err(_) => continue,
            Ok(None) => {
                heard.ended = Some("the frontseat closed the connection".into());
                break;
            }
            Ok(Some(Err(e))) => {
                heard.ended = Some(format!("reading failed: {e}"));
                break;
            }
            Ok(Some(Ok(decoded))) => take(&mut heard, decoded, started.elapsed().as_secs_f64()),
        }
    }
    heard.listened_s = started.elapsed().as_secs_f64();
    let counters = framed.codec().counters();
    heard.sentences = counters.sentences;
    heard.errors = counters.errors();
    FrontseatSeen::Heard {
        target,
        heard: Box::new(heard),
    }
}

/// Keeps the first of each kind the preflight reports.
fn take(heard: &mut Heard, decoded: drivers::codec::Decoded, at_s: f64) {
    let fix = |lat: Option<f64>, lon: Option<f64>, sentence| match (lat, lon) {
        // 0, 0 is what a frontseat without a GPS lock sends, not a place in a lake.
        (Some(lat_deg), Some(lon_deg)) if (lat_deg, lon_deg) != (0.0, 0.0) => Some(checks::Fix {
            lat_deg,
            lon_deg,
            sentence,
            at_s,
        }),
        _ => None,
    };
    match decoded.result {
        Ok(Sentence::Compass(c)) => {
            heard.compass.get_or_insert((at_s, c));
        }
        Ok(Sentence::Osi(o)) => {
            if heard.fix.is_none() {
                heard.fix = fix(o.lat_deg, o.lon_deg, "$OSI");
            }
            heard.osi.get_or_insert((at_s, o));
        }
        Ok(Sentence::Gprmc(g)) if g.valid && heard.fix.is_none() => {
            heard.fix = fix(g.lat_deg, g.lon_deg, "$GPRMC");
        }
        Ok(_) => {}
        Err(e) => {
            heard
                .first_error
                .get_or_insert_with(|| format!("{e} in {:?}", decoded.line));
        }
    }
}
