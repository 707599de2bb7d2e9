//! Names of the drivers' and the mission's states as the log records carry them. They are the
//! variant names (what the records held when they were `Debug` strings), written out so a
//! renamed or reformatted variant cannot change a log silently.

use drivers::frontseat::LinkState;
use drivers::sentence::{Mode, SafetyError};

/// The frontseat link's state, as `/link/state` records it.
pub fn link_state_name(s: &LinkState) -> &'static str {
    match s {
        LinkState::Connecting => "Connecting",
        LinkState::Listening => "Listening",
        LinkState::Commanding => "Commanding",
        LinkState::FrontseatInControl => "FrontseatInControl",
        LinkState::Error => "Error",
    }
}

/// The frontseat's `$OSI` mode, for the safety report; an unknown code as `Unknown("code")`.
pub fn mode_name(m: &Mode) -> String {
    let known = match m {
        Mode::Normal => "Normal",
        Mode::Stopped => "Stopped",
        Mode::Park => "Park",
        Mode::ManualPark => "ManualPark",
        Mode::ManualOverride => "ManualOverride",
        Mode::Servo => "Servo",
        Mode::Mission => "Mission",
        Mode::Unknown(code) => return format!("Unknown({code:?})"),
    };
    known.to_string()
}

/// The frontseat's `$OSI` safety error, for the safety report; an unknown code as
/// `Other("code")`.
pub fn safety_error_name(e: &SafetyError) -> String {
    let known = match e {
        SafetyError::None => "None",
        SafetyError::OverPitch => "OverPitch",
        SafetyError::TimeExceeded => "TimeExceeded",
        SafetyError::Leak => "Leak",
        SafetyError::NoForwardProgress => "NoForwardProgress",
        SafetyError::MaxDepth => "MaxDepth",
        SafetyError::NoUpwardProgress => "NoUpwardProgress",
        SafetyError::TowFloat => "TowFloat",
        SafetyError::SafetyReturnPath => "SafetyReturnPath",
        SafetyError::DepthUnchanged => "DepthUnchanged",
        SafetyError::CompassStopped => "CompassStopped",
        SafetyError::MinPower => "MinPower",
        SafetyError::StopForIridium => "StopForIridium",
        SafetyError::Other(code) => return format!("Other({code:?})"),
    };
    known.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The names are what the records held as `Debug` strings, so old logs still compare.
    #[test]
    fn names_are_the_debug_strings_they_replace() {
        let states = [
            LinkState::Connecting,
            LinkState::Listening,
            LinkState::Commanding,
            LinkState::FrontseatInControl,
            LinkState::Error,
        ];
        for s in &states {
            assert_eq!(link_state_name(s), format!("{s:?}"));
        }
        for code in ["N", "S", "P", "Mp", "mP", "M", "A", "W", "Q"] {
            let m = Mode::from_code(code);
            assert_eq!(mode_name(&m), format!("{m:?}"));
        }
        for code in [
            "N", "Sop", "Stl", "Sle", "Sfp", "Sed", "Sup", "Stf", "Srp", "Snd", "Snc", "Spw",
            "Sti", "Sxx",
        ] {
            let e = SafetyError::from_code(code);
            assert_eq!(safety_error_name(&e), format!("{e:?}"));
        }
    }
}
