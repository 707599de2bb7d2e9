//! The simulator's TOML: one `[[vehicle]]` table per simulated Iver2, all keys optional.

use std::path::PathBuf;

use message_text::Num;
use serde::{Deserialize, Serialize};

use super::acoustic::{ReceiverModelConfig, ReceiverModelConfigError};
use super::animal::{AnimalConfig, AnimalConfigError};
use super::faults::{Fault, FaultError};
use super::vehicle::{ModelError, ModelParams};
use drivers::actuator::{ActuatorMap, ActuatorMapError};

/// Why a simulator config is unusable.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("uvc-sim config: {0}")]
    Toml(#[from] toml::de::Error),
    #[error("vehicle {vehicle:?}: {source}")]
    Actuator {
        vehicle: String,
        source: ActuatorMapError,
    },
    #[error("vehicle {vehicle:?}: {source}")]
    Model { vehicle: String, source: ModelError },
    #[error("vehicle {vehicle:?}: {source}")]
    Fault { vehicle: String, source: FaultError },
    #[error("vehicle {vehicle:?}: {key} = {} must be {what}", Num(*.value))]
    Value {
        vehicle: String,
        key: &'static str,
        value: f64,
        what: &'static str,
    },
    #[error("{key} = {} must be {what}", Num(*.value))]
    Global {
        key: &'static str,
        value: f64,
        what: &'static str,
    },
    #[error("vehicle {vehicle:?}: origin: {source}")]
    Origin {
        vehicle: String,
        source: estimation::geodesy::GeodesyError,
    },
    #[error("vehicle name {0:?} is used twice")]
    DuplicateName(String),
    #[error("animal {index}: {source}")]
    Animal {
        index: usize,
        source: AnimalConfigError,
    },
    #[error("vehicle {vehicle:?}: receiver: {source}")]
    Receiver {
        vehicle: String,
        source: ReceiverModelConfigError,
    },
}

/// The whole simulator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Simulation seconds per wall second (`--time-scale` overrides it).
    pub time_scale: f64,
    /// Physics step (simulation seconds).
    pub step_s: f64,
    /// The vehicles; none given means one with every default.
    pub vehicle: Vec<VehicleConfig>,
    /// Tagged animals (`[[animal]]`) in the world's ENU frame; every vehicle's receiver hears
    /// the first.
    pub animal: Vec<AnimalConfig>,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            time_scale: 1.0,
            step_s: 0.05,
            vehicle: vec![VehicleConfig::default()],
            animal: Vec::new(),
        }
    }
}

/// What the UVC does when a `$OMP`/`$OMS` override lapses (the real one's behaviour is unknown).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AfterOverride {
    /// Motor off, fins straight (drifts with the current).
    Park,
    /// Its own autopilot keeps the heading and motor it had when the override lapsed.
    HoldCourse,
}

/// A geodetic origin of the local ENU frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Origin {
    pub lat_deg: f64,
    pub lon_deg: f64,
}

/// Where the vehicle starts, in the local frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Start {
    pub x_m: f64,
    pub y_m: f64,
    /// ENU yaw, counter-clockwise from east (deg).
    pub yaw_deg: f64,
}

impl Default for Start {
    fn default() -> Self {
        Start {
            x_m: 0.0,
            y_m: 0.0,
            yaw_deg: 90.0,
        }
    }
}

/// The UVC's own heading and speed autopilot (used by `$OMS` and by `hold_course`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Autopilot {
    /// Turn rate asked per radian of heading error (1/s).
    pub heading_kp_per_s: f64,
    /// Turn rate taken off per rad/s of present turn rate (damping, dimensionless).
    pub heading_kd: f64,
}

impl Default for Autopilot {
    /// kp = 0.1/s with the 3 s turn lag gives tau s^2 + s + kp: damping 0.91, settling ~25 s.
    fn default() -> Self {
        Autopilot {
            heading_kp_per_s: 0.1,
            heading_kd: 0.0,
        }
    }
}

/// One simulated vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleConfig {
    pub name: String,
    /// TCP port on 127.0.0.1 (none: 5000 + index, or `--port` + index; 0: the OS picks).
    pub port: Option<u16>,
    pub origin: Origin,
    pub start: Start,
    /// Magnetic declination (deg, east positive): true heading = compass + declination.
    pub declination_deg: f64,
    /// Start with the backseat mission running (mode N) instead of parked (P).
    pub start_in_mission: bool,
    pub after_override: AfterOverride,
    /// Longest `$OMP`/`$OMS` timeout accepted (s).
    pub max_timeout_s: f64,
    /// Seed of every random number this vehicle draws.
    pub seed: u64,
    /// Ground truth CSV (one row per step).
    pub truth_csv: Option<PathBuf>,
    pub model: ModelParams,
    pub actuator: ActuatorMap,
    pub autopilot: Autopilot,
    pub faults: Vec<Fault>,
    /// The acoustic receiver's model (`[vehicle.receiver]`); absent: no receiver.
    pub receiver: Option<ReceiverModelConfig>,
    /// The receiver's TCP port (none: the frontseat's + 1000, or 0 when that is 0).
    pub receiver_port: Option<u16>,
}

impl Default for VehicleConfig {
    fn default() -> Self {
        VehicleConfig {
            name: "auv1".to_string(),
            port: None,
            // Carnegie Lake, Princeton NJ (the paper's field site).
            origin: Origin {
                lat_deg: 40.3378,
                lon_deg: -74.6336,
            },
            start: Start::default(),
            declination_deg: 0.0,
            start_in_mission: false,
            after_override: AfterOverride::Park,
            max_timeout_s: 120.0,
            seed: 1,
            truth_csv: None,
            model: ModelParams::default(),
            actuator: ActuatorMap::default(),
            autopilot: Autopilot::default(),
            faults: Vec::new(),
            receiver: None,
            receiver_port: None,
        }
    }
}

impl VehicleConfig {
    /// Checks every number of this vehicle.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let vehicle = || self.name.clone();
        self.actuator
            .validate()
            .map_err(|source| ConfigError::Actuator {
                vehicle: vehicle(),
                source,
            })?;
        self.model.validate().map_err(|source| ConfigError::Model {
            vehicle: vehicle(),
            source,
        })?;
        if let Some(r) = &self.receiver {
            r.validate().map_err(|source| ConfigError::Receiver {
                vehicle: vehicle(),
                source,
            })?;
        }
        for f in &self.faults {
            f.validate().map_err(|source| ConfigError::Fault {
                vehicle: vehicle(),
                source,
            })?;
        }
        let checks: [(&'static str, f64, bool, &'static str); 5] = [
            (
                "origin.lat_deg",
                self.origin.lat_deg,
                self.origin.lat_deg.abs() < 89.0,
                "in (-89, 89)",
            ),
            (
                "origin.lon_deg",
                self.origin.lon_deg,
                self.origin.lon_deg.abs() <= 180.0,
                "in [-180, 180]",
            ),
            (
                "max_timeout_s",
                self.max_timeout_s,
                self.max_timeout_s > 0.0,
                "> 0",
            ),
            (
                "autopilot.heading_kp_per_s",
                self.autopilot.heading_kp_per_s,
                self.autopilot.heading_kp_per_s > 0.0,
                "> 0",
            ),
            (
                "autopilot.heading_kd",
                self.autopilot.heading_kd,
                self.autopilot.heading_kd >= 0.0,
                ">= 0",
            ),
        ];
        for (key, value, ok, what) in checks {
            if !ok || !value.is_finite() {
                return Err(ConfigError::Value {
                    vehicle: vehicle(),
                    key,
                    value,
                    what,
                });
            }
        }
        Ok(())
    }
}

impl SimConfig {
    /// Reads and validates a config; an empty `vehicle` list becomes one default vehicle.
    pub fn from_toml(text: &str) -> Result<SimConfig, ConfigError> {
        let mut config: SimConfig = toml::from_str(text)?;
        if config.vehicle.is_empty() {
            config.vehicle.push(VehicleConfig::default());
        }
        config.validate()?;
        Ok(config)
    }

    /// Checks the globals and every vehicle.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(self.time_scale > 0.0 && self.time_scale.is_finite()) {
            return Err(ConfigError::Global {
                key: "time_scale",
                value: self.time_scale,
                what: "> 0",
            });
        }
        if !(self.step_s > 0.0 && self.step_s <= 1.0) {
            return Err(ConfigError::Global {
                key: "step_s",
                value: self.step_s,
                what: "in (0, 1]",
            });
        }
        let mut names = std::collections::HashSet::new();
        for v in &self.vehicle {
            if !names.insert(v.name.as_str()) {
                return Err(ConfigError::DuplicateName(v.name.clone()));
            }
            v.validate()?;
        }
        for (index, a) in self.animal.iter().enumerate() {
            a.validate()
                .map_err(|source| ConfigError::Animal { index, source })?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_config_is_one_default_vehicle() {
        let c = SimConfig::from_toml("").unwrap();
        assert_eq!(c.vehicle.len(), 1);
        assert_eq!(c.vehicle[0].name, "auv1");
        assert_eq!(c.vehicle[0].model.speed_lag_s, 3.0);
        assert_eq!(c.time_scale, 1.0);
    }

    #[test]
    fn two_vehicles_with_faults_and_maps() {
        let text = r#"
            time_scale = 20.0
            [[vehicle]]
            name = "auv1"
            port = 0
            after_override = "hold_course"
            [vehicle.model]
            current_mps = [0.1, 0.0]
            [vehicle.actuator.speed]
            max_mps = 1.8
            [[vehicle.faults]]
            kind = "gps_dropout"
            start_s = 10.0
            end_s = 20.0
            [[vehicle]]
            name = "auv2"
        "#;
        let c = SimConfig::from_toml(text).unwrap();
        assert_eq!(c.vehicle.len(), 2);
        assert_eq!(c.vehicle[0].after_override, AfterOverride::HoldCourse);
        assert_eq!(c.vehicle[0].actuator.speed.max_mps, 1.8);
        assert_eq!(c.vehicle[0].faults.len(), 1);
        assert_eq!(c.vehicle[1].port, None);
    }

    #[test]
    fn errors_name_the_key() {
        let err = SimConfig::from_toml("[[vehicle]]\nmax_timout_s = 3\n").unwrap_err();
        assert!(err.to_string().contains("max_timout_s"), "{err}");
        let err = SimConfig::from_toml("[[vehicle]]\nmax_timeout_s = -3.0\n").unwrap_err();
        assert_eq!(
            err.to_string(),
            "vehicle \"auv1\": max_timeout_s = -3 must be > 0"
        );
        let err = SimConfig::from_toml("[[vehicle]]\nname = \"a\"\n[[vehicle]]\nname = \"a\"\n")
            .unwrap_err();
        assert_eq!(err.to_string(), "vehicle name \"a\" is used twice");
        let err = SimConfig::from_toml("[[animal]]\nmax_speed = -1.0\n").unwrap_err();
        assert!(err.to_string().starts_with("animal 0: "), "{err}");
        let err = SimConfig::from_toml("[[vehicle]]\n[vehicle.receiver]\np0 = 2.0\n").unwrap_err();
        assert_eq!(
            err.to_string(),
            "vehicle \"auv1\": receiver: receiver model `p0` = 2 is out of range [0, 1]"
        );
    }

    #[test]
    fn an_animal_and_receivers() {
        let text = "[[animal]]\nstart = [40.0, 0.0]\nseed = 5\n[[vehicle]]\n[vehicle.receiver]\nseed = 9\n";
        let c = SimConfig::from_toml(text).unwrap();
        assert_eq!(c.animal[0].start, [40.0, 0.0]);
        assert_eq!(c.vehicle[0].receiver.as_ref().unwrap().seed, 9);
    }
}
