//! What the vehicle senses: frontseat sentences, GNSS fixes (geodetic and ENU), compass
//! headings, and the motion estimate made from them.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::*;

/// A raw frontseat sentence as it crossed the link (`$...*hh`, line ending stripped or kept).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct FrontseatSentence {
    pub direction: Direction,
    pub text: String,
}

impl Record for FrontseatSentence {
    const SCHEMA_NAME: &'static str = "circum.FrontseatSentence";
    const TOPICS: &'static [&'static str] = &[TOPIC_FRONTSEAT_RX, TOPIC_FRONTSEAT_TX];
    fn topic(&self) -> &'static str {
        match self.direction {
            Direction::Rx => TOPIC_FRONTSEAT_RX,
            Direction::Tx => TOPIC_FRONTSEAT_TX,
        }
    }
}

/// `foxglove.PositionCovarianceType` values.
pub mod covariance_type {
    pub const UNKNOWN: u8 = 0;
    pub const APPROXIMATED: u8 = 1;
    pub const DIAGONAL_KNOWN: u8 = 2;
    pub const KNOWN: u8 = 3;
}

/// A GNSS fix, exactly `foxglove.LocationFix` (its required fields).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct LocationFix {
    /// Time of validity of the fix.
    pub timestamp: Timestamp,
    pub frame_id: String,
    /// Degrees, WGS84.
    pub latitude: f64,
    /// Degrees, WGS84.
    pub longitude: f64,
    /// Metres.
    pub altitude: f64,
    /// ENU, m^2, row-major.
    pub position_covariance: [f64; 9],
    /// See [`covariance_type`].
    pub position_covariance_type: u8,
}

impl LocationFix {
    /// A fix with unknown covariance in frame `gps`.
    pub fn new(t: f64, latitude: f64, longitude: f64, altitude: f64) -> LocationFix {
        LocationFix {
            timestamp: Timestamp::from_secs(t),
            frame_id: "gps".into(),
            latitude,
            longitude,
            altitude,
            position_covariance: [0.0; 9],
            position_covariance_type: covariance_type::UNKNOWN,
        }
    }
}

impl Record for LocationFix {
    const SCHEMA_NAME: &'static str = "foxglove.LocationFix";
    const TOPICS: &'static [&'static str] = &[TOPIC_GPS_FIX];
}

/// A fix converted to the mission's local ENU frame (origin stored in the log's metadata).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct EnuFix {
    /// Time of validity of the fix, s.
    pub t: f64,
    /// East, m.
    pub x: f64,
    /// North, m.
    pub y: f64,
    /// Up, m.
    pub z: f64,
    /// Where the fix came from (e.g. "osi", "gprmc", "sim").
    pub source: String,
    /// False if the estimator rejected it as an outlier.
    pub accepted: bool,
}

impl Record for EnuFix {
    const SCHEMA_NAME: &'static str = "circum.EnuFix";
    const TOPICS: &'static [&'static str] = &[TOPIC_GPS_ENU];
}

/// A compass heading, raw and as yaw.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct CompassHeading {
    /// Time of validity, s.
    pub t: f64,
    /// Magnetic heading as reported, degrees clockwise from magnetic north.
    pub compass_deg: f64,
    /// Declination applied, degrees (east positive).
    pub declination_deg: f64,
    /// Yaw, rad counter-clockwise from east, in (-pi, pi].
    pub yaw: f64,
}

impl Record for CompassHeading {
    const SCHEMA_NAME: &'static str = "circum.CompassHeading";
    const TOPICS: &'static [&'static str] = &[TOPIC_COMPASS];
}

/// `foxglove.Vector3`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `foxglove.Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Quaternion {
    /// Rotation by `yaw` rad about +z (up).
    pub fn from_yaw(yaw: f64) -> Quaternion {
        let (s, c) = (0.5 * yaw).sin_cos();
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: s,
            w: c,
        }
    }

    /// The rotation's angle about +z, rad in (-pi, pi] (exact for pure yaw rotations).
    pub fn yaw(&self) -> f64 {
        (2.0 * (self.w * self.z + self.x * self.y))
            .atan2(1.0 - 2.0 * (self.y * self.y + self.z * self.z))
    }
}

/// `foxglove.Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Pose3 {
    pub position: Vector3,
    pub orientation: Quaternion,
}

/// The motion estimate's pose, exactly `foxglove.PoseInFrame`, frame `enu`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct PoseInFrame {
    pub timestamp: Timestamp,
    pub frame_id: String,
    pub pose: Pose3,
}

impl PoseInFrame {
    /// A planar pose in frame `enu`: position (x, y, 0), yaw about up.
    pub fn enu(t: f64, x: f64, y: f64, yaw: f64) -> PoseInFrame {
        PoseInFrame {
            timestamp: Timestamp::from_secs(t),
            frame_id: "enu".into(),
            pose: Pose3 {
                position: Vector3 { x, y, z: 0.0 },
                orientation: Quaternion::from_yaw(yaw),
            },
        }
    }
}

impl Record for PoseInFrame {
    const SCHEMA_NAME: &'static str = "foxglove.PoseInFrame";
    const TOPICS: &'static [&'static str] = &[TOPIC_ESTIMATE_POSE];
}

/// The motion estimate's speed and turn rate (the pose is on `/estimate/pose`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct MotionEstimate {
    /// Time the estimate is for, s.
    pub t: f64,
    /// Speed, m/s.
    pub v: f64,
    /// Turn rate, rad/s (counter-clockwise positive).
    pub omega: f64,
    /// Covariance of (x, y, yaw, v, omega), row-major 25 values, if the estimator has one.
    pub covariance: Option<Vec<f64>>,
    /// Estimated water current [east, north], m/s ([0, 0] when not estimated); the speed over
    /// ground is v along the heading plus this.
    #[serde(default)]
    pub current_mps: [f64; 2],
    /// Estimator kind ("decaying_weights", "kalman").
    pub estimator: String,
    /// The GPS latency fixes are stamped back by (s), when the executive tracks it online
    /// (`[executive.fix_latency_estimate]`); absent when it is configured.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fix_latency_s: Option<f64>,
    /// Fixes the estimator refused so far (its innovation gate, out of order, too old), each
    /// also an `estimator.fix` event.
    #[serde(default)]
    pub fixes_rejected: u64,
}

impl Record for MotionEstimate {
    const SCHEMA_NAME: &'static str = "circum.MotionEstimate";
    const TOPICS: &'static [&'static str] = &[TOPIC_ESTIMATE_MOTION];
}
