//! The preflight's verdicts as pure functions: each takes what the shell observed (a parsed
//! mission, file modes, free bytes, the sentences a frontseat sent) and returns one [`Check`]
//! with the numbers behind it. Nothing here reads a file, a clock or a socket.

use drivers::frontseat::ModePolicy;
use drivers::sentence::{Compass, Osi};
use estimation::geodesy::{Enu, Geodetic, LocalFrame};
use executive::safety::OperatingRegion;
use executive::ExecutiveConfig;
use message_text::Num;
use mission::config::{Facts, MissionConfig};

use crate::{Check, Verdict};

/// Bytes per mission second one vehicle's MCAP log grows by (lz4, the default log settings).
/// Measured on 2026-12-20 with `circum demo --virtual --duration 600` (release; the same logs as a
/// wall-clock demo): the built-in three-vehicle demo wrote 3,732,847 to 3,748,522 bytes per
/// vehicle in 600 mission s (6221 to 6248 B/s); `--config configs/lab-one-vehicle.toml` wrote
/// 1,426,597 bytes (2378 B/s). The larger figure is the estimate: a vehicle in a fleet logs its
/// peers' reports too. (With zstd the demo wrote 2,779,273 to 2,788,696 bytes, 4648 B/s; zstd was
/// the default until lz4 proved cheaper to write and read, see telemetry's `LogConfig`.)
pub const LOG_BYTES_PER_S: f64 = 6250.0;

/// The free space asked for beyond the estimate: below this many times it is a WARN (a longer
/// run after a restart, a chattier frontseat, the raw sentences of a noisy line).
pub const LOG_SPACE_HEADROOM: f64 = 3.0;

/// A mission that parsed, checked and has this vehicle in its `[executive]` table.
pub struct Loaded {
    pub mission: MissionConfig,
    pub facts: Facts,
    pub exec: ExecutiveConfig,
    pub vehicle: u32,
}

/// The config item: what the mission is, for this vehicle.
pub fn config_check(path: &str, l: &Loaded) -> Check {
    let m = &l.mission;
    let name = m.name.as_deref().unwrap_or("(unnamed)");
    let transport = l
        .exec
        .vehicle(l.vehicle)
        .ok()
        .and_then(|v| v.frontseat.as_ref())
        .map(|f| f.transport.to_string())
        .unwrap_or_default();
    Check::new(
        "config",
        Verdict::Go,
        format!(
            "{path}: {name:?}: {} vehicle(s), {} target(s), {} s at dt {} s; vehicle {} on {transport}",
            l.facts.n,
            l.facts.targets.len(),
            Num(m.duration),
            Num(m.control.dt),
            l.vehicle
        ),
    )
}

/// The stability margins `circum check` prints; a WARN when the mission has warnings.
pub fn stability_check(l: &Loaded) -> Check {
    let lines = l.facts.stability_lines(&l.mission);
    let mut reason = lines.join("; ");
    if l.facts.warnings.is_empty() {
        return Check::new("stability", Verdict::Go, reason);
    }
    for w in &l.facts.warnings {
        reason.push_str("; warning: ");
        reason.push_str(w);
    }
    Check::new("stability", Verdict::Warn, reason)
}

/// The envelope's limits, and `circum check`'s warnings of what it lacks.
pub fn envelope_check(l: &Loaded) -> Check {
    let warnings = l.exec.safety_warnings(l.mission.duration);
    if !warnings.is_empty() {
        return Check::new("envelope", Verdict::Warn, warnings.join("; "));
    }
    let s = l.exec.safety.clone().unwrap_or_default();
    Check::new(
        "envelope",
        Verdict::Go,
        format!(
            "region of {} vertices, max mission time {} s, fix stale {} s after it arrives, fix latency up to {} s (configured {} s), heading after {} s, min standoff {} m",
            s.region.len(),
            Num(s.max_mission_time_s.unwrap_or(f64::NAN)),
            Num(s.fix_stale_s),
            Num(s.max_fix_latency_s),
            Num(l.exec.fix_latency_s),
            Num(s.heading_stale_s),
            Num(s.min_standoff_m)
        ),
    )
}

/// What the shell found of one key: where it is meant to come from and what reading it gave.
#[derive(Debug, Clone, PartialEq)]
pub enum KeyFacts {
    File {
        path: String,
        /// The file's mode bits and owner, or why there is no file.
        meta: Result<(u32, u32), String>,
        /// The key's length once read, or why it could not be used.
        load: Result<usize, String>,
        /// Who the preflight runs as (`circum run` will run as the same user under systemd).
        euid: u32,
    },
    Env {
        name: String,
        load: Result<usize, String>,
    },
}

/// A key file must be the owner's alone (mode 0600 or stricter) and hold a usable key; a key
/// from the environment must be set.
pub fn key_check(name: &'static str, facts: &KeyFacts) -> Check {
    match facts {
        KeyFacts::File {
            path,
            meta,
            load,
            euid,
        } => {
            let (mode, uid) = match meta {
                Ok(m) => *m,
                Err(why) => {
                    return Check::new(name, Verdict::NoGo, format!("key file {path}: {why}"))
                }
            };
            // S_IFMT: a directory (or a device) is no key file, whatever its mode.
            if mode & 0o170000 != 0o100000 {
                let what = if mode & 0o170000 == 0o040000 {
                    "a directory"
                } else {
                    "not a regular file"
                };
                return Check::new(
                    name,
                    Verdict::NoGo,
                    format!("key file {path} is {what}, not a file holding the key"),
                );
            }
            let perm = mode & 0o7777;
            if perm & 0o077 != 0 {
                return Check::new(
                    name,
                    Verdict::NoGo,
                    format!(
                        "key file {path} has mode {perm:04o}: group or others may read or write it (chmod 600 {path})"
                    ),
                );
            }
            match load {
                Err(why) => Check::new(name, Verdict::NoGo, format!("key file {path}: {why}")),
                Ok(len) if uid != *euid => Check::new(
                    name,
                    Verdict::Warn,
                    format!(
                        "key file {path}: mode {perm:04o}, {len} bytes, but owned by uid {uid} while this runs as uid {euid}"
                    ),
                ),
                Ok(len) => Check::new(
                    name,
                    Verdict::Go,
                    format!("key file {path}: mode {perm:04o}, owner uid {uid}, {len} bytes"),
                ),
            }
        }
        KeyFacts::Env { name: var, load } => match load {
            Ok(len) => Check::new(
                name,
                Verdict::Go,
                format!("key from environment variable {var}: set, {len} bytes"),
            ),
            Err(why) => Check::new(
                name,
                Verdict::NoGo,
                format!("key from environment variable {var}: {why}"),
            ),
        },
    }
}

/// What the shell found of the log directory.
#[derive(Debug, Clone, PartialEq)]
pub struct LogDirFacts {
    pub dir: String,
    /// It did not exist and the preflight created it.
    pub created: bool,
    /// Free bytes for an unprivileged user once a test file was written and removed, or why
    /// the directory is unusable.
    pub free: Result<u64, String>,
}

/// The log directory holds the mission's duration at [`LOG_BYTES_PER_S`].
pub fn log_dir_check(facts: &LogDirFacts, duration_s: f64) -> Check {
    let free = match &facts.free {
        Ok(f) => *f,
        Err(why) => return Check::new("log dir", Verdict::NoGo, format!("{}: {why}", facts.dir)),
    };
    let need = LOG_BYTES_PER_S * duration_s;
    let created = if facts.created { " (created)" } else { "" };
    let numbers = format!(
        "{}{created}: writable, {:.1} MB free; {} s at {LOG_BYTES_PER_S} B/s (a lab demo's log rate) needs {:.1} MB",
        facts.dir,
        free as f64 / 1e6,
        Num(duration_s),
        need / 1e6
    );
    let verdict = if (free as f64) < need {
        Verdict::NoGo
    } else if (free as f64) < need * LOG_SPACE_HEADROOM {
        Verdict::Warn
    } else {
        Verdict::Go
    };
    let reason = match verdict {
        Verdict::NoGo => format!("{numbers}: the log would fill the disk"),
        Verdict::Warn => format!("{numbers}: less than {LOG_SPACE_HEADROOM}x that is free"),
        Verdict::Go => numbers,
    };
    Check::new("log dir", verdict, reason)
}

/// A position fix as the frontseat gave it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fix {
    pub lat_deg: f64,
    pub lon_deg: f64,
    /// `$OSI` or `$GPRMC`.
    pub sentence: &'static str,
    /// Seconds after the frontseat was opened.
    pub at_s: f64,
}

/// What the frontseat said while the preflight listened.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Heard {
    pub compass: Option<(f64, Compass)>,
    pub osi: Option<(f64, Osi)>,
    pub fix: Option<Fix>,
    /// `$OSD` polls sent.
    pub polls: u32,
    /// Valid sentences of any kind, and lines the codec refused.
    pub sentences: u64,
    pub errors: u64,
    /// The first refused line's defect (a wrong baud rate shows here).
    pub first_error: Option<String>,
    /// Why listening ended early: the peer closed, or a read or write failed.
    pub ended: Option<String>,
    pub listened_s: f64,
}

impl Heard {
    /// Everything the preflight waits for has come.
    pub fn complete(&self) -> bool {
        self.compass.is_some() && self.osi.is_some() && self.fix.is_some()
    }
}

/// What became of opening the frontseat.
#[derive(Debug, Clone, PartialEq)]
pub enum FrontseatSeen {
    /// `--frontseat-wait-s 0`.
    NotAsked,
    Unreachable {
        target: String,
        why: String,
    },
    Heard {
        target: String,
        heard: Box<Heard>,
    },
}

/// GO when a `$C` or an `$OSI` came; a WARN when only one of them did or the `$OSI` carries a
/// frontseat safety error.
pub fn frontseat_check(seen: &FrontseatSeen, modes: &ModePolicy) -> Check {
    let name = "frontseat";
    let (target, h) = match seen {
        FrontseatSeen::NotAsked => {
            return Check::new(
                name,
                Verdict::Warn,
                "not opened (--frontseat-wait-s 0)".to_string(),
            )
        }
        FrontseatSeen::Unreachable { target, why } => {
            return Check::new(name, Verdict::NoGo, format!("{target}: {why}"))
        }
        FrontseatSeen::Heard { target, heard } => (target, heard),
    };
    let parts = what_came(h, modes);
    let tally = format!(
        "{} $OSD poll(s), {} sentence(s), {} refused line(s) in {:.2} s",
        h.polls, h.sentences, h.errors, h.listened_s
    );
    let mut extra = String::new();
    if let Some(e) = &h.first_error {
        extra.push_str(&format!("; first refused: {e}"));
    }
    if let Some(e) = &h.ended {
        extra.push_str(&format!("; {e}"));
    }
    if h.compass.is_none() && h.osi.is_none() {
        return Check::new(
            name,
            Verdict::NoGo,
            format!("{target}: opened, but no $C or $OSI: {tally}{extra}"),
        );
    }
    let osi_error = h.osi.as_ref().filter(|(_, o)| !o.error.is_none());
    // A frontseat that sends numbers that do not read (NaN, inf) is broken, not slow.
    let unreadable = h.osi.as_ref().filter(|(_, o)| !o.unreadable.is_empty());
    let compass_refused = h.compass.is_none() && h.errors > 0;
    let verdict = if unreadable.is_some() || compass_refused {
        Verdict::NoGo
    } else if h.osi.is_none() || h.compass.is_none() || osi_error.is_some() {
        Verdict::Warn
    } else {
        Verdict::Go
    };
    if let Some((_, o)) = unreadable {
        extra.push_str(&format!(
            "; the $OSI's {} did not read: the frontseat sends numbers that are none",
            o.unreadable.join(", ")
        ));
    }
    if compass_refused {
        extra.push_str("; every $C was refused: the link goes stale without one");
    }
    if h.osi.is_none() {
        extra.push_str("; no $OSI: the executive commands nothing before one");
    }
    if h.compass.is_none() && !compass_refused {
        extra.push_str("; no $C: the link goes stale without one");
    }
    if let Some((_, o)) = osi_error {
        extra.push_str(&format!(
            "; the frontseat reports safety error {}: it will not take commands",
            o.error.code()
        ));
    }
    Check::new(
        name,
        verdict,
        format!("{target}: {}; {tally}{extra}", parts.join("; ")),
    )
}

/// What the frontseat sent, one part each: the first `$C`, the first `$OSI` and the fix.
fn what_came(h: &Heard, modes: &ModePolicy) -> Vec<String> {
    let mut parts = Vec::new();
    if let Some((t, c)) = &h.compass {
        parts.push(format!(
            "$C after {t:.2} s: heading {:.1} deg, pitch {:.1}, roll {:.1}, depth {:.1} ft",
            c.heading_deg, c.pitch_deg, c.roll_deg, c.depth_ft
        ));
    }
    if let Some((t, o)) = &h.osi {
        let accepts = if modes.accepts(&o.mode) {
            "accepts commands"
        } else {
            "does not accept commands yet"
        };
        parts.push(format!(
            "$OSI after {t:.2} s: mode {} ({accepts}), error {}",
            o.mode.code(),
            if o.error.is_none() {
                "none"
            } else {
                o.error.code()
            }
        ));
    }
    if let Some(f) = &h.fix {
        parts.push(format!(
            "fix from {} ({:.7}, {:.7})",
            f.sentence, f.lat_deg, f.lon_deg
        ));
    }
    parts
}

/// The launch point's checks: the configured start (ENU about the origin) and, when the
/// frontseat gave one, the first fix, each inside the operating region.
pub fn region_checks(l: &Loaded, seen: &FrontseatSeen) -> Vec<Check> {
    let region_cfg = l
        .exec
        .safety
        .as_ref()
        .map(|s| s.region.clone())
        .unwrap_or_default();
    if region_cfg.is_empty() {
        return vec![Check::new(
            "region",
            Verdict::Warn,
            "no operating region (executive.safety.region): nothing checks the launch point"
                .to_string(),
        )];
    }
    let region = match OperatingRegion::new(&region_cfg) {
        Ok(r) => r,
        Err(e) => return vec![Check::new("region", Verdict::NoGo, e.to_string())],
    };
    let bounds = bounds_text(&region_cfg);
    let frame = l.exec.origin.and_then(|o| LocalFrame::new(o).ok());
    let index = l.mission.vehicles.iter().position(|v| v.id == l.vehicle);
    let start = index.map(|i| (l.facts.initial_poses[i], l.facts.placed[i]));
    let mut checks = Vec::new();
    checks.push(match (&frame, start) {
        (Some(frame), Some((pose, placed))) => {
            let g = frame.to_geodetic(&Enu::new(pose.x, pose.y, 0.0));
            let placed = if placed { ", placed by the seed" } else { "" };
            let what = format!(
                "configured start ({:.1}, {:.1}) m ENU{placed} = ({:.7}, {:.7})",
                pose.x, pose.y, g.lat_deg, g.lon_deg
            );
            inside_check("start in region", &region, g, what, &bounds)
        }
        (None, _) => Check::new(
            "start in region",
            Verdict::Warn,
            "no executive.origin: the configured start has no place until the first fix"
                .to_string(),
        ),
        (_, None) => Check::new(
            "start in region",
            Verdict::NoGo,
            format!("vehicle {} is not in [[vehicles]]", l.vehicle),
        ),
    });
    let fix = match seen {
        FrontseatSeen::Heard { heard, .. } => heard.fix.ok_or_else(|| {
            format!(
                "no fix from the frontseat in {:.1} s: the launch point is the configured start only",
                heard.listened_s
            )
        }),
        FrontseatSeen::NotAsked => Err("the frontseat was not opened (--frontseat-wait-s 0)".into()),
        FrontseatSeen::Unreachable { .. } => Err("the frontseat did not answer".into()),
    };
    checks.push(match fix {
        Ok(f) => {
            let g = Geodetic::new(f.lat_deg, f.lon_deg, 0.0);
            let mut what = format!(
                "first fix ({:.7}, {:.7}) from {}",
                f.lat_deg, f.lon_deg, f.sentence
            );
            if let (Some(frame), Some((pose, _))) = (&frame, start) {
                let e = frame.to_enu(&g);
                what.push_str(&format!(
                    ", ({:.1}, {:.1}) m ENU, {:.1} m from the configured start",
                    e.e,
                    e.n,
                    (e.e - pose.x).hypot(e.n - pose.y)
                ));
            }
            inside_check("fix in region", &region, g, what, &bounds)
        }
        Err(why) => Check::new("fix in region", Verdict::Warn, why),
    });
    checks
}

fn inside_check(
    name: &'static str,
    region: &OperatingRegion,
    g: Geodetic,
    what: String,
    bounds: &str,
) -> Check {
    if region.contains(g.lat_deg, g.lon_deg) {
        Check::new(
            name,
            Verdict::Go,
            format!("{what} is inside the region {bounds}"),
        )
    } else {
        Check::new(
            name,
            Verdict::NoGo,
            format!("{what} is outside the region {bounds}"),
        )
    }
}

/// The region's vertex count and latitude and longitude ranges, for the reason.
fn bounds_text(vertices: &[[f64; 2]]) -> String {
    let lat = vertices.iter().map(|v| v[0]);
    let lon = vertices.iter().map(|v| v[1]);
    format!(
        "({} vertices, lat {:.4} to {:.4}, lon {:.4} to {:.4})",
        vertices.len(),
        lat.clone().fold(f64::INFINITY, f64::min),
        lat.fold(f64::NEG_INFINITY, f64::max),
        lon.clone().fold(f64::INFINITY, f64::min),
        lon.fold(f64::NEG_INFINITY, f64::max)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_key_file_others_can_read_is_no_go_with_its_mode() {
        let file = |mode: u32, uid: u32, load: Result<usize, String>| KeyFacts::File {
            path: "/etc/circum/fleet.key".into(),
            meta: Ok((0o100000 | mode, uid)),
            load,
            euid: 998,
        };
        let c = key_check("fleet key", &file(0o644, 998, Ok(32)));
        assert_eq!(c.verdict, Verdict::NoGo);
        assert!(c.reason.contains("mode 0644"), "{}", c.reason);
        assert_eq!(
            key_check("fleet key", &file(0o640, 998, Ok(32))).verdict,
            Verdict::NoGo
        );
        let ok = key_check("fleet key", &file(0o600, 998, Ok(32)));
        assert_eq!(ok.verdict, Verdict::Go, "{}", ok.reason);
        assert!(ok.reason.contains("32 bytes"), "{}", ok.reason);
        assert_eq!(
            key_check("fleet key", &file(0o400, 0, Ok(32))).verdict,
            Verdict::Warn
        );
        let short = key_check("fleet key", &file(0o600, 998, Err("key is 3 bytes".into())));
        assert_eq!(short.verdict, Verdict::NoGo);
        let missing = KeyFacts::File {
            path: "/etc/circum/fleet.key".into(),
            meta: Err("No such file or directory (os error 2)".into()),
            load: Err("unread".into()),
            euid: 998,
        };
        let c = key_check("fleet key", &missing);
        assert_eq!(c.verdict, Verdict::NoGo);
        assert!(c.reason.contains("No such file"), "{}", c.reason);
        // A directory gets no chmod advice.
        let dir = KeyFacts::File {
            path: "/etc/circum".into(),
            meta: Ok((0o040755, 998)),
            load: Err("is a directory".into()),
            euid: 998,
        };
        let c = key_check("fleet key", &dir);
        assert_eq!(c.verdict, Verdict::NoGo);
        assert!(
            c.reason.contains("is a directory") && !c.reason.contains("chmod"),
            "{}",
            c.reason
        );
    }

    #[test]
    fn a_key_from_the_environment_is_go_only_when_set() {
        let set = KeyFacts::Env {
            name: "CIRCUM_KEY".into(),
            load: Ok(40),
        };
        assert_eq!(key_check("fleet key", &set).verdict, Verdict::Go);
        let unset = KeyFacts::Env {
            name: "CIRCUM_KEY".into(),
            load: Err("not set".into()),
        };
        let c = key_check("fleet key", &unset);
        assert_eq!(c.verdict, Verdict::NoGo);
        assert!(c.reason.contains("CIRCUM_KEY"), "{}", c.reason);
    }

    #[test]
    fn the_log_dir_must_hold_the_mission_with_headroom() {
        let dir = |free| LogDirFacts {
            dir: "/var/log/circum".into(),
            created: false,
            free,
        };
        let need = (LOG_BYTES_PER_S * 600.0) as u64;
        let c = log_dir_check(&dir(Ok(need - 1)), 600.0);
        assert_eq!(c.verdict, Verdict::NoGo, "{}", c.reason);
        assert!(
            c.reason.contains(
                "writable, 3.7 MB free; 600 s at 6250 B/s (a lab demo's log rate) needs 3.8 MB"
            ),
            "{}",
            c.reason
        );
        assert_eq!(
            log_dir_check(&dir(Ok(need * 2)), 600.0).verdict,
            Verdict::Warn
        );
        assert_eq!(
            log_dir_check(&dir(Ok(need * 3)), 600.0).verdict,
            Verdict::Go
        );
        let c = log_dir_check(&dir(Err("Permission denied (os error 13)".into())), 600.0);
        assert_eq!(c.verdict, Verdict::NoGo);
        assert!(c.reason.contains("Permission denied"), "{}", c.reason);
    }

    fn osi(mode: &str, error: &str) -> Osi {
        let line = drivers::sentence::frame(&format!(
            "OSI,8080808080,{mode},0,40.3378000,-74.6336000,0.00,0.0,{error},0.0,P0.0,-12.50"
        ));
        match drivers::sentence::Sentence::parse(line.trim_end()) {
            Ok(drivers::sentence::Sentence::Osi(o)) => o,
            other => panic!("{line}: {other:?}"),
        }
    }

    trait Unreadable {
        fn with_unreadable(self, field: &'static str) -> Self;
    }

    impl Unreadable for Osi {
        fn with_unreadable(mut self, field: &'static str) -> Self {
            self.unreadable.push(field);
            self
        }
    }

    fn compass() -> Compass {
        Compass {
            heading_deg: 90.0,
            pitch_deg: 0.0,
            roll_deg: 0.0,
            temp_c: 20.0,
            depth_ft: 0.0,
        }
    }

    fn heard(c: bool, o: Option<Osi>) -> FrontseatSeen {
        FrontseatSeen::Heard {
            target: "tcp 127.0.0.1:5000".into(),
            heard: Box::new(Heard {
                compass: c.then(|| (0.1, compass())),
                osi: o.map(|o| (0.1, o)),
                polls: 1,
                sentences: 3,
                listened_s: 0.2,
                ..Heard::default()
            }),
        }
    }

    #[test]
    fn the_frontseat_is_go_on_c_and_osi_and_says_what_came() {
        let modes = ModePolicy::default();
        let c = frontseat_check(&heard(true, Some(osi("P", "N"))), &modes);
        assert_eq!(c.verdict, Verdict::Go, "{}", c.reason);
        assert!(c.reason.contains("heading 90.0 deg"), "{}", c.reason);
        assert!(c.reason.contains("mode P (does not accept"), "{}", c.reason);
        let only_c = frontseat_check(&heard(true, None), &modes);
        assert_eq!(only_c.verdict, Verdict::Warn);
        assert!(only_c.reason.contains("no $OSI"), "{}", only_c.reason);
        let leak = frontseat_check(&heard(true, Some(osi("N", "Sle"))), &modes);
        assert_eq!(leak.verdict, Verdict::Warn);
        assert!(leak.reason.contains("safety error Sle"), "{}", leak.reason);
        // NaN from the frontseat: an $OSI whose latitude does not read, or every $C refused.
        let nan = frontseat_check(
            &heard(true, Some(osi("N", "N").with_unreadable("lat"))),
            &modes,
        );
        assert_eq!(nan.verdict, Verdict::NoGo, "{}", nan.reason);
        assert!(
            nan.reason.contains("the $OSI's lat did not read"),
            "{}",
            nan.reason
        );
        let mut no_c = heard(false, Some(osi("N", "N")));
        if let FrontseatSeen::Heard { heard, .. } = &mut no_c {
            heard.errors = 40;
        }
        let no_c = frontseat_check(&no_c, &modes);
        assert_eq!(no_c.verdict, Verdict::NoGo, "{}", no_c.reason);
        assert!(
            no_c.reason.contains("every $C was refused"),
            "{}",
            no_c.reason
        );
        let silent = frontseat_check(&heard(false, None), &modes);
        assert_eq!(silent.verdict, Verdict::NoGo);
        assert!(
            silent.reason.contains("1 $OSD poll(s)"),
            "{}",
            silent.reason
        );
        let refused = FrontseatSeen::Unreachable {
            target: "tcp 127.0.0.1:5000".into(),
            why: "Connection refused".into(),
        };
        assert_eq!(frontseat_check(&refused, &modes).verdict, Verdict::NoGo);
        assert_eq!(
            frontseat_check(&FrontseatSeen::NotAsked, &modes).verdict,
            Verdict::Warn
        );
    }

    #[test]
    fn region_bounds_name_the_ranges() {
        let b = bounds_text(&[[40.0, -74.0], [40.0, -73.0], [41.0, -73.0]]);
        assert_eq!(
            b,
            "(3 vertices, lat 40.0000 to 41.0000, lon -74.0000 to -73.0000)"
        );
    }
}
