//! The simulated world of a lab run: the simulator's config made from the mission, the
//! mission's `[lab]` table, and the files and seed offsets that change what the vehicles are.

use std::path::Path;

use message_text::Num;
use mission::config::{Facts, MissionConfig};
use uvc_sim::SimConfig;

use super::{executive_of, io, real_vehicle_ids, sim_name, LabError};

/// The simulated vehicles' world: what they really are, whatever the mission believes. Every
/// vehicle's physics, sensors and timing (`model`, uvc-sim's `[vehicle.model]`) and its true
/// actuator map (uvc-sim's `[vehicle.actuator]`). The mission's `[executive.actuator]`, lags and
/// latencies are only the executive's belief and never reach the simulator, so a fitted map put
/// into a mission changes what the executive commands, not the vehicle it commands.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SimWorld {
    pub model: uvc_sim::ModelParams,
    pub actuator: drivers::actuator::ActuatorMap,
    /// The UVC's behaviour profile, Remote Helm version and depth limit (uvc-sim's `[uvc]`).
    pub uvc: uvc_sim::UvcSettings,
}

impl From<uvc_sim::ModelParams> for SimWorld {
    fn from(model: uvc_sim::ModelParams) -> Self {
        SimWorld {
            model,
            ..SimWorld::default()
        }
    }
}

/// One simulated Iver2 per real vehicle, placed by the mission: the ENU origin is the
/// executive's, each start is the vehicle's initial pose (as the allocation saw it). What each
/// vehicle is comes from `world` alone.
pub fn sim_config(
    mission: &MissionConfig,
    facts: &Facts,
    time_scale: f64,
    world: SimWorld,
) -> Result<SimConfig, LabError> {
    let SimWorld {
        model,
        actuator,
        uvc,
    } = world;
    let exec = executive_of(mission)?;
    let origin = exec.origin.ok_or_else(|| {
        LabError::Mission(
            "the demo needs executive.origin (the simulator and every executive share it)".into(),
        )
    })?;
    if origin.alt_m != 0.0 {
        return Err(LabError::Mission(format!(
            "executive.origin.alt_m = {} must be 0: the simulated vehicles are at the surface",
            Num(origin.alt_m)
        )));
    }
    let mut vehicles = Vec::new();
    for id in real_vehicle_ids(&exec) {
        let index = mission
            .vehicles
            .iter()
            .position(|v| v.id == id)
            .ok_or_else(|| {
                LabError::Mission(format!("executive vehicle {id} is not in [[vehicles]]"))
            })?;
        let pose = facts.initial_poses[index];
        vehicles.push(uvc_sim::VehicleConfig {
            name: sim_name(id),
            port: Some(0),
            origin: uvc_sim::Origin {
                lat_deg: origin.lat_deg,
                lon_deg: origin.lon_deg,
            },
            start: uvc_sim::Start {
                x_m: pose.x,
                y_m: pose.y,
                yaw_deg: pose.theta.to_degrees(),
            },
            start_in_mission: true,
            seed: mission.seed.wrapping_add(u64::from(id)),
            actuator: actuator.clone(),
            model: model.clone(),
            uvc,
            ..uvc_sim::VehicleConfig::default()
        });
    }
    if vehicles.is_empty() {
        return Err(LabError::Mission(
            "the mission has no real vehicle in [[executive.vehicles]]".into(),
        ));
    }
    let world = lab_world(mission)?;
    for (v, id) in vehicles.iter_mut().zip(real_vehicle_ids(&exec)) {
        // One model, each vehicle's receiver its own noise.
        v.receiver = world
            .receiver
            .clone()
            .map(|r| uvc_sim::acoustic::ReceiverModelConfig {
                seed: r.seed.wrapping_add(u64::from(id)),
                ..r
            });
    }
    let sim = SimConfig {
        time_scale,
        vehicle: vehicles,
        animal: world.animal,
        ..SimConfig::default()
    };
    sim.validate()?;
    Ok(sim)
}

/// The mission's `[lab]` table: the simulated tagged animal and the receivers' model.
///
/// ```toml
/// [[lab.animal]]          # uvc_sim::animal::AnimalConfig
/// start = [30.0, 0.0]
/// seed = 3
/// [lab.receiver]          # uvc_sim::acoustic::ReceiverModelConfig (seed + vehicle id)
/// bearing_sigma = 0.3
/// ```
#[derive(Debug, Clone, Default, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct LabWorld {
    pub animal: Vec<uvc_sim::animal::AnimalConfig>,
    pub receiver: Option<uvc_sim::acoustic::ReceiverModelConfig>,
}

/// The `[lab]` table of `mission` (absent: no animal, no receivers).
pub fn lab_world(mission: &MissionConfig) -> Result<LabWorld, LabError> {
    let Some(table) = &mission.lab else {
        return Ok(LabWorld::default());
    };
    table
        .clone()
        .try_into()
        .map_err(|e: toml::de::Error| LabError::Mission(format!("[lab]: {}", e.message())))
}

/// Another draw of a lab run's chance (`circum demo --seed-offset`, for Monte Carlo runs):
/// every seed of `mission` moved by `offset`: the mission's (its sampled targets and the
/// simulated vehicles' noise), each `[[lab.animal]]`'s (its walk), `[lab.receiver]`'s (every
/// ping's fate) and `[executive.targets.tracker]`'s (the filter's). A seed left out counts as
/// its default. Offset 0 leaves the mission as written; the moved seeds are in the mission the
/// logs keep, so a run can be told from its logs.
pub fn offset_seeds(mission: &mut MissionConfig, offset: u64) -> Result<(), LabError> {
    let moved = |what: &str, seed: u64| {
        seed.checked_add(offset)
            .filter(|s| i64::try_from(*s).is_ok())
            .ok_or_else(|| {
                LabError::Mission(format!(
                    "{what} seed {seed} + offset {offset} is beyond TOML's integers (2^63 - 1)"
                ))
            })
    };
    if offset == 0 {
        return Ok(());
    }
    mission.seed = moved("the mission's", mission.seed)?;
    if mission.lab.is_some() {
        let mut world = lab_world(mission)?;
        for animal in &mut world.animal {
            animal.seed = moved("an animal's", animal.seed)?;
        }
        if let Some(receiver) = &mut world.receiver {
            receiver.seed = moved("the receiver's", receiver.seed)?;
        }
        mission.lab = Some(
            toml::Table::try_from(&world)
                .map_err(|e| LabError::Mission(format!("cannot write the [lab] table: {e}")))?,
        );
    }
    let tracker = mission
        .executive
        .as_mut()
        .and_then(|e| e.get_mut("targets"))
        .and_then(toml::Value::as_table_mut)
        .filter(|t| t.get("source").and_then(toml::Value::as_str) == Some("tracker"));
    if let Some(targets) = tracker {
        let table = targets
            .entry("tracker")
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let Some(table) = table.as_table_mut() else {
            return Err(LabError::Mission(
                "[executive.targets] tracker is not a table".into(),
            ));
        };
        let seed = match table.get("seed") {
            None => estimation::tracker::TrackerConfig::default().seed,
            Some(v) => v
                .as_integer()
                .and_then(|s| u64::try_from(s).ok())
                .ok_or_else(|| {
                    LabError::Mission(format!(
                    "[executive.targets.tracker] seed = {v} is not a seed (a whole number >= 0)"
                ))
                })?,
        };
        let seed = moved("the tracker's", seed)?;
        table.insert("seed".into(), toml::Value::Integer(seed as i64));
    }
    Ok(())
}

/// An `--animal` file's animals (`[[animal]]` tables, uvc-sim's, every key checked) in place of
/// `mission`'s `[[lab.animal]]`: the same mission against another animal. The mission keeps its
/// receivers; a mission with no `[lab]` table gets one.
pub fn replace_animals(mission: &mut MissionConfig, path: &Path) -> Result<(), LabError> {
    #[derive(serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Animals {
        animal: Vec<uvc_sim::animal::AnimalConfig>,
    }
    let text =
        std::fs::read_to_string(path).map_err(io(format!("cannot read {}", path.display())))?;
    let bad = |e: &dyn std::fmt::Display| LabError::Mission(format!("{}: {e}", path.display()));
    let animals: Animals = toml::from_str(&text)
        .map_err(|e: toml::de::Error| bad(&format!("not [[animal]] tables: {}", e.message())))?;
    if animals.animal.is_empty() {
        return Err(bad(&"no [[animal]] table"));
    }
    for (index, a) in animals.animal.iter().enumerate() {
        a.validate()
            .map_err(|e| bad(&format!("animal {index}: {e}")))?;
    }
    let mut world = lab_world(mission)?;
    world.animal = animals.animal;
    mission.lab = Some(
        toml::Table::try_from(&world)
            .map_err(|e| LabError::Mission(format!("cannot write the [lab] table: {e}")))?,
    );
    Ok(())
}

/// A `--sim-model` file: uvc-sim's `[vehicle.model]` keys at the top, and optionally the true
/// actuator map as an `[actuator]` table (uvc-sim's `[vehicle.actuator]`; default: uvc-sim's),
/// every key checked.
pub fn read_sim_model(path: &Path) -> Result<SimWorld, LabError> {
    let text =
        std::fs::read_to_string(path).map_err(io(format!("cannot read {}", path.display())))?;
    let bad = |what: &str, e: &dyn std::fmt::Display| {
        LabError::Mission(format!("{}: {what}: {e}", path.display()))
    };
    let mut table: toml::Table = toml::from_str(&text)
        .map_err(|e: toml::de::Error| bad("not a simulator model", &e.message()))?;
    let actuator: drivers::actuator::ActuatorMap = match table.remove("actuator") {
        None => Default::default(),
        Some(value) => value
            .try_into()
            .map_err(|e: toml::de::Error| bad("[actuator]", &e.message()))?,
    };
    actuator.validate().map_err(|e| bad("bad [actuator]", &e))?;
    let uvc = match table.remove("uvc") {
        None => uvc_sim::UvcSettings::default(),
        Some(value) => {
            let mut uvc_table: uvc_sim::UvcTable = value
                .try_into()
                .map_err(|e: toml::de::Error| bad("[uvc]", &e.message()))?;
            if let Some(p) = uvc_table.profile_file.as_mut() {
                if p.is_relative() {
                    *p = path.parent().unwrap_or(Path::new("")).join(&*p);
                }
            }
            uvc_sim::UvcSettings::from_table(&uvc_table, "[uvc]")
                .map_err(|e| bad("bad [uvc]", &e))?
        }
    };
    let model: uvc_sim::ModelParams = table
        .try_into()
        .map_err(|e: toml::de::Error| bad("not a simulator model", &e.message()))?;
    model
        .validate()
        .map_err(|e| bad("bad simulator model", &e))?;
    Ok(SimWorld {
        model,
        actuator,
        uvc,
    })
}
