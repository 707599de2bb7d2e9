//! Is the clock locked to a time source, and how far off: parsing `chronyc -c tracking` and
//! `timedatectl show -p NTPSynchronized --value` (pure: the output comes in as text), and the
//! verdict on what they say. The vehicles stamp their fleet reports, the target feed and their
//! logs in UTC, so an unlocked clock makes peers refuse each other's reports.
//!
//! `chronyc -c tracking` prints one CSV line of 14 fields (chrony 4.x; the same order as the
//! text report): 0 reference id (hex), 1 reference name or address, 2 stratum, 3 reference time
//! (Unix s), 4 system time offset (s; negative: the system clock is fast of NTP time, as the text
//! report words it), 5 last offset, 6 RMS offset, 7 frequency (ppm), 8 residual frequency,
//! 9 skew, 10 root delay (s), 11 root dispersion (s), 12 update interval (s), 13 leap status
//! (`Normal`, `Insert second`, `Delete second` or `Not synchronised`).

use crate::{Check, Verdict};

/// What `chronyc -c tracking` says, the fields the verdict needs.
#[derive(Debug, Clone, PartialEq)]
pub struct Tracking {
    pub reference_id: String,
    pub reference_name: String,
    pub stratum: u32,
    /// System time minus NTP time would be `-offset_s`; chrony's sign (negative: fast).
    pub offset_s: f64,
    pub root_delay_s: f64,
    pub root_dispersion_s: f64,
    pub leap: String,
}

/// A line `chronyc -c tracking` could not have printed; names the field.
#[derive(Debug, Clone, PartialEq)]
pub enum TrackingError {
    FieldCount {
        count: usize,
        line: String,
    },
    BadNumber {
        index: usize,
        name: &'static str,
        text: String,
    },
}

impl std::fmt::Display for TrackingError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TrackingError::FieldCount { count, line } => write!(
                f,
                "chronyc -c tracking printed {count} CSV fields, expected 14: {line:?}"
            ),
            TrackingError::BadNumber { index, name, text } => write!(
                f,
                "chronyc -c tracking field {index} ({name}) = {text:?} is not a number"
            ),
        }
    }
}

/// Parses the first line of `chronyc -c tracking`'s output.
pub fn parse_tracking(output: &str) -> Result<Tracking, TrackingError> {
    let line = output.lines().next().unwrap_or("").trim();
    let fields: Vec<&str> = line.split(',').collect();
    if fields.len() != 14 {
        return Err(TrackingError::FieldCount {
            count: fields.len(),
            line: line.to_string(),
        });
    }
    let number = |index: usize, name: &'static str| -> Result<f64, TrackingError> {
        fields[index]
            .trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| TrackingError::BadNumber {
                index,
                name,
                text: fields[index].to_string(),
            })
    };
    let stratum = fields[2]
        .trim()
        .parse::<u32>()
        .map_err(|_| TrackingError::BadNumber {
            index: 2,
            name: "stratum",
            text: fields[2].to_string(),
        })?;
    Ok(Tracking {
        reference_id: fields[0].trim().to_string(),
        reference_name: fields[1].trim().to_string(),
        stratum,
        offset_s: number(4, "system time")?,
        root_delay_s: number(10, "root delay")?,
        root_dispersion_s: number(11, "root dispersion")?,
        leap: fields[13].trim().to_string(),
    })
}

/// Parses `timedatectl show -p NTPSynchronized --value`: `yes` or `no`.
pub fn parse_ntp_synchronized(output: &str) -> Option<bool> {
    match output.trim() {
        "yes" => Some(true),
        "no" => Some(false),
        _ => None,
    }
}

/// How far off the clock may be, and whether an unlocked clock stops the launch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClockPolicy {
    /// Largest |offset| + root dispersion + root delay / 2 accepted (s).
    pub max_error_s: f64,
    /// The mission exchanges UTC-stamped datagrams (a fleet link or a target feed): an
    /// unlocked or far-off clock is NO-GO; alone, it is a WARN (only the logs' times suffer).
    pub utc_links: bool,
}

/// What each clock source answered: its output, or why it gave none.
#[derive(Debug, Clone, PartialEq)]
pub enum Probe {
    Output(String),
    Failed(String),
}

/// The verdict from chronyc's answer, else timedatectl's.
pub fn clock_check(chronyc: &Probe, timedatectl: &Probe, policy: ClockPolicy) -> Check {
    let name = "clock";
    let bad = if policy.utc_links {
        Verdict::NoGo
    } else {
        Verdict::Warn
    };
    let why_bad = if policy.utc_links {
        "the fleet link and the target feed are stamped in UTC"
    } else {
        "the logs' times will not line up with other instruments"
    };
    let chrony_failure = match chronyc {
        Probe::Output(text) => match parse_tracking(text) {
            Ok(t) => return tracking_check(&t, policy, bad, why_bad),
            Err(e) => e.to_string(),
        },
        Probe::Failed(why) => why.clone(),
    };
    match timedatectl {
        Probe::Output(text) => match parse_ntp_synchronized(text) {
            Some(true) => Check::new(
                name,
                Verdict::Go,
                format!(
                    "timedatectl: NTPSynchronized=yes (offset not reported; chronyc: {chrony_failure})"
                ),
            ),
            Some(false) => Check::new(
                name,
                bad,
                format!(
                    "timedatectl: NTPSynchronized=no: the clock is not locked and {why_bad} (chronyc: {chrony_failure})"
                ),
            ),
            None => Check::new(
                name,
                Verdict::Warn,
                format!(
                    "cannot tell: timedatectl printed {:?}, not yes or no; chronyc: {chrony_failure}",
                    text.trim()
                ),
            ),
        },
        Probe::Failed(why) => Check::new(
            name,
            Verdict::Warn,
            format!("cannot tell: chronyc: {chrony_failure}; timedatectl: {why}"),
        ),
    }
}

fn tracking_check(t: &Tracking, policy: ClockPolicy, bad: Verdict, why_bad: &str) -> Check {
    let source = if t.reference_name.is_empty() {
        t.reference_id.clone()
    } else {
        format!("{} ({})", t.reference_id, t.reference_name)
    };
    // chrony's own bound on the error: the offset plus what the path to the source may add.
    let error_s = t.offset_s.abs() + t.root_dispersion_s + t.root_delay_s / 2.0;
    let numbers = format!(
        "chrony: reference {source}, stratum {}, leap {:?}, offset {:+.6} s, error bound {:.6} s (limit {} s)",
        t.stratum, t.leap, t.offset_s, error_s, policy.max_error_s
    );
    let unlocked = t.leap == "Not synchronised" || t.stratum == 0 || t.reference_id == "00000000";
    // 127.127.1.1 (7F7F0101) is chrony's `local` mode: the clock serves itself, no source.
    let local = t.reference_id == "7F7F0101";
    if unlocked {
        Check::new(
            "clock",
            bad,
            format!("not synchronised: {numbers}; {why_bad}"),
        )
    } else if local {
        Check::new(
            "clock",
            bad,
            format!("locked to its own local clock, no source: {numbers}; {why_bad}"),
        )
    } else if error_s > policy.max_error_s {
        Check::new("clock", bad, format!("too far off: {numbers}; {why_bad}"))
    } else {
        Check::new("clock", Verdict::Go, format!("locked: {numbers}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Captured from chrony 4.3 (`chronyc -c tracking`) with `chronyd -x` running and no source
    /// configured: what a backseat computer prints before chrony has heard from anything.
    const UNSYNCHRONISED: &str = "00000000,,0,0.000000000,0.000000000,0.000000000,0.000000000,0.000,0.000,0.000,1.000000000,1.000000000,0.0,Not synchronised\n";

    /// Captured from chrony 4.3 locked to a second chronyd serving on 127.0.0.1; the text report
    /// said "System time : 0.000001293 seconds fast of NTP time" for the -0.000001293 here.
    const LOCKED_NTP: &str = "7F000001,127.0.0.1,9,1797356089.331245191,-0.000001293,-0.000000520,0.000001686,0.013,0.000,0.075,0.000005123,0.000002400,1.0,Normal\n";

    /// Written in the format above for a GPS refclock with PPS (reference id "PPS\0" as hex,
    /// stratum 1, 16 s updates) 0.4 ms slow: a vehicle locked at the dock.
    const LOCKED_PPS: &str = "50505300,PPS,1,1797356100.000000000,0.000412000,0.000398000,0.000450000,-3.210,0.001,0.020,0.000000001,0.000021000,16.0,Normal\n";

    /// Written in the format above: locked, but 0.8 s off after a step was refused.
    const FAR_OFF: &str = "C0A80001,192.168.0.1,2,1797356100.000000000,-0.812000000,-0.790000000,0.400000000,12.000,0.100,1.000,0.020000000,0.010000000,64.0,Normal\n";

    /// Written in the format above: chrony's `local stratum 10` mode with no other source.
    const LOCAL_ONLY: &str = "7F7F0101,,10,1797356100.000000000,0.000000000,0.000000000,0.000000000,0.000,0.000,0.000,0.000000000,0.000000000,0.0,Normal\n";

    const FLEET: ClockPolicy = ClockPolicy {
        max_error_s: 0.25,
        utc_links: true,
    };
    const ALONE: ClockPolicy = ClockPolicy {
        max_error_s: 0.25,
        utc_links: false,
    };

    fn none() -> Probe {
        Probe::Failed("not found".into())
    }

    #[test]
    fn parses_the_captured_lines() {
        let t = parse_tracking(LOCKED_NTP).unwrap();
        assert_eq!(t.reference_id, "7F000001");
        assert_eq!(t.reference_name, "127.0.0.1");
        assert_eq!(t.stratum, 9);
        assert_eq!(t.offset_s, -0.000001293);
        assert_eq!(t.root_delay_s, 0.000005123);
        assert_eq!(t.root_dispersion_s, 0.0000024);
        assert_eq!(t.leap, "Normal");
        let u = parse_tracking(UNSYNCHRONISED).unwrap();
        assert_eq!(u.reference_name, "");
        assert_eq!(u.stratum, 0);
        assert_eq!(u.leap, "Not synchronised");
    }

    #[test]
    fn refuses_what_chronyc_does_not_print() {
        assert!(matches!(
            parse_tracking("506 Cannot talk to daemon\n"),
            Err(TrackingError::FieldCount { count: 1, .. })
        ));
        let bad = LOCKED_NTP.replace("-0.000001293", "fast");
        assert_eq!(
            parse_tracking(&bad),
            Err(TrackingError::BadNumber {
                index: 4,
                name: "system time",
                text: "fast".into()
            })
        );
        assert!(parse_tracking("").is_err());
    }

    #[test]
    fn locked_sources_are_go_with_their_numbers() {
        for (text, source) in [
            (LOCKED_NTP, "7F000001 (127.0.0.1)"),
            (LOCKED_PPS, "50505300 (PPS)"),
        ] {
            let c = clock_check(&Probe::Output(text.into()), &none(), FLEET);
            assert_eq!(c.verdict, Verdict::Go, "{}", c.reason);
            assert!(c.reason.contains(source), "{}", c.reason);
        }
        let c = clock_check(&Probe::Output(LOCKED_PPS.into()), &none(), FLEET);
        assert!(c.reason.contains("offset +0.000412 s"), "{}", c.reason);
        assert!(c.reason.contains("stratum 1"), "{}", c.reason);
    }

    #[test]
    fn unlocked_far_off_or_local_is_no_go_with_a_fleet_and_warn_alone() {
        for text in [UNSYNCHRONISED, FAR_OFF, LOCAL_ONLY] {
            let fleet = clock_check(&Probe::Output(text.into()), &none(), FLEET);
            assert_eq!(fleet.verdict, Verdict::NoGo, "{}", fleet.reason);
            let alone = clock_check(&Probe::Output(text.into()), &none(), ALONE);
            assert_eq!(alone.verdict, Verdict::Warn, "{}", alone.reason);
        }
        let far = clock_check(&Probe::Output(FAR_OFF.into()), &none(), FLEET);
        assert!(far.reason.contains("offset -0.812000 s"), "{}", far.reason);
        assert!(
            far.reason.contains("error bound 0.832000 s"),
            "{}",
            far.reason
        );
        assert!(far.reason.contains("limit 0.25 s"), "{}", far.reason);
    }

    #[test]
    fn falls_back_to_timedatectl_then_warns() {
        let daemon = Probe::Output("506 Cannot talk to daemon".into());
        let yes = clock_check(&daemon, &Probe::Output("yes\n".into()), FLEET);
        assert_eq!(yes.verdict, Verdict::Go);
        assert!(yes.reason.contains("NTPSynchronized=yes"), "{}", yes.reason);
        let no = clock_check(&none(), &Probe::Output("no\n".into()), FLEET);
        assert_eq!(no.verdict, Verdict::NoGo);
        let neither = clock_check(
            &none(),
            &Probe::Failed("System has not been booted with systemd".into()),
            FLEET,
        );
        assert_eq!(neither.verdict, Verdict::Warn);
        assert!(
            neither.reason.contains("chronyc: not found") && neither.reason.contains("systemd"),
            "{}",
            neither.reason
        );
        assert_eq!(parse_ntp_synchronized(" maybe "), None);
    }
}
