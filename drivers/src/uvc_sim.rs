//! The simulated Iver2 frontseat: vehicle model and actuator maps, UVC emulation (pure), and the
//! server that puts vehicles on TCP ports and pseudo-terminals.

pub mod actuator;
pub mod vehicle;

pub use actuator::{ActuatorMap, ActuatorMapError, SpeedMap, TurnMap};
pub use vehicle::{Actuators, GpsFix, ModelParams, Pose, TrueState, VehicleModel};
