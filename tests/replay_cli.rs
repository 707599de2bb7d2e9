//! `circum replay` and `circum calibrate` as a user runs them: exit codes, stdout, stderr.

use std::f64::consts::FRAC_PI_2;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, UNIX_EPOCH};

use estimation::geodesy::{Enu, Geodetic, LocalFrame};
use telemetry::write::{GeoOrigin, LogCompression, LogConfig, LogWriter, RunInfo};
use telemetry::*;

const CONFIG: &str = r#"duration = 600.0
[control]
k_rho = 0.1
k_beta = 0.4
k_gamma = 0.5
v_nom = 0.56
v_min = 0.3
v_max = 0.8
dt = 0.5
[formation]
radius = 8.0
rho_o = 3.0
[[targets]]
points = [[0.0, 0.0]]
[[vehicles]]
id = 1
"#;

/// A vehicle 1.25 m inside the 8 m circle for 200 s, heading tangent: rho = 1.25, beta = 0.
fn circle_log(dir: &Path) -> PathBuf {
    let origin = GeoOrigin {
        lat_deg: 40.3367,
        lon_deg: -74.6606,
        alt_m: 0.0,
    };
    let frame = LocalFrame::new(Geodetic::new(origin.lat_deg, origin.lon_deg, 0.0)).unwrap();
    let mut w = LogWriter::create(
        LogConfig {
            dir: dir.to_path_buf(),
            sync: false,
            chunk_bytes: 4096,
            compression: LogCompression::None,
            ..LogConfig::default()
        },
        RunInfo {
            vehicle: "iver-1".into(),
            start: UNIX_EPOCH + Duration::from_secs(1_797_000_000),
            config_toml: CONFIG.into(),
            origin,
        },
    )
    .unwrap();
    let set = TargetSet {
        t: 0.0,
        source: "config".into(),
        targets: vec![TargetPoint {
            x: 0.0,
            y: 0.0,
            theta: 0.0,
            v: 0.0,
            omega: 0.0,
        }],
    };
    w.write(0.0, 0.0, &set).unwrap();
    for k in 0..800 {
        let t = k as f64 * 0.25;
        let phi = 0.3 - 0.08 * t;
        let (x, y) = (6.75 * phi.cos(), 6.75 * phi.sin());
        let yaw = mission::geometry::wrap_pi(phi - FRAC_PI_2);
        if k % 4 == 0 {
            let c = ControlState {
                t,
                state: "circumnavigate".into(),
                target_index: Some(0),
                rho: None,
                beta: None,
                gamma: None,
                e: None,
                v: 0.5,
                omega: 0.0,
                order_index: Some(0),
                e_next: None,
                cluster: None,
                guard: None,
                compute_us: 1.0,
            };
            w.write(t, t, &c).unwrap();
        }
        w.write(
            t,
            t,
            &CompassHeading {
                t,
                compass_deg: 0.0,
                declination_deg: 0.0,
                yaw,
            },
        )
        .unwrap();
        if k % 4 == 2 {
            let g = frame.to_geodetic(&Enu { e: x, n: y, u: 0.0 });
            w.write(t + 0.3, t, &LocationFix::new(t, g.lat_deg, g.lon_deg, 0.0))
                .unwrap();
        }
    }
    w.finish().unwrap().files[0].clone()
}

fn circum(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_circum"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn stats_json_has_the_issue_shape_and_the_known_answer() {
    let dir = tempfile::tempdir().unwrap();
    let log = circle_log(dir.path());
    let (code, out, err) = circum(&[
        "replay",
        "stats",
        log.to_str().unwrap(),
        "--json",
        "--name",
        "circle",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let test = &v["tests"][0];
    let keys: Vec<&str> = test
        .as_object()
        .unwrap()
        .keys()
        .map(|k| k.as_str())
        .collect();
    let mut expected = vec![
        "name",
        "vehicle",
        "samples",
        "rho_avg",
        "sigma_rho",
        "beta_avg",
        "sigma_beta",
        "gamma_avg",
        "sigma_gamma",
    ];
    let mut sorted = keys.clone();
    sorted.sort();
    expected.sort();
    assert_eq!(sorted, expected);
    assert!(
        out.trim().starts_with(
            r#"{"tests":[{"name":"circle","vehicle":"iver-1","samples":200,"rho_avg":"#
        ),
        "{out}"
    );
    assert!((test["rho_avg"].as_f64().unwrap() - 1.25).abs() < 1e-6);
    assert!(test["beta_avg"].as_f64().unwrap().abs() < 1e-6);
    assert!(test["gamma_avg"].is_null() && test["sigma_gamma"].is_null());

    let (code, table, _) = circum(&["replay", "stats", log.to_str().unwrap(), "--name", "circle"]);
    assert_eq!(code, 0);
    assert!(
        table.contains("rho_avg (m)") && table.contains("1.2500") && !table.contains("gamma_avg"),
        "{table}"
    );
}

#[test]
fn a_truncated_log_still_gives_stats_and_says_what_was_skipped() {
    let dir = tempfile::tempdir().unwrap();
    let log = circle_log(dir.path());
    let bytes = std::fs::read(&log).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let (code, out, err) = circum(&["replay", "stats", cut.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("could not read"), "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let samples = v["tests"][0]["samples"].as_u64().unwrap();
    assert!(samples > 50 && samples < 200, "{samples}");
}

#[test]
fn bad_files_are_clean_errors_with_a_failing_exit() {
    let dir = tempfile::tempdir().unwrap();
    let text = dir.path().join("notes.mcap");
    std::fs::write(&text, "not a log\n").unwrap();
    // A minimal valid MCAP with another profile: magic, header, data end, footer, magic.
    let mut foreign = b"\x89MCAP0\r\n".to_vec();
    let mut header = Vec::new();
    for s in ["ros2", "someone else"] {
        header.extend((s.len() as u32).to_le_bytes());
        header.extend(s.as_bytes());
    }
    foreign.push(0x01);
    foreign.extend((header.len() as u64).to_le_bytes());
    foreign.extend(header);
    foreign.push(0x0F);
    foreign.extend(4u64.to_le_bytes());
    foreign.extend(0u32.to_le_bytes());
    foreign.push(0x02);
    foreign.extend(20u64.to_le_bytes());
    foreign.extend([0u8; 20]);
    foreign.extend(b"\x89MCAP0\r\n");
    let other = dir.path().join("ros.mcap");
    std::fs::write(&other, foreign).unwrap();
    for (path, says) in [(&text, "not an MCAP file"), (&other, "not a circum log")] {
        for cmd in [
            vec!["replay", "stats"],
            vec!["replay", "export", "--out", "x"],
            vec!["calibrate"],
        ] {
            let mut args = cmd.clone();
            args.push(path.to_str().unwrap());
            let (code, _, err) = circum(&args);
            assert_ne!(code, 0, "{args:?}");
            assert!(
                err.contains(says) && !err.contains("panicked"),
                "{args:?}: {err}"
            );
        }
    }
}

#[test]
fn export_and_plot_write_their_files() {
    let dir = tempfile::tempdir().unwrap();
    let log = circle_log(dir.path());
    let csv = dir.path().join("csv");
    let (code, _, err) = circum(&[
        "replay",
        "export",
        log.to_str().unwrap(),
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let fix = std::fs::read_to_string(csv.join("gps_fix.csv")).unwrap();
    let header = fix.lines().next().unwrap();
    assert!(
        // log_time, then the flattened fields (alphabetical: serde_json map order)
        header.starts_with("log_time,altitude,frame_id,latitude,longitude,position_covariance.0,"),
        "{header}"
    );
    assert!(header.contains("position_covariance.8"), "{header}");
    assert_eq!(fix.lines().count(), 1 + 200);
    let targets = std::fs::read_to_string(csv.join("targets.csv")).unwrap();
    assert!(targets.lines().next().unwrap().contains("targets.0.x"));

    let figs = dir.path().join("figs");
    let (code, out, err) = circum(&[
        "replay",
        "plot",
        log.to_str().unwrap(),
        "--out",
        figs.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(out.lines().count(), 2, "{out}");
    let files: Vec<&str> = out.lines().collect();
    assert!(
        files[0].ends_with("_iver-1_trajectory.png") && files[1].ends_with("_iver-1_errors.png"),
        "{out}"
    );
    assert!(files.iter().all(|f| Path::new(f).exists()));

    let (code, _, err) = circum(&["calibrate", log.to_str().unwrap()]);
    assert_ne!(code, 0);
    assert!(err.contains("no $OMP commands"), "{err}");
}
