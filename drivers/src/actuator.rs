//! Actuator maps of an Iver2: motor byte -> speed, (speed, yaw-fin byte) -> turn rate, and their inverses.
//!
//! The simulator moves its vehicle through these maps and the executive uses the inverses to turn
//! (v, omega) into `$OMP` bytes, so both read the same TOML shape (`[actuator.speed]`, `[actuator.turn]`).

use message_text::Num;
use serde::{Deserialize, Serialize};

use crate::sentence::Actuators;

/// Why a map is unusable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ActuatorMapError {
    #[error("actuator.speed: mps_per_count = {} must be > 0", Num(*.0))]
    SpeedSlope(f64),
    #[error("actuator.speed: start_mps = {} must be in [0, max_mps = {}]", Num(*.start), Num(*.max))]
    SpeedRange { start: f64, max: f64 },
    #[error("actuator.speed: max_reverse_mps = {} must be >= 0", Num(*.0))]
    Reverse(f64),
    #[error("actuator.speed: neutral {neutral} +- deadband {deadband} leaves no byte for thrust")]
    Deadband { neutral: u8, deadband: u8 },
    #[error("actuator.turn: rad_per_count_per_mps = {} must be non-zero and finite", Num(*.0))]
    TurnGain(f64),
    #[error("actuator.turn: max_counts = {0} must be in 1..=127")]
    TurnCounts(u8),
    #[error("actuator.turn: max_rate_radps = {} must be > 0", Num(*.0))]
    TurnRate(f64),
}

/// Motor byte -> speed through water: zero inside a deadband around neutral, then linear from
/// `start_mps` at the first byte past the deadband, saturating at `max_mps` (reverse mirrors it,
/// saturating at `max_reverse_mps`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SpeedMap {
    /// Motor byte that means no thrust (0x80 on the Iver2).
    pub neutral: u8,
    /// Bytes within `neutral +- deadband` give no thrust.
    pub deadband: u8,
    /// Speed at the first byte past the deadband (m/s).
    pub start_mps: f64,
    /// Speed gained per motor count past that byte (m/s).
    pub mps_per_count: f64,
    /// Saturation of forward speed (m/s).
    pub max_mps: f64,
    /// Saturation of reverse speed (m/s, a magnitude).
    pub max_reverse_mps: f64,
}

impl Default for SpeedMap {
    /// Iver2-like: 0x80 neutral, +-10 counts deadband, 0.5 m/s at 139 rising 0.015 m/s a count,
    /// saturating at 2.0 m/s from byte 239 (the paper's 0.5 to 2.0 m/s range).
    fn default() -> Self {
        SpeedMap {
            neutral: Actuators::NEUTRAL_BYTE,
            deadband: 10,
            start_mps: 0.5,
            mps_per_count: 0.015,
            max_mps: 2.0,
            max_reverse_mps: 0.5,
        }
    }
}

impl SpeedMap {
    /// Checks the numbers make a monotone, invertible map.
    pub fn validate(&self) -> Result<(), ActuatorMapError> {
        if !(self.mps_per_count > 0.0 && self.mps_per_count.is_finite()) {
            return Err(ActuatorMapError::SpeedSlope(self.mps_per_count));
        }
        if !(self.start_mps >= 0.0 && self.start_mps <= self.max_mps && self.max_mps.is_finite()) {
            return Err(ActuatorMapError::SpeedRange {
                start: self.start_mps,
                max: self.max_mps,
            });
        }
        if !(self.max_reverse_mps >= 0.0 && self.max_reverse_mps.is_finite()) {
            return Err(ActuatorMapError::Reverse(self.max_reverse_mps));
        }
        if u16::from(self.neutral) + u16::from(self.deadband) >= 255 {
            return Err(ActuatorMapError::Deadband {
                neutral: self.neutral,
                deadband: self.deadband,
            });
        }
        Ok(())
    }

    /// First forward byte that gives thrust.
    fn first_forward(&self) -> i32 {
        i32::from(self.neutral) + i32::from(self.deadband) + 1
    }

    /// Steady-state speed (m/s, negative = astern) for a motor byte.
    pub fn speed(&self, motor: u8) -> f64 {
        let offset = i32::from(motor) - i32::from(self.neutral);
        let past = offset.abs() - i32::from(self.deadband) - 1;
        if past < 0 {
            return 0.0;
        }
        let magnitude = self.start_mps + self.mps_per_count * f64::from(past);
        if offset > 0 {
            magnitude.min(self.max_mps)
        } else {
            -magnitude.min(self.max_reverse_mps)
        }
    }

    /// Motor byte whose speed is nearest `v` (forward only: v <= 0 gives neutral; v between 0 and
    /// `start_mps` gives the first byte past the deadband; v above the saturation gives the first
    /// saturated byte).
    pub fn motor_for(&self, v: f64) -> u8 {
        if v.is_nan() || v <= 0.0 {
            return self.neutral;
        }
        let v = v.clamp(self.start_mps, self.max_mps);
        let counts = ((v - self.start_mps) / self.mps_per_count).round();
        let byte = f64::from(self.first_forward()) + counts;
        byte.clamp(0.0, 255.0) as u8
    }
}

/// (speed, yaw-fin byte) -> turn rate: proportional to fin deflection from neutral and to speed
/// through water (a fin turns nothing at rest), the deflection clipped at the fin's travel and the
/// rate at `max_rate_radps`. Positive gain: fin bytes above neutral turn counter-clockwise (+yaw).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TurnMap {
    /// Yaw-fin byte with the fins straight.
    pub neutral: u8,
    /// Turn rate per count of deflection per m/s of speed (rad/s).
    pub rad_per_count_per_mps: f64,
    /// Fin travel: deflections beyond this many counts do no more.
    pub max_counts: u8,
    /// Saturation of the turn rate (rad/s, a magnitude).
    pub max_rate_radps: f64,
}

impl Default for TurnMap {
    /// Iver2-like: 0x80 straight, 0.004 rad/s per count per m/s, 60 counts of travel (0.24 rad/s at
    /// 1 m/s: a 4.2 m turning radius), at most 0.4 rad/s.
    fn default() -> Self {
        TurnMap {
            neutral: Actuators::NEUTRAL_BYTE,
            rad_per_count_per_mps: 0.004,
            max_counts: 60,
            max_rate_radps: 0.4,
        }
    }
}

impl TurnMap {
    /// Checks the numbers make an invertible map.
    pub fn validate(&self) -> Result<(), ActuatorMapError> {
        let k = self.rad_per_count_per_mps;
        if k == 0.0 || !k.is_finite() {
            return Err(ActuatorMapError::TurnGain(k));
        }
        if self.max_counts == 0 || self.max_counts > 127 {
            return Err(ActuatorMapError::TurnCounts(self.max_counts));
        }
        if !(self.max_rate_radps > 0.0 && self.max_rate_radps.is_finite()) {
            return Err(ActuatorMapError::TurnRate(self.max_rate_radps));
        }
        Ok(())
    }

    /// Fin deflection in counts, clipped to the fin's travel.
    pub fn deflection(&self, fin: u8) -> f64 {
        let max = f64::from(self.max_counts);
        (f64::from(fin) - f64::from(self.neutral)).clamp(-max, max)
    }

    /// Steady-state turn rate (rad/s, +CCW) for a fin byte at a speed through water.
    pub fn turn_rate(&self, fin: u8, speed_mps: f64) -> f64 {
        self.turn_rate_for_deflection(self.deflection(fin), speed_mps)
    }

    /// Turn rate for a (fractional) deflection in counts, e.g. the mean of the two yaw fins.
    pub fn turn_rate_for_deflection(&self, counts: f64, speed_mps: f64) -> f64 {
        let max = f64::from(self.max_counts);
        let rate = self.rad_per_count_per_mps * counts.clamp(-max, max) * speed_mps;
        rate.clamp(-self.max_rate_radps, self.max_rate_radps)
    }

    /// Largest turn rate magnitude reachable at a speed (fin travel or rate cap, whichever is less).
    pub fn max_turn_rate(&self, speed_mps: f64) -> f64 {
        (self.rad_per_count_per_mps.abs() * f64::from(self.max_counts) * speed_mps.abs())
            .min(self.max_rate_radps)
    }

    /// Fin byte that gives turn rate `omega` at `speed_mps` (clipped to the reachable range;
    /// neutral at zero speed, where no fin setting turns the vehicle).
    pub fn fin_for(&self, speed_mps: f64, omega: f64) -> u8 {
        if speed_mps == 0.0 || !speed_mps.is_finite() || !omega.is_finite() {
            return self.neutral;
        }
        let max = f64::from(self.max_counts);
        let counts = (omega / (self.rad_per_count_per_mps * speed_mps))
            .clamp(-max, max)
            .round();
        (f64::from(self.neutral) + counts).clamp(0.0, 255.0) as u8
    }
}

/// Both maps of one vehicle.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActuatorMap {
    pub speed: SpeedMap,
    pub turn: TurnMap,
}

impl ActuatorMap {
    /// Checks both maps.
    pub fn validate(&self) -> Result<(), ActuatorMapError> {
        self.speed.validate()?;
        self.turn.validate()
    }

    /// Steady-state speed for a motor byte (m/s).
    pub fn speed(&self, motor: u8) -> f64 {
        self.speed.speed(motor)
    }

    /// Steady-state turn rate for a motor byte and a yaw-fin byte (the paper's (u_v, u_omega) -> omega).
    pub fn turn_rate(&self, motor: u8, fin: u8) -> f64 {
        self.turn.turn_rate(fin, self.speed.speed(motor))
    }

    /// Motor byte for a speed (the paper's v -> u_v).
    pub fn motor_for(&self, v: f64) -> u8 {
        self.speed.motor_for(v)
    }

    /// Yaw-fin byte for a motor byte and a turn rate (the paper's (u_v, omega) -> u_omega).
    pub fn fin_for(&self, motor: u8, omega: f64) -> u8 {
        self.turn.fin_for(self.speed.speed(motor), omega)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_speed_map_spans_the_iver2_range() {
        let m = SpeedMap::default();
        assert_eq!(m.speed(Actuators::NEUTRAL_BYTE), 0.0);
        assert_eq!(m.speed(138), 0.0); // inside the deadband
        assert!((m.speed(139) - 0.5).abs() < 1e-12);
        assert!((m.speed(189) - 1.25).abs() < 1e-12); // 0.5 + 50 * 0.015
        assert!((m.speed(239) - 2.0).abs() < 1e-12);
        assert_eq!(m.speed(255), 2.0); // saturated
        assert_eq!(m.speed(0), -0.5); // reverse saturated
        assert!((m.speed(117) + 0.5).abs() < 1e-12);
    }

    #[test]
    fn motor_for_inverts_speed_on_the_linear_part() {
        let m = SpeedMap::default();
        for byte in 139..=239u8 {
            assert_eq!(m.motor_for(m.speed(byte)), byte, "byte {byte}");
        }
        assert_eq!(m.motor_for(0.0), Actuators::NEUTRAL_BYTE);
        assert_eq!(m.motor_for(0.1), 139);
        assert_eq!(m.motor_for(5.0), 239);
    }

    #[test]
    fn turn_rate_scales_with_deflection_and_speed() {
        let t = TurnMap::default();
        assert!((t.turn_rate(Actuators::NEUTRAL_BYTE + 20, 1.0) - 0.08).abs() < 1e-12);
        assert!((t.turn_rate(Actuators::NEUTRAL_BYTE + 20, 2.0) - 0.16).abs() < 1e-12);
        assert!((t.turn_rate(Actuators::NEUTRAL_BYTE - 20, 1.0) + 0.08).abs() < 1e-12);
        // travel clips at 60 counts: 0.004 * 60 * 1.0
        assert!((t.turn_rate(255, 1.0) - 0.24).abs() < 1e-12);
        // rate cap at 0.4: 0.004 * 60 * 2.0 = 0.48 -> 0.4
        assert!((t.turn_rate(255, 2.0) - 0.4).abs() < 1e-12);
        assert_eq!(t.turn_rate(200, 0.0), 0.0);
    }

    #[test]
    fn fin_for_inverts_turn_rate() {
        let m = ActuatorMap::default();
        let motor = 189; // 1.25 m/s
        for counts in -60i32..=60 {
            let fin = (128 + counts) as u8;
            let omega = m.turn_rate(motor, fin);
            assert_eq!(m.fin_for(motor, omega), fin, "counts {counts}");
        }
        assert_eq!(
            m.fin_for(Actuators::NEUTRAL_BYTE, 0.2),
            Actuators::NEUTRAL_BYTE
        ); // no speed, no turn
        assert_eq!(m.fin_for(189, 10.0), 128 + 60); // clipped to travel
    }

    #[test]
    fn validation_names_the_bad_number() {
        let mut m = ActuatorMap::default();
        m.speed.mps_per_count = -1.0;
        assert_eq!(m.validate(), Err(ActuatorMapError::SpeedSlope(-1.0)));
        let mut m = ActuatorMap::default();
        m.turn.max_counts = 200;
        assert_eq!(m.validate(), Err(ActuatorMapError::TurnCounts(200)));
    }

    #[test]
    fn toml_shape_round_trips_and_rejects_unknown_keys() {
        let text = "[speed]\nmax_mps = 1.8\n[turn]\nmax_counts = 50\n";
        let m: ActuatorMap = toml::from_str(text).unwrap();
        assert_eq!(m.speed.max_mps, 1.8);
        assert_eq!(m.turn.max_counts, 50);
        assert_eq!(m.speed.neutral, Actuators::NEUTRAL_BYTE);
        let back: ActuatorMap = toml::from_str(&toml::to_string(&m).unwrap()).unwrap();
        assert_eq!(back, m);
        assert!(toml::from_str::<ActuatorMap>("[speed]\nmax_speed = 1.0\n").is_err());
    }
}
