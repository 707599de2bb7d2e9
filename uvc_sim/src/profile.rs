//! Behaviour profiles: what the simulated UVC does where no public source says what a real one
//! does. Three points are open (see `docs/iver2-and-safety.md`): what a lapsed `$OMP`/`$OMS`
//! timeout does, what a second `$OMSTART` during a running mission does, and whether `$OSD`
//! fields are read by their letter or by their position.
//!
//! Every combination is a named profile, its name made of its three answers
//! (`park_ignore_by_name`), so a name always says what the profile does. `circum bench-check`
//! asks a real vehicle these three questions and writes the answers as a profile file
//! ([`BehaviourProfile::to_toml`]) that the simulator loads ([`BehaviourProfile::from_toml`]).

use serde::{Deserialize, Serialize};

/// What the UVC does when the timeout of the last `$OMP`/`$OMS` lapses with no new command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CommandLapse {
    /// Motor off, fins straight; the mission runs on (mode back to the mission's `N` or `P`).
    Park,
    /// Its own autopilot keeps the last heading and motor byte; the mission runs on.
    HoldCourse,
    /// The mission ends: motor off, fins straight, mode `S`.
    Stop,
}

/// What the UVC does with `$OMSTART` while a mission is already running.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RepeatedStart {
    /// Acknowledged, nothing changes: a live override stays.
    Ignore,
    /// The mission starts again: any override is dropped, the next waypoint is 0 and the
    /// remaining mission time (`$OSI` field 13) is full again.
    Restart,
}

/// How the UVC reads the fields of `$OSD`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OsdLetters {
    /// Each field's letter names what it asks for (`G`, `C`, `S`, `P`), in any order.
    ByName,
    /// Each field's position does, as Goby and PeRL lay them out (`G,C,S,P`): a non-empty
    /// field 1 asks for GPS, 2 compass, 3 state, 4 power, whatever letter it holds.
    ByPosition,
}

impl CommandLapse {
    pub const ALL: [CommandLapse; 3] = [
        CommandLapse::Park,
        CommandLapse::HoldCourse,
        CommandLapse::Stop,
    ];
    /// The word in a profile's name and file.
    pub fn word(self) -> &'static str {
        match self {
            CommandLapse::Park => "park",
            CommandLapse::HoldCourse => "hold_course",
            CommandLapse::Stop => "stop",
        }
    }
}

impl RepeatedStart {
    pub const ALL: [RepeatedStart; 2] = [RepeatedStart::Ignore, RepeatedStart::Restart];
    pub fn word(self) -> &'static str {
        match self {
            RepeatedStart::Ignore => "ignore",
            RepeatedStart::Restart => "restart",
        }
    }
}

impl OsdLetters {
    pub const ALL: [OsdLetters; 2] = [OsdLetters::ByName, OsdLetters::ByPosition];
    pub fn word(self) -> &'static str {
        match self {
            OsdLetters::ByName => "by_name",
            OsdLetters::ByPosition => "by_position",
        }
    }
}

/// One answer to each open point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BehaviourProfile {
    pub command_lapse: CommandLapse,
    pub repeated_omstart: RepeatedStart,
    pub osd_letters: OsdLetters,
}

impl Default for BehaviourProfile {
    /// `park_ignore_by_name`: what the simulator did before profiles existed.
    fn default() -> Self {
        BehaviourProfile {
            command_lapse: CommandLapse::Park,
            repeated_omstart: RepeatedStart::Ignore,
            osd_letters: OsdLetters::ByName,
        }
    }
}

/// Why a profile name or file is unusable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProfileError {
    #[error("no behaviour profile is named {name:?}; the {count} profiles are: {known}")]
    UnknownName {
        name: String,
        count: usize,
        known: String,
    },
    #[error("behaviour profile file: {0}")]
    Toml(String),
    #[error(
        "behaviour profile file says name = {stated:?} but its answers are the profile {actual:?}"
    )]
    NameMismatch { stated: String, actual: String },
}

/// A profile file: the three answers, and the name they make (checked when given).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ProfileFile {
    name: Option<String>,
    command_lapse: CommandLapse,
    repeated_omstart: RepeatedStart,
    osd_letters: OsdLetters,
}

impl BehaviourProfile {
    /// `<lapse>_<repeated start>_<osd letters>`, e.g. `hold_course_restart_by_position`.
    pub fn name(&self) -> String {
        format!(
            "{}_{}_{}",
            self.command_lapse.word(),
            self.repeated_omstart.word(),
            self.osd_letters.word()
        )
    }

    /// Every profile (12), in a fixed order.
    pub fn all() -> Vec<BehaviourProfile> {
        let mut out = Vec::new();
        for command_lapse in CommandLapse::ALL {
            for repeated_omstart in RepeatedStart::ALL {
                for osd_letters in OsdLetters::ALL {
                    out.push(BehaviourProfile {
                        command_lapse,
                        repeated_omstart,
                        osd_letters,
                    });
                }
            }
        }
        out
    }

    /// The profile of this name.
    pub fn named(name: &str) -> Result<BehaviourProfile, ProfileError> {
        let all = Self::all();
        all.iter()
            .find(|p| p.name() == name)
            .copied()
            .ok_or_else(|| ProfileError::UnknownName {
                name: name.to_string(),
                count: all.len(),
                known: all.iter().map(|p| p.name()).collect::<Vec<_>>().join(", "),
            })
    }

    /// A command-line value: a profile file when it ends in `.toml` or holds a `/`, else a name.
    pub fn from_name_or_file(value: &str) -> Result<BehaviourProfile, ProfileError> {
        if value.ends_with(".toml") || value.contains('/') {
            let text = std::fs::read_to_string(value)
                .map_err(|e| ProfileError::Toml(format!("cannot read {value}: {e}")))?;
            Self::from_toml(&text)
        } else {
            Self::named(value)
        }
    }

    /// A profile file's text (as [`BehaviourProfile::to_toml`] writes it).
    pub fn from_toml(text: &str) -> Result<BehaviourProfile, ProfileError> {
        let file: ProfileFile =
            toml::from_str(text).map_err(|e| ProfileError::Toml(e.to_string()))?;
        let profile = BehaviourProfile {
            command_lapse: file.command_lapse,
            repeated_omstart: file.repeated_omstart,
            osd_letters: file.osd_letters,
        };
        match file.name {
            Some(stated) if stated != profile.name() => Err(ProfileError::NameMismatch {
                stated,
                actual: profile.name(),
            }),
            _ => Ok(profile),
        }
    }

    /// The profile as a file the simulator loads (`[uvc] profile_file = "..."`), after a
    /// comment header (`#` lines) the caller gives.
    pub fn to_toml(&self, header: &str) -> String {
        let mut text = String::new();
        for line in header.lines() {
            text.push_str("# ");
            text.push_str(line);
            text.push('\n');
        }
        text.push_str(&format!(
            "name = \"{}\"\ncommand_lapse = \"{}\"\nrepeated_omstart = \"{}\"\nosd_letters = \"{}\"\n",
            self.name(),
            self.command_lapse.word(),
            self.repeated_omstart.word(),
            self.osd_letters.word()
        ));
        text
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_profile_has_its_own_name_and_reads_back() {
        let all = BehaviourProfile::all();
        assert_eq!(all.len(), 12);
        let names: std::collections::HashSet<String> = all.iter().map(|p| p.name()).collect();
        assert_eq!(names.len(), 12);
        for p in all {
            assert_eq!(BehaviourProfile::named(&p.name()), Ok(p));
            let text = p.to_toml("written by a test\nsecond line");
            assert!(
                text.starts_with("# written by a test\n# second line\n"),
                "{text}"
            );
            assert_eq!(BehaviourProfile::from_toml(&text), Ok(p));
        }
    }

    #[test]
    fn a_wrong_name_or_a_contradicting_file_is_refused() {
        let err = BehaviourProfile::named("park_ignore").unwrap_err();
        let text = err.to_string();
        assert!(text.contains("\"park_ignore\""), "{text}");
        assert!(text.contains("12 profiles"), "{text}");
        assert!(text.contains("hold_course_restart_by_position"), "{text}");
        let file = "name = \"park_ignore_by_name\"\ncommand_lapse = \"stop\"\nrepeated_omstart = \"ignore\"\nosd_letters = \"by_name\"\n";
        assert_eq!(
            BehaviourProfile::from_toml(file),
            Err(ProfileError::NameMismatch {
                stated: "park_ignore_by_name".into(),
                actual: "stop_ignore_by_name".into()
            })
        );
        let unnamed = "command_lapse = \"stop\"\nrepeated_omstart = \"restart\"\nosd_letters = \"by_position\"\n";
        assert_eq!(
            BehaviourProfile::from_toml(unnamed).unwrap().name(),
            "stop_restart_by_position"
        );
        assert!(BehaviourProfile::from_toml("command_lapse = \"drift\"").is_err());
    }
}
