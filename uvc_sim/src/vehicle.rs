//! The simulated vehicle's physics (pure): a unicycle in ENU with first-order actuation lag, water
//! current, and the GPS and compass it carries (latency, noise, seeded); and the rough field's
//! terms ([`crate::rough`]) when a model switches them on.

use std::collections::VecDeque;

use message_text::Num;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use estimation::heading::wrap_pi;

use drivers::actuator::ActuatorMap;

use crate::rough::{
    CompassSwing, CurrentGradient, CurrentGusts, Fins, GpsBias, GpsDropouts, GpsMultipath,
    LatencyJitter, RoughState, WaveYaw,
};

/// Why model parameters are unusable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    #[error("model.{key} = {} must be {what}", Num(*.value))]
    Bad {
        key: &'static str,
        value: f64,
        what: &'static str,
    },
}

/// Physics and sensor settings of one simulated vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelParams {
    /// Time constant of the speed response to the motor (s).
    pub speed_lag_s: f64,
    /// Time constant of the turn-rate response to the fins (s).
    pub turn_lag_s: f64,
    /// Water current (m/s, [east, north]); the vehicle moves with it.
    pub current_mps: [f64; 2],
    /// Time between GPS fixes (s).
    pub gps_period_s: f64,
    /// A fix reported at t describes the position at t - latency (s).
    pub gps_latency_s: f64,
    /// Standard deviation of GPS noise on each of east and north (m).
    pub gps_noise_m: f64,
    /// Standard deviation of compass noise (deg).
    pub compass_noise_deg: f64,
    /// The compass's constant deviation (deg): it reads the true heading plus this, as an
    /// uncompensated hard-iron error does on one heading band.
    pub compass_deviation_deg: f64,
    /// The true turn rate per fin count as a multiple of the actuator map's: the map the
    /// executive was given is off by this factor (1: exact).
    pub turn_gain_scale: f64,
    /// The true speed for a motor byte as a multiple of the speed map's (1: exact).
    pub speed_gain_scale: f64,
    /// The rough field's terms ([`crate::rough`]), each a table, off when absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub compass_swing: Option<CompassSwing>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gps_bias: Option<GpsBias>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gps_multipath: Option<GpsMultipath>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gps_dropouts: Option<GpsDropouts>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gps_latency_jitter: Option<LatencyJitter>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub current_gusts: Option<CurrentGusts>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub current_gradient: Option<CurrentGradient>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fins: Option<Fins>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wave_yaw: Option<WaveYaw>,
}

impl Default for ModelParams {
    fn default() -> Self {
        ModelParams {
            speed_lag_s: 3.0,
            turn_lag_s: 3.0,
            current_mps: [0.0, 0.0],
            gps_period_s: 1.0,
            gps_latency_s: 1.0,
            gps_noise_m: 0.5,
            compass_noise_deg: 0.5,
            compass_deviation_deg: 0.0,
            turn_gain_scale: 1.0,
            speed_gain_scale: 1.0,
            compass_swing: None,
            gps_bias: None,
            gps_multipath: None,
            gps_dropouts: None,
            gps_latency_jitter: None,
            current_gusts: None,
            current_gradient: None,
            fins: None,
            wave_yaw: None,
        }
    }
}

impl ModelParams {
    /// Checks every number is in range.
    pub fn validate(&self) -> Result<(), ModelError> {
        let checks: [(&'static str, f64, bool, &'static str); 10] = [
            (
                "speed_lag_s",
                self.speed_lag_s,
                self.speed_lag_s >= 0.0,
                ">= 0",
            ),
            (
                "turn_lag_s",
                self.turn_lag_s,
                self.turn_lag_s >= 0.0,
                ">= 0",
            ),
            (
                "gps_period_s",
                self.gps_period_s,
                self.gps_period_s > 0.0,
                "> 0",
            ),
            (
                "gps_latency_s",
                self.gps_latency_s,
                self.gps_latency_s >= 0.0,
                ">= 0",
            ),
            (
                "gps_noise_m",
                self.gps_noise_m,
                self.gps_noise_m >= 0.0,
                ">= 0",
            ),
            (
                "compass_noise_deg",
                self.compass_noise_deg,
                self.compass_noise_deg >= 0.0,
                ">= 0",
            ),
            (
                "compass_deviation_deg",
                self.compass_deviation_deg,
                self.compass_deviation_deg.abs() <= 180.0,
                "within +-180",
            ),
            (
                "turn_gain_scale",
                self.turn_gain_scale,
                self.turn_gain_scale > 0.0,
                "> 0",
            ),
            (
                "speed_gain_scale",
                self.speed_gain_scale,
                self.speed_gain_scale > 0.0,
                "> 0",
            ),
            (
                "current_mps",
                self.current_mps[0].hypot(self.current_mps[1]),
                self.current_mps[0].is_finite() && self.current_mps[1].is_finite(),
                "finite",
            ),
        ];
        for (key, value, ok, what) in checks {
            if !ok || !value.is_finite() {
                return Err(ModelError::Bad { key, value, what });
            }
        }
        crate::rough::validate(self)
    }
}

/// A pose in the local ENU frame (m, rad: yaw counter-clockwise from east).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pose {
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
}

/// The five `$OMP`/`$OSI` bytes (0x80 neutral): the codec's type, so sentences carry it as is.
pub use drivers::sentence::Actuators;

/// The true state at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrueState {
    pub t: f64,
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
    /// Speed through water (m/s).
    pub v: f64,
    /// Turn rate (rad/s).
    pub omega: f64,
}

/// A GPS fix in the local frame, as the receiver gives it (noisy, late).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GpsFix {
    /// When the position was true.
    pub t_valid: f64,
    /// When the fix became available.
    pub t_reported: f64,
    pub x: f64,
    pub y: f64,
}

/// The vehicle: state, applied actuators, sensors.
#[derive(Debug, Clone)]
pub struct VehicleModel {
    params: ModelParams,
    map: ActuatorMap,
    state: TrueState,
    actuators: Actuators,
    /// GPS noise, on its own stream so fixes do not depend on how often the compass is read.
    gps_rng: ChaCha8Rng,
    compass_rng: ChaCha8Rng,
    /// Recent true positions (t, x, y), oldest first, long enough to look back one latency.
    history: VecDeque<(f64, f64, f64)>,
    next_fix_valid: f64,
    last_fix: Option<GpsFix>,
    gps_available: bool,
    /// The rough terms' processes (each on its own stream; nothing drawn for a term that is off).
    rough: RoughState,
    /// How late after the latency the next fix is reported (s).
    next_jitter: f64,
}

/// Fraction of the way a first-order lag with time constant `tau` moves in `dt`.
fn lag_fraction(dt: f64, tau: f64) -> f64 {
    if tau <= 0.0 {
        1.0
    } else {
        1.0 - (-dt / tau).exp()
    }
}

impl VehicleModel {
    /// A vehicle at rest at `start` at time `t0`, actuators neutral; `seed` fixes all its noise.
    pub fn new(
        params: ModelParams,
        map: ActuatorMap,
        start: Pose,
        t0: f64,
        seed: u64,
    ) -> VehicleModel {
        let mut history = VecDeque::new();
        history.push_back((t0, start.x, start.y));
        let mut rough = RoughState::new(&params, seed);
        let next_jitter = rough.next_jitter();
        VehicleModel {
            rough,
            next_jitter,
            next_fix_valid: t0,
            params,
            map,
            state: TrueState {
                t: t0,
                x: start.x,
                y: start.y,
                yaw: wrap_pi(start.yaw),
                v: 0.0,
                omega: 0.0,
            },
            actuators: Actuators::NEUTRAL,
            gps_rng: ChaCha8Rng::seed_from_u64(seed),
            compass_rng: ChaCha8Rng::seed_from_u64(seed ^ 0xC0A5_5EED),
            history,
            last_fix: None,
            gps_available: true,
        }
    }

    pub fn params(&self) -> &ModelParams {
        &self.params
    }

    pub fn map(&self) -> &ActuatorMap {
        &self.map
    }

    /// The true state now.
    pub fn state(&self) -> TrueState {
        self.state
    }

    /// The actuator bytes in effect.
    pub fn actuators(&self) -> Actuators {
        self.actuators
    }

    /// Sets the actuator bytes (they act from the next step on).
    pub fn set_actuators(&mut self, actuators: Actuators) {
        self.actuators = actuators;
    }

    /// Changes the water current (m/s, [east, north]).
    pub fn set_current(&mut self, current_mps: [f64; 2]) {
        self.params.current_mps = current_mps;
    }

    /// Whether the receiver has a fix (false: fixes due are lost, the last one stays).
    pub fn set_gps_available(&mut self, available: bool) {
        self.gps_available = available;
    }

    /// Speed the motor drives towards now (m/s).
    pub fn target_speed(&self) -> f64 {
        self.params.speed_gain_scale * self.map.speed.speed(self.actuators.motor)
    }

    /// Turn rate the fins drive towards at the present speed (rad/s): the mean deflection of the
    /// two yaw fins, so a backseat sending one byte to both gets exactly the map's value.
    pub fn target_turn_rate(&self) -> f64 {
        self.params.turn_gain_scale
            * self
                .map
                .turn
                .turn_rate_for_deflection(self.fin_counts(), self.state.v)
    }

    /// The mean deflection of the two yaw fins (counts), as the true fins give it.
    fn fin_counts(&self) -> f64 {
        let turn = &self.map.turn;
        let fin = |byte| self.rough.fin(turn.deflection(byte));
        (fin(self.actuators.yaw_top) + fin(self.actuators.yaw_bottom)) / 2.0
    }

    /// The water current at the vehicle now (m/s, [east, north]): `current_mps` with the gusts
    /// and the site's gradient.
    pub fn current_now(&self) -> [f64; 2] {
        let [ce, cn] = self.params.current_mps;
        let [ge, gn] = self.rough.current_change(self.state.x, self.state.y);
        [ce + ge, cn + gn]
    }

    /// Advances the physics by `dt` seconds and makes the GPS fixes that fall due.
    pub fn step(&mut self, dt: f64) {
        if dt.is_nan() || dt <= 0.0 {
            return;
        }
        let counts = self.fin_counts();
        let [ce, cn] = self.current_now();
        let wave_change =
            self.rough.wave_yaw(self.state.t + dt) - self.rough.wave_yaw(self.state.t);
        self.rough.step_gusts(dt);
        let s = &mut self.state;
        let v0 = s.v;
        let w0 = s.omega;
        let v_target = self.params.speed_gain_scale * self.map.speed.speed(self.actuators.motor);
        s.v += (v_target - s.v) * lag_fraction(dt, self.params.speed_lag_s);
        // Recompute the fin's target at the new speed: turn rate follows speed through water.
        let turn = &self.map.turn;
        let w_target = self.params.turn_gain_scale * turn.turn_rate_for_deflection(counts, s.v);
        s.omega += (w_target - s.omega) * lag_fraction(dt, self.params.turn_lag_s);
        // Midpoint rule for the pose.
        let v_mid = 0.5 * (v0 + s.v);
        let w_mid = 0.5 * (w0 + s.omega);
        let yaw_mid = s.yaw + 0.5 * w_mid * dt;
        s.x += (v_mid * yaw_mid.cos() + ce) * dt;
        s.y += (v_mid * yaw_mid.sin() + cn) * dt;
        s.yaw = wrap_pi(s.yaw + w_mid * dt + wave_change);
        s.t += dt;
        self.history.push_back((s.t, s.x, s.y));
        self.make_due_fixes();
        self.trim_history();
    }

    fn make_due_fixes(&mut self) {
        let t = self.state.t;
        let latency = self.params.gps_latency_s;
        // Small tolerance so a fix due exactly at a step boundary is not lost to rounding.
        while self.next_fix_valid + latency + self.next_jitter <= t + 1e-9 {
            let t_valid = self.next_fix_valid;
            let jitter = self.next_jitter;
            self.next_fix_valid += self.params.gps_period_s;
            self.next_jitter = self.rough.next_jitter();
            let rough = self.rough.fix_error(t_valid, self.params.gps_period_s);
            if !self.gps_available {
                continue;
            }
            let Some((x, y)) = self.position_at(t_valid) else {
                continue;
            };
            let noise = Normal::new(0.0, self.params.gps_noise_m).ok();
            let (nx, ny) = match noise {
                Some(n) => (n.sample(&mut self.gps_rng), n.sample(&mut self.gps_rng)),
                None => (0.0, 0.0),
            };
            // after the white noise's draws, so a rough dropout leaves the later ones as they were
            let Some([re, rn]) = rough else {
                continue;
            };
            self.last_fix = Some(GpsFix {
                t_valid,
                t_reported: t_valid + latency + jitter,
                x: x + nx + re,
                y: y + ny + rn,
            });
        }
    }

    fn trim_history(&mut self) {
        let keep_from = self.next_fix_valid - self.params.gps_period_s;
        while self.history.len() > 2 && self.history[1].0 <= keep_from {
            self.history.pop_front();
        }
    }

    /// True position at a past time, interpolated between steps.
    fn position_at(&self, t: f64) -> Option<(f64, f64)> {
        let first = self.history.front()?;
        if t <= first.0 {
            return Some((first.1, first.2));
        }
        for (a, b) in self.history.iter().zip(self.history.iter().skip(1)) {
            if t <= b.0 {
                let span = b.0 - a.0;
                let f = if span > 0.0 { (t - a.0) / span } else { 1.0 };
                return Some((a.1 + f * (b.1 - a.1), a.2 + f * (b.2 - a.2)));
            }
        }
        self.history.back().map(|b| (b.1, b.2))
    }

    /// The latest GPS fix, if any was made.
    pub fn last_fix(&self) -> Option<GpsFix> {
        self.last_fix
    }

    /// A compass reading of the true yaw now, with noise (rad, wrapped).
    pub fn measure_yaw(&mut self) -> f64 {
        let sd = self.params.compass_noise_deg.to_radians();
        let noise = Normal::new(0.0, sd)
            .map(|n| n.sample(&mut self.compass_rng))
            .unwrap_or(0.0);
        // the swing turns with the true heading, in compass degrees from north
        let heading_deg = 90.0 - self.state.yaw.to_degrees();
        let deviation_deg = self.params.compass_deviation_deg + self.rough.swing_deg(heading_deg);
        // Deviation is in compass degrees (clockwise), yaw counter-clockwise: it subtracts.
        wrap_pi(self.state.yaw - deviation_deg.to_radians() + noise)
    }
}

/// The default model without white noise: what a fix or the compass shows is the model alone.
#[cfg(test)]
pub(crate) fn quiet() -> ModelParams {
    ModelParams {
        gps_noise_m: 0.0,
        compass_noise_deg: 0.0,
        ..ModelParams::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn start() -> Pose {
        Pose {
            x: 0.0,
            y: 0.0,
            yaw: 0.0,
        }
    }

    #[test]
    fn speed_follows_a_first_order_lag() {
        let mut m = VehicleModel::new(quiet(), ActuatorMap::default(), start(), 0.0, 1);
        m.set_actuators(Actuators::with_motor_and_fin(189, Actuators::NEUTRAL_BYTE)); // 1.25 m/s
        for _ in 0..60 {
            m.step(0.05); // 3 s = one time constant
        }
        let expected = 1.25 * (1.0 - (-1.0f64).exp());
        assert!((m.state().v - expected).abs() < 1e-9, "{}", m.state().v);
        for _ in 0..600 {
            m.step(0.05);
        }
        assert!((m.state().v - 1.25).abs() < 1e-3);
        assert!(m.state().omega.abs() < 1e-12);
        assert!(m.state().y.abs() < 1e-9);
    }

    #[test]
    fn steady_turn_matches_the_map_and_circles() {
        let map = ActuatorMap::default();
        let mut m = VehicleModel::new(quiet(), map.clone(), start(), 0.0, 1);
        m.set_actuators(Actuators::with_motor_and_fin(
            189,
            Actuators::NEUTRAL_BYTE + 20,
        ));
        for _ in 0..1200 {
            m.step(0.05);
        }
        let s = m.state();
        assert!((s.omega - map.turn_rate(189, Actuators::NEUTRAL_BYTE + 20)).abs() < 1e-4);
        assert!((s.omega - 0.1).abs() < 1e-4); // 0.004 * 20 * 1.25
    }

    #[test]
    fn map_errors_scale_the_true_speed_and_turn_rate() {
        let map = ActuatorMap::default();
        let params = ModelParams {
            turn_gain_scale: 0.7,
            speed_gain_scale: 0.8,
            ..quiet()
        };
        let mut m = VehicleModel::new(params, map.clone(), start(), 0.0, 1);
        m.set_actuators(Actuators::with_motor_and_fin(
            189,
            Actuators::NEUTRAL_BYTE + 20,
        ));
        for _ in 0..1200 {
            m.step(0.05);
        }
        let s = m.state();
        assert!((s.v - 0.8 * 1.25).abs() < 1e-3, "{}", s.v);
        // 0.7 * 0.004 rad/s per count per m/s * 20 counts * 1.0 m/s
        assert!((s.omega - 0.056).abs() < 1e-4, "{}", s.omega);
        assert!((m.target_turn_rate() - 0.056).abs() < 1e-4);
    }

    #[test]
    fn compass_deviation_is_added_to_the_heading_clockwise() {
        let params = ModelParams {
            compass_deviation_deg: 5.0,
            ..quiet()
        };
        let mut m = VehicleModel::new(params, ActuatorMap::default(), start(), 0.0, 1);
        // East (yaw 0) is compass 90 deg; a +5 deg deviation reads 95 deg, yaw -5 deg.
        assert!((m.measure_yaw() + 5f64.to_radians()).abs() < 1e-12);
        let bad = ModelParams {
            turn_gain_scale: 0.0,
            ..ModelParams::default()
        };
        let err = bad.validate().unwrap_err().to_string();
        assert!(err.contains("model.turn_gain_scale = 0"), "{err}");
    }

    #[test]
    fn current_carries_a_stopped_vehicle() {
        let params = ModelParams {
            current_mps: [0.2, -0.1],
            ..quiet()
        };
        let mut m = VehicleModel::new(params, ActuatorMap::default(), start(), 0.0, 1);
        for _ in 0..100 {
            m.step(0.1);
        }
        assert!((m.state().x - 2.0).abs() < 1e-9);
        assert!((m.state().y + 1.0).abs() < 1e-9);
    }

    #[test]
    fn gps_fix_describes_the_position_one_latency_ago() {
        let params = ModelParams {
            current_mps: [0.5, 0.0], // x = 0.5 t exactly
            ..quiet()
        };
        let mut m = VehicleModel::new(params, ActuatorMap::default(), start(), 0.0, 1);
        for _ in 0..100 {
            m.step(0.05);
        }
        // t = 5: the newest fix was valid at 4 and reported at 5.
        let fix = m.last_fix().unwrap();
        assert!((fix.t_valid - 4.0).abs() < 1e-9);
        assert!((fix.t_reported - 5.0).abs() < 1e-9);
        assert!((fix.x - 2.0).abs() < 1e-9, "{}", fix.x);
    }

    #[test]
    fn gps_dropout_keeps_the_last_fix() {
        let mut m = VehicleModel::new(quiet(), ActuatorMap::default(), start(), 0.0, 1);
        for _ in 0..40 {
            m.step(0.05);
        }
        let before = m.last_fix().unwrap();
        m.set_gps_available(false);
        for _ in 0..100 {
            m.step(0.05);
        }
        assert_eq!(m.last_fix().unwrap(), before);
        m.set_gps_available(true);
        for _ in 0..21 {
            m.step(0.05);
        }
        assert!(m.last_fix().unwrap().t_valid > before.t_valid + 5.0);
    }

    #[test]
    fn noise_is_seeded() {
        let run = |seed| {
            let mut m = VehicleModel::new(
                ModelParams::default(),
                ActuatorMap::default(),
                start(),
                0.0,
                seed,
            );
            for _ in 0..40 {
                m.step(0.05);
            }
            (m.last_fix().unwrap().x, m.measure_yaw())
        };
        assert_eq!(run(7), run(7));
        assert_ne!(run(7), run(8));
    }

    #[test]
    fn gps_noise_does_not_depend_on_compass_reads() {
        let run = |reads: usize| {
            let mut m = VehicleModel::new(
                ModelParams::default(),
                ActuatorMap::default(),
                start(),
                0.0,
                3,
            );
            for _ in 0..40 {
                for _ in 0..reads {
                    m.measure_yaw();
                }
                m.step(0.05);
            }
            m.last_fix().unwrap()
        };
        assert_eq!(run(0), run(3));
    }

    #[test]
    fn bad_params_name_their_key() {
        let p = ModelParams {
            gps_period_s: 0.0,
            ..ModelParams::default()
        };
        let err = p.validate().unwrap_err().to_string();
        assert!(err.contains("model.gps_period_s = 0"), "{err}");
    }
}
