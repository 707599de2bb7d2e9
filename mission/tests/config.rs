//! Mission-file parsing: every error names its key; distributions are seeded and land where asked.

use mission::agent::{StartMode, StartWhen};
use mission::config::{ConfigError, DistributionConfig, MissionConfig};

const BASE: &str = r#"
duration = 60.0
seed = 3

[control]
k_rho = 0.3
k_beta = 1.5
k_gamma = 0.5
v_nom = 2.5
v_min = 1.0
v_max = 3.0
dt = 0.1

[formation]
radius = 8.0
rho_o = 2.0

[[vehicles]]
id = 0

[[vehicles]]
id = 1
pose = { x = 1.0, y = 2.0, theta = 0.5 }
radius = 10.0
start = "circumnavigate"

[[targets]]
points = [[0.0, 0.0]]
"#;

fn parse(text: &str) -> Result<MissionConfig, ConfigError> {
    MissionConfig::from_toml_str(text)
}

/// The base file with `from` replaced by `to` (the replacement must happen).
fn edited(from: &str, to: &str) -> String {
    assert!(BASE.contains(from), "BASE lacks {from:?}");
    BASE.replacen(from, to, 1)
}

fn error_text(text: &str) -> String {
    match parse(text) {
        Ok(_) => panic!("accepted a bad config:\n{text}"),
        Err(e) => e.to_string(),
    }
}

fn invalid_keys(text: &str) -> Vec<String> {
    match parse(text) {
        Err(ConfigError::Invalid(problems)) => problems.into_iter().map(|p| p.key).collect(),
        Err(other) => panic!("expected value problems, got {other}"),
        Ok(_) => panic!("accepted a bad config:\n{text}"),
    }
}

#[test]
fn base_parses_with_defaults() {
    let c = parse(BASE).unwrap();
    assert_eq!(c.n(), 2);
    assert_eq!(c.steps(), 600);
    assert_eq!(c.formation.phase_offset, None);
    // No tau: sec. 2.4's minimal one, ceil(1 / (omega_max dt)); BASE sets no omega_max, so the
    // Euler model's pi / dt gives 1 step.
    assert_eq!(c.formation.tau, None);
    assert_eq!(c.tau(), 1);
    assert_eq!(c.vehicles[0].start, StartMode::Initialise);
    assert_eq!(c.vehicles[1].start, StartMode::Circumnavigate);
    assert_eq!(c.vehicle_radius(0), 8.0);
    assert_eq!(c.vehicle_radius(1), 10.0);
    assert_eq!(c.vehicles[1].pose.unwrap().theta, 0.5);
    assert_eq!(c.initial_target_points(), vec![vec![[0.0, 0.0]]]);
}

#[test]
fn unknown_keys_are_named() {
    let text = edited("k_rho = 0.3", "k_rhoo = 0.3");
    let msg = error_text(&text);
    assert!(msg.contains("k_rhoo"), "{msg}");

    let text = edited("id = 0\n", "id = 0\ncolour = \"red\"\n");
    let msg = error_text(&text);
    assert!(msg.contains("colour"), "{msg}");

    let text = edited("[formation]", "[formaton]");
    let msg = error_text(&text);
    assert!(msg.contains("formaton"), "{msg}");

    let text = edited(
        "points = [[0.0, 0.0]]",
        "distribution = { kind = \"disc\", center = [0.0, 0.0], radius = 3.0, count = 5, sigma = 1.0 }",
    );
    let msg = error_text(&text);
    assert!(msg.contains("sigma"), "{msg}");
}

#[test]
fn missing_and_mistyped_keys_are_named() {
    let msg = error_text(&edited("k_gamma = 0.5\n", ""));
    assert!(msg.contains("k_gamma"), "{msg}");
    let msg = error_text(&edited("v_nom = 2.5", "v_nom = \"fast\""));
    assert!(msg.contains("v_nom"), "{msg}");
    let msg = error_text(&edited(
        "start = \"circumnavigate\"",
        "start = \"sideways\"",
    ));
    assert!(msg.contains("start") && msg.contains("sideways"), "{msg}");
    let msg = error_text(&edited(
        "points = [[0.0, 0.0]]",
        "distribution = { kind = \"spiral\", count = 5 }",
    ));
    assert!(msg.contains("spiral"), "{msg}");
}

#[test]
fn bad_values_name_their_keys() {
    assert_eq!(
        invalid_keys(&edited("k_rho = 0.3", "k_rho = -0.3")),
        ["control.k_rho"]
    );
    assert_eq!(
        invalid_keys(&edited("dt = 0.1", "dt = 0.0")),
        ["control.dt"]
    );
    assert_eq!(
        invalid_keys(&edited("v_nom = 2.5", "v_nom = 3.5")),
        ["control.v_nom"]
    );
    assert_eq!(
        invalid_keys(&edited("rho_o = 2.0", "rho_o = 8.0")),
        ["formation.rho_o"]
    );
    assert_eq!(
        invalid_keys(&edited("radius = 8.0", "radius = 8.0\nphase_offset = 7.0")),
        ["formation.phase_offset"]
    );
    assert_eq!(
        invalid_keys(&edited("radius = 10.0", "radius = 1.0")),
        ["vehicles[1].radius"]
    );
    assert_eq!(
        invalid_keys(&edited("id = 1", "id = 0")),
        ["vehicles[1].id"]
    );
    assert_eq!(
        invalid_keys(&edited("duration = 60.0", "duration = nan")),
        ["duration"]
    );
    assert_eq!(
        invalid_keys(&edited("points = [[0.0, 0.0]]", "points = []")),
        ["targets[0].points"]
    );
    assert_eq!(
        invalid_keys(&edited(
            "points = [[0.0, 0.0]]",
            "distribution = { kind = \"gaussian\", center = [0.0, 0.0], sigma = [1.0, -1.0], count = 0 }"
        )),
        ["targets[0].distribution.sigma", "targets[0].distribution.count"]
    );
    assert_eq!(
        invalid_keys(&edited(
            "points = [[0.0, 0.0]]",
            "points = [[0.0, 0.0]]\njumps = [{ t = 30.0, to = [1.0, 1.0] }, { t = 20.0, to = [2.0, 2.0] }, { t = 90.0, to = [0.0, 0.0] }]"
        )),
        ["targets[0].jumps[1].t", "targets[0].jumps[2].t"]
    );
    assert_eq!(
        invalid_keys(&edited(
            "points = [[0.0, 0.0]]",
            "points = [[0.0, 0.0]]\ndistribution = { kind = \"disc\", center = [0.0, 0.0], radius = 1.0, count = 3 }"
        )),
        ["targets[0]"]
    );
    // The message carries the number.
    let msg = error_text(&edited("k_rho = 0.3", "k_rho = -0.3"));
    assert!(
        msg.contains("control.k_rho") && msg.contains("-0.3"),
        "{msg}"
    );
}

#[test]
fn several_problems_are_all_reported() {
    let text = edited("k_rho = 0.3", "k_rho = 0.0").replacen("dt = 0.1", "dt = -1.0", 1);
    assert_eq!(invalid_keys(&text), ["control.k_rho", "control.dt"]);
}

fn group_points(dist: &str, seed: u64) -> Vec<[f64; 2]> {
    let text = edited("points = [[0.0, 0.0]]", &format!("distribution = {dist}")).replacen(
        "seed = 3",
        &format!("seed = {seed}"),
        1,
    );
    let c = parse(&text).unwrap();
    c.initial_target_points().remove(0)
}

#[test]
fn distributions_are_seeded_and_land_where_asked() {
    let disc = "{ kind = \"disc\", center = [10.0, -5.0], radius = 4.0, count = 2000 }";
    let a = group_points(disc, 1);
    assert_eq!(a.len(), 2000);
    assert_eq!(a, group_points(disc, 1), "same seed, same points");
    assert_ne!(a, group_points(disc, 2), "another seed, other points");
    let r: Vec<f64> = a.iter().map(|p| (p[0] - 10.0).hypot(p[1] + 5.0)).collect();
    assert!(r.iter().all(|&r| r <= 4.0));
    // Uniform over the area: half the points within radius 4 / sqrt(2).
    let inner = r.iter().filter(|&&r| r < 4.0 / 2f64.sqrt()).count() as f64 / 2000.0;
    assert!((inner - 0.5).abs() < 0.05, "inner fraction {inner}");

    let ring = "{ kind = \"ring\", center = [0.0, 0.0], radius = 15.0, width = 2.0, count = 500 }";
    for p in group_points(ring, 1) {
        let r = p[0].hypot(p[1]);
        assert!((14.0..=16.0).contains(&r), "ring point at r = {r}");
    }

    let line = "{ kind = \"line\", from = [0.0, 0.0], to = [20.0, 0.0], count = 300 }";
    for p in group_points(line, 1) {
        assert!(p[1] == 0.0 && (0.0..=20.0).contains(&p[0]), "{p:?}");
    }

    let gauss = "{ kind = \"gaussian\", center = [3.0, 4.0], sigma = [2.0, 0.5], count = 4000 }";
    let g = group_points(gauss, 9);
    let n = g.len() as f64;
    let mx = g.iter().map(|p| p[0]).sum::<f64>() / n;
    let my = g.iter().map(|p| p[1]).sum::<f64>() / n;
    let sx = (g.iter().map(|p| (p[0] - mx).powi(2)).sum::<f64>() / n).sqrt();
    let sy = (g.iter().map(|p| (p[1] - my).powi(2)).sum::<f64>() / n).sqrt();
    assert!(
        (mx - 3.0).abs() < 0.1 && (my - 4.0).abs() < 0.05,
        "mean {mx}, {my}"
    );
    assert!(
        (sx - 2.0).abs() < 0.1 && (sy - 0.5).abs() < 0.03,
        "sigma {sx}, {sy}"
    );
}

#[test]
fn groups_draw_from_their_own_streams() {
    let text = edited(
        "points = [[0.0, 0.0]]",
        "distribution = { kind = \"disc\", center = [0.0, 0.0], radius = 4.0, count = 10 }\n\n[[targets]]\ndistribution = { kind = \"disc\", center = [0.0, 0.0], radius = 4.0, count = 10 }",
    );
    let c = parse(&text).unwrap();
    let groups = c.initial_target_points();
    assert_eq!(groups.len(), 2);
    assert_ne!(groups[0], groups[1]);
    assert!(matches!(
        c.targets[1].distribution,
        Some(DistributionConfig::Disc { count: 10, .. })
    ));
}

#[test]
fn shipped_configs_parse() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../configs");
    let mut seen = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        // uvc-sim*.toml files are the simulated frontseat's, not missions.
        if path.extension().is_some_and(|e| e == "toml") && !name.starts_with("uvc-sim") {
            let text = std::fs::read_to_string(&path).unwrap();
            if let Err(e) = parse(&text) {
                panic!("{name}: {e}");
            }
            seen += 1;
        }
    }
    assert!(seen >= 6, "only {seen} mission configs found");
}

fn check_error(text: &str) -> String {
    let config = parse(text).expect("values are fine");
    match config.check() {
        Ok(_) => panic!("an unstable config was accepted:\n{text}"),
        Err(e) => {
            assert!(matches!(e, ConfigError::Unstable(_)), "{e}");
            e.to_string()
        }
    }
}

#[test]
fn unstable_gains_are_refused_naming_the_bound() {
    // a = K_rho v_max dt = 20 * 3 * 0.1 = 6 >= K_beta = 1.5: the (rho, beta) determinant bound.
    let msg = check_error(&edited("k_rho = 0.3", "k_rho = 20.0"));
    assert!(
        msg.contains("K_beta") && msg.contains("a = K_rho v dt < K_beta"),
        "{msg}"
    );
    assert!(msg.contains("v = 3"), "{msg}");

    // K_gamma = 0.9 with two vehicles: eigenvalue 1 - 2 * 0.9 = -0.8 is fine, but with the
    // ten of Fig. 2 the chain has 1 - 1.8 + 1.8 cos(9 pi / 10) = -2.51: refused.
    let mut ten = BASE.replacen("k_gamma = 0.5", "k_gamma = 0.9", 1);
    for id in 2..10 {
        ten.push_str(&format!(
            "\n[[vehicles]]\nid = {id}\npose = {{ x = {}.0, y = 5.0 }}\n",
            id * 3
        ));
    }
    let msg = check_error(&ten);
    assert!(
        msg.contains("phase-chain") && msg.contains("n = 10"),
        "{msg}"
    );
    let two = BASE.replacen("k_gamma = 0.5", "k_gamma = 0.9", 1);
    parse(&two)
        .unwrap()
        .check()
        .expect("n = 2 with K_gamma = 0.9 is stable");
}

#[test]
fn check_derives_facts_and_warnings() {
    let (config, facts) = MissionConfig::load(BASE).unwrap();
    assert_eq!(facts.n, 2);
    assert_eq!(facts.allocation.clusters.len(), 1);
    assert_eq!(facts.placed, [true, false]);
    // The placed vehicle lands in the annulus [r_max + R, r_max + 3 R] = [16, 32] m.
    let p = facts.initial_poses[0];
    let r = p.x.hypot(p.y);
    assert!((16.0..=32.0).contains(&r), "placed at r = {r}");
    // Default phase offset 2 pi / n_c, own radius per vehicle.
    assert!((facts.agent_configs[0].delta_gamma - std::f64::consts::PI).abs() < 1e-12);
    assert_eq!(facts.agent_configs[1].r_des, 10.0);
    assert_eq!(facts.agent_configs[1].start, StartMode::Circumnavigate);
    assert_eq!(config.steps(), 600);
    // No turn-rate limit: the eq. 16 aliasing warning names the radius where it starts.
    assert!(
        facts.warnings.iter().any(|w| w.contains("omega_max")),
        "{:?}",
        facts.warnings
    );
    let limited = edited("rho_o = 2.0", "rho_o = 2.0\nomega_max = 1.0");
    let (_, facts) = MissionConfig::load(&limited).unwrap();
    assert!(facts.warnings.is_empty(), "{:?}", facts.warnings);
    assert_eq!(facts.agent_configs[0].omega_max, Some(1.0));

    // eq. 21: v_max above K_beta^2 / (4 K_rho dt) = 2.25 / (4 * 0.3 * 1.0) = 1.875 warns.
    let slow = limited.replacen("dt = 0.1", "dt = 1.0", 1);
    let (_, facts) = MissionConfig::load(&slow).unwrap();
    assert!(
        facts
            .warnings
            .iter()
            .any(|w| w.contains("eq. 21") && w.contains("1.875")),
        "{:?}",
        facts.warnings
    );
}

/// `formation.start_when`: our barrier by default, sec. 2.5's test when asked; a misspelt value
/// is refused naming the key. A cluster whose boundary points lie at or beyond R_des + rho_o
/// from its centre can only start by the timeout, and check says so.
#[test]
fn start_when_chooses_the_start_test() {
    let (config, facts) = MissionConfig::load(BASE).unwrap();
    assert_eq!(config.formation.start_when, StartWhen::AllWaiting);
    assert!(facts
        .agent_configs
        .iter()
        .all(|c| c.start_when == StartWhen::AllWaiting));
    let paper = edited(
        "rho_o = 2.0",
        "rho_o = 2.0\nstart_when = \"all_close_to_centre\"",
    );
    let (config, facts) = MissionConfig::load(&paper).unwrap();
    assert_eq!(config.formation.start_when, StartWhen::AllCloseToCentre);
    assert!(facts
        .agent_configs
        .iter()
        .all(|c| c.start_when == StartWhen::AllCloseToCentre));
    // one target: r_max = R_des = 8 m < 8 + 2 m, so no warning about the start
    assert!(
        !facts.warnings.iter().any(|w| w.contains("start_when")),
        "{:?}",
        facts.warnings
    );
    // two targets 12 m apart: r_max = 6 + 8 = 14 m >= 10 m
    let spread = paper.replacen(
        "points = [[0.0, 0.0]]",
        "points = [[-6.0, 0.0], [6.0, 0.0]]",
        1,
    );
    let (_, facts) = MissionConfig::load(&spread).unwrap();
    let warning = facts.warnings.iter().find(|w| w.contains("start_when"));
    assert!(
        warning.is_some_and(|w| w.contains("r_max = 14 m") && w.contains("R_des + rho_o = 10 m")),
        "{:?}",
        facts.warnings
    );
    let text = error_text(&edited(
        "rho_o = 2.0",
        "rho_o = 2.0\nstart_when = \"all_close\"",
    ));
    assert!(
        text.contains("all_close") && text.contains("start_when"),
        "{text}"
    );
}

#[test]
fn readme_example_is_a_valid_mission() {
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/missions.md"))
            .unwrap();
    let start = readme
        .find("```toml\n")
        .expect("docs/missions.md has a toml example")
        + "```toml\n".len();
    let len = readme[start..].find("```").unwrap();
    let (config, facts) = MissionConfig::load(&readme[start..start + len]).unwrap();
    assert_eq!(config.n(), 1);
    assert_eq!(facts.targets.len(), 500);
    assert_eq!(config.targets[0].jumps.len(), 1);
}

#[test]
fn coordinates_speeds_and_lengths_are_bounded() {
    let far = error_text(&edited("points = [[0.0, 0.0]]", "points = [[1e300, 0.0]]"));
    assert!(
        far.contains("targets[0].points[0]: [1e300, 0] is more than 1000000 m from the origin"),
        "{far}"
    );
    let pose = error_text(&edited("x = 1.0, y = 2.0", "x = -2e6, y = 2.0"));
    assert!(
        pose.contains("vehicles[1].pose.x: x = -2000000 must be in [-1000000, 1000000] m"),
        "{pose}"
    );
    let fast = error_text(&edited(
        "points = [[0.0, 0.0]]",
        "points = [[0.0, 0.0]]\nmotion = { v = 1e300 }",
    ));
    assert!(
        fast.contains("targets[0].motion.v: v = 1e300 must be in [-100, 100] m/s"),
        "{fast}"
    );
    let long = error_text(&edited("duration = 60.0", "duration = 1e300"));
    assert!(
        long.contains("duration: duration = 1e300 must be at most 10000000 s"),
        "{long}"
    );
    assert!(!long.contains("steps"), "said twice: {long}");
    let slow = error_text(&edited("dt = 0.1", "dt = 1e3"));
    assert!(
        slow.contains("control.dt: dt = 1000 must be at most 60 s"),
        "{slow}"
    );
    // dt = 1e-300: a step count of 301 digits, shown short.
    let tiny = error_text(&edited("dt = 0.1", "dt = 1e-300"));
    assert!(
        tiny.contains("duration / dt = 6e301 steps is more than the 100000000 allowed"),
        "{tiny}"
    );
}

#[test]
fn the_source_text_locates_an_offset_with_its_table() {
    let config = parse(BASE).unwrap();
    let offset = BASE.find("rho_o").unwrap();
    assert_eq!(
        config.source.locate(offset).as_deref(),
        Some("line 16, column 1 in [formation]")
    );
    // Rows of an array value are no table header.
    let text = "[a.b]\nregion = [\n[1.0, 2.0],\n x = 1";
    let source = mission::config::SourceText(Some(text.into()));
    assert_eq!(
        source.locate(text.find(" x").unwrap() + 1).as_deref(),
        Some("line 4, column 2 in [a.b]")
    );
}
