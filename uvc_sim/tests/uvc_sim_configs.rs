//! The shipped simulator configs parse, validate and say what they claim.

use uvc_sim::{CommandLapse, Fault, SimConfig};

fn read(name: &str) -> SimConfig {
    let path = format!("{}/../configs/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    SimConfig::from_toml(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
}

#[test]
fn lab_config_has_two_vehicles_on_5000_and_5001() {
    let c = read("uvc-sim.toml");
    let names: Vec<_> = c.vehicle.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(names, ["auv1", "auv2"]);
    assert_eq!(c.vehicle[0].port, Some(5000));
    assert_eq!(c.vehicle[1].port, Some(5001));
    // The written-out values are the defaults.
    let d = uvc_sim::VehicleConfig::default();
    assert_eq!(c.vehicle[0].actuator, d.actuator);
    assert_eq!(c.vehicle[0].model, d.model);
    assert_eq!(c.vehicle[1].model.current_mps, [0.05, 0.02]);
}

#[test]
fn fault_config_has_one_of_each_fault() {
    let c = read("uvc-sim-faults.toml");
    let v = &c.vehicle[0];
    assert_eq!(v.uvc.profile.command_lapse, CommandLapse::HoldCourse);
    let kinds: Vec<&str> = v
        .faults
        .iter()
        .map(|f| match f {
            Fault::DropConnection { .. } => "drop_connection",
            Fault::Garbage { .. } => "garbage",
            Fault::BadChecksum { .. } => "bad_checksum",
            Fault::GpsDropout { .. } => "gps_dropout",
            Fault::CompassSpike { .. } => "compass_spike",
            Fault::StuckMotor { .. } => "stuck_motor",
            Fault::SafetyError { .. } => "safety_error",
        })
        .collect();
    assert_eq!(
        kinds,
        [
            "garbage",
            "bad_checksum",
            "gps_dropout",
            "compass_spike",
            "safety_error",
            "stuck_motor",
            "drop_connection"
        ]
    );
}
