//! The circumnavigation controller (paper eq. 16, 22), allocation (Alg. 1), mission state machine, config, telemetry, MCAP logging, the pure simulator and the executive.

pub mod config;
