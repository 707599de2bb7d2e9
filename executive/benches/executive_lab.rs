//! End-to-end executive numbers against the in-process simulated Iver2 (`uvc_sim`):
//! the latency from the frontseat's answer (`$OSI`) arriving to the command computed from it being
//! written (p50, p99), and the resident memory over a long simulated mission (sampled from
//! /proc/self/status; it must stay flat). A bench binary (harness = false) printing its numbers.
//!
//! `cargo bench -p executive --bench executive_lab [-- MISSION_S TIME_SCALE [DT]]` (default 3600 s
//! at 100x, the lab mission's control period; DT replaces it, e.g. 0.1 for the 10 Hz case).

use std::time::{Duration, SystemTime};

use drivers::transport::TransportConfig;
use executive::{self, RunOptions};
use mission::config::MissionConfig;
use uvc_sim::{ServeOptions, Server, SimConfig};

const LAB: &str = include_str!("../../configs/lab-one-vehicle.toml");

fn rss_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i]
}

fn main() {
    // `cargo bench` passes `--bench`; take the numbers that parse.
    let numbers: Vec<f64> = std::env::args().filter_map(|a| a.parse().ok()).collect();
    let mission_s = numbers.first().copied().unwrap_or(3600.0);
    let scale = numbers.get(1).copied().unwrap_or(100.0);
    let dt = numbers.get(2).copied();
    let runtime = tokio::runtime::Runtime::new().expect("runtime");
    runtime.block_on(async move {
        let mut sim = SimConfig::default();
        for v in &mut sim.vehicle {
            v.start_in_mission = true;
        }
        if sim.vehicle.is_empty() {
            sim.vehicle.push(Default::default());
            sim.vehicle[0].start_in_mission = true;
        }
        let server = Server::start(
            sim,
            ServeOptions {
                port: Some(0),
                time_scale: Some(scale),
                pty: false,
                truth_dir: None,
                ..ServeOptions::default()
            },
        )
        .await
        .expect("uvc-sim");
        let address = server.endpoints()[0].tcp.to_string();
        let mut mission = MissionConfig::from_toml_str(LAB).expect("lab config");
        if let Some(dt) = dt {
            mission.control.dt = dt;
        }
        let period = mission.control.dt;
        let mut exec = executive::ExecutiveConfig::from_mission(&mission)
            .expect("valid [executive]")
            .expect("[executive]");
        exec.vehicles[0]
            .frontseat
            .as_mut()
            .expect("frontseat")
            .transport = TransportConfig::Tcp { address };
        let dir = tempfile::tempdir().expect("tempdir");
        let options = RunOptions {
            vehicle: 0,
            time_scale: scale,
            duration: Some(mission_s),
            log_dir: Some(dir.path().to_path_buf()),
            config_text: LAB.to_string(),
            clock: std::sync::Arc::new(executive::core::ScaledUtc::new(
                executive::core::clock::unix_s(SystemTime::now()),
                scale,
            )),
            run_id: telemetry::write::new_run_id(),
            start_mission: None,
            live: None,
            datagrams: executive::run::Datagrams::Udp,
        };
        let run = tokio::spawn(async move {
            executive::run(&mission, &exec, options, std::future::pending()).await
        });
        tokio::pin!(run);
        let mut samples: Vec<(f64, u64)> = Vec::new();
        let started = std::time::Instant::now();
        let mut tick = tokio::time::interval(Duration::from_secs(1));
        let report = loop {
            tokio::select! {
                r = &mut run => break r.expect("run task").expect("run"),
                _ = tick.tick() => samples.push((started.elapsed().as_secs_f64() * scale, rss_kib().unwrap_or(0))),
            }
        };
        let _ = server.shutdown().await;
        let mut lat = report.answer_to_command_s.clone();
        lat.sort_by(f64::total_cmp);
        println!(
            "mission {mission_s} s at {scale}x: {} periods, {} overruns, {} messages logged",
            report.periods, report.overruns, report.log.messages
        );
        println!(
            "answer -> command written: n {} p50 {:.3} ms p99 {:.3} ms max {:.3} ms",
            lat.len(),
            percentile(&lat, 0.5) * 1e3,
            percentile(&lat, 0.99) * 1e3,
            lat.last().copied().unwrap_or(f64::NAN) * 1e3
        );
        // Resident memory: first sample after the first 10% of the mission, then the rest.
        let skip = samples.len() / 10;
        let steady: Vec<u64> = samples.iter().skip(skip).map(|s| s.1).collect();
        let (lo, hi) = (
            steady.iter().copied().min().unwrap_or(0),
            steady.iter().copied().max().unwrap_or(0),
        );
        println!(
            "resident memory: {} KiB at start, {} KiB after 10% of the mission, min {lo} max {hi} KiB over the rest, {} KiB at the end",
            samples.first().map_or(0, |s| s.1),
            steady.first().copied().unwrap_or(0),
            steady.last().copied().unwrap_or(0)
        );
        // The lines bench/run puts in its summary.
        println!(
            "bench-figure: executive: answer -> command latency p50 / p99 | {:.3} / {:.3} ms ({} answers, {mission_s} s at {scale}x, dt {period} s)",
            percentile(&lat, 0.5) * 1e3,
            percentile(&lat, 0.99) * 1e3,
            lat.len()
        );
        println!(
            "bench-figure: executive: control periods / overruns | {} / {} ({mission_s} s at {scale}x, dt {period} s)",
            report.periods, report.overruns
        );
        println!(
            "bench-figure: executive: RSS after 10% / min / max / end (with in-process sim) | {:.1} / {:.1} / {:.1} / {:.1} MiB (dt {period} s)",
            steady.first().copied().unwrap_or(0) as f64 / 1024.0,
            lo as f64 / 1024.0,
            hi as f64 / 1024.0,
            steady.last().copied().unwrap_or(0) as f64 / 1024.0
        );
        let step = (samples.len() / 10).max(1);
        let series: Vec<String> = samples
            .iter()
            .step_by(step)
            .map(|(t, k)| format!("{t:.0}s:{k}"))
            .collect();
        println!("rss series (mission s: KiB): {}", series.join(" "));
    });
}
