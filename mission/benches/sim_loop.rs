//! The simulation loop alone over mission files given on the command line: `Simulation::new`
//! once, then every step of the configured duration, no output. bench/run compares it with the
//! NumPy loop of the same scenarios (bench/numpy/sim.py, bench/compare.py).
//!
//!     cargo bench -p mission --bench sim_loop -- CONFIG.toml... [--runs N]
//!
//! Prints per config the best and the median of N runs (default 5) as a `bench-figure:` line and
//! a `loop-seconds CONFIG BEST` line for bench/compare.py.

use std::hint::black_box;
use std::time::Instant;

use mission::config::MissionConfig;
use mission::sim::Simulation;

fn main() {
    let mut runs = 5usize;
    let mut configs = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--runs" => runs = args.next().and_then(|n| n.parse().ok()).expect("--runs N"),
            // cargo bench passes --bench; criterion-style flags mean nothing here.
            s if s.starts_with("--") => {}
            path => configs.push(path.to_string()),
        }
    }
    for path in configs {
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
        let config = MissionConfig::from_toml_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"));
        let mut took: Vec<f64> = (0..runs.max(1))
            .map(|_| {
                let mut sim = Simulation::new(&config).expect("a checked config");
                let t0 = Instant::now();
                while !sim.is_done() {
                    black_box(sim.step().len());
                }
                t0.elapsed().as_secs_f64()
            })
            .collect();
        took.sort_by(f64::total_cmp);
        let (best, median) = (took[0], took[took.len() / 2]);
        let name = config.name.clone().unwrap_or_else(|| path.clone());
        println!(
            "bench-figure: sim: the loop alone, {name} ({} steps) | {:.2} ms best, {:.2} ms median of {} runs",
            config.steps(),
            best * 1e3,
            median * 1e3,
            took.len()
        );
        println!("loop-seconds {path} {best:.6}");
    }
}
