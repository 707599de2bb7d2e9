//! Wall time of a lab mission in virtual time ([`lab::demo::run_virtual`]: the simulator, the
//! executives and the fleet link in memory on tokio's paused clock), logs and truth written as
//! by `circum demo --virtual`, replay not included: one vehicle (Table 2's single target) and
//! three with the fleet link (the built-in demo). A bench binary (harness = false) printing
//! `bench-figure:` lines: the median and the range of RUNS runs of each.
//!
//! `cargo bench -p lab --bench virtual_time [-- MISSION_S RUNS]` (default 600 s, 5 runs).

use std::time::Instant;

use lab::demo::{run_virtual, Demo, Pace, DEMO_CONFIG};
use mission::config::MissionConfig;

const TABLE2_SINGLE: &str = include_str!("../../configs/table2-single-target.toml");

/// Wall seconds of each of `runs` virtual runs of `text` for `mission_s`, sorted.
fn wall_times(text: &str, mission_s: f64, runs: usize) -> Vec<f64> {
    let (mission, facts) = MissionConfig::load(text).expect("shipped mission");
    let exec = executive::ExecutiveConfig::from_mission(&mission)
        .expect("valid [executive]")
        .expect("an [executive] table");
    if let Some(name) = exec.fleet.and_then(|f| f.key_env) {
        std::env::set_var(name, lab::demo::random_key());
    }
    let mut times: Vec<f64> = (0..runs)
        .map(|_| {
            let demo = Demo::with_pace(mission.clone(), &facts, Pace::Virtual, Default::default())
                .expect("demo");
            let out = tempfile::tempdir().expect("tempdir");
            let started = Instant::now();
            let outcome = run_virtual(demo, out.path(), mission_s, |_| {}, std::future::pending())
                .expect("virtual run");
            let wall = started.elapsed().as_secs_f64();
            outcome.check_pace().expect("no period missed");
            let periods: u64 = outcome.reports.iter().map(|(_, r)| r.periods).sum();
            println!(
                "{mission_s} mission s, {} vehicles: {wall:.3} wall s, {periods} periods",
                outcome.reports.len()
            );
            wall
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let mission_s: f64 = args
        .first()
        .map_or(600.0, |a| a.parse().expect("MISSION_S"));
    let runs: usize = args.get(1).map_or(5, |a| a.parse().expect("RUNS"));
    for (what, text) in [
        ("1 vehicle, table2-single-target", TABLE2_SINGLE),
        ("3 vehicles + fleet link, demo", DEMO_CONFIG),
    ] {
        let t = wall_times(text, mission_s, runs);
        println!(
            "bench-figure: lab: {mission_s} s mission in virtual time, {what} | {:.3} s median ({runs} runs, {:.3}-{:.3} s)",
            t[t.len() / 2],
            t[0],
            t[t.len() - 1]
        );
    }
}
