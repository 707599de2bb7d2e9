//! A restart mid-mission rejoins (issue 12): three executives circle the demo's particle cloud;
//! vehicle 2 (order 2, the chain's last) is killed with SIGKILL at mission time 300 s and its
//! executive restarted 10 s later, as systemd would. From its peers' reports it learns that the
//! cluster is circling, skips Alg. 1's barrier, and the phase law brings it back to its slot,
//! while the other two stay on their circle. Judged from the logs each executive wrote.

mod common;

use std::path::Path;
use std::time::{Duration, Instant};

use common::*;
use mission::config::MissionConfig;

const SCALE: f64 = 40.0;
const DURATION: f64 = 600.0;
const KILL_AT: f64 = 300.0;
const RESTART_AFTER: f64 = 10.0;
const KEY_ENV: &str = "CIRCUM_DEMO_FLEET_KEY";

/// The control records of the log in `dir`: (t, state, rho, e).
fn control(dir: &Path) -> Vec<(f64, String, Option<f64>, Option<f64>)> {
    let (messages, _) = read_log(dir);
    topic(&messages, "/control")
        .into_iter()
        .filter_map(|c| {
            Some((
                c["t"].as_f64()?,
                c["state"].as_str()?.to_string(),
                c["rho"].as_f64(),
                c["e"].as_f64(),
            ))
        })
        .collect()
}

/// Waits until the lab's UTC reaches `epoch + t` (bounded by the wall time that takes).
fn sleep_until_mission(epoch: f64, t: f64) {
    let wall = ((epoch + t - lab_utc(epoch, SCALE)) / SCALE).max(0.0);
    std::thread::sleep(Duration::from_secs_f64(wall.min(60.0)));
}

#[test]
fn a_vehicle_killed_mid_mission_rejoins_its_slot_and_the_others_hold_their_circle() {
    let dir = tempfile::tempdir().expect("tempdir");
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/demo.toml");
    let mission = MissionConfig::from_toml_str(&std::fs::read_to_string(&config).unwrap()).unwrap();
    let facts = mission.check().expect("the demo mission checks");
    let mut demo =
        lab::demo::Demo::new(mission, &facts, SCALE, Default::default()).expect("the demo lab");
    let sim_toml = dir.path().join("sim.toml");
    std::fs::write(&sim_toml, toml::to_string(&demo.sim).unwrap()).unwrap();
    let wall = DURATION / SCALE;
    let (mut sim, vehicles) = spawn_sim(
        3,
        SCALE,
        wall + 5.0,
        dir.path(),
        &[sim_toml.display().to_string()],
    );
    let frontseats: Vec<_> = vehicles.iter().map(|v| v.tcp.parse().unwrap()).collect();
    let fleet = lab::demo::free_udp_addresses(3).unwrap();
    lab::demo::wire_addresses(&mut demo.executive, &demo.ids, &frontseats, &fleet).unwrap();
    let path = dir.path().join("mission.toml");
    let text = lab::demo::mission_text(&demo.mission, &demo.executive).unwrap();
    std::fs::write(&path, text).unwrap();
    let env = [(KEY_ENV, "a test key shared by the three vehicles")];
    let logs: Vec<_> = (0..3)
        .map(|i| dir.path().join(format!("logs{i}")))
        .collect();
    let epoch = unix_now();
    let mut runs: Vec<Proc> = (0..3)
        .map(|i| spawn_run(&path, i, SCALE, DURATION, &logs[i as usize], epoch, &env))
        .collect();

    sleep_until_mission(epoch, KILL_AT);
    signal(runs[2].pid(), "KILL");
    let killed = runs[2].wait_for(Duration::from_secs(5));
    assert!(!killed.success(), "vehicle 2 was not killed: {killed:?}");
    sleep_until_mission(epoch, KILL_AT + RESTART_AFTER);
    let restarted_logs = dir.path().join("logs2-restarted");
    let left = DURATION - (lab_utc(epoch, SCALE) - epoch);
    let mut restarted = spawn_run(&path, 2, SCALE, left, &restarted_logs, epoch, &env);

    let until = Instant::now() + Duration::from_secs_f64(wall + 30.0);
    runs.truncate(2);
    for run in runs.iter_mut().chain(std::iter::once(&mut restarted)) {
        let status = run.wait_for(until.saturating_duration_since(Instant::now()));
        assert!(status.success(), "circum run failed: {status:?}");
    }
    assert!(sim.wait_for(Duration::from_secs(20)).success());

    // The restarted executive circles again, in its slot: its phase error settles.
    let after = control(&restarted_logs);
    let start = after.first().expect("the restarted run logged periods").0;
    let circling = after
        .iter()
        .find(|c| c.1 == "circumnavigate")
        .map(|c| c.0 - start);
    let waited = after.iter().filter(|c| c.1 == "wait").count() as f64 * 0.5;
    eprintln!("restarted vehicle 2: circling {circling:?} s after its start, {waited} s waiting");
    // Its peers' reports say the cluster circles: no barrier (wait_timeout is 120 s). Measured:
    // circling 40.5-42.0 s after the restart (the transit to its boundary point), 0 s waiting.
    assert!(
        waited < 5.0,
        "the restarted vehicle waited {waited} s at the barrier"
    );
    let errors: Vec<f64> = after
        .iter()
        .filter(|c| c.0 - start >= 60.0)
        .filter_map(|c| c.3)
        .map(f64::abs)
        .collect();
    assert!(errors.len() > 100, "only {} phase errors", errors.len());
    let (mean_e, _) = mean_sd(&errors);
    let worst = errors.iter().cloned().fold(0.0, f64::max);
    eprintln!("restarted vehicle 2: from 60 s after the restart, mean |e| {mean_e:.3}, max {worst:.3} rad");
    // Measured in three runs: mean |e| 0.026-0.030 rad, max 0.122-0.132 rad.
    assert!(mean_e < 0.3, "mean |e| {mean_e:.3} rad after rejoining");
    assert!(worst < 0.6, "|e| up to {worst:.3} rad after rejoining");

    // The other two never leave their circle: their own logged rho from a minute before the
    // kill to the end.
    for (i, dir) in logs.iter().enumerate().take(2) {
        let rho: Vec<f64> = control(dir)
            .iter()
            .filter(|c| c.0 - epoch >= KILL_AT - 60.0 && c.1 == "circumnavigate")
            .filter_map(|c| c.2)
            .map(f64::abs)
            .collect();
        assert!(rho.len() > 500, "vehicle {i}: only {} samples", rho.len());
        let before: Vec<f64> = control(dir)
            .iter()
            .filter(|c| (150.0..KILL_AT - 60.0).contains(&(c.0 - epoch)))
            .filter_map(|c| c.2)
            .map(f64::abs)
            .collect();
        let worst_before = before.iter().cloned().fold(0.0, f64::max);
        eprintln!(
            "vehicle {i}: logged |rho| 150-{} s: max {worst_before:.2} m",
            KILL_AT - 60.0
        );
        let worst = rho.iter().cloned().fold(0.0, f64::max);
        eprintln!(
            "vehicle {i}: logged |rho| from {} s: mean {:.2} max {worst:.2} m",
            KILL_AT - 60.0,
            mean_sd(&rho).0
        );
        // Measured in three runs: mean 0.44-0.58 m, max 2.14-2.41 m (before the kill, 150-240 s:
        // max 1.22-2.13 m); leaving the 8 m circle would show as several metres.
        assert!(
            mean_sd(&rho).0 < 1.0,
            "vehicle {i}: mean |rho| {:.2} m",
            mean_sd(&rho).0
        );
        assert!(
            worst < 4.0,
            "vehicle {i} left its circle: |rho| up to {worst:.2} m"
        );
    }
}
