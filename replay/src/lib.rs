//! Reading field logs: tolerant MCAP reading, Table 2/3 statistics, figures, CSV export, actuator calibration.

pub mod figures;
pub mod read;
