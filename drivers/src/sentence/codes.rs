//! The tables of coded fields: `$OSI` modes and safety errors, `$ACK` types, errors and statuses,
//! `$OSD` requests, battery states, each with its code on the wire.

/// Vehicle mode, field 2 of `$OSI`.
#[derive(Debug, Clone, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Mode {
    /// `N`
    Normal,
    /// `S`
    Stopped,
    /// `P`: the frontseat is in control.
    Park,
    /// `Mp` (PeRL's spelling) or `mP` (Goby's and ACFR's).
    ManualPark,
    /// `M`: manual override (backseat `$OMP`).
    ManualOverride,
    /// `A`: manual servo (backseat `$OMS`).
    Servo,
    /// `W`: running a mission.
    Mission,
    /// Text no table row names, as it came (the link raises `UnknownMode { raw }` for it).
    Unknown(String),
}

impl Mode {
    /// Every spelling the public drivers use, matched exactly (after trimming blanks): manual
    /// park is `Mp` in PeRL's code and `mP` in Goby's config and ACFR's os-conduit. The first
    /// row of a mode is how it is written.
    const CODES: [(&'static str, Mode); 8] = [
        ("N", Mode::Normal),
        ("S", Mode::Stopped),
        ("P", Mode::Park),
        ("Mp", Mode::ManualPark),
        ("mP", Mode::ManualPark),
        ("M", Mode::ManualOverride),
        ("A", Mode::Servo),
        ("W", Mode::Mission),
    ];

    /// The mode of `code` by the table; any other text is `Unknown`, carrying it raw.
    pub fn from_code(code: &str) -> Mode {
        let trimmed = code.trim();
        Self::CODES
            .iter()
            .find(|(c, _)| *c == trimmed)
            .map(|(_, m)| m.clone())
            .unwrap_or_else(|| Mode::Unknown(code.to_string()))
    }
    pub fn code(&self) -> &str {
        match self {
            Mode::Unknown(s) => s,
            known => Self::CODES
                .iter()
                .find(|(_, m)| m == known)
                .map(|(c, _)| *c)
                .unwrap_or(""),
        }
    }
}

/// Frontseat safety error, field 8 of `$OSI`.
#[derive(Debug, Clone, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum SafetyError {
    /// `N`
    None,
    /// `Sop`
    OverPitch,
    /// `Stl`
    TimeExceeded,
    /// `Sle`
    Leak,
    /// `Sfp`
    NoForwardProgress,
    /// `Sed`
    MaxDepth,
    /// `Sup`
    NoUpwardProgress,
    /// `Stf`
    TowFloat,
    /// `Srp`
    SafetyReturnPath,
    /// `Snd`
    DepthUnchanged,
    /// `Snc`
    CompassStopped,
    /// `Spw`
    MinPower,
    /// `Sti`
    StopForIridium,
    Other(String),
}

impl SafetyError {
    const CODES: [(&'static str, SafetyError); 13] = [
        ("N", SafetyError::None),
        ("Sop", SafetyError::OverPitch),
        ("Stl", SafetyError::TimeExceeded),
        ("Sle", SafetyError::Leak),
        ("Sfp", SafetyError::NoForwardProgress),
        ("Sed", SafetyError::MaxDepth),
        ("Sup", SafetyError::NoUpwardProgress),
        ("Stf", SafetyError::TowFloat),
        ("Srp", SafetyError::SafetyReturnPath),
        ("Snd", SafetyError::DepthUnchanged),
        ("Snc", SafetyError::CompassStopped),
        ("Spw", SafetyError::MinPower),
        ("Sti", SafetyError::StopForIridium),
    ];
    pub fn from_code(code: &str) -> SafetyError {
        Self::CODES
            .iter()
            .find(|(c, _)| *c == code)
            .map(|(_, e)| e.clone())
            .unwrap_or_else(|| SafetyError::Other(code.to_string()))
    }
    pub fn code(&self) -> &str {
        match self {
            SafetyError::Other(s) => s,
            known => Self::CODES
                .iter()
                .find(|(_, e)| e == known)
                .map(|(c, _)| *c)
                .unwrap_or(""),
        }
    }
    pub fn is_none(&self) -> bool {
        *self == SafetyError::None
    }
}

macro_rules! numbered_enum {
    ($(#[$m:meta])* $name:ident { $($variant:ident = $n:literal),* $(,)? }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
        pub enum $name { $($variant,)* Other(u16) }
        impl $name {
            pub fn from_code(code: u16) -> $name {
                match code { $($n => $name::$variant,)* other => $name::Other(other) }
            }
            pub fn code(self) -> u16 {
                match self { $($name::$variant => $n,)* $name::Other(n) => n }
            }
        }
    };
}

numbered_enum!(
    /// The command an `$ACK` answers (its first field).
    AckType {
        OmStop = 1, OmLoad = 2, OmStart = 3, OLogD = 4, OLogL = 5, Opos = 6, Ojw = 7, Osd = 8,
        Oms = 9, Omp = 10, Opk = 11, OrwSet = 12, Srp = 13, SensorMalfunction = 14, Odvl = 15,
        Omw = 16, OFile = 17,
    }
);

numbered_enum!(
    /// The error code of an `$ACK` (its third field); 0 is no error.
    AckError {
        None = 0, CompassStale = 14, GpsStale = 15, SounderStale = 16, BadOpos = 18, BadOjw = 19,
        BadOms = 20, BadOmp = 21, BadOpk = 22, SafetyRule = 26, MustBeRunning = 45,
    }
);

/// The command by its sentence (`$OMP`), as events and messages name it.
impl std::fmt::Display for AckType {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let name = match self {
            AckType::OmStop => "$OMSTOP",
            AckType::OmLoad => "$OMLOAD",
            AckType::OmStart => "$OMSTART",
            AckType::OLogD => "$OLOGD",
            AckType::OLogL => "$OLOGL",
            AckType::Opos => "$OPOS",
            AckType::Ojw => "$OJW",
            AckType::Osd => "$OSD",
            AckType::Oms => "$OMS",
            AckType::Omp => "$OMP",
            AckType::Opk => "$OPK",
            AckType::OrwSet => "$ORWSET",
            AckType::Srp => "$SRP",
            AckType::SensorMalfunction => "sensor malfunction report",
            AckType::Odvl => "$ODVL",
            AckType::Omw => "$OMW",
            AckType::OFile => "$OFILE",
            AckType::Other(n) => return write!(f, "command type {n}"),
        };
        f.write_str(name)
    }
}

/// What the error means, with its code (`bad $OMP values (21)`).
impl std::fmt::Display for AckError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let what = match self {
            AckError::None => "no error",
            AckError::CompassStale => "compass stale",
            AckError::GpsStale => "GPS stale",
            AckError::SounderStale => "sounder stale",
            AckError::BadOpos => "bad $OPOS values",
            AckError::BadOjw => "bad $OJW values",
            AckError::BadOms => "bad $OMS values",
            AckError::BadOmp => "bad $OMP values",
            AckError::BadOpk => "bad $OPK values",
            AckError::SafetyRule => "a safety rule forbids it",
            AckError::MustBeRunning => "a mission must be running",
            AckError::Other(_) => "error",
        };
        write!(f, "{what} ({})", self.code())
    }
}

numbered_enum!(
    /// `$ACK` status: 0 ok, 1 error.
    AckStatus { Ok = 0, Error = 1 }
);

numbered_enum!(
    /// `$OMSTART` mission type: 0 normal, 1 safety return path.
    MissionType { Normal = 0, Srp = 1 }
);

/// What one `$OSD` field asks for.
#[derive(Debug, Clone, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum DataRequest {
    /// `G`
    Gps,
    /// `C`
    Compass,
    /// `S`
    State,
    /// `P`
    Power,
    /// an empty field
    Empty,
    /// any other letter (`Y`, `D`, `T`, `I`: other sensors)
    Other(String),
}

impl DataRequest {
    pub fn from_code(code: &str) -> DataRequest {
        match code {
            "G" => DataRequest::Gps,
            "C" => DataRequest::Compass,
            "S" => DataRequest::State,
            "P" => DataRequest::Power,
            "" => DataRequest::Empty,
            other => DataRequest::Other(other.to_string()),
        }
    }
    pub fn code(&self) -> &str {
        match self {
            DataRequest::Gps => "G",
            DataRequest::Compass => "C",
            DataRequest::State => "S",
            DataRequest::Power => "P",
            DataRequest::Empty => "",
            DataRequest::Other(s) => s,
        }
    }
}

/// Battery state letter of `$OPI`.
#[derive(Debug, Clone, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum BatteryState {
    /// `C`
    Charging,
    /// `D`
    Discharging,
    /// `F`: battery **fault** (PeRL and the ACFR message definitions), not "full". The link
    /// raises `Condition::BatteryFault` while `$OPI` reports it.
    Fault,
    Other(String),
}

impl BatteryState {
    pub fn from_code(code: &str) -> BatteryState {
        match code {
            "C" => BatteryState::Charging,
            "D" => BatteryState::Discharging,
            "F" => BatteryState::Fault,
            other => BatteryState::Other(other.to_string()),
        }
    }
    pub fn code(&self) -> &str {
        match self {
            BatteryState::Charging => "C",
            BatteryState::Discharging => "D",
            BatteryState::Fault => "F",
            BatteryState::Other(s) => s,
        }
    }
}
