//! The rough field's world-model terms (pure, seeded): errors whose structure the executive's EKF
//! does not share. A compass deviation that turns with the heading, GPS error that wanders, jumps
//! and drops out, a latency that jitters, a current that gusts and changes across the site, fins
//! with a deadband and uneven stops the actuator map lacks, and waves that yaw the vehicle.
//!
//! Each term is one table of `[vehicle.model]` (a `--sim-model` file's top level), off when
//! absent, so every existing world is unchanged. Each term draws from its own random stream, so
//! switching one on changes no other's draws.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use super::vehicle::{ModelError, ModelParams};

/// A compass swing's deviation curve (deg, clockwise positive, as compass degrees are): at true
/// heading h (deg clockwise from north) the compass reads h + A + B sin h + C cos h + D sin 2h +
/// E cos 2h. B and C are the one-cycle (semicircular, hard-iron) terms, D and E the two-cycle
/// (quadrantal, soft-iron) ones; A adds to `compass_deviation_deg`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CompassSwing {
    pub a_deg: f64,
    pub b_deg: f64,
    pub c_deg: f64,
    pub d_deg: f64,
    pub e_deg: f64,
}

impl CompassSwing {
    /// The five coefficients A..E (deg).
    pub fn coefficients_deg(&self) -> [f64; 5] {
        [self.a_deg, self.b_deg, self.c_deg, self.d_deg, self.e_deg]
    }

    /// The deviation (deg) at true heading `heading_deg` (clockwise from north).
    pub fn deviation_deg(&self, heading_deg: f64) -> f64 {
        harmonic_deviation_deg(&self.coefficients_deg(), heading_deg)
    }
}

/// A + B sin h + C cos h + D sin 2h + E cos 2h (deg) at heading `heading_deg`.
pub fn harmonic_deviation_deg(coefficients_deg: &[f64; 5], heading_deg: f64) -> f64 {
    let h = heading_deg.to_radians();
    let [a, b, c, d, e] = *coefficients_deg;
    a + b * h.sin() + c * h.cos() + d * (2.0 * h).sin() + e * (2.0 * h).cos()
}

/// The slow part of the GPS error: a first-order Gauss-Markov bias on each of east and north,
/// stationary from the start.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GpsBias {
    /// The bias's standard deviation on each axis (m).
    pub sigma_m: f64,
    /// Its correlation time (s).
    pub tau_s: f64,
}

/// Multipath: a fix jumps by about `jump_m` in a random direction, and the jump stays on the
/// fixes of the next `duration_s`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GpsMultipath {
    /// Chance that a fix starts a jump (when none is on).
    pub probability: f64,
    /// The jump's mean size (m); each is drawn uniformly from half to one and a half of it.
    pub jump_m: f64,
    /// How long a jump lasts (s).
    pub duration_s: f64,
}

/// Short dropouts: a fix starts an outage with this chance, and no fix comes for `duration_s`
/// (the last one stays, as with a `gps_dropout` fault).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GpsDropouts {
    pub probability: f64,
    pub duration_s: f64,
}

/// Latency jitter: each fix is reported a uniform draw from [0, `max_s`) after the latency.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LatencyJitter {
    pub max_s: f64,
}

/// Gusts: a first-order Gauss-Markov part of the current on each of east and north.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurrentGusts {
    pub sigma_mps: f64,
    pub tau_s: f64,
}

/// The current across the site: it changes with position by `per_s` (1/s),
/// [[d east / d x, d east / d y], [d north / d x, d north / d y]], from `current_mps` at the
/// frame's origin.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurrentGradient {
    pub per_s: [[f64; 2]; 2],
}

/// The true fins, beyond the actuator map: a deflection within `deadband_counts` of neutral does
/// nothing and one beyond it that much less, and the fin stops at `max_negative_counts` below
/// neutral and `max_positive_counts` above (each fin, before the two are averaged).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fins {
    pub deadband_counts: f64,
    pub max_negative_counts: f64,
    pub max_positive_counts: f64,
}

impl Fins {
    /// The deflection (counts) the fin really gives for `counts` commanded.
    pub fn effective(&self, counts: f64) -> f64 {
        let past = (counts.abs() - self.deadband_counts).max(0.0);
        (past * counts.signum()).clamp(-self.max_negative_counts, self.max_positive_counts)
    }
}

/// Waves yawing the vehicle: three sinusoids at 0.8, 1 and 1.25 times `period_s`, random phases,
/// together of standard deviation `sigma_deg` on the true heading.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaveYaw {
    pub sigma_deg: f64,
    pub period_s: f64,
}

/// The first number out of range, with its key.
struct Check {
    first: Option<ModelError>,
}

impl Check {
    fn new() -> Check {
        Check { first: None }
    }

    fn fail(&mut self, key: &'static str, value: f64, what: &'static str) {
        if self.first.is_none() {
            self.first = Some(ModelError::Bad { key, value, what });
        }
    }

    fn non_negative(&mut self, key: &'static str, value: f64) -> &mut Check {
        if !(value.is_finite() && value >= 0.0) {
            self.fail(key, value, ">= 0");
        }
        self
    }

    fn positive(&mut self, key: &'static str, value: f64) -> &mut Check {
        if !(value.is_finite() && value > 0.0) {
            self.fail(key, value, "> 0");
        }
        self
    }

    fn finite(&mut self, key: &'static str, value: f64) -> &mut Check {
        if !value.is_finite() {
            self.fail(key, value, "finite");
        }
        self
    }

    fn probability(&mut self, key: &'static str, value: f64) -> &mut Check {
        if !(0.0..=1.0).contains(&value) {
            self.fail(key, value, "a probability in [0, 1]");
        }
        self
    }

    fn half_turn(&mut self, key: &'static str, value: f64) -> &mut Check {
        if !(value.is_finite() && value.abs() <= 180.0) {
            self.fail(key, value, "finite and within +-180");
        }
        self
    }

    fn done(&mut self) -> Result<(), ModelError> {
        self.first.take().map_or(Ok(()), Err)
    }
}

/// Checks every rough term of `p` (`model.<table>.<key> = value must be ...`).
pub(crate) fn validate(p: &ModelParams) -> Result<(), ModelError> {
    let mut c = Check::new();
    if let Some(s) = &p.compass_swing {
        c.half_turn("compass_swing.a_deg", s.a_deg)
            .half_turn("compass_swing.b_deg", s.b_deg)
            .half_turn("compass_swing.c_deg", s.c_deg)
            .half_turn("compass_swing.d_deg", s.d_deg)
            .half_turn("compass_swing.e_deg", s.e_deg);
    }
    if let Some(b) = &p.gps_bias {
        c.non_negative("gps_bias.sigma_m", b.sigma_m)
            .positive("gps_bias.tau_s", b.tau_s);
    }
    if let Some(m) = &p.gps_multipath {
        c.probability("gps_multipath.probability", m.probability)
            .non_negative("gps_multipath.jump_m", m.jump_m)
            .non_negative("gps_multipath.duration_s", m.duration_s);
    }
    if let Some(d) = &p.gps_dropouts {
        c.probability("gps_dropouts.probability", d.probability)
            .non_negative("gps_dropouts.duration_s", d.duration_s);
    }
    if let Some(j) = &p.gps_latency_jitter {
        c.non_negative("gps_latency_jitter.max_s", j.max_s);
    }
    if let Some(g) = &p.current_gusts {
        c.non_negative("current_gusts.sigma_mps", g.sigma_mps)
            .positive("current_gusts.tau_s", g.tau_s);
    }
    if let Some(g) = &p.current_gradient {
        for v in g.per_s.iter().flatten() {
            c.finite("current_gradient.per_s", *v);
        }
    }
    if let Some(f) = &p.fins {
        c.non_negative("fins.deadband_counts", f.deadband_counts)
            .positive("fins.max_negative_counts", f.max_negative_counts)
            .positive("fins.max_positive_counts", f.max_positive_counts);
    }
    if let Some(w) = &p.wave_yaw {
        c.non_negative("wave_yaw.sigma_deg", w.sigma_deg)
            .positive("wave_yaw.period_s", w.period_s);
    }
    c.done()
}

/// One random stream per term, each from the vehicle's seed and the term's own constant.
fn stream(seed: u64, term: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed ^ term)
}

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}

/// A first-order Gauss-Markov process on two axes, stationary from its first value.
#[derive(Debug, Clone)]
pub struct GaussMarkov {
    value: [f64; 2],
    sigma: f64,
    tau_s: f64,
    rng: ChaCha8Rng,
}

impl GaussMarkov {
    pub fn new(sigma: f64, tau_s: f64, mut rng: ChaCha8Rng) -> GaussMarkov {
        let value = [sigma * normal(&mut rng), sigma * normal(&mut rng)];
        GaussMarkov {
            value,
            sigma,
            tau_s,
            rng,
        }
    }

    pub fn value(&self) -> [f64; 2] {
        self.value
    }

    /// Moves the process on by `dt` (s): exact discretisation, so the spread stays `sigma`.
    pub fn step(&mut self, dt: f64) -> [f64; 2] {
        let phi = (-dt / self.tau_s).exp();
        let kick = self.sigma * (1.0 - phi * phi).max(0.0).sqrt();
        for v in &mut self.value {
            *v = phi * *v + kick * normal(&mut self.rng);
        }
        self.value
    }
}

/// The processes behind the rough terms of one vehicle.
#[derive(Debug, Clone)]
pub struct RoughState {
    compass_swing: Option<CompassSwing>,
    gps_multipath: Option<GpsMultipath>,
    gps_dropouts: Option<GpsDropouts>,
    gps_latency_jitter: Option<LatencyJitter>,
    current_gradient: Option<CurrentGradient>,
    fins: Option<Fins>,
    gps_bias: Option<GaussMarkov>,
    gusts: Option<GaussMarkov>,
    multipath_rng: ChaCha8Rng,
    /// The jump on until this validity time, and its offset (m).
    multipath: Option<(f64, [f64; 2])>,
    dropout_rng: ChaCha8Rng,
    /// No fixes with validity times before this.
    dropout_until: f64,
    jitter_rng: ChaCha8Rng,
    /// The three wave components: (angular frequency, phase), and their common amplitude (rad).
    waves: [(f64, f64); 3],
    wave_amplitude: f64,
}

impl RoughState {
    /// The processes of `p`'s rough terms, seeded from the vehicle's `seed`.
    pub fn new(p: &ModelParams, seed: u64) -> RoughState {
        let gps_bias = p
            .gps_bias
            .map(|b| GaussMarkov::new(b.sigma_m, b.tau_s, stream(seed, 0xB1A5_0001)));
        let gusts = p
            .current_gusts
            .map(|g| GaussMarkov::new(g.sigma_mps, g.tau_s, stream(seed, 0x6057_0002)));
        let mut wave_rng = stream(seed, 0x3A7E_0003);
        let (mut waves, mut wave_amplitude) = ([(0.0, 0.0); 3], 0.0);
        if let Some(w) = p.wave_yaw {
            for (k, scale) in [0.8, 1.0, 1.25].into_iter().enumerate() {
                let phase = wave_rng.random_range(0.0..std::f64::consts::TAU);
                waves[k] = (std::f64::consts::TAU / (scale * w.period_s), phase);
            }
            // three equal sinusoids of amplitude a have variance 3 a^2 / 2
            wave_amplitude = w.sigma_deg.to_radians() * (2.0f64 / 3.0).sqrt();
        }
        RoughState {
            compass_swing: p.compass_swing,
            gps_multipath: p.gps_multipath,
            gps_dropouts: p.gps_dropouts,
            gps_latency_jitter: p.gps_latency_jitter,
            current_gradient: p.current_gradient,
            fins: p.fins,
            gps_bias,
            gusts,
            multipath_rng: stream(seed, 0x3017_0004),
            multipath: None,
            dropout_rng: stream(seed, 0xD809_0005),
            dropout_until: f64::NEG_INFINITY,
            jitter_rng: stream(seed, 0x7177_0006),
            waves,
            wave_amplitude,
        }
    }

    /// The swing's deviation (deg) at true heading `heading_deg`; 0 without one.
    pub fn swing_deg(&self, heading_deg: f64) -> f64 {
        self.compass_swing
            .map_or(0.0, |s| s.deviation_deg(heading_deg))
    }

    /// How late after the latency the next fix is reported (s): 0 without jitter.
    pub fn next_jitter(&mut self) -> f64 {
        match self.gps_latency_jitter {
            Some(j) if j.max_s > 0.0 => self.jitter_rng.random_range(0.0..j.max_s),
            _ => 0.0,
        }
    }

    /// One due fix, valid at `t_valid`, fix period `period_s`: `None` when a dropout loses it,
    /// else the error the rough terms add to it (m, [east, north]). Every stream draws for every
    /// due fix, so what one term does leaves the others' draws alone.
    pub fn fix_error(&mut self, t_valid: f64, period_s: f64) -> Option<[f64; 2]> {
        let bias = self
            .gps_bias
            .as_mut()
            .map_or([0.0, 0.0], |b| b.step(period_s));
        let mut jump = [0.0, 0.0];
        if let Some(m) = self.gps_multipath {
            let start: f64 = self.multipath_rng.random();
            let size = m.jump_m * self.multipath_rng.random_range(0.5..1.5);
            let direction = self.multipath_rng.random_range(0.0..std::f64::consts::TAU);
            match self.multipath {
                Some((until, offset)) if t_valid < until => jump = offset,
                _ if start < m.probability => {
                    let offset = [size * direction.cos(), size * direction.sin()];
                    self.multipath = Some((t_valid + m.duration_s.max(1e-9), offset));
                    jump = offset;
                }
                _ => self.multipath = None,
            }
        }
        if let Some(d) = self.gps_dropouts {
            let start: f64 = self.dropout_rng.random();
            if t_valid < self.dropout_until {
                return None;
            }
            if start < d.probability {
                self.dropout_until = t_valid + d.duration_s;
                return None;
            }
        }
        Some([bias[0] + jump[0], bias[1] + jump[1]])
    }

    /// Moves the gusts on by `dt` (s).
    pub fn step_gusts(&mut self, dt: f64) {
        if let Some(g) = self.gusts.as_mut() {
            g.step(dt);
        }
    }

    /// What the gusts and the gradient add to the current at (x, y) now (m/s).
    pub fn current_change(&self, x: f64, y: f64) -> [f64; 2] {
        let gust = self.gusts.as_ref().map_or([0.0, 0.0], GaussMarkov::value);
        let spatial = self.current_gradient.map_or([0.0, 0.0], |g| {
            [
                g.per_s[0][0] * x + g.per_s[0][1] * y,
                g.per_s[1][0] * x + g.per_s[1][1] * y,
            ]
        });
        [gust[0] + spatial[0], gust[1] + spatial[1]]
    }

    /// The fin deflection (counts) the true fin gives for `counts` commanded.
    pub fn fin(&self, counts: f64) -> f64 {
        self.fins.map_or(counts, |f| f.effective(counts))
    }

    /// The yaw (rad) the waves add at time `t`; 0 without waves.
    pub fn wave_yaw(&self, t: f64) -> f64 {
        if self.wave_amplitude == 0.0 {
            return 0.0;
        }
        self.wave_amplitude
            * self
                .waves
                .iter()
                .map(|(w, phase)| (w * t + phase).sin())
                .sum::<f64>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::{quiet, Actuators, Pose, VehicleModel};
    use drivers::actuator::ActuatorMap;

    fn at_rest(params: ModelParams, yaw: f64, seed: u64) -> VehicleModel {
        let start = Pose {
            x: 0.0,
            y: 0.0,
            yaw,
        };
        VehicleModel::new(params, ActuatorMap::default(), start, 0.0, seed)
    }

    /// Every new fix of `seconds` of stepping at 0.05 s, with the time it appeared.
    fn fixes(m: &mut VehicleModel, seconds: f64) -> Vec<(f64, crate::vehicle::GpsFix)> {
        let mut out: Vec<(f64, crate::vehicle::GpsFix)> = Vec::new();
        for _ in 0..(seconds / 0.05).round() as usize {
            m.step(0.05);
            if let Some(f) = m.last_fix() {
                if out.last().is_none_or(|(_, last)| last.t_valid < f.t_valid) {
                    out.push((m.state().t, f));
                }
            }
        }
        out
    }

    fn mean_sd(values: &[f64]) -> (f64, f64) {
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
        (mean, var.sqrt())
    }

    #[test]
    fn the_compass_swing_reads_its_harmonic_curve_at_every_heading() {
        let swing = CompassSwing {
            a_deg: 1.0,
            b_deg: 4.0,
            c_deg: -3.0,
            d_deg: 1.5,
            e_deg: 1.0,
        };
        let params = ModelParams {
            compass_deviation_deg: 2.0,
            compass_swing: Some(swing),
            ..quiet()
        };
        for k in 0..24 {
            let heading_deg = 15.0 * k as f64;
            let yaw = estimation::heading::wrap_pi((90.0 - heading_deg).to_radians());
            let mut m = at_rest(params.clone(), yaw, 1);
            let h = heading_deg.to_radians();
            let expected =
                2.0 + 1.0 + 4.0 * h.sin() - 3.0 * h.cos() + 1.5 * (2.0 * h).sin() + (2.0 * h).cos();
            let read = estimation::heading::angle_diff(yaw, m.measure_yaw()).to_degrees();
            assert!(
                (read - expected).abs() < 1e-9,
                "at {heading_deg} deg: {read} against {expected}"
            );
        }
        // east: one cycle's B at sin 90 = 1, two cycles' E at cos 180 = -1
        assert!((swing.deviation_deg(90.0) - (1.0 + 4.0 - 1.0)).abs() < 1e-12);
    }

    #[test]
    fn the_gps_bias_wanders_with_its_sigma_and_correlation_time() {
        let params = ModelParams {
            gps_bias: Some(GpsBias {
                sigma_m: 1.0,
                tau_s: 60.0,
            }),
            ..quiet()
        };
        let (mut errors, mut lag10) = (Vec::new(), Vec::new());
        for seed in 0..20 {
            let mut m = at_rest(params.clone(), 0.0, seed);
            let e: Vec<f64> = fixes(&mut m, 1200.0).iter().map(|(_, f)| f.x).collect();
            lag10.extend(e.windows(11).map(|w| w[0] * w[10]));
            errors.extend(e);
        }
        let (mean, sd) = mean_sd(&errors);
        let correlation = lag10.iter().sum::<f64>() / lag10.len() as f64 / (sd * sd);
        eprintln!("bias: mean {mean:.3} m, sd {sd:.3} m, lag-10 s correlation {correlation:.3} (exp(-1/6) = 0.846)");
        // 20 seeds of 1200 s, 400 correlation times: the sd's own spread is about 1 / sqrt(2 * 400)
        // = 0.035 m. Measured (seeds 0-19): sd 1.043 m, mean 0.144 m, correlation 0.877.
        assert!((sd - 1.0).abs() < 0.15, "sd {sd}");
        assert!(mean.abs() < 0.2, "mean {mean}");
        assert!(
            (correlation - (-10.0f64 / 60.0).exp()).abs() < 0.05,
            "{correlation}"
        );
    }

    #[test]
    fn multipath_jumps_are_rare_metres_big_and_last_their_duration() {
        let jump = GpsMultipath {
            probability: 0.01,
            jump_m: 4.0,
            duration_s: 5.0,
        };
        let params = ModelParams {
            gps_multipath: Some(jump),
            ..quiet()
        };
        let (mut jumped, mut total, mut runs) = (0usize, 0usize, Vec::new());
        for seed in 0..20 {
            let mut m = at_rest(params.clone(), 0.0, seed);
            let mut run = 0usize;
            for (_, f) in fixes(&mut m, 2000.0) {
                let size = f.x.hypot(f.y);
                total += 1;
                if size > 1e-9 {
                    assert!((2.0..=6.0).contains(&size), "a jump of {size} m");
                    jumped += 1;
                    run += 1;
                } else if run > 0 {
                    runs.push(run);
                    run = 0;
                }
            }
        }
        let fraction = jumped as f64 / total as f64;
        eprintln!(
            "multipath: {fraction:.4} of fixes jumped, runs {:?}",
            &runs[..runs.len().min(12)]
        );
        // a jump covers 5 fixes, and one starts on 1 % of the others: 5 p / (1 + 5 p) = 0.048;
        // measured 0.0478 (seeds 0-19, 40000 fixes, about 400 jumps: a 5 % spread)
        assert!((0.03..0.07).contains(&fraction), "{fraction}");
        assert!(runs.iter().all(|&r| r % 5 == 0), "{runs:?}");
    }

    #[test]
    fn dropouts_lose_every_fix_for_their_duration() {
        let params = ModelParams {
            gps_dropouts: Some(GpsDropouts {
                probability: 0.02,
                duration_s: 3.0,
            }),
            ..quiet()
        };
        let (mut got, mut gaps) = (0usize, Vec::new());
        for seed in 0..20 {
            let mut m = at_rest(params.clone(), 0.0, seed);
            let fs = fixes(&mut m, 2000.0);
            got += fs.len();
            gaps.extend(fs.windows(2).map(|w| w[1].1.t_valid - w[0].1.t_valid));
        }
        let lost = 1.0 - got as f64 / (20.0 * 2000.0);
        let longest = gaps.iter().cloned().fold(0.0, f64::max);
        eprintln!("dropouts: {lost:.4} of fixes lost, longest gap {longest} s");
        // each outage loses 3 fixes; one starts on 2 % of the fixes taken: 3 p / (1 + 2 p) = 0.058;
        // measured 0.054 (seeds 0-19, about 700 outages: a 4 % spread), longest gap 7 s (two in a row)
        assert!((0.04..0.08).contains(&lost), "{lost}");
        assert!(
            gaps.iter().all(|g| (g - 1.0).abs() < 1e-6 || g > &3.5),
            "{gaps:?}"
        );
    }

    #[test]
    fn latency_jitter_reports_each_fix_late_within_its_bound() {
        let params = ModelParams {
            gps_latency_jitter: Some(LatencyJitter { max_s: 0.5 }),
            ..quiet()
        };
        let mut late = Vec::new();
        for seed in 0..10 {
            let mut m = at_rest(params.clone(), 0.0, seed);
            for (seen, f) in fixes(&mut m, 600.0) {
                let jitter = f.t_reported - f.t_valid - 1.0;
                assert!((0.0..0.5).contains(&jitter), "{jitter}");
                // not seen before it is reported, and within the step after
                assert!(seen >= f.t_reported - 1e-9 && seen < f.t_reported + 0.05 + 1e-9);
                late.push(jitter);
            }
        }
        let (mean, sd) = mean_sd(&late);
        eprintln!("jitter: mean {mean:.4} s, sd {sd:.4} s (uniform: 0.25, 0.144)");
        // ~6000 draws: the mean's sd is 0.144 / 77 = 0.002; measured mean 0.2494 s, sd 0.1437 s
        assert!((mean - 0.25).abs() < 0.01 && (sd - 0.144).abs() < 0.01);
    }

    #[test]
    fn gusts_move_the_current_with_their_sigma() {
        let params = ModelParams {
            current_mps: [0.04, 0.03],
            current_gusts: Some(CurrentGusts {
                sigma_mps: 0.03,
                tau_s: 30.0,
            }),
            ..quiet()
        };
        let mut east = Vec::new();
        for seed in 0..20 {
            let mut m = at_rest(params.clone(), 0.0, seed);
            for k in 0..12000 {
                m.step(0.05);
                if k % 20 == 0 {
                    east.push(m.current_now()[0]);
                }
            }
        }
        let (mean, sd) = mean_sd(&east);
        eprintln!("gusts: east mean {mean:.4} m/s, sd {sd:.4} m/s");
        // 20 seeds of 600 s, 400 correlation times: the sd's spread about 3.5 %, the mean's
        // 0.0015 m/s; measured sd 0.0294, mean 0.0411 m/s
        assert!((sd - 0.03).abs() < 0.003, "sd {sd}");
        assert!((mean - 0.04).abs() < 0.01, "mean {mean}");
    }

    #[test]
    fn the_current_changes_across_the_site() {
        let params = ModelParams {
            current_mps: [0.04, 0.03],
            current_gradient: Some(CurrentGradient {
                per_s: [[2e-4, 0.0], [0.0, -1e-4]],
            }),
            ..quiet()
        };
        let start = Pose {
            x: 100.0,
            y: 50.0,
            yaw: 0.0,
        };
        let m = VehicleModel::new(params, ActuatorMap::default(), start, 0.0, 1);
        let [ce, cn] = m.current_now();
        assert!(
            (ce - 0.06).abs() < 1e-12 && (cn - 0.025).abs() < 1e-12,
            "{ce} {cn}"
        );
    }

    #[test]
    fn fins_have_a_deadband_and_uneven_stops_the_map_lacks() {
        let fins = Fins {
            deadband_counts: 3.0,
            max_negative_counts: 30.0,
            max_positive_counts: 45.0,
        };
        let params = ModelParams {
            fins: Some(fins),
            ..quiet()
        };
        let map = ActuatorMap::default();
        let n = i32::from(Actuators::NEUTRAL_BYTE);
        for (offset, counts) in [
            (2, 0.0),
            (-3, 0.0),
            (20, 17.0),
            (-20, -17.0),
            (50, 45.0),
            (-50, -30.0),
        ] {
            let start = Pose {
                x: 0.0,
                y: 0.0,
                yaw: 0.0,
            };
            let mut m = VehicleModel::new(params.clone(), map.clone(), start, 0.0, 1);
            m.set_actuators(Actuators::with_motor_and_fin(189, (n + offset) as u8));
            for _ in 0..1200 {
                m.step(0.05);
            }
            let expected = map.turn.turn_rate_for_deflection(counts, m.state().v);
            assert!(
                (m.state().omega - expected).abs() < 1e-4,
                "fin {offset}: {} against {expected}",
                m.state().omega
            );
        }
    }

    #[test]
    fn waves_yaw_the_vehicle_with_their_sigma() {
        let params = ModelParams {
            wave_yaw: Some(WaveYaw {
                sigma_deg: 3.0,
                period_s: 6.0,
            }),
            ..quiet()
        };
        let mut spreads = Vec::new();
        for seed in 0..10 {
            let mut m = at_rest(params.clone(), 0.0, seed);
            let mut yaw = Vec::new();
            for _ in 0..12000 {
                m.step(0.05);
                yaw.push(m.state().yaw.to_degrees());
            }
            spreads.push(mean_sd(&yaw).1);
        }
        eprintln!("waves: yaw sd over 600 s per seed {spreads:.3?}");
        // three sinusoids over 600 s (80-125 periods each): measured 3.000 deg on every seed
        assert!(
            spreads.iter().all(|s| (s - 3.0).abs() < 0.15),
            "{spreads:?}"
        );
    }

    #[test]
    fn terms_at_zero_change_nothing_and_one_term_leaves_the_others_draws() {
        let plain = ModelParams::default();
        let zero = ModelParams {
            compass_swing: Some(CompassSwing::default()),
            gps_bias: Some(GpsBias {
                sigma_m: 0.0,
                tau_s: 10.0,
            }),
            gps_multipath: Some(GpsMultipath {
                probability: 0.0,
                jump_m: 5.0,
                duration_s: 5.0,
            }),
            gps_dropouts: Some(GpsDropouts {
                probability: 0.0,
                duration_s: 5.0,
            }),
            gps_latency_jitter: Some(LatencyJitter { max_s: 0.0 }),
            current_gusts: Some(CurrentGusts {
                sigma_mps: 0.0,
                tau_s: 10.0,
            }),
            current_gradient: Some(CurrentGradient {
                per_s: [[0.0; 2]; 2],
            }),
            fins: Some(Fins {
                deadband_counts: 0.0,
                max_negative_counts: 127.0,
                max_positive_counts: 127.0,
            }),
            wave_yaw: Some(WaveYaw {
                sigma_deg: 0.0,
                period_s: 6.0,
            }),
            ..plain.clone()
        };
        let run = |params: ModelParams| {
            let mut m = at_rest(params, 0.3, 9);
            m.set_actuators(Actuators::with_motor_and_fin(170, 140));
            let mut out = Vec::new();
            for _ in 0..400 {
                m.step(0.05);
                out.push((m.last_fix(), m.measure_yaw(), m.state()));
            }
            out
        };
        assert_eq!(run(plain.clone()), run(zero));
        // dropouts on: every fix that comes is the one the plain model made
        let dropping = ModelParams {
            gps_dropouts: Some(GpsDropouts {
                probability: 0.2,
                duration_s: 2.0,
            }),
            ..plain.clone()
        };
        let mut all = at_rest(plain, 0.0, 4);
        let mut some = at_rest(dropping, 0.0, 4);
        let (all, some) = (fixes(&mut all, 300.0), fixes(&mut some, 300.0));
        assert!(
            some.len() < all.len() * 9 / 10,
            "{} of {}",
            some.len(),
            all.len()
        );
        for (_, f) in &some {
            assert!(
                all.iter().any(|(_, g)| g == f),
                "{f:?} is not the plain model's"
            );
        }
    }

    #[test]
    fn bad_terms_are_refused_with_their_key_and_value() {
        let read = |text: &str| -> Result<ModelParams, String> {
            let p: ModelParams = toml::from_str(text).map_err(|e| e.to_string())?;
            p.validate().map_err(|e| e.to_string())?;
            Ok(p)
        };
        let err = read("[gps_bias]\nsigma_m = 1.0\ntau_s = 60.0\nsigma = 2.0\n").unwrap_err();
        assert!(err.contains("unknown field `sigma`"), "{err}");
        let err = read("[wave_yaw]\nsigma_deg = 1.0\n").unwrap_err();
        assert!(err.contains("missing field `period_s`"), "{err}");
        let err = read("[gps_bias]\nsigma_m = -1.0\ntau_s = 60.0\n").unwrap_err();
        assert_eq!(err, "model.gps_bias.sigma_m = -1 must be >= 0");
        let err = read("[gps_multipath]\nprobability = 0.01\njump_m = nan\nduration_s = 5.0\n")
            .unwrap_err();
        assert_eq!(err, "model.gps_multipath.jump_m = NaN must be >= 0");
        let err = read("[gps_dropouts]\nprobability = 1.5\nduration_s = 2.0\n").unwrap_err();
        assert_eq!(
            err,
            "model.gps_dropouts.probability = 1.5 must be a probability in [0, 1]"
        );
        let err = read("[current_gusts]\nsigma_mps = 0.02\ntau_s = 0.0\n").unwrap_err();
        assert_eq!(err, "model.current_gusts.tau_s = 0 must be > 0");
        let err = read("[compass_swing]\nb_deg = 200.0\n").unwrap_err();
        assert_eq!(
            err,
            "model.compass_swing.b_deg = 200 must be finite and within +-180"
        );
        assert!(read("[compass_swing]\nb_deg = 4.0\n[fins]\ndeadband_counts = 2.0\nmax_negative_counts = 40.0\nmax_positive_counts = 50.0\n").is_ok());
    }

    #[test]
    fn the_rough_field_reads_with_every_term_on() {
        let text = include_str!("../../configs/uvc-sim-model-field-rough.toml");
        let p: ModelParams = toml::from_str(text).expect("the rough field reads");
        p.validate()
            .expect("the rough field's numbers are in range");
        let on = [
            p.compass_swing.is_some(),
            p.gps_bias.is_some(),
            p.gps_multipath.is_some(),
            p.gps_dropouts.is_some(),
            p.gps_latency_jitter.is_some(),
            p.current_gusts.is_some(),
            p.current_gradient.is_some(),
            p.fins.is_some(),
            p.wave_yaw.is_some(),
        ];
        assert!(on.iter().all(|&o| o), "{on:?}");
        // and writes back as it reads (the lab passes models on as TOML)
        let back: ModelParams = toml::from_str(&toml::to_string(&p).unwrap()).unwrap();
        assert_eq!(back, p);
    }
}
