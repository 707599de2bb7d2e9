//! The calibration flow end to end, across processes: `circum uvc-sim` with actuator maps, GPS
//! latency and actuation lags the tools are not told; `circum run CONFIG --vehicle 0
//! --calibration` drives the schedule of held settings against it (the executive's configured
//! map is the default one, not the simulator's); `circum calibrate LOG` must give back the maps,
//! the latency and the lags within bands.

mod common;

use std::process::{Command, Stdio};
use std::time::Duration;

use common::*;

/// The simulator's vehicle: a map and timing unlike the executive's defaults.
const SIM: &str = r#"
[[vehicle]]
name = "auv1"
port = 0
seed = 5
start_in_mission = true

[vehicle.model]
speed_lag_s = 3.5
turn_lag_s = 2.0
current_mps = [0.05, 0.03]
gps_period_s = 1.0
gps_latency_s = 2.3
gps_noise_m = 0.5
compass_noise_deg = 0.5

[vehicle.actuator.speed]
neutral = 128
deadband = 10
start_mps = 0.5
mps_per_count = 0.011
max_mps = 2.0
max_reverse_mps = 0.5

[vehicle.actuator.turn]
neutral = 128
rad_per_count_per_mps = 0.003
max_counts = 60
max_rate_radps = 0.4
"#;

/// A number after `key = ` on a line of `text`.
fn value(text: &str, key: &str) -> f64 {
    text.lines()
        .find_map(|l| l.trim().strip_prefix(&format!("{key} = ")))
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or_else(|| panic!("no `{key} = ` in:\n{text}"))
}

#[test]
fn a_calibration_run_gives_back_the_maps_and_the_latencies() {
    let scale = 40.0;
    // 16 settings of 45 s and a minute
    let duration = 16.0 * 45.0 + 60.0;
    let wall = duration / scale;
    let dir = tempfile::tempdir().expect("tempdir");
    let sim_config = dir.path().join("sim.toml");
    std::fs::write(&sim_config, SIM).expect("write sim config");
    let extra = vec![sim_config.display().to_string()];
    let (mut sim, vehicles) = spawn_sim(1, scale, wall + 10.0, dir.path(), &extra);
    // Poll the frontseat at 10 Hz: a fix's receive time is then within 0.1 s of its report.
    let frontseat = real_vehicle(0, &vehicles[0].tcp, None).replace(
        "oms_heading_reference = \"magnetic\" }",
        "oms_heading_reference = \"magnetic\", poll_period_s = 0.1 }",
    );
    let safety = "[executive.safety]\n\
        region = [[40.3328, -74.6401], [40.3328, -74.6271], [40.3428, -74.6271], [40.3428, -74.6401]]\n\
        fix_stale_s = 8.0\n";
    // The frontseat is polled once a control period: at 0.2 s a fix's receive time is within
    // 0.2 s of its report (at the lab's 1 s, up to a second later: part of what is estimated).
    let config = lab_config("", VEHICLE_0, safety, &frontseat).replace("dt = 1.0", "dt = 0.2");
    let path = dir.path().join("mission.toml");
    std::fs::write(&path, config).expect("write config");
    let logs = dir.path().join("logs");
    let mut run = Proc(
        Command::new(BIN)
            .arg("run")
            .arg(&path)
            .args(["--vehicle", "0", "--calibration"])
            .args(["--time-scale", &scale.to_string()])
            .args(["--epoch-unix", &format!("{:.6}", unix_now())])
            .arg("--log-dir")
            .arg(&logs)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("spawn circum run"),
    );
    let status = run.wait_for(Duration::from_secs_f64(wall + 30.0));
    assert!(
        status.success(),
        "circum run --calibration failed: {status:?}"
    );
    signal(sim.pid(), "INT");
    let status = sim.wait_for(Duration::from_secs(20));
    assert!(status.success(), "uvc-sim failed: {status:?}");
    let log = log_file(&logs);
    let out = Command::new(BIN)
        .arg("calibrate")
        .arg(&log)
        .output()
        .expect("circum calibrate");
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "circum calibrate failed:\n{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!("{text}");
    let latency = value(&text, "fix_latency_s");
    let turn_lag = value(&text, "lag_compensation_s");
    let mps_per_count = value(&text, "mps_per_count");
    let rad_per_count = value(&text, "rad_per_count_per_mps");
    let speed_lag: f64 = text
        .split("(the speed's: ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no speed lag in:\n{text}"));
    eprintln!(
        "latency {latency} (true 2.3), turn lag {turn_lag} (2.0), speed lag {speed_lag} (3.5), mps/count {mps_per_count} (0.011), rad/count/mps {rad_per_count} (0.003)"
    );
    // Bands. Measured over 3 runs (2026-12-19, this machine, load ~4): latency 2.40-2.43 s
    // (the poll at the 0.2 s control period adds up to 0.2 s to the 2.3 s), turn lag 1.99-2.05 s,
    // speed lag 3.45-3.58 s, mps_per_count 0.01096-0.01113, rad_per_count_per_mps 0.00298; a
    // fourth run by hand (the README's commands, 251 of 3381 periods missed under load) gave a
    // speed lag of 4.13 s (+18 %), latency 2.44, turn lag 1.95, mps_per_count 0.01076. The
    // latency's band is the issue's 0.3 s; the speed lag's 30 % covers that run; the others are
    // about three times the spread seen.
    // 2026-12-25: a +7-8 % bias in mps_per_count and a turn lag 10 % short came from the compass
    // deviation's curve, fitted from GPS noise alone (2-4 deg of one-cycle terms that trade
    // against the current); calibrate now keeps a curve only when its chi-square says it is there,
    // and the schedule's motors span a wider speed range. Three runs since: mps_per_count -0.9 to
    // -3.8 %, turn lag 1.98-2.03 s, rad_per_count_per_mps -1.0 to -1.3 %, latency 2.42-2.45 s,
    // speed lag 3.46-3.55 s. The map's band is twice the worst seen, the turn lag's 10 %.
    assert!((latency - 2.3).abs() < 0.3, "latency {latency}");
    assert!((turn_lag / 2.0 - 1.0).abs() < 0.1, "turn lag {turn_lag}");
    assert!((speed_lag / 3.5 - 1.0).abs() < 0.3, "speed lag {speed_lag}");
    assert!(
        (mps_per_count / 0.011 - 1.0).abs() < 0.08,
        "{mps_per_count}"
    );
    assert!(
        (rad_per_count / 0.003 - 1.0).abs() < 0.04,
        "{rad_per_count}"
    );
}
