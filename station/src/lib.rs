//! The shore station (`circum station CONFIG`), as a library tests call: it joins the fleet link
//! as a receive-only, authenticated member (the same `drivers::fleet` link and key the executives
//! use, sending nothing on it), shows the whole fleet in the live view, sends the target feed the
//! executives accept, writes its own MCAP log of everything it received and sent, and warns (an
//! event, and the vehicle's status row) when a vehicle has not been heard from for too long. It
//! never touches a vehicle's frontseat.
//!
//! - [`config`]: the station's TOML file.
//! - [`check`]: `circum check` on a station file (and how one is told from a mission file).
//! - [`silence`]: which vehicles went quiet (pure).
//! - [`run`]: the async station.

pub mod check;
pub mod config;
pub mod run;
pub mod silence;

pub use config::{StationConfig, StationConfigError};
pub use run::{run, Started, StationError, StationOptions, StationReport};
