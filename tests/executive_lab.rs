//! End to end: `circum run` against `circum uvc-sim` over loopback at a high time scale, judged
//! by the simulator's ground truth and by the executive's MCAP log read with `telemetry::read`.

mod common;

use std::time::Duration;

use common::*;

/// One vehicle circles one target. Tolerance: over the last 150 s of commanding, the mean true
/// |rho| must be below 1.0 m and its sd below 0.5 m. The GPS noise is 0.5 m per axis and the
/// paper's field result with this controller was mean rho 2.7 m, sd 1.5 m; runs here measured
/// 0.07 to 0.17 m mean and 0.05 to 0.16 m sd, so 1.0 m / 0.5 m leaves room for a loaded machine's
/// jitter while failing the limit cycle this replaced (5.4 m / 3.1 m). The transit must stay outside the
/// clearance circle (R_des - rho_o = 5 m) less 1 m for the turning radius.
#[test]
fn one_vehicle_circles_one_target_at_r_des() {
    circles_at_r_des(0.0, 1.0, 0.5);
}

/// Lag compensation (act on the pose predicted 3 s ahead, the simulated fins' lag) must stay
/// sound: it once drove the vehicle 150 m off. Measured 0.04 m / 0.06 m at time scale 20 against
/// 0.17 m / 0.16 m without it; the bound is half the uncompensated test's.
#[test]
fn lag_compensated_vehicle_circles_at_r_des() {
    circles_at_r_des(3.0, 0.5, 0.25);
}

fn circles_at_r_des(lag: f64, max_mean: f64, max_sd: f64) {
    let (truth, messages, _dir) = lab_run(lag, "", "", 420.0, &[]);
    let rows = commanded_rows(&truth, 10.0);
    let end = rows.last().expect("commanded rows").t;
    let r = |row: &TruthRow| (row.x - 20.0).hypot(row.y - 10.0);
    let closest = rows.iter().map(r).fold(f64::INFINITY, f64::min);
    assert!(closest >= 4.0, "came within {closest:.2} m of the target");
    let rho: Vec<f64> = rows
        .iter()
        .filter(|row| row.t >= end - 150.0)
        .map(|row| (8.0 - r(row)).abs())
        .collect();
    assert!(
        rho.len() > 1000,
        "only {} truth rows in the window",
        rho.len()
    );
    let (mean, sd) = mean_sd(&rho);
    eprintln!("one vehicle, lag compensation {lag} s: true |rho| mean {mean:.3} m, sd {sd:.3} m, closest {closest:.2} m");
    assert!(
        mean < max_mean && sd < max_sd,
        "true |rho| mean {mean:.2} m, sd {sd:.2} m"
    );
    // The controller logged its compute time and circled.
    let control = topic(&messages, "/control");
    assert!(control.iter().any(|c| c["state"] == "circumnavigate"));
    assert!(control
        .iter()
        .all(|c| c["compute_us"].as_f64().unwrap_or(0.0) > 0.0));
}

/// A stale fix (GPS dropout) and a frontseat safety error (simulator faults): each stops the
/// commanding, is logged, clears when its cause ends, and commanding resumes (resume = "auto").
#[test]
fn stale_fix_and_frontseat_error_stop_commanding_and_clear() {
    let faults = [
        r#"{kind = "gps_dropout", start_s = 120.0, end_s = 150.0}"#,
        // Over-pitch: the default code Sle is also uvc-sim's $OPI leak, which aborts (issue 27).
        r#"{kind = "safety_error", start_s = 220.0, end_s = 250.0, code = "Sop"}"#,
    ];
    let safety = safety_table(REGION_ALL, 2.0, "auto");
    let (_, messages, _dir) = lab_run(0.0, "", &safety, 320.0, &faults);
    for (what, number) in [("fix", "age_s"), ("frontseat_error", "")] {
        let (raised, cleared) = if number.is_empty() {
            breach_window(&messages, what)
        } else {
            breach_window_with(&messages, what, number)
        };
        let cleared = cleared.unwrap_or_else(|| panic!("{what:?} never cleared"));
        // The faults last 30 s: the breach must have spanned many periods.
        assert!(
            cleared - raised > 10.0,
            "{what:?} lasted only {raised:.1}..{cleared:.1}"
        );
        let resumed = commands(&messages)
            .iter()
            .any(|(t, k)| *t > cleared && k == "omp");
        assert!(
            resumed,
            "commanding did not resume after {what:?} ({raised:.1}..{cleared:.1})"
        );
    }
}

/// Leaving the operating region (its east edge at x = 26 m cuts the circle) stops the commanding
/// and, with resume = "never", it stays stopped.
#[test]
fn leaving_the_region_stops_commanding_for_good() {
    // 26 m east of the origin: 26 / (111320 cos 40.3378 deg) = 0.000306 deg of longitude.
    let region = "region = [[40.3370, -74.6346], [40.3370, -74.633294], [40.3390, -74.633294], [40.3390, -74.6346]]";
    // On a loaded machine the breach may latch on the way in (59 s from the start in one CI
    // run), before the circle: the run then says so and exits 1; either way it stays stopped.
    let run = lab_run_with(&LabSpec {
        scale: 40.0,
        duration: 300.0,
        executive_extra: &safety_table(region, 2.0, "never"),
        may_fall_short: true,
        ..LabSpec::default()
    });
    assert_stopped_for_good(&run.messages, "region");
}

/// A standoff breach (min standoff 9 m > R_des: the circle itself breaches it) stops commanding.
#[test]
fn standoff_breach_stops_commanding() {
    // Latched on the way in, so the vehicle never circles: the run says so and exits 1.
    let run = lab_run_with(&LabSpec {
        scale: 40.0,
        duration: 300.0,
        executive_extra: &safety_table(REGION_ALL, 9.0, "never"),
        falls_short: true,
        ..LabSpec::default()
    });
    let short = shortfall(&run.messages).expect("a shortfall event");
    // Commanded, then held for good: never circled, with the periods the breach held.
    assert_eq!(short.kind, "never_circled", "{}", short.message);
    assert!(
        short.number("held_periods").is_some_and(|n| n > 20.0),
        "{}",
        short.message
    );
    assert_stopped_for_good(&run.messages, "standoff");
}

/// A latched breach (resume = "never") of kind `what`: only stops after it
/// (from a period and a half on), over more than 20 periods.
fn assert_stopped_for_good(messages: &[telemetry::read::LogMessage], what: &str) {
    let (raised, _) = breach_window(messages, what);
    let after: Vec<(f64, String)> = commands(messages)
        .into_iter()
        .filter(|(t, k)| *t > raised + 1.5 && k != "stop")
        .collect();
    assert!(
        after.is_empty(),
        "commanded after the latched breach: {after:?}"
    );
    let periods_after = commands(messages)
        .iter()
        .filter(|(t, _)| *t > raised + 1.5)
        .count();
    assert!(
        periods_after > 20,
        "only {periods_after} periods after the breach"
    );
}

/// SIGKILL mid-run: everything older than one wall second before the kill is in the file.
/// SIGTERM: the executive stops commanding, closes the log with its summary and exits 0.
#[test]
fn sigkill_loses_at_most_a_second_and_sigterm_closes_the_log() {
    for signal in ["KILL", "TERM"] {
        let dir = tempfile::tempdir().expect("tempdir");
        let scale = 20.0;
        let (_sim, vehicles) = spawn_sim(1, scale, 30.0, dir.path(), &[]);
        let path = dir.path().join("mission.toml");
        let config = lab_config("", VEHICLE_0, "", &real_vehicle(0, &vehicles[0].tcp, None));
        std::fs::write(&path, config).expect("write config");
        let logs = dir.path().join("logs");
        let epoch = unix_now();
        let mut run = spawn_run(&path, 0, scale, 600.0, &logs, epoch, &[]);
        std::thread::sleep(Duration::from_secs(4));
        let killed_at = lab_utc(epoch, scale);
        let status = std::process::Command::new("kill")
            .args([format!("-{signal}"), run.pid().to_string()])
            .status()
            .expect("kill");
        assert!(status.success());
        let exit = run.wait_for(Duration::from_secs(10));
        let (messages, report) = read_log(&logs);
        let control: Vec<f64> = messages
            .iter()
            .filter(|m| &*m.topic == "/control")
            .map(|m| m.log_time_s())
            .collect();
        let last = control.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        assert!(
            last >= killed_at - scale * 1.0,
            "SIG{signal}: last control record at {last:.1} s, killed at {killed_at:.1} s (mission)"
        );
        // Nothing lost before that: periods follow the frontseat's answers (at least 0.75 s
        // apart, at most 1.75 s without one), so a gap of 2.5 s or more means lost records.
        for w in control.windows(2) {
            assert!(
                w[1] - w[0] < 2.5,
                "gap in /control: {:.2} -> {:.2}",
                w[0],
                w[1]
            );
        }
        if signal == "TERM" {
            assert!(exit.success(), "SIGTERM exit {exit:?}");
            assert!(
                report.complete,
                "SIGTERM: log not closed with its summary: {report:?}"
            );
            assert!(
                commands(&messages).last().is_some_and(|(_, k)| k == "stop")
                    || events(&messages)
                        .iter()
                        .any(|(_, e)| e.kind == "stopping" && e.message.contains("shutdown"))
            );
        } else {
            assert!(
                !report.complete,
                "a killed run cannot have written its summary"
            );
        }
    }
}
