//! `circum`: the command line. Argument parsing and wiring only; the work lives in the crates.

mod cmd;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "circum",
    version,
    about = "Multi-AUV circumnavigation of target distributions"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Validate a mission file and print its derived facts (n, clusters, stability margins).
    Check(cmd::check::Args),
    /// Run the pure kinematic simulation of a mission (paper eq. 2-4).
    Sim(cmd::sim::Args),
    /// Serve simulated Iver2 frontseats (UVC emulation) over TCP or a pseudo-terminal.
    UvcSim(cmd::uvc_sim::Args),
    /// Run the mission executive on a vehicle's backseat computer.
    Run(cmd::run::Args),
    /// Recompute statistics, figures and CSV exports from logs.
    Replay(cmd::replay::Args),
    /// Fit the actuator maps (v -> motor, (motor, omega) -> yaw fin) from calibration logs.
    Calibrate(cmd::calibrate::Args),
    /// The lab demo: simulated frontseats, one executive per vehicle, then replay.
    Demo(cmd::demo::Args),
}

fn main() -> std::process::ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Check(args) => cmd::check::run(args),
        Command::Sim(args) => cmd::sim::run(args),
        Command::UvcSim(args) => cmd::uvc_sim::run(args),
        Command::Run(args) => cmd::run::run(args),
        Command::Replay(args) => cmd::replay::run(args),
        Command::Calibrate(args) => cmd::calibrate::run(args),
        Command::Demo(args) => cmd::demo::run(args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
