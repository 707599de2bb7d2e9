//! The one vocabulary of typed records the executive and the simulator log, one MCAP topic each.
//!
//! The types are plain (f64, String, serde enums) so they depend on no other part's types: the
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
//! | `/conditions` | [`Condition`] | `circum.Condition` |
//! | `/frontseat/status` | [`FrontseatState`] | `circum.FrontseatState` |
//! | `/truth` | [`Truth`] | `circum.Truth` |
//! | `/receiver/rx` | [`ReceiverLine`] | `circum.ReceiverLine` |
//! | `/tag/detections` | [`TagDetection`] | `circum.TagDetection` |
//! | `/tracker/estimate` | [`TrackerEstimate`] | `foxglove.LocationFix` |
//! | `/tracker/state` | [`TrackerState`] | `circum.TrackerState` |
//! | `/tracker/particles` | [`PointCloud`] (frame `enu`) | `foxglove.PointCloud` |
//! | `/animal/truth` | [`AnimalTruth`] | `circum.AnimalTruth` |

use schemars::JsonSchema;
use serde::{de::DeserializeOwned, Deserialize, Serialize};

mod any;
mod control;
mod sensing;
mod system;
mod tracking;

pub use any::*;
pub use control::*;
pub use sensing::*;
pub use system::*;
pub use tracking::*;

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
pub const TOPIC_CONDITIONS: &str = "/conditions";
pub const TOPIC_FRONTSEAT_STATUS: &str = "/frontseat/status";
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
