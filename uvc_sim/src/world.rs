//! What the simulated vehicles share (pure, seeded): the tagged animals, stepped on the
//! simulator's fixed physics step whoever asks first, with their truth rows; and each vehicle's
//! acoustic receiver, fed the vehicle's true pose and the animal's true position at each ping.

use estimation::tracker::ObserverPose;

use super::acoustic::{PingSchedule, ReceiverModel, ReceiverModelConfig, SimDetection};
use super::animal::{Animal, AnimalState};
use drivers::receiver::{CircumFormat, ReceiverFormat};

/// The animals of one simulator world.
#[derive(Debug, Clone)]
pub struct AnimalWorld {
    animals: Vec<Animal>,
    step_s: f64,
}

impl AnimalWorld {
    pub fn new(animals: Vec<Animal>, step_s: f64) -> AnimalWorld {
        AnimalWorld {
            animals,
            step_s: step_s.max(1e-3),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.animals.is_empty()
    }

    /// Steps every animal in whole physics steps to `t` (s); the truth rows of each step, tagged
    /// with the animal's index. Already past `t`: nothing (the animal stays where it is).
    pub fn advance_to(&mut self, t: f64) -> Vec<(usize, AnimalState)> {
        let mut rows = Vec::new();
        for (i, a) in self.animals.iter_mut().enumerate() {
            while a.state().t + self.step_s <= t + 1e-9 {
                a.step(self.step_s);
                rows.push((i, a.state()));
            }
        }
        rows
    }

    /// The first animal's position (the one the receivers hear).
    pub fn tagged(&self) -> Option<[f64; 2]> {
        self.animals.first().map(Animal::position)
    }
}

/// Animal `i`'s CSV header and row.
// `yaw` (the ENU heading), so replay reads it as it reads a vehicle's truth.
pub const ANIMAL_CSV_HEADER: &str = "t,x,y,yaw,speed\n";

pub fn animal_csv_line(s: &AnimalState) -> String {
    format!(
        "{:.3},{:.4},{:.4},{:.6},{:.5}\n",
        s.t, s.x, s.y, s.heading, s.speed
    )
}

/// One vehicle's receiver: the tag's pings (the same schedule on every vehicle: it is the tag's)
/// and the vehicle's receiver model.
#[derive(Debug, Clone)]
pub struct ReceiverSim {
    pings: PingSchedule,
    model: ReceiverModel,
}

impl ReceiverSim {
    /// `ping_seed` must be the same on every vehicle (one tag); `config.seed` the vehicle's own.
    pub fn new(config: &ReceiverModelConfig, ping_seed: u64) -> Result<ReceiverSim, String> {
        let model = ReceiverModel::new(config.clone()).map_err(|e| e.to_string())?;
        Ok(ReceiverSim {
            pings: PingSchedule::new(config, 0.0, ping_seed),
            model,
        })
    }

    /// The next ping at or before `now`, if any.
    pub fn pop_due(&mut self, now: f64) -> Option<f64> {
        self.pings.pop_due(now)
    }

    /// A ping at `t` heard by the vehicle at `pose` from the animal at `animal`: the detection
    /// and its `$CRDET` line, if the receiver gives one.
    pub fn hear(
        &mut self,
        t: f64,
        pose: ObserverPose,
        animal: [f64; 2],
    ) -> Option<(SimDetection, String)> {
        let d = self.model.on_ping_with_truth(t, pose, animal)?;
        let line = CircumFormat.format(&d.raw);
        Some((d, line))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::animal::AnimalConfig;

    #[test]
    fn animals_step_on_the_fixed_step_whoever_asks() {
        let a = Animal::new(AnimalConfig::default()).unwrap();
        let mut one = AnimalWorld::new(vec![a.clone()], 0.05);
        let mut other = AnimalWorld::new(vec![a], 0.05);
        let rows = one.advance_to(10.0);
        assert_eq!(rows.len(), 200);
        for k in 1..=100 {
            other.advance_to(k as f64 * 0.1);
        }
        assert_eq!(
            one.tagged(),
            other.tagged(),
            "the track is the seed's, not the callers'"
        );
        assert!(one.advance_to(9.0).is_empty());
    }

    #[test]
    fn a_receiver_near_the_animal_hears_parseable_lines() {
        let config = ReceiverModelConfig {
            p0: 1.0,
            dropout_probability: 0.0,
            ..ReceiverModelConfig::default()
        };
        let mut rx = ReceiverSim::new(&config, 3).unwrap();
        let pose = ObserverPose {
            x: 0.0,
            y: 0.0,
            yaw: 0.0,
        };
        let mut lines = 0;
        for k in 0..100 {
            while let Some(t) = rx.pop_due(k as f64) {
                if let Some((d, line)) = rx.hear(t, pose, [30.0, 0.0]) {
                    let back = CircumFormat.parse(&line).unwrap();
                    assert_eq!(back, d.raw);
                    lines += 1;
                }
            }
        }
        assert!(lines > 10, "{lines} lines in 100 s at 30 m");
    }
}
