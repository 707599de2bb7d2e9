//! `circum sweep` end to end on a tiny grid, and `circum demo --virtual`: the real binary, each
//! run in virtual time, bounded in wall time.

mod common;

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::{Proc, BIN};

/// Wall time one command may take: a few virtual-time runs of 200-600 mission s (each well
/// under a second alone) and their replay, on a loaded 2-core machine.
const LIMIT: Duration = Duration::from_secs(120);

fn config(stem: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("configs")
        .join(format!("{stem}.toml"))
        .display()
        .to_string()
}

/// Runs `circum ARGS` (bounded, killed on drop); its exit, stdout and stderr.
fn circum(args: &[&str], dir: &Path) -> (bool, String, String) {
    let stdout_path = dir.join("stdout.txt");
    let stderr_path = dir.join("stderr.txt");
    let child = Command::new(BIN)
        .args(args)
        .env("RUST_LOG", "warn")
        .stdout(Stdio::from(std::fs::File::create(&stdout_path).unwrap()))
        .stderr(Stdio::from(std::fs::File::create(&stderr_path).unwrap()))
        .spawn()
        .expect("start circum");
    let status = Proc(child).wait_for(LIMIT);
    let out = Output {
        status,
        stdout: std::fs::read(&stdout_path).unwrap_or_default(),
        stderr: std::fs::read(&stderr_path).unwrap_or_default(),
    };
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Two GPS latencies x two seeds of Table 2's single target, 200 mission s each: four rows in
/// the table and in sweep.csv, in the grid's order, each with its statistics; the runs' logs
/// are removed. A 3 s GPS latency moves the paper-faithful executive (configured for 1 s) off
/// its circle: its true mean |rho| is higher than at 1 s in both seeds.
#[test]
fn a_tiny_grid_gives_one_row_per_run() {
    let dir = tempfile::tempdir().unwrap();
    let grid = dir.path().join("grid.toml");
    std::fs::write(
        &grid,
        "seeds = [21, 22]\n[grid]\ngps_latency_s = [1.0, 3.0]\n",
    )
    .unwrap();
    let out = dir.path().join("sweep");
    let started = Instant::now();
    let (ok, stdout, stderr) = circum(
        &[
            "sweep",
            grid.to_str().unwrap(),
            "--config",
            &config("table2-single-target"),
            "--duration",
            "200",
            "--settle",
            "100",
            "--jobs",
            "2",
            "--out",
            out.to_str().unwrap(),
        ],
        dir.path(),
    );
    eprintln!(
        "{stdout}{stderr}took {:.1} s",
        started.elapsed().as_secs_f64()
    );
    assert!(ok, "circum sweep failed:\n{stdout}\n{stderr}");
    assert!(stdout.contains("4 runs"), "{stdout}");
    let csv = std::fs::read_to_string(out.join("sweep.csv")).expect("sweep.csv");
    let lines: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(
        lines[0],
        [
            "run",
            "gps_latency_s",
            "seed",
            "vehicle",
            "samples",
            "rho_avg",
            "abs_rho_avg",
            "sigma_rho",
            "beta_avg",
            "sigma_beta",
            "gamma_avg",
            "sigma_gamma",
            "true_abs_rho_avg",
            "true_sigma_gamma"
        ]
    );
    assert_eq!(lines.len(), 5, "{csv}");
    let order: Vec<(&str, &str, &str)> = lines[1..].iter().map(|l| (l[0], l[1], l[2])).collect();
    assert_eq!(
        order,
        [
            ("0", "1", "21"),
            ("1", "1", "22"),
            ("2", "3", "21"),
            ("3", "3", "22")
        ]
    );
    let number = |cell: &str| {
        cell.parse::<f64>()
            .unwrap_or_else(|_| panic!("{cell:?} in {csv}"))
    };
    for l in &lines[1..] {
        // 1 Hz fixes while circling from 100 s to 200 s.
        let samples = number(l[4]);
        assert!(
            (90.0..=101.0).contains(&samples),
            "{samples} samples: {csv}"
        );
        for cell in [l[5], l[6], l[7], l[8], l[9], l[12]] {
            assert!(number(cell).is_finite());
        }
        // No peer: no phase.
        assert_eq!((l[10], l[11]), ("-", "-"));
        // |rho| averages at least |rho_avg|.
        assert!(number(l[6]) >= number(l[5]).abs() - 1e-9, "{csv}");
    }
    for seed in 0..2 {
        let (at_1s, at_3s) = (number(lines[1 + seed][12]), number(lines[3 + seed][12]));
        assert!(
            at_3s > at_1s,
            "true mean |rho| {at_3s} at 3 s, {at_1s} at 1 s:\n{csv}"
        );
    }
    assert!(stdout.contains("true_abs_rho_avg"), "{stdout}");
    let left: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("run-"))
        .collect();
    assert!(left.is_empty(), "run directories left: {left:?}");
}

#[test]
fn a_bad_grid_is_refused_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let grid = dir.path().join("grid.toml");
    std::fs::write(&grid, "[grid]\ngps_latency_s = [1.0, -2.0]\n").unwrap();
    let out = dir.path().join("sweep");
    let (ok, _, stderr) = circum(
        &[
            "sweep",
            grid.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert!(!ok);
    assert!(stderr.contains("gps_latency_s = -2"), "{stderr}");
}

/// `circum demo --virtual` prints the same tables as the wall-clock demo, says it ran in
/// virtual time, and refuses a time scale or a live view beside it.
#[test]
fn demo_virtual_prints_the_demo_tables() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let (ok, stdout, stderr) = circum(
        &[
            "demo",
            "--virtual",
            "--config",
            &config("table2-single-target"),
            "--out",
            out.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert!(ok, "{stdout}\n{stderr}");
    for expected in [
        "600 mission s in virtual time",
        "statistics (replay, circumnavigation only)",
        "ground truth (simulator), same samples and targets",
        "figures:",
        "frontseat auv0 memory=uvc-sim-",
    ] {
        assert!(stdout.contains(expected), "{expected:?} not in:\n{stdout}");
    }
    for extra in [["--time-scale", "10"], ["--live", "off"]] {
        let (ok, _, stderr) = circum(&[&["demo", "--virtual"], &extra[..]].concat(), dir.path());
        assert!(
            !ok && stderr.contains("cannot be used with"),
            "{extra:?}: {stderr}"
        );
    }
}

/// A one-at-a-time grid with the paper-faithful executive, as bench/field-model runs it: each
/// key moved alone (the other at the base model's value), the per-key table printed and the
/// figure drawn. The compass deviation alone raises beta_avg (paper convention: |beta|): by
/// 0.084 rad for 0 -> 10 deg at a 0 s latency in this 300 s run (virtual time, the same every
/// run; the controller takes back about half of the 0.175 rad).
#[test]
fn a_one_at_a_time_grid_moves_each_key_alone_and_draws_it() {
    let dir = tempfile::tempdir().unwrap();
    let grid = dir.path().join("grid.toml");
    std::fs::write(
        &grid,
        "vary = \"one_at_a_time\"\n[grid]\ncompass_deviation_deg = [0.0, 10.0]\ngps_latency_s = [0.0, 2.0]\n",
    )
    .unwrap();
    let model = dir.path().join("model.toml");
    std::fs::write(&model, "gps_latency_s = 0.0\ncompass_deviation_deg = 0.0\n").unwrap();
    let out = dir.path().join("sweep");
    let (ok, stdout, stderr) = circum(
        &[
            "sweep",
            grid.to_str().unwrap(),
            "--config",
            &config("table2-single-target"),
            "--sim-model",
            model.to_str().unwrap(),
            "--paper-faithful",
            "--convention",
            "paper",
            "--duration",
            "300",
            "--settle",
            "150",
            "--out",
            out.to_str().unwrap(),
        ],
        dir.path(),
    );
    eprintln!("{stdout}{stderr}");
    assert!(ok, "circum sweep failed:\n{stdout}\n{stderr}");
    assert!(
        stdout.contains("--paper-faithful: the paper's executive"),
        "{stdout}"
    );
    assert!(stdout.contains("4 runs"), "{stdout}");
    let csv = std::fs::read_to_string(out.join("sweep.csv")).expect("sweep.csv");
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    // run, compass_deviation_deg, gps_latency_s, seed, ...: one key away from the base at a time.
    let settings: Vec<(&str, &str)> = rows.iter().map(|r| (r[1], r[2])).collect();
    assert_eq!(settings, [("0", "0"), ("10", "0"), ("0", "0"), ("0", "2")]);
    let beta = |row: &[&str]| row[9].parse::<f64>().expect("beta_avg");
    let raised = beta(&rows[1]) - beta(&rows[0]);
    assert!(
        (0.05..0.12).contains(&raised),
        "10 deg of deviation raised beta_avg by {raised:.3} rad"
    );
    assert!(
        stdout.contains("| compass_deviation_deg | 10 |"),
        "{stdout}"
    );
    assert!(stdout.contains("| gps_latency_s | 0 (base) |"), "{stdout}");
    let png = std::fs::read(out.join("sweep.png")).expect("sweep.png");
    assert!(png.starts_with(b"\x89PNG"), "not a PNG");
}

/// `circum sweep GRID` of Table 2's single target for 200 mission s into `out`, with `extra`.
fn table2_sweep(grid: &Path, out: &Path, extra: &[&str], dir: &Path) -> (bool, String, String) {
    let args = common::table2_sweep_args(grid, out, extra);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    circum(&args, dir)
}

/// Sweeps on a cluster: three shards of a four-point grid, merged, give the very sweep.csv and
/// table one whole run gives (the same seeds, the same rows, whatever the sharding); with one
/// shard's files gone, the merge still writes what it has, names the missing point and exits 1.
#[test]
fn shards_merge_into_the_whole_runs_table() {
    let dir = tempfile::tempdir().unwrap();
    let grid = dir.path().join("grid.toml");
    std::fs::write(
        &grid,
        "seeds = [21, 22]\n[grid]\ngps_latency_s = [1.0, 3.0]\n",
    )
    .unwrap();
    let sweep = |out: &Path, extra: &[&str]| {
        let mut args = vec!["--jobs", "1"];
        args.extend_from_slice(extra);
        table2_sweep(&grid, out, &args, dir.path())
    };
    let whole = dir.path().join("whole");
    let (ok, whole_stdout, stderr) = sweep(&whole, &[]);
    assert!(ok, "{whole_stdout}\n{stderr}");
    let shards = dir.path().join("shards");
    for k in 0..3 {
        let (ok, stdout, stderr) = sweep(&shards, &["--shard", &format!("{k}/3")]);
        assert!(ok, "{stdout}\n{stderr}");
        assert!(stdout.contains(&format!("shard {k} of 3: ")), "{stdout}");
    }
    let merge = |extra: &[&str]| {
        let mut args = vec!["sweep", "merge", shards.to_str().unwrap()];
        args.extend_from_slice(extra);
        circum(&args, dir.path())
    };
    let (ok, stdout, stderr) = merge(&[]);
    assert!(ok, "{stdout}\n{stderr}");
    let read = |p: &Path| std::fs::read_to_string(p).unwrap();
    assert_eq!(
        read(&shards.join("sweep.csv")),
        read(&whole.join("sweep.csv"))
    );
    // The table is the whole run's, line for line.
    let table = |text: &str| -> Vec<String> {
        text.lines()
            .filter(|l| {
                l.starts_with('#') || l.starts_with("run") || l.starts_with(char::is_numeric)
            })
            .filter(|l| !l.contains(" rows written to "))
            .map(str::to_string)
            .collect()
    };
    assert_eq!(table(&stdout), table(&whole_stdout));
    assert!(
        stdout.contains("merged 3 shard(s): 4 of 4 points"),
        "{stdout}"
    );

    for ext in ["csv", "toml"] {
        std::fs::remove_file(shards.join(format!("sweep-shard-0002-of-0003.{ext}"))).unwrap();
    }
    let (ok, _, stderr) = merge(&["--force"]);
    assert!(!ok);
    assert!(
        stderr.contains("point 2 missing: no files of its shard, 2 of 3"),
        "{stderr}"
    );
    assert!(stderr.contains("1 of 4 points have no rows"), "{stderr}");
}

/// `deploy/cluster/slurm-sweep.sh` as SLURM runs it (each task with its array id and count in
/// the environment): two tasks of a tiny grid, then `sweep merge`, give every point's rows.
#[test]
fn the_slurm_array_script_runs_its_shard_and_the_shards_merge() {
    let dir = tempfile::tempdir().unwrap();
    let grid = dir.path().join("grid.toml");
    std::fs::write(&grid, "[grid]\ngps_latency_s = [1.0, 2.0, 3.0]\n").unwrap();
    let out = dir.path().join("out");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("deploy/cluster/slurm-sweep.sh");
    for task in 0..2 {
        let child = Command::new("bash")
            .arg(&script)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .env("SLURM_ARRAY_TASK_ID", task.to_string())
            .env("SLURM_ARRAY_TASK_COUNT", "2")
            .env("CIRCUM", BIN)
            .env("GRID", &grid)
            .env("CONFIG", config("table2-single-target"))
            .env("SIM_MODEL", "configs/uvc-sim-model-field-paper.toml")
            .env("OUT", &out)
            .env("EXTRA", "--duration 200 --settle 100")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("bash");
        let status = Proc(child).wait_for(LIMIT);
        assert!(status.success(), "task {task}: {status:?}");
    }
    let (ok, stdout, stderr) = circum(&["sweep", "merge", out.to_str().unwrap()], dir.path());
    assert!(ok, "{stdout}\n{stderr}");
    assert!(
        stdout.contains("merged 2 shard(s): 3 of 3 points"),
        "{stdout}"
    );
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let runs: Vec<&str> = csv.lines().skip(1).map(|l| &l[..1]).collect();
    assert_eq!(runs, ["0", "1", "2"], "{csv}");
}

/// `deploy/cluster/slurm-zoo.sh` as SLURM runs it: two tasks share the zoo's draws (here the
/// resting animal, three vehicles, two draws), a merge before the second names its missing draw,
/// and a merge after prints the zoo's row over both.
#[test]
fn the_slurm_zoo_script_runs_its_draws_and_the_merge_prints_the_table() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("zoo");
    let root = env!("CARGO_MANIFEST_DIR");
    let bench = |envs: &[(&str, &str)]| {
        let child = Command::new("bash")
            .arg(Path::new(root).join("bench/tracking"))
            .args(["1", "1", "2"])
            .current_dir(root)
            .envs(envs.iter().copied())
            .env("CIRCUM", BIN)
            .env("ZOO_DIR", &out)
            .env("PARTS", "3")
            .env("ZOO_ANIMALS", "resting")
            .env("ZOO_FLEETS", "three-vehicles")
            .stdout(std::fs::File::create(dir.path().join("stdout.txt")).unwrap())
            .stderr(std::fs::File::create(dir.path().join("stderr.txt")).unwrap())
            .spawn()
            .expect("bash");
        let status = Proc(child).wait_for(LIMIT);
        let read = |f: &str| std::fs::read_to_string(dir.path().join(f)).unwrap();
        (status.success(), read("stdout.txt"), read("stderr.txt"))
    };
    let task = |k: &str| {
        let child = Command::new("bash")
            .arg(Path::new(root).join("deploy/cluster/slurm-zoo.sh"))
            .current_dir(root)
            .env("SLURM_ARRAY_TASK_ID", k)
            .env("SLURM_ARRAY_TASK_COUNT", "2")
            .env("CIRCUM", BIN)
            .env("OUT", &out)
            .env("ZOO_SEEDS", "2")
            .env("ZOO_ANIMALS", "resting")
            .env("ZOO_FLEETS", "three-vehicles")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("bash");
        let status = Proc(child).wait_for(LIMIT);
        assert!(status.success(), "task {k}: {status:?}");
    };
    task("0");
    assert!(out.join("three-vehicles-resting-seed0.tracking").exists());
    assert!(!out.join("three-vehicles-resting-seed1.tracking").exists());
    let (ok, _, stderr) = bench(&[("ZOO_TASK", "merge")]);
    assert!(!ok, "{stderr}");
    assert!(
        stderr.contains("three-vehicles-resting-seed1.tracking: no score")
            && stderr.contains("1 draws of the zoo have no score"),
        "{stderr}"
    );
    task("1");
    let (ok, stdout, stderr) = bench(&[("ZOO_TASK", "merge")]);
    assert!(ok, "{stdout}\n{stderr}");
    assert!(
        stdout
            .lines()
            .any(|l| l.starts_with("| resting | three | ") && l.ends_with("| 0 of 2 (10.0 m) |")),
        "{stdout}"
    );
}
