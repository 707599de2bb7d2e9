//! The simulator's TOML: one `[[vehicle]]` table per simulated Iver2, all keys optional; the
//! UVC's behaviour profile, Remote Helm version and depth limit in `[uvc]` for every vehicle and
//! `[vehicle.uvc]` for one.

use std::path::PathBuf;

use message_text::Num;
use serde::{Deserialize, Serialize};

use super::acoustic::{ReceiverModelConfig, ReceiverModelConfigError};
use super::animal::{AnimalConfig, AnimalConfigError};
use super::faults::{Fault, FaultError};
use super::profile::{BehaviourProfile, ProfileError};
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
    #[error("{table}: {source}")]
    Profile {
        /// `[uvc]` or `vehicle "auv1" [vehicle.uvc]`.
        table: String,
        source: ProfileError,
    },
    #[error("{table}: profile_file {path}: {source}")]
    ProfileFile {
        table: String,
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{table}: give profile or profile_file, not both (profile = {name:?}, profile_file = {path})")]
    ProfileTwice {
        table: String,
        name: String,
        path: PathBuf,
    },
    #[error("{table}: remote_helm_version_major = {value} must be in 1..=99 (below 5: $OMS depth in feet, from 5: metres)")]
    RemoteHelmVersion { table: String, value: u32 },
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
    /// `[uvc]`: the UVC settings of every vehicle (a vehicle's `[vehicle.uvc]` overrides each).
    pub uvc: UvcTable,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            time_scale: 1.0,
            step_s: 0.05,
            vehicle: vec![VehicleConfig::default()],
            animal: Vec::new(),
            uvc: UvcTable::default(),
        }
    }
}

/// `[uvc]` / `[vehicle.uvc]` as written: every key optional.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UvcTable {
    /// A profile by name (`park_ignore_by_name`, ...: see [`BehaviourProfile::all`]).
    pub profile: Option<String>,
    /// A profile file, as `circum bench-check --profile-out` writes it (relative paths from the
    /// config file's directory when read with [`SimConfig::from_file`]).
    pub profile_file: Option<PathBuf>,
    /// Below 5 `$OMS` depth is read in feet (Rev 3.x manuals, the Iver2's era), from 5 in metres.
    pub remote_helm_version_major: Option<u32>,
    /// The mission's depth limit (m): a deeper `$OMS` is refused as bad values (20).
    pub max_depth_m: Option<f64>,
}

/// The UVC settings a vehicle runs with, once `[uvc]` and `[vehicle.uvc]` are applied.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UvcSettings {
    pub profile: BehaviourProfile,
    pub remote_helm_version_major: u32,
    pub max_depth_m: f64,
}

impl Default for UvcSettings {
    /// The default profile, Remote Helm 5 (metres, as the shipped lab configs' executives
    /// say), a 100 m depth limit (the Iver2's rating).
    fn default() -> Self {
        UvcSettings {
            profile: BehaviourProfile::default(),
            remote_helm_version_major: 5,
            max_depth_m: 100.0,
        }
    }
}

impl UvcSettings {
    /// The defaults with every key of `table` applied (`name` says which table, for errors).
    pub fn from_table(table: &UvcTable, name: &str) -> Result<UvcSettings, ConfigError> {
        let mut settings = UvcSettings::default();
        settings.apply(table, name)?;
        Ok(settings)
    }

    /// These settings with every key `table` gives applied (`name` says which table, for errors).
    fn apply(&mut self, table: &UvcTable, name: &str) -> Result<(), ConfigError> {
        let table_name = || name.to_string();
        match (&table.profile, &table.profile_file) {
            (Some(profile), Some(path)) => {
                return Err(ConfigError::ProfileTwice {
                    table: table_name(),
                    name: profile.clone(),
                    path: path.clone(),
                })
            }
            (Some(profile), None) => {
                self.profile =
                    BehaviourProfile::named(profile).map_err(|source| ConfigError::Profile {
                        table: table_name(),
                        source,
                    })?;
            }
            (None, Some(path)) => {
                let text =
                    std::fs::read_to_string(path).map_err(|source| ConfigError::ProfileFile {
                        table: table_name(),
                        path: path.clone(),
                        source,
                    })?;
                self.profile =
                    BehaviourProfile::from_toml(&text).map_err(|source| ConfigError::Profile {
                        table: format!("{name} profile_file {}", path.display()),
                        source,
                    })?;
            }
            (None, None) => {}
        }
        if let Some(v) = table.remote_helm_version_major {
            if !(1..=99).contains(&v) {
                return Err(ConfigError::RemoteHelmVersion {
                    table: table_name(),
                    value: v,
                });
            }
            self.remote_helm_version_major = v;
        }
        if let Some(d) = table.max_depth_m {
            if !(d.is_finite() && d > 0.0) {
                return Err(ConfigError::Global {
                    key: "uvc.max_depth_m",
                    value: d,
                    what: "> 0",
                });
            }
            self.max_depth_m = d;
        }
        Ok(())
    }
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
    /// Start with the backseat mission running instead of none (mode S until `$OMSTART`).
    pub start_in_mission: bool,
    /// The running mission is a park-for-backseat mission: it reports `P`, not `N` (both take
    /// commands, as PeRL reads them).
    pub parked_mission: bool,
    /// How long the mission runs (s): `$OSI` field 13 counts it down from each start.
    pub mission_time_s: f64,
    /// `[vehicle.uvc]` as written (overrides `[uvc]`).
    #[serde(rename = "uvc")]
    pub uvc_table: UvcTable,
    /// The UVC settings in force (from `[uvc]` and `[vehicle.uvc]` by
    /// [`SimConfig::resolve_uvc`]; set it directly when building a config in code).
    #[serde(skip)]
    pub uvc: UvcSettings,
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
            parked_mission: false,
            mission_time_s: 3600.0,
            uvc_table: UvcTable::default(),
            uvc: UvcSettings::default(),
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
        let checks: [(&'static str, f64, bool, &'static str); 6] = [
            (
                "mission_time_s",
                self.mission_time_s,
                self.mission_time_s > 0.0,
                "> 0",
            ),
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
    /// A `profile_file` is read from the working directory; see [`SimConfig::from_file`].
    pub fn from_toml(text: &str) -> Result<SimConfig, ConfigError> {
        let mut config: SimConfig = toml::from_str(text)?;
        if config.vehicle.is_empty() {
            config.vehicle.push(VehicleConfig::default());
        }
        config.resolve_uvc()?;
        config.validate()?;
        Ok(config)
    }

    /// [`SimConfig::from_toml`] of `text` read from `path`: a relative `profile_file` is taken
    /// from `path`'s directory.
    pub fn from_file_text(path: &std::path::Path, text: &str) -> Result<SimConfig, ConfigError> {
        let mut config: SimConfig = toml::from_str(text)?;
        if config.vehicle.is_empty() {
            config.vehicle.push(VehicleConfig::default());
        }
        let dir = path.parent().unwrap_or(std::path::Path::new(""));
        let rebase = |table: &mut UvcTable| {
            if let Some(p) = table.profile_file.as_mut() {
                if p.is_relative() {
                    *p = dir.join(&*p);
                }
            }
        };
        rebase(&mut config.uvc);
        for v in &mut config.vehicle {
            rebase(&mut v.uvc_table);
        }
        config.resolve_uvc()?;
        config.validate()?;
        Ok(config)
    }

    /// Applies `[uvc]`, then each vehicle's `[vehicle.uvc]`, to the vehicle's UVC settings.
    pub fn resolve_uvc(&mut self) -> Result<(), ConfigError> {
        for v in &mut self.vehicle {
            v.uvc.apply(&self.uvc, "[uvc]")?;
            let table = format!("vehicle {:?} [vehicle.uvc]", v.name);
            v.uvc.apply(&v.uvc_table, &table)?;
        }
        Ok(())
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
            [vehicle.uvc]
            profile = "hold_course_ignore_by_name"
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
        assert_eq!(
            c.vehicle[0].uvc.profile.command_lapse,
            crate::profile::CommandLapse::HoldCourse
        );
        assert_eq!(c.vehicle[1].uvc.profile, BehaviourProfile::default());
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
    fn uvc_tables_set_every_vehicle_and_one_vehicle_overrides() {
        let dir = tempfile::tempdir().unwrap();
        let profile = BehaviourProfile::named("stop_restart_by_position").unwrap();
        std::fs::write(
            dir.path().join("bench.toml"),
            profile.to_toml("from the bench"),
        )
        .unwrap();
        let text = r#"
            [uvc]
            profile = "hold_course_ignore_by_name"
            remote_helm_version_major = 3
            [[vehicle]]
            name = "auv1"
            [[vehicle]]
            name = "auv2"
            [vehicle.uvc]
            profile_file = "bench.toml"
            max_depth_m = 20.0
        "#;
        let path = dir.path().join("sim.toml");
        let c = SimConfig::from_file_text(&path, text).unwrap();
        assert_eq!(
            c.vehicle[0].uvc.profile.name(),
            "hold_course_ignore_by_name"
        );
        assert_eq!(c.vehicle[0].uvc.remote_helm_version_major, 3);
        assert_eq!(c.vehicle[0].uvc.max_depth_m, 100.0);
        assert_eq!(c.vehicle[1].uvc.profile, profile);
        assert_eq!(c.vehicle[1].uvc.remote_helm_version_major, 3);
        assert_eq!(c.vehicle[1].uvc.max_depth_m, 20.0);
        // resolving again changes nothing
        let mut again = c.clone();
        again.resolve_uvc().unwrap();
        assert_eq!(again, c);
    }

    #[test]
    fn uvc_table_errors_name_the_table_and_the_values() {
        let err = SimConfig::from_toml("[uvc]\nprofile = \"drift\"\n").unwrap_err();
        assert!(
            err.to_string()
                .starts_with("[uvc]: no behaviour profile is named \"drift\""),
            "{err}"
        );
        let err = SimConfig::from_toml("[uvc]\nremote_helm_version_major = 0\n").unwrap_err();
        assert!(
            err.to_string()
                .contains("remote_helm_version_major = 0 must be in 1..=99"),
            "{err}"
        );
        let err = SimConfig::from_toml(
            "[[vehicle]]\n[vehicle.uvc]\nprofile = \"stop_ignore_by_name\"\nprofile_file = \"p.toml\"\n",
        )
        .unwrap_err();
        assert!(
            err.to_string().starts_with(
                "vehicle \"auv1\" [vehicle.uvc]: give profile or profile_file, not both"
            ),
            "{err}"
        );
        let err =
            SimConfig::from_toml("[uvc]\nprofile_file = \"/nonexistent/p.toml\"\n").unwrap_err();
        assert!(
            err.to_string().contains("profile_file /nonexistent/p.toml"),
            "{err}"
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
