//! The records only the live view makes: the operator's 3D scene (`foxglove.SceneUpdate`, field
//! for field) and one status row per vehicle (`circum.VehicleStatus`). They are derived from the
//! logged records, so the log does not carry them; their schemas are generated like every other.
//!
//! | topic | type | schema name |
//! |---|---|---|
//! | `/scene` | [`SceneUpdate`] | `foxglove.SceneUpdate` |
//! | `/status` (one per vehicle, namespaced by the live view) | [`VehicleStatus`] | `circum.VehicleStatus` |

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::record::{MissionState, Pose3, Record, Timestamp, Vector3};

pub const TOPIC_SCENE: &str = "/scene";
pub const TOPIC_STATUS: &str = "/status";

/// Foxglove's `duration`: signed seconds and nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
pub struct FoxgloveDuration {
    pub sec: i32,
    pub nsec: u32,
}

/// `foxglove.Color`, components in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Color {
    pub r: f64,
    pub g: f64,
    pub b: f64,
    pub a: f64,
}

impl Color {
    pub const fn rgba(r: f64, g: f64, b: f64, a: f64) -> Color {
        Color { r, g, b, a }
    }
}

/// `foxglove.Point3`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Point3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `foxglove.KeyValuePair`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct KeyValuePair {
    pub key: String,
    pub value: String,
}

/// `foxglove.ArrowPrimitive`: tail at the pose, pointing along its +x.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ArrowPrimitive {
    pub pose: Pose3,
    pub shaft_length: f64,
    pub shaft_diameter: f64,
    pub head_length: f64,
    pub head_diameter: f64,
    pub color: Color,
}

/// `foxglove.CubePrimitive`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct CubePrimitive {
    pub pose: Pose3,
    pub size: Vector3,
    pub color: Color,
}

/// `foxglove.SpherePrimitive`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SpherePrimitive {
    pub pose: Pose3,
    pub size: Vector3,
    pub color: Color,
}

/// `foxglove.CylinderPrimitive`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct CylinderPrimitive {
    pub pose: Pose3,
    pub size: Vector3,
    pub bottom_scale: f64,
    pub top_scale: f64,
    pub color: Color,
}

/// `foxglove.LineType` values.
pub mod line_type {
    pub const LINE_STRIP: u8 = 0;
    pub const LINE_LOOP: u8 = 1;
    pub const LINE_LIST: u8 = 2;
}

/// `foxglove.LinePrimitive`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct LinePrimitive {
    /// See [`line_type`].
    #[serde(rename = "type")]
    pub kind: u8,
    pub pose: Pose3,
    pub thickness: f64,
    pub scale_invariant: bool,
    pub points: Vec<Point3>,
    pub color: Color,
    /// Per-point colours (empty: `color` for all).
    pub colors: Vec<Color>,
    /// Indices into `points` (empty: all in order).
    pub indices: Vec<u32>,
}

/// `foxglove.TriangleListPrimitive`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TriangleListPrimitive {
    pub pose: Pose3,
    pub points: Vec<Point3>,
    pub color: Color,
    pub colors: Vec<Color>,
    pub indices: Vec<u32>,
}

/// `foxglove.TextPrimitive`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TextPrimitive {
    pub pose: Pose3,
    pub billboard: bool,
    pub font_size: f64,
    pub scale_invariant: bool,
    pub color: Color,
    pub text: String,
}

/// `foxglove.ModelPrimitive` (unused by circum; present because every entity carries the list).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ModelPrimitive {
    pub pose: Pose3,
    pub scale: Vector3,
    pub color: Color,
    pub override_color: bool,
    pub url: String,
    pub media_type: String,
    /// Base64 of the model file when `url` is empty.
    pub data: String,
}

/// `foxglove.SceneEntity`: one thing in the scene, replaced whole by the next with its `id`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SceneEntity {
    pub timestamp: Timestamp,
    pub frame_id: String,
    pub id: String,
    /// Zero: visible until replaced or deleted.
    pub lifetime: FoxgloveDuration,
    pub frame_locked: bool,
    pub metadata: Vec<KeyValuePair>,
    pub arrows: Vec<ArrowPrimitive>,
    pub cubes: Vec<CubePrimitive>,
    pub spheres: Vec<SpherePrimitive>,
    pub cylinders: Vec<CylinderPrimitive>,
    pub lines: Vec<LinePrimitive>,
    pub triangles: Vec<TriangleListPrimitive>,
    pub texts: Vec<TextPrimitive>,
    pub models: Vec<ModelPrimitive>,
}

impl SceneEntity {
    /// An entity with no primitives yet, in `frame_id`, kept until replaced.
    pub fn new(t: f64, frame_id: &str, id: impl Into<String>) -> SceneEntity {
        SceneEntity {
            timestamp: Timestamp::from_secs(t),
            frame_id: frame_id.into(),
            id: id.into(),
            lifetime: FoxgloveDuration::default(),
            frame_locked: false,
            metadata: Vec::new(),
            arrows: Vec::new(),
            cubes: Vec::new(),
            spheres: Vec::new(),
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: Vec::new(),
            texts: Vec::new(),
            models: Vec::new(),
        }
    }
}

/// `foxglove.SceneEntityDeletionType` values.
pub mod deletion_type {
    pub const MATCHING_ID: u8 = 0;
    pub const ALL: u8 = 1;
}

/// `foxglove.SceneEntityDeletion`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SceneEntityDeletion {
    pub timestamp: Timestamp,
    /// See [`deletion_type`].
    #[serde(rename = "type")]
    pub kind: u8,
    pub id: String,
}

/// `foxglove.SceneUpdate`: entities to delete, then entities to add or replace.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct SceneUpdate {
    pub deletions: Vec<SceneEntityDeletion>,
    pub entities: Vec<SceneEntity>,
}

impl Record for SceneUpdate {
    const SCHEMA_NAME: &'static str = "foxglove.SceneUpdate";
    const TOPICS: &'static [&'static str] = &[TOPIC_SCENE];
}

/// A link's state as the operator reads it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum LinkHealth {
    /// Nothing heard yet.
    Unknown,
    Up,
    Down,
    /// Heard before, silent for longer than allowed.
    Silent,
}

/// One vehicle's row for the operator: link, frontseat, mission and control, ages, safety.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct VehicleStatus {
    /// Time of the row (the newest record it is made from), as Foxglove `time`.
    pub timestamp: Timestamp,
    /// The mission's vehicle id.
    pub vehicle: u32,
    /// The frontseat link (vehicle side) or the fleet link (shore side).
    pub link: LinkHealth,
    /// The frontseat's link state in its own words (e.g. `Commanding`), if known.
    pub frontseat_link: Option<String>,
    /// Frontseat mode from `$OSI` (e.g. `ManualOverride`, `Mission`).
    pub frontseat_mode: Option<String>,
    /// Frontseat safety error from `$OSI` (`None` when clear).
    pub frontseat_error: Option<String>,
    /// Battery from `$OPI`, percent.
    pub battery_percent: Option<f64>,
    /// Leak flag from `$OPI`.
    pub leak: Option<bool>,
    /// Mission state, from the vehicle's controller or (shore side) its reports.
    pub mission_state: Option<MissionState>,
    /// Distance error to the standoff circle, m.
    pub rho: Option<f64>,
    /// Heading error, rad.
    pub beta: Option<f64>,
    /// Phase error to the predecessor, rad.
    pub e: Option<f64>,
    /// Seconds since the last fix (mission time).
    pub fix_age_s: Option<f64>,
    /// Seconds since the last peer report (vehicle side) or report from it (shore side).
    pub peer_report_age_s: Option<f64>,
    /// The safety conditions in force now, in the executive's words.
    pub safety: Vec<String>,
    /// Set when the vehicle has not been heard from for longer than allowed.
    pub warning: Option<String>,
}

impl Record for VehicleStatus {
    const SCHEMA_NAME: &'static str = "circum.VehicleStatus";
    const TOPICS: &'static [&'static str] = &[TOPIC_STATUS];
}
