//! Geodesy (WGS84 <-> ECEF <-> local ENU), compass/yaw conventions, and the v / omega motion estimators.
//!
//! Pure: no I/O, no clock; every time is an argument (f64 seconds of mission time).
//! - [`geodesy`]: [`geodesy::LocalFrame`] converts fixes to ENU metres (x east, y north) and back;
//!   [`geodesy::OriginSelector`] takes the origin from the config or from the first good fix.
//! - [`heading`]: compass degrees (clockwise from magnetic north) <-> yaw radians (counter-clockwise
//!   from east, true), and the wrapping helpers.
//! - [`motion`]: the [`motion::MotionEstimator`] trait, the paper's decaying-weight estimator and an
//!   EKF, chosen by [`motion::EstimatorConfig`].
//! - [`latency`]: the GPS latency relative to the compass, from ordinary driving (offline and online).

pub mod geodesy;
pub mod heading;
pub mod latency;
pub mod motion;
pub mod tracker;
