//! The lab: what `circum demo` does, as a library tests call directly: simulated Iver2 frontseats,
//! one executive per vehicle, the fleet key, replay's statistics and the comparison with the
//! simulator's ground truth; the sweep of the simulator's model over many virtual-time runs;
//! the MCAP logs of `mission`'s pure simulator, with the threads and the clock-stamped files
//! `mission` keeps out of itself.

pub mod demo;
pub mod sim_log;
pub mod sweep;
pub mod truth;
