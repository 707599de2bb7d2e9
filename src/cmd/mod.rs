//! One module per subcommand: its arguments and the wiring to the crates.

pub mod bench_check;
pub mod calibrate;
pub mod check;
pub mod demo;
pub mod flags;
pub mod output;
pub mod preflight;
pub mod replay;
pub mod run;
pub mod signals;
pub mod sim;
pub mod station;
pub mod sweep;
pub mod uvc_sim;
