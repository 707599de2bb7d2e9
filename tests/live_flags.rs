//! The live view's switches on the command line: `circum station --live ADDR|off` over the
//! station file's `[live]`, a bad address refused naming the flag (as `circum run --live` and
//! `circum demo --live` refuse it: exit 1); and the defaults, `circum demo` serving the view
//! unasked and `circum run` not. Loopback only, each process bounded in time.

mod common;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use common::{Proc, BIN};

/// Each process here runs about a second of wall time (a demo with its replay a few).
const WITHIN: Duration = Duration::from_secs(60);

struct Exit {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

/// Runs `circum args` in `dir` with `envs`, at most [`WITHIN`].
fn circum(dir: &Path, args: &[&str], envs: &[(&str, &str)]) -> Exit {
    let (out, err) = (dir.join("stdout.txt"), dir.join("stderr.txt"));
    let mut cmd = Command::new(BIN);
    cmd.args(args)
        .current_dir(dir)
        .env("RUST_LOG", "warn")
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&out).unwrap())
        .stderr(std::fs::File::create(&err).unwrap());
    for (k, v) in envs {
        cmd.env(k, v);
    }
    let status = Proc(cmd.spawn().expect("start circum")).wait_for(WITHIN);
    Exit {
        code: status.code(),
        stdout: std::fs::read_to_string(out).unwrap_or_default(),
        stderr: std::fs::read_to_string(err).unwrap_or_default(),
    }
}

const FLEET_KEY_ENV: (&str, &str) = (
    "CIRCUM_DEMO_FLEET_KEY",
    "live-flags-test-fleet-key-0123456789ab",
);

/// A station file beside the demo's mission, with `live` as its `[live]` table (or none).
fn station_file(dir: &Path, live: Option<&str>) -> String {
    std::fs::write(
        dir.join("mission.toml"),
        include_str!("../configs/demo.toml"),
    )
    .unwrap();
    let live = live.map_or(String::new(), |l| format!("[live]\n{l}\n"));
    let text = format!(
        "mission = \"mission.toml\"\n[fleet]\nbind = \"127.0.0.1:0\"\n{live}[log]\ndir = \"logs\"\nsync = false\n"
    );
    let path = dir.join("station.toml");
    std::fs::write(&path, text).unwrap();
    path.to_str().unwrap().to_string()
}

/// `circum station FILE --live ...`, two mission seconds at time scale 20.
fn station(dir: &Path, file: &str, live: &[&str]) -> Exit {
    let mut args = vec!["station", file, "--duration", "2", "--time-scale", "20"];
    args.extend_from_slice(live);
    circum(dir, &args, &[FLEET_KEY_ENV])
}

/// The station's start line says where the live view is: `live ws://ADDR` or `live off`.
fn station_live(e: &Exit) -> &str {
    let line = e
        .stdout
        .lines()
        .find(|l| l.starts_with("station listening:"))
        .unwrap_or_else(|| panic!("no start line: {}\n{}", e.stdout, e.stderr));
    line.rsplit_once(" live ").unwrap().1
}

#[test]
fn station_live_turns_the_files_view_off_or_serves_one_on_the_address_given() {
    let dir = tempfile::tempdir().unwrap();
    let with_live = station_file(dir.path(), Some("bind = \"127.0.0.1:0\""));

    let off = station(dir.path(), &with_live, &["--live", "off"]);
    assert_eq!(off.code, Some(0), "{}", off.stderr);
    assert_eq!(station_live(&off), "off");
    assert!(!off.stdout.contains("live: published"), "{}", off.stdout);

    let as_file = station(dir.path(), &with_live, &[]);
    assert_eq!(as_file.code, Some(0), "{}", as_file.stderr);
    assert!(station_live(&as_file).starts_with("ws://127.0.0.1:"));

    let without = station_file(dir.path(), None);
    let unasked = station(dir.path(), &without, &[]);
    assert_eq!(unasked.code, Some(0), "{}", unasked.stderr);
    assert_eq!(station_live(&unasked), "off");

    let asked = station(dir.path(), &without, &["--live", "127.0.0.1:0"]);
    assert_eq!(asked.code, Some(0), "{}", asked.stderr);
    let address = station_live(&asked);
    let port: u16 = address
        .strip_prefix("ws://127.0.0.1:")
        .unwrap_or_else(|| panic!("{address}"))
        .parse()
        .unwrap();
    assert_ne!(port, 0, "the port the OS chose is printed");
    assert!(asked.stdout.contains("live: published"), "{}", asked.stdout);
}

#[test]
fn station_live_refuses_what_is_no_address_naming_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let file = station_file(dir.path(), None);
    for bad in ["nonsense", "127.0.0.1", "127.0.0.1:99999", "on"] {
        let e = station(dir.path(), &file, &["--live", bad]);
        assert_eq!(e.code, Some(1), "--live {bad}: {}", e.stderr);
        let said =
            format!("error: --live \"{bad}\" must be an address such as 127.0.0.1:8765, or off");
        assert_eq!(e.stderr.trim_end(), said, "--live {bad}");
        assert!(!e.stdout.contains("station listening"), "{}", e.stdout);
    }
}

#[test]
fn the_demo_serves_the_view_unasked_and_a_vehicle_does_not() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let out = out.to_str().unwrap();
    // 200 mission s at 50x, 4 s of the fleet: long enough for every vehicle to reach its circle
    // (a demo that never circles is an error).
    let demo = circum(
        dir.path(),
        &[
            "demo",
            "--out",
            out,
            "--duration",
            "200",
            "--time-scale",
            "50",
        ],
        &[],
    );
    assert_eq!(demo.code, Some(0), "{}", demo.stderr);
    // The default address, or any free port when another demo holds it.
    assert!(
        demo.stdout
            .lines()
            .any(|l| l.trim().starts_with("live view ws://127.0.0.1:")),
        "{}",
        demo.stdout
    );
    assert!(
        demo.stdout.contains("live view: published"),
        "{}",
        demo.stdout
    );

    // A vehicle without [executive.live]: no view unless --live asks (the frontseat is not
    // there; the executive runs its duration without one, then says it never commanded).
    let vehicle = common::real_vehicle(0, "127.0.0.1:9", None);
    let config = dir.path().join("vehicle.toml");
    std::fs::write(
        &config,
        common::lab_config("", common::VEHICLE_0, "", &vehicle),
    )
    .unwrap();
    let config = config.to_str().unwrap();
    let logs = dir.path().join("logs");
    let logs = logs.to_str().unwrap();
    let run = |live: &[&str]| {
        let mut args = vec![
            "run",
            config,
            "--vehicle",
            "0",
            "--duration",
            "10",
            "--time-scale",
            "50",
            "--log-dir",
            logs,
        ];
        args.extend_from_slice(live);
        circum(dir.path(), &args, &[])
    };
    let unasked = run(&[]);
    assert_eq!(unasked.code, Some(1), "{}", unasked.stderr);
    assert!(
        unasked.stderr.contains("vehicle 0: never commanded in "),
        "{}",
        unasked.stderr
    );
    assert!(unasked.stdout.contains("periods "), "{}", unasked.stdout);
    assert!(!unasked.stdout.contains("live view"), "{}", unasked.stdout);
    let asked = run(&["--live", "127.0.0.1:0"]);
    assert_eq!(asked.code, Some(1), "{}", asked.stderr);
    assert!(
        asked
            .stdout
            .lines()
            .any(|l| l.starts_with("live view ws://127.0.0.1:")),
        "{}",
        asked.stdout
    );
}
