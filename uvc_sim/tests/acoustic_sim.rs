//! The simulated animal and acoustic receiver: the detection rate against the configured curve,
//! unsigned quantised bearings, determinism, the animal's bounds and waypoints.

use std::f64::consts::PI;

use drivers::receiver::{CircumFormat, ReceiverFormat};
use estimation::tracker::ObserverPose;
use uvc_sim::acoustic::{
    sim_utc, PingSchedule, ReceiverModel, ReceiverModelConfig, ReceiverModelConfigError,
};
use uvc_sim::animal::{Animal, AnimalConfig, AnimalConfigError};

fn pose(x: f64, y: f64, yaw: f64) -> ObserverPose {
    ObserverPose { x, y, yaw }
}

/// Fraction of `pings` pings (every 2 s) from range `r` that give a true detection.
fn rate_at(config: &ReceiverModelConfig, r: f64, pings: usize) -> f64 {
    let mut model = ReceiverModel::new(config.clone()).unwrap();
    let mut hits = 0;
    for k in 0..pings {
        let t = 2.0 * k as f64;
        if let Some(d) = model.on_ping_with_truth(t, pose(0.0, 0.0, 0.3), [r, 0.0]) {
            assert!(!d.false_detection);
            hits += 1;
        }
    }
    hits as f64 / pings as f64
}

#[test]
fn the_detection_rate_follows_the_configured_curve() {
    // no false detections; the 3 s dead time blocks the ping after each detection, so per ping
    // the rate is p / (1 + p) with p the probability the curve gives
    let pings = 20_000;
    let mut worst: f64 = 0.0;
    for seed in 0..3 {
        let config = ReceiverModelConfig {
            false_detection_probability: 0.0,
            seed,
            ..ReceiverModelConfig::default()
        };
        for r in [10.0, 50.0, 100.0, 150.0, 190.0] {
            let p = config.detection_probability(r);
            let expected = p / (1.0 + p);
            let rate = rate_at(&config, r, pings);
            eprintln!(
                "seed {seed} r {r:5.0} m: p {p:.4}, expected {expected:.4}, measured {rate:.4}"
            );
            worst = worst.max((rate - expected).abs());
            // the binomial sd sqrt(q (1 - q) / n) is at most 0.0028 here
            assert!(
                (rate - expected).abs() < 0.01,
                "r {r}: {rate} vs {expected}"
            );
        }
    }
    // measured: worst |rate - expected| 0.0024 over seeds 0..3 and the five ranges
    eprintln!("worst deviation {worst:.4}");
    let config = ReceiverModelConfig {
        false_detection_probability: 0.0,
        ..ReceiverModelConfig::default()
    };
    // zero at and beyond the maximum range
    assert_eq!(config.detection_probability(200.0), 0.0);
    assert_eq!(rate_at(&config, 250.0, 2000), 0.0);
    // without dead time or dropouts the rate is the curve itself: p0 (1 - (r / r_max)^2)
    let bare = ReceiverModelConfig {
        false_detection_probability: 0.0,
        dropout_probability: 0.0,
        dead_time_s: 0.0,
        p0: 0.8,
        ..ReceiverModelConfig::default()
    };
    let rate = rate_at(&bare, 100.0, pings);
    assert!((rate - 0.6).abs() < 0.015, "{rate}");
}

#[test]
fn the_defaults_give_about_one_valid_detection_every_10_to_15_s() {
    // a vehicle circling the tag at 20-100 m, pings on the tag's jittered schedule, for 4 h
    let config = ReceiverModelConfig::default();
    for r in [20.0, 60.0, 100.0] {
        let mut model = ReceiverModel::new(config.clone()).unwrap();
        let mut pings = PingSchedule::new(&config, 0.0, 9);
        let (mut valid, mut last, mut gaps_over_30) = (0, 0.0, 0);
        let end = 4.0 * 3600.0;
        while let Some(t) = pings.pop_due(end) {
            let a = 0.075 * t;
            let vehicle = pose(r * a.cos(), r * a.sin(), a + PI / 2.0);
            if let Some(d) = model.on_ping_with_truth(t, vehicle, [0.0, 0.0]) {
                if !d.false_detection {
                    valid += 1;
                    if d.t - last > 30.0 {
                        gaps_over_30 += 1;
                    }
                    last = d.t;
                }
            }
        }
        let interval = end / valid as f64;
        eprintln!("r {r} m: one valid detection every {interval:.1} s, {gaps_over_30} gaps > 30 s");
        // measured: 11.1 s at 20 m, 12.0 s at 60 m, 14.1 s at 100 m; 46-96 gaps over 30 s in 4 h
        assert!((9.0..16.0).contains(&interval), "r {r}: every {interval} s");
        assert!(gaps_over_30 > 10);
    }
}

#[test]
fn bearings_are_unsigned_and_quantised_and_the_lines_round_trip() {
    let config = ReceiverModelConfig {
        p0: 1.0,
        dead_time_s: 0.0,
        dropout_probability: 0.0,
        false_detection_probability: 0.2,
        range: true,
        ..ReceiverModelConfig::default()
    };
    let mut model = ReceiverModel::new(config).unwrap();
    let (mut left, mut right, mut count) = (0, 0, 0);
    for k in 0..5000 {
        let t = 2.0 * k as f64;
        let a = 0.01 * t;
        // the tag on either side of a vehicle heading east
        let tag = [40.0 * a.cos(), 40.0 * a.sin()];
        let Some(d) = model.on_ping_with_truth(t, pose(0.0, 0.0, 0.0), tag) else {
            continue;
        };
        count += 1;
        let b = d.raw.bearing_deg;
        assert!((0.0..=180.0).contains(&b), "{b}");
        assert_eq!(b % 10.0, 0.0, "{b} is not on the 10 degree grid");
        assert!(d.raw.range_m.unwrap() >= 0.0);
        if d.true_bearing > 0.0 {
            left += 1;
        } else {
            right += 1;
        }
        // what the simulator writes the receiver line parser reads back unchanged
        let line = CircumFormat.format(&d.raw);
        assert_eq!(CircumFormat.parse(&line), Ok(d.raw), "{line}");
    }
    assert!(count > 4000);
    assert!(left > 1000 && right > 1000);
}

#[test]
fn the_models_are_deterministic_for_a_seed() {
    let run = |seed: u64| {
        let config = ReceiverModelConfig {
            seed,
            range: true,
            ..ReceiverModelConfig::default()
        };
        let mut model = ReceiverModel::new(config.clone()).unwrap();
        let mut animal = Animal::new(AnimalConfig {
            seed,
            ..AnimalConfig::default()
        })
        .unwrap();
        let mut pings = PingSchedule::new(&config, 0.0, seed);
        let mut out = Vec::new();
        let mut now = 0.0;
        while now < 1200.0 {
            now += 1.0;
            animal.step(1.0);
            while let Some(t) = pings.pop_due(now) {
                if let Some(d) = model.on_ping(t, pose(30.0, 0.0, 1.0), animal.position()) {
                    out.push(CircumFormat.format(&d));
                }
            }
        }
        (out, animal.state())
    };
    let (a, sa) = run(3);
    let (b, sb) = run(3);
    let (c, _) = run(4);
    assert!(a.len() > 10, "{} detections", a.len());
    assert_eq!(a, b);
    assert_eq!(sa, sb);
    assert_ne!(a, c);
}

#[test]
fn the_ping_schedule_keeps_its_period_with_bounded_jitter() {
    let config = ReceiverModelConfig::default();
    let mut s = PingSchedule::new(&config, 100.0, 1);
    let mut times = Vec::new();
    while let Some(t) = s.pop_due(100.0 + 2.0 * 1000.0) {
        times.push(t);
    }
    assert!(times.len() >= 999 && times.len() <= 1001, "{}", times.len());
    for (k, t) in times.iter().enumerate() {
        let nominal = 100.0 + 2.0 * (k + 1) as f64;
        assert!((t - nominal).abs() <= 0.2 + 1e-9, "ping {k} at {t}");
    }
    assert!(s.next_ping() > 2100.0 - 0.2);
}

#[test]
fn the_animal_keeps_its_speed_in_bounds_and_swims_through_waypoints() {
    let config = AnimalConfig {
        speed_sigma: 0.2,
        turn_rate_sigma: 0.3,
        ..AnimalConfig::default()
    };
    let mut animal = Animal::new(config).unwrap();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for _ in 0..20_000 {
        animal.step(0.7);
        let s = animal.state();
        assert!((0.3..=1.0).contains(&s.speed), "{}", s.speed);
        assert!(s.heading.abs() <= PI);
        lo = lo.min(s.speed);
        hi = hi.max(s.speed);
    }
    // the walk reaches both bounds
    assert_eq!((lo, hi), (0.3, 1.0));
    assert!((animal.state().t - 14_000.0).abs() < 1e-6);

    let waypoints = vec![[50.0, 0.0], [50.0, 50.0], [0.0, 50.0]];
    let mut animal = Animal::new(AnimalConfig {
        waypoints,
        ..AnimalConfig::default()
    })
    .unwrap();
    let mut t = 0.0;
    while animal.waypoints_left() > 0 && t < 2000.0 {
        animal.step(1.0);
        t += 1.0;
    }
    // 150 m at 0.3-1.0 m/s: measured 255 s with the default seed
    assert_eq!(
        animal.waypoints_left(),
        0,
        "after {t} s at {:?}",
        animal.position()
    );
    assert!(t < 600.0, "{t} s");
}

#[test]
fn the_configs_validate_with_the_numbers_and_read_from_toml() {
    let a = AnimalConfig {
        min_speed: 1.2,
        ..AnimalConfig::default()
    };
    assert_eq!(
        a.validate(),
        Err(AnimalConfigError::SpeedBounds { min: 1.2, max: 1.0 })
    );
    let a = AnimalConfig {
        cruise_speed: 0.1,
        ..AnimalConfig::default()
    };
    assert_eq!(
        a.validate(),
        Err(AnimalConfigError::Cruise {
            cruise: 0.1,
            min: 0.3,
            max: 1.0
        })
    );
    let a = AnimalConfig {
        waypoints: vec![[0.0, 0.0], [f64::NAN, 1.0]],
        ..AnimalConfig::default()
    };
    assert!(matches!(
        a.validate(),
        Err(AnimalConfigError::Waypoint { index: 1, .. })
    ));
    let r = ReceiverModelConfig {
        p0: 1.5,
        ..ReceiverModelConfig::default()
    };
    assert_eq!(
        r.validate(),
        Err(ReceiverModelConfigError {
            key: "p0",
            value: 1.5,
            min: 0.0,
            max: 1.0
        })
    );
    assert!(ReceiverModel::new(r).is_err());
    let a: AnimalConfig = toml::from_str("start = [10.0, -5.0]\nwaypoints = [[1.0, 2.0]]").unwrap();
    assert_eq!(a.start, [10.0, -5.0]);
    assert_eq!((a.min_speed, a.max_speed), (0.3, 1.0));
    assert!(toml::from_str::<AnimalConfig>("speed = 1.0").is_err());
    let r: ReceiverModelConfig = toml::from_str("range = true").unwrap();
    assert!(r.range);
    assert_eq!(r.ping_period_s, 2.0);
    assert!(toml::from_str::<ReceiverModelConfig>("ping = 2.0").is_err());
}

#[test]
fn sim_utc_counts_from_the_nominal_epoch() {
    let (time, date) = sim_utc(86_400.0 + 3723.456);
    assert_eq!((time.hour, time.minute), (1, 2));
    assert!((time.second - 3.45).abs() < 1e-9);
    assert_eq!((date.day, date.month, date.year), (2, 1, 26));
    let (time, _) = sim_utc(f64::NAN);
    assert_eq!(time.seconds_of_day(), 0.0);
}
