//! The executive's pure core on the lab mission: commands within what the actuators can do, and
//! the fix latency subtracted in one place only.

use drivers::frontseat::FrontseatEvent;
use drivers::sentence::Sentence;
use executive::{ExecutiveConfigError, ExecutiveCore, HelmAction};
use mission::config::MissionConfig;
use telemetry::Telemetry;

const LAB: &str = include_str!("../../configs/lab-one-vehicle.toml");

/// The lab mission without its shipped `[executive.safety]` table (a test sets its own).
fn lab_without_safety() -> &'static str {
    let cut = LAB
        .find("\n# The envelope every vehicle stays in")
        .expect("the shipped table");
    &LAB[..cut]
}

/// The frontseat's answer for a vehicle at ENU (x, y) with yaw `yaw` at time `t`.
fn answer(t: f64, x: f64, y: f64, yaw: f64) -> [FrontseatEvent; 2] {
    answer_in("N", t, x, y, yaw)
}

/// [`answer`] with the `$OSI` in mode `mode`.
fn answer_in(mode: &str, t: f64, x: f64, y: f64, yaw: f64) -> [FrontseatEvent; 2] {
    let lat = 40.3378 + y / 111_034.0;
    let lon = -74.6336 + x / 84_852.0;
    let compass = (90.0 - yaw.to_degrees()).rem_euclid(360.0);
    let osi = format!(
        "OSI,8080808F80,{mode},0,{lat:.7},{lon:.7},1.09,0.0,N,0.0,P0.0,0.00,backseat,0,{t:.3}"
    );
    let c = format!("C{compass:.1}P0.0R0.0T20.0D0.0");
    let (Ok(Sentence::Osi(osi)), Ok(Sentence::Compass(compass))) =
        (Sentence::parse_body(&osi), Sentence::parse_body(&c))
    else {
        panic!("test sentences do not parse");
    };
    [
        FrontseatEvent::Compass { t, compass },
        FrontseatEvent::Osi { t, osi },
    ]
}

/// Vehicle 0's executive config and core for a checked `mission`, starting at 0 s.
fn core_of(mission: &MissionConfig) -> (executive::ExecutiveConfig, ExecutiveCore) {
    let facts = mission.check().expect("checks");
    let exec = executive::ExecutiveConfig::from_mission(mission)
        .expect("valid [executive]")
        .expect("[executive]");
    let core = ExecutiveCore::new(mission, &facts, &exec, 0, 0.0).expect("core");
    (exec, core)
}

/// The frontseat link connects at 0 s (its data is fresh until the link says otherwise; the
/// safety envelope, always on, stops commanding without it).
fn connect(core: &mut ExecutiveCore) {
    let target = "test".to_string();
    core.on_frontseat(0.0, &FrontseatEvent::Connected { t: 0.0, target });
}

#[test]
fn commands_stay_within_the_actuator_map() {
    let (exec, mut core) = core_of(&MissionConfig::from_toml_str(LAB).expect("lab config"));
    connect(&mut core);
    let mut saw_clamp = false;
    // Heading south, away from the boundary point (28, 10): transit asks for a hard turn.
    for k in 0..6 {
        let t = k as f64;
        for ev in answer(t, 0.0, -0.5 * t, -std::f64::consts::FRAC_PI_2) {
            core.on_frontseat(t, &ev);
        }
        let period = core.period(t);
        let asked = period.records.iter().find_map(|r| match r {
            Telemetry::ControlState(c) => Some(c.omega),
            _ => None,
        });
        let sent = period.records.iter().find_map(|r| match r {
            Telemetry::Command(c) => Some(c.clone()),
            _ => None,
        });
        let (Some(asked), Some(sent)) = (asked, sent) else {
            continue;
        };
        let Some(omp) = sent.omp else { continue };
        let map = &exec.actuator;
        // What was logged (and fed to the estimator) is what the bytes do.
        assert!((sent.v - map.speed(omp.motor)).abs() < 1e-12);
        assert!((sent.omega - map.turn_rate(omp.motor, omp.yaw_top)).abs() < 1e-12);
        let limit = map.turn.max_turn_rate(map.speed(omp.motor));
        assert!(
            sent.omega.abs() <= limit + 1e-12,
            "{} > {limit}",
            sent.omega
        );
        if asked.abs() > limit + 0.1 {
            saw_clamp = true;
            // Clockwise from south towards the east-north-east goal is a left (positive) turn.
            assert!(
                sent.omega > 0.0 && (sent.omega - limit).abs() < 0.01,
                "{sent:?}"
            );
        }
    }
    assert!(saw_clamp, "the test never asked beyond the map");
}

#[test]
fn fix_latency_subtracted_twice_is_refused() {
    let text = LAB.replace(
        "turn_rate_noise = 1e-3",
        "turn_rate_noise = 1e-3\nfix_latency_s = 0.5",
    );
    let mission = MissionConfig::from_toml_str(&text).expect("parses");
    let err = executive::ExecutiveConfig::from_mission(&mission).expect_err("both latencies set");
    assert_eq!(
        err,
        ExecutiveConfigError::LatencyTwice {
            executive: 1.0,
            estimator: 0.5
        }
    );
    assert!(err.to_string().contains("subtracted twice"), "{err}");
}

/// A frontseat that accepts a connection and closes it before sending a sentence (a dead serial
/// bridge, or uvc-sim while its link is down) is not up: the link-down breach holds through such
/// connections, and commanding resumes only once sentences flow again.
#[test]
fn a_connection_that_brings_no_sentence_leaves_the_link_down() {
    let lab = lab_without_safety();
    let text = format!(
        "{lab}\n[executive.safety]\n\
         region = [[40.3370, -74.6346], [40.3370, -74.6320], [40.3390, -74.6320], [40.3390, -74.6346]]\n\
         min_standoff_m = 0.0\nmax_mission_time_s = 100000.0\nfix_stale_s = 4.0\n\
         heading_stale_s = 4.0\npeer_stale_s = 10.0\n"
    );
    let mission = MissionConfig::from_toml_str(&text).expect("lab config with safety");
    let facts = mission.check().expect("checks");
    let exec = executive::ExecutiveConfig::from_mission(&mission)
        .expect("valid [executive]")
        .expect("[executive]");
    let mut core = ExecutiveCore::new(&mission, &facts, &exec, 0, 0.0).expect("core");
    let connected = |t: f64| FrontseatEvent::Connected {
        t,
        target: "tcp 127.0.0.1:5000".into(),
    };
    let disconnected = |t: f64| FrontseatEvent::Disconnected {
        t,
        reason: "end of stream".into(),
    };
    let safety_events = |p: &executive::Period| -> Vec<String> {
        p.records
            .iter()
            .filter_map(|r| match r {
                Telemetry::LogEvent(e) if e.name == "safety" => Some(e.kind.clone()),
                _ => None,
            })
            .collect()
    };
    // Sailing north at 0.5 m/s with answers each second: commanding.
    core.on_frontseat(0.0, &connected(0.0));
    let mut last = None;
    for k in 0..8 {
        let t = k as f64;
        for ev in answer(t, 0.0, 0.5 * t, std::f64::consts::FRAC_PI_2) {
            core.on_frontseat(t, &ev);
        }
        last = Some(core.period(t + 0.1));
    }
    let last = last.expect("periods");
    assert!(matches!(last.helm, HelmAction::Hold(_)), "not commanding");
    // The link drops: released at the next period, with the breach.
    core.on_frontseat(7.5, &disconnected(7.5));
    let p = core.period(8.0);
    assert_eq!(p.helm, HelmAction::Release);
    assert_eq!(safety_events(&p), ["frontseat_link_raised"]);
    // A connection that closes before any sentence: a period in between must not command
    // (the fix, 1.1 s old, and the heading are still fresh: only the link can stop it).
    core.on_frontseat(8.4, &connected(8.4));
    let p = core.period(8.5);
    assert_eq!(
        p.helm,
        HelmAction::Release,
        "commanded on a link that sent nothing"
    );
    assert!(safety_events(&p).is_empty(), "{:?}", safety_events(&p));
    core.on_frontseat(8.6, &disconnected(8.6));
    // Restored: sentences come, the breach clears and commanding resumes.
    core.on_frontseat(9.0, &connected(9.0));
    for ev in answer(9.0, 0.0, 4.5, std::f64::consts::FRAC_PI_2) {
        core.on_frontseat(9.0, &ev);
    }
    let p = core.period(9.1);
    assert!(matches!(p.helm, HelmAction::Hold(_)), "did not resume");
    assert_eq!(safety_events(&p), ["frontseat_link_cleared"]);
}

/// The frontseat's decode errors are counted by class beside the lines received, and logged
/// on /link/counters (link "frontseat") when they changed, at most every 10 s.
#[test]
fn frontseat_decode_errors_are_counted_on_link_counters() {
    let (_, mut core) = core_of(&MissionConfig::from_toml_str(LAB).expect("lab config"));
    let counters = |p: &executive::Period| {
        p.records
            .iter()
            .filter_map(|r| match r {
                Telemetry::LinkCounters(c) if c.link == "frontseat" => Some(c.counts.clone()),
                _ => None,
            })
            .collect::<Vec<_>>()
    };
    let line_in = |t: f64, line: &str| FrontseatEvent::Line {
        t,
        direction: drivers::frontseat::Direction::In,
        line: line.into(),
    };
    let bad_checksum = Sentence::parse("$OSD,C,G,Y,S,D*00\r\n").expect_err("wrong checksum");
    assert_eq!(bad_checksum.class().as_str(), "bad_checksum");
    let garbage = Sentence::parse("\u{1}\u{2}noise").expect_err("no sentence");
    for k in 0..3 {
        let t = k as f64;
        core.on_frontseat(t, &line_in(t, "$ACK,8,0,0*5A"));
        core.on_frontseat(
            t,
            &FrontseatEvent::DecodeError {
                t,
                error: bad_checksum.clone(),
            },
        );
    }
    core.on_frontseat(
        3.0,
        &FrontseatEvent::DecodeError {
            t: 3.0,
            error: garbage.clone(),
        },
    );
    let first = counters(&core.period(3.0));
    assert_eq!(first.len(), 1, "one record at the first period");
    let c = &first[0];
    assert_eq!(c["lines"], 3);
    assert_eq!(c["bad_checksum"], 3);
    assert_eq!(c[garbage.class().as_str()], 1);
    assert_eq!(c.values().sum::<u64>(), 7, "{c:?}");
    // Changed at 5 s: not logged again before 10 s after the last record.
    core.on_frontseat(
        5.0,
        &FrontseatEvent::DecodeError {
            t: 5.0,
            error: bad_checksum.clone(),
        },
    );
    assert!(counters(&core.period(5.0)).is_empty());
    let again = counters(&core.period(13.0));
    assert_eq!(again.len(), 1);
    assert_eq!(again[0]["bad_checksum"], 4);
    // Unchanged: nothing more.
    assert!(counters(&core.period(30.0)).is_empty());
}

/// The target sets the core logged in `records`, as (t, source, first x, first y).
fn target_sets(records: &[Telemetry]) -> Vec<(f64, &'static str, f64, f64)> {
    records
        .iter()
        .filter_map(|r| match r {
            Telemetry::TargetSet(s) => Some((s.t, s.source.name(), s.targets[0].x, s.targets[0].y)),
            _ => None,
        })
        .collect()
}

/// A feed's moving target moves by eq. 27 from the feed's time of validity, like a configured
/// one: 0.5 m/s east from (0, 0) at t = 0 is at x = 5 m when it arrives at t = 10 and at 10 m at
/// t = 20 (it used to stay where the feed put it). A stationary feed is logged again every 10 s
/// (as the configured set is) and the configured set no longer.
#[test]
fn feed_targets_move_from_their_time_of_validity_and_are_logged_every_10_s() {
    use executive::FeedTargets;
    use mission::targets::Target;
    let mission = MissionConfig::from_toml_str(LAB).expect("lab config");
    let facts = mission.check().expect("checks");
    let exec = executive::ExecutiveConfig::from_mission(&mission)
        .expect("valid [executive]")
        .expect("[executive]");

    let mut core = ExecutiveCore::new(&mission, &facts, &exec, 0, 0.0).expect("core");
    let moving = Target {
        x: 0.0,
        y: 0.0,
        theta: 0.0,
        v: 0.5,
        omega: 0.0,
    };
    let feed = FeedTargets {
        t: 0.0,
        targets: vec![moving],
    };
    let arrived = target_sets(&core.on_target_set(10.0, feed));
    assert_eq!(arrived.len(), 1);
    let (t, source, x, y) = arrived[0];
    assert_eq!((t, source), (10.0, "feed"));
    assert!((x - 5.0).abs() < 1e-9 && y.abs() < 1e-9, "({x}, {y})");
    let later = target_sets(&core.period(20.0).records);
    assert_eq!(later.len(), 1, "{later:?}");
    assert_eq!(later[0].1, "feed");
    assert!((later[0].2 - 10.0).abs() < 1e-9, "{later:?}");

    let mut core = ExecutiveCore::new(&mission, &facts, &exec, 0, 0.0).expect("core");
    let feed = FeedTargets {
        t: 10.0,
        targets: vec![Target::at(45.0, 30.0)],
    };
    core.on_target_set(10.0, feed);
    let logged: Vec<(f64, &str, f64, f64)> = (11..=31)
        .flat_map(|k| target_sets(&core.period(k as f64).records))
        .collect();
    assert_eq!(
        logged,
        vec![(20.0, "feed", 45.0, 30.0), (30.0, "feed", 45.0, 30.0)]
    );
}

/// The decisions the shell used to make: the helm is new to the frontseat only when it changed
/// or the link dropped since it was given, and a report goes out at the fleet rate (never
/// without a fleet link).
#[test]
fn the_core_says_when_the_helm_changed_and_when_a_report_is_due() {
    let (_, mut core) = core_of(&MissionConfig::from_toml_str(LAB).expect("lab config"));
    connect(&mut core);
    let first = core.period(0.0);
    assert_eq!(
        (first.helm, first.helm_changed),
        (HelmAction::Release, true)
    );
    let again = core.period(0.5);
    assert_eq!(
        (again.helm, again.helm_changed),
        (HelmAction::Release, false)
    );
    let mut changes = Vec::new();
    for k in 1..8 {
        let t = k as f64;
        for ev in answer(t, 0.0, 0.5 * t, std::f64::consts::FRAC_PI_2) {
            core.on_frontseat(t, &ev);
        }
        let p = core.period(t);
        assert!(p.send_report.is_none(), "no fleet link");
        assert!(!core.helm_state().is_commanding() || matches!(p.helm, HelmAction::Hold(_)));
        changes.push(p.helm_changed);
    }
    assert!(core.is_commanding(), "commanding after 7 answers");
    assert!(changes.contains(&true), "the first command is new");
    core.on_frontseat(
        7.5,
        &FrontseatEvent::Disconnected {
            t: 7.5,
            reason: "end of stream".into(),
        },
    );
    for ev in answer(8.0, 0.0, 4.0, std::f64::consts::FRAC_PI_2) {
        core.on_frontseat(8.0, &ev);
    }
    assert!(core.period(8.0).helm_changed, "new to the new connection");

    let demo = include_str!("../../configs/demo.toml");
    let mission = MissionConfig::from_toml_str(demo).expect("demo config");
    let facts = mission.check().expect("checks");
    let exec = executive::ExecutiveConfig::from_mission(&mission)
        .expect("valid [executive]")
        .expect("[executive]");
    let mut core = ExecutiveCore::new(&mission, &facts, &exec, 0, 0.0).expect("core");
    let sent: Vec<f64> = (0..12)
        .filter_map(|k| {
            let t = k as f64 * 0.25;
            for ev in answer(t, 0.0, 0.0, 0.0) {
                core.on_frontseat(t, &ev);
            }
            core.period(t).send_report.map(|r| r.t)
        })
        .collect();
    assert!(!sent.is_empty(), "reports go out once there is an estimate");
    // 2 Hz: at least 0.5 s apart.
    assert!(
        sent.windows(2).all(|w| w[1] - w[0] >= 0.5 - 1e-9),
        "{sent:?}"
    );
}

/// Another decision the shell used to make: when the mission is over (at its duration, or the
/// run's), counted from the core's start.
#[test]
fn the_core_says_when_the_mission_ends() {
    let mission = MissionConfig::from_toml_str(LAB).expect("lab config");
    let facts = mission.check().expect("checks");
    let exec = executive::ExecutiveConfig::from_mission(&mission)
        .expect("valid [executive]")
        .expect("[executive]");
    let t0 = 1.8e9;
    let core = ExecutiveCore::new(&mission, &facts, &exec, 0, t0).expect("core");
    assert_eq!(core.end_t(), t0 + mission.duration);
    assert_eq!(core.end(t0 + mission.duration - 0.01), None);
    assert_eq!(
        core.end(t0 + mission.duration),
        Some(executive::core::MissionEnd::DurationReached)
    );
    let core = core.run_for(30.0);
    assert_eq!(core.end_t(), t0 + 30.0);
    assert_eq!(core.end(t0 + 29.9), None);
    let end = core.end(t0 + 30.0).expect("over at 30 s");
    assert_eq!(end.reason(), "mission duration reached");
}

/// The shell times the period and hands the time in; the core puts it in its control record.
#[test]
fn the_core_puts_the_compute_time_the_shell_measured_in_its_control_record() {
    let (_, mut core) = core_of(&MissionConfig::from_toml_str(LAB).expect("lab config"));
    connect(&mut core);
    let compute = |p: &executive::Period| {
        p.records
            .iter()
            .filter_map(|r| match r {
                Telemetry::ControlState(c) => Some(c.compute_us),
                _ => None,
            })
            .collect::<Vec<_>>()
    };
    for k in 0..3 {
        let t = k as f64;
        for ev in answer(t, 0.0, 0.5 * t, std::f64::consts::FRAC_PI_2) {
            core.on_frontseat(t, &ev);
        }
    }
    let period = core.period(2.0);
    assert_eq!(compute(&period), vec![0.0], "untimed: nothing measured");
    let timed = period.timed(std::time::Duration::from_micros(250));
    assert_eq!(compute(&timed), vec![250.0]);
}

/// Safe by default: the lab mission without its `[safety]` table, yet when the GPS dies (the `$OSI`
/// repeats the last fix) while the compass keeps talking, commanding stops within the default
/// fix limit, and resumes when fixes come back. (Before, the estimator dead-reckoned forever.)
#[test]
fn commanding_stops_within_the_fix_limit_when_the_gps_dies_and_the_compass_talks() {
    let mission = MissionConfig::from_toml_str(LAB).expect("lab config");
    let facts = mission.check().expect("checks");
    let exec = executive::ExecutiveConfig::from_mission(&mission)
        .expect("valid [executive]")
        .expect("[executive]");
    let exec = executive::ExecutiveConfig {
        safety: None,
        ..exec
    };
    let limit = executive::safety::DEFAULT_FIX_STALE_S;
    let mut core = ExecutiveCore::new(&mission, &facts, &exec, 0, 0.0).expect("core");
    connect(&mut core);
    let dt = 0.5;
    let (dies, back) = (20.0, 40.0);
    let mut last_fix_t = 0.0;
    let mut stopped_at = None;
    let mut resumed_at = None;
    for k in 1..=120 {
        let t = k as f64 * dt;
        // Once the GPS is dead the $OSI repeats the last position.
        if t < dies || t >= back {
            last_fix_t = t;
        }
        for ev in answer(t, 0.0, 0.5 * last_fix_t, std::f64::consts::FRAC_PI_2) {
            let ev = match ev {
                FrontseatEvent::Osi { osi, .. } => FrontseatEvent::Osi { t, osi },
                other => other,
            };
            core.on_frontseat(t, &ev);
        }
        core.period(t);
        match (core.is_commanding(), t >= dies && t < back) {
            (false, true) if stopped_at.is_none() => stopped_at = Some(t),
            (true, false) if t >= back && resumed_at.is_none() => resumed_at = Some(t),
            _ => {}
        }
        if t == dies - dt {
            assert!(core.is_commanding(), "commanding before the GPS died");
        }
    }
    let stopped_at = stopped_at.expect("commanding never stopped");
    // The fix's age runs from its arrival (its latency has a budget of its own).
    let last_fix = dies - dt;
    assert!(
        stopped_at - last_fix > limit - dt && stopped_at - last_fix <= limit + dt,
        "stopped {:.1} s after the last fix arrived (limit {limit} s)",
        stopped_at - last_fix
    );
    let resumed_at = resumed_at.expect("commanding never resumed");
    assert!(resumed_at - back <= 2.0, "resumed at {resumed_at}");
}

/// Every shipped mission with an `[executive]` has an operating region and a maximum mission
/// time; one without them gets `circum check`'s warnings, each saying what stops it instead.
#[test]
fn shipped_missions_have_a_region_and_a_time_limit() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs");
    let mut checked = 0;
    for entry in std::fs::read_dir(&dir).expect("configs/") {
        let path = entry.expect("entry").path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let text = std::fs::read_to_string(&path).expect("read");
        let Ok(mission) = MissionConfig::from_toml_str(&text) else {
            continue;
        };
        let Some(exec) = executive::ExecutiveConfig::from_mission(&mission).expect("valid") else {
            continue;
        };
        let warnings = exec.safety_warnings(mission.duration);
        assert!(warnings.is_empty(), "{}: {warnings:?}", path.display());
        checked += 1;
    }
    assert!(checked >= 10, "only {checked} missions with an [executive]");
    let mission = MissionConfig::from_toml_str(LAB).expect("lab config");
    let exec = executive::ExecutiveConfig::from_mission(&mission)
        .expect("valid")
        .expect("[executive]");
    let bare = executive::ExecutiveConfig {
        safety: None,
        ..exec
    };
    let warnings = bare.safety_warnings(600.0);
    assert_eq!(warnings.len(), 2, "{warnings:?}");
    assert!(warnings[0].contains("no operating region") && warnings[0].contains("600 s"));
    assert!(warnings[1].contains("no maximum mission time"));
}

/// The lab mission with a region whose north edge is 3.25 m north of the origin (and
/// `extra` lines in its `[executive.safety]` table).
fn lab_with_north_edge(extra: &str) -> (MissionConfig, executive::ExecutiveConfig) {
    let lab = lab_without_safety();
    // 3.25 m north: 3.25 / 111034 deg of latitude (as `answer` converts).
    let north = 40.3378 + 3.25 / 111_034.0;
    let text = format!(
        "{lab}\n[executive.safety]\n\
         region = [[40.3370, -74.6346], [40.3370, -74.6320], [{north:.7}, -74.6320], [{north:.7}, -74.6346]]\n\
         max_mission_time_s = 100000.0\nfix_stale_s = 4.0\nheading_stale_s = 4.0\n{extra}"
    );
    let mission = MissionConfig::from_toml_str(&text).expect("lab config with a region");
    let exec = executive::ExecutiveConfig::from_mission(&mission)
        .expect("valid [executive]")
        .expect("[executive]");
    (mission, exec)
}

/// The `safety.abort` events of a period's records: each one's kind and attempts.
fn abort_events(records: &[Telemetry]) -> Vec<(String, Option<f64>)> {
    records
        .iter()
        .filter_map(|r| match r {
            Telemetry::LogEvent(e) if e.name == "safety.abort" => {
                Some((e.kind.clone(), e.number("attempts")))
            }
            _ => None,
        })
        .collect()
}

/// The kinds of the safety conditions raised in `records`.
fn raised(records: &[Telemetry]) -> Vec<&str> {
    records
        .iter()
        .filter_map(|r| match r {
            Telemetry::Condition(c) if c.raised && c.source == "safety" => Some(c.kind.as_str()),
            _ => None,
        })
        .collect()
}

fn mission_event(t: f64, event: drivers::frontseat::MissionEvent) -> FrontseatEvent {
    FrontseatEvent::Link(drivers::frontseat::LinkEvent::Mission { t, event })
}

/// Safe by default: leaving the region (no `abort_on` in the table) aborts. The helm action is
/// `Abort` once (new to the frontseat once, not every period, nor again after a reconnect), the
/// agent's state becomes `abort`, nothing is commanded after it, and the `$OMSTOP`'s outcome is
/// logged from the link's events with its attempts.
#[test]
fn leaving_the_region_aborts_once_and_logs_the_acknowledgement() {
    use drivers::frontseat::MissionEvent;
    use drivers::sentence::AckType;
    let (mission, exec) = lab_with_north_edge("");
    let facts = mission.check().expect("checks");
    let mut core = ExecutiveCore::new(&mission, &facts, &exec, 0, 0.0).expect("core");
    connect(&mut core);
    let north = std::f64::consts::FRAC_PI_2;
    let mut periods = Vec::new();
    // North at 0.5 m/s: across the edge (y = 3.25 m) between 6 and 7 s.
    for k in 0..14 {
        let t = k as f64;
        for ev in answer(t, 0.0, 0.5 * t, north) {
            core.on_frontseat(t, &ev);
        }
        periods.push((t, core.period(t + 0.1)));
    }
    let commanded = |p: &executive::Period| matches!(p.helm, HelmAction::Hold(_));
    assert!(
        periods[..6].iter().any(|(_, p)| commanded(p)),
        "never commanded"
    );
    let aborts: Vec<(f64, bool)> = periods
        .iter()
        .filter(|(_, p)| p.helm == HelmAction::Abort)
        .map(|(t, p)| (*t, p.helm_changed))
        .collect();
    assert_eq!(aborts.first().map(|a| a.0), Some(7.0), "{aborts:?}");
    assert_eq!(
        aborts.len(),
        7,
        "every period from the breach on: {aborts:?}"
    );
    let changed: Vec<f64> = aborts.iter().filter(|a| a.1).map(|a| a.0).collect();
    assert_eq!(changed, [7.0], "the abort is new to the frontseat once");
    let (_, first) = &periods[7];
    let said = abort_events(&first.records);
    assert_eq!(said, [("abort".to_string(), None)]);
    assert_eq!(raised(&first.records), ["region"]);
    assert_eq!(core.helm_state(), executive::HelmState::Aborted);
    assert_eq!(core.state(), mission::agent::MissionState::Abort);
    assert!(!core.is_commanding());

    // The link sends $OMSTOP twice before its $ACK,1; a reconnect in between gives no new abort.
    core.on_frontseat(
        14.0,
        &mission_event(
            14.0,
            MissionEvent::Sent {
                command: AckType::OmStop,
                attempt: 1,
            },
        ),
    );
    core.on_frontseat(
        14.5,
        &FrontseatEvent::Disconnected {
            t: 14.5,
            reason: "end of stream".into(),
        },
    );
    connect(&mut core);
    core.on_frontseat(
        16.0,
        &mission_event(
            16.0,
            MissionEvent::Sent {
                command: AckType::OmStop,
                attempt: 2,
            },
        ),
    );
    assert_eq!(
        core.abort_progress(),
        executive::AbortProgress::Sending { attempts: 2 }
    );
    for ev in answer(16.0, 0.0, 8.0, north) {
        core.on_frontseat(16.0, &ev);
    }
    let p = core.period(16.1);
    assert_eq!((p.helm, p.helm_changed), (HelmAction::Abort, false));
    let acked = core.on_frontseat(
        16.5,
        &mission_event(
            16.5,
            MissionEvent::Acknowledged {
                command: AckType::OmStop,
            },
        ),
    );
    let said = abort_events(&acked);
    assert_eq!(said, [("stop_acknowledged".to_string(), Some(2.0))]);
    assert_eq!(
        core.abort_progress(),
        executive::AbortProgress::Acknowledged { attempts: 2 }
    );
    // Back inside the region: still aborted, nothing commanded, nothing left to say at the end.
    for k in 17..25 {
        let t = k as f64;
        for ev in answer(t, 0.0, 0.0, north) {
            core.on_frontseat(t, &ev);
        }
        let p = core.period(t + 0.1);
        assert_eq!(
            (p.helm, p.helm_changed),
            (HelmAction::Abort, false),
            "at {t}"
        );
    }
    assert_only_a_shortfall(&core.on_end(25.0));
}

/// `records` (of `on_end`) are the one event saying the run never circled, and nothing else.
fn assert_only_a_shortfall(records: &[Telemetry]) {
    match records {
        [Telemetry::LogEvent(e)] => {
            assert_eq!(e.name, "run.shortfall");
            assert_eq!(e.kind, "never_circled", "{}", e.message);
        }
        other => panic!("wanted only the shortfall event: {other:?}"),
    }
}

/// An abort whose `$OMSTOP` is never acknowledged is said so at the end of the run, with its
/// attempts; `abort_on = []` only releases (and resumes once back inside).
#[test]
fn an_unacknowledged_abort_is_logged_at_the_end_and_abort_on_empty_only_releases() {
    use drivers::frontseat::MissionEvent;
    use drivers::sentence::AckType;
    let north = std::f64::consts::FRAC_PI_2;
    let (mission, exec) = lab_with_north_edge("");
    let facts = mission.check().expect("checks");
    let mut core = ExecutiveCore::new(&mission, &facts, &exec, 0, 0.0).expect("core");
    connect(&mut core);
    for k in 0..9 {
        let t = k as f64;
        for ev in answer(t, 0.0, 0.5 * t, north) {
            core.on_frontseat(t, &ev);
        }
        let _ = core.period(t + 0.1);
    }
    for attempt in 1..=3 {
        let t = 9.0 + 2.0 * f64::from(attempt);
        let sent = MissionEvent::Sent {
            command: AckType::OmStop,
            attempt,
        };
        core.on_frontseat(t, &mission_event(t, sent));
    }
    let said = abort_events(&core.on_end(20.0));
    let unacknowledged = "stop_unacknowledged_at_end".to_string();
    assert_eq!(said, [(unacknowledged, Some(3.0))]);

    let (mission, exec) = lab_with_north_edge("abort_on = []\n");
    let facts = mission.check().expect("checks");
    let mut core = ExecutiveCore::new(&mission, &facts, &exec, 0, 0.0).expect("core");
    connect(&mut core);
    let mut helm = Vec::new();
    for k in 0..14 {
        let t = k as f64;
        // North across the edge until 8 s, then back south inside.
        let y = if t <= 8.0 {
            0.5 * t
        } else {
            4.0 - 0.5 * (t - 8.0)
        };
        for ev in answer(t, 0.0, y, north) {
            core.on_frontseat(t, &ev);
        }
        helm.push(core.period(t + 0.1).helm);
    }
    assert!(!helm.contains(&HelmAction::Abort), "{helm:?}");
    assert_eq!(helm[7], HelmAction::Release);
    assert!(
        matches!(helm[13], HelmAction::Hold(_)),
        "did not resume: {helm:?}"
    );
    // Nothing to say at the end but that a 14 s run never reached its circle.
    assert_only_a_shortfall(&core.on_end(14.0));
}

/// The lab mission with its executive's configured fix latency set to `latency_s`, and `extra`
/// appended to its `[executive.safety]` table.
fn lab_with_latency(latency_s: f64, extra: &str) -> MissionConfig {
    let text = LAB.replace(
        "fix_latency_s = 1.0",
        &format!("fix_latency_s = {latency_s:?}"),
    );
    MissionConfig::from_toml_str(&format!("{text}{extra}")).expect("lab config")
}

/// A known GPS latency never makes every fix stale (issue: a 5.5 s latency against the 5 s
/// staleness limit never cleared "no fix yet"): across latencies 0-10 s, a vehicle whose fixes
/// arrive that late, stamped back by the configured latency, commands from its first fixes on
/// and raises no fix breach. Under the old age-from-validity rule every latency from 5 s up
/// failed here.
#[test]
fn every_latency_up_to_ten_seconds_leaves_fixes_fresh() {
    for tenths in (0..=100).step_by(5) {
        let latency_s = f64::from(tenths) / 10.0;
        let (_, mut core) = core_of(&lab_with_latency(latency_s, ""));
        connect(&mut core);
        let mut fix_breaches = Vec::new();
        let mut first_command = None;
        for k in 0..40 {
            let t = f64::from(k);
            // The frontseat's answer at t describes the vehicle at t - latency (north at 0.5 m/s).
            let y = 0.5 * (t - latency_s);
            for ev in answer(t, 0.0, y, std::f64::consts::FRAC_PI_2) {
                core.on_frontseat(t, &ev);
            }
            let period = core.period(t);
            if matches!(period.helm, HelmAction::Hold(_)) {
                first_command.get_or_insert(t);
            }
            fix_breaches.extend(period.records.iter().filter_map(|r| match r {
                Telemetry::Condition(c) if c.raised && c.kind == "fix" => Some(c.text.clone()),
                _ => None,
            }));
        }
        // The first fix gives the frame and the estimate; commanding starts within 2 s of it.
        let first =
            first_command.unwrap_or_else(|| panic!("latency {latency_s} s: never commanded"));
        assert!(
            first <= 2.0,
            "latency {latency_s} s: first command at {first} s"
        );
        assert!(
            fix_breaches.is_empty(),
            "latency {latency_s} s: {fix_breaches:?}"
        );
        assert!(core.progress().commanded >= 38, "{:?}", core.progress());
    }
}

/// A configured latency over the envelope's latency budget would leave no fix fresh: refused
/// with both numbers, as is an online estimate allowed to search past the budget.
#[test]
fn a_latency_over_the_budget_is_refused_with_both_numbers() {
    let mission = lab_with_latency(5.0, "max_fix_latency_s = 4.0\n");
    let err = executive::ExecutiveConfig::from_mission(&mission).expect_err("over budget");
    assert_eq!(
        err,
        ExecutiveConfigError::LatencyOverBudget {
            key: "executive.fix_latency_s",
            latency_s: 5.0,
            budget_s: 4.0
        }
    );
    assert_eq!(
        err.to_string(),
        "executive.fix_latency_s = 5 s is over safety.max_fix_latency_s = 4 s: every fix would \
         arrive too late to use; lower the latency or raise the budget"
    );
    // The default budget (15 s) takes every latency the lab's worlds have (0.5-8 s) and more.
    assert!(executive::ExecutiveConfig::from_mission(&lab_with_latency(12.0, "")).is_ok());
    let over = executive::ExecutiveConfig::from_mission(&lab_with_latency(16.0, ""));
    assert!(
        matches!(over, Err(ExecutiveConfigError::LatencyOverBudget { .. })),
        "{over:?}"
    );
    // The online estimate searches up to 12 s by default: over an 8 s budget.
    let online = LAB.replace(
        "[executive.estimator]",
        "[executive.fix_latency_estimate]\n\n[executive.estimator]",
    );
    let text = format!("{online}max_fix_latency_s = 8.0\n");
    let mission = MissionConfig::from_toml_str(&text).expect("parses");
    let err = executive::ExecutiveConfig::from_mission(&mission).expect_err("search over budget");
    assert_eq!(
        err,
        ExecutiveConfigError::LatencySearchOverBudget {
            max_latency_s: 12.0,
            budget_s: 8.0
        }
    );
}

/// A key holder can be wrong too: a peer report 1e308 m away at 1e308 m/s, an empty feed set and
/// one with a point at 1e300 m are refused with an event, and what was in use stays: the peer
/// is not among the reports the controller sees, the configured targets stay in use.
#[test]
fn implausible_reports_and_feed_sets_are_refused_and_logged() {
    use executive::{FeedTargets, FleetReport};
    use mission::targets::Target;
    let (_, mut core) = core_of(&MissionConfig::from_toml_str(LAB).expect("lab config"));
    let events = |records: &[Telemetry]| -> Vec<(String, String, Option<f64>)> {
        records
            .iter()
            .filter_map(|r| match r {
                Telemetry::LogEvent(e) => {
                    assert_eq!(e.kind, "refused", "{}", e.message);
                    Some((e.name.clone(), e.message.clone(), e.number("total")))
                }
                _ => None,
            })
            .collect()
    };
    let wild = FleetReport {
        id: 7,
        t: 1.0,
        x: 1e308,
        y: 0.0,
        yaw: 0.0,
        v: 1e308,
        omega: 0.0,
        cluster: None,
        order: None,
        state: mission::agent::MissionState::Circumnavigate,
    };
    let said = events(&core.on_peer_report(1.0, wild));
    assert_eq!(
        said,
        [(
            "fleet.refused".to_string(),
            "vehicle 7's report refused: (1e308, 0) m is beyond 1000 km of the mission's origin; \
             its last good report stays until it goes stale"
                .to_string(),
            Some(1.0)
        )]
    );
    assert_eq!(core.refused(), (1, 0));

    let empty = FeedTargets {
        t: 2.0,
        targets: Vec::new(),
    };
    let said = events(&core.on_target_set(2.0, empty));
    assert_eq!(said.len(), 1);
    assert_eq!(said[0].0, "feed.refused");
    assert!(
        said[0]
            .1
            .starts_with("target set refused: the set is empty"),
        "{said:?}"
    );
    let far = FeedTargets {
        t: 2.0,
        targets: vec![Target::at(1e300, 0.0)],
    };
    // Within 10 s of the last word: counted, not said again.
    assert!(events(&core.on_target_set(3.0, far)).is_empty());
    assert_eq!(core.refused(), (1, 2));
    // The configured target stays in use: the next set logged is the configuration's.
    let configured: Vec<telemetry::TargetOrigin> = core
        .period(4.0)
        .records
        .iter()
        .filter_map(|r| match r {
            Telemetry::TargetSet(s) => Some(s.source),
            _ => None,
        })
        .collect();
    let config = telemetry::TargetOrigin::Config;
    assert!(configured.iter().all(|&s| s == config), "{configured:?}");
}

/// An `$OPI` with the leak flag, through the core's frontseat events and the sans-IO link.
fn opi(t: f64, state: &str, leak: u8) -> FrontseatEvent {
    let body = format!("OPI,50.0,300.0,40.0,26.00,-1.50,120,{state},{leak}");
    let Ok(Sentence::Opi(opi)) = Sentence::parse_body(&body) else {
        panic!("{body} does not parse");
    };
    FrontseatEvent::Opi { t, opi }
}

/// A leak (`$OPI` leak flag 1) aborts by default: the period's helm action is `Abort` (new to
/// the frontseat once), the abort is logged with its cause, and the sans-IO link given that
/// action sends `$OMSTOP,0` until acknowledged.
#[test]
fn a_leak_aborts_and_the_link_sends_omstop() {
    use drivers::frontseat::{FrontseatLink, LinkConfig};
    let (mission, exec) = lab_with_north_edge("");
    let facts = mission.check().expect("checks");
    let mut core = ExecutiveCore::new(&mission, &facts, &exec, 0, 0.0).expect("core");
    connect(&mut core);
    let mut link = FrontseatLink::new(LinkConfig::default());
    link.on_connected(0.0);
    let north = std::f64::consts::FRAC_PI_2;
    let mut aborted = None;
    for k in 0..6 {
        let t = k as f64;
        for ev in answer(t, 0.0, 0.1 * t, north) {
            core.on_frontseat(t, &ev);
        }
        core.on_frontseat(t, &opi(t, "D", u8::from(k >= 3)));
        let p = core.period(t + 0.1);
        if p.helm == HelmAction::Abort && p.helm_changed {
            assert!(aborted.is_none(), "the abort is new once");
            aborted = Some(t);
            assert_eq!(abort_events(&p.records), [("abort".to_string(), None)]);
            assert_eq!(raised(&p.records), ["power_fault"]);
            link.stop_mission(t + 0.1);
        }
    }
    assert_eq!(aborted, Some(3.0));
    assert_eq!(core.helm_state(), executive::HelmState::Aborted);
    link.poll(3.2);
    let lines: Vec<String> = link.take_transmits().iter().map(|s| s.to_line()).collect();
    assert!(lines.contains(&"$OMSTOP,0*06\r\n".to_string()), "{lines:?}");
}

/// `on_power_fault = "release"`: a battery fault (`$OPI` state F) only releases, and commanding
/// resumes once it clears.
#[test]
fn on_power_fault_release_only_releases() {
    let (mission, exec) = lab_with_north_edge("on_power_fault = \"release\"");
    let facts = mission.check().expect("checks");
    let mut core = ExecutiveCore::new(&mission, &facts, &exec, 0, 0.0).expect("core");
    connect(&mut core);
    let north = std::f64::consts::FRAC_PI_2;
    let mut helm = Vec::new();
    for k in 0..9 {
        let t = k as f64;
        for ev in answer(t, 0.0, 0.1 * t, north) {
            core.on_frontseat(t, &ev);
        }
        let state = if (3..6).contains(&k) { "F" } else { "D" };
        core.on_frontseat(t, &opi(t, state, 0));
        helm.push(core.period(t + 0.1).helm);
    }
    assert!(helm.iter().all(|h| *h != HelmAction::Abort), "{helm:?}");
    assert!(
        helm[3..6].iter().all(|h| *h == HelmAction::Release),
        "{helm:?}"
    );
    assert!(matches!(helm[8], HelmAction::Hold(_)), "{helm:?}");
}

/// One source of truth for the modes that take commands: the frontseat link's
/// `mode_accepts_commands`. In mode `P`, with `park = true` the core holds a command and the
/// sans-IO link built from the same table sends it; with the default the core releases and the
/// link sends nothing but its poll.
#[test]
fn park_true_in_the_link_table_lets_commands_flow_in_park_end_to_end() {
    use drivers::frontseat::FrontseatLink;
    const SHIPPED: &str =
        "frontseat = { transport = { kind = \"tcp\", address = \"127.0.0.1:5000\" }, link = { \
         remote_helm_version_major = 5, oms_heading_reference = \"magnetic\" } }";
    for park in [true, false] {
        let table = if park {
            "frontseat = { transport = { kind = \"tcp\", address = \"127.0.0.1:5000\" }, \
             link = { mode_accepts_commands = { park = true }, remote_helm_version_major = 5, \
             oms_heading_reference = \"magnetic\" } }"
        } else {
            SHIPPED
        };
        let text = LAB.replace(SHIPPED, table);
        assert!(text.contains(table), "the lab's frontseat table moved");
        let mission = MissionConfig::from_toml_str(&text).expect("lab config");
        let facts = mission.check().expect("checks");
        let exec = executive::ExecutiveConfig::from_mission(&mission)
            .expect("valid [executive]")
            .expect("[executive]");
        let link_config = exec.vehicle(0).expect("vehicle 0").frontseat.clone();
        let link_config = link_config.expect("a frontseat").link;
        assert_eq!(link_config.mode_accepts_commands.park, park);
        let mut core = ExecutiveCore::new(&mission, &facts, &exec, 0, 0.0).expect("core");
        let mut link = FrontseatLink::new(link_config);
        connect(&mut core);
        link.on_connected(0.0);
        let (mut held, mut released, mut sent) = (0, 0, Vec::new());
        for k in 0..8 {
            let t = k as f64;
            for ev in answer_in("P", t, 0.0, 0.0, std::f64::consts::FRAC_PI_2) {
                core.on_frontseat(t, &ev);
                match &ev {
                    FrontseatEvent::Osi { osi, .. } => {
                        link.on_sentence(t, &Sentence::Osi(osi.clone()))
                    }
                    FrontseatEvent::Compass { compass, .. } => {
                        link.on_sentence(t, &Sentence::Compass(*compass))
                    }
                    _ => {}
                }
            }
            let p = core.period(t + 0.1);
            match p.helm {
                HelmAction::Hold(c) => {
                    held += 1;
                    link.hold(t + 0.1, c);
                }
                HelmAction::Release => {
                    released += 1;
                    link.release(t + 0.1);
                }
                HelmAction::Abort => panic!("aborted at {t}"),
            }
            link.poll(t + 0.2);
            sent.extend(link.take_transmits().iter().map(|s| s.to_line()));
        }
        let commands = sent
            .iter()
            .filter(|l| l.starts_with("$OMP") || l.starts_with("$OMS"))
            .count();
        if park {
            assert!(
                held >= 3 && commands >= 2,
                "park = true: {held} held, {sent:?}"
            );
        } else {
            assert_eq!((held, commands), (0, 0), "default: {sent:?}");
            assert_eq!(released, 8);
        }
    }
}

/// The frontseat's state goes on `/frontseat/status` when it changes, from the seam's
/// observations (the live view reads it, not the sentences): the mode, then the battery.
#[test]
fn the_frontseat_state_is_logged_when_it_changes() {
    let (_, mut core) = core_of(&MissionConfig::from_toml_str(LAB).expect("lab config"));
    connect(&mut core);
    let states = |records: Vec<Telemetry>| -> Vec<telemetry::FrontseatState> {
        records
            .into_iter()
            .filter_map(|r| match r {
                Telemetry::FrontseatState(s) => Some(s),
                _ => None,
            })
            .collect()
    };
    let [compass, osi] = answer_in("P", 1.0, 0.0, 0.0, 0.0);
    assert!(states(core.on_frontseat(1.0, &compass)).is_empty());
    let parked = states(core.on_frontseat(1.0, &osi));
    assert_eq!(parked.len(), 1, "{parked:?}");
    assert_eq!(
        (parked[0].mode.as_str(), parked[0].accepts_commands),
        ("Park", false)
    );
    let [_, same] = answer_in("P", 2.0, 0.0, 0.0, 0.0);
    assert!(
        states(core.on_frontseat(2.0, &same)).is_empty(),
        "unchanged"
    );
    let Ok(Sentence::Opi(opi)) = Sentence::parse_body("OPI,12.0,500.0,20.0,24.00,-0.80,120,F,1")
    else {
        panic!("the test's $OPI does not parse");
    };
    let power = states(core.on_frontseat(3.0, &FrontseatEvent::Opi { t: 3.0, opi }));
    assert_eq!(power.len(), 1, "{power:?}");
    assert_eq!(
        (power[0].battery_percent, power[0].leak),
        (Some(12.0), Some(true))
    );
    assert!(power[0].power_fault.is_some(), "{power:?}");
}
