//! deploy/: `install.sh --dry-run` under a temporary prefix names every step and writes nothing;
//! its argument checks refuse a missing config or a bad name; the unit passes `systemd-analyze
//! verify` where that tool is installed (skipped, with the reason printed, where it is not).

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use common::{Proc, BIN};

const LIMIT: Duration = Duration::from_secs(60);

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Runs a command with a time bound: (exit code, stdout, stderr).
fn bounded(cmd: &mut Command, dir: &Path) -> (Option<i32>, String, String) {
    let (out, err) = (dir.join("out.txt"), dir.join("err.txt"));
    cmd.stdin(Stdio::null())
        .stdout(std::fs::File::create(&out).expect("stdout file"))
        .stderr(std::fs::File::create(&err).expect("stderr file"));
    let status = Proc(cmd.spawn().expect("spawn")).wait_for(LIMIT);
    (
        status.code(),
        std::fs::read_to_string(&out).unwrap_or_default(),
        std::fs::read_to_string(&err).unwrap_or_default(),
    )
}

fn install(dir: &Path, args: &[&str]) -> (Option<i32>, String, String) {
    let script = repo().join("deploy/install.sh");
    bounded(Command::new("bash").arg(script).args(args), dir)
}

#[test]
fn install_dry_run_names_every_step_and_writes_nothing() {
    let dir = tempfile::tempdir().expect("tempdir");
    let prefix = dir.path().join("root");
    let key = dir.path().join("fleet.key");
    std::fs::write(&key, "0123456789abcdef0123456789abcdef\n").expect("key");
    let config = repo().join("configs/lab-one-vehicle.toml");
    let (code, out, err) = install(
        dir.path(),
        &[
            "--dry-run",
            "--prefix",
            prefix.to_str().expect("utf-8 path"),
            "--config",
            config.to_str().expect("utf-8 path"),
            "--vehicle",
            "0",
            "--key-file",
            key.to_str().expect("utf-8 path"),
            "--binary",
            BIN,
        ],
    );
    assert_eq!(code, Some(0), "{out}\n{err}");
    let p = prefix.display();
    // On a machine that already has the user, the step says so instead.
    assert!(
        out.contains("+ useradd --system") || out.contains("circum exists"),
        "{out}"
    );
    for step in [
        format!("+ install -D -m 0755 {BIN} {p}/usr/local/bin/circum"),
        format!("{p}/etc/circum/lab-one-vehicle.toml"),
        format!("+ write 'CIRCUM_VEHICLE=0' to {p}/etc/circum/lab-one-vehicle.env"),
        format!("{p}/var/log/circum/lab-one-vehicle"),
        format!(
            "+ install -m 0600 -o circum -g circum {} {p}/etc/circum/fleet.key",
            key.display()
        ),
        format!("{p}/etc/systemd/system/circum@.service"),
        "+ systemctl daemon-reload".to_string(),
        "+ systemctl enable circum@lab-one-vehicle.service".to_string(),
        "circum preflight".to_string(),
    ] {
        assert!(out.contains(&step), "no step {step:?} in:\n{out}");
    }
    assert!(!prefix.exists(), "a dry run wrote under {p}");
}

#[test]
fn install_refuses_bad_arguments_with_the_value() {
    let dir = tempfile::tempdir().expect("tempdir");
    let config = repo().join("configs/lab-one-vehicle.toml");
    let config = config.to_str().expect("utf-8 path");
    for (args, says) in [
        (
            vec!["--dry-run", "--vehicle", "0"],
            "--config MISSION.toml is required",
        ),
        (
            vec![
                "--dry-run",
                "--config",
                "/nonexistent.toml",
                "--vehicle",
                "0",
            ],
            "/nonexistent.toml: no such file",
        ),
        (
            vec!["--dry-run", "--config", config, "--vehicle", "x1"],
            "--vehicle x1",
        ),
        (
            vec![
                "--dry-run",
                "--config",
                config,
                "--vehicle",
                "0",
                "--name",
                "a b",
            ],
            "--name a b",
        ),
        (vec!["--dry-run", "--bogus"], "unknown argument --bogus"),
    ] {
        let (code, out, err) = install(dir.path(), &args);
        assert!(
            matches!(code, Some(1) | Some(2)),
            "{args:?}: exit {code:?}\n{out}\n{err}"
        );
        assert!(err.contains(says), "{args:?}: wanted {says:?} in:\n{err}");
    }
}

#[test]
fn install_script_is_shellcheck_clean_where_shellcheck_is_installed() {
    let dir = tempfile::tempdir().expect("tempdir");
    let script = repo().join("deploy/install.sh");
    // `--version` only tells whether it is installed; the check itself runs bounded below.
    let probe = Command::new("shellcheck")
        .arg("--version")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status();
    if let Err(e) = probe {
        println!("skipped: shellcheck cannot be run here ({e})");
        return;
    }
    let (code, out, err) = bounded(Command::new("shellcheck").arg(&script), dir.path());
    assert_eq!(code, Some(0), "shellcheck:\n{out}\n{err}");
}

#[test]
fn the_unit_verifies_where_systemd_analyze_is_installed() {
    let dir = tempfile::tempdir().expect("tempdir");
    let unit = std::fs::read_to_string(repo().join("deploy/circum@.service")).expect("unit");
    for needed in [
        "User=circum",
        "SupplementaryGroups=dialout\n",
        "Restart=on-failure",
        "RestartSec=",
        "StartLimitIntervalSec=",
        "StartLimitBurst=",
        "ExecStartPre=/usr/local/bin/circum preflight /etc/circum/%i.toml --vehicle ${CIRCUM_VEHICLE}",
        "ExecStart=/usr/local/bin/circum run /etc/circum/%i.toml --vehicle ${CIRCUM_VEHICLE}",
        "NoNewPrivileges=yes",
        "ProtectSystem=strict",
        "ProtectHome=yes",
        "PrivateTmp=yes",
        "ReadWritePaths=/var/log/circum",
        "LogsDirectory=circum/%i",
        "StateDirectory=circum",
        "WorkingDirectory=/var/lib/circum",
        "DeviceAllow=char-ttyUSB rw",
    ] {
        assert!(unit.contains(needed), "the unit lacks {needed:?}");
    }
    if Command::new("systemd-analyze")
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_err()
    {
        println!("skipped systemd-analyze verify: systemd-analyze is not installed");
        return;
    }
    // verify wants an instance and checks that each Exec binary exists: an instance of the
    // unit with this build's binary in place of /usr/local/bin/circum, otherwise unchanged.
    let instance = dir.path().join("circum@lab.service");
    std::fs::write(&instance, unit.replace("/usr/local/bin/circum", BIN)).expect("write unit");
    let (code, out, err) = bounded(
        Command::new("systemd-analyze").arg("verify").arg(&instance),
        dir.path(),
    );
    // It exits 0 on a bad value (it ignores the line), so every word it says is a failure.
    assert_eq!(code, Some(0), "{out}\n{err}");
    assert!(
        err.trim().is_empty() && out.trim().is_empty(),
        "systemd-analyze verify:\n{out}\n{err}"
    );
}
