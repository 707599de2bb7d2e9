//! The sans-IO frontseat link state machine, driven with scripted time.

use drivers::frontseat::{
    Condition, Course, FrontseatLink, HelmCommand, LinkConfig, LinkEvent, LinkState, MissionEvent,
    ModePolicy,
};
use drivers::sentence::*;

fn omp(motor: u8, timeout_s: u32) -> HelmCommand {
    HelmCommand::Primitive(Omp::from_actuators(
        Actuators {
            motor,
            ..Actuators::NEUTRAL
        },
        timeout_s,
    ))
}

fn oms(heading_deg: f64) -> HelmCommand {
    HelmCommand::Servo(Oms {
        heading_deg,
        depth: 0.0,
        max_pitch_deg: 10.0,
        speed_kn: 2.5,
        timeout_s: 5,
    })
}

fn osi(mode: Mode, error: SafetyError) -> Sentence {
    Sentence::Osi(Osi {
        actuators: Some(Actuators::NEUTRAL),
        mode,
        next_waypoint: Some(0),
        lat_deg: Some(43.0),
        lon_deg: Some(-70.0),
        speed_kn: Some(0.0),
        distance_to_next_m: Some(0.0),
        error,
        altimeter_ft: Some(0.0),
        park_time_s: Some(0.0),
        declination_deg: Some(-15.0),
        extra: vec![],
        unreadable: Vec::new(),
    })
}

fn ack(command: AckType, ok: bool, error: AckError) -> Sentence {
    Sentence::Ack(Ack {
        command,
        status: if ok { AckStatus::Ok } else { AckStatus::Error },
        error,
        extra: vec![],
    })
}

/// Polls at `t` and gives the names of what it sends.
fn sent(link: &mut FrontseatLink, t: f64) -> Vec<String> {
    link.poll(t);
    link.take_transmits()
        .iter()
        .map(|s| s.name().to_string())
        .collect()
}

fn connected_link(config: LinkConfig) -> FrontseatLink {
    let mut link = FrontseatLink::new(config);
    link.on_connected(0.0);
    assert_eq!(sent(&mut link, 0.0), ["OSD"]);
    link.on_sentence(0.0, &osi(Mode::Normal, SafetyError::None));
    link.take_events();
    link
}

#[test]
fn connect_then_poll_every_period() {
    let mut link = FrontseatLink::new(LinkConfig::default());
    assert_eq!(link.state(), LinkState::Connecting);
    assert_eq!(link.conditions(), [Condition::LinkDown]);
    assert!(
        sent(&mut link, 0.0).is_empty(),
        "nothing is sent while disconnected"
    );
    assert_eq!(link.next_deadline(), None);

    link.on_connected(0.5);
    assert_eq!(link.state(), LinkState::Listening);
    assert_eq!(
        link.take_events(),
        [
            LinkEvent::ConditionCleared {
                t: 0.5,
                condition: Condition::LinkDown
            },
            LinkEvent::ConditionRaised {
                t: 0.5,
                condition: Condition::NoStatus
            },
            LinkEvent::StateChanged {
                t: 0.5,
                from: LinkState::Connecting,
                to: LinkState::Listening
            },
        ]
    );
    let osd = link.poll_and_take_first(0.5);
    assert_eq!(
        osd.map(|s| s.to_line()),
        Some("$OSD,G,C,S,P*5F\r\n".to_string())
    );
    assert!(sent(&mut link, 1.4).is_empty());
    assert_eq!(link.next_deadline(), Some(1.5));
    assert_eq!(sent(&mut link, 1.5), ["OSD"]);
    // a late poll does not burst to catch up
    assert_eq!(sent(&mut link, 7.2), ["OSD"]);
    assert!(sent(&mut link, 7.3).is_empty());
    assert_eq!(link.next_deadline(), Some(8.2));
}

trait PollFirst {
    fn poll_and_take_first(&mut self, t: f64) -> Option<Sentence>;
}
impl PollFirst for FrontseatLink {
    fn poll_and_take_first(&mut self, t: f64) -> Option<Sentence> {
        self.poll(t);
        self.take_transmits().into_iter().next()
    }
}

#[test]
fn held_command_is_sent_at_once_and_resent_at_half_its_timeout() {
    let mut link = connected_link(LinkConfig::default());
    let cmd = omp(0xA0, 4);
    link.hold(0.3, cmd);
    assert_eq!(link.state(), LinkState::Commanding);
    link.poll(0.3);
    assert_eq!(
        link.take_transmits(),
        [Sentence::Omp(Omp::from_actuators(
            Actuators {
                motor: 0xA0,
                ..Actuators::NEUTRAL
            },
            4
        ))]
    );
    link.on_sentence(0.4, &ack(AckType::Omp, true, AckError::None));
    assert_eq!(sent(&mut link, 1.0), ["OSD"]);
    assert_eq!(link.next_deadline(), Some(2.0));
    assert!(sent(&mut link, 2.29).iter().all(|n| n != "OMP"));
    // due at 0.3 + 4 * 0.5
    assert_eq!(sent(&mut link, 2.3), ["OMP"]);
    assert_eq!(sent(&mut link, 4.3), ["OSD", "OMP"]);
    // holding the same command again does not send it again
    link.hold(4.4, cmd);
    assert!(sent(&mut link, 4.4).is_empty());
    // a new command goes out at once
    link.hold(4.6, omp(0xB0, 4));
    assert_eq!(sent(&mut link, 4.6), ["OMP"]);
    // but never closer than min_command_interval_s (0.2) to the last one
    link.hold(4.7, oms(90.0));
    assert!(sent(&mut link, 4.7).is_empty());
    assert!((link.next_deadline().unwrap() - 4.8).abs() < 1e-9);
    assert_eq!(sent(&mut link, 4.8), ["OMS"]);
}

#[test]
fn silence_raises_no_data_and_stops_commanding_then_clears() {
    let mut link = connected_link(LinkConfig::default());
    link.hold(0.0, omp(0xA0, 10));
    assert_eq!(sent(&mut link, 0.0), ["OMP"]);
    assert!(sent(&mut link, 10.0).contains(&"OMP".to_string()));
    assert!(
        !link.has(&Condition::NoData),
        "exactly the limit is not yet too long"
    );
    link.poll(10.01);
    assert!(link.has(&Condition::NoData));
    assert_eq!(link.state(), LinkState::Error);
    let events = link.take_events();
    assert!(events.contains(&LinkEvent::ConditionRaised {
        t: 10.01,
        condition: Condition::NoData
    }));
    // while NoData: polls go on, commands do not
    let mut names = Vec::new();
    for i in 0..100 {
        names.extend(sent(&mut link, 10.1 + i as f64 * 0.1));
    }
    assert!(
        names.iter().all(|n| n == "OSD") && names.len() == 10,
        "{names:?}"
    );
    link.on_sentence(20.2, &osi(Mode::Normal, SafetyError::None));
    assert!(!link.has(&Condition::NoData));
    assert_eq!(link.state(), LinkState::Commanding);
    assert!(link.take_events().contains(&LinkEvent::ConditionCleared {
        t: 20.2,
        condition: Condition::NoData
    }));
    // the held command resumes at once
    assert_eq!(sent(&mut link, 20.2), ["OMP"]);
}

#[test]
fn parked_and_stopped_modes_hand_control_to_the_frontseat() {
    let mut link = connected_link(LinkConfig::default());
    link.hold(0.1, omp(0xA0, 4));
    assert_eq!(sent(&mut link, 0.1), ["OMP"]);
    link.on_sentence(0.5, &osi(Mode::Park, SafetyError::None));
    assert_eq!(link.conditions(), [Condition::Parked]);
    assert_eq!(link.state(), LinkState::FrontseatInControl);
    assert_eq!(sent(&mut link, 5.0), ["OSD"], "no command while parked");
    link.on_sentence(5.1, &osi(Mode::Stopped, SafetyError::None));
    assert_eq!(link.conditions(), [Condition::Stopped]);
    let events = link.take_events();
    assert!(events.contains(&LinkEvent::ConditionCleared {
        t: 5.1,
        condition: Condition::Parked
    }));
    assert!(events.contains(&LinkEvent::ConditionRaised {
        t: 5.1,
        condition: Condition::Stopped
    }));
    link.on_sentence(5.2, &osi(Mode::ManualOverride, SafetyError::None));
    assert!(link.conditions().is_empty());
    assert_eq!(link.state(), LinkState::Commanding);
    assert_eq!(sent(&mut link, 5.2), ["OMP"]);

    // configurable: commanding while parked (a park-for-backseat mission)
    let mut link = connected_link(LinkConfig {
        mode_accepts_commands: ModePolicy {
            park: true,
            ..ModePolicy::default()
        },
        ..LinkConfig::default()
    });
    link.on_sentence(0.1, &osi(Mode::Park, SafetyError::None));
    assert_eq!(link.state(), LinkState::Listening);
    link.hold(0.2, omp(0xA0, 4));
    assert_eq!(link.state(), LinkState::Commanding);
    assert_eq!(sent(&mut link, 0.2), ["OMP"]);
}

#[test]
fn safety_error_blocks_commands_until_it_clears() {
    let mut link = connected_link(LinkConfig::default());
    link.hold(0.1, oms(45.0));
    assert_eq!(sent(&mut link, 0.1), ["OMS"]);
    link.on_sentence(0.9, &osi(Mode::Normal, SafetyError::Leak));
    assert_eq!(
        link.conditions(),
        [Condition::SafetyError(SafetyError::Leak)]
    );
    assert_eq!(link.state(), LinkState::FrontseatInControl);
    link.on_sentence(1.5, &osi(Mode::Normal, SafetyError::OverPitch));
    let events = link.take_events();
    assert!(events.contains(&LinkEvent::ConditionCleared {
        t: 1.5,
        condition: Condition::SafetyError(SafetyError::Leak)
    }));
    assert!(events.contains(&LinkEvent::ConditionRaised {
        t: 1.5,
        condition: Condition::SafetyError(SafetyError::OverPitch)
    }));
    assert_eq!(sent(&mut link, 4.0), ["OSD"]);
    link.on_sentence(4.1, &osi(Mode::Normal, SafetyError::None));
    assert!(link.conditions().is_empty());
    assert_eq!(sent(&mut link, 4.1), ["OMS"]);
}

#[test]
fn refused_command_is_not_resent_until_a_different_one() {
    let mut link = connected_link(LinkConfig::default());
    let cmd = omp(0xF0, 4);
    link.hold(0.1, cmd);
    assert_eq!(sent(&mut link, 0.1), ["OMP"]);
    // a refusal of another command type is not ours
    link.on_sentence(0.2, &ack(AckType::Oms, false, AckError::BadOms));
    assert!(link.conditions().is_empty());
    link.on_sentence(0.3, &ack(AckType::Omp, false, AckError::BadOmp));
    let refused = Condition::CommandRefused {
        command: AckType::Omp,
        error: AckError::BadOmp,
    };
    assert_eq!(link.conditions(), std::slice::from_ref(&refused));
    assert_eq!(link.state(), LinkState::FrontseatInControl);
    // no resend, however long, and not when the frontseat's state changes (bad values stay bad)
    let mut names = Vec::new();
    for i in 0..60 {
        let t = 0.4 + i as f64 * 0.5;
        link.on_sentence(
            t,
            &osi(
                if i % 2 == 0 { Mode::Normal } else { Mode::Park },
                SafetyError::None,
            ),
        );
        names.extend(sent(&mut link, t));
    }
    assert!(names.iter().all(|n| n == "OSD"), "{names:?}");
    assert!(link.has(&refused));
    link.on_sentence(30.0, &osi(Mode::Normal, SafetyError::None));
    // the same command again is still refused
    link.hold(30.1, cmd);
    assert_eq!(sent(&mut link, 30.1), ["OSD"]);
    assert!(link.has(&refused));
    // a different one clears the refusal and goes out
    link.hold(30.2, omp(0xC0, 4));
    assert!(!link.has(&refused));
    assert_eq!(link.state(), LinkState::Commanding);
    assert_eq!(sent(&mut link, 30.2), ["OMP"]);
    assert!(link.take_events().contains(&LinkEvent::ConditionCleared {
        t: 30.2,
        condition: refused
    }));
}

#[test]
fn refusal_for_a_safety_rule_clears_when_the_frontseat_state_changes() {
    let mut link = connected_link(LinkConfig::default());
    link.on_sentence(0.0, &osi(Mode::Normal, SafetyError::TowFloat));
    link.hold(0.1, omp(0xA0, 4));
    assert!(
        sent(&mut link, 0.1).is_empty(),
        "blocked by the safety error"
    );
    link.on_sentence(0.5, &osi(Mode::Normal, SafetyError::None));
    assert_eq!(sent(&mut link, 0.5), ["OMP"]);
    link.on_sentence(0.6, &ack(AckType::Omp, false, AckError::SafetyRule));
    assert!(link.has(&Condition::CommandRefused {
        command: AckType::Omp,
        error: AckError::SafetyRule
    }));
    // the same state again: still refused
    link.on_sentence(1.0, &osi(Mode::Normal, SafetyError::None));
    assert_eq!(sent(&mut link, 3.0), ["OSD"]);
    // the frontseat changes state: tried once more
    link.on_sentence(3.5, &osi(Mode::Mission, SafetyError::None));
    assert!(link.conditions().is_empty());
    assert_eq!(sent(&mut link, 3.5), ["OMP"]);
}

#[test]
fn release_stops_commanding_and_disconnect_raises_link_down() {
    let mut link = connected_link(LinkConfig::default());
    link.hold(0.1, omp(0xA0, 2));
    assert_eq!(sent(&mut link, 0.1), ["OMP"]);
    link.release(0.5);
    assert_eq!(link.state(), LinkState::Listening);
    assert_eq!(sent(&mut link, 5.0), ["OSD"]);
    link.hold(5.1, omp(0xA0, 2));
    link.on_disconnected(5.1);
    assert_eq!(link.state(), LinkState::Connecting);
    assert_eq!(link.conditions(), [Condition::LinkDown]);
    assert!(sent(&mut link, 9.0).is_empty());
    // reconnect: poll at once, no stale NoData; command with the first $OSI
    link.on_connected(20.0);
    assert_eq!(link.state(), LinkState::Listening);
    assert_eq!(sent(&mut link, 20.0), ["OSD"]);
    assert!(!link.has(&Condition::NoData));
    link.on_sentence(20.1, &osi(Mode::Normal, SafetyError::None));
    assert_eq!(link.state(), LinkState::Commanding);
    assert_eq!(sent(&mut link, 20.1), ["OMP"]);
}

// ---------------------------------------------------------------------------------------------
// The Iver2 as the public drivers read it (issue 12)

fn compass() -> Sentence {
    Sentence::Compass(Compass {
        heading_deg: 90.0,
        pitch_deg: 0.0,
        roll_deg: 0.0,
        temp_c: 20.0,
        depth_ft: 0.0,
    })
}

#[test]
fn acks_and_unknown_talkers_do_not_keep_the_link_alive() {
    let mut link = connected_link(LinkConfig::default());
    link.hold(0.1, omp(0xA0, 4));
    // every $OSD is acknowledged: acks and other talkers keep coming, $C and $OSI do not
    for i in 1..=12 {
        let t = f64::from(i);
        link.on_sentence(t, &ack(AckType::Osd, true, AckError::None));
        link.on_sentence(
            t,
            &Sentence::Raw(RawSentence {
                body: "GPGGA,1".into(),
            }),
        );
        link.poll(t);
        link.take_transmits();
    }
    assert!(link.has(&Condition::NoData), "{:?}", link.conditions());
    assert_eq!(link.state(), LinkState::Error);
    assert!(!sent(&mut link, 12.5).contains(&"OMP".to_string()));
    // a $C alone brings it back
    link.on_sentence(13.0, &compass());
    assert!(!link.has(&Condition::NoData));
}

#[test]
fn nothing_is_commanded_before_the_first_osi() {
    let mut link = FrontseatLink::new(LinkConfig::default());
    link.on_connected(0.0);
    link.hold(0.0, omp(0xA0, 4));
    assert_eq!(sent(&mut link, 0.0), ["OSD"]);
    link.on_sentence(0.2, &compass());
    assert!(link.has(&Condition::NoStatus));
    assert_eq!(sent(&mut link, 0.3), Vec::<String>::new());
    link.on_sentence(0.5, &osi(Mode::Normal, SafetyError::None));
    assert!(!link.has(&Condition::NoStatus));
    assert_eq!(sent(&mut link, 0.5), ["OMP"]);
    // after a reconnect the mode is unknown again
    link.on_disconnected(1.0);
    link.on_connected(2.0);
    assert!(link.has(&Condition::NoStatus));
    assert_eq!(sent(&mut link, 2.0), ["OSD"]);
}

#[test]
fn the_mode_policy_decides_and_an_unknown_mode_stops_commanding() {
    let mut link = connected_link(LinkConfig::default());
    link.hold(0.1, omp(0xA0, 4));
    assert_eq!(sent(&mut link, 0.1), ["OMP"]);
    // matched by the table: "W" a mission, "Mp" and "mP" manual park; all accept by default
    for (t, code) in [(1.0, "W"), (1.5, "Mp"), (2.0, "mP")] {
        link.on_sentence(t, &osi(Mode::from_code(code), SafetyError::None));
        assert_eq!(link.state(), LinkState::Commanding, "{code}");
        assert!(link
            .conditions()
            .iter()
            .all(|c| !matches!(c, Condition::UnknownMode { .. })));
    }
    // an unlisted spelling is a named condition carrying its raw text, not a silent stop
    link.on_sentence(3.0, &osi(Mode::from_code("W1"), SafetyError::None));
    let raw = "W1".to_string();
    assert!(link.has(&Condition::UnknownMode { raw }));
    assert_eq!(link.state(), LinkState::FrontseatInControl);
    assert_eq!(
        sent(&mut link, 5.0),
        ["OSD"],
        "no command in an unknown mode"
    );
    // a policy that refuses mission mode
    let mut link = connected_link(LinkConfig {
        mode_accepts_commands: ModePolicy {
            mission: false,
            ..ModePolicy::default()
        },
        ..LinkConfig::default()
    });
    link.on_sentence(0.1, &osi(Mode::Mission, SafetyError::None));
    link.hold(0.2, omp(0xA0, 4));
    assert_eq!(link.state(), LinkState::FrontseatInControl);
    assert_eq!(sent(&mut link, 0.2), Vec::<String>::new());
}

#[test]
fn opi_state_f_is_a_battery_fault_condition() {
    let mut link = connected_link(LinkConfig::default());
    let opi = |state: &str| {
        Sentence::parse(&frame(&format!(
            "OPI,50.0,300.0,40.0,26.00,-1.50,120,{state},0"
        )))
        .unwrap()
    };
    link.on_sentence(0.5, &opi("F"));
    assert!(link.has(&Condition::BatteryFault));
    link.on_sentence(1.5, &opi("D"));
    assert!(!link.has(&Condition::BatteryFault));
}

#[test]
fn opi_leak_1_is_a_leak_condition_that_does_not_stop_commanding_by_itself() {
    let mut link = connected_link(LinkConfig::default());
    let opi = |leak: u8| {
        Sentence::parse(&frame(&format!(
            "OPI,50.0,300.0,40.0,26.00,-1.50,120,D,{leak}"
        )))
        .unwrap()
    };
    link.on_sentence(0.1, &osi(Mode::Normal, SafetyError::None));
    link.hold(0.2, omp(0xA0, 4));
    link.on_sentence(0.5, &opi(1));
    assert!(link.has(&Condition::Leak));
    assert!(link.may_command(), "the executive's policy decides");
    link.on_sentence(1.5, &opi(0));
    assert!(!link.has(&Condition::Leak));
}

#[test]
fn the_default_poll_asks_for_power() {
    let osd = LinkConfig::default().osd_fields;
    assert!(osd.iter().any(|f| f == "P"), "{osd:?}");
}

#[test]
fn a_course_goes_out_in_the_versions_depth_unit_and_heading_reference() {
    let course = HelmCommand::Course(Course {
        heading_magnetic_deg: 100.0,
        depth_m: 3.048,
        max_pitch_deg: 10.0,
        speed_kn: 2.0,
        timeout_s: 5,
    });
    let line = |config: LinkConfig| {
        let mut link = connected_link(config);
        link.hold(0.1, course);
        link.poll(0.1);
        link.take_transmits()
            .iter()
            .find(|s| s.name() == "OMS")
            .map(|s| s.to_line())
    };
    // default: Remote Helm 5 (metres), magnetic
    assert_eq!(
        line(LinkConfig::default()).unwrap(),
        frame("OMS,100.0,3.0,10.0,2.0,5")
    );
    let v4 = LinkConfig {
        remote_helm_version_major: 4,
        ..LinkConfig::default()
    };
    assert_eq!(line(v4).unwrap(), frame("OMS,100.0,10.0,10.0,2.0,5"));
    // true heading: magnetic + declination of the $OSI (-15 east-positive)
    let true_ref = LinkConfig {
        oms_heading_reference: HeadingReference::True,
        ..LinkConfig::default()
    };
    assert_eq!(line(true_ref).unwrap(), frame("OMS,85.0,3.0,10.0,2.0,5"));
}

fn start() -> OmStart {
    OmStart {
        ignore_gps: false,
        ignore_sounder: true,
        ignore_pressure_cal: false,
        mission_type: MissionType::Normal,
        mission: "backseat.mis".into(),
        srp: None,
    }
}

/// The mission-control events since the last call.
fn mission_events(link: &mut FrontseatLink) -> Vec<MissionEvent> {
    link.take_events()
        .into_iter()
        .filter_map(|e| match e {
            LinkEvent::Mission { event, .. } => Some(event),
            _ => None,
        })
        .collect()
}

/// How many `$OMSTART` a poll at `t` sends.
fn omstarts(link: &mut FrontseatLink, t: f64) -> usize {
    sent(link, t).iter().filter(|s| *s == "OMSTART").count()
}

#[test]
fn omstart_is_sent_once_and_an_ok_ack_ends_it() {
    let mut link = connected_link(LinkConfig::default());
    link.start_mission(0.1, start());
    assert_eq!(sent(&mut link, 0.1), ["OMSTART"]);
    assert_eq!(link.mission_pending(), Some(AckType::OmStart));
    link.on_sentence(0.5, &ack(AckType::OmStart, true, AckError::None));
    assert_eq!(link.mission_pending(), None);
    let events = mission_events(&mut link);
    assert_eq!(
        events.last(),
        Some(&MissionEvent::Acknowledged {
            command: AckType::OmStart
        })
    );
    for t in [3.2, 6.4, 10.0] {
        assert_eq!(omstarts(&mut link, t), 0, "at {t}");
    }
}

/// The `$ACK` is lost and the vehicle's `$OSI` shows its mission running (`N`, or `P` as PeRL
/// reads it): the start is done, and no second `$OMSTART` can restart the mission.
#[test]
fn omstart_whose_ack_was_lost_is_taken_as_done_when_osi_shows_a_mission_running() {
    for mode in [Mode::Normal, Mode::Park] {
        let mut link = connected_link(LinkConfig::default());
        link.start_mission(0.1, start());
        assert_eq!(omstarts(&mut link, 0.1), 1);
        link.on_sentence(1.0, &osi(Mode::Stopped, SafetyError::None));
        link.on_sentence(2.0, &osi(mode.clone(), SafetyError::None));
        assert_eq!(omstarts(&mut link, 3.0), 0, "before the timeout");
        mission_events(&mut link);
        assert_eq!(omstarts(&mut link, 3.2), 0, "{mode:?}: resent");
        let events = mission_events(&mut link);
        let running = MissionEvent::Running {
            command: AckType::OmStart,
            mode: mode.code().to_string(),
        };
        assert_eq!(events, std::slice::from_ref(&running), "{mode:?}");
        assert!(
            running
                .to_string()
                .contains("taken as done without its $ACK"),
            "{running}"
        );
        assert_eq!(link.mission_pending(), None);
        assert_eq!(omstarts(&mut link, 20.0), 0);
    }
}

/// No `$ACK` and `$OSI` shows no mission (`S`): sent again, each retry an event naming the mode
/// and the attempt, at most `omstart_attempts` timeouts in all, then `Failed`.
#[test]
fn omstart_is_resent_only_while_osi_shows_no_mission_and_then_fails() {
    let mut link = connected_link(LinkConfig::default());
    link.start_mission(0.1, start());
    assert_eq!(omstarts(&mut link, 0.1), 1);
    let mut total = 1;
    let mut events = Vec::new();
    let mut t = 0.1;
    while t < 30.0 {
        t += 0.5;
        link.on_sentence(t, &osi(Mode::Stopped, SafetyError::None));
        total += omstarts(&mut link, t);
        events.extend(mission_events(&mut link));
    }
    assert_eq!(total, 3, "{events:?}");
    let not_started: Vec<(u32, u32)> = events
        .iter()
        .filter_map(|e| match e {
            MissionEvent::NotStarted {
                mode, attempt, max, ..
            } if mode == "S" => Some((*attempt, *max)),
            _ => None,
        })
        .collect();
    assert_eq!(not_started, [(2, 3), (3, 3)], "{events:?}");
    assert_eq!(
        events.last(),
        Some(&MissionEvent::Failed {
            command: AckType::OmStart,
            attempts: 3
        })
    );
    let failed_at = 0.1 + 3.0 * 3.0;
    assert!(t > failed_at && link.mission_pending().is_none());
    let said = events
        .iter()
        .find(|e| matches!(e, MissionEvent::NotStarted { .. }))
        .map(|e| e.to_string());
    assert_eq!(
        said.as_deref(),
        Some(
            "$OMSTART not acknowledged and $OSI mode S shows no mission running: sending again \
             (attempt 2 of 3)"
        )
    );
}

/// No `$OSI` since the send (or a mode that does not say): not resent, waited for; an `$OSI`
/// that then shows the mission running ends it. A refusal is not resent at once either, and a
/// reconnect does not resend a start that may have taken.
#[test]
fn omstart_without_an_osi_or_refused_or_across_a_reconnect_is_never_resent_blindly() {
    let mut link = connected_link(LinkConfig::default());
    link.start_mission(0.1, start());
    assert_eq!(omstarts(&mut link, 0.1), 1);
    mission_events(&mut link);
    assert_eq!(omstarts(&mut link, 3.2), 0);
    let events = mission_events(&mut link);
    assert_eq!(
        events,
        [MissionEvent::Unconfirmed {
            command: AckType::OmStart,
            mode: None,
            wait_s: 3.0
        }]
    );
    assert!(events[0].to_string().contains("no $OSI since it was sent"));
    link.on_sentence(4.0, &osi(Mode::ManualOverride, SafetyError::None));
    assert_eq!(omstarts(&mut link, 6.3), 0, "manual override says nothing");
    link.on_sentence(7.0, &osi(Mode::Normal, SafetyError::None));
    assert_eq!(omstarts(&mut link, 9.4), 0);
    assert!(mission_events(&mut link).contains(&MissionEvent::Running {
        command: AckType::OmStart,
        mode: "N".into()
    }));

    // refused: waits out its timeout, then the mode decides
    let mut link = connected_link(LinkConfig::default());
    link.start_mission(0.1, start());
    assert_eq!(omstarts(&mut link, 0.1), 1);
    link.on_sentence(0.3, &ack(AckType::OmStart, false, AckError::Other(45)));
    assert_eq!(
        omstarts(&mut link, 0.3),
        0,
        "an error ack is not resent at once"
    );
    link.on_sentence(1.0, &osi(Mode::Stopped, SafetyError::None));
    // a reconnect in between: the start may have taken, so no resend on connect
    link.on_disconnected(1.5);
    link.on_connected(2.0);
    assert_eq!(omstarts(&mut link, 2.0), 0, "resent on reconnect");
    link.on_sentence(2.5, &osi(Mode::Stopped, SafetyError::None));
    assert_eq!(
        omstarts(&mut link, 3.2),
        1,
        "S after the timeout: sent again"
    );
}

#[test]
fn omstop_is_sent_until_acknowledged_and_releases_the_helm() {
    let mut link = connected_link(LinkConfig::default());
    link.hold(0.1, omp(0xA0, 4));
    assert_eq!(sent(&mut link, 0.1), ["OMP"]);
    link.stop_mission(0.5);
    assert_eq!(link.held(), None);
    assert_eq!(sent(&mut link, 0.5), ["OMSTOP"]);
    // resent every 2 s, across a reconnect, through error acks; nothing replaces it
    link.on_sentence(1.0, &ack(AckType::OmStop, false, AckError::Other(1)));
    link.jump_to_waypoint(1.1, 3);
    assert_eq!(link.mission_pending(), Some(AckType::OmStop));
    link.on_disconnected(1.5);
    link.on_connected(1.8);
    let out = sent(&mut link, 1.8);
    assert!(out.contains(&"OMSTOP".to_string()), "{out:?}");
    assert!(!sent(&mut link, 3.0).contains(&"OMSTOP".to_string()));
    assert!(sent(&mut link, 3.9).contains(&"OMSTOP".to_string()));
    link.on_sentence(4.0, &ack(AckType::OmStop, true, AckError::None));
    assert_eq!(link.mission_pending(), None);
    assert!(!sent(&mut link, 8.0).contains(&"OMSTOP".to_string()));
    // $OJW goes out once
    link.jump_to_waypoint(9.0, 3);
    assert!(sent(&mut link, 9.0).contains(&"OJW".to_string()));
    assert!(!sent(&mut link, 9.5).contains(&"OJW".to_string()));
}

/// `$OMSTOP` unanswered is sent `omstop_attempts` times, `omstop_resend_s` apart, then `Failed`
/// with the count, and nothing more goes out.
#[test]
fn omstop_gives_up_after_its_attempts() {
    let config = LinkConfig {
        omstop_resend_s: 1.0,
        omstop_attempts: 4,
        ..LinkConfig::default()
    };
    let mut link = connected_link(config);
    link.stop_mission(0.5);
    let mut times = Vec::new();
    let mut events = Vec::new();
    for k in 0..200 {
        let t = 0.5 + 0.05 * f64::from(k);
        if sent(&mut link, t).contains(&"OMSTOP".to_string()) {
            times.push(t);
        }
        events.extend(mission_events(&mut link));
    }
    assert_eq!(times.len(), 4, "{times:?}");
    assert!((times[3] - times[0] - 3.0).abs() < 0.06, "{times:?}");
    assert_eq!(
        events.last(),
        Some(&MissionEvent::Failed {
            command: AckType::OmStop,
            attempts: 4
        })
    );
    assert_eq!(link.mission_pending(), None);
}

#[test]
fn conditions_acks_and_mission_events_read_as_words() {
    let refused = Condition::CommandRefused {
        command: AckType::Omp,
        error: AckError::BadOmp,
    };
    assert_eq!(refused.to_string(), "$OMP refused: bad $OMP values (21)");
    assert_eq!(
        Condition::NoData.to_string(),
        "no data ($C or $OSI) for too long"
    );
    assert_eq!(
        Condition::SafetyError(SafetyError::Leak).to_string(),
        "safety error Sle"
    );
    let ack = Ack {
        command: AckType::OmStart,
        status: AckStatus::Error,
        error: AckError::SafetyRule,
        extra: Vec::new(),
    };
    assert_eq!(
        ack.to_string(),
        "$ACK for $OMSTART: refused, a safety rule forbids it (26)"
    );
    let failed = MissionEvent::Failed {
        command: AckType::OmStop,
        attempts: 5,
    };
    assert_eq!(
        failed.to_string(),
        "$OMSTOP given up: no ok answer after 5 attempt(s)"
    );
    assert_eq!(
        MissionEvent::Sent {
            command: AckType::Other(99),
            attempt: 1
        }
        .to_string(),
        "command type 99 sent (attempt 1)"
    );
}

/// What `circum preflight` listens with: a link never given a command or a mission request
/// sends `$OSD` alone, whatever the frontseat says, through silence and a reconnect.
#[test]
fn a_link_never_given_a_command_sends_only_osd() {
    let mut link = connected_link(LinkConfig::default());
    let said = [
        osi(Mode::Stopped, SafetyError::None),
        compass(),
        ack(AckType::OmStart, false, AckError::None),
        osi(Mode::Normal, SafetyError::Leak),
    ];
    let mut names = Vec::new();
    for (i, s) in said.iter().enumerate() {
        let t = 1.0 + i as f64;
        link.on_sentence(t, s);
        names.extend(sent(&mut link, t));
    }
    names.extend(sent(&mut link, 30.0));
    assert!(link.has(&Condition::NoData), "{:?}", link.conditions());
    link.on_disconnected(31.0);
    link.on_connected(32.0);
    names.extend(sent(&mut link, 32.0));
    assert_eq!(names, ["OSD"; 6], "{names:?}");
}
