//! `circum calibrate`: fit the actuator maps (v -> motor, (motor, omega) -> yaw fin) from logs of
//! runs at held settings, print the fits and write the `[actuator]` TOML section.

use std::path::PathBuf;

use anyhow::Context;

use super::flags;
use replay::calibrate::{
    find_stretches, fit_stretches, read_calibration_log, CalibrationLog, CalibrationOptions,
    LinearFit, MapAssumptions, MIN_R2,
};

/// Arguments of `circum calibrate`.
#[derive(clap::Args)]
pub struct Args {
    /// Calibration logs (runs at constant motor and yaw-fin settings).
    #[arg(required = true)]
    logs: Vec<PathBuf>,
    /// Write the `[actuator.speed]` / `[actuator.turn]` TOML here (default: print it).
    #[arg(long)]
    out: Option<PathBuf>,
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

pub fn run(args: Args) -> anyhow::Result<()> {
    let options = CalibrationOptions {
        settle_s: flags::offset("--settle", args.settle, MAX_SETTLE_S)?,
        ..CalibrationOptions::default()
    };
    let mut stretches = Vec::new();
    for log in &args.logs {
        let CalibrationLog {
            settings,
            fixes,
            headings,
            report,
        } = read_calibration_log(log, true)?;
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
        stretches.extend(find_stretches(&settings, &fixes, &headings, &options));
    }
    let cal = fit_stretches(&stretches, &options)?;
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
    print_fit("fin = c0 + c1 omega / v", &cal.fin_from_turn_per_speed)?;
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
        if !args.accept_low_r2 {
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
    let section = cal.actuator_section(&MapAssumptions::default());
    let text = format!(
        "{flag}# circum calibrate: fitted from {} stretches; neutral bytes, deadband, reverse speed, fin travel and\n\
         # rate cap are not identified by the runs (Iver2 values assumed); max_mps is the fastest run.\n{}",
        cal.stretches,
        toml::to_string(&section).context("writing the actuator TOML")?
    );
    match &args.out {
        Some(path) => {
            std::fs::write(path, &text).with_context(|| format!("writing {}", path.display()))?;
            outln!("wrote {}", path.display())?;
        }
        None => out!("{text}")?,
    }
    Ok(())
}
