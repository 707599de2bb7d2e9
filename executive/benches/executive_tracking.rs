//! The control period's wall time with the tracker on: `ExecutiveCore::period` (the pure core)
//! for vehicle 0 of configs/track-three-vehicles.toml (`[executive.targets] source = "tracker"`,
//! 2000 particles), at its dt = 0.5 s over a simulated mission (default 600 s). Fed as on the
//! vehicle: the frontseat's `$OSI` and `$C` before each period, the two peers' fleet reports at
//! 2 Hz, and the tag's pings every 2 s heard by the seeded receiver model of each vehicle: the own
//! receiver's lines (stamped and applied inside a period, when the pose covers them), the peers'
//! detections over the fleet link half a second after they were heard (applied as they come,
//! outside the period). About one detection every 4 s pooled over the three vehicles. Prints
//! p50, p99 and max of `period()` as `bench-figure:` lines (the aim: p99 under 1 ms), and the
//! same for the periods that applied an own detection. Wall time: on a loaded machine a
//! preempted period shows in p99 and max (the summary line says when the slowest one was).
//!
//! `cargo bench -p executive --bench executive_tracking [-- MISSION_S]`.

use std::collections::VecDeque;
use std::f64::consts::{FRAC_PI_2, PI};
use std::hint::black_box;
use std::time::Instant;

use drivers::frontseat::FrontseatEvent;
use drivers::receiver::{CircumFormat, ReceivedLine, ReceiverFormat};
use estimation::geodesy::{Enu, LocalFrame};
use estimation::tracker::{Detection, ObserverPose};
use executive::core::{FleetReport, SharedDetection};
use executive::ExecutiveCore;
use mission::agent::MissionState;
use mission::config::MissionConfig;
use uvc_sim::acoustic::{PingSchedule, ReceiverModel, ReceiverModelConfig};

mod support;

const TRACK: &str = include_str!("../../configs/track-three-vehicles.toml");
/// The config's `[lab.receiver]`: the tag, and the first vehicle's receiver seed.
const TAG: u32 = 4711;
const RECEIVER_SEED: u64 = 100;
/// Vehicles circle the animal at the config's R_des, evenly spaced in phase, at this rate.
const RADIUS_M: f64 = 25.0;
const CIRCLE_RATE: f64 = -0.04; // rad/s, clockwise: 1 m/s on 25 m
/// A fleet datagram's delay: a peer's detection arrives this long after it was heard.
const FLEET_DELAY_S: f64 = 0.5;

/// The animal: 0.25 m/s, slowly turning.
fn animal(t: f64) -> [f64; 2] {
    let heading = 0.5 + 0.3 * (t / 200.0).sin();
    let s = 0.25 * t;
    [s * heading.cos(), s * heading.sin()]
}

/// Vehicle `k`'s pose at `t`: on the circle about the animal, a third of a turn from the next.
fn pose(k: usize, t: f64) -> ObserverPose {
    let c = animal(t);
    let phase = CIRCLE_RATE * t + 2.0 * PI * k as f64 / 3.0;
    ObserverPose {
        x: c[0] + RADIUS_M * phase.cos(),
        y: c[1] + RADIUS_M * phase.sin(),
        // clockwise: the heading lags the phase by a right angle
        yaw: phase - FRAC_PI_2,
    }
}

/// The frontseat's answer for vehicle 0 at `t`: `$C` then `$OSI`.
fn answer(frame: &LocalFrame, t: f64) -> [FrontseatEvent; 2] {
    let p = pose(0, t);
    let g = frame.to_geodetic(&Enu::new(p.x, p.y, 0.0));
    support::frontseat_answer(t, g.lat_deg, g.lon_deg, p.yaw, 1.94)
}

fn report(k: usize, t: f64) -> FleetReport {
    let p = pose(k, t);
    FleetReport {
        id: k as u32,
        t,
        x: p.x,
        y: p.y,
        yaw: p.yaw,
        v: RADIUS_M * CIRCLE_RATE.abs(),
        omega: CIRCLE_RATE,
        cluster: Some(0),
        order: Some(k),
        state: MissionState::Circumnavigate,
    }
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// p50, p99 and max of `us` as figures named `what`.
fn figures(what: &str, mut us: Vec<f64>) {
    us.sort_by(f64::total_cmp);
    for (name, p) in [("p50", 0.5), ("p99", 0.99)] {
        let v = percentile(&us, p);
        println!("bench-figure: executive + tracker: {what} {name} | {v:.0} us");
    }
    let max = us.last().copied().unwrap_or(f64::NAN);
    println!("bench-figure: executive + tracker: {what} max | {max:.0} us");
}

fn main() {
    // `cargo bench` passes `--bench`; take the number that parses.
    let mission_s = std::env::args()
        .find_map(|a| a.parse::<f64>().ok())
        .unwrap_or(600.0);
    let mission = MissionConfig::from_toml_str(TRACK).expect("tracking config");
    let facts = mission.check().expect("tracking config checks");
    let exec = executive::ExecutiveConfig::from_mission(&mission)
        .expect("valid [executive]")
        .expect("[executive]");
    let origin = exec.origin.expect("the config has an origin");
    let frame = LocalFrame::new(origin).expect("origin");
    let dt = mission.control.dt;
    let mut core = ExecutiveCore::new(&mission, &facts, &exec, 0, 0.0).expect("core");
    support::connect(&mut core);

    let receiver = |k: usize| {
        ReceiverModel::new(ReceiverModelConfig {
            tag: TAG,
            seed: RECEIVER_SEED + k as u64,
            ..ReceiverModelConfig::default()
        })
        .expect("receiver model")
    };
    let mut receivers: Vec<ReceiverModel> = (0..3).map(receiver).collect();
    let mut pings = PingSchedule::new(receivers[0].config(), 0.0, RECEIVER_SEED);
    // (arrival time, detection) of the peers' detections on their way over the fleet link
    let mut in_flight: VecDeque<(f64, SharedDetection)> = VecDeque::new();
    let mut own_lines: VecDeque<(f64, ReceivedLine)> = VecDeque::new();

    let (mut all, mut with_detection) = (Vec::new(), Vec::new());
    let (mut own, mut peer, mut pings_heard) = (0usize, 0usize, 0usize);
    let periods = (mission_s / dt).round() as usize;
    // (mission time, wall time) of the slowest period: on a loaded machine it moves from run to
    // run (preemption), where a slow stage of the period would not
    let mut slowest = (0.0, 0.0);
    let started = Instant::now();
    for i in 1..=periods {
        let now = i as f64 * dt;
        while let Some(t) = pings.pop_due(now) {
            pings_heard += 1;
            for (k, rx) in receivers.iter_mut().enumerate() {
                let Some(d) = rx.on_ping_with_truth(t, pose(k, t), animal(t)) else {
                    continue;
                };
                if k == 0 {
                    let text = CircumFormat.format(&d.raw);
                    let line = ReceivedLine {
                        result: CircumFormat.parse(&text),
                        line: text.trim_end().to_string(),
                    };
                    own_lines.push_back((d.t, line));
                } else {
                    let detection = Detection {
                        t: d.t,
                        vehicle: k as u32,
                        observer: pose(k, d.t),
                        bearing: d.raw.bearing_deg.to_radians(),
                        range: d.raw.range_m,
                    };
                    in_flight.push_back((
                        d.t + FLEET_DELAY_S,
                        SharedDetection {
                            tag: TAG,
                            detection,
                        },
                    ));
                }
            }
        }
        // what arrived since the last period, in time order: own lines, peer detections, reports
        while own_lines.front().is_some_and(|(t, _)| *t <= now) {
            let (t, line) = own_lines.pop_front().expect("front exists");
            black_box(core.on_receiver_line(t, &line));
            own += 1;
        }
        while in_flight.front().is_some_and(|(t, _)| *t <= now) {
            let (t, shared) = in_flight.pop_front().expect("front exists");
            black_box(core.on_peer_detection(t, shared));
            peer += 1;
        }
        for k in 1..3 {
            black_box(core.on_peer_report(now, report(k, now)));
        }
        for ev in answer(&frame, now) {
            black_box(core.on_frontseat(now, &ev));
        }
        let t0 = Instant::now();
        let period = black_box(core.period(black_box(now)));
        let us = t0.elapsed().as_secs_f64() * 1e6;
        if us > slowest.1 {
            slowest = (now, us);
        }
        all.push(us);
        if !period.share.is_empty() {
            with_detection.push(us);
        }
    }
    let detections = own + peer;
    println!(
        "{periods} periods over {mission_s} s ({:.1} s of wall time): {pings_heard} pings, \
         {own} own and {peer} peer detections (one every {:.1} s), {} periods applied an own one; \
         the slowest at t = {:.1} s ({:.0} us)",
        started.elapsed().as_secs_f64(),
        mission_s / detections.max(1) as f64,
        with_detection.len(),
        slowest.0,
        slowest.1,
    );
    figures("control period", all);
    figures("period applying an own detection", with_detection);
}
