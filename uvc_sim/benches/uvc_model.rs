//! Cost of one physics step of the simulated Iver2 (vehicle model alone, and with the UVC
//! emulation's autopilot and faults), and of answering one `$OSD` poll.

use criterion::{criterion_group, criterion_main, Criterion};
use drivers::actuator::ActuatorMap;
use std::hint::black_box;
use uvc_sim::{Actuators, ModelParams, Pose, Request, SimVehicle, VehicleConfig, VehicleModel};

fn model_step(c: &mut Criterion) {
    let mut model = VehicleModel::new(
        ModelParams::default(),
        ActuatorMap::default(),
        Pose {
            x: 0.0,
            y: 0.0,
            yaw: 0.0,
        },
        0.0,
        1,
    );
    model.set_actuators(Actuators::with_motor_and_fin(189, 148));
    c.bench_function("vehicle_model_step", |b| {
        b.iter(|| {
            model.step(black_box(0.05));
            black_box(model.state())
        })
    });

    let config = VehicleConfig {
        start_in_mission: true,
        ..VehicleConfig::default()
    };
    let mut vehicle = SimVehicle::new(config).expect("default config is valid");
    vehicle.handle(&Request::Servo {
        heading_deg: 90.0,
        depth: 0.0,
        max_pitch_deg: 20.0,
        speed_kn: 2.0,
        timeout_s: 120.0,
    });
    c.bench_function("sim_vehicle_step_with_autopilot", |b| {
        b.iter(|| black_box(vehicle.step(black_box(0.05))))
    });
    let osd = Request::Data {
        fields: ["G", "C", "S", "P"].map(String::from).to_vec(),
    };
    c.bench_function("sim_vehicle_answer_osd_to_lines", |b| {
        b.iter(|| {
            let replies = vehicle.handle(black_box(&osd));
            black_box(uvc_sim::wire::lines_of(&replies))
        })
    });
}

criterion_group!(benches, model_step);
criterion_main!(benches);
