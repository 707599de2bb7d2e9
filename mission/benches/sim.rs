//! Simulation speed: one step at three sizes, and the whole Fig. 2 run (aim: well under 50 ms).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use mission::config::MissionConfig;
use mission::sim::{self, Simulation};

/// A Table 1 mission with `n` vehicles placed by the seed around a static Gaussian cloud of `p`
/// particles (p = 1: one target at the origin), all circling from the start.
fn mission(n: usize, p: usize) -> MissionConfig {
    let targets = if p == 1 {
        "points = [[0.0, 0.0]]".to_string()
    } else {
        format!("distribution = {{ kind = \"gaussian\", center = [0.0, 0.0], sigma = [6.0, 4.0], count = {p} }}")
    };
    let mut text = format!(
        r#"
duration = 300.0
seed = 1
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
tau = 5
rho_o = 2.0
omega_max = 1.0
[[targets]]
{targets}
"#
    );
    for id in 0..n {
        text.push_str(&format!(
            "[[vehicles]]\nid = {id}\nstart = \"circumnavigate\"\n"
        ));
    }
    MissionConfig::from_toml_str(&text).expect("bench mission")
}

fn fig2() -> MissionConfig {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../configs/fig2-ten-robots.toml"
    );
    MissionConfig::from_toml_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn steps(c: &mut Criterion) {
    for (name, n, p) in [
        ("step 10 vehicles, 1 target", 10, 1),
        ("step 10 vehicles, 10000 particles", 10, 10_000),
        ("step 100 vehicles, 100000 particles", 100, 100_000),
    ] {
        let config = mission(n, p);
        let mut sim = Simulation::new(&config).unwrap();
        // Past the transient, so the step measured is the steady one.
        for _ in 0..200 {
            sim.step();
        }
        c.bench_function(name, |b| b.iter(|| black_box(sim.step().len())));
    }
}

fn whole_fig2(c: &mut Criterion) {
    let config = fig2();
    let mut group = c.benchmark_group("fig2");
    group.sample_size(20);
    group.bench_function("whole Fig. 2 run (10 vehicles, 300 s, dt 0.1 s)", |b| {
        b.iter(|| black_box(sim::run(&config, 0, |_, _| {}).unwrap().rows.len()))
    });
    group.finish();
}

criterion_group!(benches, steps, whole_fig2);
criterion_main!(benches);
