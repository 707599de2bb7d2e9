//! Figures from stats samples: the files the paper's figures need exist with the right pixel size.

use std::f64::consts::FRAC_PI_2;

use mission::targets::Target;
use replay::log_figures::{draw_all, PlotInput};
use replay::stats::{Direction, Input, StatsEngine, StatsOptions, VehicleParams, Window};

fn png_size(path: &std::path::Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{path:?} is not a PNG");
    let be = |o: usize| u32::from_be_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
    (be(16), be(20))
}

#[test]
fn two_vehicles_give_per_vehicle_and_combined_figures() {
    let mut engine = StatsEngine::new(StatsOptions {
        window: Window::All,
        keep_samples: true,
        ..StatsOptions::default()
    });
    let names = ["a", "b"];
    let ids: Vec<usize> = names
        .iter()
        .map(|n| {
            engine.add_vehicle(VehicleParams {
                name: n.to_string(),
                r_des: 10.0,
                delta_gamma_des: std::f64::consts::PI,
                direction: Direction::Clockwise,
            })
        })
        .collect();
    for (k, &id) in ids.iter().enumerate() {
        engine.push(
            id,
            0.0,
            Input::Targets {
                t: 0.0,
                targets: vec![Target {
                    x: 0.0,
                    y: 0.0,
                    theta: 0.0,
                    v: 0.0,
                    omega: 0.0,
                }],
            },
        );
        engine.push(
            id,
            0.0,
            Input::Control {
                t: 0.0,
                circumnavigating: true,
                order: Some(k),
                cluster: None,
            },
        );
    }
    for step in 0..300 {
        let t = step as f64;
        for (k, &id) in ids.iter().enumerate() {
            // spiral in from 20 m to 10 m with a decaying radius error
            let r = 10.0 + 10.0 * (-t / 60.0).exp();
            let phi = k as f64 * 2.5 - 0.1 * t;
            engine.push(
                id,
                t,
                Input::Heading {
                    t,
                    yaw: phi - FRAC_PI_2 + 0.2,
                },
            );
            engine.push(
                id,
                t,
                Input::Fix {
                    t,
                    x: r * phi.cos(),
                    y: r * phi.sin(),
                },
            );
        }
    }
    let stats = engine.finish();
    let dir = tempfile::tempdir().unwrap();
    let inputs: Vec<PlotInput<'_>> = stats
        .iter()
        .map(|s| PlotInput {
            test: "two",
            stats: s,
        })
        .collect();
    let written = draw_all(dir.path(), &inputs).unwrap();
    let names: Vec<String> = written
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "two_a_trajectory.png",
            "two_a_errors.png",
            "two_b_trajectory.png",
            "two_b_errors.png",
            "all_trajectories.png",
            "all_errors.png"
        ]
    );
    assert_eq!(png_size(&written[0]), (900, 900));
    assert_eq!(png_size(&written[1]), (1100, 900));
    if let Ok(keep) = std::env::var("REPLAY_KEEP_FIGURES") {
        for p in &written {
            std::fs::copy(p, std::path::Path::new(&keep).join(p.file_name().unwrap())).unwrap();
        }
    }
}
