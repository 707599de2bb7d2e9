//! The `[executive]` table of a mission file: how one vehicle's backseat runs the mission
//! (frontseat link, estimator, command mode, actuator map, fleet link, safety, logging).

use std::net::SocketAddr;
use std::path::PathBuf;

use drivers::actuator::ActuatorMap;
use drivers::fleet::{FleetConfig, MulticastConfig};
use drivers::frontseat::FrontseatConfig;
use estimation::geodesy::Geodetic;
use estimation::motion::EstimatorConfig;
use message_text::Num;
use mission::config::MissionConfig;
use serde::{Deserialize, Serialize};

use crate::safety::SafetyConfig;
use mission::agent::TurnRateSpeed;
use telemetry::write::LogConfig;

/// Everything the executive needs beyond the mission itself.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExecutiveConfig {
    /// The local ENU origin; absent: the first good fix (one vehicle alone only, since a fleet
    /// must share one frame).
    #[serde(default)]
    pub origin: Option<Geodetic>,
    /// The v / omega estimator.
    #[serde(default)]
    pub estimator: EstimatorConfig,
    /// How (v, omega) becomes a helm command.
    #[serde(default)]
    pub command: CommandConfig,
    /// v -> motor byte and (motor, omega) -> yaw-fin byte, as `circum calibrate` writes it.
    #[serde(default)]
    pub actuator: ActuatorMap,
    /// Seconds a fix lags the moment it describes (the paper saw GPS lag the compass); with
    /// `fix_latency_estimate`, the value until the online estimate has identified one.
    #[serde(default)]
    pub fix_latency_s: f64,
    /// The compass's deviation curve `circum calibrate` found, [A, B, C, D, E] (deg, clockwise
    /// positive): the compass reads the true heading h plus A + B sin h + C cos h + D sin 2h +
    /// E cos 2h, and each heading is taken back to h before anything uses it. Default: none.
    #[serde(default)]
    pub compass_deviation_deg: [f64; 5],
    /// Track the GPS latency online (relative to the compass, over a sliding window of fixes at
    /// their receive times and headings: estimation::latency) and stamp fixes with it. Absent:
    /// `fix_latency_s` stays as configured.
    #[serde(default)]
    pub fix_latency_estimate: Option<FixLatencyEstimate>,
    /// Present, the run is a calibration run (`circum run --calibration` adds the default
    /// table): held motor and yaw-fin settings instead of the controller's commands, for
    /// `circum calibrate`.
    #[serde(default)]
    pub calibration: Option<crate::core::calibration::CalibrationSettings>,
    /// A fix's own UTC (`$GPRMC` time and date) is its time of validity when it is within this
    /// of the receive time (s); else the receive time minus `fix_latency_s` is, with an event.
    #[serde(default = "default_fix_time_tolerance")]
    pub fix_time_tolerance_s: f64,
    /// Act on the pose predicted this far ahead from the commands already issued (0: off).
    #[serde(default)]
    pub lag_compensation_s: f64,
    /// Which speed eq. 16's feed-forward term uses; the paper's field tests used the estimate.
    #[serde(default = "default_turn_rate_speed")]
    pub turn_rate_speed: TurnRateSpeed,
    /// The safety envelope; without it only the frontseat link's own conditions stop commanding.
    #[serde(default)]
    pub safety: Option<SafetyConfig>,
    /// The MCAP log; `flush_interval_s` is wall-clock seconds (scaled with `--time-scale`).
    #[serde(default)]
    pub log: LogConfig,
    /// The fleet link's shared settings; each vehicle's address is in `vehicles`.
    #[serde(default)]
    pub fleet: Option<FleetSettings>,
    /// A shore station's feed of target sets: the first accepted set replaces the configured
    /// targets for good, each later one the last (a silent station leaves its last set). Its
    /// datagrams and sets are stamped in UTC (Unix seconds; in the lab the simulated UTC of
    /// `--epoch-unix`), `max_age_s` and `clock_skew_s` are UTC seconds, and the station's sender
    /// id must not be the vehicle's.
    #[serde(default)]
    pub target_feed: Option<FleetConfig>,
    /// The live view (Foxglove WebSocket); off unless set (a vehicle's radio link is thin).
    /// A shell setting: the core alone (no `shell` feature) refuses the table as unknown.
    #[cfg(feature = "shell")]
    #[serde(default)]
    pub live: Option<live::LiveConfig>,
    /// Where the target set comes from (the tracker: issue 13); absent: the mission's.
    #[serde(default)]
    pub targets: Option<crate::targets_config::TargetsSettings>,
    /// Per-vehicle settings, by the mission's vehicle id.
    #[serde(default)]
    pub vehicles: Vec<ExecutiveVehicle>,
}

/// `[executive.fix_latency_estimate]`: the online GPS latency estimate's settings (all optional).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FixLatencyEstimate {
    /// Seconds of fixes and headings the fit looks at.
    pub window_s: f64,
    /// Seconds between refits.
    pub refit_every_s: f64,
    /// The largest latency searched (s).
    pub max_latency_s: f64,
    /// A refit whose standard error is above this (s) leaves the estimate as it was.
    pub max_std_error_s: f64,
    /// Fit a constant compass offset too. Off by default: a mission mostly circles at one turn
    /// rate, where a latency and an offset look the same (the offset costs the fit its
    /// information); on, the estimate needs turns at varying rates but a compass deviation no
    /// longer biases it (off, a deviation delta biases it by delta / omega).
    pub fit_compass_offset: bool,
}

impl Default for FixLatencyEstimate {
    fn default() -> Self {
        let online = estimation::latency::OnlineLatencyOptions::default();
        FixLatencyEstimate {
            window_s: online.window_s,
            refit_every_s: online.refit_every_s,
            max_latency_s: online.fit.max_latency_s,
            max_std_error_s: online.fit.max_std_error_s,
            fit_compass_offset: false,
        }
    }
}

impl FixLatencyEstimate {
    /// The estimator's options.
    pub fn options(&self) -> estimation::latency::OnlineLatencyOptions {
        let online = estimation::latency::OnlineLatencyOptions::default();
        estimation::latency::OnlineLatencyOptions {
            window_s: self.window_s,
            refit_every_s: self.refit_every_s,
            fit: estimation::latency::LatencyOptions {
                max_latency_s: self.max_latency_s,
                max_std_error_s: self.max_std_error_s,
                fit_heading_offset: self.fit_compass_offset,
                ..online.fit
            },
            ..online
        }
    }
}

/// Which helm sentence carries the controller's output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CommandMode {
    /// `$OMP`: motor and yaw-fin bytes through the actuator map (the paper's way).
    #[default]
    Omp,
    /// `$OMS`: heading and speed for the frontseat's own autopilot.
    Oms,
}

/// Helm command settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CommandConfig {
    pub mode: CommandMode,
    /// The override timeout carried in each command (s); the link re-sends before it lapses.
    pub timeout_s: u32,
    /// `$OMS`: the commanded heading leads the present one by omega times this (s).
    pub heading_lead_s: f64,
    /// `$OMS` depth (ft; 0 = surface, where GPS works).
    pub depth_ft: f64,
    /// `$OMS` maximum pitch (deg).
    pub max_pitch_deg: f64,
}

impl Default for CommandConfig {
    fn default() -> Self {
        CommandConfig {
            mode: CommandMode::Omp,
            timeout_s: 5,
            heading_lead_s: 2.0,
            depth_ft: 0.0,
            max_pitch_deg: 20.0,
        }
    }
}

/// Fleet link settings shared by every vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FleetSettings {
    /// Reports sent per second.
    #[serde(default = "default_rate")]
    pub rate_hz: f64,
    #[serde(default)]
    pub key_file: Option<PathBuf>,
    #[serde(default)]
    pub key_env: Option<String>,
    /// Datagrams older than this are dropped as late (s).
    #[serde(default = "default_max_age")]
    pub max_age_s: f64,
    /// How far two vehicles' UTC clocks may differ (s): a report is late past `max_age_s +
    /// clock_skew_s` and refused from the future past `clock_skew_s`.
    #[serde(default = "default_clock_skew")]
    pub clock_skew_s: f64,
    /// Multicast instead of unicast to every other vehicle's address.
    #[serde(default)]
    pub multicast: Option<MulticastConfig>,
    /// Listen-only members (a shore station) that unicast reports go to as well; with
    /// multicast they join the group instead.
    #[serde(default)]
    pub observers: Vec<SocketAddr>,
}

fn default_turn_rate_speed() -> TurnRateSpeed {
    TurnRateSpeed::Estimated
}

/// Chrony or a GPS-disciplined clock keeps vehicles within milliseconds; half a second
/// covers a clock not yet locked.
fn default_clock_skew() -> f64 {
    0.5
}

fn default_fix_time_tolerance() -> f64 {
    2.0
}

fn default_rate() -> f64 {
    2.0
}
fn default_max_age() -> f64 {
    5.0
}

/// One vehicle's own settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExecutiveVehicle {
    /// The mission's vehicle id.
    pub id: u32,
    /// Its frontseat (absent for a virtual vehicle).
    #[serde(default)]
    pub frontseat: Option<FrontseatConfig>,
    /// Its fleet link address (absent for a virtual vehicle).
    #[serde(default)]
    pub fleet_address: Option<SocketAddr>,
    /// Where it listens for the shore station's target feed, when the vehicles share a host (the
    /// lab: each needs a port of its own); absent: `[executive.target_feed] bind`.
    #[serde(default)]
    pub target_feed_address: Option<SocketAddr>,
    /// Simulated in-process by every real vehicle's executive (the paper's Table 3 setup).
    #[serde(default, rename = "virtual")]
    pub is_virtual: bool,
    /// Its acoustic receiver's line (`$CRDET`), TCP or serial like the frontseat's.
    #[serde(default)]
    pub receiver: Option<drivers::transport::TransportConfig>,
}

mod error;
mod validate;

pub use self::error::ExecutiveConfigError;

/// Longest `fix_latency_s` (s): a GPS fix a minute late describes another place (the paper saw
/// about 1 s); a larger value is a typo, and fixes stamped that far back are never fresh.
pub const MAX_FIX_LATENCY_S: f64 = 60.0;
/// Longest `lag_compensation_s` (s): the prediction runs the commands this far ahead every
/// period, so a larger value is work without end (1e7 s froze a run); actuation lags are seconds.
pub const MAX_LAG_COMPENSATION_S: f64 = 60.0;

/// What `--paper-faithful` changes in a mission's `[executive]` table, for the table's header.
pub const PAPER_FAITHFUL: &str = "the paper's executive: v and omega from decaying weights, each \
     fix taken as describing its arrival, no lag compensation, no current estimate, no compass \
     deviation curve, eq. 16 on the estimated speed";

/// Rewrites the mission's `[executive]` table as the paper's executive ran ([`PAPER_FAITHFUL`]):
/// the same mission, links, log and safety envelope, only the estimation and prediction the
/// paper did not have are taken out. `false` (and nothing changed) when it has no such table.
pub fn make_paper_faithful(mission: &mut MissionConfig) -> bool {
    let Some(table) = mission.executive.as_mut() else {
        return false;
    };
    table.insert("fix_latency_s".into(), toml::Value::Float(0.0));
    table.insert("lag_compensation_s".into(), toml::Value::Float(0.0));
    table.remove("compass_deviation_deg");
    table.insert("turn_rate_speed".into(), "estimated".into());
    let mut estimator = toml::Table::new();
    estimator.insert("kind".into(), "decaying_weights".into());
    table.insert("estimator".into(), toml::Value::Table(estimator));
    true
}

impl ExecutiveConfig {
    /// The mission's `[executive]` table, parsed and checked against its vehicles, their starts
    /// inside the operating region included (`None`: the mission has none). `circum check`,
    /// `run` and `demo` all take a mission through here.
    pub fn from_mission(mission: &MissionConfig) -> Result<Option<Self>, ExecutiveConfigError> {
        let config = Self::parse(mission)?;
        if let Some(c) = &config {
            c.validate_starts(mission)?;
        }
        Ok(config)
    }

    /// [`ExecutiveConfig::from_mission`] but for the starts: `circum preflight` reports those
    /// as items of their own.
    pub fn parse(mission: &MissionConfig) -> Result<Option<Self>, ExecutiveConfigError> {
        let Some(table) = &mission.executive else {
            return Ok(None);
        };
        let config: ExecutiveConfig = table.clone().try_into().map_err(|e: toml::de::Error| {
            ExecutiveConfigError::Parse(message_text::shorten_numbers(&located_parse_error(
                mission,
                e.message(),
            )))
        })?;
        let ids: Vec<u32> = mission.vehicles.iter().map(|v| v.id).collect();
        config.validate(&ids)?;
        Ok(Some(config))
    }

    /// Each real vehicle's start (as configured, or placed by the seed) inside the operating
    /// region, when the mission has one and an origin to place the starts by: what `circum
    /// preflight` checks of the vehicle it runs on, for every vehicle.
    pub fn validate_starts(&self, mission: &MissionConfig) -> Result<(), ExecutiveConfigError> {
        let Some(region_cfg) = self.safety.as_ref().map(|s| &s.region) else {
            return Ok(());
        };
        let Some(frame) = self
            .origin
            .and_then(|o| estimation::geodesy::LocalFrame::new(o).ok())
        else {
            return Ok(());
        };
        if region_cfg.is_empty() {
            return Ok(());
        }
        let region = crate::safety::OperatingRegion::new(region_cfg)
            .map_err(|e| ExecutiveConfigError::Safety(e.to_string()))?;
        let real = |id: u32| self.vehicles.iter().any(|v| v.id == id && !v.is_virtual);
        if !mission.vehicles.iter().any(|v| real(v.id)) {
            return Ok(());
        }
        let (targets, _) = mission.initial_targets();
        let (poses, placed) = mission.initial_poses(&targets);
        let edges: Vec<[f64; 2]> = region_cfg
            .iter()
            .map(|&[lat, lon]| {
                let e = frame.to_enu(&Geodetic::new(lat, lon, 0.0));
                [e.e, e.n]
            })
            .collect();
        for (index, v) in mission.vehicles.iter().enumerate() {
            if !real(v.id) {
                continue;
            }
            let p = poses[index];
            let g = frame.to_geodetic(&estimation::geodesy::Enu::new(p.x, p.y, 0.0));
            if !region.contains(g.lat_deg, g.lon_deg) {
                return Err(ExecutiveConfigError::StartOutsideRegion {
                    index,
                    id: v.id,
                    x: p.x,
                    y: p.y,
                    placed: if placed[index] {
                        ", placed by the seed"
                    } else {
                        ""
                    },
                    lat_deg: g.lat_deg,
                    lon_deg: g.lon_deg,
                    distance_m: distance_to_ring([p.x, p.y], &edges),
                });
            }
        }
        Ok(())
    }

    /// This vehicle's own settings.
    pub fn vehicle(&self, id: u32) -> Result<&ExecutiveVehicle, ExecutiveConfigError> {
        self.vehicles.iter().find(|v| v.id == id).ok_or_else(|| {
            ExecutiveConfigError::UnknownVehicle {
                id,
                known: self.vehicles.iter().map(|v| v.id).collect(),
            }
        })
    }

    /// What `circum check` warns of: a mission without an operating region or a maximum mission
    /// time, each saying what will stop the vehicle instead.
    pub fn safety_warnings(&self, duration_s: f64) -> Vec<String> {
        let safety = self.safety.clone().unwrap_or_default();
        let limits = format!(
            "the staleness limits (fix {} s, heading {} s), the frontseat's conditions",
            Num(safety.fix_stale_s),
            Num(safety.heading_stale_s)
        );
        let mut warnings = Vec::new();
        if safety.region.is_empty() {
            warnings.push(format!(
                "no operating region (executive.safety.region): nothing stops a vehicle that \
                 leaves the area but {limits} and the run's end after {} s",
                Num(duration_s)
            ));
        }
        if safety.max_mission_time_s.is_none() {
            warnings.push(format!(
                "no maximum mission time (executive.safety.max_mission_time_s): only the run's \
                 duration ({} s, or `circum run --duration`) ends it, and a restarted \
                 executive starts that duration again",
                Num(duration_s)
            ));
        }
        warnings
    }

    /// The ids simulated in-process.
    pub fn virtual_ids(&self) -> Vec<u32> {
        self.vehicles
            .iter()
            .filter(|v| v.is_virtual)
            .map(|v| v.id)
            .collect()
    }

    /// The target feed of vehicle `id`: `[executive.target_feed]`, bound at the vehicle's
    /// `target_feed_address` when it has one.
    pub fn target_feed_link(&self, id: u32) -> Option<FleetConfig> {
        let mut feed = self.target_feed.clone()?;
        if let Some(address) = self.vehicle(id).ok().and_then(|v| v.target_feed_address) {
            feed.bind = address;
        }
        Some(feed)
    }

    /// The fleet link of vehicle `id`: bound to its address, sending to every other real vehicle.
    pub fn fleet_link(&self, id: u32) -> Option<FleetConfig> {
        let settings = self.fleet.as_ref()?;
        let own = self.vehicle(id).ok()?.fleet_address?;
        let peers = if settings.multicast.is_some() {
            Vec::new()
        } else {
            self.vehicles
                .iter()
                .filter(|v| v.id != id && !v.is_virtual)
                .filter_map(|v| v.fleet_address)
                .chain(settings.observers.iter().copied())
                .collect()
        };
        Some(FleetConfig {
            bind: own,
            peers,
            multicast: settings.multicast.clone(),
            rate_hz: settings.rate_hz,
            key_file: settings.key_file.clone(),
            key_env: settings.key_env.clone(),
            max_age_s: settings.max_age_s,
            clock_skew_s: Some(settings.clock_skew_s),
        })
    }
}

/// A parse error of the `[executive]` table with the line and table of the file it is at, by
/// parsing the mission's text again (the table alone has no positions): `line 41, column 1 in
/// [executive.safety]: unknown field ...`. `message` alone when the text is not at hand or no
/// longer fails the same way (a table changed after parsing).
fn located_parse_error(mission: &MissionConfig, message: &str) -> String {
    #[derive(Deserialize)]
    struct Only {
        #[serde(default)]
        #[allow(dead_code)]
        executive: Option<ExecutiveConfig>,
    }
    let Some(text) = mission.source.0.as_deref() else {
        return message.to_string();
    };
    match toml::from_str::<Only>(text) {
        Err(e) if e.message() == message => e
            .span()
            .and_then(|span| mission.source.locate(span.start))
            .map_or_else(|| message.to_string(), |at| format!("{at}: {message}")),
        _ => message.to_string(),
    }
}

/// The distance (m) from `p` to the closed ring of `vertices` (ENU).
fn distance_to_ring(p: [f64; 2], vertices: &[[f64; 2]]) -> f64 {
    let n = vertices.len();
    (0..n)
        .map(|i| {
            let (a, b) = (vertices[i], vertices[(i + 1) % n]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let len2 = dx * dx + dy * dy;
            let t = if len2 > 0.0 {
                (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dy)
        })
        .fold(f64::INFINITY, f64::min)
}
