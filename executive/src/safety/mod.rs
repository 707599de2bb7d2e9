//! The safety envelope: each control period, decides from plain inputs (time is an argument)
//! whether the backseat may command, and names every breached condition with its numbers.
//!
//! Conditions: the latest fix outside the operating region (a lat/lon polygon), closer than
//! `min_standoff_m` to any target, mission time over `max_mission_time_s`, fix or heading older than
//! its limit (or none yet), a fix whose latency is over `max_fix_latency_s`, the frontseat's link
//! down, data stale, mode refusing commands or a safety error, and a power fault (`$OPI` battery
//! state `F` or leak flag 1). A stale peer is no breach: it is listed so the controller drops it
//! from the chain.
//!
//! Verdict: `Command` when nothing is breached. A breach of a kind in `abort_on` (default: leaving
//! the region and running over the maximum mission time) gives `Abort`: the frontseat's mission is
//! stopped (`$OMSTOP` until acknowledged), then the helm stays released, for good. Any other breach
//! goes by `on_breach` (`Release`: stop commanding so the frontseat's own mission takes over; or
//! `SafeCommand`). A frontseat condition always gives `Release` and delays an abort until it clears
//! (the frontseat's safety rules win, a stale or down link cannot carry an `$OMSTOP`, and a command
//! could not be obeyed anyway); so staleness only releases by default: a fix or heading gap is
//! usually the link's or the sensor's, and releasing hands the vehicle back to its own mission. The envelope is *armed* by the first period with every condition clear; before
//! that it releases (nothing has been commanded yet) and `resume = "never"` does not latch, so the
//! wait for the first fix does not end the mission. Once armed, `resume = "auto"` commands again as
//! soon as every condition has cleared; `resume = "never"` latches the breach action for good. An
//! abort also waits for the envelope to be armed: a vehicle never commanded is the frontseat's.
//!
//! A power fault goes by `on_power_fault`: `"abort"` (the default, as PeRL ends on a fault) aborts
//! at once, armed or not and whatever frontseat condition holds (the link keeps the `$OMSTOP`
//! pending across reconnects until acknowledged); `"release"` treats it as a frontseat condition.
//!
//! ```toml
//! [safety]
//! region = [[41.50, -70.70], [41.50, -70.60], [41.60, -70.60], [41.60, -70.70]]  # [lat, lon]
//! min_standoff_m = 10.0
//! max_mission_time_s = 3600.0
//! fix_stale_s = 5.0             # since the fix arrived: its latency does not count against it
//! max_fix_latency_s = 15.0       # from its time of validity to its arrival
//! heading_stale_s = 2.0
//! peer_stale_s = 10.0
//! on_breach = "safe_command"      # or "release" (default)
//! safe_command = { kind = "heading_speed", heading_deg = 90.0, depth_ft = 0.0, max_pitch_deg = 20.0, speed_kn = 1.0 }
//! # or { kind = "actuators", yaw_top = 128, yaw_bottom = 128, pitch_left = 128, pitch_right = 128, motor = 128 }
//! resume = "auto"                 # or "never"
//! abort_on = ["region", "mission_time"]   # the default; [] never aborts; also "fix", "heading", "standoff"
//! on_power_fault = "abort"        # the default; or "release"
//! ```

mod breach;
mod config;
mod envelope;
mod inputs;
mod region;

pub use self::breach::{Breach, BreachKind, PeerTransition, Transition};
pub use self::config::{
    default_abort_on, OnBreach, OnPowerFault, Resume, SafeCommand, SafetyConfig, SafetyConfigError,
    DEFAULT_FIX_STALE_S, DEFAULT_HEADING_STALE_S, DEFAULT_MAX_FIX_LATENCY_S, DEFAULT_PEER_STALE_S,
};
pub use self::envelope::{SafetyEnvelope, SafetyReport, Verdict};
pub use self::inputs::{FixInput, FrontseatStatus, PeerSeen, SafetyInputs};
pub use self::region::OperatingRegion;
