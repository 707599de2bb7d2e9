//! Actuator calibration (paper sec. 3): speed and turn rate at held motor / yaw-fin settings, and
//! the linear maps v -> motor and (motor, omega) -> yaw fin fitted to them.
//!
//! Method. The logged commands are cut into stretches where (motor, yaw fin) stayed the same. The
//! first `settle_s` seconds of each stretch are dropped (the vehicle needs ~3 s of actuation lag plus
//! its speed and turn-rate time constants to reach steady state). For a lag T in 1..=8 fixes, v is
//! the secant |p_k - p_(k-T)| / (t_k - t_(k-T)) and omega the heading secant
//! (yaw_k - yaw_(k-T)) / (t_k - t_(k-T)) (yaw unwrapped, headings interpolated to fix times), both
//! averaged over the stretch: one (motor, fin, v, omega) point per stretch. A secant across a turn
//! is a chord, shorter than the arc travelled: v is corrected by (phi/2)/sin(phi/2), phi the yaw
//! turned over the secant (exact on a circle), so a large T does not bias v low. The paper writes "between
//! t-1 and t-T"; with T = 1 that would be no secant at all, so we read it as the fixes T apart.
//! Each map is fitted by least squares for every T and the T with the best r^2 is kept, per map.
//!
//! Timing ([`Timing`]): the GPS latency relative to the compass (estimation::latency, from the
//! fixes at their receive times) and the actuation lags (the step responses at the setting
//! changes, [`lags`]), written as the `[executive]` keys `fix_latency_s` and `lag_compensation_s`.

use drivers::actuator::{ActuatorMap, SpeedMap, TurnMap};

pub mod lags;
mod timing;
use message_text::Num;
use thiserror::Error;
pub use timing::{
    calibration_latency_options, deviation_curve_deg, pooled_timing, ExecutiveSection,
    ExecutiveTiming, Timing,
};

/// How stretches are found and used.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationOptions {
    /// Seconds dropped at the start of each stretch while the vehicle settles (default 12 s: four
    /// time constants of the Iver2's ~3 s actuation lag).
    pub settle_s: f64,
    /// Fewest fixes a stretch needs after settling (must exceed the largest T).
    pub min_fixes: usize,
    /// Largest secant lag T tried (the paper: 8).
    pub max_lag: usize,
}

impl Default for CalibrationOptions {
    fn default() -> Self {
        CalibrationOptions {
            settle_s: 12.0,
            min_fixes: 12,
            max_lag: 8,
        }
    }
}

/// A logged command: the motor and yaw-fin values sent at time `t` (s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setting {
    pub t: f64,
    pub motor: f64,
    pub fin: f64,
}

/// A position fix in ENU metres at its time of validity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fix {
    pub t: f64,
    pub x: f64,
    pub y: f64,
}

/// A heading (yaw, rad, counter-clockwise from east) at its time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Heading {
    pub t: f64,
    pub yaw: f64,
}

/// A time span over which the setting was held, with the fixes (after settling) inside it.
#[derive(Debug, Clone, PartialEq)]
pub struct Stretch {
    pub motor: f64,
    pub fin: f64,
    pub start: f64,
    pub end: f64,
    pub fixes: Vec<Fix>,
    /// Unwrapped yaw at each fix's time.
    pub yaws: Vec<f64>,
}

/// A stretch's mean speed and turn rate for one lag T.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StretchVelocity {
    pub motor: f64,
    pub fin: f64,
    pub v: f64,
    pub omega: f64,
    /// Secants averaged.
    pub secants: usize,
}

/// Least r^2 of a fit whose map is written: 0.9. Below it the held settings explain less than
/// 90 % of the variance of what the vehicle did (too few stretches, a current, a setting that was
/// not held): a map from it would steer by noise. `circum calibrate --accept-low-r2` writes it
/// anyway, flagged in the TOML.
pub const MIN_R2: f64 = 0.9;

/// A fitted linear map y = c0 + c1 x1 + c2 x2 + ...
#[derive(Debug, Clone, PartialEq)]
pub struct LinearFit {
    pub coefficients: Vec<f64>,
    pub r2: f64,
    /// The secant lag (fixes) that gave the best r^2.
    pub lag: usize,
    /// Points fitted (one per stretch).
    pub points: usize,
    /// Secants behind the points.
    pub secants: usize,
}

/// The fits.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// motor = c0 + c1 v (the paper's v -> u_v).
    pub motor_from_speed: LinearFit,
    /// fin = c0 + c1 motor + c2 omega (the paper's (u_v, omega) -> u_omega, literally linear).
    pub fin_from_motor_and_turn_rate: LinearFit,
    /// fin = c0 + c1 omega / v (v = the speed the motor value gives): the shape of the vehicle's
    /// turn map (turn rate proportional to fin deflection times speed), which the TOML carries.
    pub fin_from_turn_per_speed: LinearFit,
    /// Usable stretches.
    pub stretches: usize,
    /// The per-stretch points at the speed fit's lag.
    pub points: Vec<StretchVelocity>,
    /// Highest and lowest stretch speed seen (m/s): the range the speed map is known over.
    pub speed_range: (f64, f64),
    /// Motor settings past the top speed, left out of the speed map ([`saturated_motors`]).
    pub saturated_motors: Vec<f64>,
}

/// The executive's and the simulator's actuator-map TOML (`[actuator.speed]`, `[actuator.turn]`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ActuatorSection {
    pub actuator: ActuatorMap,
}

/// Facts the fits cannot identify (no run reaches them): taken as given.
#[derive(Debug, Clone, PartialEq)]
pub struct MapAssumptions {
    /// Motor byte of no thrust and the deadband around it (the line is anchored past it).
    pub motor_neutral: u8,
    pub motor_deadband: u8,
    pub max_reverse_mps: f64,
    /// Fin travel and turn-rate cap.
    pub fin_max_counts: u8,
    pub max_rate_radps: f64,
}

impl Default for MapAssumptions {
    /// The Iver2's: 0x80 neutral, 10 counts deadband, 0.5 m/s astern, 60 counts of fin, 0.4 rad/s.
    fn default() -> Self {
        MapAssumptions {
            motor_neutral: 0x80,
            motor_deadband: 10,
            max_reverse_mps: 0.5,
            fin_max_counts: 60,
            max_rate_radps: 0.4,
        }
    }
}

impl Calibration {
    /// The actuator maps the fits give. The speed line motor = c0 + c1 v becomes
    /// mps_per_count = 1 / c1 and start_mps = the speed at the first byte past the deadband;
    /// max_mps is the fastest stretch seen (the map is not extrapolated beyond what was measured).
    /// The turn line fin = c0 + c1 omega / v becomes neutral = c0 and rad_per_count_per_mps = 1 / c1.
    pub fn actuator_section(&self, assume: &MapAssumptions) -> ActuatorSection {
        let c = &self.motor_from_speed.coefficients;
        let first_forward =
            f64::from(assume.motor_neutral) + f64::from(assume.motor_deadband) + 1.0;
        let start_mps = ((first_forward - c[0]) / c[1]).max(0.0);
        let t = &self.fin_from_turn_per_speed.coefficients;
        ActuatorSection {
            actuator: ActuatorMap {
                speed: SpeedMap {
                    neutral: assume.motor_neutral,
                    deadband: assume.motor_deadband,
                    start_mps,
                    mps_per_count: 1.0 / c[1],
                    max_mps: self.speed_range.1.max(start_mps),
                    max_reverse_mps: assume.max_reverse_mps,
                },
                turn: TurnMap {
                    neutral: t[0].round().clamp(0.0, 255.0) as u8,
                    rad_per_count_per_mps: 1.0 / t[1],
                    max_counts: assume.fin_max_counts,
                    max_rate_radps: assume.max_rate_radps,
                },
            },
        }
    }
}

#[derive(Debug, Error, PartialEq)]
pub enum CalibrationError {
    #[error("no commands logged: calibration needs the motor and yaw-fin settings")]
    NoCommands,
    #[error("no headings logged: the turn rate comes from heading secants")]
    NoHeadings,
    #[error(
        "only {usable} usable stretches of held settings (of {found} found; each needs {min_fixes} fixes after {} s of settling); the {map} fit needs at least {needed} with distinct values",
        Num(*.settle_s)
    )]
    TooFewStretches {
        usable: usize,
        found: usize,
        min_fixes: usize,
        settle_s: f64,
        map: &'static str,
        needed: usize,
    },
    #[error("the {map} fit is degenerate: the settings do not vary enough ({points} points)")]
    Degenerate { map: &'static str, points: usize },
}

/// What one calibration log holds, in time order.
#[derive(Debug, Clone, Default)]
pub struct CalibrationLog {
    pub settings: Vec<Setting>,
    pub fixes: Vec<Fix>,
    pub headings: Vec<Heading>,
    /// The same fixes stamped with when they were logged (received), for the latency fit.
    pub received_fixes: Vec<Fix>,
    pub report: telemetry::read::ReadReport,
}

/// Reads the commanded settings (`$OMP` motor and the mean of the two yaw fins; any other command
/// ends a held setting), the fixes (ENU through the stored origin) and headings of a log.
pub fn read_calibration_log(
    path: impl AsRef<std::path::Path>,
    progress: bool,
) -> Result<CalibrationLog, crate::stats::StatsError> {
    use telemetry::{CommandKind, Telemetry as T};
    let path = path.as_ref();
    let mut reader = telemetry::read::LogReader::open(path)?;
    let bar = if progress {
        crate::stats::progress_bar(std::fs::metadata(path).map(|m| m.len()).unwrap_or(0))
    } else {
        indicatif::ProgressBar::hidden()
    };
    let origin = reader
        .info()
        .origin
        .as_ref()
        .map(|o| (o.lat_deg, o.lon_deg, o.alt_m));
    let mut converter = crate::stats::Converter::new(reader.name(), origin)?;
    let mut log = CalibrationLog::default();
    // (stamped time, log time) of the fixes not yet given back by the converter
    let mut receipts: Vec<(f64, f64)> = Vec::new();
    while let Some(message) = reader.next_message()? {
        bar.set_position(reader.bytes_read());
        let Ok(record) = message.telemetry() else {
            continue;
        };
        match &record {
            T::LocationFix(f) => receipts.push((f.timestamp.as_secs(), message.log_time_s())),
            T::EnuFix(f) if !converter.has_origin() => receipts.push((f.t, message.log_time_s())),
            _ => {}
        }
        match &record {
            T::Command(c) => match (c.kind, &c.omp) {
                (CommandKind::Omp, Some(omp)) => log.settings.push(Setting {
                    t: c.t,
                    motor: f64::from(omp.motor),
                    fin: (f64::from(omp.yaw_top) + f64::from(omp.yaw_bottom)) / 2.0,
                }),
                // a stop or an $OMS: a stretch of its own, left out of the fits
                _ => log.settings.push(Setting {
                    t: c.t,
                    motor: -1.0,
                    fin: -1.0,
                }),
            },
            _ => match converter.input(&record) {
                Some(crate::stats::Input::Fix { t, x, y }) => {
                    take_fix(&mut log, &mut receipts, t, x, y)
                }
                Some(crate::stats::Input::Heading { t, yaw }) => {
                    log.headings.push(Heading { t, yaw })
                }
                _ => {}
            },
        }
    }
    bar.finish_and_clear();
    if let Some(crate::stats::Input::Fix { t, x, y }) = converter.flush() {
        take_fix(&mut log, &mut receipts, t, x, y);
    }
    log.report = reader.report().clone();
    // file order is log-time order; the fits need each stream in its own time order
    log.settings.sort_by(|a, b| a.t.total_cmp(&b.t));
    log.fixes.sort_by(|a, b| a.t.total_cmp(&b.t));
    log.headings.sort_by(|a, b| a.t.total_cmp(&b.t));
    log.received_fixes.sort_by(|a, b| a.t.total_cmp(&b.t));
    Ok(log)
}

/// Fixes moved into the water's frame: each less the drift of a constant `current` (m/s, east
/// and north) since t = 0, so secants measure the speed through the water, which the motor sets.
pub fn in_water_frame(fixes: &[Fix], current: [f64; 2]) -> Vec<Fix> {
    fixes
        .iter()
        .map(|f| Fix {
            t: f.t,
            x: f.x - current[0] * f.t,
            y: f.y - current[1] * f.t,
        })
        .collect()
}

/// Keeps a fix the converter gave back, and its receive time when it was seen.
fn take_fix(log: &mut CalibrationLog, receipts: &mut Vec<(f64, f64)>, t: f64, x: f64, y: f64) {
    log.fixes.push(Fix { t, x, y });
    if let Some(i) = receipts.iter().position(|r| r.0 == t) {
        let received = receipts.remove(i).1;
        receipts.retain(|r| r.0 > t);
        log.received_fixes.push(Fix { t: received, x, y });
    }
}

/// Spans of one held (motor, fin) setting: (motor, fin, start, end), in time order. A span ends
/// at the next different setting, or at the last command.
pub fn held_spans(settings: &[Setting]) -> Vec<(f64, f64, f64, f64)> {
    let mut spans: Vec<(f64, f64, f64, f64)> = Vec::new();
    for s in settings {
        match spans.last_mut() {
            Some(last) if last.0 == s.motor && last.1 == s.fin => last.3 = s.t,
            Some(last) => {
                last.3 = s.t;
                spans.push((s.motor, s.fin, s.t, s.t));
            }
            None => spans.push((s.motor, s.fin, s.t, s.t)),
        }
    }
    spans
}

/// Cuts the log into stretches of held (motor, fin) settings. `settings`, `fixes` and `headings`
/// must each be in time order. A stretch ends at the next different setting, or at the last
/// command (the frontseat stops acting on a setting that is no longer repeated).
pub fn find_stretches(
    settings: &[Setting],
    fixes: &[Fix],
    headings: &[Heading],
    options: &CalibrationOptions,
) -> Vec<Stretch> {
    let spans = held_spans(settings);
    let unwrapped = unwrap_headings(headings);
    spans
        .into_iter()
        .map(|(motor, fin, start, end)| {
            let settled = start + options.settle_s;
            let lo = fixes.partition_point(|f| f.t < settled);
            let hi = fixes.partition_point(|f| f.t <= end);
            let mut kept = Vec::new();
            let mut yaws = Vec::new();
            for fix in fixes.get(lo..hi.max(lo)).unwrap_or(&[]) {
                if let Some(yaw) = yaw_at(&unwrapped, fix.t) {
                    kept.push(*fix);
                    yaws.push(yaw);
                }
            }
            Stretch {
                motor,
                fin,
                start,
                end,
                fixes: kept,
                yaws,
            }
        })
        .collect()
}

/// Headings with 2 pi jumps removed, in time order.
pub(crate) fn unwrap_headings(headings: &[Heading]) -> Vec<Heading> {
    let mut out: Vec<Heading> = Vec::with_capacity(headings.len());
    for h in headings {
        let yaw = match out.last() {
            Some(prev) => prev.yaw + mission::geometry::wrap_pi(h.yaw - prev.yaw),
            None => h.yaw,
        };
        out.push(Heading { t: h.t, yaw });
    }
    out
}

/// Unwrapped yaw interpolated linearly to `t`; `None` outside the headings' span.
pub(crate) fn yaw_at(unwrapped: &[Heading], t: f64) -> Option<f64> {
    let at = unwrapped.partition_point(|h| h.t <= t);
    let before = unwrapped.get(at.checked_sub(1)?)?;
    match unwrapped.get(at) {
        Some(after) if after.t > before.t => {
            Some(before.yaw + (after.yaw - before.yaw) * (t - before.t) / (after.t - before.t))
        }
        _ => (t - before.t < 1.0).then_some(before.yaw),
    }
}

/// The stretch's mean secant speed and turn rate for lag `lag` (fixes), `None` if too short.
pub fn stretch_velocity(stretch: &Stretch, lag: usize) -> Option<StretchVelocity> {
    let n = stretch.fixes.len();
    if lag == 0 || n <= lag {
        return None;
    }
    let (mut sv, mut sw, mut count) = (0.0, 0.0, 0usize);
    for k in lag..n {
        let (a, b) = (stretch.fixes[k - lag], stretch.fixes[k]);
        let dt = b.t - a.t;
        if dt <= 0.0 {
            continue;
        }
        let turned = stretch.yaws[k] - stretch.yaws[k - lag];
        sv += (b.x - a.x).hypot(b.y - a.y) / dt * arc_over_chord(turned);
        sw += turned / dt;
        count += 1;
    }
    (count > 0).then(|| StretchVelocity {
        motor: stretch.motor,
        fin: stretch.fin,
        v: sv / count as f64,
        omega: sw / count as f64,
        secants: count,
    })
}

/// Arc length over chord length for a constant-curvature path that turned `angle` (rad):
/// (phi/2) / sin(phi/2). A secant across a turn is a chord; this makes it the distance travelled.
fn arc_over_chord(angle: f64) -> f64 {
    let half = (angle / 2.0).abs();
    if !(1e-6..std::f64::consts::FRAC_PI_2).contains(&half) {
        1.0
    } else {
        half / half.sin()
    }
}

/// Least squares y = c0 + c . x; returns the coefficients and r^2. `None` if singular.
pub fn least_squares(rows: &[(Vec<f64>, f64)]) -> Option<(Vec<f64>, f64)> {
    let k = rows.first()?.0.len() + 1;
    if rows.len() < k {
        return None;
    }
    // Normal equations A^T A c = A^T y with a leading column of ones.
    let mut m = vec![vec![0.0; k + 1]; k];
    for (x, y) in rows {
        let a: Vec<f64> = std::iter::once(1.0).chain(x.iter().copied()).collect();
        for i in 0..k {
            for j in 0..k {
                m[i][j] += a[i] * a[j];
            }
            m[i][k] += a[i] * y;
        }
    }
    let c = solve(m)?;
    let mean = rows.iter().map(|r| r.1).sum::<f64>() / rows.len() as f64;
    let (mut ss_res, mut ss_tot) = (0.0, 0.0);
    for (x, y) in rows {
        let fit = c[0] + x.iter().zip(&c[1..]).map(|(xi, ci)| xi * ci).sum::<f64>();
        ss_res += (y - fit).powi(2);
        ss_tot += (y - mean).powi(2);
    }
    let r2 = if ss_tot > 0.0 {
        1.0 - ss_res / ss_tot
    } else {
        1.0
    };
    Some((c, r2))
}

/// Gaussian elimination with partial pivoting on an augmented k x (k+1) matrix.
pub(crate) fn solve(mut m: Vec<Vec<f64>>) -> Option<Vec<f64>> {
    let k = m.len();
    let scale = m
        .iter()
        .flat_map(|row| row.iter().take(k))
        .fold(0.0f64, |a, v| a.max(v.abs()));
    for col in 0..k {
        let pivot = (col..k).max_by(|&a, &b| m[a][col].abs().total_cmp(&m[b][col].abs()))?;
        if m[pivot][col].abs() <= 1e-12 * scale.max(1e-300) {
            return None;
        }
        m.swap(col, pivot);
        let pivot_row = m[col].clone();
        for (row, values) in m.iter_mut().enumerate() {
            if row != col {
                let f = values[col] / pivot_row[col];
                for (value, p) in values.iter_mut().zip(&pivot_row).skip(col) {
                    *value -= f * p;
                }
            }
        }
    }
    Some((0..k).map(|i| m[i][k] / m[i][i]).collect())
}

/// Slowest stretch speed (m/s) used for the turn-per-speed fit.
pub const MIN_SPEED: f64 = 0.2;

/// Fits the maps, choosing the lag T per map by r^2.
pub fn calibrate(
    settings: &[Setting],
    fixes: &[Fix],
    headings: &[Heading],
    options: &CalibrationOptions,
) -> Result<Calibration, CalibrationError> {
    if settings.is_empty() {
        return Err(CalibrationError::NoCommands);
    }
    if headings.is_empty() {
        return Err(CalibrationError::NoHeadings);
    }
    let stretches = find_stretches(settings, fixes, headings, options);
    fit_stretches(&stretches, options)
}

/// Fits the maps to stretches (from one log or pooled from several), choosing T per map by r^2.
/// Stretches with a negative motor value (commanding stopped) are left out.
pub fn fit_stretches(
    stretches: &[Stretch],
    options: &CalibrationOptions,
) -> Result<Calibration, CalibrationError> {
    let found = stretches.iter().filter(|s| s.motor >= 0.0).count();
    let usable: Vec<&Stretch> = stretches
        .iter()
        .filter(|s| s.motor >= 0.0 && s.fixes.len() >= options.min_fixes.max(options.max_lag + 1))
        .collect();
    let too_few = |map, needed| CalibrationError::TooFewStretches {
        usable: usable.len(),
        found,
        min_fixes: options.min_fixes.max(options.max_lag + 1),
        settle_s: options.settle_s,
        map,
        needed,
    };

    let mut best = BestFits::default();
    for lag in 1..=options.max_lag {
        best.try_lag(&usable, lag);
    }
    let BestFits {
        speed: best_speed,
        fin: best_fin,
        shaped: best_shaped,
    } = best;
    let (motor_from_speed, points, saturated_motors) = match best_speed {
        Some(best) => best,
        None if usable.len() < 2 => return Err(too_few("v -> motor", 2)),
        None => {
            return Err(CalibrationError::Degenerate {
                map: "v -> motor",
                points: usable.len(),
            })
        }
    };
    let fin_from_motor_and_turn_rate = match best_fin {
        Some(fit) => fit,
        None if usable.len() < 3 => return Err(too_few("(motor, omega) -> fin", 3)),
        None => {
            return Err(CalibrationError::Degenerate {
                map: "(motor, omega) -> fin",
                points: usable.len(),
            })
        }
    };
    let fin_from_turn_per_speed = best_shaped.ok_or(CalibrationError::Degenerate {
        map: "omega / v -> fin",
        points: usable.len(),
    })?;
    let speeds = points.iter().map(|p| p.v);
    let speed_range = (
        speeds.clone().fold(f64::INFINITY, f64::min),
        speeds.fold(f64::NEG_INFINITY, f64::max),
    );
    Ok(Calibration {
        motor_from_speed,
        fin_from_motor_and_turn_rate,
        fin_from_turn_per_speed,
        stretches: usable.len(),
        points,
        speed_range,
        saturated_motors,
    })
}

/// The best fit of each map over the lags tried so far, by r^2.
#[derive(Default)]
struct BestFits {
    /// The speed map, with the points and the saturated motors at its lag.
    speed: Option<(LinearFit, Vec<StretchVelocity>, Vec<f64>)>,
    fin: Option<LinearFit>,
    shaped: Option<LinearFit>,
}

impl BestFits {
    /// Fits every map to the `usable` stretches at `lag`, keeping each fit that beats the best.
    fn try_lag(&mut self, usable: &[&Stretch], lag: usize) {
        let points: Vec<StretchVelocity> = usable
            .iter()
            .filter_map(|s| stretch_velocity(s, lag))
            .collect();
        let secants = points.iter().map(|p| p.secants).sum();
        // The speed map: straight or turning runs alike (the fin barely changes speed), and
        // only below the top speed (a motor past it would flatten the line).
        let saturated = saturated_motors(&points);
        let speed_rows: Vec<(Vec<f64>, f64)> = points
            .iter()
            .filter(|p| !saturated.contains(&p.motor))
            .map(|p| (vec![p.v], p.motor))
            .collect();
        if let Some((coefficients, r2)) = least_squares(&speed_rows) {
            if self.speed.as_ref().is_none_or(|b| r2 > b.0.r2) {
                let fit = LinearFit {
                    coefficients,
                    r2,
                    lag,
                    points: speed_rows.len(),
                    secants,
                };
                self.speed = Some((fit, points.clone(), saturated));
            }
        }
        // Turn per speed needs way on: below MIN_SPEED the fins do nothing measurable.
        let shaped_rows: Vec<(Vec<f64>, f64)> = points
            .iter()
            .filter(|p| p.v > MIN_SPEED)
            .map(|p| (vec![p.omega / p.v], p.fin))
            .collect();
        if let Some((coefficients, r2)) = least_squares(&shaped_rows) {
            if self.shaped.as_ref().is_none_or(|b| r2 > b.r2) {
                self.shaped = Some(LinearFit {
                    coefficients,
                    r2,
                    lag,
                    points: shaped_rows.len(),
                    secants,
                });
            }
        }
        let fin_rows: Vec<(Vec<f64>, f64)> = points
            .iter()
            .map(|p| (vec![p.motor, p.omega], p.fin))
            .collect();
        if let Some((coefficients, r2)) = least_squares(&fin_rows) {
            if self.fin.as_ref().is_none_or(|b| r2 > b.r2) {
                self.fin = Some(LinearFit {
                    coefficients,
                    r2,
                    lag,
                    points: fin_rows.len(),
                    secants,
                });
            }
        }
    }
}

/// The motor settings past the vehicle's top speed, fastest first: the top motor is saturated
/// when it gains less than half the speed over the next one that the line through the slower
/// ones predicts. Repeated while three motors or more remain (two make the line).
pub fn saturated_motors(points: &[StretchVelocity]) -> Vec<f64> {
    let mut motors: Vec<f64> = points.iter().map(|p| p.motor).collect();
    motors.sort_by(|a, b| b.total_cmp(a));
    motors.dedup();
    let mean_speed = |m: f64| {
        let v: Vec<f64> = points
            .iter()
            .filter(|p| p.motor == m)
            .map(|p| p.v)
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    let mut saturated = Vec::new();
    while motors.len() >= 3 {
        let (top, next) = (motors[0], motors[1]);
        let slower: Vec<(Vec<f64>, f64)> = points
            .iter()
            .filter(|p| p.motor <= next)
            .map(|p| (vec![p.motor], p.v))
            .collect();
        let Some((line, _)) = least_squares(&slower) else {
            break;
        };
        let predicted_gain = line[1] * (top - next);
        if predicted_gain > 0.0 && mean_speed(top) - mean_speed(next) < 0.5 * predicted_gain {
            saturated.push(top);
            motors.remove(0);
        } else {
            break;
        }
    }
    saturated
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn least_squares_recovers_an_exact_plane() {
        let rows: Vec<(Vec<f64>, f64)> = [(1.0, 2.0), (2.0, 0.5), (3.0, 1.0), (0.0, 4.0)]
            .iter()
            .map(|&(a, b)| (vec![a, b], 5.0 + 2.0 * a - 3.0 * b))
            .collect();
        let (c, r2) = least_squares(&rows).unwrap();
        assert!(
            (c[0] - 5.0).abs() < 1e-9 && (c[1] - 2.0).abs() < 1e-9 && (c[2] + 3.0).abs() < 1e-9
        );
        assert!((r2 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn least_squares_refuses_collinear_inputs() {
        let rows: Vec<(Vec<f64>, f64)> = (0..5)
            .map(|i| (vec![i as f64, 2.0 * i as f64], i as f64))
            .collect();
        assert!(least_squares(&rows).is_none());
    }

    #[test]
    fn a_motor_past_the_top_speed_is_left_out_of_the_speed_map() {
        // 0.5 m/s at 140 and 0.015 m/s per count, capped at 1.3 m/s: 200 and 210 both give 1.3 (200
        // gains 87 % of what the line predicts over 150, so it stays)
        let point = |motor: f64, v: f64| StretchVelocity {
            motor,
            fin: 140.0,
            v,
            omega: 0.05,
            secants: 20,
        };
        let speed = |m: f64| (0.5 + 0.015 * (m - 140.0)).min(1.3);
        let points: Vec<StretchVelocity> = [140.0, 210.0, 150.0, 200.0, 140.0, 210.0]
            .iter()
            .map(|&m| point(m, speed(m)))
            .collect();
        assert_eq!(saturated_motors(&points), vec![210.0]);
        // none capped: none left out; two motors alone make only the line
        let free: Vec<StretchVelocity> = [140.0, 210.0, 150.0, 200.0]
            .iter()
            .map(|&m| point(m, 0.5 + 0.015 * (m - 140.0)))
            .collect();
        assert!(saturated_motors(&free).is_empty());
        assert!(saturated_motors(&free[..2]).is_empty());
    }

    #[test]
    fn secants_on_a_circle_give_speed_and_turn_rate() {
        // R = 10 m, omega = 0.1 rad/s, fixes every second: v = 1 m/s along the arc.
        let fixes: Vec<Fix> = (0..30)
            .map(|k| {
                let a = 0.1 * k as f64;
                Fix {
                    t: k as f64,
                    x: 10.0 * a.cos(),
                    y: 10.0 * a.sin(),
                }
            })
            .collect();
        let stretch = Stretch {
            motor: 100.0,
            fin: 140.0,
            start: 0.0,
            end: 29.0,
            yaws: fixes.iter().map(|f| 0.1 * f.t + 1.5).collect(),
            fixes,
        };
        let sv = stretch_velocity(&stretch, 2).unwrap();
        // the chord over 0.2 rad, 2 R sin(0.1) / 2 s, corrected back to the arc: R omega = 1 m/s
        assert!((sv.v - 1.0).abs() < 1e-12, "{sv:?}");
        assert!((sv.omega - 0.1).abs() < 1e-12);
        assert_eq!(sv.secants, 28);
    }
}
