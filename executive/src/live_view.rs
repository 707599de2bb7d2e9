//! The live view of a mission (the `live` crate's Foxglove server) as the executive's shell and
//! the lab start it: its geometry (R_des, each vehicle's own radius, the operating region in ENU),
//! the ENU origin for the map, and the vehicles whose status rows it shows.

use estimation::geodesy::{Geodetic, LocalFrame};
use live::scene::SceneConfig;
use live::status::LinkSource;
use live::{LiveConfig, LiveError, LiveOptions, LiveServer};
use mission::config::MissionConfig;

use crate::config::ExecutiveConfig;

/// R_des (and each vehicle's own), and the operating region's polygon in ENU (none without a
/// safety envelope or a configured origin).
pub fn scene_config(mission: &MissionConfig, exec: &ExecutiveConfig) -> SceneConfig {
    let region = match (&exec.safety, exec.origin.map(LocalFrame::new)) {
        (Some(s), Some(Ok(frame))) => s
            .region
            .iter()
            .map(|[lat, lon]| {
                let e = frame.to_enu(&Geodetic::new(*lat, *lon, 0.0));
                [e.e, e.n]
            })
            .collect(),
        _ => Vec::new(),
    };
    SceneConfig {
        radius: mission.formation.radius,
        radii: mission
            .vehicles
            .iter()
            .filter_map(|v| Some((v.id, v.radius?)))
            .collect(),
        region,
    }
}

/// The vehicles with a frontseat (not virtual), in the table's order.
pub fn real_vehicles(exec: &ExecutiveConfig) -> Vec<u32> {
    exec.vehicles
        .iter()
        .filter(|v| !v.is_virtual)
        .map(|v| v.id)
        .collect()
}

/// The live view's options for the vehicles' own executives (status from the frontseat link).
pub fn live_options(
    mission: &MissionConfig,
    exec: &ExecutiveConfig,
    config: LiveConfig,
    name: &str,
) -> LiveOptions {
    LiveOptions {
        config,
        name: name.to_string(),
        scene: scene_config(mission, exec),
        origin: exec.origin,
        link: LinkSource::Frontseat,
        vehicles: real_vehicles(exec),
        clock: None,
    }
}

/// Starts the live view on `config.bind` in the current tokio runtime.
pub async fn start_live(
    mission: &MissionConfig,
    exec: &ExecutiveConfig,
    config: LiveConfig,
    name: &str,
) -> Result<LiveServer, LiveError> {
    LiveServer::start(live_options(mission, exec, config, name)).await
}
