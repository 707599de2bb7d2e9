//! `circum bench-check --yes` end to end against `circum uvc-sim` over loopback 127.0.0.1,
//! under profiles that differ on every open point: the report names the profile the simulator
//! ran, the profile file it writes is one the simulator loads back, and the MCAP log holds the
//! bytes both ways. Every process is bounded in time and killed on drop.

mod common;

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use common::{Proc, BIN};

/// Vehicle seconds per wall second, for the simulator and the session alike.
const SCALE: &str = "10";

/// `circum uvc-sim` with one vehicle under `profile` (a name or a file), no mission running:
/// the process and its frontseat's address.
fn spawn_sim(profile: &str) -> (Proc, String) {
    let mut child = Command::new(BIN)
        .args(["uvc-sim", "--port", "0", "--time-scale", SCALE])
        .args(["--stop-after", "120", "--profile", profile])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn uvc-sim");
    let stdout = child.stdout.take().expect("stdout");
    let proc = Proc(child);
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let until = Instant::now() + Duration::from_secs(20);
    loop {
        let left = until.saturating_duration_since(Instant::now());
        let line = rx
            .recv_timeout(left)
            .expect("uvc-sim printed no listening line in 20 s");
        if let Some(tcp) = line
            .split(' ')
            .find_map(|f| f.strip_prefix("tcp=").map(str::to_string))
        {
            return (proc, tcp);
        }
    }
}

/// `circum bench-check --yes` against `tcp`: (exit code, stdout, stderr), bounded by 90 s.
fn bench_check(tcp: &str, dir: &std::path::Path) -> (Option<i32>, String, String) {
    let logs = dir.join("logs").display().to_string();
    let profile = dir.join("profile.toml").display().to_string();
    let args = [
        "bench-check",
        "--tcp",
        tcp,
        "--mission",
        "backseat.mis",
        "--yes",
        "--time-scale",
        SCALE,
        "--log-dir",
        &logs,
        "--profile-out",
        &profile,
    ];
    common::circum_in(dir, &args, Duration::from_secs(90))
}

#[test]
fn the_report_names_the_profile_the_simulator_ran() {
    for profile in [
        "park_ignore_by_name",
        "hold_course_restart_by_position",
        "stop_restart_by_name",
    ] {
        let dir = tempfile::tempdir().expect("tempdir");
        let (_sim, tcp) = spawn_sim(profile);
        assert!(tcp.starts_with("127.0.0.1:"), "{tcp}");
        let (code, out, err) = bench_check(&tcp, dir.path());
        assert_eq!(code, Some(0), "{profile}: stdout {out}\nstderr {err}");
        assert!(
            out.contains(&format!("\nprofile: {profile}\n")),
            "{profile} not named in {out}"
        );
        assert!(out.contains("step 12 of 12: "), "{out}");
        let written = dir.path().join("profile.toml");
        let text = std::fs::read_to_string(&written).expect("the profile file");
        assert!(text.contains(&format!("name = \"{profile}\"")), "{text}");
        // The simulator loads the file it wrote: the next session names the same profile.
        let again = tempfile::tempdir().expect("tempdir");
        let (_sim2, tcp2) = spawn_sim(written.to_str().expect("utf-8 path"));
        let (code, out, err) = bench_check(&tcp2, again.path());
        assert_eq!(
            code,
            Some(0),
            "{profile} from its file: stdout {out}\nstderr {err}"
        );
        assert!(out.contains(&format!("\nprofile: {profile}\n")), "{out}");

        // Every byte both ways is in the MCAP log.
        let (messages, report) = common::read_log(&dir.path().join("logs"));
        assert!(report.is_clean(), "{report:?}");
        let text_of = |topic: &str| -> String {
            common::topic(&messages, topic)
                .iter()
                .filter_map(|v| v["text"].as_str().map(str::to_string))
                .collect()
        };
        let tx = text_of("/frontseat/tx");
        let rx = text_of("/frontseat/rx");
        assert!(tx.contains("$OMSTART,1,1,1,0,backseat.mis*"), "{tx}");
        assert!(tx.contains("$OSD,S*"), "{tx}");
        assert!(rx.contains("$ACK,3,0,0*"), "{rx}");
        assert!(rx.contains("$OSI,"), "{rx}");
    }
}

#[test]
fn a_frontseat_that_is_not_there_is_named() {
    // A port nobody listens on: bound then released.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port();
    let dir = tempfile::tempdir().expect("tempdir");
    let (code, _, err) = bench_check(&format!("127.0.0.1:{port}"), dir.path());
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains(&format!("tcp 127.0.0.1:{port}")), "{err}");
    assert!(!dir.path().join("profile.toml").exists());
}
