//! The lab: what `circum demo` does, as a library tests call directly: simulated Iver2 frontseats,
//! one executive per vehicle, the fleet key, replay's statistics and the comparison with the
//! simulator's ground truth; the sweep of the simulator's model over many virtual-time runs; the
//! target feed's ports when every vehicle runs on one host.

pub mod demo;
pub mod feed;
pub mod sweep;
pub mod truth;
