//! The README's calibration flow, whole, on worlds the tools are not told (issue 26 item 3): a
//! calibration run (`circum demo --virtual --config configs/calibration.toml --sim-model W`),
//! `circum calibrate LOG --out cal.toml`, its `[executive]` keys and maps copied into
//! configs/table3-field-compensated.toml, and that mission on the same world. The worlds' GPS
//! latencies span 0.5-8 s and their actuator maps are off the executive's defaults by -25 % to
//! +30 %; the world is only in `--sim-model`, so the mission's maps are only the belief.
//! Judged by the simulator's truth: the fitted values against the world's, and the calibrated
//! mission's true mean |rho| against the shipped mission's (the default maps and the field
//! model's 4 s latency) on the same world. `--nocapture` prints the table.

mod common;

use std::path::Path;
use std::time::Duration;

use common::circum_in;

/// The executive's default maps (drivers::actuator): 0.015 m/s per motor count, 0.004 rad/s per
/// fin count per m/s.
const DEFAULT_MPS_PER_COUNT: f64 = 0.015;
const DEFAULT_RAD_PER_COUNT_PER_MPS: f64 = 0.004;

/// A world: its GPS latency, its actuation lags and its maps as scales of the defaults.
struct World {
    latency_s: f64,
    turn_lag_s: f64,
    speed_lag_s: f64,
    speed_scale: f64,
    turn_scale: f64,
    current_mps: [f64; 2],
}

impl World {
    fn sim_model(&self) -> String {
        format!(
            "speed_lag_s = {}\nturn_lag_s = {}\ngps_latency_s = {}\ncurrent_mps = [{}, {}]\n\n\
             [actuator.speed]\nmps_per_count = {}\n\n[actuator.turn]\nrad_per_count_per_mps = {}\n",
            self.speed_lag_s,
            self.turn_lag_s,
            self.latency_s,
            self.current_mps[0],
            self.current_mps[1],
            DEFAULT_MPS_PER_COUNT * self.speed_scale,
            DEFAULT_RAD_PER_COUNT_PER_MPS * self.turn_scale,
        )
    }
}

const WORLDS: &[World] = &[
    World {
        latency_s: 0.5,
        turn_lag_s: 2.0,
        speed_lag_s: 3.5,
        speed_scale: 0.75,
        turn_scale: 0.75,
        current_mps: [0.03, 0.05],
    },
    World {
        latency_s: 3.0,
        turn_lag_s: 3.0,
        speed_lag_s: 3.0,
        speed_scale: 0.75,
        turn_scale: 1.3,
        current_mps: [-0.05, 0.0],
    },
    World {
        latency_s: 5.5,
        turn_lag_s: 2.5,
        speed_lag_s: 4.0,
        speed_scale: 1.3,
        turn_scale: 0.75,
        current_mps: [0.0, -0.06],
    },
    World {
        latency_s: 8.0,
        turn_lag_s: 3.0,
        speed_lag_s: 3.0,
        speed_scale: 1.3,
        turn_scale: 1.3,
        current_mps: [0.05, -0.04],
    },
];

/// A number after `key = ` on a line of `text`.
fn value(text: &str, key: &str) -> f64 {
    text.lines()
        .find_map(|l| l.trim().strip_prefix(&format!("{key} = ")))
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or_else(|| panic!("no `{key} = ` in:\n{text}"))
}

/// The true mean |rho| of vehicle 0 in a demo's ground-truth table, and its samples.
fn true_abs_rho(stdout: &str) -> (usize, f64) {
    let mut lines = stdout
        .lines()
        .skip_while(|l| !l.starts_with("ground truth"));
    let row = lines
        .find(|l| l.split_whitespace().next() == Some("0"))
        .unwrap_or_else(|| panic!("no ground-truth row in:\n{stdout}"));
    let cols: Vec<&str> = row.split_whitespace().collect();
    let samples = cols[1].parse().expect("samples");
    let rho = cols[3]
        .parse()
        .unwrap_or_else(|_| panic!("no true mean |rho| in {row:?}"));
    (samples, rho)
}

/// `circum ARGS` in `dir`, which must succeed; its stdout.
fn circum_ok(dir: &Path, args: &[&str]) -> String {
    let (code, out, err) = circum_in(dir, args, Duration::from_secs(300));
    assert_eq!(code, Some(0), "circum {args:?} failed:\n{out}\n{err}");
    out
}

/// The shipped mission with what calibrate wrote: its `[executive]` keys over the mission's,
/// and its maps as `[executive.actuator]` (README step 2).
fn calibrated_mission(shipped: &str, fitted: &str) -> String {
    let mut mission: toml::Table = shipped.parse().expect("the shipped mission");
    let fitted: toml::Table = fitted.parse().expect("calibrate's file");
    let executive = mission
        .get_mut("executive")
        .and_then(toml::Value::as_table_mut)
        .expect("[executive]");
    for (key, v) in fitted["executive"]
        .as_table()
        .expect("[executive] in cal.toml")
    {
        executive.insert(key.clone(), v.clone());
    }
    executive.insert("actuator".into(), fitted["actuator"].clone());
    toml::to_string(&mission).expect("serialize")
}

#[test]
fn the_calibration_flow_finds_worlds_it_is_not_told_and_its_mission_circles_them() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let calibration = root.join("configs/calibration.toml");
    let shipped_path = root.join("configs/table3-field-compensated.toml");
    let shipped = std::fs::read_to_string(&shipped_path).expect("shipped mission");
    let mut table = Vec::new();
    for (k, world) in WORLDS.iter().enumerate() {
        let dir = tempfile::tempdir().expect("tempdir");
        let d = dir.path();
        std::fs::write(d.join("world.toml"), world.sim_model()).expect("write world");
        // 1. the calibration run (a calibration run is not a circle: it exits 0 without one)
        circum_ok(
            d,
            &[
                "demo",
                "--virtual",
                "--config",
                calibration.to_str().unwrap(),
                "--sim-model",
                "world.toml",
                "--out",
                "cal",
            ],
        );
        let log = common::log_file(&d.join("cal"));
        // 2. circum calibrate
        let report = circum_ok(
            d,
            &["calibrate", log.to_str().unwrap(), "--out", "cal.toml"],
        );
        let fitted = std::fs::read_to_string(d.join("cal.toml")).expect("cal.toml");
        // 3. the mission with what calibrate found, and the mission as shipped, on the world
        std::fs::write(
            d.join("calibrated.toml"),
            calibrated_mission(&shipped, &fitted),
        )
        .expect("write mission");
        let judged = |config: &str, out: &str| {
            let stdout = circum_ok(
                d,
                &[
                    "demo",
                    "--virtual",
                    "--config",
                    config,
                    "--sim-model",
                    "world.toml",
                    "--settle",
                    "200",
                    "--out",
                    out,
                ],
            );
            true_abs_rho(&stdout)
        };
        let (samples, calibrated) = judged("calibrated.toml", "calibrated");
        let (_, uncalibrated) = judged(shipped_path.to_str().unwrap(), "shipped");
        let row = (
            k,
            value(&fitted, "fix_latency_s"),
            value(&fitted, "lag_compensation_s"),
            value(&fitted, "mps_per_count") / (DEFAULT_MPS_PER_COUNT * world.speed_scale),
            value(&fitted, "rad_per_count_per_mps")
                / (DEFAULT_RAD_PER_COUNT_PER_MPS * world.turn_scale),
            samples,
            calibrated,
            uncalibrated,
        );
        eprintln!(
            "world {k} (latency {} s, turn lag {} s, maps x{} / x{}): latency {:.2} s, turn lag {:.2} s, maps x{:.3} / x{:.3} of true; {samples} samples, true mean |rho| {calibrated:.3} m calibrated, {uncalibrated:.3} m shipped",
            world.latency_s, world.turn_lag_s, world.speed_scale, world.turn_scale, row.1, row.2, row.3, row.4
        );
        if k == 0 {
            eprintln!("{report}");
        }
        table.push(row);
    }
    // Bands from the measured spreads (2026-12-25, the four worlds, virtual time, so the same on
    // every machine): latency 0.04-0.09 s over the world's (the 0.2 s poll), turn lag within
    // 0.5 %, maps 0.959-0.999 of the world's, 392-399 samples, calibrated true mean |rho|
    // 0.075-0.083 m against 0.114-0.483 m as shipped. The latency's band is the 0.3 s;
    // the lag's and the maps' 10 % about twice the worst seen; |rho| under 0.2 m, twice the worst.
    for (k, latency, lag, speed, turn, samples, calibrated, uncalibrated) in table {
        let world = &WORLDS[k];
        assert!(
            (latency - world.latency_s).abs() < 0.3,
            "world {k}: latency {latency} s for {}",
            world.latency_s
        );
        assert!(
            (lag / world.turn_lag_s - 1.0).abs() < 0.1,
            "world {k}: turn lag {lag} s for {}",
            world.turn_lag_s
        );
        assert!(
            (speed - 1.0).abs() < 0.1 && (turn - 1.0).abs() < 0.1,
            "world {k}: maps x{speed:.3} and x{turn:.3} of the world's"
        );
        assert!(samples > 300, "world {k}: {samples} samples circling");
        assert!(
            calibrated < 0.2 && calibrated < uncalibrated,
            "world {k}: calibrated true mean |rho| {calibrated:.3} m, shipped {uncalibrated:.3} m"
        );
    }
}
