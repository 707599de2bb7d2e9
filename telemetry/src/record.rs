//! The one vocabulary of typed records the executive and the simulator log, one MCAP topic each.
//!
//! The types are plain (f64, String, string enums) so they depend on no other part's types: the
//! executive converts into them. Three follow Foxglove's well-known schemas field for field
//! (`foxglove.LocationFix`, `foxglove.PoseInFrame`, `foxglove.Log`) so Foxglove draws them as they
//! are. Every JSON schema is generated from the Rust type (schemars), never copied.
//!
//! Times: `t` fields are mission time in f64 seconds (the record's own time of validity);
//! Foxglove `timestamp` fields carry the same time as `{sec, nsec}`.
//!
//! | topic | type | schema name |
//! |---|---|---|
//! | `/frontseat/rx`, `/frontseat/tx` | [`FrontseatSentence`] | `circum.FrontseatSentence` |
//! | `/gps/fix` | [`LocationFix`] | `foxglove.LocationFix` |
//! | `/gps/enu` | [`EnuFix`] | `circum.EnuFix` |
//! | `/compass` | [`CompassHeading`] | `circum.CompassHeading` |
//! | `/estimate/pose` | [`PoseInFrame`] (frame `enu`) | `foxglove.PoseInFrame` |
//! | `/estimate/motion` | [`MotionEstimate`] | `circum.MotionEstimate` |
//! | `/control` | [`ControlState`] | `circum.ControlState` |
//! | `/command` | [`Command`] | `circum.Command` |
//! | `/fleet/tx`, `/fleet/rx` | [`PeerReport`] | `circum.PeerReport` |
//! | `/targets` | [`TargetSet`] | `circum.TargetSet` |
//! | `/link/state` | [`LinkState`] | `circum.LinkState` |
//! | `/link/counters` | [`LinkCounters`] | `circum.LinkCounters` |
//! | `/events` | [`LogEvent`] | `foxglove.Log` |
//! | `/truth` | [`Truth`] | `circum.Truth` |

use std::collections::BTreeMap;

use schemars::JsonSchema;
use serde::{de::DeserializeOwned, Deserialize, Serialize};

/// A typed record that has a topic, a schema name and a JSON schema, so one generic writer logs all.
pub trait Record: Serialize + DeserializeOwned + JsonSchema {
    /// Schema name written in the MCAP schema record (Foxglove's name where one fits).
    const SCHEMA_NAME: &'static str;
    /// Every topic this type can be logged on (one, or two for an rx/tx pair).
    const TOPICS: &'static [&'static str];

    /// The topic this record goes on (depends on the direction for rx/tx pairs).
    fn topic(&self) -> &'static str {
        Self::TOPICS[0]
    }

    /// The JSON schema of this record, titled with its schema name, subschemas inlined.
    fn schema_json() -> serde_json::Value {
        json_schema_for::<Self>(Self::SCHEMA_NAME)
    }
}

/// JSON schema (draft 07, all subschemas inlined so simple viewers need no `$ref`) titled `title`.
pub fn json_schema_for<T: JsonSchema + ?Sized>(title: &str) -> serde_json::Value {
    let mut schema = schemars::generate::SchemaSettings::draft07()
        .with(|s| s.inline_subschemas = true)
        .into_generator()
        .into_root_schema_for::<T>();
    schema.insert("title".into(), serde_json::Value::String(title.into()));
    schema.to_value()
}

pub const TOPIC_FRONTSEAT_RX: &str = "/frontseat/rx";
pub const TOPIC_FRONTSEAT_TX: &str = "/frontseat/tx";
pub const TOPIC_GPS_FIX: &str = "/gps/fix";
pub const TOPIC_GPS_ENU: &str = "/gps/enu";
pub const TOPIC_COMPASS: &str = "/compass";
pub const TOPIC_ESTIMATE_POSE: &str = "/estimate/pose";
pub const TOPIC_ESTIMATE_MOTION: &str = "/estimate/motion";
pub const TOPIC_CONTROL: &str = "/control";
pub const TOPIC_COMMAND: &str = "/command";
pub const TOPIC_FLEET_TX: &str = "/fleet/tx";
pub const TOPIC_FLEET_RX: &str = "/fleet/rx";
pub const TOPIC_TARGETS: &str = "/targets";
pub const TOPIC_LINK_STATE: &str = "/link/state";
pub const TOPIC_LINK_COUNTERS: &str = "/link/counters";
pub const TOPIC_EVENTS: &str = "/events";
pub const TOPIC_TRUTH: &str = "/truth";

/// Foxglove's `time`: whole seconds and nanoseconds.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default, Serialize, Deserialize, JsonSchema,
)]
pub struct Timestamp {
    pub sec: u32,
    pub nsec: u32,
}

impl Timestamp {
    /// From f64 seconds; negative or NaN gives 0, beyond u32 seconds saturates.
    pub fn from_secs(t: f64) -> Timestamp {
        let ns = secs_to_ns(t);
        let sec = (ns / 1_000_000_000).min(u64::from(u32::MAX)) as u32;
        Timestamp {
            sec,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }

    pub fn as_secs(&self) -> f64 {
        f64::from(self.sec) + f64::from(self.nsec) * 1e-9
    }
}

/// f64 seconds to u64 nanoseconds, rounded; negative or NaN gives 0, too large saturates.
pub fn secs_to_ns(t: f64) -> u64 {
    if t.is_nan() || t <= 0.0 {
        0
    } else {
        // `as` saturates for floats beyond u64.
        (t * 1e9).round() as u64
    }
}

/// u64 nanoseconds to f64 seconds.
pub fn ns_to_secs(ns: u64) -> f64 {
    (ns / 1_000_000_000) as f64 + (ns % 1_000_000_000) as f64 * 1e-9
}

/// Which way a message went.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    /// Received by this vehicle.
    Rx,
    /// Sent by this vehicle.
    Tx,
}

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
}

impl Record for MotionEstimate {
    const SCHEMA_NAME: &'static str = "circum.MotionEstimate";
    const TOPICS: &'static [&'static str] = &[TOPIC_ESTIMATE_MOTION];
}

/// The controller's state, once per control period.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ControlState {
    /// Time of the period, s.
    pub t: f64,
    /// Mission state ("transit", "wait", "circumnavigate", "hold", "abort", ...).
    pub state: String,
    /// Index of the target being circled, if any.
    pub target_index: Option<u32>,
    /// Distance error to the standoff circle, m.
    pub rho: Option<f64>,
    /// Heading error, rad.
    pub beta: Option<f64>,
    /// Phase: bearing about the cluster centroid, rad (paper eq. 10).
    pub gamma: Option<f64>,
    /// Phase error to the predecessor in the order, rad (none without one).
    pub e: Option<f64>,
    /// The successor's phase error as seen here, rad (none without one).
    #[serde(default)]
    pub e_next: Option<f64>,
    /// Index of the cluster this vehicle is assigned to.
    #[serde(default)]
    pub cluster: Option<u32>,
    /// Which guard of the control law is active, if any (e.g. a clamp), in words.
    #[serde(default)]
    pub guard: Option<String>,
    /// Speed asked for, m/s.
    pub v: f64,
    /// Turn rate asked for, rad/s.
    pub omega: f64,
    /// This vehicle's place in the order around the target, if assigned.
    pub order_index: Option<u32>,
    /// Time the period's computation took, microseconds.
    pub compute_us: f64,
}

impl Record for ControlState {
    const SCHEMA_NAME: &'static str = "circum.ControlState";
    const TOPICS: &'static [&'static str] = &[TOPIC_CONTROL];
}

/// What kind of helm command was sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum CommandKind {
    /// `$OMP` actuator bytes.
    Omp,
    /// `$OMS` heading and speed.
    Oms,
    /// Commanding stopped (the frontseat's own mission takes over).
    Stop,
}

/// Actuator bytes of `$OMP` (and of the simulator's actuators).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct ActuatorBytes {
    pub yaw_top: u8,
    pub yaw_bottom: u8,
    pub pitch_left: u8,
    pub pitch_right: u8,
    pub motor: u8,
}

/// The values of an `$OMS` command.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct OmsValues {
    pub heading_deg: f64,
    pub depth_ft: f64,
    pub max_pitch_deg: f64,
    pub speed_kn: f64,
}

/// A helm command sent to the frontseat, with the (v, omega) it was made from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Command {
    /// Time sent, s.
    pub t: f64,
    pub kind: CommandKind,
    /// Speed asked for, m/s.
    pub v: f64,
    /// Turn rate asked for, rad/s.
    pub omega: f64,
    /// Set for `omp`.
    pub omp: Option<ActuatorBytes>,
    /// Set for `oms`.
    pub oms: Option<OmsValues>,
    /// The command's timeout, s.
    pub timeout_s: Option<f64>,
}

impl Record for Command {
    const SCHEMA_NAME: &'static str = "circum.Command";
    const TOPICS: &'static [&'static str] = &[TOPIC_COMMAND];
}

/// A vehicle's report over the fleet link, as sent or as received.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct PeerReport {
    pub direction: Direction,
    /// Reporting vehicle's id.
    pub id: String,
    /// Time of the report (the sender's), s.
    pub t: f64,
    /// ENU east, m.
    pub x: f64,
    /// ENU north, m.
    pub y: f64,
    /// Yaw, rad.
    pub yaw: f64,
    pub v: f64,
    pub omega: f64,
    pub order_index: Option<u32>,
    /// Mission state of the sender.
    pub state: String,
    /// True for a virtual peer simulated in-process.
    #[serde(default)]
    pub simulated: bool,
}

impl Record for PeerReport {
    const SCHEMA_NAME: &'static str = "circum.PeerReport";
    const TOPICS: &'static [&'static str] = &[TOPIC_FLEET_RX, TOPIC_FLEET_TX];
    fn topic(&self) -> &'static str {
        match self.direction {
            Direction::Rx => TOPIC_FLEET_RX,
            Direction::Tx => TOPIC_FLEET_TX,
        }
    }
}

/// One target point (paper eq. 27 kinematics), ENU.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TargetPoint {
    pub x: f64,
    pub y: f64,
    pub theta: f64,
    pub v: f64,
    pub omega: f64,
}

/// The target set in use from `t` on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TargetSet {
    /// Time of validity, s.
    pub t: f64,
    /// Where it came from ("config", "feed", ...).
    pub source: String,
    pub targets: Vec<TargetPoint>,
}

impl TargetSet {
    /// The record of `targets`, in use from `t` on, from `source`.
    pub fn new(t: f64, source: &str, targets: impl IntoIterator<Item = TargetPoint>) -> TargetSet {
        TargetSet {
            t,
            source: source.into(),
            targets: targets.into_iter().collect(),
        }
    }
}

impl Record for TargetSet {
    const SCHEMA_NAME: &'static str = "circum.TargetSet";
    const TOPICS: &'static [&'static str] = &[TOPIC_TARGETS];
}

/// A link changed state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct LinkState {
    /// Which link ("frontseat", "fleet", "targets").
    pub link: String,
    /// New state.
    pub state: String,
    /// Previous state, if any.
    pub previous: Option<String>,
    /// Why, in words.
    pub detail: String,
}

impl Record for LinkState {
    const SCHEMA_NAME: &'static str = "circum.LinkState";
    const TOPICS: &'static [&'static str] = &[TOPIC_LINK_STATE];
}

/// A link's running counters (accepted, forged, replayed, malformed ...).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct LinkCounters {
    pub link: String,
    pub counts: BTreeMap<String, u64>,
}

impl Record for LinkCounters {
    const SCHEMA_NAME: &'static str = "circum.LinkCounters";
    const TOPICS: &'static [&'static str] = &[TOPIC_LINK_COUNTERS];
}

/// `foxglove.LogLevel` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
#[repr(u8)]
pub enum LogLevel {
    Debug = 1,
    Info = 2,
    Warning = 3,
    Error = 4,
    Fatal = 5,
}

/// A safety event or fault, exactly `foxglove.Log`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct LogEvent {
    pub timestamp: Timestamp,
    /// `foxglove.LogLevel`: 1 debug, 2 info, 3 warning, 4 error, 5 fatal.
    pub level: u8,
    pub message: String,
    /// Which part raised it ("safety", "frontseat", ...).
    pub name: String,
    pub file: String,
    pub line: u32,
}

impl LogEvent {
    /// An event at `t` from part `name`, with the source location of the caller.
    #[track_caller]
    pub fn new(t: f64, level: LogLevel, name: &str, message: impl Into<String>) -> LogEvent {
        let at = std::panic::Location::caller();
        LogEvent {
            timestamp: Timestamp::from_secs(t),
            level: level as u8,
            message: message.into(),
            name: name.into(),
            file: at.file().into(),
            line: at.line(),
        }
    }
}

impl Record for LogEvent {
    const SCHEMA_NAME: &'static str = "foxglove.Log";
    const TOPICS: &'static [&'static str] = &[TOPIC_EVENTS];
}

/// The simulator's ground truth for one vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Truth {
    pub t: f64,
    pub vehicle: String,
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
    pub v: f64,
    pub omega: f64,
    /// Actuator bytes in effect, if the simulator models them.
    pub actuators: Option<ActuatorBytes>,
}

impl Record for Truth {
    const SCHEMA_NAME: &'static str = "circum.Truth";
    const TOPICS: &'static [&'static str] = &[TOPIC_TRUTH];
}

/// Any one record, decoded by its topic.
#[derive(Debug, Clone, PartialEq)]
pub enum Telemetry {
    FrontseatSentence(FrontseatSentence),
    LocationFix(LocationFix),
    EnuFix(EnuFix),
    CompassHeading(CompassHeading),
    PoseInFrame(PoseInFrame),
    MotionEstimate(MotionEstimate),
    ControlState(ControlState),
    Command(Command),
    PeerReport(PeerReport),
    TargetSet(TargetSet),
    LinkState(LinkState),
    LinkCounters(LinkCounters),
    LogEvent(LogEvent),
    Truth(Truth),
}

/// Why a message could not be decoded into a [`Telemetry`] record.
#[derive(Debug, thiserror::Error)]
pub enum DecodeError {
    #[error("topic {topic:?} is not one of circum's telemetry topics")]
    UnknownTopic { topic: String },
    #[error("message on {topic} is not a valid {schema}: {source}")]
    Json {
        topic: String,
        schema: &'static str,
        source: serde_json::Error,
    },
}

fn decode_as<R: Record>(topic: &str, json: &[u8]) -> Result<R, DecodeError> {
    serde_json::from_slice(json).map_err(|source| DecodeError::Json {
        topic: topic.into(),
        schema: R::SCHEMA_NAME,
        source,
    })
}

impl Telemetry {
    /// Decode a JSON message by the topic it was logged on.
    pub fn decode(topic: &str, json: &[u8]) -> Result<Telemetry, DecodeError> {
        use Telemetry as T;
        Ok(match topic {
            TOPIC_FRONTSEAT_RX | TOPIC_FRONTSEAT_TX => {
                T::FrontseatSentence(decode_as(topic, json)?)
            }
            TOPIC_GPS_FIX => T::LocationFix(decode_as(topic, json)?),
            TOPIC_GPS_ENU => T::EnuFix(decode_as(topic, json)?),
            TOPIC_COMPASS => T::CompassHeading(decode_as(topic, json)?),
            TOPIC_ESTIMATE_POSE => T::PoseInFrame(decode_as(topic, json)?),
            TOPIC_ESTIMATE_MOTION => T::MotionEstimate(decode_as(topic, json)?),
            TOPIC_CONTROL => T::ControlState(decode_as(topic, json)?),
            TOPIC_COMMAND => T::Command(decode_as(topic, json)?),
            TOPIC_FLEET_RX | TOPIC_FLEET_TX => T::PeerReport(decode_as(topic, json)?),
            TOPIC_TARGETS => T::TargetSet(decode_as(topic, json)?),
            TOPIC_LINK_STATE => T::LinkState(decode_as(topic, json)?),
            TOPIC_LINK_COUNTERS => T::LinkCounters(decode_as(topic, json)?),
            TOPIC_EVENTS => T::LogEvent(decode_as(topic, json)?),
            TOPIC_TRUTH => T::Truth(decode_as(topic, json)?),
            _ => {
                return Err(DecodeError::UnknownTopic {
                    topic: topic.into(),
                })
            }
        })
    }

    /// The topic this record is logged on.
    pub fn topic(&self) -> &'static str {
        match self {
            Telemetry::FrontseatSentence(r) => r.topic(),
            Telemetry::LocationFix(r) => r.topic(),
            Telemetry::EnuFix(r) => r.topic(),
            Telemetry::CompassHeading(r) => r.topic(),
            Telemetry::PoseInFrame(r) => r.topic(),
            Telemetry::MotionEstimate(r) => r.topic(),
            Telemetry::ControlState(r) => r.topic(),
            Telemetry::Command(r) => r.topic(),
            Telemetry::PeerReport(r) => r.topic(),
            Telemetry::TargetSet(r) => r.topic(),
            Telemetry::LinkState(r) => r.topic(),
            Telemetry::LinkCounters(r) => r.topic(),
            Telemetry::LogEvent(r) => r.topic(),
            Telemetry::Truth(r) => r.topic(),
        }
    }
}

/// (topic, schema name) of every record type, for documentation and checks.
pub fn topic_table() -> Vec<(&'static str, &'static str)> {
    fn rows<R: Record>(out: &mut Vec<(&'static str, &'static str)>) {
        out.extend(R::TOPICS.iter().map(|t| (*t, R::SCHEMA_NAME)));
    }
    let mut out = Vec::new();
    rows::<FrontseatSentence>(&mut out);
    rows::<LocationFix>(&mut out);
    rows::<EnuFix>(&mut out);
    rows::<CompassHeading>(&mut out);
    rows::<PoseInFrame>(&mut out);
    rows::<MotionEstimate>(&mut out);
    rows::<ControlState>(&mut out);
    rows::<Command>(&mut out);
    rows::<PeerReport>(&mut out);
    rows::<TargetSet>(&mut out);
    rows::<LinkState>(&mut out);
    rows::<LinkCounters>(&mut out);
    rows::<LogEvent>(&mut out);
    rows::<Truth>(&mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timestamp_splits_seconds() {
        let ts = Timestamp::from_secs(12.25);
        assert_eq!(
            ts,
            Timestamp {
                sec: 12,
                nsec: 250_000_000
            }
        );
        assert_eq!(Timestamp::from_secs(-3.0), Timestamp::default());
        assert_eq!(secs_to_ns(1.5), 1_500_000_000);
        assert_eq!(ns_to_secs(2_500_000_000), 2.5);
    }

    #[test]
    fn quaternion_yaw_round_trips() {
        for yaw in [-3.0, -1.0, 0.0, 0.5, 3.1] {
            let q = Quaternion::from_yaw(yaw);
            assert!((q.yaw() - yaw).abs() < 1e-12, "{yaw} -> {}", q.yaw());
            assert!((q.z * q.z + q.w * q.w - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn topics_are_unique() {
        let table = topic_table();
        let mut topics: Vec<_> = table.iter().map(|(t, _)| *t).collect();
        topics.sort();
        topics.dedup();
        assert_eq!(topics.len(), table.len());
    }
}
