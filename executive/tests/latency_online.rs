//! The GPS latency tracked online by the executive core (`[executive.fix_latency_estimate]`), in
//! closed loop with the simulated Iver2's pure vehicle model (uvc_sim: actuation lags,
//! GPS latency and noise, compass noise, a current): the core commands the vehicle through the
//! lab mission (transit, then circling), fixes arrive as `$OSI` positions (no UTC of their own)
//! when the model reports them, with latencies the executive is not told.

use drivers::frontseat::{FrontseatEvent, HelmCommand};
use drivers::sentence::Sentence;
use estimation::geodesy::{Enu, Geodetic, LocalFrame};
use executive::{ExecutiveCore, HelmAction};
use mission::config::MissionConfig;
use telemetry::Telemetry;
use uvc_sim::{Actuators, ModelParams, Pose, VehicleModel};

const LAB: &str = include_str!("../../configs/lab-one-vehicle.toml");

/// The lab mission, tracking the latency online from a configured 1 s, and a fix staleness
/// limit above the largest latency (a fix is as old as its latency when it arrives).
fn config() -> String {
    let cut = LAB
        .find("\n# The envelope every vehicle stays in")
        .expect("the shipped safety table");
    format!(
        "{}\n[executive.safety]\nfix_stale_s = 12.0\n\n[executive.fix_latency_estimate]\n",
        &LAB[..cut]
    )
}

/// What one run saw: the latency in use at the end, and the logged estimates (t, latency).
struct Run {
    last: f64,
    logged: Vec<(f64, f64)>,
}

fn run(latency: f64, seed: u64, duration_s: f64) -> Run {
    let mission = MissionConfig::from_toml_str(&config()).expect("config");
    let facts = mission.check().expect("checks");
    let exec = executive::ExecutiveConfig::from_mission(&mission)
        .expect("valid [executive]")
        .expect("[executive]");
    let origin = exec.origin.expect("the lab has an origin");
    let frame = LocalFrame::new(origin).expect("frame");
    let mut core = ExecutiveCore::new(&mission, &facts, &exec, 0, 0.0).expect("core");
    let target = "test".to_string();
    core.on_frontseat(0.0, &FrontseatEvent::Connected { t: 0.0, target });
    let params = ModelParams {
        gps_latency_s: latency,
        current_mps: [0.1 * (seed as f64).cos(), 0.1 * (seed as f64).sin()],
        ..ModelParams::default()
    };
    let start = Pose {
        x: 0.0,
        y: 0.0,
        yaw: std::f64::consts::FRAC_PI_2,
    };
    let mut model = VehicleModel::new(params, exec.actuator.clone(), start, 0.0, seed);
    let (dt, period) = (0.05, mission.control.dt);
    let mut last_valid = f64::NEG_INFINITY;
    let mut next_period = 0.0;
    let mut logged = Vec::new();
    for step in 0..=(duration_s / dt) as usize {
        let t = step as f64 * dt;
        if step % 5 == 0 {
            let yaw = model.measure_yaw();
            let compass = (90.0 - yaw.to_degrees()).rem_euclid(360.0);
            let Ok(Sentence::Compass(compass)) =
                Sentence::parse_body(&format!("C{compass:.2}P0.0R0.0T20.0D0.0"))
            else {
                panic!("compass sentence");
            };
            core.on_frontseat(t, &FrontseatEvent::Compass { t, compass });
        }
        if let Some(f) = model.last_fix().filter(|f| f.t_valid > last_valid) {
            last_valid = f.t_valid;
            let geo: Geodetic = frame.to_geodetic(&Enu::new(f.x, f.y, 0.0));
            let body = format!(
                "OSI,8080808F80,N,0,{:.8},{:.8},1.09,0.0,N,0.0,P0.0,0.00,backseat,0,{t:.3}",
                geo.lat_deg, geo.lon_deg
            );
            let Ok(Sentence::Osi(osi)) = Sentence::parse_body(&body) else {
                panic!("osi sentence");
            };
            core.on_frontseat(t, &FrontseatEvent::Osi { t, osi });
        }
        if t >= next_period - 1e-9 {
            next_period += period;
            let out = core.period(t);
            logged.extend(out.records.iter().filter_map(|r| match r {
                Telemetry::MotionEstimate(m) => m.fix_latency_s.map(|l| (t, l)),
                _ => None,
            }));
            match out.helm {
                HelmAction::Hold(HelmCommand::Primitive(omp)) => {
                    model.set_actuators(Actuators {
                        yaw_top: omp.yaw_top,
                        yaw_bottom: omp.yaw_bottom,
                        motor: omp.motor,
                        ..Actuators::NEUTRAL
                    });
                }
                HelmAction::Hold(_) => {}
                HelmAction::Release | HelmAction::Abort => model.set_actuators(Actuators::NEUTRAL),
            }
        }
        model.step(dt);
    }
    Run {
        last: core.fix_latency_s(),
        logged,
    }
}

/// Latencies the executive is not told, 0 to 8 s.
const LATENCIES: [f64; 6] = [0.0, 0.7, 2.3, 4.1, 6.6, 8.0];

/// The bound, 0.3 s, on every estimate logged from 300 s on (the window's defaults: 600 s,
/// refit every 10 s, no compass offset). Measured (6 latencies x 4 seeds, currents of 0.1 m/s in
/// four directions, the lab mission for 600 s): logged estimates -0.210..+0.098 s off, the ones
/// in use at 600 s -0.117..+0.058 s; with a 300 s window the worst was 0.266 s over 2 seeds.
#[test]
fn online_latency_is_within_0_3_s_from_0_to_8_s() {
    let mut worst: f64 = 0.0;
    for &latency in &LATENCIES {
        for seed in 1..=4u64 {
            let r = run(latency, seed, 600.0);
            // from 300 s on (one window of driving), every estimate logged
            let settled: Vec<f64> = r
                .logged
                .iter()
                .filter(|(t, _)| *t >= 300.0)
                .map(|(_, l)| *l)
                .collect();
            assert!(
                !settled.is_empty(),
                "latency {latency}, seed {seed}: none logged"
            );
            let (lo, hi) = settled
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &l| {
                    (a.min(l), b.max(l))
                });
            eprintln!(
                "latency {latency:.1} seed {seed}: in use at the end {:.3}; logged from 300 s: {lo:.3}..{hi:.3}",
                r.last
            );
            worst = worst.max((lo - latency).abs()).max((hi - latency).abs());
        }
    }
    eprintln!("worst |error| {worst:.3} s");
    assert!(worst < 0.3, "worst |error| {worst:.3} s");
}
