//! `circum demo`: the lab demo in one process ([`lab::demo`]): simulated Iver2 frontseats, one
//! executive per vehicle with the fleet link on loopback, all at a time scale (or, with
//! `--virtual`, joined in memory on virtual time); then replay's statistics and figures. This
//! module parses the arguments and prints; the lab does the work.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use super::flags;
use anyhow::{bail, Context};
use lab::demo::{replay_logs, run_fleet, run_virtual, Demo, Outcome, Pace};

/// Arguments of `circum demo`.
#[derive(clap::Args)]
pub struct Args {
    /// Directory for the logs, the simulator's ground truth and the figures; an earlier demo's
    /// truth files and figures there are refused unless --force.
    #[arg(long, default_value = "logs")]
    out: PathBuf,
    /// Replace an earlier demo's ground truth and figures in --out.
    #[arg(long)]
    force: bool,
    /// Mission seconds per wall second, for the simulator and the executives alike.
    #[arg(long, default_value_t = 40.0, allow_negative_numbers = true)]
    time_scale: f64,
    /// Run in virtual time: the simulator, the executives and the fleet link joined by
    /// in-memory links instead of sockets, on a paused clock that jumps to the next timer
    /// whenever every part idles (the same code otherwise; same logs and tables). A 600 s
    /// mission takes a fraction of a second; no --time-scale, no live view.
    #[arg(long = "virtual", conflicts_with_all = ["time_scale", "live", "live_raw_sentences"])]
    virtual_time: bool,
    /// Mission seconds to run (default: the mission's duration).
    #[arg(long, allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Another mission file with an [executive] table (default: the built-in configs/demo.toml).
    #[arg(long)]
    config: Option<PathBuf>,
    /// What the simulated vehicles really are (a TOML file of uvc-sim's `[vehicle.model]` keys:
    /// lags, current, GPS period, latency and noise, compass noise; and optionally their true
    /// actuator map as an `[actuator]` table, uvc-sim's `[vehicle.actuator]`), for every vehicle;
    /// default: uvc-sim's defaults (3 s lags, 1 Hz GPS 1 s late with 0.5 m noise, no current,
    /// the default map). The mission's [executive] keys are only what the executive believes.
    #[arg(long)]
    sim_model: Option<PathBuf>,
    /// The simulated tagged animal instead of the mission's `[[lab.animal]]`: a TOML file of
    /// `[[animal]]` tables (uvc-sim's: `motion` = random_walk, transit, turning, s_turn,
    /// stop_and_go, resting or waypoints, and its keys; `configs/animals/` holds one per class).
    /// The tracker is not told.
    #[arg(long)]
    animal: Option<PathBuf>,
    /// The simulated UVC's behaviour profile, by name (`hold_course_restart_by_position`, ...)
    /// or as a file `circum bench-check --profile-out` wrote (a value ending in .toml or holding
    /// a /); replaces the --sim-model's `[uvc]` profile. Default: `park_ignore_by_name`.
    #[arg(long, value_name = "NAME_OR_FILE")]
    uvc_profile: Option<String>,
    /// Statistics only from this many seconds after the start of each vehicle's log on, still only
    /// while circling (what `replay stats --from S` counts), to leave out the first approach's
    /// transient.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    settle: f64,
    /// The statistics table's signs: ours, or as the paper's Tables 2 and 3 (`paper`: |rho| and
    /// |beta|, gamma's sign flipped; the header lists every difference), as `replay stats`.
    /// Run the executive as the paper's: v and omega from decaying weights, each fix taken as
    /// describing its arrival, no lag compensation, no current estimate (the mission's
    /// [executive] otherwise as written).
    #[arg(long)]
    paper_faithful: bool,
    #[arg(long, value_enum, default_value = "ours")]
    convention: super::replay::ConventionArg,
    /// Another draw of the run's chance, for Monte Carlo runs: every seed of the mission (its
    /// sampled targets, the simulated vehicles' noise, the animals' walks, the receivers' pings,
    /// the tracker's filter) moved by this much; 0: the mission as written.
    #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
    seed_offset: u64,
    /// Serve the live view of the whole fleet (Foxglove WebSocket) on this address (port 0: any
    /// free one), or `off`. If the default port is taken, any free one is used.
    #[arg(long, default_value = DEFAULT_LIVE)]
    live: String,
    /// Stream the raw frontseat sentences too (off: they are most of the bytes).
    #[arg(long)]
    live_raw_sentences: bool,
}

/// The demo's live view address unless told otherwise (Foxglove's default port).
const DEFAULT_LIVE: &str = "127.0.0.1:8765";

/// Bytes a vehicle's log grows by per mission second: the preflight's rate
/// (`preflight::checks::LOG_BYTES_PER_S`, the built-in demo's lz4 logs); with the tracker's
/// clouds logged, what `circum demo --virtual --config configs/track-three-vehicles.toml` wrote
/// (20.7 MB per vehicle in 600 s, measured 2026-12-24).
const LOG_BYTES_PER_S: f64 = 6250.0;
const TRACKER_LOG_BYTES_PER_S: f64 = 35_000.0;
/// The simulator's ground truth per vehicle and mission second (1.42 MB in 600 s), and the
/// tagged animal's (0.50 MB in 600 s), measured the same day.
const TRUTH_BYTES_PER_S: f64 = 2400.0;
const ANIMAL_TRUTH_BYTES_PER_S: f64 = 850.0;
/// The figures and tables, whatever the duration (the figures' samples are bounded; 1.5 MB).
const FIGURE_BYTES: f64 = 5e6;

/// What a demo of `duration` mission seconds writes, estimated, and the estimate's terms.
fn demo_bytes(demo: &Demo, duration: f64) -> (f64, String) {
    let tracks = demo.executive.targets.as_ref().is_some_and(|t| t.tracks());
    let log = if tracks {
        TRACKER_LOG_BYTES_PER_S
    } else {
        LOG_BYTES_PER_S
    };
    let per_vehicle = log + TRUTH_BYTES_PER_S;
    let animal = if tracks {
        ANIMAL_TRUTH_BYTES_PER_S
    } else {
        0.0
    };
    let n = demo.ids.len();
    let need = (n as f64 * per_vehicle + animal) * duration + FIGURE_BYTES;
    let terms = format!(
        "{n} vehicle(s) x {} s x {} B/s of log and ground truth",
        message_text::Num(duration),
        message_text::Num(per_vehicle)
    );
    (need, terms)
}

/// The test name in the statistics table and the figure names, for the built-in mission.
const TEST_NAME: &str = "demo";

pub fn run(args: Args) -> anyhow::Result<()> {
    let started = Instant::now();
    let pace = pace_of(&args)?;
    let (source, mission, facts) = read_mission(&args)?;
    if args.paper_faithful {
        outln!("--paper-faithful: {}", executive::config::PAPER_FAITHFUL)?;
    }
    let duration = match args.duration {
        Some(d) => flags::duration("--duration", d)?,
        None => mission.duration,
    };
    flags::offset("--settle", args.settle, duration)?;
    let world = read_world(&args)?;
    let mut demo = Demo::with_pace(mission, &facts, pace, world)
        .map_err(|e| anyhow::anyhow!("{source}: {e}"))?;
    set_live(&mut demo, &args)?;
    set_fleet_key(&demo)?;
    // Held to the end: a second demo into --out is refused, not mixed with this one.
    let _lock = claim_out(&args, &demo, duration)?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("cannot start the tokio runtime")?;
    let result = replay_after_run(&runtime, demo, &args, duration);
    // Whatever is left (a stuck task) goes with the runtime; its sockets close with it.
    runtime.shutdown_timeout(Duration::from_secs(2));
    let summary = result?;
    out!("{summary}")?;
    outln!(
        "wall time {:.1} s ({duration} mission s {})",
        started.elapsed().as_secs_f64(),
        pace_text(pace)
    )?;
    Ok(())
}

/// Virtual time, or the wall clock at --time-scale.
fn pace_of(args: &Args) -> anyhow::Result<Pace> {
    Ok(if args.virtual_time {
        Pace::Virtual
    } else {
        let time_scale = flags::time_scale("--time-scale", args.time_scale)?;
        Pace::Wall { time_scale }
    })
}

/// The mission (where it came from, the config, its facts), with --animal and --seed-offset
/// applied.
fn read_mission(
    args: &Args,
) -> anyhow::Result<(
    String,
    mission::config::MissionConfig,
    mission::config::Facts,
)> {
    let (source, mut mission, mut facts) =
        flags::mission(args.config.as_deref(), args.paper_faithful)?;
    if let Some(path) = &args.animal {
        lab::demo::replace_animals(&mut mission, path)
            .map_err(|e| anyhow::anyhow!("{source}: --animal: {e}"))?;
    }
    if args.seed_offset != 0 {
        lab::demo::offset_seeds(&mut mission, args.seed_offset)
            .map_err(|e| anyhow::anyhow!("{source}: --seed-offset: {e}"))?;
        facts = mission
            .check()
            .map_err(|e| anyhow::anyhow!("{source}: --seed-offset: {e}"))?;
    }
    Ok((source, mission, facts))
}

/// What the simulated vehicles really are: --sim-model, with --uvc-profile's profile.
fn read_world(args: &Args) -> anyhow::Result<lab::demo::SimWorld> {
    let mut world = match &args.sim_model {
        Some(path) => lab::demo::read_sim_model(path)?,
        None => lab::demo::SimWorld::default(),
    };
    if let Some(value) = &args.uvc_profile {
        world.uvc.profile = uvc_sim::BehaviourProfile::from_name_or_file(value)
            .with_context(|| format!("--uvc-profile {value}"))?;
    }
    Ok(world)
}

/// The live view as --live and --live-raw-sentences say (none in virtual time).
fn set_live(demo: &mut Demo, args: &Args) -> anyhow::Result<()> {
    let live = if args.virtual_time {
        None
    } else {
        flags::live("--live", &args.live)?
    };
    demo.live = live.map(|bind| {
        let mut config = demo.executive.live.clone().map_or_else(
            || live::LiveConfig::new(bind),
            |c| live::LiveConfig { bind, ..c },
        );
        config.raw_sentences |= args.live_raw_sentences;
        config
    });
    // The default port may be another demo's: any free one then (an explicit one must be free).
    demo.live_any_port_if_taken = args.live == DEFAULT_LIVE;
    Ok(())
}

/// The fleet key the mission names, unless its variable holds one already.
fn set_fleet_key(demo: &Demo) -> std::io::Result<()> {
    // The key goes only into this process's environment, before any other thread starts: a
    // fresh one, unless the variable holds one already (a shore station's terminal shares it).
    if let Some(name) = &demo.key_env {
        if std::env::var(name).is_ok_and(|k| !k.trim().is_empty()) {
            outln!("fleet key: from ${name}")?;
        } else {
            std::env::set_var(name, lab::demo::random_key());
        }
    }
    Ok(())
}

/// Creates --out and locks it, once the run's files are known to fit and to replace nothing
/// unasked.
fn claim_out(args: &Args, demo: &Demo, duration: f64) -> anyhow::Result<telemetry::lock::DirLock> {
    // What the run writes, checked before anything is: no earlier file replaced unasked, no
    // input written over, and room for it all.
    let mut names: Vec<String> = demo
        .ids
        .iter()
        .map(|&id| format!("{}-truth.csv", lab::demo::sim_name(id)))
        .collect();
    names.extend(["animal1-truth.csv".to_string(), "figures".to_string()]);
    let inputs: Vec<PathBuf> = (args
        .config
        .iter()
        .chain(&args.sim_model)
        .chain(&args.animal))
    .cloned()
    .collect();
    super::output::fresh_files_in("--out", &args.out, &names, &inputs, args.force)?;
    let (need, terms) = demo_bytes(demo, duration);
    super::output::room_for("--out", &args.out, need, &terms)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    telemetry::lock::DirLock::acquire(&args.out).context("--out")
}

/// One line per vehicle: its frontseat, its fleet link and its target feed.
fn vehicle_lines(s: &lab::demo::Started, ids: &[u32], pace: Pace, has_fleet: bool) -> String {
    let mut lines = String::new();
    for ((id, e), udp) in ids.iter().zip(s.endpoints).zip(s.fleet) {
        let (frontseat, fleet) = match (pace, &e.memory) {
            (Pace::Virtual, Some(name)) => (format!("memory={name}"), format!(" fleet bus={udp}")),
            _ => (format!("tcp={}", e.tcp), format!(" fleet udp={udp}")),
        };
        let fleet = if has_fleet { fleet } else { String::new() };
        let feed = match s.feeds.iter().find(|f| f.id == *id) {
            Some(f) => {
                let kind = if pace == Pace::Virtual { "bus" } else { "udp" };
                let taken = f.instead_of.map_or(String::new(), |w| {
                    format!(" ({w} was taken: a station sending there misses this vehicle)")
                });
                format!(" feed {kind}={}{taken}", f.address)
            }
            None => String::new(),
        };
        let _ = writeln!(
            lines,
            "  vehicle {id}: frontseat {} {frontseat}{fleet}{feed}",
            e.vehicle
        );
    }
    lines
}

/// `at 40x` or `in virtual time`.
fn pace_text(pace: Pace) -> String {
    match pace {
        Pace::Wall { time_scale } => format!("at {time_scale}x"),
        Pace::Virtual => "in virtual time".to_string(),
    }
}

/// What the header printed once the fleet listens says, taken from the demo before it runs.
struct Header {
    pace: Pace,
    duration: f64,
    targets: usize,
    has_fleet: bool,
    ids: Vec<u32>,
    key_env: Option<String>,
    uvc_line: Option<String>,
    /// The shore station's mission file, as the line suggesting it names it.
    station_file: &'static str,
}

impl Header {
    fn of(demo: &Demo, args: &Args, duration: f64) -> Self {
        let targets: usize = demo
            .mission
            .initial_target_points()
            .iter()
            .map(Vec::len)
            .sum();
        // every simulated vehicle has the world's UVC
        let uvc_line = demo.sim.vehicle.first().map(|v| {
            format!(
                "  simulated UVC: profile {}, Remote Helm {}\n",
                v.uvc.profile.name(),
                v.uvc.remote_helm_version_major
            )
        });
        let station_file = match args.config {
            None => "configs/station.toml",
            Some(_) => "STATION.toml",
        };
        Header {
            pace: demo.pace,
            duration,
            targets,
            has_fleet: demo.executive.fleet.is_some(),
            ids: demo.ids.clone(),
            key_env: demo.key_env.clone(),
            uvc_line,
            station_file,
        }
    }

    /// The header: the run, one line per vehicle, the live view and the shore station.
    fn text(&self, s: &lab::demo::Started) -> String {
        let (pace, duration, targets) = (self.pace, self.duration, self.targets);
        let about = match pace {
            Pace::Wall { time_scale } => format!(" (about {:.0} s)", duration / time_scale),
            Pace::Virtual => String::new(),
        };
        let mut header = format!(
            "circum demo: {} vehicles around {targets} targets, {duration} mission s {}{about}\n",
            self.ids.len(),
            pace_text(pace)
        );
        header.push_str(&vehicle_lines(s, &self.ids, pace, self.has_fleet));
        header.push_str(self.uvc_line.as_deref().unwrap_or_default());
        if let Some(address) = s.live {
            header.push_str(&format!("  live view ws://{address}\n"));
        }
        if let (Pace::Wall { time_scale }, false) = (pace, s.feeds.is_empty()) {
            header.push_str(&format!(
                "  shore station (another terminal, same ${}): circum station {} \
                 --time-scale {time_scale} --epoch-unix {:.3}\n",
                self.key_env.as_deref().unwrap_or("fleet key"),
                self.station_file,
                s.epoch_unix
            ));
        }
        header
    }
}

/// Runs the fleet, prints what it left, then replays the logs; Ctrl-C stops either stage
/// (the signal handler stays installed once taken, so the replay must listen for it too).
fn replay_after_run(
    runtime: &tokio::runtime::Runtime,
    demo: Demo,
    args: &Args,
    duration: f64,
) -> anyhow::Result<String> {
    let pace = demo.pace;
    let header = Header::of(&demo, args, duration);
    let started = |s: &lab::demo::Started| {
        let header = header.text(s);
        // A closed stdout must not stop the vehicles; the report after the run says so.
        let _ = out!("{header}");
    };
    let interrupt = async {
        super::signals::interrupted().await;
        eprintln!("circum demo: interrupted; stopping every vehicle");
    };
    let outcome = match pace {
        Pace::Wall { .. } => {
            runtime.block_on(run_fleet(demo, &args.out, duration, started, interrupt))?
        }
        // On a paused runtime of its own, on this thread.
        Pace::Virtual => run_virtual(demo, &args.out, duration, started, interrupt)?,
    };
    print_outcome(&outcome)?;
    if outcome.interrupted {
        bail!("interrupted: stopped every vehicle and closed the logs above");
    }
    // Statistics from a run that fell behind would describe another controller: refuse them.
    outcome.check_pace()?;
    // Nor is there anything to replay of a vehicle that never commanded or never circled.
    outcome.check_progress()?;
    replay(runtime, outcome, args)
}

/// What the run left: each vehicle's periods and logs, the live view's counts, the truth files.
fn print_outcome(outcome: &Outcome) -> std::io::Result<()> {
    for (id, report) in &outcome.reports {
        let files: Vec<String> = report
            .log
            .files
            .iter()
            .map(|f| f.display().to_string())
            .collect();
        outln!(
            "vehicle {id}: {} control periods ({} late, {} missed), {} messages logged to {}",
            report.periods,
            report.overruns,
            report.missed,
            report.log.messages,
            files.join(", ")
        )?;
    }
    if let Some(l) = &outcome.live {
        outln!("live view: {l}")?;
    }
    for (_, path) in &outcome.truth {
        outln!("ground truth: {}", path.display())?;
    }
    if let Some(path) = &outcome.animal_truth {
        outln!("animal truth: {}", path.display())?;
        outln!(
            "simulated UTC at the truth's time 0: {:.3} (circum replay tracking --epoch-unix)",
            outcome.sim_epoch_unix
        )?;
    }
    Ok(())
}

/// Replay's statistics and figures of the run's logs (and the tracker's, with an animal), on a
/// blocking thread; Ctrl-C stops it.
fn replay(
    runtime: &tokio::runtime::Runtime,
    outcome: Outcome,
    args: &Args,
) -> anyhow::Result<String> {
    let logs = outcome.logs();
    // The statistics table names the test after the mission file.
    let test = args
        .config
        .as_ref()
        .and_then(|p| p.file_stem())
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| TEST_NAME.to_string());
    let figures = args.out.join("figures");
    let truth = outcome.truth;
    let animal = outcome.animal_truth;
    let sim_epoch = outcome.sim_epoch_unix;
    let settle = args.settle;
    let convention = args.convention.convention(false);
    runtime.block_on(async move {
        let replay = tokio::task::spawn_blocking(move || {
            let mut text = replay_logs(&logs, &test, &figures, &truth, settle, convention)?;
            if let Some(animal) = &animal {
                text.push_str(&lab::demo::tracking_text(
                    &logs, animal, sim_epoch, &figures, settle,
                )?);
            }
            Ok::<_, lab::demo::LabError>(text)
        });
        tokio::select! {
            done = replay => Ok(done.context("the replay task failed")??),
            _ = super::signals::interrupted() => bail!("interrupted during replay; the logs above are complete"),
        }
    })
}
