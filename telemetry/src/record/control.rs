//! What the vehicle decides and tells: the controller's state (with its mission state and
//! guard as enums), helm commands, fleet reports, target sets.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::*;

/// A vehicle's mission state (the controller's state machine), as logged.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum MissionState {
    /// Driving straight to the boundary point.
    Transit,
    /// Near the boundary point, waiting for the rest of the cluster.
    Wait,
    /// Circling the cluster.
    Circumnavigate,
    /// Imposed by the safety envelope: holding where the hold started.
    Hold,
    /// Imposed by the executive: no motion commanded; terminal.
    Abort,
}

/// The guard of the control law that shaped a command.
// PascalCase on the wire: logs have carried these names (mission's `Guard` as `{:?}`) since the
// field was added, so old logs still read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
pub enum Guard {
    /// cos(beta) too small: the nominal speed, clamped.
    CosBeta,
    /// Inside the minimum standoff: steering radially away at v_min.
    Standoff,
}

/// The controller's state, once per control period.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ControlState {
    /// Time of the period, s.
    pub t: f64,
    pub state: MissionState,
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
    /// Which guard of the control law shaped the command, if any.
    #[serde(default)]
    pub guard: Option<Guard>,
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
    /// Reporting vehicle's id (the mission's `vehicles[].id`, as the fleet report carries it).
    #[serde(deserialize_with = "vehicle_id")]
    pub id: u32,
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
    /// The sender's cluster (Alg. 1): order indices restart in each, so replay looks the
    /// predecessor up within the follower's. Absent in logs written before it was reported.
    #[serde(default)]
    pub cluster: Option<u32>,
    /// Mission state of the sender.
    pub state: MissionState,
    /// True for a virtual peer simulated in-process.
    #[serde(default)]
    pub simulated: bool,
}

/// A vehicle id, read as a number or as the text of one: logs written before ids were numbers
/// hold `"id": "1"`. Anything else is an error that says what it got.
pub fn vehicle_id<'de, D: serde::Deserializer<'de>>(d: D) -> Result<u32, D::Error> {
    struct Id;
    impl serde::de::Visitor<'_> for Id {
        type Value = u32;
        fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str("a vehicle id: a number in 0..=4294967295, or its text")
        }
        fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<u32, E> {
            u32::try_from(v)
                .map_err(|_| E::invalid_value(serde::de::Unexpected::Unsigned(v), &self))
        }
        fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<u32, E> {
            u32::try_from(v).map_err(|_| E::invalid_value(serde::de::Unexpected::Signed(v), &self))
        }
        fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<u32, E> {
            v.parse()
                .map_err(|_| E::invalid_value(serde::de::Unexpected::Str(v), &self))
        }
    }
    d.deserialize_any(Id)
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

/// Where a target set came from: the one list of them, for the executive, the station and the
/// simulator alike (in the log as the snake_case name).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum TargetOrigin {
    /// The mission's `[[targets]]`.
    Config,
    /// The shore station's feed, as a vehicle took it.
    Feed,
    /// The tracker's cloud.
    Tracker,
    /// The shore station's feed, as the station sent it.
    Station,
    /// The pure simulator's targets (`circum sim`).
    Sim,
}

impl TargetOrigin {
    /// Its name in the log ("config", "feed", ...).
    pub fn name(self) -> &'static str {
        match self {
            TargetOrigin::Config => "config",
            TargetOrigin::Feed => "feed",
            TargetOrigin::Tracker => "tracker",
            TargetOrigin::Station => "station",
            TargetOrigin::Sim => "sim",
        }
    }
}

/// The target set in use from `t` on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TargetSet {
    /// Time of validity, s.
    pub t: f64,
    /// Where it came from.
    pub source: TargetOrigin,
    pub targets: Vec<TargetPoint>,
}

impl TargetSet {
    /// The record of `targets`, in use from `t` on, from `source`.
    pub fn new(
        t: f64,
        source: TargetOrigin,
        targets: impl IntoIterator<Item = TargetPoint>,
    ) -> TargetSet {
        TargetSet {
            t,
            source,
            targets: targets.into_iter().collect(),
        }
    }
}

impl Record for TargetSet {
    const SCHEMA_NAME: &'static str = "circum.TargetSet";
    const TOPICS: &'static [&'static str] = &[TOPIC_TARGETS];
}
