//! One vehicle's task: the simulation stepped at its pace, requests answered, truth written.

use std::collections::HashMap;
use std::time::Duration;

use tokio::sync::{mpsc, watch};
use tokio::time::Instant;

use super::truth::TruthSinks;
use super::{ServerError, ToVehicle, MAX_BEHIND_WALL_S, MAX_STEPS_PER_WAKE};
use crate::uvc::SimVehicle;
use crate::wire;
use crate::world_serve::VehicleWorld;

/// Steps the vehicle toward `target` simulation time in whole steps (at most
/// [`MAX_STEPS_PER_WAKE`]), writing truth rows; an error once it lags more than
/// [`MAX_BEHIND_WALL_S`] of wall time.
fn advance(
    vehicle: &mut SimVehicle,
    target: f64,
    step_s: f64,
    truth: &mut TruthSinks,
    time_scale: f64,
    world: &mut VehicleWorld,
) -> Result<(), ServerError> {
    let mut steps = 0;
    while vehicle.time() + step_s <= target + 1e-9 {
        if steps == MAX_STEPS_PER_WAKE {
            let behind_s = target - vehicle.time();
            let wall_s = behind_s / time_scale;
            if wall_s > MAX_BEHIND_WALL_S {
                return Err(ServerError::Behind {
                    vehicle: vehicle.name().to_string(),
                    behind_s,
                    wall_s,
                    scale: time_scale,
                });
            }
            break;
        }
        steps += 1;
        let row = vehicle.step(step_s);
        let s = &row.state;
        let pose = estimation::tracker::ObserverPose {
            x: s.x,
            y: s.y,
            yaw: s.yaw,
        };
        world.on_step(s.t, pose)?;
        if let Some(t) = truth.csv.as_mut() {
            t.write(&row)?;
        }
        if let Some((index, tx)) = &truth.tx {
            // A logger that has gone away loses the rest; the simulation goes on.
            let _ = tx.send((*index, row));
        }
    }
    Ok(())
}

/// How fast a vehicle's simulation runs: simulation seconds per wall second, and its step (s).
#[derive(Debug, Clone, Copy)]
pub(super) struct Pace {
    pub(super) time_scale: f64,
    pub(super) step_s: f64,
}

pub(super) async fn run_vehicle(
    mut vehicle: SimVehicle,
    pace: Pace,
    mut truth: TruthSinks,
    mut world: VehicleWorld,
    mut from_conns: mpsc::Receiver<ToVehicle>,
    link: watch::Sender<bool>,
    mut shutdown: watch::Receiver<bool>,
) -> Result<(), ServerError> {
    let Pace { time_scale, step_s } = pace;
    let started = Instant::now();
    let sim_now = |at: Instant| at.duration_since(started).as_secs_f64() * time_scale;
    // one wake per physics step (at least 1 ms apart: faster paces take several steps a wake);
    // nothing the vehicle does changes between steps
    let tick = Duration::from_secs_f64((step_s / time_scale).max(0.001));
    let mut ticker = tokio::time::interval(tick);
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut flush_at = Instant::now();
    let mut conns: HashMap<u64, mpsc::Sender<Vec<u8>>> = HashMap::new();
    let result = loop {
        tokio::select! {
            _ = shutdown.changed() => break Ok(()),
            _ = ticker.tick() => {
                if let Err(e) = advance(&mut vehicle, sim_now(Instant::now()), step_s, &mut truth, time_scale, &mut world) {
                    break Err(e);
                }
                link.send_if_modified(|down| {
                    let now = vehicle.link_down();
                    let changed = *down != now;
                    *down = now;
                    changed
                });
                if flush_at.elapsed() > Duration::from_millis(500) {
                    flush_at = Instant::now();
                    if let Some(t) = truth.as_mut() {
                        if let Err(e) = t.flush() {
                            break Err(e);
                        }
                    }
                    if let Err(e) = world.flush() {
                        break Err(e);
                    }
                }
            }
            message = from_conns.recv() => match message {
                None => break Ok(()),
                Some(ToVehicle::Open { id, tx }) => { conns.insert(id, tx); }
                Some(ToVehicle::Closed { id }) => { conns.remove(&id); }
                Some(ToVehicle::Request { id, request }) => {
                    if let Err(e) = advance(&mut vehicle, sim_now(Instant::now()), step_s, &mut truth, time_scale, &mut world) {
                        break Err(e);
                    }
                    if vehicle.link_down() {
                        continue;
                    }
                    let replies = vehicle.handle(&request);
                    let bytes = vehicle.corrupt_output(&wire::lines_of(&replies));
                    if let Some(tx) = conns.get(&id) {
                        // A backseat that does not read loses replies, as on a serial line.
                        let _ = tx.try_send(bytes);
                    }
                }
            },
        }
    };
    if let Some(t) = truth.as_mut() {
        t.flush()?;
    }
    world.flush()?;
    result
}
