//! Typed parse and format of the Iver2 Remote Helm sentences (sans-IO): `$BODY*hh` lines.
//!
//! `Sentence::parse` verifies the checksum and parses the known sentences into typed structs;
//! any other checksum-valid sentence is kept as [`RawSentence`]. `Sentence::to_line` writes
//! `$BODY*HH\r\n` with an uppercase checksum. Numbers are written with a fixed precision per
//! field (the one the UVC itself uses, documented on each field), so `parse(to_line(s)) == s`
//! for values on that grid.
//!
//! Here: the errors, checksums and sentence types. The coded-field tables are in `codes`, the
//! parser in `parse`, the writer in `format`, the field helpers both share in `fields`.

use message_text::elide;

/// Metres per second in one knot: `$OSI`, `$OMS` and `$GPRMC` speeds are in knots.
pub const MPS_PER_KNOT: f64 = 1852.0 / 3600.0;

/// Longest line (without `\r\n`) the parser accepts; the framing codec has its own limit
/// ([`crate::codec::DEFAULT_MAX_LINE`]).
pub const MAX_LINE_LEN: usize = 1024;

/// What went wrong with one line. Each variant carries the text or numbers that explain it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SentenceError {
    /// Bytes that are not part of any sentence (no leading `$`, or not printable ASCII).
    #[error("garbage: {len} bytes that are not a sentence: {:?}", elide(.text))]
    Garbage { len: usize, text: String },
    /// A line cut off by the start of the next one (`$`) or by the end of the stream.
    #[error("partial line ({len} bytes) cut off before its end: {:?}", elide(.text))]
    Partial { len: usize, text: String },
    /// A line longer than the configured limit; it is skipped up to its end.
    #[error("overlong line: more than {max} bytes (saw {len} so far)")]
    Overlong { len: usize, max: usize },
    #[error("missing checksum ('*hh') in {:?}", elide(.text))]
    MissingChecksum { text: String },
    #[error("malformed checksum {:?} (expected two hex digits)", elide(.text))]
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
    #[error("bad number in ${sentence} field {field}: {:?}", elide(.text))]
    BadNumber {
        sentence: &'static str,
        field: &'static str,
        text: String,
    },
    /// A field that is not a number but still has a fixed form (hex bytes, flags, `P<s>`).
    #[error("bad field in ${sentence} field {field}: {:?}", elide(.text))]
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

/// Whether a line without `*hh` is accepted. Goby accepts such lines by default and PeRL never
/// checks; the protocol page frames every line with a checksum, so the default requires one.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum ChecksumPolicy {
    /// A line without `*hh` is a `MissingChecksum` error.
    #[default]
    Required,
    /// A line without `*hh` is taken as it is; a present checksum is still verified.
    AcceptMissing,
}

/// Checks framing and checksum of one line (with or without `\r\n`) and returns its body.
pub fn verify(line: &str) -> Result<&str, SentenceError> {
    verify_with(line, ChecksumPolicy::Required)
}

/// [`verify`] under a [`ChecksumPolicy`].
pub fn verify_with(line: &str, policy: ChecksumPolicy) -> Result<&str, SentenceError> {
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
        if policy == ChecksumPolicy::AcceptMissing {
            return Ok(rest);
        }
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

mod codes;
mod fields;
mod format;
mod parse;

pub use codes::{
    AckError, AckStatus, AckType, BatteryState, DataRequest, MissionType, Mode, SafetyError,
};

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
    /// Fins and motor for a motor byte and one yaw-fin byte sent to both yaw fins.
    pub fn with_motor_and_fin(motor: u8, fin: u8) -> Actuators {
        Actuators {
            yaw_top: fin,
            yaw_bottom: fin,
            motor,
            ..Actuators::NEUTRAL
        }
    }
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
///
/// A field that does not read (a blank altimeter, a garbled number) is `None`: unknown, and the
/// rest of the sentence is still used, as Goby does. Mode and error are text and always read.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Osi {
    /// Field 1: fins and motor as five hex bytes.
    pub actuators: Option<Actuators>,
    pub mode: Mode,
    /// 0-based (unconfirmed).
    pub next_waypoint: Option<i32>,
    /// Written with 7 decimals.
    pub lat_deg: Option<f64>,
    /// Written with 7 decimals.
    pub lon_deg: Option<f64>,
    /// Written with 2 decimals.
    pub speed_kn: Option<f64>,
    /// Metres (unconfirmed); 1 decimal.
    pub distance_to_next_m: Option<f64>,
    pub error: SafetyError,
    /// 1 decimal.
    pub altimeter_ft: Option<f64>,
    /// Field 10, written `P<s>`; 1 decimal.
    pub park_time_s: Option<f64>,
    /// Field 11 (absent on 10-field lines); 2 decimals.
    pub declination_deg: Option<f64>,
    /// Fields 12 and on (mission name, remaining time, true heading, depth, firmware-specific),
    /// as text; [`Osi::true_heading_deg`] and [`Osi::depth_ft`] read fields 14 and 15.
    pub extra: Vec<String>,
}

impl Osi {
    /// Index in `extra` of field 14 (true heading, deg), as Goby reads it.
    pub const TRUE_HEADING_EXTRA: usize = 2;
    /// Index in `extra` of field 15 (corrected depth from the surface, ft), as Goby reads it.
    pub const DEPTH_EXTRA: usize = 3;
    /// Index in `extra` of field 17, where `circum uvc-sim` (only) puts its clock (s): Goby reads
    /// up to 15 (16 is SRP on Remote Helm 4), PeRL up to 13.
    pub const SIM_CLOCK_EXTRA: usize = 5;

    /// Field 17 of `circum uvc-sim`: its simulation clock (s). Real vehicles send no such field.
    pub fn sim_clock_s(&self) -> Option<f64> {
        self.extra_number(Self::SIM_CLOCK_EXTRA)
    }

    fn extra_number(&self, i: usize) -> Option<f64> {
        self.extra
            .get(i)
            .and_then(|t| fields::parse_f64("OSI", "extra", t).ok())
    }
    /// Field 14: true heading (deg), when present and a number.
    pub fn true_heading_deg(&self) -> Option<f64> {
        self.extra_number(Self::TRUE_HEADING_EXTRA)
    }
    /// Field 15: corrected depth from the surface (ft), when present and a number.
    pub fn depth_ft(&self) -> Option<f64> {
        self.extra_number(Self::DEPTH_EXTRA)
    }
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

/// `$ACK for $OMP: refused, bad $OMP values (21)` (or `: ok`).
impl std::fmt::Display for Ack {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.status {
            AckStatus::Ok => write!(f, "$ACK for {}: ok", self.command)?,
            AckStatus::Error => write!(f, "$ACK for {}: refused, {}", self.command, self.error)?,
            AckStatus::Other(n) => {
                write!(f, "$ACK for {}: status {n}, {}", self.command, self.error)?
            }
        }
        Ok(())
    }
}

/// `$OMS,hdg,depth,maxpitch,speed,timeout`: manual servo (the UVC's autopilot holds these).
///
/// Every number goes out with the tenths precision the manual shows (Goby does the same); the
/// heading is wrapped into [0, 360) after rounding, so 359.96 goes out as `0.0`, not `360.0`.
/// `depth` is in the unit of the Remote Helm version ([`DepthUnit::of_version`]): feet before
/// major version 5, metres from 5 on. The heading's reference (magnetic or true) is the
/// frontseat's setting, [`HeadingReference`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Oms {
    /// [0, 360), 1 decimal.
    pub heading_deg: f64,
    /// Feet or metres by the Remote Helm version; 1 decimal.
    pub depth: f64,
    /// 1 decimal.
    pub max_pitch_deg: f64,
    /// 1 decimal.
    pub speed_kn: f64,
    pub timeout_s: u32,
}

/// Metres in one foot.
pub const METRES_PER_FOOT: f64 = 0.3048;

/// The unit of `$OMS` depth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DepthUnit {
    Feet,
    Metres,
}

impl DepthUnit {
    /// Remote Helm changed `$OMS` depth from feet to metres in major version 5 (Goby).
    pub fn of_version(remote_helm_version_major: u32) -> DepthUnit {
        if remote_helm_version_major >= 5 {
            DepthUnit::Metres
        } else {
            DepthUnit::Feet
        }
    }
    /// A depth in metres in this unit.
    pub fn from_metres(self, depth_m: f64) -> f64 {
        match self {
            DepthUnit::Feet => depth_m / METRES_PER_FOOT,
            DepthUnit::Metres => depth_m,
        }
    }
    /// A depth in this unit in metres.
    pub fn to_metres(self, depth: f64) -> f64 {
        match self {
            DepthUnit::Feet => depth * METRES_PER_FOOT,
            DepthUnit::Metres => depth,
        }
    }
}

/// Which north a heading is measured from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HeadingReference {
    Magnetic,
    True,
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
    /// 2 decimals; empty on the wire when `None` (PeRL sends `lat,lon,speed,,`).
    pub conductivity: Option<f64>,
    /// 2 decimals; empty on the wire when `None`.
    pub temp_c: Option<f64>,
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

/// `$GPRMC` (standard NMEA 0183 recommended minimum). Empty fields are `None`. Any talker's
/// `..RMC` (`$GNRMC`, `$GLRMC`) parses to it; it is written back as `$GPRMC`.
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
