//! `circum demo`: the lab demo in one process: simulated Iver2 frontseats, one executive per
//! vehicle with the fleet link on loopback, all at a time scale; then replay's statistics and figures.
//!
//! Everything runs as tasks of one tokio runtime (no child processes), so stopping is one signal:
//! the executives release the helm and close their logs, then the simulator shuts down and every
//! socket is closed with the runtime, on the mission's end or on Ctrl-C alike.

use std::fmt::Write as _;
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime};

use anyhow::{bail, Context};
use drivers::frontseat::FrontseatConfig;
use drivers::transport::TransportConfig;
use drivers::uvc_sim::{self, ServeOptions, Server, SimConfig};
use mission::config::{Facts, MissionConfig};
use mission::executive::{self, RunOptions, RunReport};
use rand::Rng;
use replay::stats::{rows_to_table, stats_from_logs, StatsOptions, TestRow, Window};
use tokio::sync::watch;

/// The demo mission, built in so that `circum demo` needs nothing but the binary.
pub const DEMO_CONFIG: &str = include_str!("../../configs/demo.toml");

/// Arguments of `circum demo`.
#[derive(clap::Args)]
pub struct Args {
    /// Directory for the logs, the simulator's ground truth and the figures.
    #[arg(long, default_value = "logs")]
    out: PathBuf,
    /// Mission seconds per wall second, for the simulator and the executives alike.
    #[arg(long, default_value_t = 40.0)]
    time_scale: f64,
    /// Mission seconds to run (default: the mission's duration).
    #[arg(long)]
    duration: Option<f64>,
    /// Another mission file with an [executive] table (default: the built-in configs/demo.toml).
    #[arg(long)]
    config: Option<PathBuf>,
    /// The simulated vehicles' physics and sensors (a TOML file of uvc-sim's `[vehicle.model]`
    /// keys: lags, current, GPS period, latency and noise, compass noise), for every vehicle;
    /// default: uvc-sim's defaults (3 s lags, 1 Hz GPS 1 s late with 0.5 m noise, no current).
    #[arg(long)]
    sim_model: Option<PathBuf>,
    /// Statistics only from this many mission seconds on (still only while circling), to leave
    /// out the first approach's transient.
    #[arg(long, default_value_t = 0.0)]
    settle: f64,
}

/// The test name in the statistics table and the figure names, for the built-in mission.
const TEST_NAME: &str = "demo";

/// Wall seconds allowed beyond the mission's own before the demo stops the executives itself.
const OVERRUN_GRACE_S: f64 = 20.0;

pub fn run(args: Args) -> anyhow::Result<()> {
    let started = Instant::now();
    if !(args.time_scale.is_finite() && args.time_scale > 0.0) {
        bail!(
            "--time-scale {} must be a finite number > 0",
            args.time_scale
        );
    }
    let (source, text) = match &args.config {
        Some(path) => (
            path.display().to_string(),
            std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?,
        ),
        None => (
            "built-in configs/demo.toml".to_string(),
            DEMO_CONFIG.to_string(),
        ),
    };
    let mission =
        MissionConfig::from_toml_str(&text).map_err(|e| anyhow::anyhow!("{source}: {e}"))?;
    let facts = mission
        .check()
        .map_err(|e| anyhow::anyhow!("{source}: {e}"))?;
    let duration = args.duration.unwrap_or(mission.duration);
    if !(args.settle.is_finite() && args.settle >= 0.0 && args.settle < duration) {
        bail!(
            "--settle {} must be a number of seconds in [0, {duration}) (the run's duration)",
            args.settle
        );
    }
    if !(duration.is_finite() && duration > 0.0) {
        bail!("--duration {duration} must be a finite number of seconds > 0");
    }
    let model = match &args.sim_model {
        Some(path) => read_sim_model(path)?,
        None => uvc_sim::ModelParams::default(),
    };
    let plan = Plan::new(mission, &facts, args.time_scale, model)?;

    // The key goes only into this process's environment, before any other thread starts.
    if let Some(name) = &plan.key_env {
        std::env::set_var(name, random_key());
    }

    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("cannot start the tokio runtime")?;
    let result = replay_after_run(&runtime, plan, &args, duration);
    // Whatever is left (a stuck task) goes with the runtime; its sockets close with it.
    runtime.shutdown_timeout(Duration::from_secs(2));
    let summary = result?;
    print!("{summary}");
    println!(
        "wall time {:.1} s ({} mission s at {}x)",
        started.elapsed().as_secs_f64(),
        duration,
        args.time_scale
    );
    Ok(())
}

/// Runs the fleet, prints what it left, then replays the logs; Ctrl-C stops either stage
/// (the signal handler stays installed once taken, so the replay must listen for it too).
fn replay_after_run(
    runtime: &tokio::runtime::Runtime,
    plan: Plan,
    args: &Args,
    duration: f64,
) -> anyhow::Result<String> {
    let outcome = runtime.block_on(run_fleet(plan, &args.out, args.time_scale, duration))?;

    for (id, report) in &outcome.reports {
        let files: Vec<String> = report
            .log
            .files
            .iter()
            .map(|f| f.display().to_string())
            .collect();
        println!(
            "vehicle {id}: {} control periods ({} overruns), {} messages logged to {}",
            report.periods,
            report.overruns,
            report.log.messages,
            files.join(", ")
        );
    }
    for (_, path) in &outcome.truth {
        println!("ground truth: {}", path.display());
    }
    if outcome.interrupted {
        bail!("interrupted: stopped every vehicle and closed the logs above");
    }

    let logs: Vec<PathBuf> = outcome
        .reports
        .iter()
        .flat_map(|(_, r)| r.log.files.iter().cloned())
        .collect();
    // The statistics table names the test after the mission file.
    let test = args
        .config
        .as_ref()
        .and_then(|p| p.file_stem())
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| TEST_NAME.to_string());
    let figures = args.out.join("figures");
    let truth = outcome.truth;
    let settle = args.settle;
    runtime.block_on(async move {
        let replay = tokio::task::spawn_blocking(move || {
            replay_logs(&logs, &test, &figures, &truth, settle)
        });
        tokio::select! {
            done = replay => done.context("the replay task failed")?,
            _ = interrupted() => bail!("interrupted during replay; the logs above are complete"),
        }
    })
}

/// The mission made concrete for this run: real vehicles, their simulator, ports and key.
struct Plan {
    mission: MissionConfig,
    sim: SimConfig,
    /// The real vehicles' ids, in the simulator's vehicle order.
    ids: Vec<u32>,
    /// Where the fleet key goes (no fleet link: none).
    key_env: Option<String>,
}

impl Plan {
    fn new(
        mission: MissionConfig,
        facts: &Facts,
        time_scale: f64,
        model: uvc_sim::ModelParams,
    ) -> anyhow::Result<Plan> {
        let exec = mission
            .executive
            .as_ref()
            .context("the mission has no [executive] table")?;
        let key_env = match &exec.fleet {
            None => None,
            Some(f) => Some(f.key_env.clone().context(
                "the demo needs key_env in [executive.fleet] (it puts a fresh key there)",
            )?),
        };
        let sim = sim_config(&mission, facts, time_scale, model)?;
        let ids = real_vehicle_ids(&mission);
        Ok(Plan {
            mission,
            sim,
            ids,
            key_env,
        })
    }
}

/// The ids of the vehicles with a frontseat (not virtual), in the executive table's order.
fn real_vehicle_ids(mission: &MissionConfig) -> Vec<u32> {
    mission
        .executive
        .iter()
        .flat_map(|e| e.vehicles.iter())
        .filter(|v| !v.is_virtual)
        .map(|v| v.id)
        .collect()
}

/// The simulator's name of vehicle `id`.
pub fn sim_name(id: u32) -> String {
    format!("auv{id}")
}

/// One simulated Iver2 per real vehicle, derived from the mission so the two cannot disagree:
/// the ENU origin is the executive's, each start is the vehicle's initial pose (as the
/// allocation saw it), the actuator map is the one the executive commands through.
pub fn sim_config(
    mission: &MissionConfig,
    facts: &Facts,
    time_scale: f64,
    model: uvc_sim::ModelParams,
) -> anyhow::Result<SimConfig> {
    let exec = mission
        .executive
        .as_ref()
        .context("the mission has no [executive] table")?;
    let origin = exec
        .origin
        .context("the demo needs executive.origin (the simulator and every executive share it)")?;
    if origin.alt_m != 0.0 {
        bail!(
            "executive.origin.alt_m = {} must be 0: the simulated vehicles are at the surface",
            origin.alt_m
        );
    }
    let mut vehicles = Vec::new();
    for id in real_vehicle_ids(mission) {
        let index = mission
            .vehicles
            .iter()
            .position(|v| v.id == id)
            .with_context(|| format!("executive vehicle {id} is not in [[vehicles]]"))?;
        let pose = facts.initial_poses[index];
        vehicles.push(uvc_sim::VehicleConfig {
            name: sim_name(id),
            port: Some(0),
            origin: uvc_sim::Origin {
                lat_deg: origin.lat_deg,
                lon_deg: origin.lon_deg,
            },
            start: uvc_sim::Start {
                x_m: pose.x,
                y_m: pose.y,
                yaw_deg: pose.theta.to_degrees(),
            },
            start_in_mission: true,
            seed: mission.seed.wrapping_add(u64::from(id)),
            actuator: exec.actuator.clone(),
            model: model.clone(),
            ..uvc_sim::VehicleConfig::default()
        });
    }
    if vehicles.is_empty() {
        bail!("the mission has no real vehicle in [[executive.vehicles]]");
    }
    let sim = SimConfig {
        time_scale,
        vehicle: vehicles,
        ..SimConfig::default()
    };
    sim.validate()?;
    Ok(sim)
}

/// The `--sim-model` file: uvc-sim's `[vehicle.model]` keys, every one checked.
fn read_sim_model(path: &Path) -> anyhow::Result<uvc_sim::ModelParams> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let model: uvc_sim::ModelParams = toml::from_str(&text)
        .with_context(|| format!("{}: not a simulator model", path.display()))?;
    model
        .validate()
        .with_context(|| format!("{}: bad simulator model", path.display()))?;
    Ok(model)
}

/// 32 random bytes as hex: a fresh fleet key for one run.
fn random_key() -> String {
    let bytes: [u8; 32] = rand::rng().random();
    bytes.iter().fold(String::new(), |mut s, b| {
        let _ = write!(s, "{b:02x}");
        s
    })
}

/// `n` distinct free UDP ports on 127.0.0.1 (held together while picked, then released).
fn free_udp_addresses(n: usize) -> anyhow::Result<Vec<SocketAddr>> {
    let sockets = (0..n)
        .map(|_| UdpSocket::bind("127.0.0.1:0"))
        .collect::<Result<Vec<_>, _>>()
        .context("cannot find a free UDP port on 127.0.0.1")?;
    sockets
        .iter()
        .map(|s| s.local_addr().context("UDP socket address"))
        .collect()
}

/// What the fleet run left.
struct Outcome {
    reports: Vec<(u32, RunReport)>,
    /// Each real vehicle's ground-truth CSV, by id.
    truth: Vec<(u32, PathBuf)>,
    interrupted: bool,
}

/// Points every real vehicle's frontseat at its simulator endpoint and its fleet link at a
/// fresh loopback port.
fn wire_addresses(
    mission: &mut MissionConfig,
    ids: &[u32],
    frontseats: &[SocketAddr],
    fleet: &[SocketAddr],
) -> anyhow::Result<()> {
    let exec = mission
        .executive
        .as_mut()
        .context("the mission has no [executive] table")?;
    for ((id, tcp), udp) in ids.iter().zip(frontseats).zip(fleet) {
        let v = exec
            .vehicles
            .iter_mut()
            .find(|v| v.id == *id)
            .with_context(|| format!("vehicle {id} vanished from [[executive.vehicles]]"))?;
        let transport = TransportConfig::Tcp {
            address: tcp.to_string(),
        };
        v.frontseat = Some(match v.frontseat.take() {
            Some(f) => FrontseatConfig { transport, ..f },
            None => bail!("vehicle {id} has no frontseat table to point at the simulator"),
        });
        v.fleet_address = Some(*udp);
    }
    Ok(())
}

async fn run_fleet(
    plan: Plan,
    out: &Path,
    time_scale: f64,
    duration: f64,
) -> anyhow::Result<Outcome> {
    let Plan {
        mut mission,
        sim,
        ids,
        ..
    } = plan;
    let server = Server::start(
        sim,
        ServeOptions {
            truth_dir: Some(out.to_path_buf()),
            ..ServeOptions::default()
        },
    )
    .await
    .context("cannot start the simulated frontseats")?;
    // The simulator's time 0 is now; the executives' mission time starts with it.
    let epoch = SystemTime::now();
    let endpoints = server.endpoints().to_vec();
    let frontseats: Vec<SocketAddr> = endpoints.iter().map(|e| e.tcp).collect();
    let fleet = free_udp_addresses(ids.len())?;
    wire_addresses(&mut mission, &ids, &frontseats, &fleet)?;
    let config_text = toml::to_string(&mission).context("cannot write the run's mission TOML")?;
    let mission = Arc::new(mission);

    println!(
        "circum demo: {} vehicles around {} targets, {duration} mission s at {time_scale}x (about {:.0} s)",
        ids.len(),
        mission
            .initial_target_points()
            .iter()
            .map(Vec::len)
            .sum::<usize>(),
        duration / time_scale
    );
    let has_fleet = mission
        .executive
        .as_ref()
        .is_some_and(|e| e.fleet.is_some());
    for ((id, e), udp) in ids.iter().zip(&endpoints).zip(&fleet) {
        let fleet = if has_fleet {
            format!(" fleet udp={udp}")
        } else {
            String::new()
        };
        println!(
            "  vehicle {id}: frontseat {} tcp={}{fleet}",
            e.vehicle, e.tcp
        );
    }

    let (stop_tx, stop_rx) = watch::channel(false);
    let mut tasks = tokio::task::JoinSet::new();
    for &id in &ids {
        let mission = Arc::clone(&mission);
        let options = RunOptions {
            vehicle: id,
            time_scale,
            duration: Some(duration),
            log_dir: Some(out.to_path_buf()),
            config_text: config_text.clone(),
            epoch,
        };
        let mut stop = stop_rx.clone();
        tasks.spawn(async move {
            let stopped = async move {
                let _ = stop.wait_for(|s| *s).await;
            };
            (id, executive::run(&mission, options, stopped).await)
        });
    }

    let deadline = tokio::time::sleep(Duration::from_secs_f64(
        duration / time_scale + OVERRUN_GRACE_S,
    ));
    tokio::pin!(deadline);
    let interrupt = interrupted();
    tokio::pin!(interrupt);
    let mut interrupted_by_user = false;
    let mut reports = Vec::new();
    let mut failures = Vec::new();
    loop {
        tokio::select! {
            joined = tasks.join_next() => match joined {
                None => break,
                Some(Ok((id, Ok(report)))) => reports.push((id, report)),
                Some(Ok((id, Err(e)))) => {
                    failures.push(format!("vehicle {id}: {e}"));
                    let _ = stop_tx.send(true);
                }
                Some(Err(e)) => {
                    failures.push(format!("an executive task failed: {e}"));
                    let _ = stop_tx.send(true);
                }
            },
            _ = &mut interrupt, if !interrupted_by_user => {
                eprintln!("circum demo: interrupted; stopping every vehicle");
                interrupted_by_user = true;
                let _ = stop_tx.send(true);
            }
            _ = &mut deadline, if !*stop_tx.borrow() => {
                failures.push(format!(
                    "the executives ran {OVERRUN_GRACE_S} s past the mission's end; stopped them"
                ));
                let _ = stop_tx.send(true);
            }
        }
    }
    let truth = ids
        .iter()
        .zip(&endpoints)
        .filter_map(|(id, e)| Some((*id, e.truth_csv.clone()?)))
        .collect();
    server
        .shutdown()
        .await
        .context("the simulated frontseats did not shut down cleanly")?;
    if !failures.is_empty() {
        bail!("{}", failures.join("; "));
    }
    reports.sort_by_key(|(id, _)| *id);
    Ok(Outcome {
        reports,
        truth,
        interrupted: interrupted_by_user,
    })
}

/// Ctrl-C, or SIGTERM on Unix.
async fn interrupted() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        match signal(SignalKind::terminate()) {
            Ok(mut term) => {
                tokio::select! {
                    _ = tokio::signal::ctrl_c() => {}
                    _ = term.recv() => {}
                }
            }
            Err(_) => {
                let _ = tokio::signal::ctrl_c().await;
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
    }
}

/// Replay's Table 3-style statistics over the logs (circumnavigation only, from `settle_s` on)
/// and its figures.
fn replay_logs(
    logs: &[PathBuf],
    test: &str,
    figures: &Path,
    truth: &[(u32, PathBuf)],
    settle_s: f64,
) -> anyhow::Result<String> {
    let options = StatsOptions {
        window: if settle_s > 0.0 {
            Window::CircumnavigatingFrom { from: settle_s }
        } else {
            Window::Circumnavigating
        },
        keep_samples: true,
        ..StatsOptions::default()
    };
    let found = stats_from_logs(logs, &[test.to_string()], options, false)?;
    let mut text = String::new();
    for report in &found.reports {
        if !report.is_clean() {
            let _ = writeln!(text, "{report}");
        }
    }
    let rows: Vec<TestRow> = found
        .tests
        .iter()
        .map(|(name, s)| TestRow::new(name, s))
        .collect();
    let window = if settle_s > 0.0 {
        format!("circumnavigation from {settle_s} s on")
    } else {
        "circumnavigation only".to_string()
    };
    let _ = writeln!(text, "\nstatistics (replay, {window}):");
    text.push_str(&rows_to_table(&rows, false));
    text.push_str(&truth_table(&found.tests, truth, settle_s)?);
    std::fs::create_dir_all(figures)
        .with_context(|| format!("cannot create {}", figures.display()))?;
    let inputs: Vec<replay::plots::PlotInput<'_>> = found
        .tests
        .iter()
        .map(|(test, stats)| replay::plots::PlotInput { test, stats })
        .collect();
    let written = replay::plots::draw_all(figures, &inputs)?;
    let _ = writeln!(text, "figures:");
    for path in written {
        let _ = writeln!(text, "  {}", path.display());
    }
    Ok(text)
}

/// Replay's samples against the simulator's ground truth ([`replay::truth`]): the same samples
/// and targets, the true pose at the fix's time of validity. (Sample times count from each log's
/// first record, a few milliseconds after the simulator's time 0: under a centimetre here.)
fn truth_table(
    tests: &[(String, replay::stats::VehicleStats)],
    truth: &[(u32, PathBuf)],
    settle_s: f64,
) -> anyhow::Result<String> {
    let mut text = String::new();
    let _ = writeln!(
        text,
        "\nground truth (simulator), same samples and targets:\n{:<8} {:>8} {:>18} {:>16} {:>16} {:>18} {:>10}",
        "vehicle",
        "samples",
        "mean |rho| logged",
        "mean |rho| true",
        "sigma_rho true",
        "mean |beta| true",
        "mean |e|"
    );
    for (_, stats) in tests {
        let Some((_, path)) = truth.iter().find(|(id, _)| id.to_string() == stats.name) else {
            continue;
        };
        let track = replay::truth::TruthTrack::read_csv(path)?;
        let c = replay::truth::compare(stats, &track, settle_s);
        let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
        let _ = writeln!(
            text,
            "{:<8} {:>8} {:>18} {:>16} {:>16} {:>18} {:>10}",
            stats.name,
            c.true_rho.count,
            f(c.logged_abs_rho.mean()),
            f(c.true_abs_rho.mean()),
            f(c.true_rho.std_population()),
            f(c.true_abs_beta.mean()),
            f(c.abs_phase_error.mean())
        );
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;
    use drivers::uvc_sim::SimVehicle;
    use estimation::geodesy::{Geodetic, LocalFrame};

    /// The simulator's own first truth row, read back through the executive's ENU frame, is the
    /// mission's initial pose: position to a millimetre, heading to a microradian.
    fn assert_sim_starts_at_mission_poses(text: &str) {
        let (mission, facts) = MissionConfig::load(text).expect("mission");
        let sim = sim_config(&mission, &facts, 40.0, Default::default()).expect("sim config");
        let exec = mission.executive.as_ref().expect("executive");
        let frame = LocalFrame::new(exec.origin.expect("origin")).expect("frame");
        let ids = real_vehicle_ids(&mission);
        assert_eq!(sim.vehicle.len(), ids.len());
        assert_eq!(sim.time_scale, 40.0);
        for (id, vc) in ids.iter().zip(&sim.vehicle) {
            assert_eq!(vc.name, sim_name(*id));
            assert!(vc.start_in_mission, "the executive commands from the start");
            let index = mission.vehicles.iter().position(|v| v.id == *id).unwrap();
            let pose = facts.initial_poses[index];
            let mut vehicle = SimVehicle::new(vc.clone()).expect("sim vehicle");
            // Motor off: a millisecond step moves it by nothing measurable.
            let row = vehicle.step(1e-3);
            let enu = frame.to_enu(&Geodetic::new(row.lat_deg, row.lon_deg, 0.0));
            assert!(
                (enu.e - pose.x).abs() < 1e-3 && (enu.n - pose.y).abs() < 1e-3,
                "vehicle {id}: simulator at ({}, {}), mission pose ({}, {})",
                enu.e,
                enu.n,
                pose.x,
                pose.y
            );
            let yaw_error = (row.state.yaw - pose.theta).sin().abs();
            assert!(
                yaw_error < 1e-6,
                "vehicle {id}: yaw {} vs {}",
                row.state.yaw,
                pose.theta
            );
        }
    }

    #[test]
    fn built_in_demo_simulator_agrees_with_the_mission() {
        assert_sim_starts_at_mission_poses(DEMO_CONFIG);
    }

    #[test]
    fn a_vehicle_placed_by_the_seed_starts_where_the_allocation_put_it() {
        let text = DEMO_CONFIG.replace("pose = { x = 14.0, y = -26.0, theta = 2.0 }\n", "");
        assert_ne!(
            text, DEMO_CONFIG,
            "the demo config changed; update this test"
        );
        let (_, facts) = MissionConfig::load(&text).expect("mission");
        assert_eq!(facts.placed, vec![false, false, true]);
        assert_sim_starts_at_mission_poses(&text);
    }

    #[test]
    fn virtual_vehicles_get_no_simulator() {
        let text = include_str!("../../configs/table3-stationary.toml");
        let (mission, facts) = MissionConfig::load(text).expect("mission");
        let sim = sim_config(&mission, &facts, 10.0, Default::default()).expect("sim config");
        let names: Vec<&str> = sim.vehicle.iter().map(|v| v.name.as_str()).collect();
        assert_eq!(names, ["auv0"]);
        assert_sim_starts_at_mission_poses(text);
    }

    #[test]
    fn refuses_what_would_make_the_simulator_disagree() {
        // One vehicle may take its origin from the first fix; the simulator needs it given.
        let single = include_str!("../../configs/table2-single-target.toml");
        let no_origin = single.replace(
            "origin = { lat_deg = 40.3378, lon_deg = -74.6336, alt_m = 0.0 }",
            "",
        );
        assert_ne!(
            no_origin, single,
            "the table2 config changed; update this test"
        );
        let (m, f) = MissionConfig::load(&no_origin).expect("mission");
        let err = sim_config(&m, &f, 1.0, Default::default())
            .unwrap_err()
            .to_string();
        assert!(err.contains("executive.origin"), "{err}");
        let high = DEMO_CONFIG.replace("alt_m = 0.0", "alt_m = 12.0");
        let (m, f) = MissionConfig::load(&high).expect("mission");
        let err = sim_config(&m, &f, 1.0, Default::default())
            .unwrap_err()
            .to_string();
        assert!(err.contains("alt_m = 12"), "{err}");
    }

    #[test]
    fn wiring_points_each_vehicle_at_its_own_endpoints() {
        let (mut mission, _) = MissionConfig::load(DEMO_CONFIG).expect("mission");
        let ids = real_vehicle_ids(&mission);
        assert_eq!(ids, [0, 1, 2]);
        let tcp: Vec<SocketAddr> = ["127.0.0.1:41000", "127.0.0.1:41001", "127.0.0.1:41002"]
            .iter()
            .map(|a| a.parse().unwrap())
            .collect();
        let udp = free_udp_addresses(3).expect("ports");
        let distinct: std::collections::BTreeSet<_> = udp.iter().collect();
        assert_eq!(distinct.len(), 3, "{udp:?}");
        wire_addresses(&mut mission, &ids, &tcp, &udp).expect("wire");
        let exec = mission.executive.as_ref().unwrap();
        for (i, id) in ids.iter().enumerate() {
            let v = exec.vehicle(*id).unwrap();
            assert_eq!(v.fleet_address, Some(udp[i]));
            let fs = v.frontseat.as_ref().unwrap();
            assert_eq!(
                fs.transport,
                TransportConfig::Tcp {
                    address: tcp[i].to_string()
                }
            );
        }
        // Vehicle 1 sends to 0 and 2, at their new addresses.
        let link = exec.fleet_link(1).expect("fleet link");
        assert_eq!(link.bind, udp[1]);
        assert_eq!(link.peers, vec![udp[0], udp[2]]);
        // The run's TOML (stored in each log) reads back as the same mission, and holds no key.
        let text = toml::to_string(&mission).expect("toml");
        let back = MissionConfig::from_toml_str(&text).expect("reads back");
        assert_eq!(back, mission);
        assert!(text.contains("key_env"));
    }

    #[test]
    fn keys_are_fresh_and_long() {
        let (a, b) = (random_key(), random_key());
        assert_eq!(a.len(), 64);
        assert!(a.chars().all(|c| c.is_ascii_hexdigit()));
        assert_ne!(a, b);
        drivers::fleet::FleetKey::from_text(&a, "test").expect("a valid fleet key");
    }
}
