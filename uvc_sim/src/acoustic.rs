//! The simulated tag and acoustic receiver (pure, seeded): the tag's ping schedule, and per
//! vehicle a receiver model that turns a ping into a [`RawDetection`] (or nothing).
//!
//! Per ping, in this order (every draw from the model's own generator, so a seed and the same
//! calls give the same detections):
//! 1. dead time: within `dead_time_s` of the last detection the receiver hears nothing;
//! 2. the ping is detected with p(r) = p0 * (1 - (r / max_range)^2), clamped to [0, 1] (0 from
//!    `max_range_m` out), and survives a dropout with 1 - `dropout_probability`;
//! 3. otherwise a false detection with `false_detection_probability` (a uniform bearing, and a
//!    uniform range when ranges are on);
//! 4. a detection's bearing: the true relative bearing plus N(0, `bearing_sigma`), unsigned,
//!    quantised to `bearing_step_deg`; its range (when on): r + N(0, `range_sigma_m`); its SNR:
//!    `source_level_db` - 20 log10(r) + N(0, 1); stamped at the ping time plus r / 1500 m/s.

use std::f64::consts::PI;

use estimation::heading::wrap_pi;
use estimation::tracker::ObserverPose;
use message_text::Num;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use drivers::receiver::RawDetection;
use drivers::sentence::{NmeaDate, NmeaTime};

/// Speed of sound in sea water (m/s), for the time of flight.
pub const SOUND_SPEED_MPS: f64 = 1500.0;

/// The tag and receiver model. TOML keys all optional; the defaults follow issue 13 (pings every
/// 2 s, about 10 degree bearings, roughly one valid detection every 10-15 s at 20-100 m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReceiverModelConfig {
    /// The tag's id.
    pub tag: u32,
    /// The tag's ping period (s) and the half-width of its uniform jitter (s).
    pub ping_period_s: f64,
    pub ping_jitter_s: f64,
    /// Detection probability at zero range.
    pub p0: f64,
    /// The detection probability falls to 0 here (m).
    pub max_range_m: f64,
    /// Bearing noise (rad) and quantisation (deg).
    pub bearing_sigma: f64,
    pub bearing_step_deg: f64,
    /// Time-of-flight ranges on, and their noise (m).
    pub range: bool,
    pub range_sigma_m: f64,
    /// A detected ping is lost with this probability.
    pub dropout_probability: f64,
    /// A ping not detected gives a false detection with this probability.
    pub false_detection_probability: f64,
    /// No detection within this long after one (s).
    pub dead_time_s: f64,
    /// SNR at 1 m (dB).
    pub source_level_db: f64,
    pub seed: u64,
}

impl Default for ReceiverModelConfig {
    fn default() -> Self {
        ReceiverModelConfig {
            tag: 1,
            ping_period_s: 2.0,
            ping_jitter_s: 0.2,
            p0: 0.25,
            max_range_m: 200.0,
            bearing_sigma: 0.3,
            bearing_step_deg: 10.0,
            range: false,
            range_sigma_m: 2.0,
            dropout_probability: 0.1,
            false_detection_probability: 0.01,
            dead_time_s: 3.0,
            source_level_db: 60.0,
            seed: 0,
        }
    }
}

/// A setting out of range, with the numbers.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("receiver model `{key}` = {} is out of range [{}, {}]", Num(*.value), Num(*.min), Num(*.max))]
pub struct ReceiverModelConfigError {
    pub key: &'static str,
    pub value: f64,
    pub min: f64,
    pub max: f64,
}

fn in_range(
    key: &'static str,
    value: f64,
    min: f64,
    max: f64,
) -> Result<(), ReceiverModelConfigError> {
    if value.is_finite() && (min..=max).contains(&value) {
        Ok(())
    } else {
        Err(ReceiverModelConfigError {
            key,
            value,
            min,
            max,
        })
    }
}

impl ReceiverModelConfig {
    pub fn validate(&self) -> Result<(), ReceiverModelConfigError> {
        in_range("ping_period_s", self.ping_period_s, 0.1, 600.0)?;
        in_range(
            "ping_jitter_s",
            self.ping_jitter_s,
            0.0,
            0.5 * self.ping_period_s,
        )?;
        in_range("p0", self.p0, 0.0, 1.0)?;
        in_range("max_range_m", self.max_range_m, 1.0, 1e5)?;
        in_range("bearing_sigma", self.bearing_sigma, 0.0, 3.0)?;
        in_range("bearing_step_deg", self.bearing_step_deg, 0.1, 90.0)?;
        in_range("range_sigma_m", self.range_sigma_m, 0.0, 1e3)?;
        in_range("dropout_probability", self.dropout_probability, 0.0, 1.0)?;
        in_range(
            "false_detection_probability",
            self.false_detection_probability,
            0.0,
            1.0,
        )?;
        in_range("dead_time_s", self.dead_time_s, 0.0, 600.0)?;
        in_range("source_level_db", self.source_level_db, -50.0, 250.0)?;
        Ok(())
    }

    /// The probability that a ping from range `r` (m) is detected and survives the dropout.
    pub fn detection_probability(&self, r: f64) -> f64 {
        let q = r / self.max_range_m;
        (self.p0 * (1.0 - q * q)).clamp(0.0, 1.0) * (1.0 - self.dropout_probability)
    }
}

/// The NMEA time and date of a simulation time (s from 2026-01-01 00:00 UTC; a nominal date,
/// the same convention as the simulated frontseat's `$GPRMC`).
pub fn sim_utc(t: f64) -> (NmeaTime, NmeaDate) {
    let t = if t.is_finite() { t.max(0.0) } else { 0.0 };
    let day_s = t.rem_euclid(86_400.0);
    let days = (t / 86_400.0).floor() as u64;
    let hour = (day_s / 3600.0).floor();
    let minute = ((day_s - hour * 3600.0) / 60.0).floor();
    let second = day_s - hour * 3600.0 - minute * 60.0;
    let time = NmeaTime {
        hour: hour as u8,
        minute: minute as u8,
        second: (second * 100.0).floor() / 100.0,
    };
    let date = NmeaDate {
        day: (days % 28 + 1) as u8,
        month: 1,
        year: 26,
    };
    (time, date)
}

/// The tag's pings: every `ping_period_s` with a uniform jitter of +-`ping_jitter_s`.
#[derive(Debug, Clone)]
pub struct PingSchedule {
    period: f64,
    jitter: f64,
    nominal: f64,
    next: f64,
    rng: ChaCha8Rng,
}

impl PingSchedule {
    /// The first ping is one period after `start` (with its jitter).
    pub fn new(config: &ReceiverModelConfig, start: f64, seed: u64) -> PingSchedule {
        let mut s = PingSchedule {
            period: config.ping_period_s.max(0.1),
            jitter: config.ping_jitter_s.max(0.0),
            nominal: start,
            next: start,
            rng: ChaCha8Rng::seed_from_u64(seed),
        };
        s.advance();
        s
    }

    fn advance(&mut self) {
        self.nominal += self.period;
        let u: f64 = self.rng.random();
        self.next = self.nominal + self.jitter * (2.0 * u - 1.0);
    }

    /// The time of the next ping.
    pub fn next_ping(&self) -> f64 {
        self.next
    }

    /// The next ping at or before `now`, if any (call until `None`).
    pub fn pop_due(&mut self, now: f64) -> Option<f64> {
        if self.next <= now {
            let t = self.next;
            self.advance();
            Some(t)
        } else {
            None
        }
    }
}

/// What a ping gave, with the truth behind it (for tests and the truth log).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SimDetection {
    /// Time of reception (s, simulation time).
    pub t: f64,
    pub raw: RawDetection,
    /// False detection (not from the tag).
    pub false_detection: bool,
    /// True range (m) and signed relative bearing (rad) of the tag at the ping.
    pub true_range_m: f64,
    pub true_bearing: f64,
}

/// One vehicle's receiver.
#[derive(Debug, Clone)]
pub struct ReceiverModel {
    config: ReceiverModelConfig,
    rng: ChaCha8Rng,
    last_detection: Option<f64>,
}

impl ReceiverModel {
    pub fn new(config: ReceiverModelConfig) -> Result<ReceiverModel, ReceiverModelConfigError> {
        config.validate()?;
        Ok(ReceiverModel {
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            last_detection: None,
            config,
        })
    }

    pub fn config(&self) -> &ReceiverModelConfig {
        &self.config
    }

    /// A ping at `t` from the tag at `animal` heard by the vehicle at `vehicle`: the receiver's
    /// line, if it gives one.
    pub fn on_ping(
        &mut self,
        t: f64,
        vehicle: ObserverPose,
        animal: [f64; 2],
    ) -> Option<RawDetection> {
        self.on_ping_with_truth(t, vehicle, animal).map(|d| d.raw)
    }

    /// [`ReceiverModel::on_ping`] with the truth behind the detection.
    pub fn on_ping_with_truth(
        &mut self,
        t: f64,
        vehicle: ObserverPose,
        animal: [f64; 2],
    ) -> Option<SimDetection> {
        let c = &self.config;
        let (dx, dy) = (animal[0] - vehicle.x, animal[1] - vehicle.y);
        let r = dx.hypot(dy);
        let true_bearing = wrap_pi(dy.atan2(dx) - vehicle.yaw);
        // the draws happen whatever the outcome, so one ping's fate does not shift the next's
        let detect: f64 = self.rng.random();
        let falsely: f64 = self.rng.random();
        let false_bearing: f64 = self.rng.random();
        let false_range: f64 = self.rng.random();
        let n_bearing: f64 = self.rng.sample(StandardNormal);
        let n_range: f64 = self.rng.sample(StandardNormal);
        let n_snr: f64 = self.rng.sample(StandardNormal);
        if !(r.is_finite() && t.is_finite() && true_bearing.is_finite()) {
            return None;
        }
        if self
            .last_detection
            .is_some_and(|last| t - last < c.dead_time_s)
        {
            return None;
        }
        let (bearing, range, false_detection) = if detect < c.detection_probability(r) {
            let b = wrap_pi(true_bearing + c.bearing_sigma * n_bearing).abs();
            (b, r + c.range_sigma_m * n_range, false)
        } else if falsely < c.false_detection_probability {
            (PI * false_bearing, c.max_range_m * false_range, true)
        } else {
            return None;
        };
        let step = c.bearing_step_deg;
        let bearing_deg = ((bearing.to_degrees() / step).round() * step).clamp(0.0, 180.0);
        let range = range.max(0.0);
        let t_rx = t + range / SOUND_SPEED_MPS;
        let (time, date) = sim_utc(t_rx);
        let snr = c.source_level_db - 20.0 * range.max(1.0).log10() + n_snr;
        self.last_detection = Some(t_rx);
        Some(SimDetection {
            t: t_rx,
            raw: RawDetection {
                time,
                date,
                tag: c.tag,
                bearing_deg: tenths(bearing_deg),
                range_m: c.range.then(|| tenths(range)),
                snr_db: Some(tenths(snr.clamp(-100.0, 200.0))),
            },
            false_detection,
            true_range_m: r,
            true_bearing,
        })
    }
}

/// Rounded to the wire's one decimal, so a detection survives formatting unchanged.
fn tenths(v: f64) -> f64 {
    (v * 10.0).round() / 10.0
}
