//! What the preflight observes of the machine it runs on: the mission file loaded as `circum run`
//! loads it, the keys' files and variables, `chronyc` and `timedatectl`, the log directory. Each
//! observation becomes the facts a pure verdict of [`crate::checks`] or [`crate::clock`] takes.

use std::io::{Read as _, Write as _};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use drivers::fleet::{FleetConfig, KeySource};
use executive::ExecutiveConfig;
use mission::config::MissionConfig;

use crate::checks::{self, KeyFacts, Loaded, LogDirFacts};
use crate::clock;
use crate::{Check, Verdict};

/// How long `chronyc` or `timedatectl` may take before it counts as no answer.
const PROBE_LIMIT: Duration = Duration::from_secs(5);

/// A mission without a fleet link tolerates this clock error (s): half the fleet's default
/// `clock_skew_s` of 0.5 s, so two vehicles each this far off still agree.
const DEFAULT_MAX_CLOCK_ERROR_S: f64 = 0.25;

/// The mission parsed, checked (values, stability) and its `[executive]` table validated, with
/// `vehicle` a real vehicle of it; else every problem in one reason.
pub fn load(text: &str, vehicle: u32) -> Result<Loaded, String> {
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
pub fn key_items(l: &Loaded) -> Vec<Check> {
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
pub fn clock_item(exec: Option<&ExecutiveConfig>) -> Check {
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
pub fn observe_log_dir(dir: &Path) -> LogDirFacts {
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
