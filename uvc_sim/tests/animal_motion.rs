//! The simulated animal's motion classes (issue 25): each parsed by name with its defaults, each
//! swimming as its name says over ten seeds (speed, straightness, turn, bursts), and bad tables
//! refused with the numbers.

use estimation::heading::wrap_pi;
use uvc_sim::animal::{Animal, AnimalConfig, AnimalConfigError, AnimalState, Motion};

/// `[[animal]]`'s table as uvc-sim and the lab read it.
fn parse(text: &str) -> Result<AnimalConfig, toml::de::Error> {
    toml::from_str(text)
}

/// The animal's states every 0.5 s for `seconds`.
fn swim(config: AnimalConfig, seconds: f64) -> Vec<AnimalState> {
    let mut animal = Animal::new(config).unwrap();
    let steps = (seconds / 0.5) as usize;
    (0..steps)
        .map(|_| {
            animal.step(0.5);
            animal.state()
        })
        .collect()
}

fn of(motion: Motion, seed: u64) -> AnimalConfig {
    AnimalConfig {
        seed,
        ..AnimalConfig::of(motion)
    }
}

/// Straight-line distance over path length.
fn straightness(states: &[AnimalState]) -> f64 {
    let path: f64 = states
        .windows(2)
        .map(|w| (w[1].x - w[0].x).hypot(w[1].y - w[0].y))
        .sum();
    let (a, b) = (states[0], states[states.len() - 1]);
    (b.x - a.x).hypot(b.y - a.y) / path
}

/// Mean turn rate (rad/s) over windows of `window` s, signed.
fn turn_rates(states: &[AnimalState], window: usize) -> Vec<f64> {
    states
        .windows(window + 1)
        .step_by(window)
        .map(|w| wrap_pi(w[window].heading - w[0].heading) / (w[window].t - w[0].t))
        .collect()
}

#[test]
fn every_class_parses_by_name_with_its_defaults_and_a_key_overrides_one() {
    for motion in Motion::ALL {
        let mut text = format!("motion = \"{}\"\n", motion.name());
        if motion == Motion::Waypoints {
            text.push_str("waypoints = [[50.0, 0.0]]\n");
        }
        let config = parse(&text).unwrap();
        assert_eq!(config.motion, motion);
        assert_eq!(config.cruise_speed, AnimalConfig::of(motion).cruise_speed);
        config.validate().unwrap();
    }
    // no motion named: the walk of before, key by key
    assert_eq!(parse("").unwrap(), AnimalConfig::default());
    let c = parse("motion = \"transit\"\ncruise_speed = 0.9\nseed = 4\n").unwrap();
    assert_eq!((c.cruise_speed, c.min_speed, c.seed), (0.9, 0.8, 4));
    assert!(parse("motion = \"zigzag\"\n").is_err());
    assert!(parse("speeed = 1.0\n").is_err());
}

#[test]
fn bad_tables_are_refused_with_their_numbers() {
    let no_waypoints = AnimalConfig::of(Motion::Waypoints);
    assert_eq!(no_waypoints.validate(), Err(AnimalConfigError::NoWaypoints));
    let burst = AnimalConfig {
        burst_speed: 2.0,
        ..AnimalConfig::of(Motion::StopAndGo)
    };
    let err = burst.validate().unwrap_err();
    assert_eq!(
        err.to_string(),
        "animal `burst_speed` = 2 m/s is above `max_speed` = 1.5 m/s"
    );
    let rest = AnimalConfig {
        rest_s: [60.0, 30.0],
        ..AnimalConfig::of(Motion::StopAndGo)
    };
    assert_eq!(
        rest.validate(),
        Err(AnimalConfigError::Span {
            key: "rest_s",
            span: [60.0, 30.0]
        })
    );
}

#[test]
fn a_transit_is_fast_and_straight() {
    for seed in 0..10 {
        let s = swim(of(Motion::Transit, seed), 600.0);
        assert!(s.iter().all(|s| (0.8..=1.2).contains(&s.speed)));
        // measured 0.998-1.000 over the ten seeds (a 0.005 rad/sqrt(s) heading walk)
        let k = straightness(&s);
        eprintln!("transit seed {seed}: straightness {k:.3}");
        assert!(k > 0.99, "seed {seed}: straightness {k:.3}");
    }
}

#[test]
fn a_turning_animal_turns_steadily_and_an_s_turn_reverses() {
    for seed in 0..10 {
        let s = swim(of(Motion::Turning, seed), 600.0);
        let rates = turn_rates(&s, 20);
        let (lo, hi) = rates
            .iter()
            .fold((1.0f64, -1.0f64), |(l, h), &r| (l.min(r), h.max(r)));
        eprintln!("turning seed {seed}: 20 s turn rates {lo:.4}-{hi:.4} rad/s");
        // measured 0.0447-0.0540 rad/s over 20 s windows, ten seeds
        assert!(
            rates.iter().all(|r| (0.04..0.06).contains(r)),
            "seed {seed}: {rates:?}"
        );
        assert!(s.iter().all(|s| (0.4..=0.7).contains(&s.speed)));
        let s = swim(of(Motion::STurn, seed), 600.0);
        let rates = turn_rates(&s, 20);
        // one left and one right per 120 s period: both signs, each up to about 0.05 rad/s
        let left = rates.iter().filter(|&&r| r > 0.02).count();
        let right = rates.iter().filter(|&&r| r < -0.02).count();
        let top = rates.iter().fold(0.0f64, |m, r| m.max(r.abs()));
        eprintln!("s-turn seed {seed}: {left} left, {right} right, top {top:.4} rad/s");
        assert!(
            left >= 10 && right >= 10,
            "seed {seed}: {left} left, {right} right"
        );
        // measured tops 0.0497-0.0522 rad/s
        assert!(
            rates.iter().all(|r| r.abs() < 0.06),
            "seed {seed}: {rates:?}"
        );
    }
}

#[test]
fn stop_and_go_rests_then_bursts_to_its_burst_speed() {
    for seed in 0..10 {
        let mut animal = Animal::new(of(Motion::StopAndGo, seed)).unwrap();
        let (mut bursts, mut was_bursting, mut fastest, mut slowest_rest) = (0, false, 0.0, 0.0f64);
        let mut burst_start = 0.0;
        for _ in 0..2400 {
            animal.step(0.5);
            let s = animal.state();
            if animal.bursting() && !was_bursting {
                bursts += 1;
                burst_start = s.t;
            }
            if !animal.bursting() && was_bursting {
                let length = s.t - burst_start;
                assert!(
                    (9.5..=30.5).contains(&length),
                    "seed {seed}: a {length} s burst"
                );
            }
            // reverting in 2 s, a rest's speed is under 0.05 m/s 15 s into it (0.034-0.038 measured)
            if !animal.bursting() && s.t - burst_start > 45.0 {
                slowest_rest = slowest_rest.max(s.speed);
            }
            fastest = f64::max(fastest, s.speed);
            was_bursting = animal.bursting();
        }
        eprintln!("stop-and-go seed {seed}: {bursts} bursts, fastest {fastest:.2}, rest {slowest_rest:.3}");
        // 1200 s of 30-90 s rests and 10-30 s bursts: 13-16 bursts measured over ten seeds
        assert!((10..=19).contains(&bursts), "seed {seed}: {bursts} bursts");
        assert!(fastest > 1.4, "seed {seed}: fastest {fastest}");
        assert!(
            slowest_rest < 0.05,
            "seed {seed}: a rest at {slowest_rest} m/s"
        );
    }
}

#[test]
fn a_resting_animal_stays_under_five_centimetres_a_second() {
    for seed in 0..10 {
        let s = swim(of(Motion::Resting, seed), 600.0);
        assert!(s.iter().all(|s| s.speed <= 0.05));
        let last = s[s.len() - 1];
        eprintln!(
            "resting seed {seed}: {:.1} m from the start",
            last.x.hypot(last.y)
        );
        // 1.2-9.4 m in 600 s over ten seeds
        assert!(last.x.hypot(last.y) <= 20.0, "seed {seed}: {last:?}");
    }
}

#[test]
fn a_waypoint_swim_passes_every_point() {
    let config = AnimalConfig {
        waypoints: vec![[60.0, 0.0], [60.0, 60.0], [0.0, 60.0]],
        ..of(Motion::Waypoints, 3)
    };
    let mut animal = Animal::new(config).unwrap();
    for _ in 0..2000 {
        animal.step(0.5);
    }
    assert_eq!(animal.waypoints_left(), 0);
}

#[test]
fn the_same_seed_swims_the_same_path_and_another_does_not() {
    for motion in [Motion::StopAndGo, Motion::STurn, Motion::RandomWalk] {
        let a = swim(of(motion, 5), 300.0);
        assert_eq!(a, swim(of(motion, 5), 300.0));
        assert_ne!(a, swim(of(motion, 6), 300.0));
    }
}
