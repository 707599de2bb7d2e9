//! The mission executive that runs on the backseat computer: a pure core ([`core`]) and the
//! async shell (`run`) that moves frontseat sentences, fleet datagrams, time and log records.
//!
//! The shell and the live view are the default `shell` feature. Without it the crate is the
//! core alone and builds with no tokio, no sockets and no Foxglove (`.ci/run` proves it).

pub mod config;
pub mod core;
#[cfg(feature = "shell")]
pub mod live_view;
#[cfg(feature = "shell")]
pub mod run;
pub mod safety;
pub mod targets_config;
pub mod vehicle;

pub use self::config::{ExecutiveConfig, ExecutiveConfigError};
pub use self::core::{
    AbortProgress, ExecutiveCore, FeedTargets, FleetReport, HelmAction, HelmState, Period,
    PeriodScheduler, Trigger,
};
#[cfg(feature = "shell")]
pub use self::run::{run, RunError, RunOptions, RunReport, TokioClock};
