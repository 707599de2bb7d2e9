//! The sans-IO frontseat link state machine, driven with scripted time.

use drivers::frontseat::{Condition, FrontseatLink, HelmCommand, LinkConfig, LinkEvent, LinkState};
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
        depth_ft: 0.0,
        max_pitch_deg: 10.0,
        speed_kn: 2.5,
        timeout_s: 5,
    })
}

fn osi(mode: Mode, error: SafetyError) -> Sentence {
    Sentence::Osi(Osi {
        actuators: Actuators::NEUTRAL,
        mode,
        next_waypoint: 0,
        lat_deg: 43.0,
        lon_deg: -70.0,
        speed_kn: 0.0,
        distance_to_next_m: 0.0,
        error,
        altimeter_ft: 0.0,
        park_time_s: 0.0,
        declination_deg: Some(-15.0),
        extra: vec![],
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
        Some("$OSD,C,G,Y,S,D*3E\r\n".to_string())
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
        command_while_parked: true,
        ..LinkConfig::default()
    });
    link.on_sentence(0.1, &osi(Mode::Park, SafetyError::None));
    assert_eq!(link.state(), LinkState::FrontseatInControl);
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
    // reconnect: poll and command at once, no stale NoData
    link.on_connected(20.0);
    assert_eq!(link.state(), LinkState::Commanding);
    assert_eq!(sent(&mut link, 20.0), ["OSD", "OMP"]);
    assert!(!link.has(&Condition::NoData));
}
