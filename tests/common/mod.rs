//! Helpers for the end-to-end tests: spawn `circum uvc-sim` and `circum run` as child processes
//! over loopback, bounded in time, killed on drop; read the simulator's truth and the MCAP log.

#![allow(dead_code)]

pub mod live_demo;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use telemetry::read::{read_all, LogMessage, ReadReport};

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
    spawn_run_to(
        config, vehicle, scale, duration, log_dir, epoch_unix, envs, None,
    )
}

/// `spawn_run`, with the executive's stdout (its log paths and message count) written to
/// `stdout` when given.
#[allow(clippy::too_many_arguments)]
pub fn spawn_run_to(
    config: &Path,
    vehicle: u32,
    scale: f64,
    duration: f64,
    log_dir: &Path,
    epoch_unix: f64,
    envs: &[(&str, &str)],
    stdout: Option<&Path>,
) -> Proc {
    run_command(
        config,
        vehicle,
        scale,
        duration,
        log_dir,
        Some(epoch_unix),
        envs,
        stdout,
    )
}

/// `circum run` at time scale 1 on the system's UTC: no `--epoch-unix`, as on a vehicle.
pub fn spawn_run_utc(
    config: &Path,
    vehicle: u32,
    duration: f64,
    log_dir: &Path,
    envs: &[(&str, &str)],
) -> Proc {
    run_command(config, vehicle, 1.0, duration, log_dir, None, envs, None)
}

#[allow(clippy::too_many_arguments)]
fn run_command(
    config: &Path,
    vehicle: u32,
    scale: f64,
    duration: f64,
    log_dir: &Path,
    epoch_unix: Option<f64>,
    envs: &[(&str, &str)],
    stdout: Option<&Path>,
) -> Proc {
    let out = match stdout {
        Some(path) => Stdio::from(std::fs::File::create(path).expect("create stdout file")),
        None => Stdio::null(),
    };
    let mut cmd = Command::new(BIN);
    cmd.arg("run")
        .arg(config)
        .args(["--vehicle", &vehicle.to_string()])
        .args(["--time-scale", &scale.to_string()])
        .args(["--duration", &duration.to_string()])
        .arg("--log-dir")
        .arg(log_dir);
    if let Some(epoch) = epoch_unix {
        cmd.args(["--epoch-unix", &format!("{epoch:.6}")]);
    }
    cmd.stdout(out).stderr(Stdio::null());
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

/// The lab's simulated UTC now, as `circum run --epoch-unix epoch --time-scale scale` reads it
/// (the time of its log records).
pub fn lab_utc(epoch: f64, scale: f64) -> f64 {
    epoch + (unix_now() - epoch) * scale
}

/// One row of the simulator's ground truth.
#[derive(Debug, Clone, Copy)]
pub struct TruthRow {
    pub t: f64,
    pub x: f64,
    pub y: f64,
    /// ENU yaw (rad).
    pub yaw: f64,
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
    let (ct, cx, cy, cw, cm) = (col("t"), col("x"), col("y"), col("yaw"), col("motor"));
    lines
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            Some(TruthRow {
                t: f.get(ct)?.parse().ok()?,
                x: f.get(cx)?.parse().ok()?,
                y: f.get(cy)?.parse().ok()?,
                yaw: f.get(cw)?.parse().ok()?,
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

/// The `/events` messages with their log times (readers key on `kind` and `numbers`).
pub fn events(messages: &[LogMessage]) -> Vec<(f64, telemetry::LogEvent)> {
    messages
        .iter()
        .filter(|m| &*m.topic == "/events")
        .map(|m| (m.log_time_s(), m.decode().expect("an /events message")))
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
        "[[executive.vehicles]]\nid = {id}\nfrontseat = {{ transport = {{ kind = \"tcp\", address = \"{tcp}\" }}, link = {{ remote_helm_version_major = 5, oms_heading_reference = \"magnetic\" }} }}\n{fleet}"
    )
}

/// Sends `signal` ("INT", "STOP", "CONT", ...) to a process with `kill`.
pub fn signal(pid: u32, signal: &str) {
    let status = Command::new("kill")
        .args([format!("-{signal}"), pid.to_string()])
        .status()
        .expect("kill");
    assert!(status.success(), "kill -{signal} {pid} failed");
}

/// An operating region around the whole lab mission (the origin and the target at (20, 10)).
pub const REGION_ALL: &str =
    "region = [[40.3370, -74.6346], [40.3370, -74.6320], [40.3390, -74.6320], [40.3390, -74.6346]]";

/// An `[executive.safety]` table: fix and heading stale after 4 s, peers after 10 s.
pub fn safety_table(region: &str, min_standoff: f64, resume: &str) -> String {
    safety_table_stale_after(region, min_standoff, resume, 4.0)
}

/// `safety_table` with the fix and heading staleness limits at `stale_s` mission seconds.
pub fn safety_table_stale_after(
    region: &str,
    min_standoff: f64,
    resume: &str,
    stale_s: f64,
) -> String {
    format!(
        "[executive.safety]\n{region}\nmin_standoff_m = {min_standoff}\nmax_mission_time_s = 100000.0\nfix_stale_s = {stale_s:?}\nheading_stale_s = {stale_s:?}\npeer_stale_s = 10.0\nresume = \"{resume}\"\n"
    )
}

/// The safety envelope's `/conditions` records with their log times.
pub fn safety_conditions(messages: &[LogMessage]) -> Vec<(f64, telemetry::Condition)> {
    messages
        .iter()
        .filter(|m| &*m.topic == "/conditions")
        .filter_map(|m| match m.telemetry().ok()? {
            telemetry::Telemetry::Condition(c) if c.source == "safety" => Some((m.log_time_s(), c)),
            _ => None,
        })
        .collect()
}

/// Whether a breach of kind `kind` (`/conditions`) was raised and (if `cleared`) cleared later,
/// with the commanding stopped in between; returns the raise and clear times.
pub fn breach_window(messages: &[LogMessage], kind: &str) -> (f64, Option<f64>) {
    breach_window_after(messages, kind, f64::NEG_INFINITY)
}

/// `breach_window` for the first such breach raised at or after `after` (log time).
pub fn breach_window_after(messages: &[LogMessage], kind: &str, after: f64) -> (f64, Option<f64>) {
    window_of(messages, kind, after, |_| true)
}

/// `breach_window` for a breach of `kind` that carries the number `number` (a stale fix has
/// `age_s`; the start's missing fix, of the same kind, has none).
pub fn breach_window_with(messages: &[LogMessage], kind: &str, number: &str) -> (f64, Option<f64>) {
    window_of(messages, kind, f64::NEG_INFINITY, |c| {
        c.numbers.contains_key(number)
    })
}

fn window_of(
    messages: &[LogMessage],
    kind: &str,
    after: f64,
    which: impl Fn(&telemetry::Condition) -> bool,
) -> (f64, Option<f64>) {
    let all = safety_conditions(messages);
    let raised = all
        .iter()
        .find(|(t, c)| *t >= after && c.kind == kind && c.raised && which(c))
        .unwrap_or_else(|| {
            panic!("no breach {kind:?} logged after {after:.1}; conditions: {all:?}")
        })
        .0;
    let cleared = all
        .iter()
        .find(|(t, c)| *t >= raised && c.kind == kind && !c.raised)
        .map(|e| e.0);
    let cmds = commands(messages);
    let during: Vec<&(f64, String)> = cmds
        .iter()
        .filter(|(t, _)| *t > raised + 1.5 && cleared.is_none_or(|c| *t < c - 0.5))
        .collect();
    assert!(
        during.iter().all(|(_, k)| k == "stop"),
        "commanded during the {kind:?} breach: {during:?}"
    );
    (raised, cleared)
}

/// One lab run: one executive against one simulated vehicle (see `lab_config`).
#[derive(Debug, Clone, Default)]
pub struct LabSpec<'a> {
    pub scale: f64,
    /// Mission seconds the executive runs.
    pub duration: f64,
    /// `lag_compensation_s`.
    pub lag: f64,
    pub formation_extra: &'a str,
    pub executive_extra: &'a str,
    /// `--fault` values for the simulator (times are simulation seconds).
    pub faults: &'a [&'a str],
    /// Lines added to the `[[targets]]` table (e.g. `jumps = [...]`).
    pub target_extra: &'a str,
    /// The run is meant to end without circling (a breach latched on the way): `circum run`
    /// then exits 1 and its log ends with the `run.shortfall` event that says why.
    pub falls_short: bool,
    /// The run may end either way: it circles before a breach latches, or the breach comes on
    /// the way in (how far the approach reaches depends on the machine's load at 40x); each
    /// outcome is then checked as above.
    pub may_fall_short: bool,
}

/// What a lab run left: the simulator's truth, the executive's log and what it printed.
pub struct LabRun {
    pub truth: Vec<TruthRow>,
    pub messages: Vec<LogMessage>,
    pub report: ReadReport,
    /// `circum run`'s stdout.
    pub stdout: String,
    pub log: PathBuf,
    pub dir: tempfile::TempDir,
}

/// The `run.shortfall` event (kind `never_commanded` or `never_circled`), if the log has one.
pub fn shortfall(messages: &[LogMessage]) -> Option<telemetry::LogEvent> {
    events(messages)
        .into_iter()
        .find(|(_, e)| e.name == "run.shortfall")
        .map(|(_, e)| e)
}

/// Runs `spec`: both processes must exit 0 (the run 1 if it falls short, as `spec` says) and
/// the log must be closed cleanly.
pub fn lab_run_with(spec: &LabSpec) -> LabRun {
    let dir = tempfile::tempdir().expect("tempdir");
    let wall = spec.duration / spec.scale;
    let extra: Vec<String> = spec
        .faults
        .iter()
        .flat_map(|f| ["--fault".to_string(), f.to_string()])
        .collect();
    let (mut sim, vehicles) = spawn_sim(1, spec.scale, wall + 3.0, dir.path(), &extra);
    let config = lab_config(
        spec.formation_extra,
        VEHICLE_0,
        spec.executive_extra,
        &real_vehicle(0, &vehicles[0].tcp, None),
    )
    .replace(
        "fix_latency_s = 1.0",
        &format!("fix_latency_s = 1.0\nlag_compensation_s = {}", spec.lag),
    )
    .replace(
        "points = [[20.0, 10.0]]",
        &format!("points = [[20.0, 10.0]]\n{}", spec.target_extra),
    );
    let path = dir.path().join("mission.toml");
    std::fs::write(&path, config).expect("write config");
    let logs = dir.path().join("logs");
    let out = dir.path().join("run.stdout");
    let mut run = spawn_run_to(
        &path,
        0,
        spec.scale,
        spec.duration,
        &logs,
        unix_now(),
        &[],
        Some(&out),
    );
    let run_status = run.wait_for(Duration::from_secs_f64(wall + 20.0));
    // The run is over: stop the simulator now (SIGINT flushes its truth) rather than wait.
    signal(sim.pid(), "INT");
    let status = sim.wait_for(Duration::from_secs(20));
    assert!(status.success(), "uvc-sim failed: {status:?}");
    let truth = read_truth(&vehicles[0].truth);
    let log = log_file(&logs);
    let (messages, report) = read_log(&logs);
    let short = shortfall(&messages);
    if spec.falls_short || (spec.may_fall_short && !run_status.success()) {
        assert_eq!(run_status.code(), Some(1), "circum run: {run_status:?}");
        assert!(short.is_some(), "no run.shortfall event in the log");
    } else {
        assert!(
            run_status.success(),
            "circum run failed: {run_status:?}; shortfall {short:?}"
        );
    }
    assert!(
        report.complete,
        "the log was not closed cleanly: {report:?}"
    );
    LabRun {
        truth,
        messages,
        report,
        stdout: std::fs::read_to_string(&out).expect("run stdout"),
        log,
        dir,
    }
}

/// Runs one executive against one simulated vehicle for `duration` mission seconds at time
/// scale 40; returns the truth rows and the log.
pub fn lab_run(
    lag: f64,
    formation_extra: &str,
    executive_extra: &str,
    duration: f64,
    faults: &[&str],
) -> (Vec<TruthRow>, Vec<LogMessage>, tempfile::TempDir) {
    let run = lab_run_with(&LabSpec {
        scale: 40.0,
        duration,
        lag,
        formation_extra,
        executive_extra,
        faults,
        target_extra: "",
        falls_short: false,
        may_fall_short: false,
    });
    (run.truth, run.messages, run.dir)
}

/// The message count in an MCAP file's Statistics record (read from its summary section by hand,
/// so it is checked independently of the reader under test).
pub fn mcap_statistics_message_count(path: &Path) -> u64 {
    const MAGIC: &[u8] = b"\x89MCAP0\r\n";
    let bytes = std::fs::read(path).expect("read mcap");
    let n = bytes.len();
    assert!(n > 8 + 29 && bytes.ends_with(MAGIC), "no end magic");
    let footer = n - 8 - 29;
    let u64_at = |i: usize| u64::from_le_bytes(bytes[i..i + 8].try_into().expect("8 bytes"));
    assert_eq!(bytes[footer], 0x02, "no footer record");
    let summary_start = u64_at(footer + 9) as usize;
    let summary_offset_start = u64_at(footer + 17) as usize;
    assert!(summary_start > 0, "the file has no summary section");
    let summary_end = if summary_offset_start > 0 {
        summary_offset_start
    } else {
        footer
    };
    let mut i = summary_start;
    while i + 9 <= summary_end {
        let (op, len) = (bytes[i], u64_at(i + 1) as usize);
        if op == 0x0B {
            return u64_at(i + 9);
        }
        i += 9 + len;
    }
    panic!("no Statistics record in the summary of {}", path.display());
}

/// Log times of the `/control` records.
pub fn control_times(messages: &[LogMessage]) -> Vec<f64> {
    messages
        .iter()
        .filter(|m| &*m.topic == "/control")
        .map(|m| m.log_time_s())
        .collect()
}

/// The longest gap between consecutive times inside [from, to], with where it starts.
pub fn longest_gap(times: &[f64], from: f64, to: f64) -> (f64, f64) {
    times
        .windows(2)
        .filter(|w| w[0] >= from && w[1] <= to)
        .map(|w| (w[1] - w[0], w[0]))
        .fold((0.0, from), |a, b| if b.0 > a.0 { b } else { a })
}

/// When the executive started and stopped (its own `/events`), and why it stopped.
pub fn run_span(messages: &[LogMessage]) -> (f64, f64, String) {
    let ev = events(messages);
    let start = ev
        .iter()
        .find(|(_, e)| e.name == "executive" && e.kind == "starting")
        .expect("no start event")
        .0;
    let (end, why) = ev
        .iter()
        .rfind(|(_, e)| e.name == "executive" && e.kind == "stopping")
        .map(|(t, e)| (*t, e.message.clone()))
        .expect("no stopping event");
    (start, end, why)
}

/// The log is whole: closed with its summary, nothing skipped, as many messages read as the
/// executive says it wrote and as the file's Statistics record counts, and `/control` records
/// up to within `period_s` of the end (a mission that ran its `duration`). Returns the end.
pub fn assert_log_complete(
    messages: &[LogMessage],
    report: &ReadReport,
    stdout: &str,
    log: &Path,
    duration: f64,
    period_s: f64,
) -> f64 {
    assert!(
        report.complete && report.is_clean(),
        "log not whole: {report}"
    );
    let printed: u64 = stdout
        .lines()
        .find_map(|l| l.split(" messages ").nth(1)?.trim().parse().ok())
        .unwrap_or_else(|| panic!("no message count in the executive's stdout: {stdout:?}"));
    let periods: usize = stdout
        .lines()
        .find_map(|l| l.strip_prefix("periods ")?.split(' ').next()?.parse().ok())
        .unwrap_or_else(|| panic!("no period count in the executive's stdout: {stdout:?}"));
    let control = control_times(messages).len();
    // Every period with an estimate logs one /control record; only the first, before the first
    // fix and heading, may have none (measured: 0 or 1 without).
    assert!(
        control <= periods && periods - control <= 2,
        "{periods} periods but {control} /control records"
    );
    let logs: Vec<&str> = stdout.lines().filter(|l| l.starts_with("log ")).collect();
    assert_eq!(logs.len(), 1, "one log file expected: {logs:?}");
    let stats = mcap_statistics_message_count(log);
    assert_eq!(
        (printed, stats),
        (messages.len() as u64, messages.len() as u64),
        "messages: executive says {printed}, Statistics {stats}, read {}",
        messages.len()
    );
    let (start, end, why) = run_span(messages);
    assert!(
        why.contains("mission duration reached"),
        "the run stopped early: {why}"
    );
    // The duration is checked after each event; the last one comes within a period.
    assert!(
        end - start >= duration && end - start < duration + period_s,
        "ran {start:.1}..{end:.1} for a duration of {duration}"
    );
    let last = control_times(messages)
        .last()
        .copied()
        .expect("no /control records");
    assert!(
        end - last < period_s,
        "last /control at {last:.1}, end at {end:.1}"
    );
    end
}

/// Mission time minus simulation time, from the simulator clock each `$OSI` carries (its last
/// field) and the log time it was received: the least difference (the least delivery delay).
pub fn sim_offset(messages: &[LogMessage]) -> f64 {
    let offsets: Vec<f64> = messages
        .iter()
        .filter(|m| &*m.topic == "/frontseat/rx")
        .filter_map(|m| {
            let v: serde_json::Value = m.decode().ok()?;
            let text = v["text"].as_str()?;
            let body = text.strip_prefix("$OSI,")?.split('*').next()?;
            let sim_t: f64 = body.rsplit(',').next()?.parse().ok()?;
            Some(m.log_time_s() - sim_t)
        })
        .collect();
    assert!(offsets.len() > 10, "only {} $OSI lines", offsets.len());
    offsets.into_iter().fold(f64::INFINITY, f64::min)
}

/// True |rho| (m) about (cx, cy) at radius r for the truth rows with `from <= t < to`
/// (simulation time).
pub fn true_rho(rows: &[TruthRow], (cx, cy): (f64, f64), r: f64, from: f64, to: f64) -> Vec<f64> {
    rows.iter()
        .filter(|row| row.t >= from && row.t < to)
        .map(|row| (r - (row.x - cx).hypot(row.y - cy)).abs())
        .collect()
}

/// A free UDP address on loopback (bound and released: an executive binds it again at once).
pub fn free_loopback_udp() -> String {
    let s = std::net::UdpSocket::bind("127.0.0.1:0").expect("bind");
    s.local_addr().expect("addr").to_string()
}

/// uvc-sim's config for the two-vehicle fleet tests: auv0 at (0, 0) facing north, auv1 at
/// (40, 20) facing south, on OS-assigned ports.
pub const TWO_VEHICLE_SIM: &str = "[[vehicle]]\nname = \"auv0\"\nport = 0\n[vehicle.start]\nx_m = 0.0\ny_m = 0.0\nyaw_deg = 90.0\n\n\
     [[vehicle]]\nname = \"auv1\"\nport = 0\nseed = 2\n[vehicle.start]\nx_m = 40.0\ny_m = 20.0\nyaw_deg = 270.0\n";

/// The mission's `[[vehicles]]` tables matching [`TWO_VEHICLE_SIM`].
pub const TWO_VEHICLE_POSES: &str =
    "[[vehicles]]\nid = 0\npose = { x = 0.0, y = 0.0, theta = 1.5707963 }\n\n\
     [[vehicles]]\nid = 1\npose = { x = 40.0, y = 20.0, theta = -1.5707963 }\n";

/// The fleet link's table for the two-vehicle tests (key from `CIRCUM_E2E_FLEET_KEY`).
pub const TWO_VEHICLE_FLEET: &str =
    "[executive.fleet]\nrate_hz = 2.0\nkey_env = \"CIRCUM_E2E_FLEET_KEY\"\nmax_age_s = 5.0\n";

/// (log time, body) of the records on one topic.
pub fn messages_on(messages: &[LogMessage], name: &str) -> Vec<(f64, serde_json::Value)> {
    messages
        .iter()
        .filter(|m| &*m.topic == name)
        .filter_map(|m| Some((m.log_time_s(), m.decode().ok()?)))
        .collect()
}

/// `circum ARGS` in `dir`, bounded by `limit`: (exit code, stdout, stderr). Its output is read
/// on threads, so a chatty run cannot fill a pipe and stall.
pub fn circum_in(dir: &Path, args: &[&str], limit: Duration) -> (Option<i32>, String, String) {
    use std::io::Read;
    let mut child = Proc(
        Command::new(BIN)
            .args(args)
            .current_dir(dir)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start circum"),
    );
    let read = |mut pipe: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut s = String::new();
            let _ = pipe.read_to_string(&mut s);
            s
        })
    };
    let out = read(Box::new(child.0.stdout.take().expect("stdout")));
    let err = read(Box::new(child.0.stderr.take().expect("stderr")));
    let status = child.wait_for(limit);
    let out = out.join().unwrap_or_default();
    (status.code(), out, err.join().unwrap_or_default())
}

/// The arguments of `circum sweep GRID` of Table 2's single target for 200 mission s into `out`,
/// then `extra`: the sweep tests' and the hostile suite's one small sweep.
pub fn table2_sweep_args(grid: &Path, out: &Path, extra: &[&str]) -> Vec<String> {
    let table2 = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/table2-single-target.toml");
    let mut args: Vec<String> = ["sweep", path_str(grid), "--config", path_str(&table2)]
        .into_iter()
        .chain(["--duration", "200", "--out", path_str(out)])
        .map(str::to_string)
        .collect();
    args.extend(extra.iter().map(|a| a.to_string()));
    args
}

fn path_str(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 path")
}
