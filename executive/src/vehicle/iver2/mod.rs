//! The OceanServer Iver2's Remote Helm behind the vehicle seam: the frontseat link's events as
//! observations (`$OSI`, `$GPRMC`, `$C`, `$OPI`, the link's states and conditions), intents as
//! `$OMP`/`$OMS`, and the link's own records (every line, its counters, its states).

mod counters;
mod helm;
mod names;

use drivers::actuator::ActuatorMap;
use drivers::frontseat::{
    Condition, Direction, FrontseatEvent, HelmCommand, LinkEvent, MissionEvent, ModePolicy,
};
use drivers::sentence::{AckType, BatteryState, Gprmc, NmeaDate, NmeaTime, Opi, Osi, Sentence};
use telemetry::{event, CommandKind, LinkState, LogLevel, Telemetry};

use super::{
    CommandFields, CommandWritten, Commanded, Frontseat, Intent, MissionRequest, Observation,
    Observed, RequestProgress,
};
use crate::config::{CommandConfig, ExecutiveConfig};

use self::counters::FrontseatCounters;
pub use self::names::{link_state_name, mode_name, safety_error_name};

/// The record name of the frontseat link (counters and link states).
const LINK: &str = "frontseat";

/// The last `$GPRMC` fix taken: a repeat of it (same place, same time) is not a new fix.
#[derive(Debug, Clone, Copy)]
struct RmcKey {
    lat_deg: f64,
    lon_deg: f64,
    time: Option<NmeaTime>,
}

impl RmcKey {
    fn same(&self, other: &RmcKey) -> bool {
        let bits = |t: &Option<NmeaTime>| t.map(|t| (t.hour, t.minute, t.second.to_bits()));
        self.lat_deg == other.lat_deg
            && self.lon_deg == other.lon_deg
            && bits(&self.time) == bits(&other.time)
    }
}

/// One Iver2's frontseat, as the core sees it.
#[derive(Debug)]
pub struct Iver2 {
    /// Which modes take commands: the link's own setting (`link.mode_accepts_commands`), so the
    /// envelope and the link never disagree.
    modes: ModePolicy,
    command: CommandConfig,
    actuator: ActuatorMap,
    /// The declination the last `$OSI` gave: an `$OMS` heading is magnetic.
    declination_deg: f64,
    last_rmc: Option<RmcKey>,
    counters: FrontseatCounters,
}

impl Iver2 {
    /// Vehicle `me`'s frontseat as `exec` configures its link and helm.
    pub fn new(exec: &ExecutiveConfig, me: u32) -> Self {
        let modes = exec
            .vehicle(me)
            .ok()
            .and_then(|v| v.frontseat.as_ref())
            .map(|f| f.link.mode_accepts_commands)
            .unwrap_or_default();
        Iver2::with_modes(exec, modes)
    }

    /// A frontseat that judges modes by `modes`.
    pub fn with_modes(exec: &ExecutiveConfig, modes: ModePolicy) -> Self {
        Iver2 {
            modes,
            command: exec.command,
            actuator: exec.actuator.clone(),
            declination_deg: 0.0,
            last_rmc: None,
            counters: FrontseatCounters::default(),
        }
    }

    fn on_osi(&mut self, osi: &Osi, seen: &mut Vec<Observation>) {
        seen.push(Observation::Mode {
            name: mode_name(&osi.mode),
            accepts_commands: self.modes.accepts(&osi.mode),
        });
        seen.push(Observation::Fault(match &osi.error {
            drivers::sentence::SafetyError::None => None,
            other => Some(safety_error_name(other)),
        }));
        if let Some(d) = osi.declination_deg {
            self.declination_deg = d;
            seen.push(Observation::Declination { deg: d });
        }
        // $OSI repeats the last fix; use it only until a $GPRMC (with its own time) is seen.
        // a field that did not read is unknown: no fix from this $OSI
        if let (None, Some(lat_deg), Some(lon_deg)) = (self.last_rmc, osi.lat_deg, osi.lon_deg) {
            seen.push(Observation::Fix {
                lat_deg,
                lon_deg,
                utc_s: None,
                source: "osi",
                moved_only: true,
            });
        }
    }

    fn on_gprmc(&mut self, gprmc: &Gprmc, seen: &mut Vec<Observation>) {
        let (true, Some(lat_deg), Some(lon_deg)) = (gprmc.valid, gprmc.lat_deg, gprmc.lon_deg)
        else {
            return;
        };
        let key = RmcKey {
            lat_deg,
            lon_deg,
            time: gprmc.time,
        };
        if self.last_rmc.is_some_and(|last| last.same(&key)) {
            return;
        }
        self.last_rmc = Some(key);
        let utc_s = gprmc
            .time
            .zip(gprmc.date)
            .and_then(|(t, d)| nmea_unix_s(&t, &d));
        seen.push(Observation::Fix {
            lat_deg,
            lon_deg,
            utc_s,
            source: "gprmc",
            moved_only: false,
        });
    }

    /// The link's event: its observation, and its record.
    fn on_link(now: f64, link: &LinkEvent, seen: &mut Vec<Observation>) -> Telemetry {
        let condition = |level, what: &str, condition: &Condition| {
            let kind = format!("{}_{what}", condition.kind());
            let message = format!("{what}: {condition}");
            event(now, level, "frontseat.condition", &kind, &[], message)
        };
        match link {
            LinkEvent::StateChanged { from, to, .. } => Telemetry::LinkState(LinkState {
                link: LINK.into(),
                state: link_state_name(to).into(),
                previous: Some(link_state_name(from).into()),
                detail: String::new(),
            }),
            LinkEvent::ConditionRaised { condition: c, .. } => {
                if matches!(c, Condition::NoData) {
                    seen.push(Observation::DataFresh(false));
                }
                condition(LogLevel::Warning, "raised", c)
            }
            LinkEvent::ConditionCleared { condition: c, .. } => {
                if matches!(c, Condition::NoData) {
                    seen.push(Observation::DataFresh(true));
                }
                condition(LogLevel::Info, "cleared", c)
            }
            LinkEvent::Mission { event: e, .. } => {
                let stop = request_progress(e).filter(|(r, _)| *r == MissionRequest::Stop);
                seen.extend(stop.map(|(_, progress)| Observation::Stop(progress)));
                let kind = format!("mission_{}", e.kind());
                let (level, text) = (LogLevel::Info, e.to_string());
                event(now, level, "frontseat.mission", &kind, &e.numbers(), text)
            }
        }
    }
}

/// How `$OMSTART` or `$OMSTOP` went, from a mission event of the link (`$OJW` is neither).
/// A start is confirmed by its ok `$ACK,3` or by an `$OSI` showing the mission running.
fn request_progress(e: &MissionEvent) -> Option<(MissionRequest, RequestProgress)> {
    let request = match e.command() {
        AckType::OmStart => MissionRequest::Start,
        AckType::OmStop => MissionRequest::Stop,
        _ => return None,
    };
    let progress = match *e {
        MissionEvent::Sent { attempt, .. } => RequestProgress::Sent { attempt },
        MissionEvent::Acknowledged { .. } => RequestProgress::Confirmed,
        MissionEvent::Running { .. } if request == MissionRequest::Start => {
            RequestProgress::Confirmed
        }
        MissionEvent::Failed { attempts, .. } => RequestProgress::Failed { attempts },
        _ => return None,
    };
    Some((request, progress))
}

/// The power fault an `$OPI` reports, in words: battery state `F` (a fault, as PeRL reads it)
/// and the leak flag.
fn power_fault(opi: &Opi) -> Option<String> {
    let mut faults = Vec::new();
    if opi.state == BatteryState::Fault {
        faults.push("battery fault ($OPI state F)");
    }
    if opi.leak {
        faults.push("leak ($OPI leak flag 1)");
    }
    (!faults.is_empty()).then(|| faults.join(", "))
}

/// Whether `ev` is a sentence that came over the link.
fn is_sentence(ev: &FrontseatEvent) -> bool {
    matches!(
        ev,
        FrontseatEvent::Osi { .. }
            | FrontseatEvent::Compass { .. }
            | FrontseatEvent::Gprmc { .. }
            | FrontseatEvent::Opi { .. }
            | FrontseatEvent::Ack { .. }
    )
}

impl Frontseat for Iver2 {
    type Event = FrontseatEvent;
    type Command = HelmCommand;
    const STOP: &'static str = "$OMSTOP";
    const START: &'static str = "$OMSTART";

    fn observe(&mut self, now: f64, ev: &FrontseatEvent) -> Observed {
        let mut seen = Vec::new();
        // The link is up once a sentence comes over it, not at connect: a frontseat that accepts
        // and closes at once (a dead bridge, a refusing simulator) must not clear "link down".
        if is_sentence(ev) {
            seen.push(Observation::LinkUp);
        }
        let link = |level, kind: &str, numbers: &[(&str, f64)], message: String| {
            Some(event(now, level, "frontseat.link", kind, numbers, message))
        };
        let record = match ev {
            FrontseatEvent::Osi { osi, .. } => {
                self.on_osi(osi, &mut seen);
                None
            }
            FrontseatEvent::Gprmc { gprmc, .. } => {
                self.on_gprmc(gprmc, &mut seen);
                None
            }
            FrontseatEvent::Compass { compass, .. } => {
                seen.push(Observation::Heading {
                    compass_deg: compass.heading_deg,
                });
                None
            }
            FrontseatEvent::Opi { opi, .. } => {
                seen.push(Observation::Power {
                    fault: power_fault(opi),
                    battery_percent: Some(opi.battery_percent),
                    leak: Some(opi.leak),
                });
                None
            }
            FrontseatEvent::Ack { ack, .. } => (!ack.is_ok()).then(|| {
                let numbers = [
                    ("command", f64::from(ack.command.code())),
                    ("error", f64::from(ack.error.code())),
                ];
                let (level, text) = (LogLevel::Warning, ack.to_string());
                event(now, level, "frontseat.ack", "ack_error", &numbers, text)
            }),
            FrontseatEvent::Link(l) => Some(Iver2::on_link(now, l, &mut seen)),
            FrontseatEvent::Connected { target, .. } => {
                seen.push(Observation::DataFresh(true));
                let message = format!("connected to {target}");
                link(LogLevel::Info, "connected", &[], message)
            }
            FrontseatEvent::Disconnected { reason, .. } => {
                seen.push(Observation::LinkDown);
                let message = format!("disconnected: {reason}");
                link(LogLevel::Warning, "disconnected", &[], message)
            }
            FrontseatEvent::Reconnecting {
                attempt, delay_s, ..
            } => link(
                LogLevel::Info,
                "reconnecting",
                &[("attempt", f64::from(*attempt)), ("delay_s", *delay_s)],
                format!("reconnect attempt {attempt} in {delay_s:.1} s"),
            ),
            FrontseatEvent::Line { .. } | FrontseatEvent::DecodeError { .. } => None,
        };
        // Each event has records from one of these only, so their order is the event's.
        let records = record.into_iter().chain(self.counters.on_event(now, ev));
        Observed {
            observations: seen,
            records: records.collect(),
        }
    }

    fn command(&self, intent: &Intent) -> Commanded<HelmCommand> {
        helm::command(&self.command, &self.actuator, self.declination_deg, intent)
    }

    fn turn_neutral(&self) -> u8 {
        self.actuator.turn.neutral
    }

    fn fields(command: &HelmCommand) -> CommandFields {
        helm::fields(command)
    }

    /// Known from the sentence the line parses to, so mission control (`$OMSTART`, `$OMSTOP`)
    /// and lines in are not commands.
    fn command_written(ev: &FrontseatEvent) -> Option<CommandWritten> {
        let FrontseatEvent::Line {
            t,
            direction: Direction::Out,
            line,
        } = ev
        else {
            return None;
        };
        let kind = match Sentence::parse(line) {
            Ok(Sentence::Omp(_)) => CommandKind::Omp,
            Ok(Sentence::Oms(_)) => CommandKind::Oms,
            _ => return None,
        };
        Some(CommandWritten { t: *t, kind })
    }

    fn cadence(&mut self, now: f64) -> Vec<Telemetry> {
        self.counters.cadence(now)
    }

    fn flush(&mut self, now: f64) -> Vec<Telemetry> {
        self.counters.flush(now)
    }

    fn take_dropped(&mut self, total: u64) {
        self.counters.take_dropped(total);
    }

    fn request_progress(ev: &FrontseatEvent) -> Option<(MissionRequest, RequestProgress)> {
        match ev {
            FrontseatEvent::Link(LinkEvent::Mission { event, .. }) => request_progress(event),
            _ => None,
        }
    }

    fn answer_t(ev: &FrontseatEvent) -> Option<f64> {
        match ev {
            FrontseatEvent::Osi { t, .. } => Some(*t),
            _ => None,
        }
    }
}

/// Unix seconds of an NMEA time and date (two-digit years are 2000 + yy), if they name a day.
pub fn nmea_unix_s(time: &NmeaTime, date: &NmeaDate) -> Option<f64> {
    let (y, m, d) = (
        2000 + i64::from(date.year),
        u32::from(date.month),
        u32::from(date.day),
    );
    if !(1..=12).contains(&m) || !(1..=31).contains(&d) || time.hour > 23 || time.minute > 59 {
        return None;
    }
    if !(time.second.is_finite() && (0.0..61.0).contains(&time.second)) {
        return None;
    }
    // Days from civil (H. Hinnant), 1970-01-01 = 0.
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = i64::from((m + 9) % 12);
    let doy = (153 * mp + 2) / 5 + i64::from(d) - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let days = era * 146_097 + doe - 719_468;
    let day_s = f64::from(time.hour) * 3600.0 + f64::from(time.minute) * 60.0 + time.second;
    Some(days as f64 * 86_400.0 + day_s)
}

#[cfg(test)]
mod tests;
