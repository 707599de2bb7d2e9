//! The vehicle's observations into the core, each taken by the state it feeds: the frontseat's
//! status (for the safety envelope) and navigation (fixes and headings for the estimator).

use estimation::geodesy::{Enu, Geodetic, LocalFrame};
use estimation::heading::compass_to_yaw;
use estimation::latency::{LatencyError, OnlineLatency, OnlineLatencyOptions};
use estimation::motion::{HeadingSample, MotionEstimator, PositionFix};
use message_text::Num;
use telemetry::{CompassHeading, EnuFix, FrontseatState, LocationFix, LogLevel, Telemetry};

use super::{event, ExecutiveCore};
use crate::safety::{FixInput, FrontseatStatus};
use crate::vehicle::{Frontseat, Observation};

impl<F: Frontseat> ExecutiveCore<F> {
    /// A frontseat event at mission time `now`; returns what to log: the protocol's records of
    /// it, then the core's of what it observed, and the frontseat's state when it changed.
    pub fn on_frontseat(&mut self, now: f64, ev: &F::Event) -> Vec<Telemetry> {
        let observed = self.vehicle.observe(now, ev);
        let mut out = observed.records;
        // Most events (every line in and out) observe nothing: no state to compare.
        if observed.observations.is_empty() {
            return out;
        }
        let before = self.frontseat.state(now);
        for seen in &observed.observations {
            self.frontseat.observe(seen);
            out.extend(self.nav.observe(now, seen));
            out.extend(self.helm.observe(now, F::STOP, seen));
            if *seen == Observation::LinkDown {
                // A new connection knows no command of ours: the next period's is new to it.
                self.helm.forget_sent();
            }
        }
        let after = self.frontseat.state(now);
        if after != before {
            out.push(Telemetry::FrontseatState(after));
        }
        out
    }
}

/// What the safety envelope is told of the frontseat.
#[derive(Debug, Default)]
pub(super) struct FrontseatView {
    link_up: bool,
    data_fresh: bool,
    /// The mode's name and whether it takes commands (none before the first).
    mode: Option<(String, bool)>,
    safety_error: Option<String>,
    /// The power fault last reported, in words.
    power_fault: Option<String>,
    battery_percent: Option<f64>,
    leak: Option<bool>,
}

impl FrontseatView {
    /// Takes what an observation says of the link, the mode and the faults.
    pub(super) fn observe(&mut self, seen: &Observation) {
        match seen {
            Observation::LinkUp => self.link_up = true,
            Observation::LinkDown => self.link_up = false,
            Observation::DataFresh(fresh) => self.data_fresh = *fresh,
            Observation::Mode {
                name,
                accepts_commands,
            } => self.mode = Some((name.clone(), *accepts_commands)),
            Observation::Fault(fault) => self.safety_error.clone_from(fault),
            Observation::Power {
                fault,
                battery_percent,
                leak,
            } => {
                self.power_fault.clone_from(fault);
                self.battery_percent = *battery_percent;
                self.leak = *leak;
            }
            _ => {}
        }
    }

    /// The state `/frontseat/status` logs (at `now`).
    pub(super) fn state(&self, now: f64) -> FrontseatState {
        let status = self.status();
        FrontseatState {
            t: now,
            mode: status.mode,
            accepts_commands: status.mode_allows_commands,
            fault: status.safety_error,
            power_fault: status.power_fault,
            battery_percent: self.battery_percent,
            leak: self.leak,
        }
    }

    pub(super) fn status(&self) -> FrontseatStatus {
        FrontseatStatus {
            link_up: self.link_up,
            data_fresh: self.data_fresh,
            mode_allows_commands: self.mode.as_ref().is_some_and(|m| m.1),
            mode: self.mode.as_ref().map(|m| m.0.clone()).unwrap_or_default(),
            safety_error: self.safety_error.clone(),
            power_fault: self.power_fault.clone(),
        }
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
                let numbers = [
                    ("latency_s", e.latency_s),
                    ("std_error_s", e.std_error_s),
                    ("secants", e.secants as f64),
                ];
                let kind = "latency_estimated";
                out.push(event(now, LogLevel::Info, "fix.latency", kind, &numbers, m));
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

    /// Takes the fix, heading or declination observed; returns what to log.
    pub(super) fn observe(&mut self, now: f64, seen: &Observation) -> Vec<Telemetry> {
        let mut out = Vec::new();
        match *seen {
            Observation::Declination { deg } => self.declination_deg = deg,
            Observation::Heading { compass_deg } => self.on_heading(now, compass_deg, &mut out),
            Observation::Fix {
                lat_deg,
                lon_deg,
                utc_s,
                source,
                moved_only,
            } => {
                let moved = self
                    .fix
                    .is_none_or(|f| f.lat_deg != lat_deg || f.lon_deg != lon_deg);
                if moved || !moved_only {
                    self.take_fix(now, utc_s, lat_deg, lon_deg, source, &mut out);
                }
            }
            _ => {}
        }
        out
    }

    fn on_heading(&mut self, now: f64, compass_deg: f64, out: &mut Vec<Telemetry>) {
        let yaw = self.yaw_of(compass_deg);
        self.heading_t = Some(now);
        if let Some(online) = self.latency.as_mut() {
            online.on_heading(HeadingSample { t: now, yaw });
        }
        if let Err(e) = self.estimator.on_heading(HeadingSample { t: now, yaw }) {
            out.push(event(
                now,
                LogLevel::Warning,
                "estimator.heading",
                "heading_refused",
                &[],
                e.to_string(),
            ));
        }
        out.push(Telemetry::CompassHeading(CompassHeading {
            t: now,
            compass_deg,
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
        source: &'static str,
        out: &mut Vec<Telemetry>,
    ) {
        let t = match self.fix_time(now, utc) {
            FixTime::Own(t) => {
                if self.fix_time_own != Some(true) {
                    let m = "fix times of validity are the fixes' own UTC";
                    out.push(event(
                        now,
                        LogLevel::Info,
                        "fix.time",
                        "fix_time_own",
                        &[],
                        m,
                    ));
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
                    let (kind, numbers) = ("fix_time_fallback", [("latency_s", latency)]);
                    out.push(event(now, LogLevel::Warning, "fix.time", kind, &numbers, m));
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
                    "fix_refused",
                    &[("refused", self.fixes_rejected as f64)],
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
            source: source.into(),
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
                        "origin_from_first_fix",
                        &[("lat_deg", lat), ("lon_deg", lon)],
                        format!("ENU origin taken from the first fix: lat {lat:.7}, lon {lon:.7}"),
                    ));
                    self.frame = Some(frame);
                }
                Err(e) => {
                    let numbers = [("lat_deg", lat), ("lon_deg", lon)];
                    let kind = "origin_refused";
                    out.push(event(
                        now,
                        LogLevel::Warning,
                        "origin",
                        kind,
                        &numbers,
                        e.to_string(),
                    ))
                }
            }
        }
        self.frame.as_ref().map(|frame| frame.to_enu(&geo))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A GPS fix with its own UTC, as a frontseat's `$GPRMC` gives it.
    fn gprmc_at(unix_s: f64, lat_deg: f64) -> Observation {
        Observation::Fix {
            lat_deg,
            lon_deg: -70.0,
            utc_s: Some(unix_s),
            source: "gprmc",
            moved_only: false,
        }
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
            let out = nav.observe(t + 0.1, &gprmc_at(t, lat));
            let compass = Observation::Heading { compass_deg: 90.0 };
            nav.observe(t + 0.1, &compass);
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
        let out = nav.observe(fix_utc + 0.8, &gprmc_at(fix_utc, 42.0));
        assert_eq!(fix_times(&out), vec![fix_utc]);
        assert_eq!(fix_time_events(&out).len(), 1);
        let out = nav.observe(fix_utc + 1.8, &gprmc_at(fix_utc + 1.0, 42.00001));
        assert_eq!(fix_times(&out), vec![fix_utc + 1.0]);
        assert!(fix_time_events(&out).is_empty(), "no change, no event");
        // A GPS whose clock is 60 s off.
        let now = fix_utc + 62.0;
        let out = nav.observe(now, &gprmc_at(fix_utc + 2.0, 42.00002));
        assert_eq!(fix_times(&out), vec![now - 0.3]);
        let why = fix_time_events(&out);
        assert!(
            why.len() == 1 && why[0].contains("60.00 s from its receive time"),
            "{why:?}"
        );
    }
}
