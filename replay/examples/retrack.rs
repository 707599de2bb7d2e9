//! Re-runs the tracker offline on a tracking run's logged detections (issue 13), with a given
//! `TrackerConfig`, and scores it against the simulator's animal truth: for tuning the filter
//! without flying the fleet again. Open loop: the vehicles' paths (and so the detections) are
//! the logged ones, whatever the new filter would have made the controller do.
//!
//! ```text
//! cargo run --release -p replay --example retrack -- DIR... [--config FILE] [--set KEY=VALUE]...
//!     [--from S] [--seeds K] [--order log|ideal] [--series CSV] [--detections] [--windows]
//! ```
//!
//! - DIR: a `circum demo --out` directory (its `N_*.mcap` logs, `animal1-truth.csv`,
//!   `auvN-truth.csv`), with the demo's printout in `DIR.log` or replay's in `DIR.tracking`
//!   for the truth's epoch (as bench/tracking leaves them).
//! - `--config`: the `[executive.targets.tracker]` table of a mission file; `--set` overrides one
//!   key of it (a TOML value: `--set bearing_sigma=0.35`, `--set init='"detections"'`).
//! - `--order log` (default): the detections in the order the first vehicle's log applied them,
//!   estimates at its `/tracker/state` times (with the logged config this reproduces its estimates;
//!   the tool prints how closely). `--order ideal`: every vehicle's own detections applied at
//!   their time of reception, with no link delay.
//! - `--seeds K`: K filter seeds from the config's, each run scored (the filter's own spread).
//! - `--series`: per estimate time: error, ESS, spread, and the time since the last detection.
//! - `--detections`: each detection's bearing error against the truth: from the stamped pose
//!   (what the filter sees), and from the true pose (the receiver's own noise and quantisation).
//! - `--windows`: the error binned by the time since the last detection and by run time.

use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use estimation::tracker::{Detection, ObserverPose, Outcome, Tracker, TrackerConfig};
use replay::truth::TruthTrack;
use telemetry::read::LogReader;
use telemetry::{DetectionOrigin, TagDetection, Telemetry};

/// Chi-square with 2 degrees of freedom at 95 %.
const CHI2_2_95: f64 = 5.991;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Order {
    Log,
    Ideal,
}

struct Args {
    dirs: Vec<PathBuf>,
    config: Option<PathBuf>,
    set: Vec<(String, String)>,
    from: f64,
    seeds: u64,
    order: Order,
    series: Option<PathBuf>,
    detections: bool,
    windows: bool,
}

fn usage() -> ! {
    eprintln!(
        "usage: retrack DIR... [--config FILE] [--set KEY=VALUE]... [--from S] [--seeds K] \
         [--order log|ideal] [--series CSV] [--detections] [--windows]"
    );
    std::process::exit(2)
}

fn parse_args() -> Args {
    let mut a = Args {
        dirs: Vec::new(),
        config: None,
        set: Vec::new(),
        from: 60.0,
        seeds: 1,
        order: Order::Log,
        series: None,
        detections: false,
        windows: false,
    };
    let mut it = std::env::args().skip(1);
    while let Some(arg) = it.next() {
        let mut value = || it.next().unwrap_or_else(|| usage());
        match arg.as_str() {
            "--config" => a.config = Some(value().into()),
            "--set" => {
                let v = value();
                let Some((k, v)) = v.split_once('=') else {
                    usage()
                };
                a.set.push((k.trim().to_string(), v.trim().to_string()));
            }
            "--from" => a.from = value().parse().unwrap_or_else(|_| usage()),
            "--seeds" => a.seeds = value().parse().unwrap_or_else(|_| usage()),
            "--order" => {
                a.order = match value().as_str() {
                    "log" => Order::Log,
                    "ideal" => Order::Ideal,
                    _ => usage(),
                }
            }
            "--series" => a.series = Some(value().into()),
            "--detections" => a.detections = true,
            "--windows" => a.windows = true,
            s if s.starts_with("--") => usage(),
            _ => a.dirs.push(arg.into()),
        }
    }
    if a.dirs.is_empty() || a.seeds == 0 {
        usage()
    }
    a
}

/// The tracker table of `config` (or an empty one) with the `--set` overrides.
fn tracker_config(args: &Args) -> Result<TrackerConfig, String> {
    let mut table = toml::Table::new();
    if let Some(path) = &args.config {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let doc: toml::Table = text
            .parse()
            .map_err(|e| format!("{}: {e}", path.display()))?;
        let tracker = ["executive", "targets", "tracker"]
            .iter()
            .try_fold(&toml::Value::Table(doc.clone()), |v, k| v.get(k))
            .and_then(|v| v.as_table())
            .cloned();
        table = tracker.unwrap_or_default();
    }
    for (k, v) in &args.set {
        let value: toml::Table = format!("v = {v}")
            .parse()
            .map_err(|e| format!("--set {k}={v}: {e}"))?;
        table.insert(k.clone(), value["v"].clone());
    }
    let config: TrackerConfig = toml::Value::Table(table)
        .try_into()
        .map_err(|e| format!("tracker config: {e}"))?;
    config.validate().map_err(|e| e.to_string())?;
    Ok(config)
}

/// The truth's time 0 in UTC, from the demo's printout beside `dir`.
fn epoch(dir: &Path) -> Result<f64, String> {
    let patterns = [
        ("log", "simulated UTC at the truth's time 0: "),
        ("tracking", "truth time 0 at UTC "),
    ];
    for (ext, prefix) in patterns {
        let path = dir.with_extension(ext);
        let Ok(text) = std::fs::read_to_string(&path) else {
            continue;
        };
        if let Some(rest) = text.lines().find_map(|l| l.strip_prefix(prefix)) {
            let number = rest.split_whitespace().next().unwrap_or_default();
            return number
                .parse()
                .map_err(|e| format!("{}: epoch {number:?}: {e}", path.display()));
        }
    }
    Err(format!(
        "{}: no epoch in {0}.log or {0}.tracking",
        dir.display()
    ))
}

/// What the first vehicle's log did, in order.
#[derive(Debug, Clone)]
enum Event {
    Detection(Detection),
    /// A `/tracker/state` at `t` (UTC s) with the logged mean.
    State {
        t: f64,
        mean: Option<[f64; 2]>,
    },
}

fn detection(d: &TagDetection) -> Detection {
    Detection {
        t: d.t,
        vehicle: d.vehicle,
        observer: ObserverPose {
            x: d.observer_x,
            y: d.observer_y,
            yaw: d.observer_yaw,
        },
        bearing: d.bearing,
        range: d.range,
    }
}

/// One run's inputs.
struct Run {
    name: String,
    epoch: f64,
    animal: TruthTrack,
    vehicles: BTreeMap<u32, TruthTrack>,
    /// The first log's events in order.
    events: Vec<Event>,
    /// Every vehicle's own detections.
    own: Vec<Detection>,
}

fn load(dir: &Path) -> Result<Run, String> {
    let epoch = epoch(dir)?;
    let animal = TruthTrack::read_csv(&dir.join("animal1-truth.csv")).map_err(|e| e.to_string())?;
    let mut logs: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| format!("{}: {e}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    logs.sort();
    let mut vehicles = BTreeMap::new();
    let mut events = Vec::new();
    let mut own = Vec::new();
    for (k, log) in logs.iter().enumerate() {
        let mut reader = LogReader::open(log).map_err(|e| format!("{}: {e}", log.display()))?;
        while let Some(m) = reader
            .next_message()
            .map_err(|e| format!("{}: {e}", log.display()))?
        {
            let Ok(record) = m.telemetry() else { continue };
            match record {
                Telemetry::TagDetection(d) => {
                    if d.origin == DetectionOrigin::Own {
                        own.push(detection(&d));
                    }
                    if k == 0 {
                        events.push(Event::Detection(detection(&d)));
                    }
                }
                Telemetry::TrackerState(s) if k == 0 => {
                    events.push(Event::State {
                        t: s.t,
                        mean: s.mean,
                    });
                }
                _ => {}
            }
        }
    }
    for id in own
        .iter()
        .map(|d| d.vehicle)
        .collect::<std::collections::BTreeSet<_>>()
    {
        let path = dir.join(format!("auv{id}-truth.csv"));
        if let Ok(track) = TruthTrack::read_csv(&path) {
            vehicles.insert(id, track);
        }
    }
    own.sort_by(|a, b| a.apply_order(b));
    Ok(Run {
        name: dir.display().to_string(),
        epoch,
        animal,
        vehicles,
        events,
        own,
    })
}

/// The events of `--order ideal`: own detections at their time, estimates at the log's times.
fn ideal_events(run: &Run) -> Vec<Event> {
    let mut states: Vec<Event> = run
        .events
        .iter()
        .filter(|e| matches!(e, Event::State { .. }))
        .cloned()
        .collect();
    let mut out = Vec::with_capacity(states.len() + run.own.len());
    let mut dets = run.own.iter().peekable();
    for s in states.drain(..) {
        let Event::State { t, .. } = s else { continue };
        while let Some(d) = dets.next_if(|d| d.t <= t) {
            out.push(Event::Detection(*d));
        }
        out.push(s);
    }
    out
}

/// One estimate against the truth (times from the truth's 0).
#[derive(Debug, Clone, Copy)]
struct Sample {
    t: f64,
    error: f64,
    inside: bool,
    ess: f64,
    /// sqrt of the covariance's largest eigenvalue (m).
    sd_major: f64,
    since_detection: f64,
    /// Along (+ ahead) and across the animal's true heading: the error's components (m).
    along: f64,
    across: f64,
    /// |logged mean - replayed mean| (m), when logged.
    logged_diff: Option<f64>,
    /// The estimate's mean velocity and the truth's (m/s, east and north; the truth's from its
    /// positions 1 s either side).
    velocity: [f64; 2],
    true_velocity: [f64; 2],
    /// Circular standard deviation of the particles' headings (rad).
    heading_sd: f64,
}

#[derive(Debug, Default)]
struct Scored {
    samples: Vec<Sample>,
    initialised: usize,
    reinit_collapse: usize,
    outliers: usize,
    reinit_gap: usize,
    resampled: usize,
    updated: usize,
    refused: usize,
}

fn replay(run: &Run, config: &TrackerConfig, order: Order) -> Scored {
    let mut tracker = Tracker::new(config.clone()).expect("validated");
    let ideal;
    let events = match order {
        Order::Log => &run.events,
        Order::Ideal => {
            ideal = ideal_events(run);
            &ideal
        }
    };
    let mut out = Scored::default();
    for e in events {
        match e {
            Event::Detection(d) => match tracker.update(*d) {
                Ok(a) => match a.outcome {
                    Outcome::Initialised => out.initialised += 1,
                    Outcome::Updated { resampled, .. } => {
                        out.updated += 1;
                        out.resampled += usize::from(resampled);
                    }
                    Outcome::Outlier { .. } => out.outliers += 1,
                    Outcome::Reinitialised { reason } => match reason {
                        estimation::tracker::LostReason::EssCollapse { .. } => {
                            out.reinit_collapse += 1
                        }
                        estimation::tracker::LostReason::NoDetection { .. } => out.reinit_gap += 1,
                    },
                },
                Err(_) => out.refused += 1,
            },
            Event::State { t, mean } => {
                let Some(est) = tracker.estimate_at(*t) else {
                    continue;
                };
                let Some(truth) = run.animal.pose_at(t - run.epoch) else {
                    continue;
                };
                let d = [truth.x - est.mean[0], truth.y - est.mean[1]];
                let c = est.covariance;
                let det = c[0][0] * c[1][1] - c[0][1] * c[1][0];
                let m2 = if det > 0.0 {
                    (c[1][1] * d[0] * d[0] - 2.0 * c[0][1] * d[0] * d[1] + c[0][0] * d[1] * d[1])
                        / det
                } else {
                    f64::INFINITY
                };
                let tr = c[0][0] + c[1][1];
                let major = 0.5 * tr + (0.25 * tr * tr - det).max(0.0).sqrt();
                let (s, co) = truth.theta.sin_cos();
                let tt = t - run.epoch;
                let true_velocity =
                    match (run.animal.pose_at(tt - 1.0), run.animal.pose_at(tt + 1.0)) {
                        (Some(a), Some(b)) => [(b.x - a.x) / 2.0, (b.y - a.y) / 2.0],
                        _ => [f64::NAN; 2],
                    };
                let (hc, hs) = tracker.particles().iter().fold((0.0, 0.0), |(c, s), p| {
                    (
                        c + p.weight * p.heading.cos(),
                        s + p.weight * p.heading.sin(),
                    )
                });
                let r = hc.hypot(hs).min(1.0);
                out.samples.push(Sample {
                    velocity: est.velocity,
                    true_velocity,
                    heading_sd: (-2.0 * r.ln()).sqrt(),
                    t: t - run.epoch,
                    error: d[0].hypot(d[1]),
                    inside: m2 <= CHI2_2_95,
                    ess: est.ess,
                    sd_major: major.sqrt(),
                    since_detection: tracker.last_detection_t().map_or(f64::NAN, |l| t - l),
                    along: -(d[0] * co + d[1] * s),
                    across: -(-d[0] * s + d[1] * co),
                    logged_diff: mean.map(|m| (m[0] - est.mean[0]).hypot(m[1] - est.mean[1])),
                });
            }
        }
    }
    out
}

fn stats(v: &mut [f64]) -> (f64, f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    (v.iter().sum::<f64>() / v.len() as f64, at(0.5), at(0.95))
}

fn wrap(a: f64) -> f64 {
    (a + PI).rem_euclid(2.0 * PI) - PI
}

/// Each detection's bearing error: from the stamped pose and from the true one.
fn detection_report(run: &Run) -> String {
    let mut text = String::new();
    let (mut stamped, mut true_pose, mut yaw_err, mut pos_err) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut outliers = 0;
    let mut ranges = Vec::new();
    for d in &run.own {
        let t = d.t - run.epoch;
        let Some(a) = run.animal.pose_at(t) else {
            continue;
        };
        let o = d.observer;
        let phi = wrap((a.y - o.y).atan2(a.x - o.x) - o.yaw).abs();
        let e1 = d.bearing - phi;
        if let Some(v) = run.vehicles.get(&d.vehicle).and_then(|v| v.pose_at(t)) {
            let phi_true = wrap((a.y - v.y).atan2(a.x - v.x) - v.theta).abs();
            if t >= 60.0 {
                ranges.push((a.x - v.x).hypot(a.y - v.y));
            }
            true_pose.push(d.bearing - phi_true);
            yaw_err.push(wrap(o.yaw - v.theta));
            pos_err.push((o.x - v.x).hypot(o.y - v.y));
        }
        if e1.abs() > 1.0 {
            outliers += 1;
        } else {
            stamped.push(e1);
        }
    }
    let moments = |v: &[f64]| {
        let n = v.len().max(1) as f64;
        let m = v.iter().sum::<f64>() / n;
        let sd = (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n).sqrt();
        (m, sd)
    };
    let robust = |v: &[f64]| {
        let inl: Vec<f64> = v.iter().copied().filter(|e| e.abs() <= 1.0).collect();
        moments(&inl)
    };
    let (m1, s1) = moments(&stamped);
    let (m2, s2) = robust(&true_pose);
    let (m3, s3) = moments(&yaw_err);
    let (m4, s4) = moments(&pos_err);
    let _ = writeln!(
        text,
        "  detections {}: |err| > 1 rad (false or mirror-folded) {outliers}",
        run.own.len()
    );
    let _ = writeln!(
        text,
        "  bearing error from the stamped pose (|e| <= 1 rad): mean {m1:+.3} sd {s1:.3} rad"
    );
    let _ = writeln!(
        text,
        "  bearing error from the true pose    (|e| <= 1 rad): mean {m2:+.3} sd {s2:.3} rad"
    );
    let _ = writeln!(
        text,
        "  stamped pose - true pose: yaw mean {m3:+.4} sd {s3:.4} rad, position mean {m4:.2} sd {s4:.2} m"
    );
    let (rm, rmed, rp95) = stats(&mut ranges);
    let _ = writeln!(
        text,
        "  true range at a detection from 60 s on: mean {rm:.1} m, median {rmed:.1} m, p95 {rp95:.1} m, least {:.1} m",
        ranges.first().copied().unwrap_or(f64::NAN)
    );
    let gaps: Vec<f64> = run.own.windows(2).map(|w| w[1].t - w[0].t).collect();
    let mut g = gaps.clone();
    let (gm, gmed, gp95) = stats(&mut g);
    let _ = writeln!(
        text,
        "  gap between the fleet's detections: mean {gm:.1} s, median {gmed:.1} s, p95 {gp95:.1} s, max {:.1} s",
        g.last().copied().unwrap_or(f64::NAN)
    );
    text
}

fn windows_report(samples: &[Sample], from: f64) -> String {
    let mut text = String::new();
    let s: Vec<&Sample> = samples.iter().filter(|s| s.t >= from).collect();
    let bins = [0.0, 2.0, 5.0, 10.0, 20.0, 40.0, f64::INFINITY];
    let _ = writeln!(text, "  error by time since the last detection:");
    for w in bins.windows(2) {
        let mut v: Vec<f64> = s
            .iter()
            .filter(|x| x.since_detection >= w[0] && x.since_detection < w[1])
            .map(|x| x.error)
            .collect();
        let n = v.len();
        let (m, med, p95) = stats(&mut v);
        let _ = writeln!(
            text,
            "    [{:>4}, {:>4}) s: {n:>5} samples, mean {m:.2} median {med:.2} p95 {p95:.2} m",
            w[0], w[1]
        );
    }
    let _ = writeln!(text, "  error by run time (60 s windows):");
    let mut t0 = 0.0;
    while t0 < 600.0 {
        let mut v: Vec<f64> = samples
            .iter()
            .filter(|x| x.t >= t0 && x.t < t0 + 60.0)
            .map(|x| x.error)
            .collect();
        let mut ess: Vec<f64> = samples
            .iter()
            .filter(|x| x.t >= t0 && x.t < t0 + 60.0)
            .map(|x| x.ess)
            .collect();
        let mut sd: Vec<f64> = samples
            .iter()
            .filter(|x| x.t >= t0 && x.t < t0 + 60.0)
            .map(|x| x.sd_major)
            .collect();
        let (m, med, p95) = stats(&mut v);
        let (essm, _, _) = stats(&mut ess);
        let (sdm, _, _) = stats(&mut sd);
        let _ = writeln!(
            text,
            "    [{t0:>3}, {:>3}) s: mean {m:6.2} median {med:6.2} p95 {p95:6.2} m, mean ESS {essm:6.0}, mean major sd {sdm:5.2} m",
            t0 + 60.0
        );
        t0 += 60.0;
    }
    let along: Vec<f64> = s.iter().map(|x| x.along).collect();
    let across: Vec<f64> = s.iter().map(|x| x.across).collect();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt();
    let _ = writeln!(
        text,
        "  estimate - truth along the animal's heading: mean {:+.2} rms {:.2} m; across: mean {:+.2} rms {:.2} m",
        mean(&along),
        rms(&along),
        mean(&across),
        rms(&across)
    );
    text
}

fn write_series(path: &Path, samples: &[Sample]) -> std::io::Result<()> {
    let mut text = String::from(
        "t,error,inside,ess,sd_major,since_detection,along,across,vx,vy,true_vx,true_vy,heading_sd\n",
    );
    for s in samples {
        let _ = writeln!(
            text,
            "{:.2},{:.3},{},{:.1},{:.3},{:.2},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3}",
            s.t,
            s.error,
            u8::from(s.inside),
            s.ess,
            s.sd_major,
            s.since_detection,
            s.along,
            s.across,
            s.velocity[0],
            s.velocity[1],
            s.true_velocity[0],
            s.true_velocity[1],
            s.heading_sd
        );
    }
    std::fs::write(path, text)
}

fn main() {
    let args = parse_args();
    let config = tracker_config(&args).unwrap_or_else(|e| {
        eprintln!("retrack: {e}");
        std::process::exit(2)
    });
    let runs: Vec<Run> = args
        .dirs
        .iter()
        .map(|d| {
            load(d).unwrap_or_else(|e| {
                eprintln!("retrack: {e}");
                std::process::exit(1)
            })
        })
        .collect();
    let mut pooled = Vec::new();
    let mut run_means = Vec::new();
    for (k, run) in runs.iter().enumerate() {
        if args.detections {
            println!("{}:", run.name);
            print!("{}", detection_report(run));
        }
        for seed in 0..args.seeds {
            let c = TrackerConfig {
                seed: config.seed + seed,
                ..config.clone()
            };
            let scored = replay(run, &c, args.order);
            let from: Vec<&Sample> = scored.samples.iter().filter(|s| s.t >= args.from).collect();
            let mut e: Vec<f64> = from.iter().map(|s| s.error).collect();
            pooled.extend(e.iter().copied());
            let inside = from.iter().filter(|s| s.inside).count() as f64 / from.len().max(1) as f64;
            let (m, med, p95) = stats(&mut e);
            run_means.push(m);
            let diff = scored
                .samples
                .iter()
                .filter_map(|s| s.logged_diff)
                .fold(0.0f64, f64::max);
            println!(
                "{} seed {}: mean {m:.2} median {med:.2} p95 {p95:.2} m, in 95% ellipse {inside:.3}, \
                 updates {} (resampled {}), outliers {}, reinit collapse {} gap {}, refused {}, max |logged - replayed| {diff:.3} m",
                run.name, c.seed, scored.updated, scored.resampled, scored.outliers, scored.reinit_collapse,
                scored.reinit_gap, scored.refused
            );
            if seed == 0 {
                if args.windows {
                    print!("{}", windows_report(&scored.samples, args.from));
                }
                if let (Some(path), 0) = (&args.series, k) {
                    if let Err(e) = write_series(path, &scored.samples) {
                        eprintln!("retrack: {}: {e}", path.display());
                    }
                }
            }
        }
    }
    let (m, med, p95) = stats(&mut pooled);
    let (rm_lo, rm_hi) = run_means
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    println!(
        "pooled: mean {m:.2} median {med:.2} p95 {p95:.2} m; run means {rm_lo:.2}-{rm_hi:.2} m over {} runs",
        run_means.len()
    );
}
