//! The live view's cost to the control loop: the lab demo (three vehicles, in process) with 0, 1
//! and 3 Foxglove clients connected and reading everything, and the p99 of the control period
//! (the time between a vehicle's consecutive periods) and of its compute, from the MCAP logs. A
//! bench binary (harness = false) printing `bench-figure:` lines.
//!
//! `cargo bench -p lab --bench live_clients [-- MISSION_S TIME_SCALE]` (default 300 s at 40x).

#[path = "../../live/tests/support/mod.rs"]
mod support;

use std::path::Path;
use std::time::Duration;

use lab::demo::{run_fleet, Demo, DEMO_CONFIG};
use mission::config::MissionConfig;
use telemetry::read::read_all;
use telemetry::ControlState;

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// What one run measured.
struct Figures {
    period_p99_ms: f64,
    period_p50_ms: f64,
    compute_p99_us: f64,
    periods: u64,
    overruns: u64,
    live: live::LiveCounts,
}

async fn run(clients: usize, mission_s: f64, scale: f64, out: &Path) -> Figures {
    let mission = MissionConfig::from_toml_str(DEMO_CONFIG).expect("demo mission");
    let facts = mission.check().expect("demo mission checks");
    let mut demo = Demo::new(mission, &facts, scale, Default::default()).expect("demo");
    demo.live = Some(live::LiveConfig::new("127.0.0.1:0".parse().unwrap()));
    let (address_tx, address_rx) = tokio::sync::oneshot::channel();
    let started = move |s: &lab::demo::Started| {
        let _ = address_tx.send(s.live.expect("the live view is on"));
    };
    let watchers = async move {
        let address = address_rx.await.expect("the demo started");
        let mut tasks = Vec::new();
        for _ in 0..clients {
            tasks.push(tokio::spawn(async move {
                let mut c = support::Client::connect(address).await;
                c.wait_for_topics(&["/auv0/control", "/scene"], Duration::from_secs(10))
                    .await;
                c.subscribe_all().await;
                // Read everything until the demo closes the connection.
                c.collect(
                    usize::MAX,
                    Duration::from_secs_f64(mission_s / scale + 30.0),
                )
                .await
                .len()
            }));
        }
        tasks
    };
    let (outcome, tasks) = tokio::join!(
        run_fleet(demo, out, mission_s, started, std::future::pending()),
        watchers
    );
    for t in tasks {
        let _ = t.await;
    }
    let outcome = outcome.expect("demo run");
    let (mut periods_ms, mut compute_us) = (Vec::new(), Vec::new());
    let (mut periods, mut overruns) = (0, 0);
    for (_, report) in &outcome.reports {
        periods += report.periods;
        overruns += report.overruns;
        for file in &report.log.files {
            let (_, messages, _) = read_all(file).expect("log");
            let controls: Vec<ControlState> = messages
                .iter()
                .filter(|m| &*m.topic == "/control")
                .map(|m| m.decode().expect("control"))
                .collect();
            for pair in controls.windows(2) {
                periods_ms.push((pair[1].t - pair[0].t) / scale * 1e3);
            }
            compute_us.extend(controls.iter().map(|c| c.compute_us));
        }
    }
    periods_ms.sort_by(f64::total_cmp);
    compute_us.sort_by(f64::total_cmp);
    Figures {
        period_p99_ms: percentile(&periods_ms, 0.99),
        period_p50_ms: percentile(&periods_ms, 0.5),
        compute_p99_us: percentile(&compute_us, 0.99),
        periods,
        overruns,
        live: outcome.live.unwrap_or_default(),
    }
}

fn main() {
    let numbers: Vec<f64> = std::env::args().filter_map(|a| a.parse().ok()).collect();
    let mission_s = numbers.first().copied().unwrap_or(300.0);
    let scale = numbers.get(1).copied().unwrap_or(40.0);
    let mission = MissionConfig::from_toml_str(DEMO_CONFIG).expect("demo mission");
    let exec = executive::ExecutiveConfig::from_mission(&mission)
        .expect("demo [executive]")
        .expect("demo [executive]");
    if let Some(name) = exec.fleet.and_then(|f| f.key_env) {
        // Before the runtime's threads start.
        std::env::set_var(name, lab::demo::random_key());
    }
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("runtime");
    for clients in [0usize, 1, 3] {
        let dir = tempfile::tempdir().expect("tempdir");
        let f = runtime.block_on(run(clients, mission_s, scale, dir.path()));
        println!(
            "{clients} clients: {} periods ({} overruns), period p50 {:.2} ms p99 {:.2} ms, compute p99 {:.1} us; live published {} rate-limited {} queue full {}",
            f.periods, f.overruns, f.period_p50_ms, f.period_p99_ms, f.compute_p99_us,
            f.live.published, f.live.limited, f.live.queue_full
        );
        println!(
            "bench-figure: live view: control period p99 / compute p99 with {clients} clients | {:.2} ms / {:.1} us (nominal {:.2} ms; {mission_s} s at {scale}x, 3 vehicles)",
            f.period_p99_ms,
            f.compute_p99_us,
            mission.control.dt / scale * 1e3
        );
    }
}
