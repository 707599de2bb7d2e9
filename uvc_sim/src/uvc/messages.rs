//! The backseat's requests and the UVC's replies, as plain data.

use drivers::sentence::{AckError, AckStatus, AckType};

use super::UvcMode;
use crate::vehicle::Actuators;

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
