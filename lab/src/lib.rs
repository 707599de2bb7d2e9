//! The lab: what `circum demo` does, as a library tests call directly: simulated Iver2 frontseats,
//! one executive per vehicle, the fleet key, replay's statistics and the comparison with the
//! simulator's ground truth; the sweep of the simulator's model over many virtual-time runs; the
//! target feed's ports when every vehicle runs on one host; what `circum sim` writes of
//! `mission`'s pure simulator (its CSV, summary, figures and MCAP logs), with the threads and the
//! clock-stamped logs `mission` keeps out of itself.

pub mod demo;
pub mod feed;
pub mod sim_log;
pub mod sim_outputs;
pub mod sweep;
pub mod truth;
