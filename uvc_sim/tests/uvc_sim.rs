//! A scripted backseat against the simulated Iver2 over TCP loopback and over a pseudo-terminal.
//!
//! Every test runs the real server at a high time scale and reads the simulation clock from the
//! simulator's extra `$OSI` field, so the checks do not depend on how busy the machine is.

use std::path::Path;
use std::time::Duration;

use drivers::codec::{Decoded, SentenceCodec};
use drivers::sentence::{
    Ack, AckError, AckType, Actuators, Compass, DataRequest, Gprmc, Mode, OmStart, Omp, Oms, Osd,
    Osi, SafetyError, Sentence, SentenceError,
};
use estimation::geodesy::{Geodetic, LocalFrame};
use futures::{SinkExt, StreamExt};
use tokio::io::{AsyncRead, AsyncWrite};
use tokio::time::timeout;
use tokio_util::codec::Framed;
use uvc_sim::{CommandLapse, Endpoint, Fault, ServeOptions, Server, SimConfig, VehicleConfig};

trait Io: AsyncRead + AsyncWrite + Unpin + Send {}
impl<T: AsyncRead + AsyncWrite + Unpin + Send> Io for T {}
type Link = Framed<Box<dyn Io>, SentenceCodec>;

#[derive(Clone, Copy, Debug)]
enum Via {
    Tcp,
    Pty,
}

const WALL_LIMIT: Duration = Duration::from_secs(60);

fn vehicle(name: &str) -> VehicleConfig {
    VehicleConfig {
        name: name.to_string(),
        start_in_mission: true,
        seed: 42,
        ..VehicleConfig::default()
    }
}

async fn start(vehicles: Vec<VehicleConfig>, scale: f64, pty: bool) -> Server {
    let config = SimConfig {
        time_scale: scale,
        step_s: 0.05,
        vehicle: vehicles,
        animal: Vec::new(),
        uvc: Default::default(),
    };
    let options = ServeOptions {
        port: Some(0),
        pty,
        ..ServeOptions::default()
    };
    Server::start(config, options).await.expect("server starts")
}

async fn connect(endpoint: &Endpoint, via: Via) -> Link {
    let io: Box<dyn Io> = match via {
        Via::Tcp => Box::new(
            tokio::net::TcpStream::connect(endpoint.tcp)
                .await
                .expect("tcp connect"),
        ),
        Via::Pty => {
            let path = endpoint.pty.as_ref().expect("pty path").to_string_lossy();
            let port = tokio_serial::new(path.as_ref(), 19200);
            Box::new(tokio_serial::SerialStream::open(&port).expect("open pty"))
        }
    };
    Framed::new(io, SentenceCodec::new())
}

/// What one `$OSD` poll brought back.
#[derive(Debug, Default)]
struct Snapshot {
    /// Simulation clock of the `$OSI` (s).
    t: Option<f64>,
    osi: Option<Osi>,
    compass: Option<Compass>,
    gps: Option<Gprmc>,
    acks: Vec<Ack>,
    errors: Vec<SentenceError>,
}

fn osd() -> Sentence {
    Sentence::Osd(Osd {
        requests: vec![
            DataRequest::Compass,
            DataRequest::Gps,
            DataRequest::State,
            DataRequest::Power,
        ],
    })
}

fn omp(motor: u8, fin: u8, timeout_s: u32) -> Sentence {
    Sentence::Omp(Omp::from_actuators(
        Actuators::with_motor_and_fin(motor, fin),
        timeout_s,
    ))
}

fn oms(heading_deg: f64, speed_kn: f64, timeout_s: u32) -> Sentence {
    Sentence::Oms(Oms {
        heading_deg,
        depth: 0.0,
        max_pitch_deg: 20.0,
        speed_kn,
        timeout_s,
    })
}

/// Sends `commands` then `$OSD` and reads until the `$OSD`'s `$ACK` (even one with a bad
/// checksum). None if the link closed or went quiet for 2 s of wall time.
async fn poll(link: &mut Link, commands: &[Sentence]) -> Option<Snapshot> {
    poll_quiet(link, commands, Duration::from_secs(2)).await
}

/// `poll` with a given wall-clock quiet time that ends it.
async fn poll_quiet(link: &mut Link, commands: &[Sentence], quiet: Duration) -> Option<Snapshot> {
    for c in commands {
        link.send(c).await.ok()?;
    }
    link.send(&osd()).await.ok()?;
    let mut snap = Snapshot::default();
    for _ in 0..200 {
        let item: Decoded = timeout(quiet, link.next()).await.ok()??.ok()?;
        let end = item.line.starts_with("$ACK,8,");
        match item.result {
            Ok(Sentence::Osi(osi)) => {
                snap.t = osi.sim_clock_s();
                snap.osi = Some(osi);
            }
            Ok(Sentence::Compass(c)) => snap.compass = Some(c),
            Ok(Sentence::Gprmc(g)) => snap.gps = Some(g),
            Ok(Sentence::Ack(a)) => snap.acks.push(a),
            Ok(_) => {}
            Err(e) => snap.errors.push(e),
        }
        if end {
            return Some(snap);
        }
    }
    None
}

/// Least-squares slope of y on x.
fn slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let mx = points.iter().map(|p| p.0).sum::<f64>() / n;
    let my = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    sxy / sxx
}

/// Adds 360s so a heading series has no jumps.
fn unwrap_deg(series: &mut [(f64, f64)]) {
    for i in 1..series.len() {
        let d = series[i].1 - series[i - 1].1;
        let k = (d / 360.0).round();
        for p in series[i..].iter_mut() {
            p.1 -= 360.0 * k;
        }
    }
}

fn frame(config: &VehicleConfig) -> LocalFrame {
    LocalFrame::new(Geodetic::new(
        config.origin.lat_deg,
        config.origin.lon_deg,
        0.0,
    ))
    .unwrap()
}

/// Reads a truth CSV into (header, rows).
fn read_truth(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

/// Constant `$OMP`: straight at motor 189 then turning with fin 148. The backseat measures v
/// from GPS fixes and omega from the compass and both must match the actuator map.
async fn constant_omp_gives_the_mapped_v_and_omega(via: Via) {
    let dir = tempfile::tempdir().unwrap();
    let truth = dir.path().join("truth.csv");
    let mut config = vehicle("auv1");
    config.truth_csv = Some(truth.clone());
    let map = config.actuator.clone();
    let server = start(vec![config.clone()], 40.0, matches!(via, Via::Pty)).await;
    let mut link = connect(&server.endpoints()[0], via).await;
    let frame = frame(&config);
    let (motor, fin) = (189u8, 148u8);
    let v_map = map.speed(motor); // 1.25 m/s
    let omega_map = map.turn_rate(motor, fin); // 0.1 rad/s
    let mut fixes = Vec::new(); // (t_valid, e, n) while straight
    let mut headings = Vec::new(); // (t, compass deg) while turning
    let mut osi_speeds = Vec::new();
    let run = async {
        for _ in 0..20_000 {
            let snap = poll(&mut link, &[]).await.expect("poll");
            let t = snap.t.expect("sim clock");
            let fin_now = if t < 40.0 {
                Actuators::NEUTRAL_BYTE
            } else {
                fin
            };
            let snap = poll(&mut link, &[omp(motor, fin_now, 20)])
                .await
                .expect("poll");
            assert!(snap.acks.iter().all(|a| a.is_ok()), "{:?}", snap.acks);
            let t = snap.t.expect("sim clock");
            if let (Some(g), true) = (&snap.gps, (20.0..38.0).contains(&t)) {
                if let (true, Some(lat), Some(lon), Some(time)) =
                    (g.valid, g.lat_deg, g.lon_deg, g.time)
                {
                    let p = frame.to_enu(&Geodetic::new(lat, lon, 0.0));
                    fixes.push((time.seconds_of_day(), p.e, p.n));
                }
            }
            if (65.0..90.0).contains(&t) {
                headings.push((t, snap.compass.expect("compass").heading_deg));
                osi_speeds.push(snap.osi.expect("osi").speed_kn.unwrap() * 1852.0 / 3600.0);
            }
            if t >= 90.0 {
                return;
            }
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
        panic!("simulation did not reach t = 90 s");
    };
    timeout(WALL_LIMIT, run)
        .await
        .expect("within the wall limit");
    drop(link);
    server.shutdown().await.unwrap();

    // Speed from GPS: least squares of position on fix time over 18 s of straight running. The
    // vehicle starts facing north; noise 0.5 m per fix over ~18 fixes spread over 18 s gives a
    // slope error of ~0.03 m/s (1 sigma), so 0.1 m/s is > 3 sigma.
    fixes.dedup_by(|a, b| a.0 == b.0);
    assert!(fixes.len() >= 12, "only {} fixes", fixes.len());
    let ve = slope(&fixes.iter().map(|f| (f.0, f.1)).collect::<Vec<_>>());
    let vn = slope(&fixes.iter().map(|f| (f.0, f.2)).collect::<Vec<_>>());
    let v_gps = ve.hypot(vn);
    eprintln!(
        "{via:?}: v from {} GPS fixes = {v_gps:.4} m/s (map {v_map})",
        fixes.len()
    );
    assert!(
        (v_gps - v_map).abs() < 0.1,
        "v from GPS {v_gps} vs map {v_map}"
    );
    assert!(vn > 0.0 && ve.abs() < 0.1, "heading north: ve {ve} vn {vn}");

    // Turn rate from the compass: 25 s of headings, 0.5 deg noise; CCW turns decrease the compass.
    // Settled: the fin acted from t = 40, 25 s = 8 lag constants before the first sample.
    unwrap_deg(&mut headings);
    assert!(headings.len() >= 20, "only {} headings", headings.len());
    let omega = -slope(&headings).to_radians();
    eprintln!(
        "{via:?}: omega from {} compass readings = {omega:.5} rad/s (map {omega_map})",
        headings.len()
    );
    assert!(
        (omega - omega_map).abs() < 0.004,
        "omega from compass {omega} vs map {omega_map}"
    );
    // `$OSI` speed (2 decimals of a knot = 0.005 m/s) agrees with the map at steady state.
    for v in &osi_speeds {
        assert!((v - v_map).abs() < 0.01, "OSI speed {v} vs {v_map}");
    }

    // Ground truth: the speed lag is first order with tau = 3 s: 63.2 % of the step after 3 s.
    let (header, rows) = read_truth(&truth);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (ct, cv, cm) = (col("t"), col("v"), col("motor"));
    let first = rows
        .iter()
        .position(|r| r[cm] == "189")
        .expect("motor applied");
    let t0: f64 = rows[first][ct].parse::<f64>().unwrap() - 0.05; // acted from the step before
    let at = |t: f64| -> f64 {
        let r = rows
            .iter()
            .find(|r| r[ct].parse::<f64>().unwrap() >= t - 1e-6)
            .unwrap();
        r[cv].parse().unwrap()
    };
    let expected = v_map * (1.0 - (-1.0f64).exp());
    assert!(
        (at(t0 + 3.0) - expected).abs() < 0.01,
        "v(3 s) {} vs {expected}",
        at(t0 + 3.0)
    );
    assert!(at(t0 + 0.5) < 0.2, "no lag? v(0.5 s) = {}", at(t0 + 0.5));
}

#[tokio::test]
async fn constant_omp_over_tcp() {
    constant_omp_gives_the_mapped_v_and_omega(Via::Tcp).await;
}

#[tokio::test]
async fn constant_omp_over_pty() {
    constant_omp_gives_the_mapped_v_and_omega(Via::Pty).await;
}

/// `$OMS` from north to east: the UVC's autopilot turns and settles within 3 deg.
#[tokio::test]
async fn oms_heading_step_settles() {
    let server = start(vec![vehicle("auv1")], 40.0, false).await;
    let mut link = connect(&server.endpoints()[0], Via::Tcp).await;
    let mut errors = Vec::new(); // (t, heading error to 90)
    let run = async {
        for _ in 0..20_000 {
            let snap = poll(&mut link, &[]).await.expect("poll");
            let t = snap.t.expect("clock");
            let heading = if t < 10.0 { 0.0 } else { 90.0 };
            let snap = poll(&mut link, &[oms(heading, 2.0, 20)])
                .await
                .expect("poll");
            assert!(snap.acks.iter().all(|a| a.is_ok()), "{:?}", snap.acks);
            let osi = snap.osi.expect("osi");
            assert_eq!(osi.mode, Mode::Servo);
            let t = snap.t.expect("clock");
            let c = snap.compass.expect("compass").heading_deg;
            if t >= 10.0 {
                errors.push((t, (c - 90.0 + 180.0).rem_euclid(360.0) - 180.0));
            }
            if t >= 80.0 {
                return;
            }
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
        panic!("did not reach t = 80");
    };
    timeout(WALL_LIMIT, run)
        .await
        .expect("within the wall limit");
    server.shutdown().await.unwrap();
    // It starts 90 deg off, then (kp 0.1/s, 3 s lag: damping 0.91) settles in ~25 s.
    assert!(
        errors.first().unwrap().1.abs() > 80.0,
        "{:?}",
        errors.first()
    );
    let late: Vec<_> = errors.iter().filter(|e| e.0 >= 50.0).collect();
    assert!(late.len() >= 10);
    let worst = late.iter().map(|e| e.1.abs()).fold(0.0, f64::max);
    assert!(worst < 3.0, "heading error after 40 s up to {worst} deg");
}

/// Two vehicles: an `$OMP` with a 4 s timeout lapses; auv1 then parks, auv2 holds its course.
#[tokio::test]
async fn override_lapses_to_the_configured_action() {
    let park = vehicle("auv1");
    let mut hold = vehicle("auv2");
    hold.uvc.profile.command_lapse = CommandLapse::HoldCourse;
    let server = start(vec![park, hold], 40.0, false).await;
    assert_eq!(server.endpoints().len(), 2);
    assert_ne!(server.endpoints()[0].tcp, server.endpoints()[1].tcp);
    for (i, expect_motor) in [(0usize, Actuators::NEUTRAL_BYTE), (1, 189)] {
        let mut link = connect(&server.endpoints()[i], Via::Tcp).await;
        let run = async {
            let first = poll(&mut link, &[omp(189, Actuators::NEUTRAL_BYTE, 4)])
                .await
                .expect("poll");
            assert!(first.acks[0].is_ok());
            let t_cmd = first.t.unwrap();
            let osi = first.osi.unwrap();
            assert_eq!(osi.mode, Mode::ManualOverride);
            for _ in 0..20_000 {
                tokio::time::sleep(Duration::from_millis(5)).await;
                let snap = poll(&mut link, &[]).await.expect("poll");
                let t = snap.t.unwrap();
                let osi = snap.osi.unwrap();
                if osi.mode == Mode::ManualOverride {
                    assert!(t < t_cmd + 4.1, "still overridden at {t} (cmd at {t_cmd})");
                    assert_eq!(osi.actuators.unwrap().motor, 189);
                    continue;
                }
                assert_eq!(osi.mode, Mode::Normal);
                assert!(t >= t_cmd + 3.9, "lapsed early at {t} (cmd at {t_cmd})");
                assert_eq!(osi.actuators.unwrap().motor, expect_motor, "vehicle {i}");
                // What it does next: it keeps doing it.
                tokio::time::sleep(Duration::from_millis(100)).await;
                let later = poll(&mut link, &[]).await.expect("poll");
                let osi = later.osi.unwrap();
                assert_eq!(osi.mode, Mode::Normal);
                assert_eq!(osi.actuators.unwrap().motor, expect_motor);
                return;
            }
            panic!("override never lapsed");
        };
        timeout(WALL_LIMIT, run)
            .await
            .expect("within the wall limit");
    }
    server.shutdown().await.unwrap();
}

/// Bad values and modes get the right `$ACK` codes over the wire.
#[tokio::test]
async fn commands_are_acknowledged_with_codes() {
    let mut idle = vehicle("auv1");
    idle.start_in_mission = false;
    let server = start(vec![idle], 20.0, false).await;
    let mut link = connect(&server.endpoints()[0], Via::Tcp).await;
    let run = async {
        let code = |s: &Snapshot| (s.acks[0].command, s.acks[0].error);
        let s = poll(&mut link, &[omp(189, 128, 5)]).await.unwrap();
        assert_eq!(s.osi.as_ref().unwrap().mode, Mode::Stopped);
        assert_eq!(code(&s), (AckType::Omp, AckError::MustBeRunning));
        let start = Sentence::OmStart(OmStart {
            ignore_gps: false,
            ignore_sounder: true,
            ignore_pressure_cal: true,
            mission_type: drivers::sentence::MissionType::Normal,
            mission: "backseat.mis".into(),
            srp: None,
        });
        let s = poll(&mut link, &[start]).await.unwrap();
        assert_eq!(code(&s), (AckType::OmStart, AckError::None));
        assert_eq!(s.osi.as_ref().unwrap().mode, Mode::Normal);
        let s = poll(&mut link, &[omp(189, 128, 121)]).await.unwrap();
        assert_eq!(code(&s), (AckType::Omp, AckError::BadOmp));
        // the formatter wraps headings into [0, 360): an out-of-range one only as raw text
        let bad_heading = drivers::sentence::frame("OMS,361.0,0.0,20.0,2.0,5");
        link.send(bad_heading.as_str()).await.unwrap();
        let s = poll(&mut link, &[]).await.unwrap();
        assert_eq!(code(&s), (AckType::Oms, AckError::BadOms));
        // A checksum-valid `$OMP` with a malformed byte field is refused as bad values too.
        link.send("$OMP,80808080ZZ,00,5*00\r\n").await.unwrap();
        let bad = drivers::sentence::frame("OMP,80808080ZZ,00,5");
        link.send(bad.as_str()).await.unwrap();
        let s = poll(&mut link, &[]).await.unwrap();
        assert_eq!(code(&s), (AckType::Omp, AckError::BadOmp));
        assert_eq!(
            s.acks.len(),
            2,
            "the bad-checksum line is ignored: {:?}",
            s.acks
        );
    };
    timeout(WALL_LIMIT, run)
        .await
        .expect("within the wall limit");
    server.shutdown().await.unwrap();
}

/// Every fault in turn, each seen by the backseat in its window and gone after it.
#[tokio::test]
async fn injected_faults_are_visible_and_clear() {
    let mut config = vehicle("auv1");
    config.faults = vec![
        Fault::Garbage {
            start_s: 4.0,
            end_s: 7.0,
            bytes: 16,
        },
        Fault::BadChecksum {
            start_s: 9.0,
            end_s: 12.0,
        },
        Fault::GpsDropout {
            start_s: 14.0,
            end_s: 18.0,
        },
        Fault::CompassSpike {
            start_s: 20.0,
            duration_s: 3.0,
            offset_deg: 90.0,
        },
        Fault::SafetyError {
            start_s: 25.0,
            end_s: 29.0,
            code: "Sle".into(),
        },
        Fault::StuckMotor {
            start_s: 31.0,
            end_s: Some(35.0),
            motor: Some(150),
        },
        Fault::DropConnection {
            at_s: 38.0,
            duration_s: 3.0,
        },
    ];
    let server = start(vec![config], 20.0, false).await;
    let endpoint = server.endpoints()[0].clone();
    let mut link = connect(&endpoint, Via::Tcp).await;
    #[derive(Default)]
    struct Seen {
        garbage: Vec<f64>,
        bad_checksum: usize,
        gps_void: Vec<f64>,
        gps_valid_after: bool,
        spike: Vec<f64>,
        calm_compass_after_spike: bool,
        refused_26: Vec<f64>,
        leak: Vec<f64>,
        accepted_after_safety: bool,
        stuck: Vec<f64>,
        unstuck_after: bool,
        dropped_at: Option<f64>,
    }
    let mut seen = Seen::default();
    let mut last_t = 0.0;
    let run = async {
        for _ in 0..20_000 {
            tokio::time::sleep(Duration::from_millis(5)).await;
            let Some(snap) = poll(&mut link, &[omp(189, Actuators::NEUTRAL_BYTE, 20)]).await else {
                seen.dropped_at = Some(last_t);
                break;
            };
            if snap
                .errors
                .iter()
                .any(|e| matches!(e, SentenceError::BadChecksum { .. }))
            {
                seen.bad_checksum += 1;
                continue; // nothing in it can be trusted, including its clock
            }
            let t = snap.t.expect("clock");
            last_t = t;
            if snap
                .errors
                .iter()
                .any(|e| matches!(e, SentenceError::Garbage { .. }))
            {
                seen.garbage.push(t);
            }
            let g = snap.gps.expect("gprmc");
            if !g.valid {
                assert!(g.lat_deg.is_none());
                // The first fix is reported at t = 1 (1 s latency): void before that is right.
                if t > 1.5 {
                    seen.gps_void.push(t);
                }
            } else if t > 19.0 {
                seen.gps_valid_after = true;
            }
            let c = snap.compass.expect("compass").heading_deg;
            let off = (c + 180.0).rem_euclid(360.0) - 180.0; // parked facing north: ~0
            if off.abs() > 60.0 {
                seen.spike.push(t);
            } else if t > 24.0 && t < 25.0 {
                seen.calm_compass_after_spike = true;
            }
            let osi = snap.osi.expect("osi");
            let ack = &snap.acks[0];
            if ack.error == AckError::SafetyRule {
                seen.refused_26.push(t);
            } else if t > 30.0 {
                assert!(ack.is_ok(), "{ack:?} at {t}");
                seen.accepted_after_safety = true;
            }
            if osi.error == SafetyError::Leak {
                seen.leak.push(t);
            }
            if osi.actuators.unwrap().motor == 150 {
                seen.stuck.push(t);
            } else if t > 36.0 && osi.actuators.unwrap().motor == 189 {
                seen.unstuck_after = true;
            }
        }
    };
    timeout(WALL_LIMIT, run)
        .await
        .expect("within the wall limit");
    let slack = 1.0; // the clock is read once per poll; a poll spans a fraction of a second
    let within = |ts: &[f64], a: f64, b: f64| ts.iter().all(|&t| t >= a - slack && t < b + slack);
    assert!(
        !seen.garbage.is_empty() && within(&seen.garbage, 4.0, 7.0),
        "{:?}",
        seen.garbage
    );
    assert!(
        seen.bad_checksum >= 3,
        "bad-checksum polls: {}",
        seen.bad_checksum
    );
    assert!(
        !seen.gps_void.is_empty() && within(&seen.gps_void, 14.0, 18.0),
        "{:?}",
        seen.gps_void
    );
    assert!(seen.gps_valid_after);
    assert!(
        !seen.spike.is_empty() && within(&seen.spike, 20.0, 23.0),
        "{:?}",
        seen.spike
    );
    assert!(seen.calm_compass_after_spike);
    assert!(!seen.refused_26.is_empty() && within(&seen.refused_26, 25.0, 29.0));
    assert!(
        !seen.leak.is_empty() && within(&seen.leak, 25.0, 29.0),
        "{:?}",
        seen.leak
    );
    assert!(seen.accepted_after_safety);
    assert!(
        !seen.stuck.is_empty() && within(&seen.stuck, 31.0, 35.0),
        "{:?}",
        seen.stuck
    );
    assert!(seen.unstuck_after);
    let dropped = seen.dropped_at.expect("connection dropped");
    assert!(
        (36.0..=38.5).contains(&dropped),
        "dropped after t = {dropped}"
    );

    // During the drop new connections are closed at once; after it the vehicle answers again.
    let mut reconnected = None;
    let again = async {
        for _ in 0..2_000 {
            let mut link = connect(&endpoint, Via::Tcp).await;
            if let Some(snap) = poll(&mut link, &[]).await {
                reconnected = snap.t;
                return;
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    };
    timeout(WALL_LIMIT, again).await.expect("reconnects");
    let t = reconnected.expect("answered after the drop");
    assert!(t >= 41.0, "answered at {t}, inside the drop window");
    server.shutdown().await.unwrap();
}

/// Over the pty a dropped link goes silent (a serial line cannot close) and garbage arrives.
#[tokio::test]
async fn pty_faults_are_visible() {
    let mut config = vehicle("auv1");
    config.faults = vec![
        Fault::Garbage {
            start_s: 2.0,
            end_s: 4.0,
            bytes: 16,
        },
        Fault::DropConnection {
            at_s: 8.0,
            duration_s: 6.0,
        },
    ];
    // 10x: the 0.3 s of wall-clock quiet that ends a poll is 3 s of simulation.
    let server = start(vec![config], 10.0, true).await;
    let endpoint = server.endpoints()[0].clone();
    let line = endpoint.listening_line();
    assert!(
        line.starts_with("listening vehicle=auv1 tcp=127.0.0.1:"),
        "{line}"
    );
    assert!(line.contains(" pty=/dev/"), "{line}");
    let mut link = connect(&endpoint, Via::Pty).await;
    let mut garbage_seen = false;
    let mut last_answer = 0.0;
    let mut silent_from = None;
    let mut resumed = None;
    let run = async {
        for _ in 0..20_000 {
            tokio::time::sleep(Duration::from_millis(5)).await;
            match poll_quiet(&mut link, &[], Duration::from_millis(300)).await {
                Some(snap) => {
                    let t = snap.t.expect("clock");
                    if snap
                        .errors
                        .iter()
                        .any(|e| matches!(e, SentenceError::Garbage { .. }))
                    {
                        assert!((1.0..5.0).contains(&t), "garbage at {t}");
                        garbage_seen = true;
                    }
                    if silent_from.is_some() {
                        resumed = Some(t);
                        return;
                    }
                    assert!(t < 20.0, "never went silent");
                    last_answer = t;
                }
                None => {
                    silent_from.get_or_insert(last_answer);
                }
            }
        }
    };
    timeout(WALL_LIMIT, run)
        .await
        .expect("within the wall limit");
    assert!(garbage_seen);
    let silent = silent_from.expect("went silent");
    assert!((6.0..=8.5).contains(&silent), "silent after t = {silent}");
    let resumed = resumed.expect("answered again");
    assert!(resumed >= 14.0, "answered at {resumed}, inside the window");
    server.shutdown().await.unwrap();
}

/// `$OSI` field 14 is the true heading and 15 the depth, where Goby reads them; the simulator's
/// clock is in field 17, which no real driver reads.
#[tokio::test]
async fn osi_carries_true_heading_and_depth_where_goby_reads_them() {
    let server = start(
        vec![VehicleConfig {
            declination_deg: -14.0,
            ..vehicle("auv1")
        }],
        20.0,
        false,
    )
    .await;
    let mut link = connect(&server.endpoints()[0], Via::Tcp).await;
    let run = async {
        let s = poll(&mut link, &[]).await.expect("poll");
        let osi = s.osi.expect("osi");
        let compass = s.compass.expect("compass");
        let declination = osi.declination_deg.expect("declination");
        let true_heading = osi.true_heading_deg().expect("field 14");
        let expect = (compass.heading_deg + declination).rem_euclid(360.0);
        let diff = (true_heading - expect + 180.0).rem_euclid(360.0) - 180.0;
        assert!(
            diff.abs() < 5.0,
            "field 14 {true_heading}, compass + declination {expect}"
        );
        assert_eq!(osi.depth_ft(), Some(0.0));
        assert!(osi.sim_clock_s().is_some());
        assert_eq!(osi.extra.len(), Osi::SIM_CLOCK_EXTRA + 1);
    };
    timeout(Duration::from_secs(20), run)
        .await
        .expect("within the wall limit");
    server.shutdown().await.unwrap();
}

/// A backseat opens the pty as it opens a real port, exclusively, however late it comes and
/// however often it reopens (the simulator's held slave once took a shared `flock` a moment
/// after start, and every later exclusive open failed with "Unable to acquire exclusive lock").
#[tokio::test]
async fn the_pty_opens_exclusively_late_and_again() {
    let server = start(vec![vehicle("auv1")], 40.0, true).await;
    let path = server.endpoints()[0].pty.clone().expect("pty path");
    for attempt in 0..3 {
        tokio::time::sleep(Duration::from_millis(100)).await;
        let port = tokio_serial::new(path.to_string_lossy(), 19200);
        let stream = tokio_serial::SerialStream::open(&port)
            .unwrap_or_else(|e| panic!("open {} (attempt {attempt}): {e}", path.display()));
        assert!(tokio_serial::SerialPort::name(&stream).is_some());
    }
    server.shutdown().await.expect("shutdown");
}
