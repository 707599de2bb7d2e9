//! The pure mission: the circumnavigation controller (paper eq. 16, 22), nearest-target tracking
//! (sec. 2.4), allocation (Alg. 1), the mission state machine, target schedules, stability bounds,
//! the mission config and its checks, and the pure simulator. No tokio, no sockets, no threads,
//! no clock reads, no log files: time is an argument, and the simulator's logs are written by
//! `lab::sim_log`.

pub mod agent;
pub mod allocation;
pub mod config;
pub mod control;
pub mod geometry;
pub mod schedule;
pub mod sim;
pub mod stability;
pub mod targets;
