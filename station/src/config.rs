//! The station's TOML file. The fleet's key, maximum age and multicast group, the target feed's
//! key and maximum age, the ENU origin, R_des, the operating region and the vehicles all come from
//! the mission file the vehicles run, so the station cannot disagree with them; this file says
//! only where the station listens, where it sends the feed and what it shows.
//!
//! ```toml
//! mission = "demo.toml"          # relative to this file
//! id = 100                       # the station's sender id; not a vehicle's
//! silent_after_s = 10.0          # mission seconds before a quiet vehicle is warned about
//! [fleet]
//! bind = "0.0.0.0:7400"          # default with multicast: the group's port on 0.0.0.0; unicast:
//!                                # the mission's [executive.fleet] observers must list it
//! [target_feed]                  # optional: the executives' [executive.target_feed]
//! peers = ["10.0.0.2:7500"]      # each vehicle's target-feed address
//! rate_hz = 0.2
//! file = "targets.toml"          # re-read before each send: `targets = [{ x = 45.0, y = 30.0 }]`
//! # or: targets = [{ x = 45.0, y = 30.0 }]
//! [live]                         # optional: the Foxglove live view (see live::LiveConfig)
//! bind = "0.0.0.0:8765"
//! [log]                          # as [executive.log]
//! dir = "logs/station"
//! ```

use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4};
use std::path::{Path, PathBuf};

use drivers::fleet::FleetConfig;
use executive::ExecutiveConfig;
use live::LiveConfig;
use message_text::Num;
use mission::targets::Target;
use serde::{Deserialize, Serialize};
use telemetry::write::LogConfig;

/// The station's file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StationConfig {
    /// The mission file the vehicles run (relative to the station's file).
    pub mission: PathBuf,
    /// Sender id on the fleet link and the feed; the executives refuse their own id as from_self.
    #[serde(default = "default_id")]
    pub id: u32,
    /// Mission seconds without a report before a vehicle is warned about.
    #[serde(default = "default_silent_after_s")]
    pub silent_after_s: f64,
    #[serde(default)]
    pub fleet: FleetListen,
    #[serde(default)]
    pub target_feed: Option<FeedSend>,
    #[serde(default)]
    pub live: Option<LiveConfig>,
    #[serde(default = "default_log")]
    pub log: LogConfig,
}

fn default_id() -> u32 {
    100
}
fn default_silent_after_s() -> f64 {
    10.0
}
fn default_log() -> LogConfig {
    LogConfig {
        dir: PathBuf::from("logs/station"),
        ..LogConfig::default()
    }
}

/// Where the station listens to the fleet.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FleetListen {
    /// Default with multicast: 0.0.0.0 and the group's port; without it this must be set (and
    /// the vehicles must send to it).
    #[serde(default)]
    pub bind: Option<SocketAddr>,
}

/// Where and what the station sends on the target feed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeedSend {
    /// Each vehicle's target-feed address.
    pub peers: Vec<SocketAddr>,
    /// Local address to send from.
    #[serde(default = "any_port")]
    pub bind: SocketAddr,
    /// Sets sent per second.
    #[serde(default = "default_feed_rate")]
    pub rate_hz: f64,
    /// A TOML file of `targets = [...]`, re-read before each send (the operator may edit it).
    #[serde(default)]
    pub file: Option<PathBuf>,
    /// The targets, given here.
    #[serde(default)]
    pub targets: Option<Vec<Target>>,
}

fn any_port() -> SocketAddr {
    SocketAddr::V4(SocketAddrV4::new(Ipv4Addr::UNSPECIFIED, 0))
}
fn default_feed_rate() -> f64 {
    0.2
}

/// The targets file's one key.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetsFile {
    pub targets: Vec<Target>,
}

/// A station file the station refuses; each names its key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StationConfigError {
    #[error("{0}")]
    Parse(String),
    #[error("station: {key} = {} must be {expected}", Num(*.value))]
    BadValue {
        key: &'static str,
        value: f64,
        expected: &'static str,
    },
    #[error("station: the mission has no [executive.fleet]: there is no fleet link to join")]
    NoFleet,
    #[error("station: fleet.bind must be set when the mission's fleet is unicast")]
    NoBind,
    #[error("station: id {0} is a mission vehicle's; the executives would refuse its datagrams as their own")]
    VehicleId(u32),
    #[error("station: target_feed is set but the mission has no [executive.target_feed] (its key and max age)")]
    NoFeedInMission,
    #[error("station: target_feed needs exactly one of `file` and `targets`")]
    FeedSource,
    #[error("station: target_feed.peers is empty")]
    NoFeedPeers,
    #[error("station: live: {0}")]
    Live(String),
}

impl StationConfig {
    pub fn from_toml_str(text: &str) -> Result<StationConfig, StationConfigError> {
        toml::from_str(text).map_err(|e| StationConfigError::Parse(e.to_string()))
    }

    /// The mission file's path, resolved against the directory of the station's file.
    pub fn mission_path(&self, station_file: &Path) -> PathBuf {
        match station_file.parent() {
            Some(dir) if self.mission.is_relative() => dir.join(&self.mission),
            _ => self.mission.clone(),
        }
    }

    /// The targets file's path, likewise.
    pub fn targets_path(&self, station_file: &Path) -> Option<PathBuf> {
        let file = self.target_feed.as_ref()?.file.as_ref()?;
        Some(match station_file.parent() {
            Some(dir) if file.is_relative() => dir.join(file),
            _ => file.clone(),
        })
    }

    /// Checks the file against the mission's `[executive]` table and its vehicle ids.
    pub fn validate(&self, exec: &ExecutiveConfig, ids: &[u32]) -> Result<(), StationConfigError> {
        if !(self.silent_after_s.is_finite() && self.silent_after_s > 0.0) {
            return Err(StationConfigError::BadValue {
                key: "silent_after_s",
                value: self.silent_after_s,
                expected: "finite and > 0",
            });
        }
        if ids.contains(&self.id) {
            return Err(StationConfigError::VehicleId(self.id));
        }
        self.fleet_link(exec)?;
        if let Some(feed) = &self.target_feed {
            if feed.file.is_some() == feed.targets.is_some() {
                return Err(StationConfigError::FeedSource);
            }
            if feed.peers.is_empty() {
                return Err(StationConfigError::NoFeedPeers);
            }
            if !(feed.rate_hz.is_finite() && feed.rate_hz > 0.0) {
                return Err(StationConfigError::BadValue {
                    key: "target_feed.rate_hz",
                    value: feed.rate_hz,
                    expected: "finite and > 0",
                });
            }
            self.feed_link(exec)?;
        }
        if let Some(l) = &self.live {
            l.validate()
                .map_err(|e| StationConfigError::Live(e.to_string()))?;
        }
        Ok(())
    }

    /// What the file and the mission leave unjoined, one sentence each (`circum check` warns of
    /// them): a unicast fleet that does not send to `fleet.bind`, and a vehicle whose
    /// `target_feed_address` the feed does not send to.
    pub fn warnings(&self, exec: &ExecutiveConfig) -> Vec<String> {
        let mut warnings = Vec::new();
        let unicast = exec.fleet.as_ref().filter(|f| f.multicast.is_none());
        if let (Some(fleet), Some(bind)) = (unicast, self.fleet.bind) {
            if !fleet.observers.contains(&bind) {
                warnings.push(format!(
                    "fleet.bind {bind} is not among the mission's [executive.fleet] observers \
                     {:?}: the vehicles do not send to it, so the station hears no one",
                    fleet.observers
                ));
            }
        }
        if let Some(feed) = &self.target_feed {
            for v in exec.vehicles.iter().filter(|v| !v.is_virtual) {
                match v.target_feed_address {
                    Some(a) if !feed.peers.contains(&a) => warnings.push(format!(
                        "vehicle {} listens for the feed at {a} (its target_feed_address), \
                         which is not among target_feed.peers: it gets no target sets",
                        v.id
                    )),
                    _ => {}
                }
            }
        }
        warnings
    }

    /// The station's end of the fleet link: the mission's settings, bound here, sending nowhere.
    pub fn fleet_link(&self, exec: &ExecutiveConfig) -> Result<FleetConfig, StationConfigError> {
        let settings = exec.fleet.as_ref().ok_or(StationConfigError::NoFleet)?;
        let bind = match (self.fleet.bind, &settings.multicast) {
            (Some(b), _) => b,
            (None, Some(m)) => {
                SocketAddr::V4(SocketAddrV4::new(Ipv4Addr::UNSPECIFIED, m.group.port()))
            }
            (None, None) => return Err(StationConfigError::NoBind),
        };
        Ok(FleetConfig {
            bind,
            // Receive-only: no destinations (a multicast group is joined, never sent to).
            peers: Vec::new(),
            multicast: settings.multicast.clone(),
            rate_hz: settings.rate_hz,
            key_file: settings.key_file.clone(),
            key_env: settings.key_env.clone(),
            max_age_s: settings.max_age_s,
            clock_skew_s: Some(settings.clock_skew_s),
        })
    }

    /// The station's end of the target feed: the mission's key and max age, sending to `peers`.
    pub fn feed_link(
        &self,
        exec: &ExecutiveConfig,
    ) -> Result<Option<FleetConfig>, StationConfigError> {
        let Some(feed) = &self.target_feed else {
            return Ok(None);
        };
        let theirs = exec
            .target_feed
            .as_ref()
            .ok_or(StationConfigError::NoFeedInMission)?;
        Ok(Some(FleetConfig {
            bind: feed.bind,
            peers: feed.peers.clone(),
            multicast: None,
            rate_hz: feed.rate_hz,
            key_file: theirs.key_file.clone(),
            key_env: theirs.key_env.clone(),
            max_age_s: theirs.max_age_s,
            clock_skew_s: theirs.clock_skew_s,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exec(fleet: &str) -> ExecutiveConfig {
        toml::from_str(&format!(
            "{fleet}\n[target_feed]\nbind = \"0.0.0.0:7500\"\nrate_hz = 1.0\nkey_env = \"FEED\"\nmax_age_s = 20.0\n"
        ))
        .unwrap()
    }

    #[test]
    fn the_fleet_end_takes_the_missions_key_and_age_and_sends_nowhere() {
        let station = StationConfig::from_toml_str(
            "mission = \"m.toml\"\n[fleet]\nbind = \"127.0.0.1:7409\"\n[target_feed]\npeers = [\"127.0.0.1:7500\"]\ntargets = [{ x = 1.0, y = 2.0 }]\n",
        )
        .unwrap();
        let e = exec("[fleet]\nkey_env = \"FLEET\"\nmax_age_s = 3.0\n");
        station.validate(&e, &[0, 1, 2]).unwrap();
        let link = station.fleet_link(&e).unwrap();
        assert_eq!(link.bind, "127.0.0.1:7409".parse().unwrap());
        assert!(link.destinations().is_empty());
        assert_eq!(link.key_env.as_deref(), Some("FLEET"));
        assert_eq!(link.max_age_s, 3.0);
        let feed = station.feed_link(&e).unwrap().unwrap();
        assert_eq!(feed.key_env.as_deref(), Some("FEED"));
        assert_eq!(feed.max_age_s, 20.0);
        assert_eq!(
            station.mission_path(Path::new("/srv/station.toml")),
            PathBuf::from("/srv/m.toml")
        );
    }

    #[test]
    fn multicast_binds_the_groups_port_by_default() {
        let station = StationConfig::from_toml_str("mission = \"m.toml\"\n").unwrap();
        let e =
            exec("[fleet]\nkey_env = \"FLEET\"\nmulticast = { group = \"239.255.70.1:7400\" }\n");
        assert_eq!(
            station.fleet_link(&e).unwrap().bind,
            "0.0.0.0:7400".parse().unwrap()
        );
        let unicast = exec("[fleet]\nkey_env = \"FLEET\"\n");
        assert_eq!(
            station.fleet_link(&unicast),
            Err(StationConfigError::NoBind)
        );
    }

    #[test]
    fn unicast_vehicles_send_to_the_observers_too() {
        let e: ExecutiveConfig = toml::from_str(
            "[fleet]\nkey_env = \"FLEET\"\nobservers = [\"10.0.0.9:7400\"]\n\
             [[vehicles]]\nid = 0\nfleet_address = \"10.0.0.1:7400\"\n\
             [[vehicles]]\nid = 1\nfleet_address = \"10.0.0.2:7400\"\n",
        )
        .unwrap();
        let peers = e.fleet_link(0).unwrap().peers;
        assert_eq!(
            peers,
            vec![
                "10.0.0.2:7400".parse().unwrap(),
                "10.0.0.9:7400".parse().unwrap()
            ]
        );
    }

    #[test]
    fn the_unjoined_ends_are_warned_of() {
        let e: ExecutiveConfig = toml::from_str(
            "[fleet]\nkey_env = \"FLEET\"\nobservers = [\"127.0.0.1:7410\"]\n\
             [target_feed]\nbind = \"127.0.0.1:7500\"\nrate_hz = 1.0\nkey_env = \"FEED\"\nmax_age_s = 20.0\n\
             [[vehicles]]\nid = 0\nfleet_address = \"127.0.0.1:7400\"\ntarget_feed_address = \"127.0.0.1:7500\"\n\
             [[vehicles]]\nid = 1\nfleet_address = \"127.0.0.1:7401\"\ntarget_feed_address = \"127.0.0.1:7501\"\n",
        )
        .unwrap();
        let station = |bind: &str, peers: &str| {
            StationConfig::from_toml_str(&format!(
                "mission = \"m\"\n[fleet]\nbind = \"{bind}\"\n[target_feed]\npeers = [{peers}]\ntargets = [{{ x = 1.0, y = 2.0 }}]\n"
            ))
            .unwrap()
        };
        let joined = station("127.0.0.1:7410", "\"127.0.0.1:7500\", \"127.0.0.1:7501\"");
        assert_eq!(joined.warnings(&e), Vec::<String>::new());
        let unjoined = station("127.0.0.1:7411", "\"127.0.0.1:7500\"");
        let warnings = unjoined.warnings(&e);
        assert_eq!(warnings.len(), 2, "{warnings:#?}");
        assert!(
            warnings[0].contains("fleet.bind 127.0.0.1:7411"),
            "{}",
            warnings[0]
        );
        assert!(
            warnings[1].starts_with("vehicle 1 listens"),
            "{}",
            warnings[1]
        );
    }

    #[test]
    fn refusals_name_the_fault() {
        let e = exec("[fleet]\nkey_env = \"FLEET\"\n");
        let bad = |text: &str| {
            StationConfig::from_toml_str(text)
                .unwrap()
                .validate(&e, &[0, 1])
                .unwrap_err()
        };
        assert_eq!(
            bad("mission = \"m\"\nid = 1\n[fleet]\nbind = \"127.0.0.1:1\"\n"),
            StationConfigError::VehicleId(1)
        );
        assert_eq!(
            bad("mission = \"m\"\n[fleet]\nbind = \"127.0.0.1:1\"\n[target_feed]\npeers = [\"127.0.0.1:2\"]\n"),
            StationConfigError::FeedSource
        );
        assert!(StationConfig::from_toml_str("mission = \"m\"\nspeed = 3\n").is_err());
    }
}
