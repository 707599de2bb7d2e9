//! `circum calibrate`: fit the actuator maps (v -> motor, (motor, omega) -> yaw fin) from logs of
//! runs at held settings, and the GPS latency and actuation lags; print the fits and write the
//! `[actuator]` and `[executive]` TOML sections.

use std::path::PathBuf;

use anyhow::Context;

use super::flags;
use replay::calibrate::lags::LagOptions;
use replay::calibrate::{
    calibration_latency_options, deviation_curve_deg, find_stretches, fit_stretches,
    in_water_frame, pooled_timing, read_calibration_log, Calibration, CalibrationLog,
    CalibrationOptions, ExecutiveSection, LinearFit, MapAssumptions, Stretch, Timing, MIN_R2,
};

/// Arguments of `circum calibrate`.
#[derive(clap::Args)]
pub struct Args {
    /// Calibration logs (runs at constant motor and yaw-fin settings).
    #[arg(required = true)]
    logs: Vec<PathBuf>,
    /// Write the `[actuator.speed]` / `[actuator.turn]` TOML here (default: print it); a file
    /// that exists is refused unless --force, one of the logs always.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Replace the --out file if it exists.
    #[arg(long, requires = "out")]
    force: bool,
    /// Seconds dropped at the start of each held setting while the vehicle settles.
    #[arg(long, default_value_t = CalibrationOptions::default().settle_s, allow_negative_numbers = true)]
    settle: f64,
    /// Write the map even when a fit it uses has r^2 below `replay::calibrate::MIN_R2` (0.9);
    /// the TOML then says so.
    #[arg(long)]
    accept_low_r2: bool,
}

/// Longest settling time: a held setting is seldom longer than a few minutes.
const MAX_SETTLE_S: f64 = 600.0;

/// One fitted map's line of the report.
fn print_fit(what: &str, fit: &LinearFit) -> std::io::Result<()> {
    let c: Vec<String> = fit.coefficients.iter().map(|c| format!("{c:.6}")).collect();
    outln!(
        "{what}: coefficients [{}], r^2 = {:.4}, T = {}, points = {}, secants = {}",
        c.join(", "),
        fit.r2,
        fit.lag,
        fit.points,
        fit.secants
    )
}

/// One log's timing lines.
fn print_timing(log: &std::path::Path, timing: &Timing) -> std::io::Result<()> {
    match &timing.latency {
        Ok(e) => {
            let [a, b, c, d, ee] = deviation_curve_deg(e);
            outln!(
                "{}: GPS latency relative to the compass {:.3} s (std error {:.3} s, {} secants; current {:.3}, {:.3} m/s; compass offset {:.2} deg)",
                log.display(),
                e.latency_s,
                e.std_error_s,
                e.secants,
                e.current_mps[0],
                e.current_mps[1],
                e.heading_offset_rad.to_degrees()
            )?;
            let se = e.deviation_std_error_rad.map(f64::to_degrees);
            match e.harmonics_chi2 {
                Some(chi2) if e.deviation_harmonics_rad == [0.0; 4] => outln!(
                    "{}: compass deviation {a:.2} deg (std error {:.2}); no heading-dependent part: the fitted curve's chi-square {chi2:.1} on 4 degrees of freedom is what the noise draws (below {:.2})",
                    log.display(),
                    se[0],
                    calibration_latency_options().min_harmonics_chi2
                )?,
                _ => outln!(
                    "{}: compass deviation at true heading h: {a:.2} + {b:.2} sin h + {c:.2} cos h + {d:.2} sin 2h + {ee:.2} cos 2h deg (std errors {:.2}, {:.2}, {:.2}, {:.2}, {:.2}; chi-square of the curve {})",
                    log.display(),
                    se[0],
                    se[1],
                    se[2],
                    se[3],
                    se[4],
                    e.harmonics_chi2.map_or("-".to_string(), |c| format!("{c:.1}"))
                )?,
            }
        }
        Err(err) => outln!("{}: no GPS latency: {err}", log.display())?,
    }
    for (what, fit) in [
        ("turn-rate", &timing.turn_lag),
        ("speed", &timing.speed_lag),
    ] {
        match fit {
            Ok(l) => outln!(
                "{}: {what} lag (first-order time constant) {:.3} s over {} steps (rms {:.4})",
                log.display(),
                l.time_constant_s,
                l.steps,
                l.rms
            )?,
            Err(err) => outln!("{}: no {what} lag: {err}", log.display())?,
        }
    }
    Ok(())
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if let Some(path) = &args.out {
        super::output::fresh_file("--out", path, &args.logs, args.force)?;
    }
    let options = CalibrationOptions {
        settle_s: flags::offset("--settle", args.settle, MAX_SETTLE_S)?,
        ..CalibrationOptions::default()
    };
    let mut stretches = Vec::new();
    let mut timings = Vec::new();
    for log in &args.logs {
        let (timing, found) = read_log(log, &options)?;
        timings.push(timing);
        stretches.extend(found);
    }
    let cal = fit_stretches(&stretches, &options)?;
    print_calibration(&cal)?;
    let flag = poor_fit_flag(&cal, args.accept_low_r2)?;
    let text = calibration_text(&cal, &timings, &flag)?;
    write_text(&args, &text)
}

/// One log: its timing (printed), and its stretches of held settings.
fn read_log(
    log: &std::path::Path,
    options: &CalibrationOptions,
) -> anyhow::Result<(Timing, Vec<Stretch>)> {
    let data = read_calibration_log(log, true)?;
    let timing = Timing::of_log(
        &data,
        &calibration_latency_options(),
        &LagOptions::default(),
    );
    print_timing(log, &timing)?;
    let CalibrationLog {
        settings,
        fixes,
        headings,
        report,
        ..
    } = data;
    if !report.is_clean() {
        eprintln!("{report}");
    }
    if settings.is_empty() {
        anyhow::bail!(
            "{}: no $OMP commands logged: nothing to calibrate",
            log.display()
        );
    }
    if headings.is_empty() {
        anyhow::bail!(
            "{}: no compass headings logged: the turn rate cannot be measured",
            log.display()
        );
    }
    // the current the latency fit found: secants then measure the speed through the water
    let fixes = match &timing.latency.as_ref().ok() {
        Some(e) => in_water_frame(&fixes, e.current_mps),
        None => fixes,
    };
    let stretches = find_stretches(&settings, &fixes, &headings, options);
    Ok((timing, stretches))
}

/// The points the fits were made from, and the three fits.
fn print_calibration(cal: &Calibration) -> std::io::Result<()> {
    outln!("{} stretches of held settings used", cal.stretches)?;
    outln!("motor      fin        v (m/s)    omega (rad/s)  secants")?;
    for p in &cal.points {
        outln!(
            "{:<10} {:<10} {:<10.4} {:<14.5} {}",
            p.motor,
            p.fin,
            p.v,
            p.omega,
            p.secants
        )?;
    }
    print_fit("motor = c0 + c1 v", &cal.motor_from_speed)?;
    print_fit(
        "fin = c0 + c1 motor + c2 omega",
        &cal.fin_from_motor_and_turn_rate,
    )?;
    print_fit("fin = c0 + c1 omega / v", &cal.fin_from_turn_per_speed)
}

/// Refuses a poor fit unless --accept-low-r2; then warns, and returns the TOML's warning line
/// (empty for a good fit).
fn poor_fit_flag(cal: &Calibration, accept_low_r2: bool) -> anyhow::Result<String> {
    // The two fits the written map uses.
    let used = [
        ("motor = c0 + c1 v", &cal.motor_from_speed),
        ("fin = c0 + c1 omega / v", &cal.fin_from_turn_per_speed),
    ];
    let poor: Vec<String> = used
        .iter()
        .filter(|(_, f)| f.r2.is_nan() || f.r2 < MIN_R2)
        .map(|(what, f)| format!("{what} has r^2 = {:.4} < {MIN_R2}", f.r2))
        .collect();
    let mut flag = String::new();
    if !poor.is_empty() {
        if !accept_low_r2 {
            anyhow::bail!(
                "the fit is too poor to use: {}; calibrate with more or longer held settings, or pass --accept-low-r2 to write it anyway",
                poor.join("; ")
            );
        }
        eprintln!(
            "WARNING: writing a poor fit (--accept-low-r2): {}",
            poor.join("; ")
        );
        flag = format!(
            "# WARNING: a poor fit, written with --accept-low-r2: {}\n",
            poor.join("; ")
        );
    }
    Ok(flag)
}

/// The written TOML: the `[actuator]` and `[executive]` sections with their comments.
fn calibration_text(cal: &Calibration, timings: &[Timing], flag: &str) -> anyhow::Result<String> {
    let section = cal.actuator_section(&MapAssumptions::default());
    let (timing, speed_lag) = pooled_timing(timings);
    let timing_note = timing_note(&timing, speed_lag);
    let saturated = saturated_note(cal);
    Ok(format!(
        "{flag}# circum calibrate: fitted from {} stretches; neutral bytes, deadband, reverse speed, fin travel and\n\
         # rate cap are not identified by the runs (Iver2 values assumed); max_mps is the fastest run.\n{saturated}{}\n{timing_note}{}",
        cal.stretches,
        toml::to_string(&section).context("writing the actuator TOML")?,
        toml::to_string(&timing).context("writing the executive TOML")?
    ))
}

/// The comment above the `[executive]` section: what its timing values are, and which are not.
fn timing_note(timing: &ExecutiveSection, speed_lag: Option<f64>) -> String {
    let missing: Vec<&str> = [
        ("fix_latency_s", timing.executive.fix_latency_s),
        ("lag_compensation_s", timing.executive.lag_compensation_s),
    ]
    .iter()
    .filter(|(_, v)| v.is_none())
    .map(|(k, _)| *k)
    .collect();
    let mut timing_note = String::from(
        "# circum calibrate: fix_latency_s is the GPS latency relative to the compass; lag_compensation_s the\n\
         # turn rate's first-order time constant",
    );
    match speed_lag {
        Some(s) => timing_note.push_str(&format!(" (the speed's: {s} s).\n")),
        None => timing_note.push_str(" (the speed's was not found).\n"),
    }
    if let Some([a, b, c, d, e]) = timing.executive.compass_deviation_deg {
        timing_note.push_str(&format!(
            "# compass_deviation_deg: the compass reads the true heading h plus {a} + {b} sin h + {c} cos h +\n\
             # {d} sin 2h + {e} cos 2h deg; the executive takes it out of each heading (with the EKF,\n\
             # [executive.estimator] max_compass_deviation_deg tracks what drifts from it).\n"
        ));
    }
    if !missing.is_empty() {
        timing_note.push_str(&format!(
            "# not estimated (see the lines above): {}\n",
            missing.join(", ")
        ));
    }
    timing_note
}

/// The comment on motor settings past the top speed (empty when there are none).
fn saturated_note(cal: &Calibration) -> String {
    if cal.saturated_motors.is_empty() {
        String::new()
    } else {
        let motors: Vec<String> = cal
            .saturated_motors
            .iter()
            .map(|m| format!("{m}"))
            .collect();
        format!(
            "# motor {} gave no more speed than the next slower setting: past the top speed ({:.2} m/s),\n\
             # left out of the speed map, and max_mps is that speed.\n",
            motors.join(", "),
            cal.speed_range.1
        )
    }
}

/// The TOML to --out, or to standard output.
fn write_text(args: &Args, text: &str) -> anyhow::Result<()> {
    match &args.out {
        Some(path) => {
            use std::io::Write as _;
            super::output::create(path, args.force)
                .and_then(|mut f| f.write_all(text.as_bytes()))
                .with_context(|| format!("writing {}", path.display()))?;
            outln!("wrote {}", path.display())?;
        }
        None => out!("{text}")?,
    }
    Ok(())
}
