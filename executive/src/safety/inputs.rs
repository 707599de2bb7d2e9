//! What one check looks at: the fix, the heading, the targets, the peers and the frontseat.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The latest position fix.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct FixInput {
    /// Time of validity, seconds.
    pub t: f64,
    /// When it arrived, seconds (staleness counts from here).
    pub received_t: f64,
    pub lat_deg: f64,
    pub lon_deg: f64,
}

/// When a peer was last heard from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct PeerSeen {
    pub id: u32,
    /// Time of its latest report, seconds.
    pub last_report_t: f64,
}

/// The frontseat's state as the link sees it.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct FrontseatStatus {
    pub link_up: bool,
    pub data_fresh: bool,
    pub mode_allows_commands: bool,
    /// The mode's name, for the report (e.g. "Park").
    pub mode: String,
    /// The frontseat's safety error, if it reports one (e.g. "Sle leak").
    pub safety_error: Option<String>,
    /// A power fault `$OPI` reports, in words (e.g. "leak ($OPI leak flag 1)").
    #[serde(default)]
    pub power_fault: Option<String>,
}

/// Everything one check looks at.
#[derive(Debug, Clone, PartialEq)]
pub struct SafetyInputs<'a> {
    /// Now, seconds (same clock as every time below).
    pub now: f64,
    /// Seconds since the mission started.
    pub mission_elapsed_s: f64,
    pub fix: Option<FixInput>,
    /// Time of the latest heading, seconds.
    pub heading_t: Option<f64>,
    /// Our ENU position [e, n], metres.
    pub own_enu: Option<[f64; 2]>,
    /// Target ENU positions [e, n], metres.
    pub targets: &'a [[f64; 2]],
    pub peers: &'a [PeerSeen],
    pub frontseat: FrontseatStatus,
}
