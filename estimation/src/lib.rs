//! Geodesy (WGS84 <-> ECEF <-> local ENU), compass/yaw conventions, and the v / omega motion estimators.

pub mod geodesy;
pub mod heading;
pub mod motion;
