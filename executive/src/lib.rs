//! The mission executive that runs on the backseat computer: a pure core ([`core`]) and the
//! async shell ([`run`]) that moves frontseat sentences, fleet datagrams, time and log records.

pub mod config;
pub mod core;
pub mod live_view;
pub mod run;
pub mod safety;
pub mod targets_config;

pub use self::config::{ExecutiveConfig, ExecutiveConfigError};
pub use self::core::{
    AbortProgress, ExecutiveCore, FeedTargets, FleetReport, HelmAction, HelmState, Period,
    PeriodScheduler, Trigger,
};
pub use self::run::{run, RunError, RunOptions, RunReport, TokioClock};
