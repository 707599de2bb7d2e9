//! Frontseat events into the core, each taken by the state it feeds: the link's status (for the
//! safety envelope), the decode counters, and navigation (fixes and headings for the estimator).

use std::collections::BTreeMap;

use drivers::frontseat::{Condition, Direction, FrontseatEvent, LinkEvent, ModePolicy};
use drivers::sentence::{
    BatteryState, Compass, ErrorClass, Gprmc, Mode, NmeaDate, NmeaTime, Opi, Osi, SafetyError,
    Sentence,
};
use estimation::geodesy::{Enu, Geodetic, LocalFrame};
use estimation::heading::compass_to_yaw;
use estimation::latency::{LatencyError, OnlineLatency, OnlineLatencyOptions};
use estimation::motion::{HeadingSample, MotionEstimator, PositionFix};
use message_text::Num;
use telemetry::{
    CommandKind, CompassHeading, EnuFix, FrontseatSentence, LinkCounters, LinkState, LocationFix,
    LogLevel, Telemetry,
};

use super::names::{link_state_name, mode_name, safety_error_name};
use super::{event, ExecutiveCore, RECORD_CADENCE_S};
use crate::safety::{FixInput, FrontseatStatus};

/// The record name of the frontseat link (counters and link states).
const LINK: &str = "frontseat";

impl ExecutiveCore {
    /// A frontseat event at mission time `now`; returns what to log.
    pub fn on_frontseat(&mut self, now: f64, ev: &FrontseatEvent) -> Vec<Telemetry> {
        // Each event has records from one of these only, so their order is the event's.
        let mut out: Vec<Telemetry> = self.frontseat.on_event(now, ev).into_iter().collect();
        out.extend(self.counters.on_event(now, ev));
        out.extend(self.nav.on_event(now, ev));
        out.extend(self.helm.on_event(now, ev));
        if matches!(ev, FrontseatEvent::Disconnected { .. }) {
            // A new connection knows no command of ours: the next period's is new to it.
            self.helm.forget_sent();
        }
        out
    }
}

/// A helm command the frontseat link wrote: an `$OMP` or `$OMS` line out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandWritten {
    /// Link time its last byte left (the line's `t`).
    pub t: f64,
    /// [`CommandKind::Omp`] or [`CommandKind::Oms`].
    pub kind: CommandKind,
}

/// The helm command `ev` wrote, if it is the line of one: known from the sentence the line
/// parses to, so mission control (`$OMSTART`, `$OMSTOP`) and lines in are not commands.
pub fn command_written(ev: &FrontseatEvent) -> Option<CommandWritten> {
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

/// What the safety envelope is told of the frontseat.
#[derive(Debug, Default)]
pub(super) struct FrontseatView {
    /// Which modes take commands: the link's own setting (`link.mode_accepts_commands`), so the
    /// envelope and the link never disagree.
    modes: ModePolicy,
    link_up: bool,
    data_fresh: bool,
    mode: Option<Mode>,
    safety_error: Option<SafetyError>,
    /// The power fault the last `$OPI` reported, in words.
    power_fault: Option<String>,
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

impl FrontseatView {
    /// A view that judges modes as the link configured with `modes` does.
    pub(super) fn new(modes: ModePolicy) -> Self {
        FrontseatView {
            modes,
            ..FrontseatView::default()
        }
    }

    /// Takes what `ev` says of the link, the mode and the errors; returns its record, if any.
    pub(super) fn on_event(&mut self, now: f64, ev: &FrontseatEvent) -> Option<Telemetry> {
        // The link is up once a sentence comes over it, not at connect: a frontseat that accepts
        // and closes at once (a dead bridge, a refusing simulator) must not clear "link down".
        if is_sentence(ev) {
            self.link_up = true;
        }
        let link = |level, message: String| Some(event(now, level, "frontseat.link", message));
        match ev {
            FrontseatEvent::Osi { osi, .. } => {
                self.take_osi(osi);
                None
            }
            FrontseatEvent::Opi { opi, .. } => {
                self.power_fault = power_fault(opi);
                None
            }
            FrontseatEvent::Ack { ack, .. } => (!ack.is_ok())
                .then(|| event(now, LogLevel::Warning, "frontseat.ack", ack.to_string())),
            FrontseatEvent::Link(l) => Some(self.on_link(now, l)),
            FrontseatEvent::Connected { target, .. } => {
                self.data_fresh = true;
                link(LogLevel::Info, format!("connected to {target}"))
            }
            FrontseatEvent::Disconnected { reason, .. } => {
                self.link_up = false;
                link(LogLevel::Warning, format!("disconnected: {reason}"))
            }
            FrontseatEvent::Reconnecting {
                attempt, delay_s, ..
            } => link(
                LogLevel::Info,
                format!("reconnect attempt {attempt} in {delay_s:.1} s"),
            ),
            _ => None,
        }
    }

    fn take_osi(&mut self, osi: &Osi) {
        self.mode = Some(osi.mode.clone());
        self.safety_error = match &osi.error {
            SafetyError::None => None,
            other => Some(other.clone()),
        };
    }

    fn on_link(&mut self, now: f64, link: &LinkEvent) -> Telemetry {
        let condition = |level, what: &str, condition: &Condition| {
            event(
                now,
                level,
                "frontseat.condition",
                format!("{what}: {condition}"),
            )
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
                    self.data_fresh = false;
                }
                condition(LogLevel::Warning, "raised", c)
            }
            LinkEvent::ConditionCleared { condition: c, .. } => {
                if matches!(c, Condition::NoData) {
                    self.data_fresh = true;
                }
                condition(LogLevel::Info, "cleared", c)
            }
            LinkEvent::Mission { event: e, .. } => {
                event(now, LogLevel::Info, "frontseat.mission", e.to_string())
            }
        }
    }

    pub(super) fn status(&self) -> FrontseatStatus {
        FrontseatStatus {
            link_up: self.link_up,
            data_fresh: self.data_fresh,
            mode_allows_commands: self.mode.as_ref().is_some_and(|m| self.modes.accepts(m)),
            mode: self.mode.as_ref().map(mode_name).unwrap_or_default(),
            safety_error: self.safety_error.as_ref().map(safety_error_name),
            power_fault: self.power_fault.clone(),
        }
    }
}

/// Lines received from the frontseat (every decode error among them), the decode errors by
/// class, and the events the frontseat client dropped (its channel to the shell full), since the
/// start; logged when they changed, every [`RECORD_CADENCE_S`].
#[derive(Debug)]
pub(super) struct FrontseatCounters {
    lines: u64,
    errors: BTreeMap<ErrorClass, u64>,
    /// Events the client dropped, as it last said.
    dropped_events: u64,
    /// As last logged: a rise is also said as an event.
    dropped_logged: u64,
    logged_t: f64,
    changed: bool,
}

impl Default for FrontseatCounters {
    fn default() -> Self {
        FrontseatCounters {
            lines: 0,
            errors: ErrorClass::ALL.iter().map(|&c| (c, 0)).collect(),
            dropped_events: 0,
            dropped_logged: 0,
            logged_t: f64::NEG_INFINITY,
            // The zeros are logged at the first period.
            changed: true,
        }
    }
}

impl FrontseatCounters {
    /// Counts `ev`; returns the record of a line or the event of a decode error.
    pub(super) fn on_event(&mut self, now: f64, ev: &FrontseatEvent) -> Option<Telemetry> {
        match ev {
            FrontseatEvent::Line {
                direction, line, ..
            } => {
                if matches!(direction, Direction::In) {
                    self.lines += 1;
                    self.changed = true;
                }
                Some(Telemetry::FrontseatSentence(FrontseatSentence {
                    direction: match direction {
                        Direction::In => telemetry::Direction::Rx,
                        Direction::Out => telemetry::Direction::Tx,
                    },
                    text: line.clone(),
                }))
            }
            FrontseatEvent::DecodeError { error, .. } => {
                *self.errors.entry(error.class()).or_default() += 1;
                self.changed = true;
                let message = error.to_string();
                Some(event(now, LogLevel::Warning, "frontseat.decode", message))
            }
            _ => None,
        }
    }

    /// The client's count of dropped events (it only grows).
    pub(super) fn take_dropped(&mut self, total: u64) {
        if total > self.dropped_events {
            self.dropped_events = total;
            self.changed = true;
        }
    }

    /// The counters stage: their record when they changed and the cadence is up, and an event
    /// when the client dropped events since the last record.
    pub(super) fn cadence(&mut self, now: f64) -> Vec<Telemetry> {
        if !(self.changed && now - self.logged_t >= RECORD_CADENCE_S) {
            return Vec::new();
        }
        self.logged_t = now;
        self.flush(now)
    }

    /// The record (and the drops' event) now, whatever the cadence, if they changed.
    pub(super) fn flush(&mut self, now: f64) -> Vec<Telemetry> {
        if !self.changed {
            return Vec::new();
        }
        self.changed = false;
        let counts = std::iter::once(("lines", self.lines))
            .chain(std::iter::once(("dropped_events", self.dropped_events)))
            .chain(self.errors.iter().map(|(c, &n)| (c.as_str(), n)))
            .map(|(k, n)| (k.to_string(), n))
            .collect();
        let mut out = vec![Telemetry::LinkCounters(LinkCounters {
            link: LINK.into(),
            counts,
        })];
        if self.dropped_events > self.dropped_logged {
            let (total, new) = (
                self.dropped_events,
                self.dropped_events - self.dropped_logged,
            );
            let message = format!(
                "{new} frontseat events dropped ({total} in all): the executive fell behind the link"
            );
            out.push(event(now, LogLevel::Warning, "frontseat.dropped", message));
            self.dropped_logged = total;
        }
        out
    }
}

/// Where a fix came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FixSource {
    /// `$OSI`, which repeats the last fix.
    Osi,
    /// `$GPRMC`, with its own time.
    Gprmc,
}

impl FixSource {
    fn name(self) -> &'static str {
        match self {
            FixSource::Osi => "osi",
            FixSource::Gprmc => "gprmc",
        }
    }
}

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

/// The navigation inputs: the ENU frame, the estimator and what it was last given.
pub(super) struct Navigation {
    pub(super) frame: Option<LocalFrame>,
    pub(super) estimator: Box<dyn MotionEstimator>,
    pub(super) declination_deg: f64,
    pub(super) fix: Option<FixInput>,
    pub(super) heading_t: Option<f64>,
    pub(super) fixes_rejected: u64,
    last_rmc: Option<RmcKey>,
    fix_latency_s: f64,
    fix_time_tolerance_s: f64,
    /// The compass's deviation curve A..E (rad), taken out of each heading.
    compass_deviation: [f64; 5],
    /// Whether the last fix's time of validity was its own UTC (none before the first fix).
    fix_time_own: Option<bool>,
    /// The GPS latency tracked online (`[executive.fix_latency_estimate]`): fixes at their
    /// receive times and headings; each identified estimate replaces `fix_latency_s`.
    latency: Option<OnlineLatency>,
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

/// Where a fix's time of validity came from.
enum FixTime {
    /// Its own UTC.
    Own(f64),
    /// The receive time minus the configured latency, and why.
    Fallback(f64, String),
}

impl Navigation {
    pub(super) fn new(
        frame: Option<LocalFrame>,
        estimator: Box<dyn MotionEstimator>,
        fix_latency_s: f64,
        fix_time_tolerance_s: f64,
    ) -> Self {
        Navigation {
            frame,
            estimator,
            declination_deg: 0.0,
            fix: None,
            heading_t: None,
            fixes_rejected: 0,
            last_rmc: None,
            fix_latency_s,
            fix_time_tolerance_s,
            fix_time_own: None,
            latency: None,
            compass_deviation: [0.0; 5],
        }
    }

    /// Takes the compass's deviation curve [A, B, C, D, E] (deg) out of each heading.
    pub(super) fn with_compass_deviation(mut self, coefficients_deg: [f64; 5]) -> Self {
        self.compass_deviation = coefficients_deg.map(f64::to_radians);
        self
    }

    /// The yaw (rad) of a compass heading (deg), the deviation curve taken out.
    fn yaw_of(&self, compass_deg: f64) -> f64 {
        let yaw = compass_to_yaw(compass_deg, self.declination_deg);
        if self.compass_deviation == [0.0; 5] {
            return yaw;
        }
        // the curve is a function of the true heading, clockwise from north
        let read = std::f64::consts::FRAC_PI_2 - yaw;
        let psi = estimation::latency::heading_under_deviation(&self.compass_deviation, read);
        estimation::heading::wrap_pi(std::f64::consts::FRAC_PI_2 - psi)
    }

    /// Tracks the GPS latency online with these options (`None`: the configured one stays).
    pub(super) fn tracking_latency(
        mut self,
        options: Option<OnlineLatencyOptions>,
    ) -> Result<Self, LatencyError> {
        self.latency = options.map(OnlineLatency::new).transpose()?;
        Ok(self)
    }

    /// The latency fixes are stamped back by now (s).
    pub(super) fn fix_latency_s(&self) -> f64 {
        self.fix_latency_s
    }

    /// The latency in use when it is tracked online (`None`: configured).
    pub(super) fn tracked_latency(&self) -> Option<f64> {
        self.latency.as_ref().map(|_| self.fix_latency_s)
    }

    /// Feeds the online latency a fix at its receive time; takes a newly identified estimate.
    fn track_latency(&mut self, now: f64, x: f64, y: f64, out: &mut Vec<Telemetry>) {
        let Some(online) = self.latency.as_mut() else {
            return;
        };
        online.on_fix(PositionFix { t: now, x, y });
        let first = online.estimate().is_none();
        if let Some(e) = online.poll(now) {
            // the executive subtracts it: a fit a little below 0 is no latency
            self.fix_latency_s = e.latency_s.max(0.0);
            if first {
                let m = format!(
                    "GPS latency estimated online: {:.2} s (std error {:.2} s over {} secants); fixes without their own UTC are stamped back by it",
                    e.latency_s, e.std_error_s, e.secants
                );
                out.push(event(now, LogLevel::Info, "fix.latency", m));
            }
        }
    }

    /// A fix's time of validity: its own UTC when it has one within the tolerance of `now`.
    fn fix_time(&self, now: f64, own: Option<f64>) -> FixTime {
        let fallback = now - self.fix_latency_s;
        match own {
            Some(utc) if (now - utc).abs() <= self.fix_time_tolerance_s => FixTime::Own(utc),
            Some(utc) => FixTime::Fallback(
                fallback,
                format!(
                    "the fix's UTC {utc:.2} is {:.2} s from its receive time {now:.2} (tolerance \
                     {} s)",
                    now - utc,
                    Num(self.fix_time_tolerance_s)
                ),
            ),
            None => FixTime::Fallback(fallback, "the fix carries no UTC time and date".into()),
        }
    }

    /// Takes the fix, heading or declination in `ev`; returns what to log.
    pub(super) fn on_event(&mut self, now: f64, ev: &FrontseatEvent) -> Vec<Telemetry> {
        let mut out = Vec::new();
        match ev {
            FrontseatEvent::Osi { osi, .. } => self.on_osi(now, osi, &mut out),
            FrontseatEvent::Gprmc { gprmc, .. } => self.on_gprmc(now, gprmc, &mut out),
            FrontseatEvent::Compass { compass, .. } => self.on_compass(now, compass, &mut out),
            _ => {}
        }
        out
    }

    fn on_osi(&mut self, now: f64, osi: &Osi, out: &mut Vec<Telemetry>) {
        if let Some(d) = osi.declination_deg {
            self.declination_deg = d;
        }
        // $OSI repeats the last fix; use it only until a $GPRMC (with its own time) is seen.
        // a field that did not read is unknown: no fix from this $OSI
        let (Some(lat_deg), Some(lon_deg)) = (osi.lat_deg, osi.lon_deg) else {
            return;
        };
        let changed = self
            .fix
            .is_none_or(|f| f.lat_deg != lat_deg || f.lon_deg != lon_deg);
        if self.last_rmc.is_none() && changed {
            self.take_fix(now, None, lat_deg, lon_deg, FixSource::Osi, out);
        }
    }

    fn on_gprmc(&mut self, now: f64, gprmc: &Gprmc, out: &mut Vec<Telemetry>) {
        let (true, Some(lat_deg), Some(lon_deg)) = (gprmc.valid, gprmc.lat_deg, gprmc.lon_deg)
        else {
            return;
        };
        let key = RmcKey {
            lat_deg,
            lon_deg,
            time: gprmc.time,
        };
        if self.last_rmc.is_none_or(|last| !last.same(&key)) {
            self.last_rmc = Some(key);
            let utc = gprmc
                .time
                .zip(gprmc.date)
                .and_then(|(t, d)| nmea_unix_s(&t, &d));
            self.take_fix(now, utc, lat_deg, lon_deg, FixSource::Gprmc, out);
        }
    }

    fn on_compass(&mut self, now: f64, compass: &Compass, out: &mut Vec<Telemetry>) {
        let yaw = self.yaw_of(compass.heading_deg);
        self.heading_t = Some(now);
        if let Some(online) = self.latency.as_mut() {
            online.on_heading(HeadingSample { t: now, yaw });
        }
        if let Err(e) = self.estimator.on_heading(HeadingSample { t: now, yaw }) {
            out.push(event(
                now,
                LogLevel::Warning,
                "estimator.heading",
                e.to_string(),
            ));
        }
        out.push(Telemetry::CompassHeading(CompassHeading {
            t: now,
            compass_deg: compass.heading_deg,
            declination_deg: self.declination_deg,
            yaw,
        }));
    }

    fn take_fix(
        &mut self,
        now: f64,
        utc: Option<f64>,
        lat: f64,
        lon: f64,
        source: FixSource,
        out: &mut Vec<Telemetry>,
    ) {
        let t = match self.fix_time(now, utc) {
            FixTime::Own(t) => {
                if self.fix_time_own != Some(true) {
                    let m = "fix times of validity are the fixes' own UTC";
                    out.push(event(now, LogLevel::Info, "fix.time", m));
                }
                self.fix_time_own = Some(true);
                t
            }
            FixTime::Fallback(t, why) => {
                if self.fix_time_own != Some(false) {
                    let latency = self.fix_latency_s;
                    let m = format!(
                        "{why}: fix times are the receive time minus {} s",
                        Num(latency)
                    );
                    out.push(event(now, LogLevel::Warning, "fix.time", m));
                }
                self.fix_time_own = Some(false);
                t
            }
        };
        out.push(Telemetry::LocationFix(LocationFix::new(t, lat, lon, 0.0)));
        let Some(enu) = self.enu_of(now, lat, lon, out) else {
            return;
        };
        self.track_latency(now, enu.e, enu.n, out);
        let accepted = match self.estimator.on_fix(PositionFix {
            t,
            x: enu.e,
            y: enu.n,
        }) {
            Ok(()) => true,
            Err(e) => {
                self.fixes_rejected += 1;
                out.push(event(
                    now,
                    LogLevel::Warning,
                    "estimator.fix",
                    e.to_string(),
                ));
                false
            }
        };
        if accepted {
            self.fix = Some(FixInput {
                t,
                received_t: now,
                lat_deg: lat,
                lon_deg: lon,
            });
        }
        out.push(Telemetry::EnuFix(EnuFix {
            t,
            x: enu.e,
            y: enu.n,
            z: enu.u,
            source: source.name().into(),
            accepted,
        }));
    }

    /// The fix in the ENU frame, taking the frame's origin from it if there is none yet.
    fn enu_of(&mut self, now: f64, lat: f64, lon: f64, out: &mut Vec<Telemetry>) -> Option<Enu> {
        let geo = Geodetic::new(lat, lon, 0.0);
        if self.frame.is_none() {
            match LocalFrame::from_first_fix(&geo) {
                Ok(frame) => {
                    out.push(event(
                        now,
                        LogLevel::Info,
                        "origin",
                        format!("ENU origin taken from the first fix: lat {lat:.7}, lon {lon:.7}"),
                    ));
                    self.frame = Some(frame);
                }
                Err(e) => out.push(event(now, LogLevel::Warning, "origin", e.to_string())),
            }
        }
        self.frame.as_ref().map(|frame| frame.to_enu(&geo))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nmea_time_and_date_are_unix_seconds() {
        let t = NmeaTime {
            hour: 12,
            minute: 30,
            second: 15.25,
        };
        let d = NmeaDate {
            day: 15,
            month: 12,
            year: 26,
        };
        // 2026-12-15T12:30:15.25Z
        assert_eq!(nmea_unix_s(&t, &d), Some(1_797_337_815.25));
        let bad = NmeaDate { month: 13, ..d };
        assert_eq!(nmea_unix_s(&t, &bad), None);
    }

    fn gprmc_at(unix_s: f64, lat_deg: f64) -> FrontseatEvent {
        let day = (unix_s / 86_400.0).floor();
        let s = unix_s - day * 86_400.0;
        // 2026-12-15 is day 20802.
        assert_eq!(day, 20_802.0, "the helper knows one day");
        let time = NmeaTime {
            hour: (s / 3600.0) as u8,
            minute: ((s % 3600.0) / 60.0) as u8,
            second: s % 60.0,
        };
        let date = NmeaDate {
            day: 15,
            month: 12,
            year: 26,
        };
        let gprmc = Gprmc {
            time: Some(time),
            valid: true,
            lat_deg: Some(lat_deg),
            lon_deg: Some(-70.0),
            speed_kn: None,
            course_deg: None,
            date: Some(date),
            magnetic_variation_deg: None,
            extra: Vec::new(),
        };
        FrontseatEvent::Gprmc { t: 0.0, gprmc }
    }

    fn fix_times(out: &[Telemetry]) -> Vec<f64> {
        out.iter()
            .filter_map(|r| match r {
                Telemetry::EnuFix(f) => Some(f.t),
                _ => None,
            })
            .collect()
    }

    fn fix_time_events(out: &[Telemetry]) -> Vec<String> {
        out.iter()
            .filter_map(|r| match r {
                Telemetry::LogEvent(e) if e.name == "fix.time" => Some(e.message.clone()),
                _ => None,
            })
            .collect()
    }

    /// A fix far outside the filter's innovation gate (a multipath jump) is refused, counted and
    /// said as an event; the next good one is taken.
    #[test]
    fn a_fix_outside_the_innovation_gate_is_refused_counted_and_logged() {
        let estimator = estimation::motion::EstimatorConfig::default()
            .build()
            .expect("estimator");
        let mut nav = Navigation::new(None, estimator, 0.0, 2.0);
        let fix_utc = 1_797_337_815.0;
        let metre = 1.0 / 111_000.0;
        let mut gated = Vec::new();
        for k in 0..30 {
            let t = fix_utc + k as f64;
            // still water and a still vehicle, but for one fix 40 m north
            let lat = if k == 20 { 42.0 + 40.0 * metre } else { 42.0 };
            let out = nav.on_event(t + 0.1, &gprmc_at(t, lat));
            let compass = FrontseatEvent::Compass {
                t: t + 0.1,
                compass: Compass {
                    heading_deg: 90.0,
                    pitch_deg: 0.0,
                    roll_deg: 0.0,
                    temp_c: 10.0,
                    depth_ft: 0.0,
                },
            };
            nav.on_event(t + 0.1, &compass);
            gated.extend(out.into_iter().filter_map(|r| match r {
                Telemetry::LogEvent(e) if e.name == "estimator.fix" => Some((k, e.message)),
                _ => None,
            }));
        }
        assert_eq!(nav.fixes_rejected, 1, "{gated:?}");
        assert_eq!(gated.len(), 1, "{gated:?}");
        assert_eq!(gated[0].0, 20);
        assert!(
            gated[0].1.contains("sigma from the prediction"),
            "{gated:?}"
        );
    }

    /// A compass under a swing's curve: each heading is taken back to the true one.
    #[test]
    fn the_deviation_curve_is_taken_out_of_each_heading() {
        let estimator = estimation::motion::EstimatorConfig::default()
            .build()
            .expect("estimator");
        let curve = [12.0, 5.0, -3.0, 1.5, -1.0];
        let nav = Navigation::new(None, estimator, 0.0, 2.0).with_compass_deviation(curve);
        for k in 0..72 {
            let heading = 5.0 * k as f64;
            let h = heading.to_radians();
            let deviation =
                12.0 + 5.0 * h.sin() - 3.0 * h.cos() + 1.5 * (2.0 * h).sin() - (2.0 * h).cos();
            let yaw = nav.yaw_of(heading + deviation);
            let truth = compass_to_yaw(heading, 0.0);
            let error = estimation::heading::angle_diff(yaw, truth).to_degrees();
            assert!(error.abs() < 1e-6, "at {heading} deg: {error} deg off");
        }
    }

    /// The fix's own UTC is its time of validity when near the receive time; one too far off
    /// falls back to the receive time minus the latency, with one event saying why.
    #[test]
    fn a_fixs_time_of_validity_is_its_own_utc_sanity_checked() {
        let estimator = estimation::motion::EstimatorConfig::default()
            .build()
            .expect("estimator");
        let mut nav = Navigation::new(None, estimator, 0.3, 2.0);
        let fix_utc = 1_797_337_815.25;
        let out = nav.on_event(fix_utc + 0.8, &gprmc_at(fix_utc, 42.0));
        assert_eq!(fix_times(&out), vec![fix_utc]);
        assert_eq!(fix_time_events(&out).len(), 1);
        let out = nav.on_event(fix_utc + 1.8, &gprmc_at(fix_utc + 1.0, 42.00001));
        assert_eq!(fix_times(&out), vec![fix_utc + 1.0]);
        assert!(fix_time_events(&out).is_empty(), "no change, no event");
        // A GPS whose clock is 60 s off.
        let now = fix_utc + 62.0;
        let out = nav.on_event(now, &gprmc_at(fix_utc + 2.0, 42.00002));
        assert_eq!(fix_times(&out), vec![now - 0.3]);
        let why = fix_time_events(&out);
        assert!(
            why.len() == 1 && why[0].contains("60.00 s from its receive time"),
            "{why:?}"
        );
    }

    fn decode_error(t: f64) -> FrontseatEvent {
        let error = drivers::sentence::Sentence::parse("$OSD,C,G,Y,S,D*00\r\n").expect_err("bad");
        FrontseatEvent::DecodeError { t, error }
    }

    #[test]
    fn counters_start_with_every_class_at_zero_and_log_on_a_cadence() {
        let mut c = FrontseatCounters::default();
        let Some(Telemetry::LinkCounters(first)) = c.cadence(0.0).pop() else {
            panic!("the zeros are logged first");
        };
        assert_eq!(first.counts.len(), 2 + ErrorClass::ALL.len());
        assert!(first.counts.values().all(|&n| n == 0));
        assert!(c.cadence(20.0).is_empty(), "unchanged");
        c.on_event(21.0, &decode_error(21.0));
        assert_eq!(c.cadence(25.0).len(), 1, "changed, 25 s after the last");
        c.on_event(26.0, &decode_error(26.0));
        assert!(
            c.cadence(30.0).is_empty(),
            "changed, but 5 s after the last"
        );
        let Some(Telemetry::LinkCounters(again)) = c.cadence(35.0).pop() else {
            panic!("due at 35 s");
        };
        assert_eq!(again.counts["bad_checksum"], 2);
    }

    /// Dropped events: counted on the record, said once per rise as an event, and flushed at
    /// the end whatever the cadence.
    #[test]
    fn dropped_events_are_counted_and_said_when_they_rise() {
        let mut c = FrontseatCounters::default();
        let _ = c.cadence(0.0);
        c.take_dropped(40);
        let out = c.cadence(10.0);
        let Some(Telemetry::LinkCounters(r)) = out.first() else {
            panic!("{out:?}");
        };
        assert_eq!(r.counts["dropped_events"], 40);
        let Some(Telemetry::LogEvent(e)) = out.get(1) else {
            panic!("{out:?}");
        };
        assert_eq!(
            e.message,
            "40 frontseat events dropped (40 in all): the executive fell behind the link"
        );
        c.take_dropped(40);
        assert!(c.cadence(25.0).is_empty(), "no rise, nothing to say");
        c.take_dropped(45);
        assert!(c.cadence(19.0).is_empty(), "not due: 9 s after the last");
        let out = c.flush(19.5);
        assert_eq!(out.len(), 2, "flushed at the end: {out:?}");
    }

    #[test]
    fn only_received_lines_are_counted() {
        let mut c = FrontseatCounters::default();
        let line = |direction| FrontseatEvent::Line {
            t: 0.0,
            direction,
            line: "$OMS".into(),
        };
        assert!(c.on_event(0.0, &line(Direction::Out)).is_some());
        assert!(c.on_event(0.0, &line(Direction::In)).is_some());
        assert_eq!(c.lines, 1);
    }

    #[test]
    fn a_command_is_an_omp_or_oms_line_out_and_nothing_else() {
        use drivers::sentence::{Actuators, OmStop, Omp, Oms};
        let line = |direction, s: Sentence| FrontseatEvent::Line {
            t: 4.5,
            direction,
            line: s.to_line().trim_end().to_string(),
        };
        let omp = Sentence::Omp(Omp::from_actuators(Actuators::NEUTRAL, 4));
        let oms = Sentence::Oms(Oms {
            heading_deg: 90.0,
            depth: 0.0,
            max_pitch_deg: 0.0,
            speed_kn: 2.0,
            timeout_s: 4,
        });
        let written = |kind| Some(CommandWritten { t: 4.5, kind });
        assert_eq!(
            command_written(&line(Direction::Out, omp.clone())),
            written(CommandKind::Omp)
        );
        assert_eq!(
            command_written(&line(Direction::Out, oms)),
            written(CommandKind::Oms)
        );
        // An answer with the same name read back, and mission control whose name starts
        // as `$OMS` does (the old prefix match took `$OMSTOP` for a command).
        assert_eq!(command_written(&line(Direction::In, omp)), None);
        let stop = line(Direction::Out, Sentence::OmStop(OmStop { code: 0 }));
        assert_eq!(command_written(&stop), None);
        let garbled = FrontseatEvent::Line {
            t: 4.5,
            direction: Direction::Out,
            line: "$OMP,garbled".into(),
        };
        assert_eq!(command_written(&garbled), None);
    }

    #[test]
    fn the_link_is_up_on_a_sentence_not_on_connect() {
        let mut v = FrontseatView::default();
        let connected = FrontseatEvent::Connected {
            t: 0.0,
            target: "tcp".into(),
        };
        v.on_event(0.0, &connected);
        let s = v.status();
        assert!(!s.link_up && s.data_fresh && !s.mode_allows_commands);
        assert_eq!(s.mode, "");
    }

    #[test]
    fn the_mode_is_judged_by_the_links_setting() {
        let osi = |mode: &str| {
            let body =
                format!("OSI,8080808F80,{mode},0,40.0,-74.0,1.0,0.0,N,0.0,P0.0,0.00,m,0,1.0");
            let Ok(Sentence::Osi(osi)) = Sentence::parse_body(&body) else {
                panic!("{body} does not parse");
            };
            FrontseatEvent::Osi { t: 1.0, osi }
        };
        let park = ModePolicy {
            park: true,
            ..ModePolicy::default()
        };
        for (policy, mode, accepts) in [
            (ModePolicy::default(), "P", false),
            (park, "P", true),
            (ModePolicy::default(), "N", true),
            (park, "S", false),
            (park, "Q", false),
        ] {
            let mut v = FrontseatView::new(policy);
            v.on_event(1.0, &osi(mode));
            assert_eq!(
                v.status().mode_allows_commands,
                accepts,
                "{mode} {policy:?}"
            );
        }
    }

    #[test]
    fn a_repeated_rmc_is_the_same_fix_a_new_time_is_not() {
        let at = |second| RmcKey {
            lat_deg: 40.0,
            lon_deg: -74.0,
            time: Some(NmeaTime {
                hour: 1,
                minute: 2,
                second,
            }),
        };
        assert!(at(3.0).same(&at(3.0)));
        assert!(!at(3.0).same(&at(3.5)));
        assert!(!at(3.0).same(&RmcKey {
            time: None,
            ..at(3.0)
        }));
    }
}
