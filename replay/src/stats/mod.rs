//! Table 2/3 statistics: rho, beta and gamma recomputed from logged fixes, headings, targets and
//! peers. Three parts: [`engine`] (pure, streaming), [`input`] (logs to engine inputs, through
//! `telemetry::read`) and [`render`] (the table and the JSON). Their items are re-exported here,
//! so `replay::stats::X` is the one path callers use.

pub mod engine;
pub mod input;
pub mod render;

pub use engine::{
    Convention, Direction, Input, Moments, Sample, Skipped, StatsEngine, StatsOptions,
    VehicleParams, VehicleStats, Window,
};
pub use input::{progress_bar, stats_from_logs, vehicle_params, Converter, LogsStats, StatsError};
pub use render::{convention_header, rows_to_json, rows_to_table, TestRow};
