//! Typed parse and format of the Iver2 Remote Helm sentences (sans-IO): `$BODY*hh` lines.
//!
//! `Sentence::parse` verifies the checksum and parses the known sentences into typed structs;
//! any other checksum-valid sentence is kept as [`RawSentence`]. `Sentence::to_line` writes
//! `$BODY*HH\r\n` with an uppercase checksum. Numbers are written with a fixed precision per
//! field (the one the UVC itself uses, documented on each field), so `parse(to_line(s)) == s`
//! for values on that grid.

use std::fmt::Write as _;

/// Metres per second in one knot: `$OSI`, `$OMS` and `$GPRMC` speeds are in knots.
pub const MPS_PER_KNOT: f64 = 1852.0 / 3600.0;

/// Longest line (without `\r\n`) the parser accepts; the framing codec has its own limit.
pub const MAX_LINE_LEN: usize = 1024;

/// What went wrong with one line. Each variant carries the text or numbers that explain it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SentenceError {
    /// Bytes that are not part of any sentence (no leading `$`, or not printable ASCII).
    #[error("garbage: {len} bytes that are not a sentence: {text:?}")]
    Garbage { len: usize, text: String },
    /// A line cut off by the start of the next one (`$`) or by the end of the stream.
    #[error("partial line ({len} bytes) cut off before its end: {text:?}")]
    Partial { len: usize, text: String },
    /// A line longer than the configured limit; it is skipped up to its end.
    #[error("overlong line: more than {max} bytes (saw {len} so far)")]
    Overlong { len: usize, max: usize },
    #[error("missing checksum ('*hh') in {text:?}")]
    MissingChecksum { text: String },
    #[error("malformed checksum {text:?} (expected two hex digits)")]
    MalformedChecksum { text: String },
    #[error("bad checksum: computed {expected:02X}, line says {actual:02X}")]
    BadChecksum { expected: u8, actual: u8 },
    #[error("wrong field count for ${sentence}: got {actual}, expected {}", expected_text(*.min, *.max))]
    FieldCount {
        sentence: &'static str,
        actual: usize,
        min: usize,
        max: Option<usize>,
    },
    #[error("bad number in ${sentence} field {field}: {text:?}")]
    BadNumber {
        sentence: &'static str,
        field: &'static str,
        text: String,
    },
    /// A field that is not a number but still has a fixed form (hex bytes, flags, `P<s>`).
    #[error("bad field in ${sentence} field {field}: {text:?}")]
    BadField {
        sentence: &'static str,
        field: &'static str,
        text: String,
    },
}

fn expected_text(min: usize, max: Option<usize>) -> String {
    match max {
        Some(max) if max == min => format!("{min}"),
        Some(max) => format!("{min} to {max}"),
        None => format!("at least {min}"),
    }
}

/// The class of a [`SentenceError`], for counting.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ErrorClass {
    Garbage,
    Partial,
    Overlong,
    MissingChecksum,
    MalformedChecksum,
    BadChecksum,
    FieldCount,
    BadNumber,
    BadField,
}

impl ErrorClass {
    pub const ALL: [ErrorClass; 9] = [
        ErrorClass::Garbage,
        ErrorClass::Partial,
        ErrorClass::Overlong,
        ErrorClass::MissingChecksum,
        ErrorClass::MalformedChecksum,
        ErrorClass::BadChecksum,
        ErrorClass::FieldCount,
        ErrorClass::BadNumber,
        ErrorClass::BadField,
    ];

    /// The class's name in logs and counters (snake case).
    pub fn as_str(&self) -> &'static str {
        match self {
            ErrorClass::Garbage => "garbage",
            ErrorClass::Partial => "partial",
            ErrorClass::Overlong => "overlong",
            ErrorClass::MissingChecksum => "missing_checksum",
            ErrorClass::MalformedChecksum => "malformed_checksum",
            ErrorClass::BadChecksum => "bad_checksum",
            ErrorClass::FieldCount => "field_count",
            ErrorClass::BadNumber => "bad_number",
            ErrorClass::BadField => "bad_field",
        }
    }
}

impl SentenceError {
    pub fn class(&self) -> ErrorClass {
        match self {
            SentenceError::Garbage { .. } => ErrorClass::Garbage,
            SentenceError::Partial { .. } => ErrorClass::Partial,
            SentenceError::Overlong { .. } => ErrorClass::Overlong,
            SentenceError::MissingChecksum { .. } => ErrorClass::MissingChecksum,
            SentenceError::MalformedChecksum { .. } => ErrorClass::MalformedChecksum,
            SentenceError::BadChecksum { .. } => ErrorClass::BadChecksum,
            SentenceError::FieldCount { .. } => ErrorClass::FieldCount,
            SentenceError::BadNumber { .. } => ErrorClass::BadNumber,
            SentenceError::BadField { .. } => ErrorClass::BadField,
        }
    }
}

/// XOR of every byte of `body` (the text strictly between `$` and `*`).
pub fn checksum(body: &str) -> u8 {
    body.bytes().fold(0, |acc, b| acc ^ b)
}

/// `$body*HH\r\n`.
pub fn frame(body: &str) -> String {
    format!("${body}*{:02X}\r\n", checksum(body))
}

/// Checks framing and checksum of one line (with or without `\r\n`) and returns its body.
pub fn verify(line: &str) -> Result<&str, SentenceError> {
    let line = line.trim_end_matches(['\r', '\n']);
    if line.len() > MAX_LINE_LEN {
        return Err(SentenceError::Overlong {
            len: line.len(),
            max: MAX_LINE_LEN,
        });
    }
    let Some(rest) = line.strip_prefix('$') else {
        return Err(SentenceError::Garbage {
            len: line.len(),
            text: line.to_string(),
        });
    };
    if rest
        .bytes()
        .any(|b| !(0x20..0x7f).contains(&b) || b == b'$')
    {
        return Err(SentenceError::Garbage {
            len: line.len(),
            text: line.escape_default().to_string(),
        });
    }
    let Some((body, sum)) = rest.rsplit_once('*') else {
        return Err(SentenceError::MissingChecksum {
            text: line.to_string(),
        });
    };
    let actual = parse_hex_byte(sum).ok_or_else(|| SentenceError::MalformedChecksum {
        text: sum.to_string(),
    })?;
    let expected = checksum(body);
    if expected != actual {
        return Err(SentenceError::BadChecksum { expected, actual });
    }
    Ok(body)
}

fn parse_hex_byte(text: &str) -> Option<u8> {
    if text.len() != 2 || !text.bytes().all(|b| b.is_ascii_hexdigit()) {
        return None;
    }
    u8::from_str_radix(text, 16).ok()
}

// ---------------------------------------------------------------------------------------------
// Enumerated fields

/// Vehicle mode, field 2 of `$OSI`.
#[derive(Debug, Clone, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Mode {
    /// `N`
    Normal,
    /// `S`
    Stopped,
    /// `P`: the frontseat is in control.
    Park,
    /// `Mp`
    ManualPark,
    /// `M`: manual override (backseat `$OMP`).
    ManualOverride,
    /// `A`: manual servo (backseat `$OMS`).
    Servo,
    /// `W`: running a mission.
    Mission,
    Other(String),
}

impl Mode {
    pub fn from_code(code: &str) -> Mode {
        match code {
            "N" => Mode::Normal,
            "S" => Mode::Stopped,
            "P" => Mode::Park,
            "Mp" => Mode::ManualPark,
            "M" => Mode::ManualOverride,
            "A" => Mode::Servo,
            "W" => Mode::Mission,
            other => Mode::Other(other.to_string()),
        }
    }
    pub fn code(&self) -> &str {
        match self {
            Mode::Normal => "N",
            Mode::Stopped => "S",
            Mode::Park => "P",
            Mode::ManualPark => "Mp",
            Mode::ManualOverride => "M",
            Mode::Servo => "A",
            Mode::Mission => "W",
            Mode::Other(s) => s,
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
    /// `F`
    Full,
    Other(String),
}

impl BatteryState {
    pub fn from_code(code: &str) -> BatteryState {
        match code {
            "C" => BatteryState::Charging,
            "D" => BatteryState::Discharging,
            "F" => BatteryState::Full,
            other => BatteryState::Other(other.to_string()),
        }
    }
    pub fn code(&self) -> &str {
        match self {
            BatteryState::Charging => "C",
            BatteryState::Discharging => "D",
            BatteryState::Full => "F",
            BatteryState::Other(s) => s,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Sentences

/// `$OSD,...`: request data; each field one letter or empty.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Osd {
    pub requests: Vec<DataRequest>,
}

impl Osd {
    /// `$OSD,C,G,Y,S,D`: compass, GPS, state and other sensors, as the protocol page's example.
    pub fn standard() -> Osd {
        Osd {
            requests: ["C", "G", "Y", "S", "D"]
                .iter()
                .map(|c| DataRequest::from_code(c))
                .collect(),
        }
    }
}

/// The five actuator bytes (0..255, 0x80 neutral) as `$OMP` and `$OSI` carry them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub struct Actuators {
    pub yaw_top: u8,
    pub yaw_bottom: u8,
    pub pitch_left: u8,
    pub pitch_right: u8,
    pub motor: u8,
}

impl Actuators {
    /// The byte of a centred fin or a stopped motor.
    pub const NEUTRAL_BYTE: u8 = 0x80;
    pub const NEUTRAL: Actuators = Actuators {
        yaw_top: Self::NEUTRAL_BYTE,
        yaw_bottom: Self::NEUTRAL_BYTE,
        pitch_left: Self::NEUTRAL_BYTE,
        pitch_right: Self::NEUTRAL_BYTE,
        motor: Self::NEUTRAL_BYTE,
    };
    fn to_hex(self) -> String {
        format!(
            "{:02X}{:02X}{:02X}{:02X}{:02X}",
            self.yaw_top, self.yaw_bottom, self.pitch_left, self.pitch_right, self.motor
        )
    }
    fn from_hex(
        sentence: &'static str,
        field: &'static str,
        text: &str,
    ) -> Result<Self, SentenceError> {
        let bad = || SentenceError::BadField {
            sentence,
            field,
            text: text.to_string(),
        };
        if text.len() != 10 || !text.bytes().all(|b| b.is_ascii_hexdigit()) {
            return Err(bad());
        }
        let byte = |i: usize| u8::from_str_radix(&text[2 * i..2 * i + 2], 16).map_err(|_| bad());
        Ok(Actuators {
            yaw_top: byte(0)?,
            yaw_bottom: byte(1)?,
            pitch_left: byte(2)?,
            pitch_right: byte(3)?,
            motor: byte(4)?,
        })
    }
}

/// `$OSI`: vehicle state. Fields 1-11 typed (11 optional), the rest kept raw.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Osi {
    /// Field 1: fins and motor as five hex bytes.
    pub actuators: Actuators,
    pub mode: Mode,
    /// 0-based (unconfirmed).
    pub next_waypoint: i32,
    /// Written with 7 decimals.
    pub lat_deg: f64,
    /// Written with 7 decimals.
    pub lon_deg: f64,
    /// Written with 2 decimals.
    pub speed_kn: f64,
    /// Metres (unconfirmed); 1 decimal.
    pub distance_to_next_m: f64,
    pub error: SafetyError,
    /// 1 decimal.
    pub altimeter_ft: f64,
    /// Field 10, written `P<s>`; 1 decimal.
    pub park_time_s: f64,
    /// Field 11 (absent on 10-field lines); 2 decimals.
    pub declination_deg: Option<f64>,
    /// Fields 12 and on (mission name, remaining time, firmware-specific), as text.
    pub extra: Vec<String>,
}

/// `$C<hdg>P<pitch>R<roll>T<temp>D<depth>`: compass; degrees, deg C, feet.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Compass {
    /// Magnetic heading, 1 decimal.
    pub heading_deg: f64,
    /// 2 decimals.
    pub pitch_deg: f64,
    /// 2 decimals.
    pub roll_deg: f64,
    /// 1 decimal.
    pub temp_c: f64,
    /// 1 decimal.
    pub depth_ft: f64,
}

/// `$OPI`: power. Eight typed fields, any more kept raw.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Opi {
    /// 1 decimal.
    pub battery_percent: f64,
    /// 1 decimal.
    pub energy_wh: f64,
    /// 1 decimal.
    pub power_w: f64,
    /// 2 decimals.
    pub voltage_v: f64,
    /// Positive while charging; 2 decimals.
    pub current_a: f64,
    /// Minutes to full or empty; 0 decimals.
    pub minutes: f64,
    pub state: BatteryState,
    pub leak: bool,
    pub extra: Vec<String>,
}

/// `$ACK,type,status,err[,...]`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Ack {
    pub command: AckType,
    pub status: AckStatus,
    pub error: AckError,
    pub extra: Vec<String>,
}

impl Ack {
    pub fn is_ok(&self) -> bool {
        self.status == AckStatus::Ok
    }
}

/// `$OMS,hdg,depth,maxpitch,speed,timeout`: manual servo (the UVC's autopilot holds these).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Oms {
    /// [0, 360), 1 decimal.
    pub heading_deg: f64,
    /// 1 decimal.
    pub depth_ft: f64,
    /// 1 decimal.
    pub max_pitch_deg: f64,
    /// 2 decimals.
    pub speed_kn: f64,
    pub timeout_s: u32,
}

/// `$OMP,YTYBPLPRMO,00,timeout`: manual primitive (raw fins and motor).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub struct Omp {
    pub yaw_top: u8,
    pub yaw_bottom: u8,
    pub pitch_left: u8,
    pub pitch_right: u8,
    pub motor: u8,
    /// 0..120 s.
    pub timeout_s: u32,
}

impl Omp {
    pub fn actuators(&self) -> Actuators {
        Actuators {
            yaw_top: self.yaw_top,
            yaw_bottom: self.yaw_bottom,
            pitch_left: self.pitch_left,
            pitch_right: self.pitch_right,
            motor: self.motor,
        }
    }
    pub fn from_actuators(a: Actuators, timeout_s: u32) -> Omp {
        Omp {
            yaw_top: a.yaw_top,
            yaw_bottom: a.yaw_bottom,
            pitch_left: a.pitch_left,
            pitch_right: a.pitch_right,
            motor: a.motor,
            timeout_s,
        }
    }
}

/// `$OJW,wp`: jump to waypoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Ojw {
    pub waypoint: u32,
}

/// `$OMSTART,ignGPS,ignSounder,ignPressureCal,type,mission[,srp]`.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct OmStart {
    pub ignore_gps: bool,
    pub ignore_sounder: bool,
    pub ignore_pressure_cal: bool,
    pub mission_type: MissionType,
    pub mission: String,
    pub srp: Option<String>,
}

/// `$OMSTOP,0`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct OmStop {
    pub code: u32,
}

/// `$OPOS,lat,lon,speedkn,cond,temp`: a position update from the backseat.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Opos {
    /// 7 decimals.
    pub lat_deg: f64,
    /// 7 decimals.
    pub lon_deg: f64,
    /// 2 decimals.
    pub speed_kn: f64,
    /// 2 decimals.
    pub conductivity: f64,
    /// 2 decimals.
    pub temp_c: f64,
}

/// UTC time of day `hhmmss.ss` of an NMEA sentence.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NmeaTime {
    pub hour: u8,
    pub minute: u8,
    /// 2 decimals.
    pub second: f64,
}

impl NmeaTime {
    pub fn seconds_of_day(&self) -> f64 {
        f64::from(self.hour) * 3600.0 + f64::from(self.minute) * 60.0 + self.second
    }
}

/// Date `ddmmyy` of an NMEA sentence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct NmeaDate {
    pub day: u8,
    pub month: u8,
    /// Two digits, as sent.
    pub year: u8,
}

/// `$GPRMC` (standard NMEA 0183 recommended minimum). Empty fields are `None`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Gprmc {
    pub time: Option<NmeaTime>,
    /// Status `A` (valid) or anything else (`V`: warning).
    pub valid: bool,
    /// Decimal degrees, north positive; written `ddmm.mmmmm`.
    pub lat_deg: Option<f64>,
    /// Decimal degrees, east positive; written `dddmm.mmmmm`.
    pub lon_deg: Option<f64>,
    /// 2 decimals.
    pub speed_kn: Option<f64>,
    /// True course; 1 decimal.
    pub course_deg: Option<f64>,
    pub date: Option<NmeaDate>,
    /// East positive; 1 decimal.
    pub magnetic_variation_deg: Option<f64>,
    /// Fields after the twelfth (NMEA 2.3 mode indicator and later), raw.
    pub extra: Vec<String>,
}

/// Any other checksum-valid sentence: its body split at commas.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct RawSentence {
    /// The text between `$` and `*`.
    pub body: String,
}

impl RawSentence {
    /// The address (talker + type) before the first comma.
    pub fn address(&self) -> &str {
        self.body.split(',').next().unwrap_or("")
    }
    pub fn fields(&self) -> impl Iterator<Item = &str> {
        self.body.split(',').skip(1)
    }
}

/// One Remote Helm sentence.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Sentence {
    Osd(Osd),
    Osi(Osi),
    /// `$C...`
    Compass(Compass),
    Opi(Opi),
    Ack(Ack),
    Oms(Oms),
    Omp(Omp),
    Ojw(Ojw),
    OmStart(OmStart),
    OmStop(OmStop),
    Opos(Opos),
    Gprmc(Gprmc),
    Raw(RawSentence),
}

// ---------------------------------------------------------------------------------------------
// Field helpers

struct Fields<'a> {
    sentence: &'static str,
    fields: Vec<&'a str>,
}

impl<'a> Fields<'a> {
    fn new(
        sentence: &'static str,
        rest: &'a str,
        min: usize,
        max: Option<usize>,
    ) -> Result<Self, SentenceError> {
        let fields: Vec<&str> = rest.split(',').collect();
        let n = fields.len();
        if n < min || max.is_some_and(|max| n > max) {
            return Err(SentenceError::FieldCount {
                sentence,
                actual: n,
                min,
                max,
            });
        }
        Ok(Fields { sentence, fields })
    }
    fn text(&self, i: usize) -> &'a str {
        self.fields.get(i).copied().unwrap_or("")
    }
    fn f64(&self, i: usize, field: &'static str) -> Result<f64, SentenceError> {
        parse_f64(self.sentence, field, self.text(i))
    }
    fn opt_f64(&self, i: usize, field: &'static str) -> Result<Option<f64>, SentenceError> {
        match self.text(i) {
            "" => Ok(None),
            t => parse_f64(self.sentence, field, t).map(Some),
        }
    }
    fn int<T: std::str::FromStr>(&self, i: usize, field: &'static str) -> Result<T, SentenceError> {
        let text = self.text(i);
        text.parse().map_err(|_| SentenceError::BadNumber {
            sentence: self.sentence,
            field,
            text: text.to_string(),
        })
    }
    fn flag(&self, i: usize, field: &'static str) -> Result<bool, SentenceError> {
        match self.text(i) {
            "0" => Ok(false),
            "1" => Ok(true),
            t => Err(SentenceError::BadField {
                sentence: self.sentence,
                field,
                text: t.to_string(),
            }),
        }
    }
    fn rest(&self, from: usize) -> Vec<String> {
        self.fields
            .iter()
            .skip(from)
            .map(|s| s.to_string())
            .collect()
    }
}

fn parse_f64(
    sentence: &'static str,
    field: &'static str,
    text: &str,
) -> Result<f64, SentenceError> {
    // Only plain decimal numbers: Rust's parser also takes "inf" and "NaN", which no UVC sends.
    let plain = !text.is_empty()
        && text
            .bytes()
            .all(|b| b.is_ascii_digit() || b == b'.' || b == b'-' || b == b'+');
    match text.parse::<f64>() {
        Ok(x) if plain && x.is_finite() => Ok(x),
        _ => Err(SentenceError::BadNumber {
            sentence,
            field,
            text: text.to_string(),
        }),
    }
}

/// Appends `,field` for each field (the raw extras a sentence carries through).
fn push_fields(b: &mut String, fields: &[String]) {
    for f in fields {
        b.push(',');
        b.push_str(f);
    }
}

fn fixed(x: f64, decimals: usize) -> String {
    let s = format!("{x:.decimals$}");
    // "-0.0" would not survive a compare of texts; write zero without a sign.
    if s.starts_with('-') && s[1..].bytes().all(|b| b == b'0' || b == b'.') {
        s[1..].to_string()
    } else {
        s
    }
}

fn has_nonzero_digit(text: &str) -> bool {
    text.bytes().any(|b| (b'1'..=b'9').contains(&b))
}

fn fixed_opt(x: Option<f64>, decimals: usize) -> String {
    x.map(|x| fixed(x, decimals)).unwrap_or_default()
}

// ---------------------------------------------------------------------------------------------
// Parse

impl Sentence {
    /// Parses one line (`$BODY*hh`, trailing `\r\n` optional): checksum first, then fields.
    pub fn parse(line: &str) -> Result<Sentence, SentenceError> {
        let body = verify(line)?;
        Self::parse_body(body)
    }

    /// Parses a line given as bytes (non-ASCII bytes are garbage).
    pub fn parse_bytes(line: &[u8]) -> Result<Sentence, SentenceError> {
        match std::str::from_utf8(line) {
            Ok(text) => Self::parse(text),
            Err(_) => Err(SentenceError::Garbage {
                len: line.len(),
                text: String::from_utf8_lossy(line).escape_default().to_string(),
            }),
        }
    }

    /// Parses a body already checked (the text between `$` and `*`).
    pub fn parse_body(body: &str) -> Result<Sentence, SentenceError> {
        let (address, rest) = body.split_once(',').unwrap_or((body, ""));
        let has_fields = body.contains(',');
        let s = match address {
            "OSD" => Sentence::Osd(Osd {
                requests: if has_fields {
                    rest.split(',').map(DataRequest::from_code).collect()
                } else {
                    Vec::new()
                },
            }),
            "OSI" => Sentence::Osi(parse_osi(rest)?),
            "OPI" => Sentence::Opi(parse_opi(rest)?),
            "ACK" => Sentence::Ack(parse_ack(rest)?),
            "OMS" => Sentence::Oms(parse_oms(rest)?),
            "OMP" => Sentence::Omp(parse_omp(rest)?),
            "OJW" => {
                let f = Fields::new("OJW", rest, 1, Some(1))?;
                Sentence::Ojw(Ojw {
                    waypoint: f.int(0, "waypoint")?,
                })
            }
            "OMSTART" => Sentence::OmStart(parse_omstart(rest)?),
            "OMSTOP" => {
                let f = Fields::new("OMSTOP", rest, 1, Some(1))?;
                Sentence::OmStop(OmStop {
                    code: f.int(0, "code")?,
                })
            }
            "OPOS" => Sentence::Opos(parse_opos(rest)?),
            "GPRMC" => Sentence::Gprmc(parse_gprmc(rest)?),
            _ if is_compass(body) => Sentence::Compass(parse_compass(&body[1..])?),
            _ => Sentence::Raw(RawSentence {
                body: body.to_string(),
            }),
        };
        Ok(s)
    }
}

/// `$C` followed by a number (not some other talker whose address starts with C).
fn is_compass(body: &str) -> bool {
    let b = body.as_bytes();
    b.first() == Some(&b'C')
        && b.get(1)
            .is_some_and(|c| c.is_ascii_digit() || *c == b'-' || *c == b'.' || *c == b'+')
        && !body.contains(',')
}

fn parse_compass(text: &str) -> Result<Compass, SentenceError> {
    // text is "<hdg>P<pitch>R<roll>T<temp>D<depth>"
    let mut values = [0.0; 5];
    let names = ["heading", "pitch", "roll", "temp", "depth"];
    let mut rest = text;
    for (i, next) in ["P", "R", "T", "D", ""].iter().enumerate() {
        let (value, after) = if next.is_empty() {
            (rest, "")
        } else {
            match rest.split_once(next) {
                Some(pair) => pair,
                None => {
                    return Err(SentenceError::FieldCount {
                        sentence: "C",
                        actual: i + 1,
                        min: 5,
                        max: Some(5),
                    })
                }
            }
        };
        values[i] = parse_f64("C", names[i], value)?;
        rest = after;
    }
    Ok(Compass {
        heading_deg: values[0],
        pitch_deg: values[1],
        roll_deg: values[2],
        temp_c: values[3],
        depth_ft: values[4],
    })
}

fn parse_osi(rest: &str) -> Result<Osi, SentenceError> {
    let f = Fields::new("OSI", rest, 10, None)?;
    let park = f.text(9);
    let park_time_s = match park.strip_prefix('P') {
        Some(num) => parse_f64("OSI", "park_time", num)?,
        None => {
            return Err(SentenceError::BadField {
                sentence: "OSI",
                field: "park_time",
                text: park.to_string(),
            })
        }
    };
    Ok(Osi {
        actuators: Actuators::from_hex("OSI", "actuators", f.text(0))?,
        mode: Mode::from_code(f.text(1)),
        next_waypoint: f.int(2, "next_waypoint")?,
        lat_deg: f.f64(3, "lat")?,
        lon_deg: f.f64(4, "lon")?,
        speed_kn: f.f64(5, "speed")?,
        distance_to_next_m: f.f64(6, "distance_to_next")?,
        error: SafetyError::from_code(f.text(7)),
        altimeter_ft: f.f64(8, "altimeter")?,
        park_time_s,
        declination_deg: if f.fields.len() > 10 {
            f.opt_f64(10, "declination")?
        } else {
            None
        },
        extra: f.rest(11),
    })
}

fn parse_opi(rest: &str) -> Result<Opi, SentenceError> {
    let f = Fields::new("OPI", rest, 8, None)?;
    Ok(Opi {
        battery_percent: f.f64(0, "battery_percent")?,
        energy_wh: f.f64(1, "energy_wh")?,
        power_w: f.f64(2, "power_w")?,
        voltage_v: f.f64(3, "voltage_v")?,
        current_a: f.f64(4, "current_a")?,
        minutes: f.f64(5, "minutes")?,
        state: BatteryState::from_code(f.text(6)),
        leak: f.flag(7, "leak")?,
        extra: f.rest(8),
    })
}

fn parse_ack(rest: &str) -> Result<Ack, SentenceError> {
    let f = Fields::new("ACK", rest, 3, None)?;
    Ok(Ack {
        command: AckType::from_code(f.int(0, "type")?),
        status: AckStatus::from_code(f.int(1, "status")?),
        error: AckError::from_code(f.int(2, "error")?),
        extra: f.rest(3),
    })
}

fn parse_oms(rest: &str) -> Result<Oms, SentenceError> {
    let f = Fields::new("OMS", rest, 5, Some(5))?;
    Ok(Oms {
        heading_deg: f.f64(0, "heading")?,
        depth_ft: f.f64(1, "depth")?,
        max_pitch_deg: f.f64(2, "max_pitch")?,
        speed_kn: f.f64(3, "speed")?,
        timeout_s: f.int(4, "timeout")?,
    })
}

fn parse_omp(rest: &str) -> Result<Omp, SentenceError> {
    let f = Fields::new("OMP", rest, 3, Some(3))?;
    let a = Actuators::from_hex("OMP", "actuators", f.text(0))?;
    if f.text(1) != "00" {
        return Err(SentenceError::BadField {
            sentence: "OMP",
            field: "reserved",
            text: f.text(1).to_string(),
        });
    }
    Ok(Omp::from_actuators(a, f.int(2, "timeout")?))
}

fn parse_omstart(rest: &str) -> Result<OmStart, SentenceError> {
    let f = Fields::new("OMSTART", rest, 5, Some(6))?;
    Ok(OmStart {
        ignore_gps: f.flag(0, "ignore_gps")?,
        ignore_sounder: f.flag(1, "ignore_sounder")?,
        ignore_pressure_cal: f.flag(2, "ignore_pressure_cal")?,
        mission_type: MissionType::from_code(f.int(3, "type")?),
        mission: f.text(4).to_string(),
        srp: (f.fields.len() > 5).then(|| f.text(5).to_string()),
    })
}

fn parse_opos(rest: &str) -> Result<Opos, SentenceError> {
    let f = Fields::new("OPOS", rest, 5, Some(5))?;
    Ok(Opos {
        lat_deg: f.f64(0, "lat")?,
        lon_deg: f.f64(1, "lon")?,
        speed_kn: f.f64(2, "speed")?,
        conductivity: f.f64(3, "conductivity")?,
        temp_c: f.f64(4, "temp")?,
    })
}

fn parse_gprmc(rest: &str) -> Result<Gprmc, SentenceError> {
    let f = Fields::new("GPRMC", rest, 11, None)?;
    let time = match f.text(0) {
        "" => None,
        t => Some(parse_nmea_time(t)?),
    };
    let lat_deg = nmea_angle(&f, 2, 3, "lat", 2, ('N', 'S'))?;
    let lon_deg = nmea_angle(&f, 4, 5, "lon", 3, ('E', 'W'))?;
    let date = match f.text(8) {
        "" => None,
        t => Some(parse_nmea_date(t)?),
    };
    let magnetic_variation_deg = match (f.opt_f64(9, "magnetic_variation")?, f.text(10)) {
        (None, _) => None,
        (Some(v), "E") => Some(v),
        (Some(v), "W") => Some(-v),
        (Some(_), t) => {
            return Err(SentenceError::BadField {
                sentence: "GPRMC",
                field: "magnetic_variation_direction",
                text: t.to_string(),
            })
        }
    };
    Ok(Gprmc {
        time,
        valid: f.text(1) == "A",
        lat_deg,
        lon_deg,
        speed_kn: f.opt_f64(6, "speed")?,
        course_deg: f.opt_f64(7, "course")?,
        date,
        magnetic_variation_deg,
        extra: f.rest(11),
    })
}

fn parse_nmea_time(t: &str) -> Result<NmeaTime, SentenceError> {
    let bad = || SentenceError::BadField {
        sentence: "GPRMC",
        field: "time",
        text: t.to_string(),
    };
    if t.len() < 6 || !t.is_char_boundary(4) || !t[..4].bytes().all(|b| b.is_ascii_digit()) {
        return Err(bad());
    }
    let hour: u8 = t[0..2].parse().map_err(|_| bad())?;
    let minute: u8 = t[2..4].parse().map_err(|_| bad())?;
    let second = parse_f64("GPRMC", "time", &t[4..]).map_err(|_| bad())?;
    if hour > 23 || minute > 59 || !(0.0..61.0).contains(&second) {
        return Err(bad());
    }
    Ok(NmeaTime {
        hour,
        minute,
        second,
    })
}

fn parse_nmea_date(t: &str) -> Result<NmeaDate, SentenceError> {
    let bad = || SentenceError::BadField {
        sentence: "GPRMC",
        field: "date",
        text: t.to_string(),
    };
    if t.len() != 6 || !t.bytes().all(|b| b.is_ascii_digit()) {
        return Err(bad());
    }
    let n = |i: usize| t[i..i + 2].parse::<u8>().map_err(|_| bad());
    Ok(NmeaDate {
        day: n(0)?,
        month: n(2)?,
        year: n(4)?,
    })
}

/// `ddmm.mmmm` + hemisphere letter -> signed decimal degrees.
fn nmea_angle(
    f: &Fields,
    value: usize,
    hemisphere: usize,
    field: &'static str,
    degree_digits: usize,
    (positive, negative): (char, char),
) -> Result<Option<f64>, SentenceError> {
    let text = f.text(value);
    if text.is_empty() {
        return Ok(None);
    }
    let bad = || SentenceError::BadNumber {
        sentence: "GPRMC",
        field,
        text: text.to_string(),
    };
    if text.len() < degree_digits + 2
        || !text.is_char_boundary(degree_digits)
        || !text[..degree_digits].bytes().all(|b| b.is_ascii_digit())
    {
        return Err(bad());
    }
    let degrees: f64 = text[..degree_digits].parse().map_err(|_| bad())?;
    let minutes = parse_f64("GPRMC", field, &text[degree_digits..]).map_err(|_| bad())?;
    if !(0.0..60.0).contains(&minutes) {
        return Err(bad());
    }
    let magnitude = degrees + minutes / 60.0;
    let limit = if degree_digits == 2 { 90.0 } else { 180.0 };
    if magnitude > limit {
        return Err(bad());
    }
    let h = f.text(hemisphere);
    if h.len() == 1 && h.starts_with(positive) {
        Ok(Some(magnitude))
    } else if h.len() == 1 && h.starts_with(negative) {
        Ok(Some(-magnitude))
    } else {
        Err(SentenceError::BadField {
            sentence: "GPRMC",
            field: if field == "lat" {
                "lat_hemisphere"
            } else {
                "lon_hemisphere"
            },
            text: h.to_string(),
        })
    }
}

/// Signed decimal degrees -> (`ddmm.mmmmm`, hemisphere letter).
fn nmea_angle_text(
    deg: f64,
    degree_digits: usize,
    (positive, negative): (char, char),
) -> (String, char) {
    let magnitude = deg.abs();
    let mut whole = magnitude.trunc();
    let mut minutes_text = format!("{:08.5}", (magnitude - whole) * 60.0);
    // Rounding can carry into the next degree: 59.999996 -> "60.00000".
    if minutes_text.starts_with("60") {
        whole += 1.0;
        minutes_text = "00.00000".to_string();
    }
    let text = format!(
        "{:0width$}{minutes_text}",
        whole as u64,
        width = degree_digits
    );
    // What rounds to zero is written with the positive letter (it parses back as +0).
    let hemisphere = if deg < 0.0 && has_nonzero_digit(&text) {
        negative
    } else {
        positive
    };
    (text, hemisphere)
}

// ---------------------------------------------------------------------------------------------
// Format

impl Sentence {
    /// The body (between `$` and `*`).
    pub fn body(&self) -> String {
        let mut b = String::new();
        match self {
            Sentence::Osd(o) => {
                b.push_str("OSD");
                for r in &o.requests {
                    b.push(',');
                    b.push_str(r.code());
                }
            }
            Sentence::Osi(o) => {
                let _ = write!(
                    b,
                    "OSI,{},{},{},{},{},{},{},{},{},P{}",
                    o.actuators.to_hex(),
                    o.mode.code(),
                    o.next_waypoint,
                    fixed(o.lat_deg, 7),
                    fixed(o.lon_deg, 7),
                    fixed(o.speed_kn, 2),
                    fixed(o.distance_to_next_m, 1),
                    o.error.code(),
                    fixed(o.altimeter_ft, 1),
                    fixed(o.park_time_s, 1),
                );
                if o.declination_deg.is_some() || !o.extra.is_empty() {
                    b.push(',');
                    b.push_str(&fixed_opt(o.declination_deg, 2));
                }
                push_fields(&mut b, &o.extra);
            }
            Sentence::Compass(c) => {
                let _ = write!(
                    b,
                    "C{}P{}R{}T{}D{}",
                    fixed(c.heading_deg, 1),
                    fixed(c.pitch_deg, 2),
                    fixed(c.roll_deg, 2),
                    fixed(c.temp_c, 1),
                    fixed(c.depth_ft, 1)
                );
            }
            Sentence::Opi(o) => {
                let _ = write!(
                    b,
                    "OPI,{},{},{},{},{},{},{},{}",
                    fixed(o.battery_percent, 1),
                    fixed(o.energy_wh, 1),
                    fixed(o.power_w, 1),
                    fixed(o.voltage_v, 2),
                    fixed(o.current_a, 2),
                    fixed(o.minutes, 0),
                    o.state.code(),
                    u8::from(o.leak)
                );
                push_fields(&mut b, &o.extra);
            }
            Sentence::Ack(a) => {
                let _ = write!(
                    b,
                    "ACK,{},{},{}",
                    a.command.code(),
                    a.status.code(),
                    a.error.code()
                );
                push_fields(&mut b, &a.extra);
            }
            Sentence::Oms(o) => {
                let _ = write!(
                    b,
                    "OMS,{},{},{},{},{}",
                    fixed(o.heading_deg, 1),
                    fixed(o.depth_ft, 1),
                    fixed(o.max_pitch_deg, 1),
                    fixed(o.speed_kn, 2),
                    o.timeout_s
                );
            }
            Sentence::Omp(o) => {
                let _ = write!(b, "OMP,{},00,{}", o.actuators().to_hex(), o.timeout_s);
            }
            Sentence::Ojw(o) => {
                let _ = write!(b, "OJW,{}", o.waypoint);
            }
            Sentence::OmStart(o) => {
                let _ = write!(
                    b,
                    "OMSTART,{},{},{},{},{}",
                    u8::from(o.ignore_gps),
                    u8::from(o.ignore_sounder),
                    u8::from(o.ignore_pressure_cal),
                    o.mission_type.code(),
                    o.mission
                );
                if let Some(srp) = &o.srp {
                    b.push(',');
                    b.push_str(srp);
                }
            }
            Sentence::OmStop(o) => {
                let _ = write!(b, "OMSTOP,{}", o.code);
            }
            Sentence::Opos(o) => {
                let _ = write!(
                    b,
                    "OPOS,{},{},{},{},{}",
                    fixed(o.lat_deg, 7),
                    fixed(o.lon_deg, 7),
                    fixed(o.speed_kn, 2),
                    fixed(o.conductivity, 2),
                    fixed(o.temp_c, 2)
                );
            }
            Sentence::Gprmc(g) => {
                b.push_str("GPRMC,");
                if let Some(t) = g.time {
                    // 60.996 would round to "61.00" (no such second); abs() writes -0 as 0
                    let second = if t.second >= 60.995 {
                        60.99
                    } else {
                        t.second.abs()
                    };
                    let _ = write!(b, "{:02}{:02}{:05.2}", t.hour, t.minute, second);
                }
                b.push(',');
                b.push(if g.valid { 'A' } else { 'V' });
                for (deg, digits, letters) in
                    [(g.lat_deg, 2, ('N', 'S')), (g.lon_deg, 3, ('E', 'W'))]
                {
                    b.push(',');
                    if let Some(deg) = deg {
                        let (text, h) = nmea_angle_text(deg, digits, letters);
                        let _ = write!(b, "{text},{h}");
                    } else {
                        b.push(',');
                    }
                }
                let _ = write!(
                    b,
                    ",{},{},",
                    fixed_opt(g.speed_kn, 2),
                    fixed_opt(g.course_deg, 1)
                );
                if let Some(d) = g.date {
                    let _ = write!(b, "{:02}{:02}{:02}", d.day, d.month, d.year);
                }
                match g.magnetic_variation_deg {
                    Some(v) => {
                        let magnitude = fixed(v.abs(), 1);
                        let west = v < 0.0 && has_nonzero_digit(&magnitude);
                        let _ = write!(b, ",{magnitude},{}", if west { 'W' } else { 'E' });
                    }
                    None => b.push_str(",,"),
                }
                push_fields(&mut b, &g.extra);
            }
            Sentence::Raw(r) => b.push_str(&r.body),
        }
        b
    }

    /// The whole line: `$BODY*HH\r\n`.
    pub fn to_line(&self) -> String {
        frame(&self.body())
    }

    /// A short name for logs: `OSI`, `C`, or the raw sentence's address.
    pub fn name(&self) -> &str {
        match self {
            Sentence::Osd(_) => "OSD",
            Sentence::Osi(_) => "OSI",
            Sentence::Compass(_) => "C",
            Sentence::Opi(_) => "OPI",
            Sentence::Ack(_) => "ACK",
            Sentence::Oms(_) => "OMS",
            Sentence::Omp(_) => "OMP",
            Sentence::Ojw(_) => "OJW",
            Sentence::OmStart(_) => "OMSTART",
            Sentence::OmStop(_) => "OMSTOP",
            Sentence::Opos(_) => "OPOS",
            Sentence::Gprmc(_) => "GPRMC",
            Sentence::Raw(r) => r.address(),
        }
    }
}

impl std::str::FromStr for Sentence {
    type Err = SentenceError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Sentence::parse(s)
    }
}
