//! Reading field logs: Table 2/3 statistics, figures, CSV export, actuator calibration, and
//! comparison with a simulator's ground truth. Logs are read only through `telemetry::read`.
//!
//! Figures: [`draw`] draws (plotters, nothing else); [`log_figures`] feeds it from the statistics
//! of logs, [`sim_figures`] from a pure simulation's output.

pub mod calibrate;
pub mod draw;
pub mod export;
pub mod log_figures;
pub mod sim_figures;
pub mod stats;
pub mod tracking;
pub mod truth;
