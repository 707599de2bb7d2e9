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

mod answer;
mod corrupt;
mod messages;

pub use answer::DataWanted;
pub use messages::{AckReply, CompassReply, GpsReply, PowerReply, Reply, Request, StateReply};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::config::{ConfigError, VehicleConfig};
use super::faults::FaultSchedule;
use super::profile::{BehaviourProfile, CommandLapse};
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::profile::{OsdLetters, RepeatedStart};
    use drivers::sentence::{AckError, AckStatus, AckType, MPS_PER_KNOT};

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
}
