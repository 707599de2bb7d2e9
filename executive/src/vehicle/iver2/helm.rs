//! Intents as Remote Helm sentences: the controller's (v, omega) through the actuator map
//! (`$OMP`) or as a heading and speed (`$OMS`), the envelope's fixed command, a calibration
//! setting; and each sentence as `/control` records it.

use drivers::actuator::ActuatorMap;
use drivers::frontseat::{Course, HelmCommand};
use drivers::sentence::{Actuators, Omp, METRES_PER_FOOT, MPS_PER_KNOT};
use estimation::heading::yaw_to_compass;
use telemetry::{ActuatorBytes, CommandKind, OmsValues};

use crate::config::{CommandConfig, CommandMode};
use crate::safety::SafeCommand;
use crate::vehicle::{CommandFields, Commanded, Intent};

/// An `$OMP` of `motor` and one yaw-fin byte for both yaw fins, pitch fins neutral.
fn omp(motor: u8, fin: u8, timeout_s: u32) -> HelmCommand {
    HelmCommand::Primitive(Omp {
        yaw_top: fin,
        yaw_bottom: fin,
        pitch_left: Actuators::NEUTRAL_BYTE,
        pitch_right: Actuators::NEUTRAL_BYTE,
        motor,
        timeout_s,
    })
}

/// The sentence for `intent`, and the (v, omega) the actuators reach with it.
pub(super) fn command(
    c: &CommandConfig,
    map: &ActuatorMap,
    declination_deg: f64,
    intent: &Intent,
) -> Commanded<HelmCommand> {
    match intent {
        Intent::Motion { v, omega, yaw } => motion(c, map, declination_deg, *v, *omega, *yaw),
        Intent::Safe(safe) => Commanded {
            command: safe_command(c.timeout_s, safe),
            reachable: None,
        },
        Intent::Actuators { motor, fin } => Commanded {
            command: omp(*motor, *fin, c.timeout_s),
            reachable: Some((map.speed(*motor), map.turn_rate(*motor, *fin))),
        },
    }
}

/// (v, omega) as the configured helm sentence: the speed of the motor byte and the turn rate of
/// the fin byte at that speed (`$OMP`), or the speed and the turn rate clamped to what the fins
/// can do (`$OMS`).
fn motion(
    c: &CommandConfig,
    map: &ActuatorMap,
    declination_deg: f64,
    v: f64,
    omega: f64,
    yaw: f64,
) -> Commanded<HelmCommand> {
    match c.mode {
        CommandMode::Omp => {
            let motor = map.motor_for(v);
            let fin = map.fin_for(motor, omega);
            Commanded {
                command: omp(motor, fin, c.timeout_s),
                reachable: Some((map.speed(motor), map.turn_rate(motor, fin))),
            }
        }
        CommandMode::Oms => {
            let v = v.max(0.0);
            let limit = map.turn.max_turn_rate(v);
            let omega = if omega.is_finite() {
                omega.clamp(-limit, limit)
            } else {
                0.0
            };
            let heading = yaw + omega * c.heading_lead_s;
            let command = HelmCommand::Course(Course {
                heading_magnetic_deg: yaw_to_compass(heading, declination_deg),
                depth_m: c.depth_ft * METRES_PER_FOOT,
                max_pitch_deg: c.max_pitch_deg,
                speed_kn: v / MPS_PER_KNOT,
                timeout_s: c.timeout_s,
            });
            Commanded {
                command,
                reachable: Some((v, omega)),
            }
        }
    }
}

fn safe_command(timeout_s: u32, c: &SafeCommand) -> HelmCommand {
    match *c {
        SafeCommand::HeadingSpeed {
            heading_deg,
            depth_ft,
            max_pitch_deg,
            speed_kn,
        } => HelmCommand::Course(Course {
            heading_magnetic_deg: heading_deg,
            depth_m: depth_ft * METRES_PER_FOOT,
            max_pitch_deg,
            speed_kn,
            timeout_s,
        }),
        SafeCommand::Actuators {
            yaw_top,
            yaw_bottom,
            pitch_left,
            pitch_right,
            motor,
        } => HelmCommand::Primitive(Omp {
            yaw_top,
            yaw_bottom,
            pitch_left,
            pitch_right,
            motor,
            timeout_s,
        }),
    }
}

/// A helm sentence as `/control` records it.
pub(super) fn fields(command: &HelmCommand) -> CommandFields {
    match command {
        HelmCommand::Primitive(o) => CommandFields {
            kind: CommandKind::Omp,
            actuators: Some(ActuatorBytes {
                yaw_top: o.yaw_top,
                yaw_bottom: o.yaw_bottom,
                pitch_left: o.pitch_left,
                pitch_right: o.pitch_right,
                motor: o.motor,
            }),
            course: None,
            timeout_s: Some(o.timeout_s),
        },
        // as sent: depth in the Remote Helm version's unit
        HelmCommand::Servo(o) => CommandFields {
            kind: CommandKind::Oms,
            actuators: None,
            course: Some(OmsValues {
                heading_deg: o.heading_deg,
                depth_ft: o.depth,
                max_pitch_deg: o.max_pitch_deg,
                speed_kn: o.speed_kn,
            }),
            timeout_s: Some(o.timeout_s),
        },
        HelmCommand::Course(o) => CommandFields {
            kind: CommandKind::Oms,
            actuators: None,
            course: Some(OmsValues {
                heading_deg: o.heading_magnetic_deg,
                depth_ft: o.depth_m / METRES_PER_FOOT,
                max_pitch_deg: o.max_pitch_deg,
                speed_kn: o.speed_kn,
            }),
            timeout_s: Some(o.timeout_s),
        },
    }
}
