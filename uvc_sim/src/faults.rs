//! Faults a simulated vehicle can be told to show: when each is active (pure, by simulation time).

use message_text::Num;
use serde::{Deserialize, Serialize};

fn default_drop_s() -> f64 {
    2.0
}
fn default_garbage_bytes() -> usize {
    16
}
fn default_spike_s() -> f64 {
    1.0
}
fn default_safety_code() -> String {
    "Sle".to_string()
}

/// One injected fault. Times are simulation seconds from the server's start.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Fault {
    /// The link goes down at `at_s` for `duration_s`: TCP connections are closed and new ones
    /// refused, a pty goes silent and deaf.
    DropConnection {
        at_s: f64,
        #[serde(default = "default_drop_s")]
        duration_s: f64,
    },
    /// Every burst of output in the window is preceded by `bytes` random bytes (no `$`).
    Garbage {
        start_s: f64,
        end_s: f64,
        #[serde(default = "default_garbage_bytes")]
        bytes: usize,
    },
    /// Every sentence sent in the window carries a wrong checksum.
    BadChecksum { start_s: f64, end_s: f64 },
    /// No GPS fixes in the window (the last one stays; `$GPRMC` says void).
    GpsDropout { start_s: f64, end_s: f64 },
    /// The compass reads `offset_deg` off for `duration_s` from `start_s`.
    CompassSpike {
        start_s: f64,
        #[serde(default = "default_spike_s")]
        duration_s: f64,
        offset_deg: f64,
    },
    /// The motor stops obeying from `start_s` (until `end_s`, or for good): it stays at `motor`,
    /// or at the byte it had when it stuck.
    StuckMotor {
        start_s: f64,
        #[serde(default)]
        end_s: Option<f64>,
        #[serde(default)]
        motor: Option<u8>,
    },
    /// A frontseat safety rule fires in the window: `$OSI` reports `code`, commands get
    /// `$ACK` error 26 and any override is dropped.
    SafetyError {
        start_s: f64,
        end_s: f64,
        #[serde(default = "default_safety_code")]
        code: String,
    },
}

/// Why a fault is unusable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FaultError {
    #[error("fault {kind}: window [{}, {}] is empty or not finite", Num(*.start), Num(*.end))]
    Window {
        kind: &'static str,
        start: f64,
        end: f64,
    },
    #[error(
        "fault safety_error: code {0:?} must be a frontseat error like \"Sle\" (S and two letters)"
    )]
    SafetyCode(String),
}

fn window(kind: &'static str, start: f64, end: f64) -> Result<(), FaultError> {
    if start.is_finite() && end.is_finite() && end > start {
        Ok(())
    } else {
        Err(FaultError::Window { kind, start, end })
    }
}

fn inside(t: f64, start: f64, end: f64) -> bool {
    t >= start && t < end
}

impl Fault {
    /// Checks the fault's numbers.
    pub fn validate(&self) -> Result<(), FaultError> {
        match self {
            Fault::DropConnection { at_s, duration_s } => {
                window("drop_connection", *at_s, at_s + duration_s)
            }
            Fault::Garbage { start_s, end_s, .. } => window("garbage", *start_s, *end_s),
            Fault::BadChecksum { start_s, end_s } => window("bad_checksum", *start_s, *end_s),
            Fault::GpsDropout { start_s, end_s } => window("gps_dropout", *start_s, *end_s),
            Fault::CompassSpike {
                start_s,
                duration_s,
                ..
            } => window("compass_spike", *start_s, start_s + duration_s),
            Fault::StuckMotor { start_s, end_s, .. } => {
                window("stuck_motor", *start_s, end_s.unwrap_or(f64::MAX))
            }
            Fault::SafetyError {
                start_s,
                end_s,
                code,
            } => {
                window("safety_error", *start_s, *end_s)?;
                let ok = code.len() == 3
                    && code.starts_with('S')
                    && code.chars().all(|c| c.is_ascii_alphabetic());
                if ok {
                    Ok(())
                } else {
                    Err(FaultError::SafetyCode(code.clone()))
                }
            }
        }
    }
}

/// The faults of one vehicle, asked what is active at a time.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FaultSchedule {
    faults: Vec<Fault>,
}

impl FaultSchedule {
    /// Validates and keeps the faults.
    pub fn new(faults: Vec<Fault>) -> Result<FaultSchedule, FaultError> {
        for f in &faults {
            f.validate()?;
        }
        Ok(FaultSchedule { faults })
    }

    pub fn faults(&self) -> &[Fault] {
        &self.faults
    }

    /// Whether the link is down at `t`.
    pub fn link_down(&self, t: f64) -> bool {
        self.faults.iter().any(|f| match f {
            Fault::DropConnection { at_s, duration_s } => inside(t, *at_s, at_s + duration_s),
            _ => false,
        })
    }

    /// Garbage bytes to put before output at `t` (0: none).
    pub fn garbage_bytes(&self, t: f64) -> usize {
        self.faults
            .iter()
            .map(|f| match f {
                Fault::Garbage {
                    start_s,
                    end_s,
                    bytes,
                } if inside(t, *start_s, *end_s) => *bytes,
                _ => 0,
            })
            .max()
            .unwrap_or(0)
    }

    /// Whether output at `t` gets a wrong checksum.
    pub fn bad_checksum(&self, t: f64) -> bool {
        self.faults.iter().any(|f| match f {
            Fault::BadChecksum { start_s, end_s } => inside(t, *start_s, *end_s),
            _ => false,
        })
    }

    /// Whether the GPS is out at `t`.
    pub fn gps_out(&self, t: f64) -> bool {
        self.faults.iter().any(|f| match f {
            Fault::GpsDropout { start_s, end_s } => inside(t, *start_s, *end_s),
            _ => false,
        })
    }

    /// Compass error at `t` (deg).
    pub fn compass_offset_deg(&self, t: f64) -> f64 {
        self.faults
            .iter()
            .map(|f| match f {
                Fault::CompassSpike {
                    start_s,
                    duration_s,
                    offset_deg,
                } if inside(t, *start_s, start_s + duration_s) => *offset_deg,
                _ => 0.0,
            })
            .sum()
    }

    /// If the motor is stuck at `t`: `Some(None)` stuck where it is, `Some(Some(b))` stuck at b.
    pub fn stuck_motor(&self, t: f64) -> Option<Option<u8>> {
        self.faults.iter().find_map(|f| match f {
            Fault::StuckMotor {
                start_s,
                end_s,
                motor,
            } if inside(t, *start_s, end_s.unwrap_or(f64::INFINITY)) => Some(*motor),
            _ => None,
        })
    }

    /// The safety error code active at `t`, if any.
    pub fn safety_error(&self, t: f64) -> Option<&str> {
        self.faults.iter().find_map(|f| match f {
            Fault::SafetyError {
                start_s,
                end_s,
                code,
            } if inside(t, *start_s, *end_s) => Some(code.as_str()),
            _ => None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Deserialize)]
    struct List {
        fault: Vec<Fault>,
    }

    #[test]
    fn faults_read_from_toml_and_answer_by_time() {
        let text = r#"
            [[fault]]
            kind = "drop_connection"
            at_s = 10.0
            [[fault]]
            kind = "gps_dropout"
            start_s = 5.0
            end_s = 8.0
            [[fault]]
            kind = "compass_spike"
            start_s = 3.0
            offset_deg = 45.0
            [[fault]]
            kind = "stuck_motor"
            start_s = 20.0
            motor = 200
            [[fault]]
            kind = "safety_error"
            start_s = 30.0
            end_s = 31.0
        "#;
        let list: List = toml::from_str(text).unwrap();
        let s = FaultSchedule::new(list.fault).unwrap();
        assert!(!s.link_down(9.99) && s.link_down(10.0) && s.link_down(11.9) && !s.link_down(12.0));
        assert!(!s.gps_out(4.9) && s.gps_out(5.0) && !s.gps_out(8.0));
        assert_eq!(s.compass_offset_deg(3.5), 45.0);
        assert_eq!(s.compass_offset_deg(4.0), 0.0);
        assert_eq!(s.stuck_motor(19.0), None);
        assert_eq!(s.stuck_motor(1e6), Some(Some(200)));
        assert_eq!(s.safety_error(30.5), Some("Sle"));
        assert_eq!(s.safety_error(31.0), None);
    }

    #[test]
    fn bad_faults_are_refused_with_their_numbers() {
        let err = FaultSchedule::new(vec![Fault::GpsDropout {
            start_s: 5.0,
            end_s: 4.0,
        }])
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "fault gps_dropout: window [5, 4] is empty or not finite"
        );
        assert!(toml::from_str::<List>(
            "[[fault]]\nkind = \"gps_dropout\"\nstart_s = 1.0\nend_s = 2.0\nfoo = 1\n"
        )
        .is_err());
    }
}
