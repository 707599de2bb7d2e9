//! Tracking the tagged animal (issue 13): the receiver's raw lines, the detections as the tracker
//! took them, the tracker's estimate (`foxglove.LocationFix`, so the map draws it with its
//! covariance) and its state, the particle cloud (`foxglove.PointCloud`, drawn by the 3D panel)
//! and the simulator's animal truth.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::*;

pub const TOPIC_RECEIVER_RX: &str = "/receiver/rx";
pub const TOPIC_TAG_DETECTIONS: &str = "/tag/detections";
pub const TOPIC_TRACKER_ESTIMATE: &str = "/tracker/estimate";
pub const TOPIC_TRACKER_STATE: &str = "/tracker/state";
pub const TOPIC_TRACKER_PARTICLES: &str = "/tracker/particles";
pub const TOPIC_ANIMAL_TRUTH: &str = "/animal/truth";

/// One line from the acoustic receiver, as it came, and why it was refused (if it was).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ReceiverLine {
    /// Mission time of reception, s.
    pub t: f64,
    pub text: String,
    pub error: Option<String>,
}

impl Record for ReceiverLine {
    const SCHEMA_NAME: &'static str = "circum.ReceiverLine";
    const TOPICS: &'static [&'static str] = &[TOPIC_RECEIVER_RX];
}

/// Where a detection came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum DetectionOrigin {
    /// This vehicle's receiver.
    Own,
    /// A peer's, over the fleet link.
    Peer,
}

/// A detection as given to the tracker: the observer's pose at reception (ENU), the unsigned
/// bearing, the range if measured, and what the tracker did with it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TagDetection {
    /// Mission time of reception, s.
    pub t: f64,
    pub vehicle: u32,
    pub origin: DetectionOrigin,
    pub tag: u32,
    pub observer_x: f64,
    pub observer_y: f64,
    pub observer_yaw: f64,
    /// Unsigned relative bearing, rad in [0, pi].
    pub bearing: f64,
    pub range: Option<f64>,
    /// The tracker's outcome ("initialised", "updated", ...) or why it refused the detection.
    pub outcome: String,
}

impl Record for TagDetection {
    const SCHEMA_NAME: &'static str = "circum.TagDetection";
    const TOPICS: &'static [&'static str] = &[TOPIC_TAG_DETECTIONS];
}

/// The tracker's weighted mean as a `foxglove.LocationFix` (ENU covariance, m^2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(transparent)]
pub struct TrackerEstimate(pub LocationFix);

impl Record for TrackerEstimate {
    const SCHEMA_NAME: &'static str = "foxglove.LocationFix";
    const TOPICS: &'static [&'static str] = &[TOPIC_TRACKER_ESTIMATE];
}

/// The tracker's state in the mission's ENU frame (what replay reads).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TrackerState {
    pub t: f64,
    /// "waiting", "tracking" or "lost".
    pub status: String,
    /// Why lost, in words (empty otherwise).
    pub detail: String,
    pub mean: Option<[f64; 2]>,
    /// Row-major 2x2, m^2.
    pub covariance: Option<[f64; 4]>,
    pub ess: Option<f64>,
    pub particles: usize,
    /// Detections applied so far (own and peers').
    pub applied: u64,
    /// Detections refused so far.
    pub refused: u64,
    /// Where the animal may be, and the circle's widening (issue 25); absent in older logs.
    #[serde(default)]
    pub keep_clear: Option<TrackerKeepClear>,
    /// The bearing consistency check (issue 25); absent in older logs.
    #[serde(default)]
    pub consistency: Option<TrackerConsistency>,
}

/// The disc about the estimate's mean where the animal may be, and what the team does about it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TrackerKeepClear {
    /// The disc's radius (m): `credible_m + reach_m`, capped.
    pub region_m: f64,
    /// The mass of the cloud within `credible_m` (the whole cloud while inconsistent).
    pub mass: f64,
    pub credible_m: f64,
    /// Seconds since the fleet's last detection.
    pub since_detection_s: f64,
    /// How far the animal may have swum since, at the filter's top speed (m).
    pub reach_m: f64,
    /// The radius of the ring that widens the circle (m; 0: not widened).
    pub widen_m: f64,
}

/// The bearings' normalised innovations against the estimate, over the check's window.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TrackerConsistency {
    pub consistent: bool,
    /// Mean NIS over the window (about 1 when consistent).
    pub nis_mean: f64,
    /// Bearings in the window.
    pub window: usize,
    /// A consistent filter's bounds on the mean.
    pub lower: f64,
    pub upper: f64,
    /// The factor on the motion noise (1: none).
    pub inflation: f64,
}

impl Record for TrackerState {
    const SCHEMA_NAME: &'static str = "circum.TrackerState";
    const TOPICS: &'static [&'static str] = &[TOPIC_TRACKER_STATE];
}

/// A field of a packed point (`foxglove.PackedElementField`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct PackedElementField {
    pub name: String,
    pub offset: u32,
    /// `foxglove.NumericType`: 7 is FLOAT32.
    #[serde(rename = "type")]
    pub numeric_type: u8,
}

/// `foxglove.NumericType` FLOAT32.
pub const NUMERIC_FLOAT32: u8 = 7;

/// Points, exactly `foxglove.PointCloud`: `data` is base64 of little-endian packed `fields`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct PointCloud {
    pub timestamp: Timestamp,
    pub frame_id: String,
    pub pose: Pose3,
    pub point_stride: u32,
    pub fields: Vec<PackedElementField>,
    pub data: String,
}

impl PointCloud {
    /// x, y (and z = 0) as FLOAT32, in frame `frame_id` at the identity pose.
    pub fn from_xy(t: f64, frame_id: &str, points: impl IntoIterator<Item = [f64; 2]>) -> Self {
        let mut bytes = Vec::new();
        for [x, y] in points {
            for v in [x as f32, y as f32, 0.0f32] {
                bytes.extend_from_slice(&v.to_le_bytes());
            }
        }
        let field = |name: &str, offset| PackedElementField {
            name: name.into(),
            offset,
            numeric_type: NUMERIC_FLOAT32,
        };
        PointCloud {
            timestamp: Timestamp::from_secs(t),
            frame_id: frame_id.into(),
            pose: Pose3 {
                position: Vector3 {
                    x: 0.0,
                    y: 0.0,
                    z: 0.0,
                },
                orientation: Quaternion::from_yaw(0.0),
            },
            point_stride: 12,
            fields: vec![field("x", 0), field("y", 4), field("z", 8)],
            data: base64(&bytes),
        }
    }

    /// The x, y of every point (None: `data` is not base64 of 12-byte FLOAT32 triples).
    pub fn xy(&self) -> Option<Vec<[f64; 2]>> {
        let bytes = unbase64(&self.data)?;
        if self.point_stride != 12 || bytes.len() % 12 != 0 {
            return None;
        }
        let f = |b: &[u8]| f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]]));
        Some(
            bytes
                .chunks_exact(12)
                .map(|p| [f(&p[0..4]), f(&p[4..8])])
                .collect(),
        )
    }
}

impl Record for PointCloud {
    const SCHEMA_NAME: &'static str = "foxglove.PointCloud";
    const TOPICS: &'static [&'static str] = &[TOPIC_TRACKER_PARTICLES];
}

/// The simulator's tagged animal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct AnimalTruth {
    pub t: f64,
    pub animal: String,
    pub x: f64,
    pub y: f64,
    pub heading: f64,
    pub speed: f64,
}

impl Record for AnimalTruth {
    const SCHEMA_NAME: &'static str = "circum.AnimalTruth";
    const TOPICS: &'static [&'static str] = &[TOPIC_ANIMAL_TRUTH];
}

const B64: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

/// Standard base64 with padding (the JSON encoding of a Foxglove `bytes` field).
pub fn base64(bytes: &[u8]) -> String {
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n = (u32::from(c[0]) << 16)
            | (u32::from(*c.get(1).unwrap_or(&0)) << 8)
            | u32::from(*c.get(2).unwrap_or(&0));
        for (i, shift) in [18, 12, 6, 0].into_iter().enumerate() {
            if i <= c.len() {
                out.push(B64[(n >> shift) as usize & 63] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// The inverse of [`base64`] (None on anything else).
pub fn unbase64(text: &str) -> Option<Vec<u8>> {
    let text = text.trim_end_matches('=');
    let mut out = Vec::with_capacity(text.len() * 3 / 4);
    let mut acc = 0u32;
    let mut bits = 0;
    for ch in text.bytes() {
        let v = B64.iter().position(|&b| b == ch)? as u32;
        acc = ((acc << 6) | v) & 0xff_ffff;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_round_trips_and_matches_the_standard() {
        assert_eq!(base64(b"Man"), "TWFu");
        assert_eq!(base64(b"Ma"), "TWE=");
        assert_eq!(base64(b"M"), "TQ==");
        for n in 0..20u8 {
            let bytes: Vec<u8> = (0..n).map(|i| i.wrapping_mul(37)).collect();
            assert_eq!(unbase64(&base64(&bytes)).unwrap(), bytes);
        }
    }

    #[test]
    fn point_cloud_has_the_foxglove_fields_and_its_points() {
        let cloud = PointCloud::from_xy(3.5, "enu", [[1.0, 2.0], [-3.5, 4.25]]);
        assert_eq!(cloud.xy().unwrap(), vec![[1.0, 2.0], [-3.5, 4.25]]);
        let json = serde_json::to_value(&cloud).unwrap();
        // foxglove.PointCloud's required keys (its published schema, vendored for live/tests/schemas.rs
        // in live/tests/fixtures/foxglove/PointCloud.json, which validates a whole cloud)
        for key in [
            "timestamp",
            "frame_id",
            "pose",
            "point_stride",
            "fields",
            "data",
        ] {
            assert!(json.get(key).is_some(), "{key} missing: {json}");
        }
        assert_eq!(json["fields"][1]["type"], 7);
        let est = TrackerEstimate(LocationFix::new(1.0, 40.0, -74.0, 0.0));
        assert_eq!(
            serde_json::to_value(&est).unwrap()["latitude"],
            serde_json::json!(40.0)
        );
    }
}
