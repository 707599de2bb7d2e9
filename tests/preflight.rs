//! `circum preflight` end to end: the shipped lab mission against a simulated Iver2 frontseat
//! (`circum uvc-sim` on a loopback port) is GO; a key file others can read, a region that leaves
//! out the launch point, a silent frontseat and a closed port are NO-GO with the reason and a
//! non-zero exit. Loopback only; every run and every wait is bounded.

mod common;

use std::net::TcpListener;
use std::os::unix::fs::PermissionsExt as _;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{spawn_sim, Proc, BIN};

/// A preflight waits at most 5 s for the frontseat and 5 s for each clock probe.
const RUN_LIMIT: Duration = Duration::from_secs(60);

/// The simulator outlives every test that uses it, and then exits by itself.
const SIM_STOP_AFTER_S: f64 = 120.0;

struct Outcome {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

impl Outcome {
    /// The line of item `name`, which must be there.
    fn item(&self, name: &str) -> &str {
        self.stdout
            .lines()
            .find(|l| {
                l.get(6..)
                    .is_some_and(|rest| rest.starts_with(&format!("{name} ")))
            })
            .unwrap_or_else(|| panic!("no {name:?} line in:\n{}", self.stdout))
    }

    fn assert_item(&self, verdict: &str, name: &str, says: &[&str]) {
        let line = self.item(name);
        assert!(
            line.starts_with(&format!("{verdict:<5} {name} ")),
            "{name}: wanted {verdict}: {line}\n{}",
            self.stdout
        );
        for s in says {
            assert!(line.contains(s), "{name}: wanted {s:?} in: {line}");
        }
    }
}

fn preflight(dir: &Path, config: &Path, extra: &[&str], envs: &[(&str, &str)]) -> Outcome {
    let (out, err) = (dir.join("stdout.txt"), dir.join("stderr.txt"));
    let mut cmd = Command::new(BIN);
    cmd.arg("preflight")
        .arg(config)
        .args(["--vehicle", "0", "--log-dir"])
        .arg(dir.join("logs"))
        .args(extra)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&out).expect("stdout file"))
        .stderr(std::fs::File::create(&err).expect("stderr file"));
    for (k, v) in envs {
        cmd.env(k, v);
    }
    let status = Proc(cmd.spawn().expect("start circum preflight")).wait_for(RUN_LIMIT);
    Outcome {
        code: status.code(),
        stdout: std::fs::read_to_string(&out).unwrap_or_default(),
        stderr: std::fs::read_to_string(&err).unwrap_or_default(),
    }
}

/// `configs/lab-one-vehicle.toml` with its frontseat moved to `tcp`, written into `dir`.
fn shipped_lab_config(
    dir: &Path,
    tcp: &str,
    edit: impl Fn(String) -> String,
) -> std::path::PathBuf {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/lab-one-vehicle.toml");
    let text = std::fs::read_to_string(&shipped).expect("read the shipped lab config");
    assert!(
        text.contains("127.0.0.1:5000"),
        "the shipped frontseat address moved"
    );
    let path = dir.join("lab.toml");
    std::fs::write(&path, edit(text.replace("127.0.0.1:5000", tcp))).expect("write config");
    path
}

#[test]
fn the_shipped_lab_mission_is_go_against_a_simulated_frontseat() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (_sim, vehicles) = spawn_sim(1, 1.0, SIM_STOP_AFTER_S, dir.path(), &[]);
    let config = shipped_lab_config(dir.path(), &vehicles[0].tcp, |t| t);
    let o = preflight(dir.path(), &config, &[], &[]);
    assert_eq!(o.code, Some(0), "{}\n{}", o.stdout, o.stderr);
    o.assert_item("GO", "config", &["1 vehicle(s)", "600 s at dt 1 s"]);
    o.assert_item("GO", "envelope", &["region of 4 vertices", "1800 s"]);
    o.assert_item("GO", "fleet key", &["no key is used"]);
    o.assert_item("GO", "log dir", &["(created): writable", "needs 3.8 MB"]);
    o.assert_item(
        "GO",
        "frontseat",
        &[
            &vehicles[0].tcp,
            "$C after",
            "$OSI after",
            "mode N (accepts commands)",
        ],
    );
    o.assert_item(
        "GO",
        "units",
        &["Remote Helm 5: $OMS depth in metres, heading magnetic"],
    );
    o.assert_item("GO", "start in region", &["(0.0, 0.0) m ENU", "is inside"]);
    o.assert_item(
        "GO",
        "fix in region",
        &["first fix", "m from the configured start"],
    );
    // The lab gains break eq. 21's real-eigenvalue bound: `circum check`'s warning, kept.
    o.assert_item("WARN", "stability", &["spectral radius", "warning: eq. 21"]);
    // This machine's clock may or may not be locked; a lone vehicle is never held by it.
    assert!(!o.item("clock").starts_with("NO-GO"), "{}", o.stdout);
    assert!(
        o.stdout
            .lines()
            .last()
            .unwrap_or("")
            .starts_with("preflight: GO (10 item(s)"),
        "{}",
        o.stdout
    );
    assert!(
        dir.path().join("logs").is_dir(),
        "the log dir was not created"
    );
}

/// The lab mission with a fleet link whose key comes from `key` (a TOML key line).
fn fleet_config(dir: &Path, tcp: &str, key: &str) -> std::path::PathBuf {
    shipped_lab_config(dir, tcp, |t| {
        let t = t.replace(
            "frontseat = { transport = { kind = \"tcp\"",
            "fleet_address = \"127.0.0.1:7460\"\nfrontseat = { transport = { kind = \"tcp\"",
        );
        format!("{t}\n[executive.fleet]\n{key}\n")
    })
}

#[test]
fn a_key_file_others_can_read_is_no_go_until_it_is_0600() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (_sim, vehicles) = spawn_sim(1, 1.0, SIM_STOP_AFTER_S, dir.path(), &[]);
    let key = dir.path().join("fleet.key");
    std::fs::write(&key, "0123456789abcdef0123456789abcdef\n").expect("write key");
    std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o644)).expect("chmod");
    let config = fleet_config(
        dir.path(),
        &vehicles[0].tcp,
        &format!("key_file = {:?}", key.display().to_string()),
    );
    let o = preflight(dir.path(), &config, &[], &[]);
    assert_eq!(o.code, Some(1), "{}\n{}", o.stdout, o.stderr);
    o.assert_item("NO-GO", "fleet key", &["has mode 0644", "chmod 600"]);
    assert!(o.stderr.contains("NO-GO on"), "{}", o.stderr);
    assert!(o.stderr.contains("fleet key"), "{}", o.stderr);

    std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o600)).expect("chmod");
    let o = preflight(dir.path(), &config, &["--frontseat-wait-s", "0"], &[]);
    o.assert_item("GO", "fleet key", &["mode 0600", "32 bytes"]);
    o.assert_item("WARN", "frontseat", &["--frontseat-wait-s 0"]);

    std::fs::remove_file(&key).expect("rm key");
    let o = preflight(dir.path(), &config, &["--frontseat-wait-s", "0"], &[]);
    assert_eq!(o.code, Some(1), "{}", o.stdout);
    o.assert_item("NO-GO", "fleet key", &["No such file"]);
}

#[test]
fn a_key_from_the_environment_must_be_set() {
    let dir = tempfile::tempdir().expect("tempdir");
    let var = "CIRCUM_PREFLIGHT_TEST_KEY";
    let config = fleet_config(dir.path(), "127.0.0.1:9", &format!("key_env = {var:?}"));
    let wait0 = ["--frontseat-wait-s", "0"];
    let set = preflight(
        dir.path(),
        &config,
        &wait0,
        &[(var, "0123456789abcdef0123456789abcdef")],
    );
    set.assert_item("GO", "fleet key", &[var, "set, 32 bytes"]);
    let unset = preflight(dir.path(), &config, &wait0, &[]);
    assert_eq!(unset.code, Some(1), "{}", unset.stdout);
    unset.assert_item("NO-GO", "fleet key", &[var, "not set"]);
}

#[test]
fn a_region_that_leaves_out_the_launch_point_is_no_go() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (_sim, vehicles) = spawn_sim(1, 1.0, SIM_STOP_AFTER_S, dir.path(), &[]);
    // The shipped box moved 0.02 deg (2.2 km) north: the origin, the start and the simulated
    // vehicle's fix are all south of it.
    let config = shipped_lab_config(dir.path(), &vehicles[0].tcp, |t| {
        let t = t
            .replace("40.3328", "40.3528")
            .replace("40.3428", "40.3628");
        assert!(
            t.contains("[[40.3528, -74.6401]"),
            "the shipped region moved"
        );
        t
    });
    let o = preflight(dir.path(), &config, &[], &[]);
    assert_eq!(o.code, Some(1), "{}\n{}", o.stdout, o.stderr);
    o.assert_item(
        "NO-GO",
        "start in region",
        &[
            "(40.3378000, -74.6336000)",
            "is outside the region",
            "lat 40.3528 to 40.3628",
        ],
    );
    o.assert_item(
        "NO-GO",
        "fix in region",
        &["first fix", "is outside the region"],
    );
    o.assert_item("GO", "frontseat", &["$OSI after"]);
    assert!(
        o.stderr
            .contains("NO-GO on 2 of 10 item(s): start in region, fix in region"),
        "{}",
        o.stderr
    );
}

#[test]
fn a_silent_or_closed_frontseat_is_no_go_within_the_wait() {
    let dir = tempfile::tempdir().expect("tempdir");
    // A listener that accepts (the kernel does, into its backlog) and never says a word.
    let silent = TcpListener::bind("127.0.0.1:0").expect("bind");
    let address = silent.local_addr().expect("address").to_string();
    let config = shipped_lab_config(dir.path(), &address, |t| t);
    let started = Instant::now();
    let o = preflight(dir.path(), &config, &["--frontseat-wait-s", "1.5"], &[]);
    let took = started.elapsed();
    assert_eq!(o.code, Some(1), "{}\n{}", o.stdout, o.stderr);
    o.assert_item("NO-GO", "frontseat", &["no $C or $OSI", "$OSD poll(s)"]);
    o.assert_item(
        "WARN",
        "fix in region",
        &["no fix from the frontseat in 1.5 s"],
    );
    // The wait plus two bounded clock probes and the start-up, well under the limit.
    assert!(took < Duration::from_secs(20), "took {took:?}");
    drop(silent);

    // The port now refuses connections.
    let o = preflight(dir.path(), &config, &["--frontseat-wait-s", "1.5"], &[]);
    assert_eq!(o.code, Some(1), "{}", o.stdout);
    o.assert_item("NO-GO", "frontseat", &[&address, "cannot open"]);
}

#[test]
fn a_refused_mission_is_no_go_with_its_problems() {
    let dir = tempfile::tempdir().expect("tempdir");
    let config = shipped_lab_config(dir.path(), "127.0.0.1:9", |t| {
        t.replace("k_rho = 0.1", "k_rho = -0.1")
    });
    let o = preflight(dir.path(), &config, &[], &[]);
    assert_eq!(o.code, Some(1), "{}", o.stdout);
    o.assert_item("NO-GO", "config", &["control.k_rho"]);
    o.assert_item("NO-GO", "frontseat", &["not checked"]);
    let o = preflight(dir.path(), &config, &["--frontseat-wait-s", "-1"], &[]);
    assert_eq!(o.code, Some(1));
    assert!(o.stderr.contains("--frontseat-wait-s -1"), "{}", o.stderr);
}
