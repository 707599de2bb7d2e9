//! End to end: two executives with an authenticated fleet link settle in phase (Delta gamma = pi),
//! and one executive with a virtual peer settles at the Table 3 offset (Delta gamma = pi / 2).

mod common;

use std::net::UdpSocket;
use std::time::Duration;

use common::*;

const SCALE: f64 = 40.0;

use mission::geometry::wrap_pi;

/// A free UDP port on loopback (bound and released: the executive binds it again at once).
fn free_udp() -> String {
    let s = UdpSocket::bind("127.0.0.1:0").expect("bind");
    s.local_addr().expect("addr").to_string()
}

/// The phase of a point about the target (20, 10).
fn gamma(x: f64, y: f64) -> f64 {
    (y - 10.0).atan2(x - 20.0)
}

/// Two vehicles, two executives, a fleet link keyed from an environment variable. Judged by the
/// simulator's truth: over the last 100 s of commanding the two true phases about the target
/// differ by pi within 0.35 rad on average (the paper's Table 3 sigma_gamma was 0.2 to 0.4 rad).
/// Malformed datagrams sent to vehicle 0 are refused and counted on /link/counters.
#[test]
fn two_executives_with_a_fleet_link_settle_in_antiphase() {
    let dir = tempfile::tempdir().expect("tempdir");
    let duration = 500.0;
    let wall = duration / SCALE;
    let sim_toml = dir.path().join("sim.toml");
    std::fs::write(&sim_toml, TWO_VEHICLE_SIM).expect("write sim config");
    let config_arg = [sim_toml.display().to_string()];
    let (mut sim, vehicles) = spawn_sim(2, SCALE, wall + 3.0, dir.path(), &config_arg);
    let (f0, f1) = (free_udp(), free_udp());
    let vehicle_tables = TWO_VEHICLE_POSES;
    let fleet = TWO_VEHICLE_FLEET;
    let exec_vehicles = format!(
        "{}\n{}",
        real_vehicle(0, &vehicles[0].tcp, Some(&f0)),
        real_vehicle(1, &vehicles[1].tcp, Some(&f1))
    );
    let config = lab_config("", vehicle_tables, fleet, &exec_vehicles);
    let path = dir.path().join("mission.toml");
    std::fs::write(&path, config).expect("write config");
    let env = [("CIRCUM_E2E_FLEET_KEY", "a test key shared by both vehicles")];
    let epoch = unix_now();
    let logs0 = dir.path().join("logs0");
    let logs1 = dir.path().join("logs1");
    let mut run0 = spawn_run(&path, 0, SCALE, duration, &logs0, epoch, &env);
    let mut run1 = spawn_run(&path, 1, SCALE, duration, &logs1, epoch, &env);
    // Bad datagrams for vehicle 0: too short, wrong magic, random bytes.
    std::thread::sleep(Duration::from_secs(2));
    let probe = UdpSocket::bind("127.0.0.1:0").expect("bind probe");
    for bad in [&b"x"[..], &[0u8; 64][..], &[0x5a; 200][..]] {
        probe.send_to(bad, &f0).expect("send");
    }
    for run in [&mut run0, &mut run1] {
        let status = run.wait_for(Duration::from_secs_f64(wall + 20.0));
        assert!(status.success(), "circum run failed: {status:?}");
    }
    assert!(sim.wait_for(Duration::from_secs(20)).success());

    let t0 = read_truth(&vehicles[0].truth);
    let t1 = read_truth(&vehicles[1].truth);
    let end = commanded_rows(&t0, 10.0)
        .last()
        .map(|r| r.t)
        .unwrap_or(0.0)
        .min(commanded_rows(&t1, 10.0).last().map(|r| r.t).unwrap_or(0.0));
    let errors: Vec<f64> = t0
        .iter()
        .zip(&t1)
        .filter(|(a, _)| a.t >= end - 100.0 && a.t <= end)
        .map(|(a, b)| {
            assert!((a.t - b.t).abs() < 1e-6, "truth rows not aligned");
            (wrap_pi(gamma(a.x, a.y) - gamma(b.x, b.y)).abs() - std::f64::consts::PI).abs()
        })
        .collect();
    assert!(errors.len() > 500, "only {} rows", errors.len());
    let (mean, sd) = mean_sd(&errors);
    eprintln!("two executives: mean |Delta gamma - pi| {mean:.3} rad, sd {sd:.3}");
    assert!(mean < 0.35, "mean |Delta gamma - pi| = {mean:.2} rad");
    for a in [&t0, &t1] {
        let rho: Vec<f64> = a
            .iter()
            .filter(|r| r.t >= end - 100.0 && r.t <= end)
            .map(|r| (8.0 - (r.x - 20.0).hypot(r.y - 10.0)).abs())
            .collect();
        eprintln!("two executives: true |rho| mean {:.3} m", mean_sd(&rho).0);
        assert!(mean_sd(&rho).0 < 1.5, "true |rho| {:.2}", mean_sd(&rho).0);
    }

    let (messages, _) = read_log(&logs0);
    assert!(
        !topic(&messages, "/fleet/rx").is_empty(),
        "no peer reports received"
    );
    let counters = topic(&messages, "/link/counters");
    let last = counters
        .iter()
        .rfind(|c| c["link"] == "fleet")
        .expect("fleet counters logged");
    let refused = last["counts"]["malformed"].as_u64().unwrap_or(0)
        + last["counts"]["forged"].as_u64().unwrap_or(0);
    assert!(refused >= 3, "bad datagrams not counted: {last}");
    assert!(
        last["counts"]["accepted"].as_u64().unwrap_or(0) > 100,
        "{last}"
    );
}

/// Table 3's setup: one real vehicle and a virtual one simulated in its executive, Delta gamma =
/// pi / 2. Judged from what was measured: the vehicle's own fixes against the virtual peer's
/// logged poses at the same mission time; over the last 100 s the mean |Delta gamma| is within
/// 0.35 rad of pi / 2.
#[test]
fn one_executive_with_a_virtual_peer_settles_at_a_quarter_turn() {
    let dir = tempfile::tempdir().expect("tempdir");
    let duration = 500.0;
    let wall = duration / SCALE;
    let (mut sim, vehicles) = spawn_sim(1, SCALE, wall + 3.0, dir.path(), &[]);
    let vehicle_tables = TWO_VEHICLE_POSES;
    let exec_vehicles = format!(
        "{}\n[[executive.vehicles]]\nid = 1\nvirtual = true\n",
        real_vehicle(0, &vehicles[0].tcp, None)
    );
    let config = lab_config(
        "phase_offset = 1.5707963",
        vehicle_tables,
        "",
        &exec_vehicles,
    );
    let path = dir.path().join("mission.toml");
    std::fs::write(&path, config).expect("write config");
    let logs = dir.path().join("logs");
    let mut run = spawn_run(&path, 0, SCALE, duration, &logs, unix_now(), &[]);
    assert!(run.wait_for(Duration::from_secs_f64(wall + 20.0)).success());
    assert!(sim.wait_for(Duration::from_secs(20)).success());

    let (messages, _) = read_log(&logs);
    let fixes: Vec<(f64, f64, f64)> = topic(&messages, "/gps/enu")
        .iter()
        .filter_map(|f| Some((f["t"].as_f64()?, f["x"].as_f64()?, f["y"].as_f64()?)))
        .collect();
    let peers: Vec<(f64, f64, f64)> = topic(&messages, "/fleet/rx")
        .iter()
        .filter(|p| p["simulated"] == true)
        .filter_map(|p| Some((p["t"].as_f64()?, p["x"].as_f64()?, p["y"].as_f64()?)))
        .collect();
    assert!(
        peers.len() > 400,
        "only {} virtual peer records",
        peers.len()
    );
    let end = fixes.last().expect("fixes").0;
    let errors: Vec<f64> = fixes
        .iter()
        .filter(|f| f.0 >= end - 100.0)
        .filter_map(|&(t, x, y)| {
            // The virtual pose nearest in time (they are 1 s apart; fixes carry their validity time).
            let p = peers
                .iter()
                .min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()))?;
            ((p.0 - t).abs() <= 0.6).then(|| {
                (wrap_pi(gamma(x, y) - gamma(p.1, p.2)).abs() - std::f64::consts::FRAC_PI_2).abs()
            })
        })
        .collect();
    assert!(errors.len() > 50, "only {} matched samples", errors.len());
    let (mean, sd) = mean_sd(&errors);
    eprintln!("virtual peer: mean ||Delta gamma| - pi/2| {mean:.3} rad, sd {sd:.3}");
    assert!(mean < 0.35, "mean ||Delta gamma| - pi/2| = {mean:.2} rad");
}

/// Two executives started 7 s apart on the system's UTC (time scale 1, no `--epoch-unix`: as on
/// two vehicles booted at different times) exchange reports: each logs the other's, none is
/// refused as late or from the future, and a report's pose time is within the fleet link's
/// delivery of its log time (one time base; before, each process's mission time started at its
/// own start, 7 s apart, and the reports were refused as 7 s late or early).
#[test]
fn two_executives_started_apart_share_utc_without_an_epoch_flag() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (lead, first, second) = (7.0, 24.0, 17.0);
    let sim_toml = dir.path().join("sim.toml");
    std::fs::write(&sim_toml, TWO_VEHICLE_SIM).expect("write sim config");
    let config_arg = [sim_toml.display().to_string()];
    let (mut sim, vehicles) = spawn_sim(2, 1.0, first + 3.0, dir.path(), &config_arg);
    let (f0, f1) = (free_udp(), free_udp());
    let exec_vehicles = format!(
        "{}\n{}",
        real_vehicle(0, &vehicles[0].tcp, Some(&f0)),
        real_vehicle(1, &vehicles[1].tcp, Some(&f1))
    );
    let config = lab_config("", TWO_VEHICLE_POSES, TWO_VEHICLE_FLEET, &exec_vehicles);
    let path = dir.path().join("mission.toml");
    std::fs::write(&path, config).expect("write config");
    let env = [("CIRCUM_E2E_FLEET_KEY", "a test key shared by both vehicles")];
    let logs = [dir.path().join("logs0"), dir.path().join("logs1")];
    let mut run0 = spawn_run_utc(&path, 0, first, &logs[0], &env);
    std::thread::sleep(Duration::from_secs_f64(lead));
    let mut run1 = spawn_run_utc(&path, 1, second, &logs[1], &env);
    // Too short to reach the circle (17-24 s in transit): each run says so and exits 1.
    for run in [&mut run0, &mut run1] {
        let status = run.wait_for(Duration::from_secs_f64(first + 10.0));
        assert_eq!(status.code(), Some(1), "circum run: {status:?}");
    }
    assert!(sim.wait_for(Duration::from_secs(20)).success());
    let now = unix_now();
    for (i, logs) in logs.iter().enumerate() {
        let (messages, _) = read_log(logs);
        let short = shortfall(&messages).expect("a shortfall event");
        assert_eq!(
            short.kind, "never_circled",
            "vehicle {i}: {}",
            short.message
        );
        assert!(
            short.number("commanded").is_some_and(|n| n > 0.0),
            "vehicle {i}: {}",
            short.message
        );
        let peer = if i == 0 { 1 } else { 0 };
        let rx: Vec<(f64, f64)> = messages_on(&messages, "/fleet/rx")
            .into_iter()
            .filter(|(_, v)| v["simulated"] == false && v["id"] == peer)
            .filter_map(|(log_t, v)| Some((log_t, v["t"].as_f64()?)))
            .collect();
        // 2 Hz for the ~15 s both command (after the first fix and the fleet's first report).
        assert!(
            rx.len() > 15,
            "vehicle {i}: {} reports from {peer}",
            rx.len()
        );
        for &(log_t, t) in &rx {
            assert!(
                (now - 120.0..=now).contains(&log_t),
                "vehicle {i}: log time {log_t:.3} is not UTC now ({now:.3})"
            );
            assert!(
                (log_t - t).abs() < 1.0,
                "vehicle {i}: report of {t:.3} logged at {log_t:.3}"
            );
        }
        let counters = topic(&messages, "/link/counters");
        let last = counters
            .iter()
            .rfind(|c| c["link"] == "fleet")
            .expect("fleet counters logged");
        for refused in ["late", "future"] {
            assert_eq!(last["counts"][refused], 0, "vehicle {i}: {last}");
        }
    }
}
