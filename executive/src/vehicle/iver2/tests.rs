//! The Iver2 behind the seam: what its sentences and link events are as observations.

use super::*;
use drivers::sentence::Compass;

fn iver2(modes: ModePolicy) -> Iver2 {
    let exec: ExecutiveConfig = toml::from_str("").expect("all keys have defaults");
    Iver2::with_modes(&exec, modes)
}

#[test]
fn nmea_time_and_date_are_unix_seconds() {
    let t = NmeaTime {
        hour: 12,
        minute: 30,
        second: 15.25,
    };
    let d = NmeaDate {
        day: 15,
        month: 12,
        year: 26,
    };
    // 2026-12-15T12:30:15.25Z
    assert_eq!(nmea_unix_s(&t, &d), Some(1_797_337_815.25));
    let bad = NmeaDate { month: 13, ..d };
    assert_eq!(nmea_unix_s(&t, &bad), None);
}

#[test]
fn a_command_is_an_omp_or_oms_line_out_and_nothing_else() {
    use drivers::sentence::{Actuators, OmStop, Omp, Oms};
    let line = |direction, s: Sentence| FrontseatEvent::Line {
        t: 4.5,
        direction,
        line: s.to_line().trim_end().to_string(),
    };
    let omp = Sentence::Omp(Omp::from_actuators(Actuators::NEUTRAL, 4));
    let oms = Sentence::Oms(Oms {
        heading_deg: 90.0,
        depth: 0.0,
        max_pitch_deg: 0.0,
        speed_kn: 2.0,
        timeout_s: 4,
    });
    let written = |kind| Some(CommandWritten { t: 4.5, kind });
    assert_eq!(
        Iver2::command_written(&line(Direction::Out, omp.clone())),
        written(CommandKind::Omp)
    );
    assert_eq!(
        Iver2::command_written(&line(Direction::Out, oms)),
        written(CommandKind::Oms)
    );
    // An answer with the same name read back, and mission control whose name starts
    // as `$OMS` does (the old prefix match took `$OMSTOP` for a command).
    assert_eq!(Iver2::command_written(&line(Direction::In, omp)), None);
    let stop = line(Direction::Out, Sentence::OmStop(OmStop { code: 0 }));
    assert_eq!(Iver2::command_written(&stop), None);
    let garbled = FrontseatEvent::Line {
        t: 4.5,
        direction: Direction::Out,
        line: "$OMP,garbled".into(),
    };
    assert_eq!(Iver2::command_written(&garbled), None);
}

#[test]
fn the_link_is_up_on_a_sentence_not_on_connect() {
    let mut v = iver2(ModePolicy::default());
    let connected = FrontseatEvent::Connected {
        t: 0.0,
        target: "tcp".into(),
    };
    let seen = v.observe(0.0, &connected).observations;
    assert_eq!(seen, vec![Observation::DataFresh(true)]);
    let compass = FrontseatEvent::Compass {
        t: 0.5,
        compass: Compass {
            heading_deg: 90.0,
            pitch_deg: 0.0,
            roll_deg: 0.0,
            temp_c: 10.0,
            depth_ft: 0.0,
        },
    };
    let seen = v.observe(0.5, &compass).observations;
    assert_eq!(seen[0], Observation::LinkUp);
}

#[test]
fn the_mode_is_judged_by_the_links_setting() {
    let osi = |mode: &str| {
        let body = format!("OSI,8080808F80,{mode},0,40.0,-74.0,1.0,0.0,N,0.0,P0.0,0.00,m,0,1.0");
        let Ok(Sentence::Osi(osi)) = Sentence::parse_body(&body) else {
            panic!("{body} does not parse");
        };
        FrontseatEvent::Osi { t: 1.0, osi }
    };
    let park = ModePolicy {
        park: true,
        ..ModePolicy::default()
    };
    for (policy, mode, accepts) in [
        (ModePolicy::default(), "P", false),
        (park, "P", true),
        (ModePolicy::default(), "N", true),
        (park, "S", false),
        (park, "Q", false),
    ] {
        let seen = iver2(policy).observe(1.0, &osi(mode)).observations;
        let judged = seen.iter().find_map(|o| match o {
            Observation::Mode {
                accepts_commands, ..
            } => Some(*accepts_commands),
            _ => None,
        });
        assert_eq!(judged, Some(accepts), "{mode} {policy:?}");
    }
}

/// The start's and the stop's mission events are their progress; a start is confirmed by its
/// `$ACK` or by an `$OSI` showing it running, and `$OJW` is neither.
#[test]
fn the_requests_progress_is_read_from_the_links_mission_events() {
    use MissionRequest::{Start, Stop};
    let cases = [
        (
            MissionEvent::Sent {
                command: AckType::OmStop,
                attempt: 2,
            },
            Some((Stop, RequestProgress::Sent { attempt: 2 })),
        ),
        (
            MissionEvent::Acknowledged {
                command: AckType::OmStop,
            },
            Some((Stop, RequestProgress::Confirmed)),
        ),
        (
            MissionEvent::Failed {
                command: AckType::OmStart,
                attempts: 2,
            },
            Some((Start, RequestProgress::Failed { attempts: 2 })),
        ),
        (
            MissionEvent::Running {
                command: AckType::OmStart,
                mode: "M".into(),
            },
            Some((Start, RequestProgress::Confirmed)),
        ),
        (
            MissionEvent::Sent {
                command: AckType::Ojw,
                attempt: 1,
            },
            None,
        ),
    ];
    for (event, progress) in cases {
        assert_eq!(request_progress(&event), progress, "{event:?}");
    }
}

#[test]
fn a_repeated_rmc_is_the_same_fix_a_new_time_is_not() {
    let at = |second| RmcKey {
        lat_deg: 40.0,
        lon_deg: -74.0,
        time: Some(NmeaTime {
            hour: 1,
            minute: 2,
            second,
        }),
    };
    assert!(at(3.0).same(&at(3.0)));
    assert!(!at(3.0).same(&at(3.5)));
    assert!(!at(3.0).same(&RmcKey {
        time: None,
        ..at(3.0)
    }));
}
