//! The errors of a bad `[executive]` table, each naming its key.

use std::net::SocketAddr;

use message_text::Num;

/// A bad `[executive]` table; each names the key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExecutiveConfigError {
    #[error("the mission file has no [executive] table")]
    Missing,
    #[error("executive: {0}")]
    Parse(String),
    #[error("vehicle {id} is not in [[vehicles]] (known: {known:?})")]
    UnknownVehicle { id: u32, known: Vec<u32> },
    #[error("executive.fleet.{key} = {}: must be {expected}", Num(*.value))]
    FleetValue {
        key: &'static str,
        value: f64,
        expected: &'static str,
    },
    #[error("executive.vehicles: vehicle {id} has no frontseat (a real vehicle needs one)")]
    NoFrontseat { id: u32 },
    #[error("executive.vehicles: vehicle {id} is listed twice")]
    Duplicate { id: u32 },
    #[error("executive.vehicles: id {id} is not a mission vehicle (known: {known:?})")]
    NotInMission { id: u32, known: Vec<u32> },
    #[error("executive.{key} = {} must be {expected}", Num(*.value))]
    BadValue {
        key: &'static str,
        value: f64,
        expected: &'static str,
    },
    #[error("executive.vehicles: vehicle {id} has a target_feed_address but there is no [executive.target_feed] (its key and max age)")]
    FeedAddressWithoutFeed { id: u32 },
    #[error("executive.fleet is set but vehicle {id} has no fleet_address")]
    NoFleetAddress { id: u32 },
    #[error("executive.origin must be set when {real} real vehicles share the mission: every vehicle needs the same ENU frame")]
    FleetNeedsOrigin { real: usize },
    #[error("executive.fix_latency_s = {} and executive.estimator.fix_latency_s = {} are both set: the fix's latency would be subtracted twice; set only one", Num(*.executive), Num(*.estimator))]
    LatencyTwice { executive: f64, estimator: f64 },
    #[error("{key} = {} s is over safety.max_fix_latency_s = {} s: every fix would arrive too late to use; lower the latency or raise the budget", Num(*.latency_s), Num(*.budget_s))]
    LatencyOverBudget {
        key: &'static str,
        latency_s: f64,
        budget_s: f64,
    },
    #[error("executive.fix_latency_estimate.max_latency_s = {} s is over safety.max_fix_latency_s = {} s: an estimate that far back would leave no fix fresh; search no further than the budget", Num(*.max_latency_s), Num(*.budget_s))]
    LatencySearchOverBudget { max_latency_s: f64, budget_s: f64 },
    #[error("executive.{0}")]
    Calibration(String),
    #[error("executive.fix_latency_estimate: {0}")]
    FixLatencyEstimate(String),
    #[error("executive.safety: {0}")]
    Safety(String),
    #[error("executive.estimator: {0}")]
    Estimator(String),
    #[error("executive.actuator: {0}")]
    Actuator(String),
    #[error("executive.vehicles: vehicle {id}: {source}")]
    Frontseat {
        id: u32,
        source: drivers::frontseat::FrontseatConfigError,
    },
    #[error("executive.vehicles: vehicle {id}: fleet_address = {address}: {why}")]
    FleetAddress {
        id: u32,
        address: SocketAddr,
        why: &'static str,
    },
    #[error("executive.{key}: {source}")]
    Fleet {
        key: &'static str,
        source: drivers::fleet::FleetConfigError,
    },
    #[error("executive.origin = ({}, {}, {}) is not a place: latitude in [-90, 90], longitude in [-180, 180], altitude finite", Num(*.lat_deg), Num(*.lon_deg), Num(*.alt_m))]
    BadOrigin {
        lat_deg: f64,
        lon_deg: f64,
        alt_m: f64,
    },
    #[error("executive.{0}")]
    Live(String),
    #[error("executive.log.{0}")]
    Log(String),
    #[error("executive.safety.region: vehicles[{index}] (id {id}) starts at ({}, {}) m ENU{placed} = ({lat_deg:.6}, {lon_deg:.6}), {} km outside the region: it would breach the envelope at once (`circum preflight` calls it NO-GO)", Num((x * 10.0).round() / 10.0), Num((y * 10.0).round() / 10.0), Num((distance_m / 100.0).round() / 10.0))]
    StartOutsideRegion {
        index: usize,
        id: u32,
        x: f64,
        y: f64,
        /// `, placed by the seed` or empty.
        placed: &'static str,
        lat_deg: f64,
        lon_deg: f64,
        /// To the region's nearest edge, m.
        distance_m: f64,
    },
}
