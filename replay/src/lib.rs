//! Reading field logs: tolerant MCAP reading, Table 2/3 statistics, figures, CSV export, actuator
//! calibration, and comparison with a simulator's ground truth.

pub mod calibrate;
pub mod export;
pub mod figures;
pub mod plots;
pub mod stats;
pub mod truth;
