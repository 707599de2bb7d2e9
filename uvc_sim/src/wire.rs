//! The UVC emulation's replies as sentences (the codec's types and writer). What the simulator
//! receives it reads with its own parser, `inbound`, not the codec.

use drivers::sentence::{Ack, BatteryState, Compass, Gprmc, Mode, Opi, Osi, SafetyError, Sentence};

use super::uvc::{Reply, UvcMode};

fn mode_of(mode: UvcMode) -> Mode {
    match mode {
        UvcMode::Park => Mode::Park,
        UvcMode::Normal => Mode::Normal,
        UvcMode::Stopped => Mode::Stopped,
        UvcMode::ManualOverride => Mode::ManualOverride,
        UvcMode::Servo => Mode::Servo,
    }
}

// The simulation's nominal UTC is the receiver's too: one conversion, in `acoustic`.
use super::acoustic::sim_utc as nmea_time;

/// The sentence a reply goes out as.
pub fn sentence_of(reply: &Reply) -> Sentence {
    match reply {
        Reply::Compass(c) => Sentence::Compass(Compass {
            heading_deg: c.heading_deg,
            pitch_deg: c.pitch_deg,
            roll_deg: c.roll_deg,
            temp_c: c.temp_c,
            depth_ft: c.depth_ft,
        }),
        Reply::Gps(g) => {
            let (time, date) = nmea_time(g.t);
            let some = |x: f64| if g.valid { Some(x) } else { None };
            Sentence::Gprmc(Gprmc {
                time: Some(time),
                valid: g.valid,
                lat_deg: some(g.lat_deg),
                lon_deg: some(g.lon_deg),
                speed_kn: some(g.speed_kn),
                course_deg: some(g.course_deg),
                date: Some(date),
                magnetic_variation_deg: None,
                extra: Vec::new(),
            })
        }
        Reply::State(s) => Sentence::Osi(Osi {
            actuators: Some(s.actuators),
            mode: mode_of(s.mode),
            next_waypoint: Some(
                s.next_waypoint
                    .clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32,
            ),
            lat_deg: Some(s.lat_deg),
            lon_deg: Some(s.lon_deg),
            speed_kn: Some(s.speed_kn),
            distance_to_next_m: Some(s.distance_to_next_m),
            error: match &s.error {
                None => SafetyError::None,
                Some(code) => SafetyError::from_code(code),
            },
            altimeter_ft: Some(s.altimeter_ft),
            park_time_s: Some(s.park_time_s),
            declination_deg: Some(s.declination_deg),
            // Fields 12-17: mission name, remaining mission time, true heading and depth (where
            // Goby reads them), SRP (Remote Helm 4 only: empty), and (simulator only, a field
            // no real driver reads) the simulation clock in seconds, so scripted backseats can
            // time what they see.
            extra: vec![
                "backseat".to_string(),
                format!("{:.0}", s.remaining_mission_s),
                format!("{:.1}", s.true_heading_deg),
                format!("{:.1}", s.depth_ft),
                String::new(),
                format!("{:.3}", s.sim_time_s),
            ],
            unreadable: Vec::new(),
        }),
        Reply::Power(p) => Sentence::Opi(Opi {
            battery_percent: p.percent,
            energy_wh: p.wh_remaining,
            power_w: p.watts,
            voltage_v: p.volts,
            current_a: -p.amps,
            minutes: p.minutes_to_empty,
            state: match p.state {
                'C' => BatteryState::Charging,
                'F' => BatteryState::Fault,
                _ => BatteryState::Discharging,
            },
            leak: p.leak,
            extra: Vec::new(),
        }),
        Reply::Ack(a) => Sentence::Ack(Ack {
            command: a.ack_type,
            status: a.status,
            error: a.error,
            extra: Vec::new(),
        }),
    }
}

/// The lines (`$...*hh\r\n`) of a batch of replies.
pub fn lines_of(replies: &[Reply]) -> Vec<String> {
    replies.iter().map(|r| sentence_of(r).to_line()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::uvc::StateReply;
    use crate::Actuators;

    #[test]
    fn nmea_time_of_a_simulation_time() {
        let (time, date) = nmea_time(3_723.456);
        assert_eq!((time.hour, time.minute), (1, 2));
        assert!((time.second - 3.45).abs() < 1e-9);
        assert_eq!((date.day, date.month, date.year), (1, 1, 26));
        assert_eq!(nmea_time(86_400.0 * 2.0 + 1.0).1.day, 3);
    }

    #[test]
    fn state_reply_goes_out_as_an_osi_the_codec_reads_back() {
        let reply = Reply::State(StateReply {
            actuators: Actuators::with_motor_and_fin(189, 148),
            mode: UvcMode::Servo,
            next_waypoint: 0,
            lat_deg: 40.3377972,
            lon_deg: -74.6335917,
            speed_kn: 2.43,
            distance_to_next_m: 0.0,
            error: Some("Sle".to_string()),
            altimeter_ft: 0.0,
            park_time_s: 0.0,
            declination_deg: -12.5,
            remaining_mission_s: 1799.6,
            true_heading_deg: 77.5,
            depth_ft: 0.0,
            sim_time_s: 12.25,
        });
        let line = sentence_of(&reply).to_line();
        assert!(
            line.starts_with("$OSI,94948080BD,A,0,40.3377972,-74.6335917,2.43,"),
            "{line}"
        );
        match Sentence::parse(&line).unwrap() {
            Sentence::Osi(osi) => {
                assert_eq!(osi.mode, Mode::Servo);
                assert_eq!(osi.error, SafetyError::Leak);
                assert_eq!(osi.declination_deg, Some(-12.5));
                assert_eq!(osi.true_heading_deg(), Some(77.5));
                assert_eq!(osi.depth_ft(), Some(0.0));
                assert_eq!(osi.extra[Osi::SIM_CLOCK_EXTRA], "12.250");
                assert_eq!(osi.extra[1], "1800", "field 13: remaining mission time");
            }
            other => panic!("{other:?}"),
        }
    }
}
