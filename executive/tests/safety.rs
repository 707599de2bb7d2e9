//! The safety envelope: each breach stops commanding with its reason and numbers and clears as
//! configured (auto resume vs never); region polygons across the 180th meridian and concave ones;
//! config errors that name the key.

use executive::safety::{
    Breach, BreachKind, FixInput, FrontseatStatus, OperatingRegion, PeerSeen, PeerTransition,
    Resume, SafeCommand, SafetyConfig, SafetyConfigError, SafetyEnvelope, SafetyInputs, Transition,
    Verdict,
};

const HEADER: &str = r#"
region = [[41.50, -70.70], [41.50, -70.60], [41.60, -70.60], [41.60, -70.70]]
min_standoff_m = 10.0
max_mission_time_s = 3600.0
fix_stale_s = 5.0
heading_stale_s = 2.0
peer_stale_s = 10.0
"#;

const SAFE_COMMAND: &str = r#"
on_breach = "safe_command"
safe_command = { kind = "heading_speed", heading_deg = 90.0, depth_ft = 0.0, max_pitch_deg = 20.0, speed_kn = 1.0 }
"#;

fn config(extra: &str) -> SafetyConfig {
    toml::from_str(&format!("{HEADER}{extra}")).unwrap()
}

fn envelope(extra: &str) -> SafetyEnvelope {
    SafetyEnvelope::new(config(extra)).unwrap()
}

fn frontseat_ok() -> FrontseatStatus {
    FrontseatStatus {
        link_up: true,
        data_fresh: true,
        mode_allows_commands: true,
        mode: "Normal".into(),
        safety_error: None,
        power_fault: None,
    }
}

const TARGETS: [[f64; 2]; 1] = [[50.0, 0.0]];

/// All clear at `now`: fresh fix inside the region, fresh heading, 50 m from the target.
fn clear(now: f64) -> SafetyInputs<'static> {
    SafetyInputs {
        now,
        mission_elapsed_s: now,
        fix: Some(FixInput {
            t: now - 0.5,
            received_t: now - 0.5,
            lat_deg: 41.55,
            lon_deg: -70.65,
        }),
        heading_t: Some(now - 0.1),
        own_enu: Some([0.0, 0.0]),
        targets: &TARGETS,
        peers: &[],
        frontseat: frontseat_ok(),
    }
}

fn heading_speed() -> SafeCommand {
    SafeCommand::HeadingSpeed {
        heading_deg: 90.0,
        depth_ft: 0.0,
        max_pitch_deg: 20.0,
        speed_kn: 1.0,
    }
}

#[test]
fn leaving_the_region_releases_then_resumes_automatically_without_abort_on() {
    let mut env = envelope("abort_on = []\n");
    let r = env.check(&clear(100.0));
    assert_eq!(r.verdict, Verdict::Command);
    assert!(r.armed && r.breaches.is_empty() && r.transitions.is_empty());

    let mut outside = clear(101.0);
    outside.fix.as_mut().unwrap().lat_deg = 41.65;
    let r = env.check(&outside);
    let breach = Breach::OutsideRegion {
        lat_deg: 41.65,
        lon_deg: -70.65,
    };
    assert_eq!(r.verdict, Verdict::Release);
    assert_eq!(r.breaches, vec![breach.clone()]);
    assert_eq!(r.transitions, vec![Transition::Raised(breach.clone())]);
    assert_eq!(
        breach.to_string(),
        "outside operating region: fix at 41.650000, -70.650000"
    );
    // Still outside: no new transition.
    let r = env.check(&outside);
    assert_eq!(
        (r.verdict.clone(), r.transitions.len()),
        (Verdict::Release, 0)
    );

    let r = env.check(&clear(102.0));
    assert_eq!(r.verdict, Verdict::Command);
    assert_eq!(r.transitions, vec![Transition::Cleared(breach)]);
    assert_eq!(r.latched_since, None);
}

#[test]
fn standoff_breach_sends_safe_command_and_never_resumes() {
    let mut env = envelope(&format!("{SAFE_COMMAND}resume = \"never\"\n"));
    assert_eq!(env.check(&clear(10.0)).verdict, Verdict::Command);

    // Target 1 is 5 m away (3-4-5), inside the 10 m standoff; target 0 is 50 m away.
    let close = [[50.0, 0.0], [3.0, 4.0]];
    let inputs = SafetyInputs {
        targets: &close,
        ..clear(11.0)
    };
    let r = env.check(&inputs);
    let breach = Breach::Standoff {
        target: 1,
        distance_m: 5.0,
        min_m: 10.0,
    };
    assert_eq!(r.verdict, Verdict::SafeCommand(heading_speed()));
    assert_eq!(r.breaches, vec![breach.clone()]);
    assert_eq!(r.transitions, vec![Transition::Raised(breach.clone())]);
    assert_eq!(breach.to_string(), "standoff: 5.0 m from target 1 < 10 m");
    assert_eq!(r.latched_since, Some(11.0));

    // The target moves away: the condition clears but commanding never resumes.
    let far = [[50.0, 0.0], [30.0, 40.0]];
    let r = env.check(&SafetyInputs {
        targets: &far,
        ..clear(12.0)
    });
    assert!(r.breaches.is_empty());
    assert_eq!(r.transitions, vec![Transition::Cleared(breach)]);
    assert_eq!(r.verdict, Verdict::SafeCommand(heading_speed()));
    assert_eq!(r.latched_since, Some(11.0));
    assert_eq!(
        env.check(&clear(100.0)).verdict,
        Verdict::SafeCommand(heading_speed())
    );
}

#[test]
fn stale_fix_releases_with_its_age_and_clears_on_a_new_fix() {
    let mut env = envelope("");
    env.check(&clear(100.0));
    let mut stale = clear(100.0);
    stale.fix.as_mut().unwrap().received_t = 87.7;
    let r = env.check(&stale);
    assert_eq!(r.verdict, Verdict::Release);
    assert_eq!(r.breaches.len(), 1);
    match &r.breaches[0] {
        Breach::FixStale { age_s, limit_s } => {
            assert!((age_s - 12.3).abs() < 1e-9);
            assert_eq!(*limit_s, 5.0);
        }
        other => panic!("expected a stale fix, got {other:?}"),
    }
    assert_eq!(r.breaches[0].to_string(), "fix stale: 12.3 s > 5.0 s");
    // Exactly at the limit is still fresh.
    let mut edge = clear(100.0);
    edge.fix.as_mut().unwrap().received_t = 95.0;
    let r = env.check(&edge);
    assert_eq!(r.verdict, Verdict::Command);
    assert!(matches!(
        &r.transitions[..],
        [Transition::Cleared(Breach::FixStale { .. })]
    ));

    // Same with resume = never: released for good.
    let mut never = envelope("resume = \"never\"\n");
    never.check(&clear(100.0));
    assert_eq!(never.check(&stale).verdict, Verdict::Release);
    let r = never.check(&clear(101.0));
    assert_eq!(r.verdict, Verdict::Release);
    assert!(r.breaches.is_empty());
    assert_eq!(r.latched_since, Some(100.0));
}

#[test]
fn stale_heading_and_mission_time_are_breaches() {
    let mut env = envelope("");
    let inputs = SafetyInputs {
        heading_t: Some(96.5),
        mission_elapsed_s: 3600.5,
        ..clear(100.0)
    };
    let r = env.check(&inputs);
    assert_eq!(
        r.breaches
            .iter()
            .map(ToString::to_string)
            .collect::<Vec<_>>(),
        vec![
            "heading stale: 3.5 s > 2.0 s",
            "mission time: 3600.5 s > 3600.0 s"
        ]
    );
    assert_eq!(r.verdict, Verdict::Release);
}

#[test]
fn frontseat_safety_error_releases_even_with_a_safe_command() {
    let mut env = envelope(SAFE_COMMAND);
    env.check(&clear(0.0));
    let mut erroring = clear(1.0);
    erroring.frontseat.safety_error = Some("Sle leak".into());
    let r = env.check(&erroring);
    assert_eq!(r.verdict, Verdict::Release);
    assert_eq!(r.breaches.len(), 1);
    assert_eq!(r.breaches[0].kind(), BreachKind::FrontseatError);
    assert_eq!(
        r.breaches[0].to_string(),
        "frontseat safety error: Sle leak"
    );
    // Auto resume once the frontseat clears it.
    let r = env.check(&clear(2.0));
    assert_eq!(r.verdict, Verdict::Command);
    assert_eq!(
        r.transitions,
        vec![Transition::Cleared(Breach::FrontseatError {
            error: "Sle leak".into()
        })]
    );

    // resume = never: after it clears, the configured breach action holds.
    let mut never = envelope(&format!("{SAFE_COMMAND}resume = \"never\"\n"));
    never.check(&clear(0.0));
    assert_eq!(never.check(&erroring).verdict, Verdict::Release);
    assert_eq!(
        never.check(&clear(2.0)).verdict,
        Verdict::SafeCommand(heading_speed())
    );
}

#[test]
fn frontseat_link_mode_and_staleness_are_named() {
    let mut env = envelope(SAFE_COMMAND);
    env.check(&clear(0.0));
    let r = env.check(&SafetyInputs {
        frontseat: FrontseatStatus {
            link_up: false,
            data_fresh: false,
            mode_allows_commands: false,
            mode: "Park".into(),
            safety_error: None,
            power_fault: None,
        },
        ..clear(1.0)
    });
    assert_eq!(r.verdict, Verdict::Release);
    assert_eq!(
        r.breaches
            .iter()
            .map(ToString::to_string)
            .collect::<Vec<_>>(),
        vec![
            "frontseat link down",
            "frontseat data stale",
            "frontseat mode: Park does not take commands"
        ]
    );
    assert_eq!(r.transitions.len(), 3);
}

#[test]
fn waiting_for_the_first_fix_releases_without_latching() {
    let mut env = envelope(&format!("{SAFE_COMMAND}resume = \"never\"\n"));
    let r = env.check(&SafetyInputs {
        fix: None,
        heading_t: None,
        own_enu: None,
        ..clear(0.0)
    });
    // Not armed: release (not the safe command), and no latch.
    assert_eq!(r.verdict, Verdict::Release);
    assert!(!r.armed);
    assert_eq!(r.breaches, vec![Breach::NoFix, Breach::NoHeading]);
    assert_eq!(r.latched_since, None);
    let r = env.check(&clear(1.0));
    assert_eq!(r.verdict, Verdict::Command);
    assert!(r.armed);
}

#[test]
fn stale_peers_are_reported_not_breaches() {
    let mut env = envelope("");
    let peers = [
        PeerSeen {
            id: 1,
            last_report_t: 98.0,
        },
        PeerSeen {
            id: 2,
            last_report_t: 85.0,
        },
    ];
    let r = env.check(&SafetyInputs {
        peers: &peers,
        ..clear(100.0)
    });
    assert_eq!(r.verdict, Verdict::Command);
    assert_eq!(r.stale_peers, vec![2]);
    assert_eq!(
        r.peer_transitions,
        vec![PeerTransition::Stale {
            id: 2,
            age_s: 15.0,
            limit_s: 10.0
        }]
    );
    // Still stale: no repeat. Then it reports again.
    let r = env.check(&SafetyInputs {
        peers: &peers,
        ..clear(101.0)
    });
    assert_eq!(
        (r.stale_peers.clone(), r.peer_transitions.len()),
        (vec![2], 0)
    );
    let back = [PeerSeen {
        id: 2,
        last_report_t: 101.5,
    }];
    let r = env.check(&SafetyInputs {
        peers: &back,
        ..clear(102.0)
    });
    assert!(r.stale_peers.is_empty());
    assert_eq!(
        r.peer_transitions,
        vec![PeerTransition::Back { id: 2, age_s: 0.5 }]
    );
}

#[test]
fn region_across_the_180th_meridian() {
    // Around Fiji: from 179 E to 179 W.
    let region = OperatingRegion::new(&[
        [-17.0, 179.0],
        [-17.0, -179.0],
        [-16.0, -179.0],
        [-16.0, 179.0],
    ])
    .unwrap();
    assert!(region.contains(-16.5, 179.5));
    assert!(region.contains(-16.5, -179.5));
    assert!(region.contains(-16.5, 180.0));
    assert!(region.contains(-16.5, -180.0));
    assert!(!region.contains(-16.5, 178.5));
    assert!(!region.contains(-16.5, -178.5));
    // The long way round (through 0) is not the region.
    assert!(!region.contains(-16.5, 0.0));
    assert!(!region.contains(-17.5, 179.5));
}

#[test]
fn concave_region_excludes_its_notch() {
    // A U opening north: arms at lon 0..1 and 2..3, notch lon 1..2 above lat 1.
    let u = [
        [0.0, 0.0],
        [0.0, 3.0],
        [3.0, 3.0],
        [3.0, 2.0],
        [1.0, 2.0],
        [1.0, 1.0],
        [3.0, 1.0],
        [3.0, 0.0],
    ];
    let region = OperatingRegion::new(&u).unwrap();
    assert!(region.contains(2.0, 0.5));
    assert!(region.contains(2.0, 2.5));
    assert!(region.contains(0.5, 1.5));
    assert!(!region.contains(2.0, 1.5));
    assert!(!region.contains(3.5, 0.5));
    // A point on the boundary counts as outside.
    assert!(!region.contains(1.0, 1.5));

    // Through the envelope: a fix in the notch is outside.
    let mut config = config("");
    config.region = u.to_vec();
    let mut env = SafetyEnvelope::new(config).unwrap();
    let mut inputs = clear(0.0);
    inputs.fix = Some(FixInput {
        t: 0.0,
        received_t: 0.0,
        lat_deg: 2.0,
        lon_deg: 0.5,
    });
    assert_eq!(env.check(&inputs).verdict, Verdict::Command);
    inputs.fix.as_mut().unwrap().lon_deg = 1.5;
    let r = env.check(&inputs);
    // Leaving the region aborts by default.
    assert_eq!(r.verdict, Verdict::Abort);
    assert_eq!(
        r.breaches,
        vec![Breach::OutsideRegion {
            lat_deg: 2.0,
            lon_deg: 1.5
        }]
    );
}

fn refused(config: SafetyConfig) -> String {
    SafetyEnvelope::new(config).unwrap_err().to_string()
}

#[test]
fn config_errors_name_the_key() {
    let err = toml::from_str::<SafetyConfig>(&format!("{HEADER}max_depth_m = 3.0\n"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("unknown field `max_depth_m`"), "{err}");

    let mut c = config("");
    c.region.truncate(2);
    assert_eq!(
        refused(c),
        "safety.region has 2 vertices; a polygon needs at least 3"
    );
    let mut c = config("");
    c.region[2] = [95.0, -70.6];
    assert_eq!(
        refused(c),
        "safety.region[2] = [95, -70.6]: latitude outside [-90, 90]"
    );
    let mut c = config("");
    c.region.swap(1, 2); // a bow tie
    assert!(refused(c).starts_with("safety.region is not a simple polygon"));
    let mut c = config("");
    c.region = vec![[80.0, 0.0], [80.0, 120.0], [80.0, -120.0]];
    assert!(matches!(
        SafetyEnvelope::new(c).unwrap_err(),
        SafetyConfigError::RegionAroundPole { turns: 1 }
    ));
    let mut c = config("");
    c.fix_stale_s = 0.0;
    assert_eq!(refused(c), "safety.fix_stale_s = 0: must be finite and > 0");

    assert_eq!(
        refused(config("on_breach = \"safe_command\"\n")),
        "safety.on_breach = \"safe_command\" needs a safety.safe_command table"
    );
    let mut c = config(SAFE_COMMAND);
    c.on_breach = executive::safety::OnBreach::Release;
    assert!(refused(c).contains("never uses it"));
    let mut c = config(SAFE_COMMAND);
    c.safe_command = Some(SafeCommand::HeadingSpeed {
        heading_deg: 360.0,
        depth_ft: 0.0,
        max_pitch_deg: 20.0,
        speed_kn: 1.0,
    });
    assert_eq!(
        refused(c),
        "safety.safe_command.heading_deg = 360: must be in [0, 360)"
    );
    let err = toml::from_str::<SafetyConfig>(&format!(
        "{HEADER}on_breach = \"safe_command\"\nsafe_command = {{ kind = \"actuators\", motor = 128, yaw_top = 128, yaw_bottom = 128, pitch_left = 128, pitch_right = 128, rudder = 1 }}\n"
    ))
    .unwrap_err()
    .to_string();
    assert!(err.contains("rudder"), "{err}");
}

#[test]
fn actuator_safe_command_and_defaults_parse() {
    let c = config(
        "on_breach = \"safe_command\"\nsafe_command = { kind = \"actuators\", motor = 128, yaw_top = 128, yaw_bottom = 128, pitch_left = 128, pitch_right = 128 }\n",
    );
    assert_eq!(
        c.safe_command,
        Some(SafeCommand::Actuators {
            yaw_top: 128,
            yaw_bottom: 128,
            pitch_left: 128,
            pitch_right: 128,
            motor: 128
        })
    );
    assert!(c.validate().is_ok());
    let defaults = config("");
    assert_eq!(defaults.resume, Resume::Auto);
    assert_eq!(defaults.on_breach, executive::safety::OnBreach::Release);
}

/// Outside the region at 101 s with a fix 0.5 s old.
fn outside(now: f64) -> SafetyInputs<'static> {
    let mut inputs = clear(now);
    inputs.fix.as_mut().unwrap().lat_deg = 41.65;
    inputs
}

#[test]
fn leaving_the_region_aborts_by_default_once_and_for_good() {
    let mut env = envelope("");
    assert_eq!(env.check(&clear(100.0)).verdict, Verdict::Command);
    let r = env.check(&outside(101.0));
    let breach = Breach::OutsideRegion {
        lat_deg: 41.65,
        lon_deg: -70.65,
    };
    assert_eq!(r.verdict, Verdict::Abort);
    assert_eq!(r.abort_cause, vec![breach.clone()]);
    assert_eq!(r.aborted_since, Some(101.0));
    // Still outside, then back inside: aborted, and the cause is given only once.
    let r = env.check(&outside(102.0));
    assert_eq!((r.verdict, r.abort_cause.len()), (Verdict::Abort, 0));
    let r = env.check(&clear(103.0));
    assert_eq!(r.transitions, vec![Transition::Cleared(breach)]);
    assert_eq!((r.verdict, r.aborted_since), (Verdict::Abort, Some(101.0)));
}

#[test]
fn mission_time_aborts_by_default_and_staleness_only_releases() {
    let mut env = envelope("");
    env.check(&clear(100.0));
    let mut stale = clear(101.0);
    stale.fix.as_mut().unwrap().received_t = 90.0;
    stale.heading_t = Some(95.0);
    let r = env.check(&stale);
    assert_eq!(r.verdict, Verdict::Release);
    assert!(r.abort_cause.is_empty() && r.aborted_since.is_none());
    let r = env.check(&SafetyInputs {
        mission_elapsed_s: 3600.5,
        ..clear(102.0)
    });
    assert_eq!(r.verdict, Verdict::Abort);
    assert_eq!(
        r.abort_cause,
        vec![Breach::MissionTime {
            elapsed_s: 3600.5,
            max_s: 3600.0
        }]
    );
    // A stale fix aborts when the mission says so.
    let mut env = envelope("abort_on = [\"fix\"]\n");
    env.check(&clear(100.0));
    assert_eq!(env.check(&stale).verdict, Verdict::Abort);
}

/// A down link cannot carry an `$OMSTOP`: the abort waits for it (released meanwhile), and a
/// vehicle never commanded (the envelope not armed) is not aborted.
#[test]
fn an_abort_waits_for_the_frontseat_link_and_for_the_envelope_to_arm() {
    let mut env = envelope("");
    env.check(&clear(100.0));
    let mut down = outside(101.0);
    down.frontseat.link_up = false;
    let r = env.check(&down);
    assert_eq!((r.verdict, r.aborted_since), (Verdict::Release, None));
    let r = env.check(&outside(102.0));
    assert_eq!((r.verdict, r.aborted_since), (Verdict::Abort, Some(102.0)));

    let mut never_armed = envelope("");
    let r = never_armed.check(&outside(100.0));
    assert_eq!((r.verdict, r.armed), (Verdict::Release, false));
}

#[test]
fn abort_on_refuses_the_frontseat_conditions() {
    let c: SafetyConfig = toml::from_str(&format!(
        "{HEADER}abort_on = [\"region\", \"frontseat_link\"]\n"
    ))
    .unwrap();
    let err = c.validate().expect_err("a frontseat kind");
    assert_eq!(
        err,
        SafetyConfigError::AbortOnFrontseat {
            kind: BreachKind::FrontseatLink
        }
    );
    assert!(err.to_string().contains("safety.abort_on"), "{err}");
    let unknown = toml::from_str::<SafetyConfig>(&format!("{HEADER}abort_on = [\"regoin\"]\n"));
    assert!(unknown.is_err(), "a misspelt kind is refused");
    let none: SafetyConfig = toml::from_str(HEADER).unwrap();
    assert_eq!(none.abort_on, executive::safety::default_abort_on());
}

#[test]
fn a_region_on_one_line_and_peer_events_read_as_words() {
    let err = OperatingRegion::new(&[[41.5, -70.7], [41.55, -70.65], [41.6, -70.6]]).unwrap_err();
    assert_eq!(
        err.to_string(),
        "safety.region is not a simple polygon: it encloses no area (its vertices lie on one line)"
    );
    let stale = PeerTransition::Stale {
        id: 0,
        age_s: 10.4123,
        limit_s: 10.0,
    };
    assert_eq!(stale.to_string(), "peer 0 stale: silent for 10.4 s > 10 s");
    let back = PeerTransition::Back { id: 2, age_s: 0.31 };
    assert_eq!(back.to_string(), "peer 2 back: last report 0.3 s ago");
    assert_eq!(BreachKind::FrontseatLink.to_string(), "frontseat_link");
}

/// A fix's latency does not count against its staleness: a fix dated 8 s back that arrived just
/// now is fresh (the old age-from-validity rule called it 8 s stale, over the 5 s limit). Its
/// latency has a budget of its own, `max_fix_latency_s`, which clears with a timely fix.
#[test]
fn a_late_fix_is_fresh_until_its_latency_is_over_the_budget() {
    let mut env = envelope("max_fix_latency_s = 10.0\n");
    let mut late = clear(100.0);
    late.fix = Some(FixInput {
        t: 92.0,
        received_t: 99.8,
        lat_deg: 41.55,
        lon_deg: -70.65,
    });
    let r = env.check(&late);
    assert_eq!((r.verdict, r.breaches.len()), (Verdict::Command, 0));

    late.fix.as_mut().unwrap().t = 88.0;
    let r = env.check(&late);
    assert_eq!(r.verdict, Verdict::Release);
    match &r.breaches[..] {
        [b @ Breach::FixLate { latency_s, limit_s }] => {
            assert!((latency_s - 11.8).abs() < 1e-9 && *limit_s == 10.0, "{b:?}");
            assert_eq!(
                b.to_string(),
                "fix late: it arrived 11.8 s after its time of validity > max_fix_latency_s 10.0 s"
            );
            assert_eq!(b.kind(), BreachKind::Fix);
        }
        other => panic!("expected a late fix, got {other:?}"),
    }
    let r = env.check(&clear(101.0));
    assert_eq!(r.verdict, Verdict::Command);
    assert!(matches!(
        &r.transitions[..],
        [Transition::Cleared(Breach::FixLate { .. })]
    ));
}

#[test]
fn a_latency_budget_must_be_positive() {
    let mut c = config("");
    assert_eq!(c.max_fix_latency_s, 15.0);
    c.max_fix_latency_s = 0.0;
    let err = SafetyEnvelope::new(c).expect_err("zero budget");
    assert!(err.to_string().contains("max_fix_latency_s"), "{err}");
}
