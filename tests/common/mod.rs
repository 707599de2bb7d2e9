//! Helpers for the end-to-end tests: spawn `circum uvc-sim` and `circum run` as child processes
//! over loopback, bounded in time, killed on drop; read the simulator's truth and the MCAP log.

#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use replay::read::{read_all, LogMessage, ReadReport};

pub const BIN: &str = env!("CARGO_BIN_EXE_circum");

/// A child process killed (and reaped) when dropped, so a failing test leaves nothing behind.
pub struct Proc(pub Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

impl Proc {
    /// Waits at most `limit` for the process to exit.
    pub fn wait_for(&mut self, limit: Duration) -> ExitStatus {
        let until = Instant::now() + limit;
        loop {
            if let Some(s) = self.0.try_wait().expect("try_wait") {
                return s;
            }
            assert!(
                Instant::now() < until,
                "process did not exit within {limit:?}"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    pub fn pid(&self) -> u32 {
        self.0.id()
    }
}

/// One simulated vehicle as the simulator announced it.
#[derive(Debug, Clone)]
pub struct SimVehicle {
    pub name: String,
    pub tcp: String,
    pub truth: PathBuf,
}

/// Starts `circum uvc-sim` on OS-assigned ports and waits for its `listening` lines.
pub fn spawn_sim(
    n: usize,
    scale: f64,
    stop_after_s: f64,
    dir: &Path,
    extra: &[String],
) -> (Proc, Vec<SimVehicle>) {
    let mut cmd = Command::new(BIN);
    cmd.args(["uvc-sim", "--port", "0", "--start-in-mission"])
        .args(["--time-scale", &scale.to_string()])
        .args(["--stop-after", &stop_after_s.to_string()])
        .arg("--truth-dir")
        .arg(dir)
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::null());
    let mut child = cmd.spawn().expect("spawn uvc-sim");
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
    let mut vehicles = Vec::new();
    let until = Instant::now() + Duration::from_secs(20);
    while vehicles.len() < n {
        let left = until.saturating_duration_since(Instant::now());
        let line = rx
            .recv_timeout(left)
            .expect("uvc-sim printed no listening line in 20 s");
        if let Some(rest) = line.strip_prefix("listening ") {
            let field = |k: &str| {
                rest.split(' ')
                    .find_map(|f| f.strip_prefix(&format!("{k}=")).map(str::to_string))
            };
            vehicles.push(SimVehicle {
                name: field("vehicle").expect("vehicle="),
                tcp: field("tcp").expect("tcp="),
                truth: PathBuf::from(field("truth").expect("truth=")),
            });
        }
    }
    (proc, vehicles)
}

/// Starts `circum run CONFIG --vehicle ID`.
pub fn spawn_run(
    config: &Path,
    vehicle: u32,
    scale: f64,
    duration: f64,
    log_dir: &Path,
    epoch_unix: f64,
    envs: &[(&str, &str)],
) -> Proc {
    let mut cmd = Command::new(BIN);
    cmd.arg("run")
        .arg(config)
        .args(["--vehicle", &vehicle.to_string()])
        .args(["--time-scale", &scale.to_string()])
        .args(["--duration", &duration.to_string()])
        .arg("--log-dir")
        .arg(log_dir)
        .args(["--epoch-unix", &format!("{epoch_unix:.6}")])
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    for (k, v) in envs {
        cmd.env(k, v);
    }
    Proc(cmd.spawn().expect("spawn circum run"))
}

pub fn unix_now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .expect("clock after 1970")
        .as_secs_f64()
}

/// One row of the simulator's ground truth.
#[derive(Debug, Clone, Copy)]
pub struct TruthRow {
    pub t: f64,
    pub x: f64,
    pub y: f64,
    pub motor: u32,
}

pub fn read_truth(path: &Path) -> Vec<TruthRow> {
    let text = std::fs::read_to_string(path).expect("truth csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("no column {name}"))
    };
    let (ct, cx, cy, cm) = (col("t"), col("x"), col("y"), col("motor"));
    lines
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            Some(TruthRow {
                t: f.get(ct)?.parse().ok()?,
                x: f.get(cx)?.parse().ok()?,
                y: f.get(cy)?.parse().ok()?,
                motor: f.get(cm)?.parse().ok()?,
            })
        })
        .collect()
}

/// The rows while the executive was commanding thrust, less the last `tail_s` (its release).
pub fn commanded_rows(rows: &[TruthRow], tail_s: f64) -> Vec<TruthRow> {
    let end = rows
        .iter()
        .filter(|r| r.motor != 128)
        .map(|r| r.t)
        .fold(f64::NEG_INFINITY, f64::max);
    rows.iter()
        .copied()
        .filter(|r| r.t <= end - tail_s)
        .collect()
}

pub fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (
        m,
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt(),
    )
}

/// The single log file a run wrote in `dir`.
pub fn log_file(dir: &Path) -> PathBuf {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("log dir")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    files.sort();
    files.pop().expect("an .mcap file")
}

pub fn read_log(dir: &Path) -> (Vec<LogMessage>, ReadReport) {
    let (_, messages, report) = read_all(log_file(dir)).expect("read log");
    (messages, report)
}

/// The JSON bodies on one topic.
pub fn topic(messages: &[LogMessage], name: &str) -> Vec<serde_json::Value> {
    messages
        .iter()
        .filter(|m| &*m.topic == name)
        .filter_map(|m| m.decode().ok())
        .collect()
}

/// The `/events` messages as (log time, name, message).
pub fn events(messages: &[LogMessage]) -> Vec<(f64, String, String)> {
    messages
        .iter()
        .filter(|m| &*m.topic == "/events")
        .filter_map(|m| {
            let v: serde_json::Value = m.decode().ok()?;
            Some((
                m.log_time_s(),
                v["name"].as_str()?.to_string(),
                v["message"].as_str()?.to_string(),
            ))
        })
        .collect()
}

/// The `/command` kinds with their log times.
pub fn commands(messages: &[LogMessage]) -> Vec<(f64, String)> {
    messages
        .iter()
        .filter(|m| &*m.topic == "/command")
        .filter_map(|m| {
            let v: serde_json::Value = m.decode().ok()?;
            Some((m.log_time_s(), v["kind"].as_str()?.to_string()))
        })
        .collect()
}

/// The lab mission (one target at (20, 10), R_des 8 m, Table 1 field gains): `vehicles` are the
/// `[[vehicles]]` tables, `exec_vehicles` the `[[executive.vehicles]]` ones, `executive_extra`
/// more `[executive.*]` tables.
pub fn lab_config(
    formation_extra: &str,
    vehicles: &str,
    executive_extra: &str,
    exec_vehicles: &str,
) -> String {
    format!(
        r#"name = "e2e"
duration = 600.0
seed = 1

[control]
k_rho = 0.1
k_beta = 0.4
k_gamma = 0.5
v_nom = 0.56
v_min = 0.3
v_max = 0.8
dt = 1.0

[formation]
radius = 8.0
direction = "clockwise"
tau = 0
rho_o = 3.0
wait_timeout = 120.0
{formation_extra}

[[targets]]
points = [[20.0, 10.0]]

{vehicles}

[executive]
origin = {{ lat_deg = 40.3378, lon_deg = -74.6336, alt_m = 0.0 }}
fix_latency_s = 1.0

[executive.estimator]
kind = "kalman"
turn_rate_noise = 1e-3
fuse_commands = true

{executive_extra}

{exec_vehicles}
"#
    )
}

/// Vehicle 0 of the mission at (0, 0) heading north (uvc-sim's default start).
pub const VEHICLE_0: &str =
    "[[vehicles]]\nid = 0\npose = { x = 0.0, y = 0.0, theta = 1.5707963 }\n";

/// The executive's table of a real vehicle on `tcp`.
pub fn real_vehicle(id: u32, tcp: &str, fleet: Option<&str>) -> String {
    let fleet = fleet
        .map(|a| format!("fleet_address = \"{a}\"\n"))
        .unwrap_or_default();
    format!(
        "[[executive.vehicles]]\nid = {id}\nfrontseat = {{ transport = {{ kind = \"tcp\", address = \"{tcp}\" }} }}\n{fleet}"
    )
}
