//! The vehicle seam holds a frontseat that is not an Iver2: a toy boat speaking in positions,
//! yaws, heartbeats and (speed, yaw rate) setpoints, as an autopilot over MAVLink would. The
//! core drives it with no Iver2 sentence in sight.

use executive::vehicle::{
    CommandFields, CommandWritten, Commanded, Frontseat, Intent, MissionRequest, Observation,
    Observed, RequestProgress,
};
use executive::{ExecutiveCore, HelmAction, HelmState};
use mission::config::MissionConfig;
use telemetry::{CommandKind, Telemetry};

const LAB: &str = include_str!("../../configs/lab-one-vehicle.toml");

/// The boat's yaw-rate limit (rad/s): its setpoints are clamped to it.
const MAX_YAW_RATE: f64 = 0.2;

/// The mission's start (UTC, Unix s).
const T0: f64 = 1_797_337_815.0;

/// What the boat's link reports.
enum BoatEvent {
    /// Position (deg) and its GPS time (Unix s).
    Position { lat: f64, lon: f64, unix_s: f64 },
    /// Heading, degrees clockwise from true north.
    Yaw { deg: f64 },
    /// The autopilot's heartbeat: whether it is in the guided mode that takes setpoints, and
    /// its failsafe, if one is active.
    Heartbeat {
        guided: bool,
        failsafe: Option<&'static str>,
    },
}

/// A speed and yaw-rate setpoint.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Setpoint {
    speed_mps: f64,
    yaw_rate_rps: f64,
}

#[derive(Default)]
struct Boat;

impl Frontseat for Boat {
    type Event = BoatEvent;
    type Command = Setpoint;
    const STOP: &'static str = "MAV_CMD_DO_SET_MODE(HOLD)";
    const START: &'static str = "MAV_CMD_MISSION_START";

    fn observe(&mut self, _now: f64, ev: &BoatEvent) -> Observed {
        let seen = match *ev {
            BoatEvent::Position { lat, lon, unix_s } => vec![
                Observation::LinkUp,
                Observation::Fix {
                    lat_deg: lat,
                    lon_deg: lon,
                    utc_s: Some(unix_s),
                    source: "global_position_int",
                    moved_only: false,
                },
            ],
            // A true heading: no declination to take out.
            BoatEvent::Yaw { deg } => vec![
                Observation::Declination { deg: 0.0 },
                Observation::Heading { compass_deg: deg },
            ],
            BoatEvent::Heartbeat { guided, failsafe } => vec![
                Observation::LinkUp,
                Observation::DataFresh(true),
                Observation::Mode {
                    name: if guided { "GUIDED" } else { "MANUAL" }.into(),
                    accepts_commands: guided,
                },
                Observation::Fault(failsafe.map(String::from)),
                Observation::Power {
                    fault: None,
                    battery_percent: Some(87.0),
                    leak: None,
                },
            ],
        };
        Observed {
            observations: seen,
            records: Vec::new(),
        }
    }

    fn command(&self, intent: &Intent) -> Commanded<Setpoint> {
        let (v, omega) = match *intent {
            Intent::Motion { v, omega, .. } => (v, omega),
            Intent::Safe(_) | Intent::Actuators { .. } => (0.0, 0.0),
        };
        let omega = omega.clamp(-MAX_YAW_RATE, MAX_YAW_RATE);
        Commanded {
            command: Setpoint {
                speed_mps: v,
                yaw_rate_rps: omega,
            },
            reachable: Some((v, omega)),
        }
    }

    /// Its rudder servo's centre, as a raw setting.
    fn turn_neutral(&self) -> u8 {
        128
    }

    fn fields(command: &Setpoint) -> CommandFields {
        // A setpoint has no Iver2 bytes or course: its speed and turn are the record's v, omega.
        let _ = command;
        CommandFields {
            kind: CommandKind::Oms,
            actuators: None,
            course: None,
            timeout_s: None,
        }
    }

    fn command_written(_ev: &BoatEvent) -> Option<CommandWritten> {
        None
    }

    fn cadence(&mut self, _now: f64) -> Vec<Telemetry> {
        Vec::new()
    }

    fn flush(&mut self, _now: f64) -> Vec<Telemetry> {
        Vec::new()
    }

    fn take_dropped(&mut self, _total: u64) {}

    /// The boat's link here reports no command acknowledgements.
    fn request_progress(_ev: &BoatEvent) -> Option<(MissionRequest, RequestProgress)> {
        None
    }

    /// Its positions come at the rate a period runs on.
    fn answer_t(ev: &BoatEvent) -> Option<f64> {
        match *ev {
            BoatEvent::Position { unix_s, .. } => Some(unix_s),
            _ => None,
        }
    }
}

fn boat_core() -> ExecutiveCore<Boat> {
    let mission = MissionConfig::from_toml_str(LAB).expect("lab config");
    let facts = mission.check().expect("checks");
    let exec = executive::ExecutiveConfig::from_mission(&mission)
        .expect("valid [executive]")
        .expect("[executive]");
    ExecutiveCore::with_frontseat(&mission, &facts, &exec, 0, T0, Boat).expect("core")
}

/// The boat at ENU (x, y) near the lab's origin, heading yaw (rad, ENU), at `t`.
fn boat_at(core: &mut ExecutiveCore<Boat>, t: f64, x: f64, y: f64, yaw: f64) {
    let lat = 40.3378 + y / 111_034.0;
    let lon = -74.6336 + x / 84_852.0;
    let deg = (90.0 - yaw.to_degrees()).rem_euclid(360.0);
    core.on_frontseat(t, &BoatEvent::Yaw { deg });
    core.on_frontseat(
        t,
        &BoatEvent::Position {
            lat,
            lon,
            unix_s: t,
        },
    );
}

#[test]
fn the_core_commands_a_boat_through_the_seam_within_its_limits() {
    let mut core = boat_core();
    let mut held = Vec::new();
    for k in 0..20 {
        let t = T0 + k as f64;
        let heartbeat = BoatEvent::Heartbeat {
            guided: true,
            failsafe: None,
        };
        core.on_frontseat(t, &heartbeat);
        boat_at(
            &mut core,
            t,
            0.0,
            -0.5 * k as f64,
            -std::f64::consts::FRAC_PI_2,
        );
        if let HelmAction::Hold(setpoint) = core.period(t).helm {
            held.push(setpoint);
        }
    }
    assert!(
        held.len() >= 10,
        "commanded {} of 20 periods: {:?}",
        held.len(),
        core.progress()
    );
    for s in &held {
        assert!(s.yaw_rate_rps.abs() <= MAX_YAW_RATE, "{s:?}");
        assert!(s.speed_mps.is_finite() && s.speed_mps > 0.0, "{s:?}");
    }
    // Heading south, away from the lab's boundary point: the controller asks a hard turn.
    assert!(
        held.iter().any(|s| s.yaw_rate_rps.abs() == MAX_YAW_RATE),
        "{held:?}"
    );
}

#[test]
fn a_mode_that_takes_no_setpoints_releases_the_helm() {
    let mut core = boat_core();
    for k in 0..10 {
        let t = T0 + k as f64;
        let heartbeat = BoatEvent::Heartbeat {
            guided: k < 5,
            failsafe: None,
        };
        core.on_frontseat(t, &heartbeat);
        boat_at(&mut core, t, 0.0, -0.5 * k as f64, 0.0);
        let period = core.period(t);
        if k >= 6 {
            assert_eq!(period.helm, HelmAction::Release, "period {k}");
            assert_eq!(core.helm_state(), HelmState::Released);
        }
    }
    assert!(core.progress().commanded > 0, "it commanded while guided");
}

/// The boat's own failsafe is a frontseat fault: a `frontseat_error` condition on
/// `/conditions`, the helm released while it holds, commanding again once it clears.
#[test]
fn the_boats_failsafe_is_a_condition_that_releases_the_helm_until_it_clears() {
    let mut core = boat_core();
    let mut changes = Vec::new();
    let mut helm = Vec::new();
    for k in 0..20 {
        let t = T0 + k as f64;
        let failsafe = (8..12).contains(&k).then_some("GEOFENCE");
        let heartbeat = BoatEvent::Heartbeat {
            guided: true,
            failsafe,
        };
        changes.extend(core.on_frontseat(t, &heartbeat));
        boat_at(&mut core, t, 0.0, -0.5 * k as f64, 0.0);
        let period = core.period(t);
        helm.push(matches!(period.helm, HelmAction::Hold(_)));
        changes.extend(period.records);
    }
    let conditions: Vec<(String, bool)> = changes
        .iter()
        .filter_map(|r| match r {
            Telemetry::Condition(c) if c.kind == "frontseat_error" => {
                Some((c.text.clone(), c.raised))
            }
            _ => None,
        })
        .collect();
    assert_eq!(conditions.len(), 2, "{conditions:?}");
    assert!(
        conditions[0].1 && conditions[0].0.contains("GEOFENCE"),
        "{conditions:?}"
    );
    assert!(!conditions[1].1, "{conditions:?}");
    assert!(helm[6], "commanding before the failsafe: {helm:?}");
    assert!(
        !helm[8..12].iter().any(|&h| h),
        "held during the failsafe: {helm:?}"
    );
    assert!(helm[12..].iter().any(|&h| h), "never resumed: {helm:?}");
}
