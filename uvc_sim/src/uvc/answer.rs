//! How the UVC answers each request: the helm commands it takes or refuses (with their `$ACK`
//! codes) and the data replies it makes from its state.

use rand::Rng;

use drivers::sentence::{AckError, AckStatus, AckType, MPS_PER_KNOT};

use super::messages::{AckReply, CompassReply, GpsReply, PowerReply, Reply, Request, StateReply};
use super::{
    oms_depth_m, yaw_to_compass_deg, Override, SimVehicle, UvcMode, BATTERY_WH, HOTEL_W,
    MOTOR_W_AT_2MPS,
};
use crate::profile::{OsdLetters, RepeatedStart};
use crate::vehicle::Actuators;

impl SimVehicle {
    fn ack(ack_type: AckType, error: AckError) -> Reply {
        Reply::Ack(AckReply {
            ack_type,
            status: if error == AckError::None {
                AckStatus::Ok
            } else {
                AckStatus::Error
            },
            error,
        })
    }

    /// Why a helm command would be refused now, if it would.
    fn refusal(&self) -> Option<AckError> {
        if self.safety_error().is_some() {
            Some(AckError::SafetyRule)
        } else if self.mode == UvcMode::Stopped {
            Some(AckError::MustBeRunning)
        } else {
            None
        }
    }

    /// Answers one request at the present time.
    pub fn handle(&mut self, request: &Request) -> Vec<Reply> {
        match *request {
            Request::Data { ref fields } => self.data_replies(fields),
            Request::Primitive {
                actuators,
                timeout_s,
            } => self.take_primitive(actuators, timeout_s),
            Request::Servo {
                heading_deg,
                depth,
                max_pitch_deg,
                speed_kn,
                timeout_s,
            } => self.take_servo(heading_deg, depth, max_pitch_deg, speed_kn, timeout_s),
            Request::Start => self.take_start(),
            Request::Stop => {
                self.live = None;
                self.hold = None;
                self.mode = UvcMode::Stopped;
                self.mission_started_s = None;
                vec![Self::ack(AckType::OmStop, AckError::None)]
            }
            Request::JumpToWaypoint { waypoint } => {
                if waypoint < 0 {
                    return vec![Self::ack(AckType::Ojw, AckError::BadOjw)];
                }
                let err = self.refusal().unwrap_or(AckError::None);
                vec![Self::ack(AckType::Ojw, err)]
            }
            Request::Position { lat_deg, lon_deg } => {
                let good = lat_deg.abs() <= 90.0 && lon_deg.abs() <= 180.0;
                let err = if good {
                    AckError::None
                } else {
                    AckError::BadOpos
                };
                vec![Self::ack(AckType::Opos, err)]
            }
            Request::Unreadable { ack_type } => Self::unreadable(ack_type),
        }
    }

    /// Whether an override's timeout is one this UVC takes.
    fn timeout_ok(&self, s: f64) -> bool {
        s.is_finite() && s >= 0.0 && s <= self.config.max_timeout_s
    }

    /// The data an `$OSD` asks for, then its `$ACK`.
    fn data_replies(&mut self, fields: &[String]) -> Vec<Reply> {
        let wanted = DataWanted::of(fields, self.profile.osd_letters);
        let DataWanted {
            compass,
            gps,
            state,
            power,
        } = wanted;
        let mut out = Vec::new();
        if compass {
            out.push(self.compass_reply());
        }
        if gps {
            out.push(self.gps_reply());
        }
        if state {
            out.push(self.state_reply());
        }
        if power {
            out.push(self.power_reply());
        }
        out.push(Self::ack(AckType::Osd, AckError::None));
        out
    }

    /// An `$OMP`: raw fins and motor until `timeout_s` from now.
    fn take_primitive(&mut self, actuators: Actuators, timeout_s: f64) -> Vec<Reply> {
        let t = self.time();
        if !self.timeout_ok(timeout_s) {
            return vec![Self::ack(AckType::Omp, AckError::BadOmp)];
        }
        if let Some(err) = self.refusal() {
            return vec![Self::ack(AckType::Omp, err)];
        }
        self.live = Some((Override::Primitive(actuators), t + timeout_s));
        self.hold = None;
        self.mode = UvcMode::ManualOverride;
        vec![Self::ack(AckType::Omp, AckError::None)]
    }

    /// An `$OMS`: the UVC's autopilot holds heading and speed until `timeout_s` from now.
    fn take_servo(
        &mut self,
        heading_deg: f64,
        depth: f64,
        max_pitch_deg: f64,
        speed_kn: f64,
        timeout_s: f64,
    ) -> Vec<Reply> {
        let t = self.time();
        let max_kn = self.config.actuator.speed.max_mps / MPS_PER_KNOT;
        // A depth in the wrong unit shows as one past the mission's limit (feet read
        // as metres are 3.28 times deeper): refused as bad values, as any other.
        let depth_m = oms_depth_m(depth, self.config.uvc.remote_helm_version_major);
        let good = (0.0..360.0).contains(&heading_deg)
            && depth_m.is_finite()
            && (0.0..=self.config.uvc.max_depth_m).contains(&depth_m)
            && max_pitch_deg.is_finite()
            && (0.0..=max_kn + 1e-9).contains(&speed_kn)
            && self.timeout_ok(timeout_s);
        if !good {
            return vec![Self::ack(AckType::Oms, AckError::BadOms)];
        }
        if let Some(err) = self.refusal() {
            return vec![Self::ack(AckType::Oms, err)];
        }
        let motor = self.config.actuator.motor_for(speed_kn * MPS_PER_KNOT);
        self.live = Some((Override::Servo { heading_deg, motor }, t + timeout_s));
        self.hold = None;
        self.mode = UvcMode::Servo;
        self.commanded_depth_m = depth_m;
        vec![Self::ack(AckType::Oms, AckError::None)]
    }

    /// An `$OMSTART`: starts the mission, or (when one runs) ignores or restarts by profile.
    fn take_start(&mut self) -> Vec<Reply> {
        if self.safety_error().is_some() {
            return vec![Self::ack(AckType::OmStart, AckError::SafetyRule)];
        }
        let running = self.mode != UvcMode::Stopped;
        match (running, self.profile.repeated_omstart) {
            (false, _) | (true, RepeatedStart::Restart) => self.start_mission(),
            (true, RepeatedStart::Ignore) => {}
        }
        vec![Self::ack(AckType::OmStart, AckError::None)]
    }

    /// A command whose fields did not read: its bad-value code, or no answer.
    fn unreadable(ack_type: AckType) -> Vec<Reply> {
        let err = match ack_type {
            AckType::Oms => AckError::BadOms,
            AckType::Omp => AckError::BadOmp,
            AckType::Ojw => AckError::BadOjw,
            AckType::Opos => AckError::BadOpos,
            // No bad-value code is known for other commands: they go unanswered.
            _ => return Vec::new(),
        };
        vec![Self::ack(ack_type, err)]
    }

    fn compass_reply(&mut self) -> Reply {
        let heading_deg = self.read_compass_deg();
        let sd = self.config.model.compass_noise_deg;
        let mut small = || {
            if sd > 0.0 {
                self.rng.random_range(-sd..sd) * 0.2
            } else {
                0.0
            }
        };
        let pitch_deg = small();
        let roll_deg = small();
        Reply::Compass(CompassReply {
            heading_deg,
            pitch_deg,
            roll_deg,
            temp_c: 20.0,
            depth_ft: 0.0,
        })
    }

    /// Speed and course over ground now (kn, true deg).
    fn over_ground(&self) -> (f64, f64) {
        let s = self.model.state();
        let [ce, cn] = self.model.params().current_mps;
        let ve = s.v * s.yaw.cos() + ce;
        let vn = s.v * s.yaw.sin() + cn;
        let course = ve.atan2(vn).to_degrees().rem_euclid(360.0);
        (ve.hypot(vn) / MPS_PER_KNOT, course)
    }

    /// Latitude and longitude of the last fix (the start before the first).
    fn fix_lat_lon(&self) -> (f64, f64, f64) {
        match self.model.last_fix() {
            Some(f) => {
                let (lat, lon) = self.lat_lon(f.x, f.y);
                (f.t_valid, lat, lon)
            }
            None => {
                let (lat, lon) = self.lat_lon(self.config.start.x_m, self.config.start.y_m);
                (0.0, lat, lon)
            }
        }
    }

    fn gps_reply(&self) -> Reply {
        let (t, lat_deg, lon_deg) = self.fix_lat_lon();
        let (speed_kn, course_deg) = self.over_ground();
        let valid = !self.faults.gps_out(self.time()) && self.model.last_fix().is_some();
        Reply::Gps(GpsReply {
            t,
            valid,
            lat_deg,
            lon_deg,
            speed_kn,
            course_deg,
        })
    }

    fn state_reply(&self) -> Reply {
        let (lat_deg, lon_deg) = self.lat_lon(self.dead_reckoning.x, self.dead_reckoning.y);
        let (speed_kn, _) = self.over_ground();
        let remaining_mission_s = match self.mission_started_s {
            Some(t0) => (self.config.mission_time_s - (self.time() - t0)).max(0.0),
            None => 0.0,
        };
        Reply::State(StateReply {
            actuators: self.model.actuators(),
            mode: self.mode,
            next_waypoint: 0,
            lat_deg,
            lon_deg,
            speed_kn,
            distance_to_next_m: 0.0,
            error: self.safety_error().map(str::to_string),
            altimeter_ft: 0.0,
            park_time_s: 0.0,
            declination_deg: self.config.declination_deg,
            remaining_mission_s,
            true_heading_deg: yaw_to_compass_deg(self.model.state().yaw, 0.0),
            depth_ft: 0.0,
            sim_time_s: self.time(),
        })
    }

    fn power_reply(&self) -> Reply {
        let v = self.model.state().v;
        let watts = HOTEL_W + MOTOR_W_AT_2MPS * (v.abs() / 2.0).powi(3);
        let volts = 24.0 + 4.0 * self.energy_wh / BATTERY_WH;
        Reply::Power(PowerReply {
            percent: 100.0 * self.energy_wh / BATTERY_WH,
            wh_remaining: self.energy_wh,
            watts,
            volts,
            amps: watts / volts,
            minutes_to_empty: 60.0 * self.energy_wh / watts,
            state: 'D',
            leak: self.safety_error() == Some("Sle"),
        })
    }
}

/// What one `$OSD` asks for, read by name or by position.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DataWanted {
    pub compass: bool,
    pub gps: bool,
    pub state: bool,
    pub power: bool,
}

impl DataWanted {
    /// By name: a field `C`, `G`, `S` or `P` anywhere asks for it. By position: a non-empty
    /// field 1 asks for GPS, 2 compass, 3 state, 4 power (Goby's and PeRL's `G,C,S,P` layout).
    pub fn of(fields: &[String], letters: OsdLetters) -> DataWanted {
        match letters {
            OsdLetters::ByName => {
                let has = |l: &str| fields.iter().any(|f| f == l);
                DataWanted {
                    compass: has("C"),
                    gps: has("G"),
                    state: has("S"),
                    power: has("P"),
                }
            }
            OsdLetters::ByPosition => {
                let at = |i: usize| fields.get(i).is_some_and(|f| !f.is_empty());
                DataWanted {
                    gps: at(0),
                    compass: at(1),
                    state: at(2),
                    power: at(3),
                }
            }
        }
    }
}
