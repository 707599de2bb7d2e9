//! `circum replay` and `circum calibrate` as a user runs them: exit codes, stdout, stderr.

use std::path::{Path, PathBuf};
use std::process::Command;

use estimation::geodesy::{Enu, Geodetic, LocalFrame};
use telemetry::testing::{CircleRun, SteppedCircleRun, ORIGIN};
use telemetry::LocationFix;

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
    let frame = LocalFrame::new(Geodetic::new(ORIGIN.lat_deg, ORIGIN.lon_deg, 0.0)).unwrap();
    let run = CircleRun {
        vehicle: "iver-1",
        order: 0,
        radius: 6.75,
        phi0: 0.3,
        w: 0.08,
        seconds: 200,
        leader: None,
    };
    run.write(dir, CONFIG, 4096, |t, x, y| {
        let g = frame.to_geodetic(&Enu { e: x, n: y, u: 0.0 });
        LocationFix::new(t, g.lat_deg, g.lon_deg, 0.0)
    })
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

/// The follower of a pi/2 formation, 1.5 m outside then 0.5 m inside, beta +0.3 then -0.1, its
/// leader pi/2 + 0.2 then pi/2 - 0.1 ahead (100 s each): |rho| 1.0, |beta| 0.2, our gamma
/// pi/2 + 0.05 = 1.6208 and the paper's -1.6208; signed rho -0.5 and beta 0.1.
#[test]
fn stats_convention_paper_prints_the_papers_signs_and_lists_each_difference() {
    let dir = tempfile::tempdir().unwrap();
    let config = CONFIG.replace(
        "rho_o = 3.0",
        "rho_o = 3.0\nphase_offset = 1.5707963267948966",
    ) + "[[vehicles]]\nid = 2\n";
    let frame = LocalFrame::new(Geodetic::new(ORIGIN.lat_deg, ORIGIN.lon_deg, 0.0)).unwrap();
    let log = SteppedCircleRun {
        vehicle: "iver-2",
        order: 1,
        leader: 1,
        phi0: 0.7,
        w: 0.06,
        seconds: 200,
        switch_s: 100.0,
        radius: [9.5, 7.5],
        beta: [0.3, -0.1],
        lead: [
            std::f64::consts::FRAC_PI_2 + 0.2,
            std::f64::consts::FRAC_PI_2 - 0.1,
        ],
    }
    .write(dir.path(), &config, |t, x, y| {
        let g = frame.to_geodetic(&Enu { e: x, n: y, u: 0.0 });
        LocationFix::new(t, g.lat_deg, g.lon_deg, 0.0)
    });
    let log = log.to_str().unwrap();
    let row = |table: &str| {
        let line = table.lines().find(|l| l.starts_with("t ")).unwrap_or("");
        line.split_whitespace()
            .map(String::from)
            .collect::<Vec<_>>()
    };
    // Test, vehicle, samples, rho_avg, sigma_rho, beta_avg, sigma_beta, gamma_avg, sigma_gamma
    let (code, ours, err) = circum(&["replay", "stats", log, "--name", "t"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        row(&ours)[3..],
        ["-0.5000", "1.0000", "0.1000", "0.2000", "1.6208", "0.1500"],
        "{ours}"
    );
    let (code, paper, err) = circum(&[
        "replay",
        "stats",
        log,
        "--name",
        "t",
        "--convention",
        "paper",
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        row(&paper)[3..],
        ["1.0000", "0.5000", "0.2000", "0.1000", "-1.6208", "0.1500"],
        "{paper}"
    );
    // one header line per difference, each naming its columns
    for columns in [
        "rho_avg, sigma_rho: of |rho|",
        "beta_avg, sigma_beta: of |beta|",
        "gamma_avg: sign flipped",
    ] {
        assert!(
            paper
                .lines()
                .any(|l| l.starts_with('#') && l.contains(columns)),
            "{columns}: {paper}"
        );
    }
    assert!(!ours.contains("|rho|"), "{ours}");
    let (code, _, err) = circum(&["replay", "stats", log, "--abs", "--convention", "paper"]);
    assert_eq!(code, 2, "--abs with --convention paper: {err}");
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
