//! The simulated Iver2 frontseat: vehicle model (through the real vehicle's [`drivers::actuator`]
//! maps), UVC emulation (pure), a tagged animal and the acoustic receiver's model, and the server
//! that puts vehicles on TCP ports and pseudo-terminals.
//!
//! What it receives it reads with its own parser ([`inbound`]), not the executive's codec, so a
//! codec error shows; where no public source settles what a real UVC does, a named behaviour
//! profile ([`profile`]) does.
//!
//! It is for the lab and the tests: `circum uvc-sim`, the lab's demo and sweeps, and the
//! end-to-end tests run a backseat against it. The vehicle's executive does not need it (only its
//! tests and benches use it). It sits on top of `drivers` (the sentence codec, the transports, the
//! receiver's formats) and `estimation`; neither of them depends on it.

pub mod acoustic;
pub mod animal;
pub mod config;
pub mod faults;
pub mod fixed;
pub mod inbound;
pub mod profile;
pub mod rough;
pub mod server;
pub mod uvc;
pub mod vehicle;
pub mod wire;
pub mod world;
mod world_serve;

pub use config::{
    Autopilot, ConfigError, Origin, SimConfig, Start, UvcSettings, UvcTable, VehicleConfig,
};
pub use faults::{Fault, FaultError, FaultSchedule};
pub use profile::{BehaviourProfile, CommandLapse, OsdLetters, ProfileError, RepeatedStart};
pub use server::{Endpoint, ServeOptions, Server, ServerError};
pub use uvc::{Reply, Request, SimVehicle, TruthRow, UvcMode};
pub use vehicle::{Actuators, GpsFix, ModelParams, Pose, TrueState, VehicleModel};
