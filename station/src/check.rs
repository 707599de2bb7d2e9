//! `circum check` on a station file: the file, the mission file it names, the targets file its
//! feed reads, and the two files joined (what `circum station` would refuse, it refuses; what
//! would leave the station deaf or a vehicle without targets, it warns of). Also how a checked
//! file is told from a mission file: a station file's top level names its mission.

use std::path::{Path, PathBuf};

use executive::ExecutiveConfig;
use message_text::Num;
use mission::config::MissionConfig;

use crate::config::{StationConfig, TargetsFile};

/// Whether `text` is a station file: its top level has `mission = "..."`, which no mission file
/// has (a mission file refuses unknown keys).
pub fn is_station_file(text: &str) -> bool {
    toml::from_str::<toml::Table>(text)
        .is_ok_and(|t| t.get("mission").is_some_and(toml::Value::is_str))
}

/// A station file that passed, and what follows from it.
#[derive(Debug, Clone, PartialEq)]
pub struct StationCheck {
    pub config: StationConfig,
    /// The mission file, resolved against the station file.
    pub mission_path: PathBuf,
    /// What the station would do, one line each.
    pub lines: Vec<String>,
    /// See [`StationConfig::warnings`].
    pub warnings: Vec<String>,
}

/// Checks the station file `path` whose text is `text`; an error is every reason, as text.
pub fn check(path: &Path, text: &str) -> Result<StationCheck, String> {
    let config = StationConfig::from_toml_str(text).map_err(|e| e.to_string())?;
    let mission_path = config.mission_path(path);
    let mission_text = std::fs::read_to_string(&mission_path)
        .map_err(|e| format!("mission {}: {e}", mission_path.display()))?;
    let (mission, _) = MissionConfig::load(&mission_text).map_err(|e| {
        let problems: Vec<String> = e.problems().iter().map(|p| p.to_string()).collect();
        format!(
            "mission {} is refused: {}",
            mission_path.display(),
            problems.join("; ")
        )
    })?;
    let exec = ExecutiveConfig::from_mission(&mission)
        .map_err(|e| format!("mission {}: {e}", mission_path.display()))?
        .ok_or_else(|| {
            format!(
                "mission {} has no [executive] table: no fleet link to join",
                mission_path.display()
            )
        })?;
    let ids: Vec<u32> = mission.vehicles.iter().map(|v| v.id).collect();
    config.validate(&exec, &ids).map_err(|e| e.to_string())?;
    let targets = feed_targets(&config, path)?;
    let fleet = config.fleet_link(&exec).map_err(|e| e.to_string())?;
    let mut lines = vec![
        format!(
            "mission {} ({}): vehicles {:?}",
            mission_path.display(),
            mission.name.as_deref().unwrap_or("unnamed"),
            executive::live_view::real_vehicles(&exec)
        ),
        format!("station id {}, fleet link on {}", config.id, fleet.bind),
    ];
    if let (Some(feed), Some(n)) = (&config.target_feed, targets) {
        lines.push(format!(
            "target feed: {n} target(s) every {} mission s to {:?}",
            Num(1.0 / feed.rate_hz),
            feed.peers
        ));
    }
    if let Some(live) = &config.live {
        lines.push(format!("live view on ws://{}", live.bind));
    }
    lines.push(format!("log in {}", config.log.dir.display()));
    let warnings = config.warnings(&exec);
    Ok(StationCheck {
        config,
        mission_path,
        lines,
        warnings,
    })
}

/// How many targets the feed sends now (none: no feed); a targets file must read and parse.
fn feed_targets(config: &StationConfig, path: &Path) -> Result<Option<usize>, String> {
    let Some(feed) = &config.target_feed else {
        return Ok(None);
    };
    if let Some(inline) = &feed.targets {
        return Ok(Some(inline.len()));
    }
    let Some(file) = config.targets_path(path) else {
        return Ok(None);
    };
    let text = std::fs::read_to_string(&file)
        .map_err(|e| format!("target_feed.file {}: {e}", file.display()))?;
    let parsed: TargetsFile = toml::from_str(&text)
        .map_err(|e| format!("target_feed.file {}: {}", file.display(), e.message()))?;
    Ok(Some(parsed.targets.len()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_station_file_is_told_by_its_mission_key() {
        assert!(is_station_file("mission = \"demo.toml\"\n[fleet]\n"));
        assert!(!is_station_file("duration = 60.0\n[control]\n"));
        // A mission named in another way is not a station file's `mission`.
        assert!(!is_station_file("[mission]\nx = 1\n"));
        assert!(!is_station_file("not toml ="));
    }

    #[test]
    fn the_shipped_station_file_passes_and_joins_the_demo_without_a_warning() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/station.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(is_station_file(&text));
        let checked = check(&path, &text).unwrap();
        assert_eq!(checked.warnings, Vec::<String>::new());
        assert!(checked.mission_path.ends_with("configs/demo.toml"));
        let text = checked.lines.join("\n");
        assert!(text.contains("vehicles [0, 1, 2]"), "{text}");
        assert!(text.contains("fleet link on 127.0.0.1:7410"), "{text}");
        assert!(text.contains("1 target(s) every 5 mission s"), "{text}");
    }

    #[test]
    fn a_bad_station_file_is_refused_with_its_reason() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("station.toml");
        let refused = |text: &str| check(&path, text).unwrap_err();
        let missing = refused("mission = \"nowhere.toml\"\n");
        assert!(missing.starts_with("mission "), "{missing}");
        assert!(missing.contains("nowhere.toml"), "{missing}");
        let demo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/demo.toml");
        std::fs::copy(demo, dir.path().join("demo.toml")).unwrap();
        let unknown = refused("mission = \"demo.toml\"\nspeed = 3\n");
        assert!(unknown.contains("speed"), "{unknown}");
        let own_id =
            refused("mission = \"demo.toml\"\nid = 1\n[fleet]\nbind = \"127.0.0.1:7410\"\n");
        assert!(own_id.contains("id 1 is a mission vehicle's"), "{own_id}");
        let no_file = refused(
            "mission = \"demo.toml\"\n[fleet]\nbind = \"127.0.0.1:7410\"\n\
             [target_feed]\npeers = [\"127.0.0.1:7500\"]\nfile = \"targets.toml\"\n",
        );
        assert!(no_file.starts_with("target_feed.file "), "{no_file}");
    }
}
