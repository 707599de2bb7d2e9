//! `circum check`: validate a mission file and print what follows from it; or a station file
//! (told by its top-level `mission = "..."`) with the mission it names ([`station::check`]).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use executive::ExecutiveConfig;
use message_text::Num;
use mission::agent::StartWhen;
use mission::config::{Facts, MissionConfig};

/// Arguments of `circum check`.
#[derive(clap::Args)]
pub struct Args {
    /// The mission file, or a station file (TOML).
    pub config: PathBuf,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&args.config)
        .with_context(|| format!("reading {}", args.config.display()))?;
    if station::check::is_station_file(&text) {
        return check_station(&args.config, &text);
    }
    match MissionConfig::load(&text) {
        Ok((config, facts)) => {
            // `circum run` refuses what its [executive] table gets wrong: so does check.
            let exec = ExecutiveConfig::from_mission(&config)
                .map_err(|e| anyhow::anyhow!("{} is refused:\n  {e}", args.config.display()))?;
            out!(
                "{}",
                report(&args.config.display().to_string(), &config, &facts)
            )?;
            for w in exec
                .map(|e| e.safety_warnings(config.duration))
                .unwrap_or_default()
            {
                outln!("  warning: {w}")?;
            }
            Ok(())
        }
        Err(err) => {
            let mut msg = format!("{} is refused:", args.config.display());
            for p in err.problems() {
                let _ = write!(msg, "\n  {p}");
            }
            anyhow::bail!(msg)
        }
    }
}

/// `circum check STATION.toml`: the station file joined with its mission, or why not.
fn check_station(path: &Path, text: &str) -> anyhow::Result<()> {
    let checked = station::check::check(path, text)
        .map_err(|e| anyhow::anyhow!("{} is refused (a station file):\n  {e}", path.display()))?;
    outln!("{}: ok (a station file)", path.display())?;
    for line in &checked.lines {
        outln!("  {line}")?;
    }
    for w in &checked.warnings {
        outln!("  warning: {w}")?;
    }
    Ok(())
}

/// The derived facts as text.
pub fn report(path: &str, config: &MissionConfig, facts: &Facts) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{path}: ok");
    write_sizes(&mut s, config, facts);
    write_start(&mut s, config);
    write_clusters(&mut s, config, facts);
    write_placed(&mut s, config, facts);
    for line in facts.stability_lines(config) {
        let _ = writeln!(s, "  {line}");
    }
    for w in &facts.warnings {
        let _ = writeln!(s, "  warning: {w}");
    }
    s
}

/// The mission's name, its vehicles, targets and clusters, its steps and look-ahead.
fn write_sizes(s: &mut String, config: &MissionConfig, facts: &Facts) {
    let c = &config.control;
    if let Some(name) = &config.name {
        let _ = writeln!(s, "  mission: {name}");
    }
    let _ = writeln!(
        s,
        "  n = {} vehicles, p = {} targets in {} group(s), {} cluster(s)",
        facts.n,
        facts.targets.len(),
        config.targets.len(),
        facts.allocation.clusters.len()
    );
    let _ = writeln!(
        s,
        "  duration {} s at dt = {} s: {} steps, seed {}",
        Num(config.duration),
        Num(c.dt),
        config.steps(),
        config.seed
    );
    let tau_source = match config.formation.tau {
        Some(_) => "configured",
        None => "derived: ceil(1 / (omega_max dt)), sec. 2.4's minimal tau",
    };
    let _ = writeln!(
        s,
        "  tau = {} steps of look-ahead ({tau_source})",
        config.tau()
    );
}

/// When a cluster starts circling.
fn write_start(s: &mut String, config: &MissionConfig) {
    let f = &config.formation;
    let start = match f.start_when {
        StartWhen::AllWaiting => format!(
            "all_waiting: a cluster starts when every vehicle waits within rho_o = {} m of its boundary point",
            Num(f.rho_o)
        ),
        StartWhen::AllCloseToCentre => format!(
            "all_close_to_centre (sec. 2.5): a cluster starts when every vehicle is closer to its centre than R_des + rho_o = {} + {} m",
            Num(f.radius),
            Num(f.rho_o)
        ),
    };
    let _ = writeln!(
        s,
        "  start: {start}, or after wait_timeout = {} s of waiting",
        Num(f.wait_timeout)
    );
}

/// Each cluster, and the vehicles allocated to it.
fn write_clusters(s: &mut String, config: &MissionConfig, facts: &Facts) {
    for (k, cl) in facts.allocation.clusters.iter().enumerate() {
        let members: Vec<String> = facts
            .allocation
            .assignments
            .iter()
            .enumerate()
            .filter_map(|(i, a)| {
                a.filter(|a| a.cluster == k).map(|a| {
                    let (bx, by) = a.boundary_point;
                    format!(
                        "id {} (order {}, boundary point ({bx:.1}, {by:.1}), delta_gamma {:.4} rad)",
                        config.vehicles[i].id,
                        a.order,
                        facts.agent_configs[i].delta_gamma
                    )
                })
            })
            .collect();
        let _ = writeln!(
            s,
            "  cluster {k}: {} targets, centroid ({:.2}, {:.2}), r_max {:.2} m, {} vehicle(s)",
            cl.members.len(),
            cl.centroid.0,
            cl.centroid.1,
            cl.r_max,
            members.len()
        );
        for m in members {
            let _ = writeln!(s, "    {m}");
        }
    }
}

/// The vehicles the seed placed, and where.
fn write_placed(s: &mut String, config: &MissionConfig, facts: &Facts) {
    for (i, placed) in facts.placed.iter().enumerate() {
        if *placed {
            let p = facts.initial_poses[i];
            let _ = writeln!(
                s,
                "  vehicles[{i}] (id {}) placed by the seed at ({:.2}, {:.2}), theta {:.3}",
                config.vehicles[i].id, p.x, p.y, p.theta
            );
        }
    }
}
