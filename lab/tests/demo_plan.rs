//! The lab's simulator is placed by the mission, so the two cannot disagree: starts, origin,
//! wiring (the target feed's ports too) and the run's stored mission text. What the simulated
//! vehicle is (its actuator map, timing, sensors) comes from the world alone, never from the
//! mission's belief.

use std::net::{SocketAddr, UdpSocket};

use drivers::transport::TransportConfig;
use estimation::geodesy::{Geodetic, LocalFrame};
use executive::run::Datagrams;
use executive::ExecutiveConfig;
use lab::demo::{
    free_udp_addresses, mission_text, random_key, real_vehicle_ids, sim_config, sim_name,
    wire_addresses, Pace, DEMO_CONFIG,
};
use lab::feed::wire_feeds;
use mission::config::MissionConfig;
use uvc_sim::SimVehicle;

fn executive_of(mission: &MissionConfig) -> ExecutiveConfig {
    ExecutiveConfig::from_mission(mission)
        .expect("valid [executive]")
        .expect("an [executive] table")
}

/// The simulator's own first truth row, read back through the executive's ENU frame, is the
/// mission's initial pose: position to a millimetre, heading to a microradian.
fn assert_sim_starts_at_mission_poses(text: &str) {
    let (mission, facts) = MissionConfig::load(text).expect("mission");
    let sim = sim_config(&mission, &facts, 40.0, Default::default()).expect("sim config");
    let exec = executive_of(&mission);
    let frame = LocalFrame::new(exec.origin.expect("origin")).expect("frame");
    let ids = real_vehicle_ids(&exec);
    assert_eq!(sim.vehicle.len(), ids.len());
    assert_eq!(sim.time_scale, 40.0);
    for (id, vc) in ids.iter().zip(&sim.vehicle) {
        assert_eq!(vc.name, sim_name(*id));
        assert!(vc.start_in_mission, "the executive commands from the start");
        let index = mission.vehicles.iter().position(|v| v.id == *id).unwrap();
        let pose = facts.initial_poses[index];
        let mut vehicle = SimVehicle::new(vc.clone()).expect("sim vehicle");
        // Motor off: a millisecond step moves it by nothing measurable.
        let row = vehicle.step(1e-3);
        let enu = frame.to_enu(&Geodetic::new(row.lat_deg, row.lon_deg, 0.0));
        assert!(
            (enu.e - pose.x).abs() < 1e-3 && (enu.n - pose.y).abs() < 1e-3,
            "vehicle {id}: simulator at ({}, {}), mission pose ({}, {})",
            enu.e,
            enu.n,
            pose.x,
            pose.y
        );
        let yaw_error = (row.state.yaw - pose.theta).sin().abs();
        assert!(
            yaw_error < 1e-6,
            "vehicle {id}: yaw {} vs {}",
            row.state.yaw,
            pose.theta
        );
    }
}

#[test]
fn built_in_demo_simulator_agrees_with_the_mission() {
    assert_sim_starts_at_mission_poses(DEMO_CONFIG);
}

#[test]
fn a_vehicle_placed_by_the_seed_starts_where_the_allocation_put_it() {
    let text = DEMO_CONFIG.replace("pose = { x = 14.0, y = -26.0, theta = 2.0 }\n", "");
    assert_ne!(
        text, DEMO_CONFIG,
        "the demo config changed; update this test"
    );
    let (_, facts) = MissionConfig::load(&text).expect("mission");
    assert_eq!(facts.placed, vec![false, false, true]);
    assert_sim_starts_at_mission_poses(&text);
}

#[test]
fn virtual_vehicles_get_no_simulator() {
    let text = include_str!("../../configs/table3-stationary.toml");
    let (mission, facts) = MissionConfig::load(text).expect("mission");
    let sim = sim_config(&mission, &facts, 10.0, Default::default()).expect("sim config");
    let names: Vec<&str> = sim.vehicle.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(names, ["auv0"]);
    assert_sim_starts_at_mission_poses(text);
}

#[test]
fn refuses_what_would_make_the_simulator_disagree() {
    // One vehicle may take its origin from the first fix; the simulator needs it given.
    let single = include_str!("../../configs/table2-single-target.toml");
    let no_origin = single.replace(
        "origin = { lat_deg = 40.3378, lon_deg = -74.6336, alt_m = 0.0 }",
        "",
    );
    assert_ne!(
        no_origin, single,
        "the table2 config changed; update this test"
    );
    let (m, f) = MissionConfig::load(&no_origin).expect("mission");
    let err = sim_config(&m, &f, 1.0, Default::default())
        .unwrap_err()
        .to_string();
    assert!(err.contains("executive.origin"), "{err}");
    let high = DEMO_CONFIG.replace("alt_m = 0.0", "alt_m = 12.0");
    let (m, f) = MissionConfig::load(&high).expect("mission");
    let err = sim_config(&m, &f, 1.0, Default::default())
        .unwrap_err()
        .to_string();
    assert!(err.contains("alt_m = 12"), "{err}");
}

#[test]
fn wiring_points_each_vehicle_at_its_own_endpoints() {
    let (mission, _) = MissionConfig::load(DEMO_CONFIG).expect("mission");
    let mut exec = executive_of(&mission);
    let ids = real_vehicle_ids(&exec);
    assert_eq!(ids, [0, 1, 2]);
    let tcp: Vec<SocketAddr> = ["127.0.0.1:41000", "127.0.0.1:41001", "127.0.0.1:41002"]
        .iter()
        .map(|a| a.parse().unwrap())
        .collect();
    let udp = free_udp_addresses(3).expect("ports");
    let distinct: std::collections::BTreeSet<_> = udp.iter().collect();
    assert_eq!(distinct.len(), 3, "{udp:?}");
    wire_addresses(&mut exec, &ids, &tcp, &udp).expect("wire");
    for (i, id) in ids.iter().enumerate() {
        let v = exec.vehicle(*id).unwrap();
        assert_eq!(v.fleet_address, Some(udp[i]));
        let fs = v.frontseat.as_ref().unwrap();
        assert_eq!(
            fs.transport,
            TransportConfig::Tcp {
                address: tcp[i].to_string()
            }
        );
    }
    // Vehicle 1 sends to 0 and 2, at their new addresses, and to the shore station's.
    let link = exec.fleet_link(1).expect("fleet link");
    assert_eq!(link.bind, udp[1]);
    let station: SocketAddr = "127.0.0.1:7410".parse().unwrap();
    assert_eq!(link.peers, vec![udp[0], udp[2], station]);
    // The run's TOML (stored in each log) reads back as the same mission, and holds no key.
    let text = mission_text(&mission, &exec).expect("toml");
    let back = MissionConfig::from_toml_str(&text).expect("reads back");
    assert_eq!(executive_of(&back), exec);
    assert_eq!(back.vehicles, mission.vehicles);
    assert!(text.contains("key_env"));
}

/// The demo with its feed ports moved to free ones (the shipped 7500-7502 may be in use here).
fn demo_with_free_feed_ports() -> (ExecutiveConfig, Vec<SocketAddr>) {
    let (mission, _) = MissionConfig::load(DEMO_CONFIG).expect("mission");
    let mut exec = executive_of(&mission);
    let free = free_udp_addresses(3).expect("ports");
    for (v, a) in exec.vehicles.iter_mut().zip(&free) {
        assert!(
            v.target_feed_address.is_some(),
            "the demo names vehicle {}'s",
            v.id
        );
        v.target_feed_address = Some(*a);
    }
    (exec, free)
}

#[test]
fn each_vehicle_gets_its_own_feed_port_held_and_a_taken_one_gives_way() {
    let (mut exec, free) = demo_with_free_feed_ports();
    let ids = real_vehicle_ids(&exec);
    // Another process holds vehicle 1's.
    let other = UdpSocket::bind(free[1]).unwrap();
    let wall = Pace::Wall { time_scale: 1.0 };
    let (ports, datagrams) = wire_feeds(&mut exec, &ids, wall, Datagrams::Udp).unwrap();
    let addresses: Vec<SocketAddr> = ports.iter().map(|p| p.address).collect();
    assert_eq!((addresses[0], addresses[2]), (free[0], free[2]));
    assert_ne!(addresses[1], free[1]);
    let given_way: Vec<_> = ports.iter().map(|p| p.instead_of).collect();
    assert_eq!(given_way, vec![None, Some(free[1]), None]);
    for (id, a) in ids.iter().zip(&addresses) {
        assert_eq!(exec.target_feed_link(*id).unwrap().bind, *a);
    }
    // The lab holds them: nobody else can bind one until the run lets them go.
    let Datagrams::UdpHeld(held) = &datagrams else {
        panic!("the wall-clock ports are not held: {datagrams:?}")
    };
    assert_eq!(held.keys().copied().collect::<Vec<_>>().len(), 3);
    assert!(UdpSocket::bind(free[0]).is_err());
    drop((datagrams, other));
    assert!(UdpSocket::bind(free[0]).is_ok());
}

#[test]
fn in_virtual_time_the_feed_ports_are_the_configured_ones_on_the_bus() {
    let (mut exec, free) = demo_with_free_feed_ports();
    // Two vehicles configured at one address: the second gets a bus port of its own.
    exec.vehicles[2].target_feed_address = Some(free[1]);
    let ids = real_vehicle_ids(&exec);
    let (ports, datagrams) = wire_feeds(&mut exec, &ids, Pace::Virtual, Datagrams::Udp).unwrap();
    assert!(matches!(datagrams, Datagrams::Udp), "{datagrams:?}");
    let addresses: Vec<SocketAddr> = ports.iter().map(|p| p.address).collect();
    let mut second = free[1];
    second.set_port(0);
    assert_eq!(addresses, vec![free[0], free[1], second]);
    assert_eq!(ports[2].instead_of, Some(free[1]));
}

#[test]
fn keys_are_fresh_and_long() {
    let (a, b) = (random_key(), random_key());
    assert_eq!(a.len(), 64);
    assert!(a.chars().all(|c| c.is_ascii_hexdigit()));
    assert_ne!(a, b);
    drivers::fleet::FleetKey::from_text(&a, "test").expect("a valid fleet key");
}

/// `--seed-offset`: every seed the lab uses moves by the offset, and the moved mission is the
/// one the simulator and the executives get.
#[test]
fn a_seed_offset_moves_every_seed_of_a_tracking_mission() {
    let text = include_str!("../../configs/track-three-vehicles.toml");
    let (base, base_facts) = MissionConfig::load(text).expect("mission");
    let mut moved = base.clone();
    lab::demo::offset_seeds(&mut moved, 0).expect("offset 0");
    assert_eq!(moved, base, "offset 0 leaves the mission as written");

    lab::demo::offset_seeds(&mut moved, 5).expect("offset 5");
    let facts = moved.check().expect("still a valid mission");
    assert_eq!(moved.seed, base.seed + 5);
    let (world, base_world) = (
        lab::demo::lab_world(&moved).unwrap(),
        lab::demo::lab_world(&base).unwrap(),
    );
    assert_eq!(world.animal.len(), 1);
    assert_eq!(world.animal[0].seed, base_world.animal[0].seed + 5);
    let (receiver, base_receiver) = (world.receiver.unwrap(), base_world.receiver.unwrap());
    assert_eq!(receiver.seed, base_receiver.seed + 5);
    // Only the seeds moved.
    assert_eq!(
        uvc_sim::acoustic::ReceiverModelConfig {
            seed: base_receiver.seed,
            ..receiver
        },
        base_receiver
    );
    let tracker = |m: &MissionConfig| executive_of(m).targets.expect("targets").tracker;
    assert_eq!(tracker(&moved).seed, tracker(&base).seed + 5);
    let sim = sim_config(&moved, &facts, 40.0, Default::default()).expect("sim");
    let base_sim = sim_config(&base, &base_facts, 40.0, Default::default()).expect("sim");
    for (v, b) in sim.vehicle.iter().zip(&base_sim.vehicle) {
        assert_eq!(v.seed, b.seed + 5);
        assert_eq!(
            v.receiver.as_ref().unwrap().seed,
            b.receiver.as_ref().unwrap().seed + 5
        );
    }
    assert_eq!(sim.animal[0].seed, base_sim.animal[0].seed + 5);
}

#[test]
fn a_seed_offset_gives_a_tracker_without_a_seed_its_default_moved_and_refuses_overflow() {
    // The tracker's seed is the one before its motion's comment (the animal's is in [lab]).
    let shipped = include_str!("../../configs/track-one-vehicle.toml");
    let text = shipped.replace(
        "\nseed = 13\n# the multiple-model motion",
        "\n# the multiple-model motion",
    );
    assert_ne!(text, shipped, "the tracker's seed line moved");
    let (mut mission, _) = MissionConfig::load(&text).expect("mission");
    let default_seed = estimation::tracker::TrackerConfig::default().seed;
    assert_eq!(
        executive_of(&mission).targets.unwrap().tracker.seed,
        default_seed
    );
    lab::demo::offset_seeds(&mut mission, 2).expect("offset 2");
    assert_eq!(
        executive_of(&mission).targets.unwrap().tracker.seed,
        default_seed + 2
    );

    let before = mission.clone();
    let err = lab::demo::offset_seeds(&mut mission, u64::MAX)
        .unwrap_err()
        .to_string();
    assert!(err.contains("beyond TOML's integers"), "{err}");
    assert!(err.contains(&format!("{}", before.seed)), "{err}");
}

/// The world and the belief apart: a mission whose `[executive.actuator]` is a fitted map 25 %
/// off the default leaves the simulated vehicles' map as the world gives it, and a `--sim-model`
/// file's `[actuator]` table is the vehicles' true map.
#[test]
fn the_simulated_vehicle_takes_its_map_from_the_world_never_from_the_mission() {
    let belief = DEMO_CONFIG.replace(
        "[executive.safety]",
        "[executive.actuator.speed]\nmps_per_count = 0.0075\n\n[executive.safety]",
    );
    assert_ne!(
        belief, DEMO_CONFIG,
        "the demo's [executive.safety] table moved"
    );
    let (mission, facts) = MissionConfig::load(&belief).expect("mission");
    let exec = executive_of(&mission);
    let world = lab::demo::SimWorld::default();
    assert_ne!(
        exec.actuator, world.actuator,
        "the belief differs from the world"
    );
    let sim = sim_config(&mission, &facts, 40.0, world.clone()).expect("sim config");
    for vehicle in &sim.vehicle {
        assert_eq!(vehicle.actuator, world.actuator);
    }

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("world.toml");
    std::fs::write(
        &path,
        "gps_latency_s = 5.5\n[actuator.speed]\nmps_per_count = 0.013\n",
    )
    .unwrap();
    let read = lab::demo::read_sim_model(&path).expect("a world");
    assert_eq!(read.model.gps_latency_s, 5.5);
    assert_eq!(read.actuator.speed.mps_per_count, 0.013);
    let sim = sim_config(&mission, &facts, 40.0, read.clone()).expect("sim config");
    assert!(sim.vehicle.iter().all(|v| v.actuator == read.actuator));
    std::fs::write(&path, "[actuator.speed]\nmps_per_count = -1.0\n").unwrap();
    let err = lab::demo::read_sim_model(&path).expect_err("a negative gain");
    assert!(err.to_string().contains("bad [actuator]"), "{err}");
}
