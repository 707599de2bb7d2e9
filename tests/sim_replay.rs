//! `circum sim` writes the executive's MCAP topics, and `circum replay stats` reads them back:
//! the Fig. 2 run's recomputed statistics match what the simulator's own rows say.

use std::process::Command;

/// Runs `circum sim` on the Fig. 2 config into `out` (no figures); its MCAP logs, sorted.
fn fig2_sim_logs(out: &std::path::Path) -> Vec<std::path::PathBuf> {
    fig2_sim_logs_with(out, &[])
}

/// The same with more arguments for `circum sim`.
fn fig2_sim_logs_with(out: &std::path::Path, extra: &[&str]) -> Vec<std::path::PathBuf> {
    let sim = Command::new(env!("CARGO_BIN_EXE_circum"))
        .args([
            "sim",
            "configs/fig2-ten-robots.toml",
            "--no-figures",
            "--out",
        ])
        .arg(out)
        .args(extra)
        .output()
        .unwrap();
    assert!(
        sim.status.success(),
        "{}",
        String::from_utf8_lossy(&sim.stderr)
    );
    let mut logs: Vec<_> = std::fs::read_dir(out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    logs.sort();
    logs
}

/// `circum replay stats --json` over `logs`, parsed.
fn replay_stats(logs: &[std::path::PathBuf]) -> serde_json::Value {
    let stats = Command::new(env!("CARGO_BIN_EXE_circum"))
        .args(["replay", "stats", "--json"])
        .args(logs)
        .output()
        .unwrap();
    assert!(
        stats.status.success(),
        "{}",
        String::from_utf8_lossy(&stats.stderr)
    );
    serde_json::from_slice(&stats.stdout).unwrap()
}

#[test]
fn replay_of_the_fig2_simulation_gives_its_phase_spacing_and_radius() {
    let out = tempfile::tempdir().unwrap();
    let logs = fig2_sim_logs(out.path());
    assert_eq!(logs.len(), 10, "one log per vehicle");
    let json = replay_stats(&logs);
    let tests = json["tests"].as_array().unwrap();
    assert_eq!(tests.len(), 10);
    let spacing = std::f64::consts::TAU / 10.0;
    let mut with_neighbour = 0;
    for t in tests {
        // Fig. 2 converges within ~9 s of 300 s; the Euler offset is -0.08 m (paper-notes).
        let rho = t["rho_avg"].as_f64().unwrap();
        assert!(rho.abs() < 0.2, "rho_avg {rho} in {t}");
        if let Some(gamma) = t["gamma_avg"].as_f64() {
            with_neighbour += 1;
            assert!(
                (gamma - spacing).abs() < 0.02,
                "gamma_avg {gamma} vs {spacing} in {t}"
            );
        }
    }
    // Robot 0 heads the chain: it has no predecessor.
    assert_eq!(with_neighbour, 9);
}

/// Each vehicle's log holds the reports of its predecessor and successor only (a fleet's logs
/// grow as n, not n^2), and that is enough: one vehicle's log alone gives its gamma.
#[test]
fn one_vehicles_log_alone_gives_its_gamma_from_the_neighbours_it_logged() {
    let out = tempfile::tempdir().unwrap();
    let logs = fig2_sim_logs(out.path());
    // Per log, how many reports each sender has in it.
    let senders = |log: &std::path::Path| {
        let (info, messages, _) = telemetry::read::read_all(log).unwrap();
        let mut senders = std::collections::BTreeMap::new();
        for m in &messages {
            if let Ok(telemetry::Telemetry::PeerReport(p)) = m.telemetry() {
                *senders.entry(p.id.to_string()).or_insert(0usize) += 1;
            }
        }
        (info.vehicle.unwrap_or_default(), senders)
    };
    let heard: Vec<_> = logs.iter().map(|l| senders(l)).collect();
    // The chain's two ends hear one neighbour, the eight inside two, each every step (3000).
    let mut sizes: Vec<usize> = heard.iter().map(|(_, s)| s.len()).collect();
    sizes.sort();
    assert_eq!(sizes, [1, 1, 2, 2, 2, 2, 2, 2, 2, 2], "{heard:?}");
    for (own, s) in &heard {
        assert!(
            s.values().all(|&n| n == 3000) && !s.contains_key(own),
            "{own}: {s:?}"
        );
    }
    let log = &logs[heard.iter().position(|(_, s)| s.len() == 2).unwrap()];

    let json = replay_stats(std::slice::from_ref(log));
    let gamma = json["tests"][0]["gamma_avg"]
        .as_f64()
        .expect("a gamma from one log");
    let spacing = std::f64::consts::TAU / 10.0;
    assert!(
        (gamma - spacing).abs() < 0.02,
        "gamma_avg {gamma} vs {spacing}"
    );
}

/// The logs' compression changes their size, not what replay reads from them.
#[test]
fn compressed_sim_logs_replay_as_the_uncompressed_ones() {
    let stats = |logs: &[std::path::PathBuf]| {
        let mut json = replay_stats(logs);
        // A test's name is its file's, stamped with the second it was written; the rest must
        // not differ.
        for test in json["tests"].as_array_mut().unwrap() {
            test.as_object_mut().unwrap().remove("name");
        }
        json
    };
    let bytes = |logs: &[std::path::PathBuf]| -> u64 {
        logs.iter()
            .map(|l| std::fs::metadata(l).unwrap().len())
            .sum()
    };
    let plain_dir = tempfile::tempdir().unwrap();
    let plain = fig2_sim_logs(plain_dir.path());
    let reference = stats(&plain);
    for (compression, at_most) in [("lz4", 0.5), ("zstd", 0.4)] {
        let dir = tempfile::tempdir().unwrap();
        let logs = fig2_sim_logs_with(dir.path(), &["--log-compression", compression]);
        assert_eq!(logs.len(), 10);
        // Measured: 17.4 MB with lz4 and 12.0 MB with zstd against 54.8 MB uncompressed.
        let ratio = bytes(&logs) as f64 / bytes(&plain) as f64;
        assert!(
            ratio < at_most,
            "{compression}: {ratio:.2} of the uncompressed size"
        );
        assert_eq!(stats(&logs), reference, "{compression}");
    }
}
