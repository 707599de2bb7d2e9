//! `circum calibrate`: fit the actuator maps (v -> motor, (motor, omega) -> yaw fin) from logs of
//! runs at held settings, print the fits and write the `[actuator]` TOML section.

use std::path::PathBuf;

use anyhow::Context;
use replay::calibrate::{
    find_stretches, fit_stretches, CalibrationOptions, Fix, Heading, LinearFit, MapAssumptions,
    Setting,
};
use replay::read::LogReader;
use replay::stats::progress_bar;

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
    #[arg(long, default_value_t = CalibrationOptions::default().settle_s)]
    settle: f64,
}

/// The logged settings, fixes and headings of one log.
/// What one calibration log holds: commanded settings, fixes (ENU), headings.
struct CalibrationLog {
    settings: Vec<Setting>,
    fixes: Vec<Fix>,
    headings: Vec<Heading>,
}

fn read_log(path: &PathBuf) -> anyhow::Result<CalibrationLog> {
    use mission::telemetry::{CommandKind, Telemetry as T};
    let mut reader = LogReader::open(path)?;
    let bar = progress_bar(std::fs::metadata(path).map(|m| m.len()).unwrap_or(0));
    let origin = reader
        .info()
        .origin
        .as_ref()
        .map(|o| (o.lat_deg, o.lon_deg, o.alt_m));
    let converter = replay::stats::Converter::new(reader.name(), origin)?;
    let (mut settings, mut fixes, mut headings) = (Vec::new(), Vec::new(), Vec::new());
    while let Some(message) = reader.next_message()? {
        bar.set_position(reader.bytes_read());
        let Ok(record) = message.telemetry() else {
            continue;
        };
        match &record {
            T::Command(c) => match (c.kind, &c.omp) {
                (CommandKind::Omp, Some(omp)) => settings.push(Setting {
                    t: c.t,
                    motor: f64::from(omp.motor),
                    // the vehicle turns by the mean deflection of its two yaw fins
                    fin: (f64::from(omp.yaw_top) + f64::from(omp.yaw_bottom)) / 2.0,
                }),
                // anything else ends the held setting: a stretch of its own, left out of the fits
                _ => settings.push(Setting {
                    t: c.t,
                    motor: -1.0,
                    fin: -1.0,
                }),
            },
            _ => match converter.input(&record) {
                Some(replay::stats::Input::Fix { t, x, y }) => fixes.push(Fix { t, x, y }),
                Some(replay::stats::Input::Heading { t, yaw }) => headings.push(Heading { t, yaw }),
                _ => {}
            },
        }
    }
    bar.finish_and_clear();
    if !reader.report().is_clean() {
        eprintln!("{}", reader.report());
    }
    // the reader gives file order; the fits need time order
    settings.sort_by(|a, b| a.t.total_cmp(&b.t));
    fixes.sort_by(|a, b| a.t.total_cmp(&b.t));
    headings.sort_by(|a, b| a.t.total_cmp(&b.t));
    Ok(CalibrationLog {
        settings,
        fixes,
        headings,
    })
}

fn print_fit(what: &str, fit: &LinearFit) {
    let c: Vec<String> = fit.coefficients.iter().map(|c| format!("{c:.6}")).collect();
    println!(
        "{what}: coefficients [{}], r^2 = {:.6}, T = {}, points = {}, secants = {}",
        c.join(", "),
        fit.r2,
        fit.lag,
        fit.points,
        fit.secants
    );
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let options = CalibrationOptions {
        settle_s: args.settle,
        ..CalibrationOptions::default()
    };
    let mut stretches = Vec::new();
    for log in &args.logs {
        let CalibrationLog {
            settings,
            fixes,
            headings,
        } = read_log(log)?;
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
    println!("{} stretches of held settings used", cal.stretches);
    println!("motor      fin        v (m/s)    omega (rad/s)  secants");
    for p in &cal.points {
        println!(
            "{:<10} {:<10} {:<10.4} {:<14.5} {}",
            p.motor, p.fin, p.v, p.omega, p.secants
        );
    }
    print_fit("motor = c0 + c1 v", &cal.motor_from_speed);
    print_fit(
        "fin = c0 + c1 motor + c2 omega",
        &cal.fin_from_motor_and_turn_rate,
    );
    print_fit("fin = c0 + c1 omega / v", &cal.fin_from_turn_per_speed);
    let section = cal.actuator_section(&MapAssumptions::default());
    let text = format!(
        "# circum calibrate: fitted from {} stretches; neutral bytes, deadband, reverse speed, fin travel and\n\
         # rate cap are not identified by the runs (Iver2 values assumed); max_mps is the fastest run.\n{}",
        cal.stretches,
        toml::to_string(&section).context("writing the actuator TOML")?
    );
    match &args.out {
        Some(path) => {
            std::fs::write(path, &text).with_context(|| format!("writing {}", path.display()))?;
            println!("wrote {}", path.display());
        }
        None => print!("{text}"),
    }
    Ok(())
}
