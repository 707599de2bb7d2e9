//! The UVC emulation (pure): what a simulated Iver2 frontseat answers to each backseat request,
//! its modes and override timeouts, its own heading/speed autopilot, its dead-reckoned position,
//! and the faults it shows.
//!
//! Modes as PeRL's remotehelm reads them: `N` and `P` both mean a mission is running (the
//! backseat may command), `S` that none is (never started, ended by `$OMSTOP` or by a lapse under
//! the `stop` profile); commands are refused with error 45 in `S`. Where no public source says
//! what a real UVC does, the vehicle's [`BehaviourProfile`] decides.
//!
//! Requests and replies here are plain data; `inbound` reads requests from the wire (the
//! simulator's own parser), `wire` writes replies.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use drivers::sentence::{AckError, AckStatus, AckType, MPS_PER_KNOT};

use super::config::{ConfigError, VehicleConfig};
use super::faults::FaultSchedule;
use super::profile::{BehaviourProfile, CommandLapse, OsdLetters, RepeatedStart};
use super::vehicle::{Actuators, Pose, TrueState, VehicleModel};
use estimation::geodesy::{Enu, Geodetic, LocalFrame};
use estimation::heading::{compass_to_yaw, wrap_pi, yaw_to_compass};

/// The UVC's mode, as `$OSI` field 2 spells it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum UvcMode {
    /// `P`: a mission is running, parked (a park-for-backseat mission); commands are taken.
    Park,
    /// `N`: a mission is running; commands are taken.
    Normal,
    /// `S`: no mission is running (not started, or ended); commands are refused (error 45).
    Stopped,
    /// `M`: a `$OMP` override is live.
    ManualOverride,
    /// `A`: a `$OMS` override is live (the UVC's autopilot holds heading and speed).
    Servo,
}

impl UvcMode {
    /// The `$OSI` letter.
    pub fn letter(self) -> &'static str {
        match self {
            UvcMode::Park => "P",
            UvcMode::Normal => "N",
            UvcMode::Stopped => "S",
            UvcMode::ManualOverride => "M",
            UvcMode::Servo => "A",
        }
    }
}

/// A backseat request, already parsed.
#[derive(Debug, Clone, PartialEq)]
pub enum Request {
    /// `$OSD`: which data to send, its fields as sent (the profile says how to read them).
    Data { fields: Vec<String> },
    /// `$OMP`: raw fins and motor.
    Primitive {
        actuators: Actuators,
        timeout_s: f64,
    },
    /// `$OMS`: heading (deg), depth (feet before Remote Helm 5, metres from 5), max pitch (deg),
    /// speed (kn).
    Servo {
        heading_deg: f64,
        depth: f64,
        max_pitch_deg: f64,
        speed_kn: f64,
        timeout_s: f64,
    },
    /// `$OMSTART`.
    Start,
    /// `$OMSTOP`.
    Stop,
    /// `$OJW`.
    JumpToWaypoint { waypoint: i64 },
    /// `$OPOS`.
    Position { lat_deg: f64, lon_deg: f64 },
    /// A command of this `$ACK` type whose fields did not read: refused as bad values
    /// (`$OMS` 20, `$OMP` 21, `$OJW` 19, `$OPOS` 18; other types get no answer).
    Unreadable { ack_type: AckType },
}

/// `$C` data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CompassReply {
    /// Magnetic heading, [0, 360).
    pub heading_deg: f64,
    pub pitch_deg: f64,
    pub roll_deg: f64,
    pub temp_c: f64,
    pub depth_ft: f64,
}

/// `$GPRMC` data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpsReply {
    /// Simulation time of the fix (s).
    pub t: f64,
    /// False during a dropout (status V).
    pub valid: bool,
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub speed_kn: f64,
    /// True course over ground, [0, 360).
    pub course_deg: f64,
}

/// `$OSI` data.
#[derive(Debug, Clone, PartialEq)]
pub struct StateReply {
    pub actuators: Actuators,
    pub mode: UvcMode,
    pub next_waypoint: i64,
    /// The UVC's dead-reckoned position (reset to each GPS fix), not the fix itself.
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub speed_kn: f64,
    pub distance_to_next_m: f64,
    /// None, or a safety error such as `Sle`.
    pub error: Option<String>,
    pub altimeter_ft: f64,
    pub park_time_s: f64,
    pub declination_deg: f64,
    /// Mission time left (s): `$OSI` field 13; 0 with no mission running.
    pub remaining_mission_s: f64,
    /// True heading (deg, [0, 360)): `$OSI` field 14, where Goby reads it.
    pub true_heading_deg: f64,
    /// Depth from the surface (ft): `$OSI` field 15, where Goby reads it.
    pub depth_ft: f64,
    /// The simulation clock (s) when the reply was made (simulator only: `$OSI` field 17, which
    /// no real driver reads).
    pub sim_time_s: f64,
}

/// `$OPI` data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PowerReply {
    pub percent: f64,
    pub wh_remaining: f64,
    pub watts: f64,
    pub volts: f64,
    pub amps: f64,
    pub minutes_to_empty: f64,
    /// 'D' discharging.
    pub state: char,
    pub leak: bool,
}

/// `$ACK` data.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AckReply {
    pub ack_type: AckType,
    pub status: AckStatus,
    pub error: AckError,
}

/// One reply to the backseat.
#[derive(Debug, Clone, PartialEq)]
pub enum Reply {
    Compass(CompassReply),
    Gps(GpsReply),
    State(StateReply),
    Power(PowerReply),
    Ack(AckReply),
}

/// The override in force.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Override {
    Primitive(Actuators),
    /// Magnetic heading (deg) and motor byte.
    Servo {
        heading_deg: f64,
        motor: u8,
    },
}

/// Ground truth of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthRow {
    pub state: TrueState,
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub actuators: Actuators,
    /// Speed and turn rate the actuators drive towards.
    pub target_v: f64,
    pub target_omega: f64,
    pub mode: UvcMode,
    pub gps_out: bool,
    pub safety_error: bool,
}

impl TruthRow {
    /// CSV header matching `csv_line`.
    pub const CSV_HEADER: &'static str = "t,x,y,yaw,v,omega,lat_deg,lon_deg,yaw_top,yaw_bottom,pitch_left,pitch_right,motor,target_v,target_omega,mode,gps_out,safety_error\n";

    /// One CSV line (with newline).
    pub fn csv_line(&self) -> String {
        let mut line = String::with_capacity(160);
        self.push_csv_line(&mut line);
        line
    }

    /// Appends [`TruthRow::csv_line`] to `out` (the simulator reuses one buffer).
    pub fn push_csv_line(&self, out: &mut String) {
        use std::fmt::Write;
        let s = &self.state;
        let a = &self.actuators;
        let numbers = [
            (s.t, 3),
            (s.x, 4),
            (s.y, 4),
            (s.yaw, 6),
            (s.v, 5),
            (s.omega, 6),
            (self.lat_deg, 8),
            (self.lon_deg, 8),
        ];
        for (value, decimals) in numbers {
            super::fixed::push_fixed(out, value, decimals);
            out.push(',');
        }
        let _ = write!(
            out,
            "{},{},{},{},{},",
            a.yaw_top, a.yaw_bottom, a.pitch_left, a.pitch_right, a.motor
        );
        super::fixed::push_fixed(out, self.target_v, 5);
        out.push(',');
        super::fixed::push_fixed(out, self.target_omega, 6);
        let _ = writeln!(
            out,
            ",{},{},{}",
            self.mode.letter(),
            u8::from(self.gps_out),
            u8::from(self.safety_error)
        );
    }
}

/// Compass (magnetic, deg, [0, 360)) for an ENU yaw (rad); the estimation crate's convention.
pub fn yaw_to_compass_deg(yaw: f64, declination_deg: f64) -> f64 {
    yaw_to_compass(yaw, declination_deg)
}

/// ENU yaw (rad, wrapped) for a compass heading (magnetic, deg).
pub fn compass_deg_to_yaw(compass_deg: f64, declination_deg: f64) -> f64 {
    compass_to_yaw(compass_deg, declination_deg)
}

/// One simulated Iver2: UVC state machine + vehicle model + faults.
#[derive(Debug, Clone)]
pub struct SimVehicle {
    config: VehicleConfig,
    frame: LocalFrame,
    model: VehicleModel,
    faults: FaultSchedule,
    rng: ChaCha8Rng,
    mode: UvcMode,
    live: Option<(Override, f64)>,
    /// Heading (magnetic deg) and motor held after a lapse with `hold_course`.
    hold: Option<(f64, u8)>,
    stuck_at: Option<u8>,
    /// Battery energy left (Wh).
    energy_wh: f64,
    profile: BehaviourProfile,
    dead_reckoning: DeadReckoning,
    /// Simulation time the running mission started (none: no mission running).
    mission_started_s: Option<f64>,
    /// The depth of the last accepted `$OMS` (m; the simulated vehicle stays at the surface).
    commanded_depth_m: f64,
}

/// The UVC's own position: its speed (from the motor byte, by the vehicle's speed map) along its
/// compass heading, integrated each step; reset to each new GPS fix. It knows no current, so
/// between fixes (a dropout) it drifts from the truth by the current.
#[derive(Debug, Clone, Copy, PartialEq)]
struct DeadReckoning {
    x: f64,
    y: f64,
    /// `t_reported` of the fix it was last reset to.
    fix_reported_s: Option<f64>,
}

/// Metres in one foot (`$OMS` depth before Remote Helm 5).
const METRES_PER_FOOT: f64 = 0.3048;

/// `$OMS` depth in metres: Remote Helm before major version 5 reads it in feet, from 5 on in
/// metres (Goby's `remote_helm_version_major`).
pub fn oms_depth_m(depth: f64, remote_helm_version_major: u32) -> f64 {
    if remote_helm_version_major >= 5 {
        depth
    } else {
        depth * METRES_PER_FOOT
    }
}

/// Battery capacity of the simulated vehicle (Wh).
const BATTERY_WH: f64 = 600.0;
/// Hotel load (W): computers, sensors.
const HOTEL_W: f64 = 12.0;
/// Motor power at 2 m/s (W), scaling with v cubed.
const MOTOR_W_AT_2MPS: f64 = 60.0;

impl SimVehicle {
    /// A vehicle at its configured start at t = 0.
    pub fn new(config: VehicleConfig) -> Result<SimVehicle, ConfigError> {
        config.validate()?;
        let origin = Geodetic::new(config.origin.lat_deg, config.origin.lon_deg, 0.0);
        let frame = LocalFrame::new(origin).map_err(|source| ConfigError::Origin {
            vehicle: config.name.clone(),
            source,
        })?;
        let faults =
            FaultSchedule::new(config.faults.clone()).map_err(|source| ConfigError::Fault {
                vehicle: config.name.clone(),
                source,
            })?;
        let start = Pose {
            x: config.start.x_m,
            y: config.start.y_m,
            yaw: config.start.yaw_deg.to_radians(),
        };
        let model = VehicleModel::new(
            config.model.clone(),
            config.actuator.clone(),
            start,
            0.0,
            config.seed,
        );
        let mission_mode = if config.parked_mission {
            UvcMode::Park
        } else {
            UvcMode::Normal
        };
        let (mode, mission_started_s) = if config.start_in_mission {
            (mission_mode, Some(0.0))
        } else {
            (UvcMode::Stopped, None)
        };
        let profile = config.uvc.profile;
        let dead_reckoning = DeadReckoning {
            x: start.x,
            y: start.y,
            fix_reported_s: None,
        };
        Ok(SimVehicle {
            rng: ChaCha8Rng::seed_from_u64(config.seed.wrapping_add(0x5eed)),
            config,
            frame,
            model,
            faults,
            mode,
            live: None,
            hold: None,
            stuck_at: None,
            energy_wh: BATTERY_WH,
            profile,
            dead_reckoning,
            mission_started_s,
            commanded_depth_m: 0.0,
        })
    }

    /// The behaviour profile this vehicle answers by.
    pub fn profile(&self) -> BehaviourProfile {
        self.profile
    }

    /// The depth of the last accepted `$OMS`, in metres.
    pub fn commanded_depth_m(&self) -> f64 {
        self.commanded_depth_m
    }

    /// The dead-reckoned position the UVC reports (local frame, m).
    pub fn dead_reckoned_xy(&self) -> (f64, f64) {
        (self.dead_reckoning.x, self.dead_reckoning.y)
    }

    /// The mode a running mission reports: `P` for a park-for-backseat mission, else `N`.
    fn mission_mode(&self) -> UvcMode {
        if self.config.parked_mission {
            UvcMode::Park
        } else {
            UvcMode::Normal
        }
    }

    /// (Re)starts the mission: any override dropped, the mission clock from now.
    fn start_mission(&mut self) {
        self.live = None;
        self.hold = None;
        self.mode = self.mission_mode();
        self.mission_started_s = Some(self.time());
    }

    pub fn config(&self) -> &VehicleConfig {
        &self.config
    }

    pub fn name(&self) -> &str {
        &self.config.name
    }

    /// Simulation time now (s).
    pub fn time(&self) -> f64 {
        self.model.state().t
    }

    pub fn mode(&self) -> UvcMode {
        self.mode
    }

    pub fn model(&self) -> &VehicleModel {
        &self.model
    }

    /// Changes the water current (m/s, [east, north]).
    pub fn set_current(&mut self, current_mps: [f64; 2]) {
        self.model.set_current(current_mps);
    }

    /// Whether the link is down now (connection-drop fault).
    pub fn link_down(&self) -> bool {
        self.faults.link_down(self.time())
    }

    fn safety_error(&self) -> Option<&str> {
        self.faults.safety_error(self.time())
    }

    /// The compass now (magnetic deg, [0, 360)), noise and any spike included.
    fn read_compass_deg(&mut self) -> f64 {
        let yaw = self.model.measure_yaw();
        let offset = self.faults.compass_offset_deg(self.time());
        (yaw_to_compass_deg(yaw, self.config.declination_deg) + offset).rem_euclid(360.0)
    }

    /// Fin and motor bytes from the autopilot holding a magnetic heading at a motor byte.
    fn autopilot(&mut self, heading_deg: f64, motor: u8) -> Actuators {
        let measured = compass_deg_to_yaw(self.read_compass_deg(), self.config.declination_deg);
        let wanted = compass_deg_to_yaw(heading_deg, self.config.declination_deg);
        let error = wrap_pi(wanted - measured);
        let ap = &self.config.autopilot;
        let omega = ap.heading_kp_per_s * error - ap.heading_kd * self.model.state().omega;
        let fin = self.config.actuator.fin_for(motor, omega);
        Actuators::with_motor_and_fin(motor, fin)
    }

    /// Advances the simulation one step of `dt` s and returns the ground truth after it.
    pub fn step(&mut self, dt: f64) -> TruthRow {
        let t = self.time();
        // Overrides lapse at their deadline.
        if let Some((_, until)) = self.live {
            // Tolerance: steps summed in floating point land a hair before the deadline.
            if t + 1e-9 >= until {
                self.lapse();
            }
        }
        // A safety rule takes the vehicle from the backseat.
        if self.safety_error().is_some() && self.live.is_some() {
            self.live = None;
            self.hold = None;
            self.mode = self.base_mode();
        }
        let wanted = match (self.live, self.hold) {
            (Some((Override::Primitive(a), _)), _) => a,
            (Some((Override::Servo { heading_deg, motor }, _)), _) => {
                self.autopilot(heading_deg, motor)
            }
            (None, Some((heading_deg, motor))) => self.autopilot(heading_deg, motor),
            (None, None) => Actuators::NEUTRAL,
        };
        let mut applied = wanted;
        match self.faults.stuck_motor(t) {
            Some(byte) => {
                let stuck = *self
                    .stuck_at
                    .get_or_insert(byte.unwrap_or(self.model.actuators().motor));
                applied.motor = stuck;
            }
            None => self.stuck_at = None,
        }
        self.model.set_actuators(applied);
        self.model.set_gps_available(!self.faults.gps_out(t));
        self.model.step(dt);
        self.dead_reckon(dt, applied.motor);
        let state = self.model.state();
        let power = HOTEL_W + MOTOR_W_AT_2MPS * (state.v.abs() / 2.0).powi(3);
        self.energy_wh = (self.energy_wh - power * dt / 3600.0).max(0.0);
        let (lat_deg, lon_deg) = self.lat_lon(state.x, state.y);
        TruthRow {
            state,
            lat_deg,
            lon_deg,
            actuators: applied,
            target_v: self.model.target_speed(),
            target_omega: self.model.target_turn_rate(),
            mode: self.mode,
            gps_out: self.faults.gps_out(state.t),
            safety_error: self.safety_error().is_some(),
        }
    }

    /// One step of the UVC's dead reckoning, then a reset to a fix that came in this step.
    fn dead_reckon(&mut self, dt: f64, motor: u8) {
        let s = self.model.state();
        let speed = self.config.actuator.speed.speed(motor);
        // what its compass says (deviation included), free of the compass's noise
        let yaw = s.yaw - self.config.model.compass_deviation_deg.to_radians();
        let dr = &mut self.dead_reckoning;
        dr.x += speed * yaw.cos() * dt;
        dr.y += speed * yaw.sin() * dt;
        if let Some(fix) = self.model.last_fix() {
            if dr.fix_reported_s != Some(fix.t_reported) {
                *dr = DeadReckoning {
                    x: fix.x,
                    y: fix.y,
                    fix_reported_s: Some(fix.t_reported),
                };
            }
        }
    }

    fn base_mode(&self) -> UvcMode {
        match self.mode {
            UvcMode::ManualOverride | UvcMode::Servo => self.mission_mode(),
            other => other,
        }
    }

    fn lapse(&mut self) {
        let last = self.live.take();
        self.mode = self.base_mode();
        self.hold = match self.profile.command_lapse {
            CommandLapse::Park => None,
            CommandLapse::Stop => {
                self.mode = UvcMode::Stopped;
                self.mission_started_s = None;
                None
            }
            CommandLapse::HoldCourse => {
                let heading = match last {
                    Some((Override::Servo { heading_deg, .. }, _)) => heading_deg,
                    _ => yaw_to_compass_deg(self.model.state().yaw, self.config.declination_deg),
                };
                Some((heading, self.model.actuators().motor))
            }
        };
    }

    fn lat_lon(&self, x: f64, y: f64) -> (f64, f64) {
        let g = self.frame.to_geodetic(&Enu::new(x, y, 0.0));
        (g.lat_deg, g.lon_deg)
    }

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
        let t = self.time();
        let max_timeout = self.config.max_timeout_s;
        let timeout_ok = |s: f64| s.is_finite() && s >= 0.0 && s <= max_timeout;
        match *request {
            Request::Data { ref fields } => {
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
            Request::Primitive {
                actuators,
                timeout_s,
            } => {
                if !timeout_ok(timeout_s) {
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
            Request::Servo {
                heading_deg,
                depth,
                max_pitch_deg,
                speed_kn,
                timeout_s,
            } => {
                let max_kn = self.config.actuator.speed.max_mps / MPS_PER_KNOT;
                // A depth in the wrong unit shows as one past the mission's limit (feet read
                // as metres are 3.28 times deeper): refused as bad values, as any other.
                let depth_m = oms_depth_m(depth, self.config.uvc.remote_helm_version_major);
                let good = (0.0..360.0).contains(&heading_deg)
                    && depth_m.is_finite()
                    && (0.0..=self.config.uvc.max_depth_m).contains(&depth_m)
                    && max_pitch_deg.is_finite()
                    && (0.0..=max_kn + 1e-9).contains(&speed_kn)
                    && timeout_ok(timeout_s);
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
            Request::Start => {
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
            Request::Unreadable { ack_type } => {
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
        }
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

    /// Applies the output faults active now to formatted lines: a wrong checksum on each, random
    /// bytes (never `$`, so the next sentence still frames) before them.
    pub fn corrupt_output(&mut self, lines: &[String]) -> Vec<u8> {
        let t = self.time();
        let mut out = Vec::new();
        let garbage = self.faults.garbage_bytes(t);
        if garbage > 0 && !lines.is_empty() {
            for _ in 0..garbage {
                let b: u8 = self.rng.random();
                out.push(if b == b'$' { b'#' } else { b });
            }
        }
        let bad = self.faults.bad_checksum(t);
        for line in lines {
            if bad {
                out.extend_from_slice(spoil_checksum(line).as_bytes());
            } else {
                out.extend_from_slice(line.as_bytes());
            }
        }
        out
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

/// The same line with its two checksum digits replaced by a different valid hex value.
fn spoil_checksum(line: &str) -> String {
    let Some(star) = line.rfind('*') else {
        return line.to_string();
    };
    let digits = line.get(star + 1..star + 3).unwrap_or("");
    let good = u8::from_str_radix(digits, 16).unwrap_or(0);
    let rest = line.get(star + 3..).unwrap_or("");
    format!("{}*{:02X}{}", &line[..star], good ^ 0x5A, rest)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The truth row as `format!` wrote it before the fast fixed-decimal path.
    fn csv_line_by_format(r: &TruthRow) -> String {
        let (s, a) = (&r.state, &r.actuators);
        format!(
            "{:.3},{:.4},{:.4},{:.6},{:.5},{:.6},{:.8},{:.8},{},{},{},{},{},{:.5},{:.6},{},{},{}\n",
            s.t,
            s.x,
            s.y,
            s.yaw,
            s.v,
            s.omega,
            r.lat_deg,
            r.lon_deg,
            a.yaw_top,
            a.yaw_bottom,
            a.pitch_left,
            a.pitch_right,
            a.motor,
            r.target_v,
            r.target_omega,
            r.mode.letter(),
            u8::from(r.gps_out),
            u8::from(r.safety_error)
        )
    }

    #[test]
    fn truth_rows_read_as_format_wrote_them() {
        let mut v = SimVehicle::new(VehicleConfig {
            start_in_mission: true,
            ..VehicleConfig::default()
        })
        .expect("the default vehicle");
        for _ in 0..3000 {
            let row = v.step(0.05);
            assert_eq!(row.csv_line(), csv_line_by_format(&row));
        }
    }

    fn quiet(start_in_mission: bool) -> VehicleConfig {
        let mut c = VehicleConfig {
            start_in_mission,
            ..VehicleConfig::default()
        };
        c.model.gps_noise_m = 0.0;
        c.model.compass_noise_deg = 0.0;
        c
    }

    fn acks(replies: &[Reply]) -> Vec<AckReply> {
        replies
            .iter()
            .filter_map(|r| match r {
                Reply::Ack(a) => Some(*a),
                _ => None,
            })
            .collect()
    }

    fn omp(motor: u8, fin: u8, timeout_s: f64) -> Request {
        Request::Primitive {
            actuators: Actuators::with_motor_and_fin(motor, fin),
            timeout_s,
        }
    }

    #[test]
    fn stopped_until_started() {
        let mut v = SimVehicle::new(quiet(false)).unwrap();
        assert_eq!(v.mode(), UvcMode::Stopped);
        let a = acks(&v.handle(&omp(189, 128, 5.0)));
        assert_eq!(
            a,
            vec![AckReply {
                ack_type: AckType::Omp,
                status: AckStatus::Error,
                error: AckError::MustBeRunning
            }]
        );
        assert_eq!(acks(&v.handle(&Request::Start))[0].error, AckError::None);
        assert_eq!(v.mode(), UvcMode::Normal);
        assert_eq!(
            acks(&v.handle(&omp(189, 128, 5.0)))[0].error,
            AckError::None
        );
        assert_eq!(v.mode(), UvcMode::ManualOverride);
    }

    fn state_request() -> Request {
        Request::Data {
            fields: vec!["S".to_string()],
        }
    }

    fn state_of(v: &mut SimVehicle) -> StateReply {
        match v.handle(&state_request()).remove(0) {
            Reply::State(s) => s,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn park_is_a_running_mission_and_takes_commands() {
        let mut c = quiet(true);
        c.parked_mission = true;
        let mut v = SimVehicle::new(c).unwrap();
        assert_eq!(v.mode(), UvcMode::Park);
        assert_eq!(
            acks(&v.handle(&omp(189, 128, 2.0)))[0].error,
            AckError::None
        );
        assert_eq!(v.mode(), UvcMode::ManualOverride);
        for _ in 0..60 {
            v.step(0.05);
        }
        // lapsed under the default profile: parked again, the mission still running
        assert_eq!(v.mode(), UvcMode::Park);
        assert_eq!(v.model().actuators(), Actuators::NEUTRAL);
        assert_eq!(acks(&v.handle(&Request::Stop))[0].error, AckError::None);
        assert_eq!(
            acks(&v.handle(&omp(189, 128, 2.0)))[0].error,
            AckError::MustBeRunning
        );
    }

    #[test]
    fn a_lapse_under_the_stop_profile_ends_the_mission() {
        let mut c = quiet(true);
        c.uvc.profile.command_lapse = CommandLapse::Stop;
        let mut v = SimVehicle::new(c).unwrap();
        v.handle(&omp(189, 128, 1.0));
        for _ in 0..30 {
            v.step(0.05);
        }
        assert_eq!(v.mode(), UvcMode::Stopped);
        assert_eq!(v.model().actuators(), Actuators::NEUTRAL);
        assert_eq!(state_of(&mut v).remaining_mission_s, 0.0);
        assert_eq!(
            acks(&v.handle(&omp(189, 128, 2.0)))[0].error,
            AckError::MustBeRunning
        );
    }

    #[test]
    fn a_repeated_start_is_ignored_or_restarts_by_profile() {
        for (repeated, mode_after, remaining_after) in [
            (RepeatedStart::Ignore, UvcMode::ManualOverride, 3590.0),
            (RepeatedStart::Restart, UvcMode::Normal, 3600.0),
        ] {
            let mut c = quiet(true);
            c.uvc.profile.repeated_omstart = repeated;
            let mut v = SimVehicle::new(c).unwrap();
            v.handle(&omp(189, 128, 60.0));
            for _ in 0..200 {
                v.step(0.05);
            }
            assert!((state_of(&mut v).remaining_mission_s - 3590.0).abs() < 1e-6);
            assert_eq!(acks(&v.handle(&Request::Start))[0].error, AckError::None);
            assert_eq!(v.mode(), mode_after, "{repeated:?}");
            let left = state_of(&mut v).remaining_mission_s;
            assert!(
                (left - remaining_after).abs() < 1e-6,
                "{repeated:?}: {left}"
            );
        }
    }

    #[test]
    fn osd_fields_are_read_by_name_or_by_position() {
        let kinds = |replies: &[Reply]| -> Vec<&'static str> {
            replies
                .iter()
                .map(|r| match r {
                    Reply::Compass(_) => "C",
                    Reply::Gps(_) => "G",
                    Reply::State(_) => "S",
                    Reply::Power(_) => "P",
                    Reply::Ack(_) => "ACK",
                })
                .collect()
        };
        let osd = |fields: &[&str]| Request::Data {
            fields: fields.iter().map(|f| f.to_string()).collect(),
        };
        for (letters, single_s, goby) in [
            (
                OsdLetters::ByName,
                vec!["S", "ACK"],
                vec!["C", "G", "S", "P", "ACK"],
            ),
            (
                OsdLetters::ByPosition,
                vec!["G", "ACK"],
                vec!["C", "G", "S", "P", "ACK"],
            ),
        ] {
            let mut c = quiet(true);
            c.uvc.profile.osd_letters = letters;
            let mut v = SimVehicle::new(c).unwrap();
            assert_eq!(kinds(&v.handle(&osd(&["S"]))), single_s, "{letters:?}");
            assert_eq!(
                kinds(&v.handle(&osd(&["G", "C", "S", "P", "", "", ""]))),
                goby,
                "{letters:?}"
            );
        }
        // By position the letter does not matter, its place does; by name the other way.
        let mut c = quiet(true);
        c.uvc.profile.osd_letters = OsdLetters::ByPosition;
        let mut v = SimVehicle::new(c).unwrap();
        assert_eq!(kinds(&v.handle(&osd(&["", "", "C"]))), vec!["S", "ACK"]);
    }

    #[test]
    fn oms_depth_is_read_in_the_remote_helm_versions_unit() {
        // 30 (feet, as a Rev 3 backseat writes 9.1 m) read by Remote Helm 5 as 30 m: past a
        // 20 m limit, refused; read by Remote Helm 3 as feet: 9.144 m, taken.
        for (version, depth, error, depth_m) in [
            (5, 30.0, AckError::BadOms, 0.0),
            (3, 30.0, AckError::None, 9.144),
            (5, 9.0, AckError::None, 9.0),
        ] {
            let mut c = quiet(true);
            c.uvc.remote_helm_version_major = version;
            c.uvc.max_depth_m = 20.0;
            let mut v = SimVehicle::new(c).unwrap();
            let oms = Request::Servo {
                heading_deg: 90.0,
                depth,
                max_pitch_deg: 20.0,
                speed_kn: 2.0,
                timeout_s: 5.0,
            };
            assert_eq!(acks(&v.handle(&oms))[0].error, error, "RH {version}");
            assert!(
                (v.commanded_depth_m() - depth_m).abs() < 1e-9,
                "RH {version}"
            );
        }
    }

    #[test]
    fn the_osi_position_is_dead_reckoned_between_fixes() {
        // A 0.2 m/s current north, the vehicle driven east at the motor's mapped speed; GPS
        // out from 10 s to 40 s. Before the dropout the $OSI position follows the fixes; during
        // it the UVC integrates its own speed and heading and knows no current, so it falls
        // 0.2 m/s behind the truth northwards; the first fix after resets it.
        let mut c = quiet(true);
        c.model.current_mps = [0.0, 0.2];
        c.model.gps_latency_s = 0.0;
        c.start.yaw_deg = 0.0;
        c.faults = vec![super::super::faults::Fault::GpsDropout {
            start_s: 10.0,
            end_s: 40.0,
        }];
        let mut v = SimVehicle::new(c).unwrap();
        let motor = 189;
        let mapped = v.config().actuator.speed.speed(motor);
        assert!(mapped > 0.5, "{mapped}");
        v.handle(&omp(motor, 128, 100.0));
        let gap = |v: &SimVehicle| {
            let s = v.model().state();
            let (x, y) = v.dead_reckoned_xy();
            (s.x - x, s.y - y)
        };
        for _ in 0..(9 * 20) {
            v.step(0.05);
        }
        let (_, dy) = gap(&v);
        assert!(dy.abs() < 0.25, "before the dropout: {dy} m");
        for _ in 0..(30 * 20) {
            v.step(0.05);
        }
        // 29 s without a fix at 0.2 m/s: 5.8 m north of where the UVC thinks it is
        let (dx, dy) = gap(&v);
        assert!((dy - 5.8).abs() < 0.5, "during the dropout: {dy} m");
        // along track the UVC's speed is the map's: off by the model's lag only
        assert!(dx.abs() < 4.0, "{dx}");
        let s = state_of(&mut v);
        let (lat, _) = v.lat_lon(v.dead_reckoned_xy().0, v.dead_reckoned_xy().1);
        assert_eq!(s.lat_deg, lat);
        for _ in 0..(3 * 20) {
            v.step(0.05);
        }
        let (_, dy) = gap(&v);
        assert!(dy.abs() < 0.25, "after the dropout: {dy} m");
    }

    #[test]
    fn bad_values_are_refused_with_their_codes() {
        let mut v = SimVehicle::new(quiet(true)).unwrap();
        assert_eq!(
            acks(&v.handle(&omp(189, 128, 121.0)))[0].error,
            AckError::BadOmp
        );
        let oms = |heading_deg, speed_kn| Request::Servo {
            heading_deg,
            depth: 0.0,
            max_pitch_deg: 20.0,
            speed_kn,
            timeout_s: 5.0,
        };
        assert_eq!(acks(&v.handle(&oms(360.0, 2.0)))[0].error, AckError::BadOms);
        assert_eq!(acks(&v.handle(&oms(-1.0, 2.0)))[0].error, AckError::BadOms);
        assert_eq!(acks(&v.handle(&oms(90.0, 9.0)))[0].error, AckError::BadOms); // 2.0 m/s = 3.9 kn max
        assert_eq!(acks(&v.handle(&oms(90.0, 2.0)))[0].error, AckError::None);
        assert_eq!(v.mode(), UvcMode::Servo);
        let a = acks(&v.handle(&Request::Unreadable {
            ack_type: AckType::Omp,
        }));
        assert_eq!(
            a,
            vec![AckReply {
                ack_type: AckType::Omp,
                status: AckStatus::Error,
                error: AckError::BadOmp
            }]
        );
    }

    #[test]
    fn override_lapses_then_parks() {
        let mut v = SimVehicle::new(quiet(true)).unwrap();
        v.handle(&omp(189, 128, 4.0));
        for _ in 0..79 {
            v.step(0.05);
        }
        assert_eq!(v.mode(), UvcMode::ManualOverride);
        assert_eq!(v.model().actuators().motor, 189);
        for _ in 0..2 {
            v.step(0.05);
        }
        assert_eq!(v.mode(), UvcMode::Normal);
        assert_eq!(v.model().actuators(), Actuators::NEUTRAL);
    }

    #[test]
    fn override_lapses_then_holds_course() {
        let mut c = quiet(true);
        c.uvc.profile.command_lapse = CommandLapse::HoldCourse;
        let mut v = SimVehicle::new(c).unwrap();
        v.handle(&omp(189, 128, 2.0));
        for _ in 0..400 {
            v.step(0.05);
        }
        assert_eq!(v.mode(), UvcMode::Normal);
        assert_eq!(v.model().actuators().motor, 189);
        // Started facing north (yaw 90 deg) with straight fins: still north.
        assert!((v.model().state().yaw - std::f64::consts::FRAC_PI_2).abs() < 0.01);
    }

    #[test]
    fn servo_turns_to_the_heading() {
        let mut v = SimVehicle::new(quiet(true)).unwrap();
        // Facing north (compass 0); ask for east (compass 90) at 2 kn.
        let oms = Request::Servo {
            heading_deg: 90.0,
            depth: 0.0,
            max_pitch_deg: 20.0,
            speed_kn: 2.0,
            timeout_s: 100.0,
        };
        v.handle(&oms);
        for _ in 0..(80 * 20) {
            v.step(0.05);
        }
        let heading = yaw_to_compass_deg(v.model().state().yaw, 0.0);
        assert!((heading - 90.0).abs() < 2.0, "{heading}");
    }

    #[test]
    fn safety_error_refuses_and_shows_in_state() {
        let mut c = quiet(true);
        c.faults = vec![super::super::faults::Fault::SafetyError {
            start_s: 1.0,
            end_s: 2.0,
            code: "Sle".into(),
        }];
        let mut v = SimVehicle::new(c).unwrap();
        v.handle(&omp(189, 128, 10.0));
        for _ in 0..21 {
            v.step(0.05);
        }
        assert_eq!(
            acks(&v.handle(&omp(189, 128, 5.0)))[0].error,
            AckError::SafetyRule
        );
        assert_eq!(v.model().actuators(), Actuators::NEUTRAL);
        let data = v.handle(&state_request());
        match &data[0] {
            Reply::State(s) => assert_eq!(s.error.as_deref(), Some("Sle")),
            other => panic!("{other:?}"),
        }
        for _ in 0..20 {
            v.step(0.05);
        }
        assert_eq!(
            acks(&v.handle(&omp(189, 128, 5.0)))[0].error,
            AckError::None
        );
    }

    #[test]
    fn headings_convert_both_ways() {
        assert!((yaw_to_compass_deg(std::f64::consts::FRAC_PI_2, 0.0) - 0.0).abs() < 1e-9);
        assert!((yaw_to_compass_deg(0.0, 0.0) - 90.0).abs() < 1e-9);
        // declination 10 E: true 100 reads magnetic 90
        assert!((yaw_to_compass_deg((-10.0f64).to_radians(), 10.0) - 90.0).abs() < 1e-9);
        assert!((compass_deg_to_yaw(90.0, 10.0) - (-10.0f64).to_radians()).abs() < 1e-12);
    }

    #[test]
    fn state_reports_lat_lon_of_the_fix() {
        // At 40 N one degree of latitude is 111_035 m (WGS84): drift north 0.1 m/s for 10 s.
        let mut c = quiet(true);
        c.origin = super::super::config::Origin {
            lat_deg: 40.0,
            lon_deg: -74.0,
        };
        c.model.current_mps = [0.0, 0.1];
        c.model.gps_latency_s = 0.0;
        let mut v = SimVehicle::new(c).unwrap();
        for _ in 0..200 {
            v.step(0.05);
        }
        let data = v.handle(&state_request());
        match &data[0] {
            Reply::State(s) => {
                // at rest the dead reckoning does not move: the fix it was reset to
                assert!(
                    (s.lat_deg - (40.0 + 1.0 / 111_035.0)).abs() < 1e-8,
                    "{}",
                    s.lat_deg
                );
                assert!((s.lon_deg + 74.0).abs() < 1e-9);
                assert!((s.speed_kn - 0.1 / MPS_PER_KNOT).abs() < 1e-9);
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn spoiled_checksum_differs() {
        assert_eq!(spoil_checksum("$ACK,8,0,0*5D\r\n"), "$ACK,8,0,0*07\r\n");
    }
}
