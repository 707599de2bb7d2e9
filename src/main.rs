//! `circum`: the command line. Argument parsing and wiring only; the work lives in the crates.

/// `println!` that never stops the command: standard output failing (a reader that went away,
/// a full disk) is remembered, later output is dropped, and `main` reports it once the work is
/// done ([`stdout`]). Returns `std::io::Result` so callers keep their `?`; it is always `Ok`.
macro_rules! outln {
    ($($arg:tt)*) => {
        $crate::stdout::write(format_args!("{}\n", format_args!($($arg)*)))
    };
}

/// `print!` as [`outln!`].
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::stdout::write(format_args!($($arg)*))
    };
}

mod cmd;
mod stdout;

use std::io::IsTerminal as _;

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
    /// Go / no-go for a launch: config, margins, key, clock, frontseat, log space, region.
    Preflight(cmd::preflight::Args),
    /// Ask a real frontseat on the bench what no public source says (lapse, repeated $OMSTART,
    /// $OSD letters), one step at a time; write the behaviour profile its answers match.
    BenchCheck(cmd::bench_check::Args),
    /// Recompute statistics, figures and CSV exports from logs.
    Replay(cmd::replay::Args),
    /// Fit the actuator maps (v -> motor, (motor, omega) -> yaw fin) from calibration logs.
    Calibrate(cmd::calibrate::Args),
    /// The lab demo: simulated frontseats, one executive per vehicle, then replay.
    Demo(cmd::demo::Args),
    /// Sweep the simulator's model over a grid: one virtual-time lab run per point, one row each.
    Sweep(cmd::sweep::Args),
    /// The shore station: listen to the fleet, show it live, send the target feed, log it all.
    Station(cmd::station::Args),
}

fn main() -> std::process::ExitCode {
    // Before any thread starts: a file over `ulimit -f` is a failed write, not a silent death.
    cmd::signals::ignore_file_size_signal();
    use tracing_subscriber::layer::SubscriberExt as _;
    use tracing_subscriber::util::SubscriberInitExt as _;
    use tracing_subscriber::Layer as _;
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let output = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_filter(filter);
    // Each layer filters for itself: the live view counts the SDK's slow-client warnings
    // whatever RUST_LOG lets through to stderr.
    tracing_subscriber::registry()
        .with(output)
        .with(live::slow_client_layer())
        .init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Check(args) => cmd::check::run(args),
        Command::Sim(args) => cmd::sim::run(args),
        Command::UvcSim(args) => cmd::uvc_sim::run(args),
        Command::Run(args) => cmd::run::run(args),
        Command::Preflight(args) => cmd::preflight::run(args),
        Command::BenchCheck(args) => cmd::bench_check::run(args),
        Command::Replay(args) => cmd::replay::run(args),
        Command::Calibrate(args) => cmd::calibrate::run(args),
        Command::Demo(args) => cmd::demo::run(args),
        Command::Sweep(args) => cmd::sweep::run(args),
        Command::Station(args) => cmd::station::run(args),
    };
    // Standard output's fate is known once the work is done (see `stdout`).
    let stdout = stdout::finish().map(|e| (e.kind() == std::io::ErrorKind::BrokenPipe, e));
    if let Some((false, e)) = &stdout {
        eprintln!("error: writing to standard output: {e}");
    }
    match result {
        // A reader that went away (`circum ... | head`) is no failure of ours.
        Ok(()) if stdout.as_ref().is_none_or(|(gone, _)| *gone) => std::process::ExitCode::SUCCESS,
        Ok(()) => std::process::ExitCode::FAILURE,
        Err(err) => {
            eprintln!("error: {}", error_text(&err));
            std::process::ExitCode::FAILURE
        }
    }
}

/// The error and its causes, each once: a cause whose text its parent already shows (a
/// `#[error("...: {0}")]` that also names it as its source) is not repeated. A number printed
/// whole by another crate (300 digits) is shortened, and a line longer than
/// `message_text::MAX_LINE_BYTES` is elided in the middle, whatever input it quotes.
fn error_text(err: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in err.chain() {
        let part = cause.to_string();
        if !text.contains(&part) {
            if !text.is_empty() {
                text.push_str(": ");
            }
            text.push_str(&part);
        }
    }
    message_text::elide_lines(&message_text::shorten_numbers(&text))
}
