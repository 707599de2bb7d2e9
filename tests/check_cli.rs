//! `circum check` on a shipped mission as a user runs it: the tau in use (configured or derived,
//! sec. 2.4) and the start test (our barrier or sec. 2.5's), each accepted and printed.

use std::process::Command;

const MISSION: &str = include_str!("../configs/fig3-stationary-cloud.toml");

/// Runs `circum check` on `text`; returns (exit code, stdout, stderr).
fn check(text: &str) -> (i32, String, String) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mission.toml");
    std::fs::write(&path, text).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_circum"))
        .arg("check")
        .arg(&path)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The mission with `from` replaced by `to` (the replacement must happen).
fn edited(from: &str, to: &str) -> String {
    assert!(MISSION.contains(from), "the mission lacks {from:?}");
    MISSION.replacen(from, to, 1)
}

#[test]
fn check_prints_the_tau_in_use_configured_or_derived() {
    let (code, out, err) = check(MISSION);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("tau = 5 steps of look-ahead (configured)"),
        "{out}"
    );
    // No tau and no omega_max: the Euler model's pi / dt turn gives ceil(1 / pi) = 1 step.
    let derived = edited("tau = 5 ", "# no tau ");
    let (code, out, err) = check(&derived);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("tau = 1 steps of look-ahead (derived"),
        "{out}"
    );
    // omega_max 0.5 rad/s at dt 0.1 s: ceil(1 / 0.05) = 20 steps.
    let limited = derived.replacen("rho_o = 2.0", "rho_o = 2.0\nomega_max = 0.5", 1);
    let (code, out, err) = check(&limited);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("tau = 20 steps of look-ahead (derived"),
        "{out}"
    );
}

#[test]
fn check_accepts_both_start_tests_and_prints_the_one_in_use() {
    let (code, out, err) = check(MISSION);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("start: all_waiting"), "{out}");
    let barrier = edited("rho_o = 2.0", "rho_o = 2.0\nstart_when = \"all_waiting\"");
    let (code, out, err) = check(&barrier);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("start: all_waiting"), "{out}");
    let paper = edited(
        "rho_o = 2.0",
        "rho_o = 2.0\nstart_when = \"all_close_to_centre\"",
    );
    let (code, out, err) = check(&paper);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("start: all_close_to_centre (sec. 2.5)")
            && out.contains("R_des + rho_o = 8 + 2 m"),
        "{out}"
    );
    // The cloud spreads about 10 m, so its boundary points lie beyond 10 m of the centre.
    assert!(
        out.contains("warning: formation.start_when") && out.contains("only wait_timeout"),
        "{out}"
    );
    let (code, _, err) = check(&edited(
        "rho_o = 2.0",
        "rho_o = 2.0\nstart_when = \"paper\"",
    ));
    assert_eq!(code, 1, "a misspelt start test is refused: {err}");
    assert!(err.contains("start_when") || err.contains("paper"), "{err}");
}
