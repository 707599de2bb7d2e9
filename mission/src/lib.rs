//! The pure mission: the circumnavigation controller (paper eq. 16, 22), nearest-target tracking
//! (sec. 2.4), allocation (Alg. 1), the mission state machine, target schedules, stability bounds,
//! the mission config and its checks, and the pure simulator (with its MCAP output). No tokio,
//! no sockets, no clock reads: time is an argument.

pub mod agent;
pub mod allocation;
pub mod config;
pub mod control;
pub mod geometry;
pub mod schedule;
pub mod sim;
pub mod sim_log;
pub mod stability;
pub mod targets;
