//! The circumnavigation controller (paper eq. 16, 22), allocation (Alg. 1), mission state machine, config, telemetry, MCAP logging, the pure simulator and the executive.

pub mod agent;
pub mod allocation;
pub mod config;
pub mod control;
pub mod executive;
pub mod geometry;
pub mod log;
pub mod safety;
pub mod schedule;
pub mod sim;
pub mod sim_log;
pub mod stability;
pub mod targets;
pub mod telemetry;
pub mod truth;
