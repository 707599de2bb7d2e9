//! The calibration run (`circum run --calibration`, paper sec. 3): instead of the controller's
//! command, a schedule of held motor and yaw-fin settings, each held long enough for the lags to
//! settle, the motor and the fin changed in turn (a motor-only step while turning shows the speed
//! lag in the turn rate, a fin-only step the turn lag), never a straight fin (a turning vehicle
//! stays near where it started). The safety envelope acts as in a mission: the schedule only
//! replaces a command the controller would have sent.

use serde::{Deserialize, Serialize};

/// Most settings a schedule holds: the schedule is a list in memory.
pub const MAX_SETTINGS: usize = 1440;

/// `[executive.calibration]`: the schedule (all optional).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CalibrationSettings {
    /// Seconds each setting is held (the map fit drops its first 12 s; the lag fits use 40 s).
    pub hold_s: f64,
    /// Motor bytes, visited in turn. The default spans 0.5-1.6 m/s on the default map and stays
    /// under a 2 m/s top speed on one 30 % stronger: the speed's spread is what tells a current
    /// from the compass's one-cycle swing (`circum calibrate` leaves a saturated motor out).
    pub motors: Vec<u8>,
    /// Yaw-fin offsets from the configured map's neutral (counts), visited in turn; none 0.
    pub fin_offsets: Vec<i16>,
    /// Settings in the schedule (each change alternates motor-only and fin-only).
    pub settings: usize,
}

impl Default for CalibrationSettings {
    fn default() -> Self {
        CalibrationSettings {
            hold_s: 45.0,
            motors: vec![140, 210, 150, 200],
            fin_offsets: vec![-20, 20, -30, 30, -10],
            settings: 16,
        }
    }
}

/// Why a schedule is unusable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    #[error("calibration.hold_s = {} must be in [20, 3600] s (the lags need to settle; an hour per setting is a typo)", message_text::Num(*.0))]
    Hold(f64),
    #[error("calibration.{0} must not be empty")]
    Empty(&'static str),
    #[error("calibration.settings = {0}: at most {MAX_SETTINGS} (a day of one-minute holds)")]
    TooMany(usize),
    #[error(
        "calibration.fin_offsets has a 0: every setting turns (a straight run leaves the region)"
    )]
    Straight,
}

impl CalibrationSettings {
    pub fn validate(&self) -> Result<(), CalibrationError> {
        if !(self.hold_s.is_finite() && (20.0..=3600.0).contains(&self.hold_s)) {
            return Err(CalibrationError::Hold(self.hold_s));
        }
        if self.motors.is_empty() {
            return Err(CalibrationError::Empty("motors"));
        }
        if self.fin_offsets.is_empty() {
            return Err(CalibrationError::Empty("fin_offsets"));
        }
        if self.settings == 0 {
            return Err(CalibrationError::Empty("settings"));
        }
        if self.settings > MAX_SETTINGS {
            return Err(CalibrationError::TooMany(self.settings));
        }
        if self.fin_offsets.contains(&0) {
            return Err(CalibrationError::Straight);
        }
        Ok(())
    }

    /// The (motor, fin) settings in order, the fins about `fin_neutral`: odd changes move the
    /// motor, even ones the fin.
    pub fn schedule(&self, fin_neutral: u8) -> Vec<(u8, u8)> {
        let fin = |k: usize| {
            let offset = self.fin_offsets[k % self.fin_offsets.len()];
            (i16::from(fin_neutral) + offset).clamp(0, 255) as u8
        };
        let motor = |k: usize| self.motors[k % self.motors.len()];
        let mut out = vec![(motor(0), fin(0))];
        for k in 1..self.settings {
            let (m, f) = out[k - 1];
            out.push(if k % 2 == 1 {
                (motor(k / 2 + 1), f)
            } else {
                (m, fin(k / 2))
            });
        }
        out
    }
}

/// The schedule running: it starts at the first period the controller would command.
#[derive(Debug, Clone)]
pub(super) struct CalibrationRun {
    schedule: Vec<(u8, u8)>,
    hold_s: f64,
    start_t: Option<f64>,
}

impl CalibrationRun {
    pub(super) fn new(settings: &CalibrationSettings, fin_neutral: u8) -> Self {
        CalibrationRun {
            schedule: settings.schedule(fin_neutral),
            hold_s: settings.hold_s,
            start_t: None,
        }
    }

    /// The setting to hold at `now` (`None`: the schedule is over).
    pub(super) fn setting(&mut self, now: f64) -> Option<(u8, u8)> {
        let start = *self.start_t.get_or_insert(now);
        let k = ((now - start) / self.hold_s).floor().max(0.0) as usize;
        self.schedule.get(k).copied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn changes_alternate_between_the_motor_and_the_fin_and_always_turn() {
        let s = CalibrationSettings::default().schedule(128);
        assert_eq!(s.len(), 16);
        for w in s.windows(2) {
            let motor = w[0].0 != w[1].0;
            let fin = w[0].1 != w[1].1;
            assert!(motor ^ fin, "{w:?}");
        }
        assert!(s.iter().all(|&(_, f)| f != 128));
        let mut run = CalibrationRun::new(&CalibrationSettings::default(), 128);
        assert_eq!(run.setting(10.0), Some(s[0]));
        assert_eq!(run.setting(10.0 + 45.0), Some(s[1]));
        assert_eq!(run.setting(10.0 + 16.0 * 45.0), None);
    }
}
