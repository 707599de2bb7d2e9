//! The acoustic receiver's line format (sans-IO): parse and format behind [`ReceiverFormat`], so
//! a vendor's format can sit beside ours, and [`ReceiverCodec`], a codec (a tokio-util one with
//! the `io` feature) that never stops on garbage and counts every defect by class.
//!
//! # The circum detection line (`$CRDET`)
//!
//! One line per detection of a tag's ping, NMEA 0183 framed like the Iver2 sentences (the same
//! `$`, XOR checksum and `\r\n`, checked by [`crate::sentence::verify`] and framed by
//! [`crate::codec::LineFramer`]):
//!
//! ```text
//! $CRDET,<time>,<date>,<tag>,<bearing>,<range>,<snr>*HH\r\n
//! $CRDET,141503.25,020326,4711,120.0,38.4,21.5*4D
//! $CRDET,141505.31,020326,4711,90.0,,*7D
//! ```
//!
//! | field | form | meaning |
//! |---|---|---|
//! | time | `hhmmss.ss` | UTC of reception (hundredths) |
//! | date | `ddmmyy` | UTC date |
//! | tag | decimal `u32` | the tag's id |
//! | bearing | degrees, 1 decimal, 0.0 to 180.0 | unsigned bearing from the vehicle's axis (bow = 0, stern = 180; the stereo pair cannot tell port from starboard) |
//! | range | metres, 1 decimal, >= 0, or empty | time-of-flight range, when the receiver measures one |
//! | snr | dB, 1 decimal, or empty | signal-to-noise ratio of the ping |
//!
//! Exactly six fields after the address. Numbers are plain decimals (digits, an optional leading
//! `-`, an optional `.` with at most the decimals above); `inf`, `NaN` and exponents are refused.
//! Formatting writes that precision, so `format(parse(line))` is canonical and a detection on
//! the grid survives the round trip exactly.
//!
//! [`ReceiverCodec`] frames `$`-led lines; a vendor format with another framing needs its own
//! framer, but parses into the same [`RawDetection`].

#[cfg(feature = "io")]
use bytes::BufMut;
use bytes::BytesMut;
use message_text::Num;
use serde::{Deserialize, Serialize};
#[cfg(feature = "io")]
use tokio_util::codec::{Decoder, Encoder};

use crate::codec::{LineFramer, DEFAULT_MAX_LINE};
use crate::sentence::{self, ErrorClass, NmeaDate, NmeaTime, SentenceError};

/// The address of our detection line.
pub const ADDRESS: &str = "CRDET";

/// One detection as the receiver reports it, before it is stamped with the vehicle's pose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RawDetection {
    /// UTC time of reception.
    pub time: NmeaTime,
    pub date: NmeaDate,
    pub tag: u32,
    /// Unsigned bearing from the vehicle's axis (deg, [0, 180]; 1 decimal on the wire).
    pub bearing_deg: f64,
    /// Time-of-flight range (m; 1 decimal on the wire).
    pub range_m: Option<f64>,
    /// Signal-to-noise ratio (dB; 1 decimal on the wire).
    pub snr_db: Option<f64>,
}

impl RawDetection {
    /// The unsigned bearing in radians, [0, pi].
    pub fn bearing_rad(&self) -> f64 {
        self.bearing_deg.to_radians()
    }
}

/// What is wrong with one receiver line. Each variant carries the text or numbers.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReceiverError {
    /// A framing or checksum defect (garbage, partial, overlong, missing, malformed or bad
    /// checksum), as the sentence layer reports it.
    #[error(transparent)]
    Line(#[from] SentenceError),
    #[error("not a detection line: address {address:?}")]
    UnknownSentence { address: String },
    #[error("wrong field count: got {actual}, expected {expected}")]
    FieldCount { actual: usize, expected: usize },
    #[error("bad number in field {field}: {text:?}")]
    BadNumber { field: &'static str, text: String },
    /// A field with a fixed form that is not a number (time, date).
    #[error("bad field {field}: {text:?}")]
    BadField { field: &'static str, text: String },
    #[error("field {field} = {} is outside [{}, {}]", Num(*.value), Num(*.min), Num(*.max))]
    OutOfRange {
        field: &'static str,
        value: f64,
        min: f64,
        max: f64,
    },
}

/// The class of a [`ReceiverError`], for counting.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReceiverErrorClass {
    Garbage,
    Partial,
    Overlong,
    MissingChecksum,
    MalformedChecksum,
    BadChecksum,
    UnknownSentence,
    FieldCount,
    BadNumber,
    BadField,
    OutOfRange,
}

impl ReceiverErrorClass {
    pub const ALL: [ReceiverErrorClass; 11] = [
        ReceiverErrorClass::Garbage,
        ReceiverErrorClass::Partial,
        ReceiverErrorClass::Overlong,
        ReceiverErrorClass::MissingChecksum,
        ReceiverErrorClass::MalformedChecksum,
        ReceiverErrorClass::BadChecksum,
        ReceiverErrorClass::UnknownSentence,
        ReceiverErrorClass::FieldCount,
        ReceiverErrorClass::BadNumber,
        ReceiverErrorClass::BadField,
        ReceiverErrorClass::OutOfRange,
    ];

    /// The class's name in logs and counters (snake case).
    pub fn as_str(&self) -> &'static str {
        match self {
            ReceiverErrorClass::Garbage => "garbage",
            ReceiverErrorClass::Partial => "partial",
            ReceiverErrorClass::Overlong => "overlong",
            ReceiverErrorClass::MissingChecksum => "missing_checksum",
            ReceiverErrorClass::MalformedChecksum => "malformed_checksum",
            ReceiverErrorClass::BadChecksum => "bad_checksum",
            ReceiverErrorClass::UnknownSentence => "unknown_sentence",
            ReceiverErrorClass::FieldCount => "field_count",
            ReceiverErrorClass::BadNumber => "bad_number",
            ReceiverErrorClass::BadField => "bad_field",
            ReceiverErrorClass::OutOfRange => "out_of_range",
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

impl ReceiverError {
    pub fn class(&self) -> ReceiverErrorClass {
        match self {
            ReceiverError::Line(e) => match e.class() {
                ErrorClass::Garbage => ReceiverErrorClass::Garbage,
                ErrorClass::Partial => ReceiverErrorClass::Partial,
                ErrorClass::Overlong => ReceiverErrorClass::Overlong,
                ErrorClass::MissingChecksum => ReceiverErrorClass::MissingChecksum,
                ErrorClass::MalformedChecksum => ReceiverErrorClass::MalformedChecksum,
                ErrorClass::BadChecksum => ReceiverErrorClass::BadChecksum,
                ErrorClass::FieldCount => ReceiverErrorClass::FieldCount,
                ErrorClass::BadNumber => ReceiverErrorClass::BadNumber,
                ErrorClass::BadField => ReceiverErrorClass::BadField,
            },
            ReceiverError::UnknownSentence { .. } => ReceiverErrorClass::UnknownSentence,
            ReceiverError::FieldCount { .. } => ReceiverErrorClass::FieldCount,
            ReceiverError::BadNumber { .. } => ReceiverErrorClass::BadNumber,
            ReceiverError::BadField { .. } => ReceiverErrorClass::BadField,
            ReceiverError::OutOfRange { .. } => ReceiverErrorClass::OutOfRange,
        }
    }
}

/// A receiver's line format: one line to a detection, and back.
pub trait ReceiverFormat {
    /// Parses one line (with or without its `\r\n`).
    fn parse(&self, line: &str) -> Result<RawDetection, ReceiverError>;
    /// The line for a detection, with its line end.
    fn format(&self, detection: &RawDetection) -> String;
}

/// Our `$CRDET` line (see the module doc).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CircumFormat;

/// Field count after the address.
const FIELDS: usize = 6;
/// Farthest range the format accepts (m).
pub const MAX_RANGE_M: f64 = 100_000.0;
/// SNR bounds the format accepts (dB).
pub const SNR_DB: (f64, f64) = (-100.0, 200.0);

impl ReceiverFormat for CircumFormat {
    fn parse(&self, line: &str) -> Result<RawDetection, ReceiverError> {
        let body = sentence::verify(line)?;
        let mut fields = body.split(',');
        let address = fields.next().unwrap_or("");
        if address != ADDRESS {
            return Err(ReceiverError::UnknownSentence {
                address: address.chars().take(16).collect(),
            });
        }
        let f: Vec<&str> = fields.collect();
        if f.len() != FIELDS {
            return Err(ReceiverError::FieldCount {
                actual: f.len(),
                expected: FIELDS,
            });
        }
        let time = parse_time(f[0])?;
        let date = parse_date(f[1])?;
        let tag = parse_tag(f[2])?;
        let bearing_deg = in_bounds("bearing", decimal("bearing", f[3], 1)?, 0.0, 180.0)?;
        let range_m = optional(f[4], |t| {
            in_bounds("range", decimal("range", t, 1)?, 0.0, MAX_RANGE_M)
        })?;
        let snr_db = optional(f[5], |t| {
            in_bounds("snr", decimal("snr", t, 1)?, SNR_DB.0, SNR_DB.1)
        })?;
        Ok(RawDetection {
            time,
            date,
            tag,
            bearing_deg,
            range_m,
            snr_db,
        })
    }

    fn format(&self, d: &RawDetection) -> String {
        let opt = |v: Option<f64>| v.map(|v| format!("{v:.1}")).unwrap_or_default();
        let body = format!(
            "{ADDRESS},{:02}{:02}{:05.2},{:02}{:02}{:02},{},{:.1},{},{}",
            d.time.hour,
            d.time.minute,
            d.time.second,
            d.date.day,
            d.date.month,
            d.date.year,
            d.tag,
            d.bearing_deg,
            opt(d.range_m),
            opt(d.snr_db),
        );
        sentence::frame(&body)
    }
}

fn optional<T>(
    text: &str,
    parse: impl FnOnce(&str) -> Result<T, ReceiverError>,
) -> Result<Option<T>, ReceiverError> {
    if text.is_empty() {
        Ok(None)
    } else {
        parse(text).map(Some)
    }
}

/// A plain decimal: optional `-`, digits, optional `.` and up to `decimals` digits.
fn decimal(field: &'static str, text: &str, decimals: usize) -> Result<f64, ReceiverError> {
    let bad = || ReceiverError::BadNumber {
        field,
        text: text.chars().take(32).collect(),
    };
    let digits = text.strip_prefix('-').unwrap_or(text);
    let (int, frac) = digits.split_once('.').unwrap_or((digits, ""));
    let plain = !int.is_empty()
        && int.len() <= 12
        && int.bytes().all(|b| b.is_ascii_digit())
        && frac.len() <= decimals
        && frac.bytes().all(|b| b.is_ascii_digit())
        && !(digits.contains('.') && frac.is_empty());
    if !plain {
        return Err(bad());
    }
    text.parse::<f64>().map_err(|_| bad())
}

fn in_bounds(field: &'static str, value: f64, min: f64, max: f64) -> Result<f64, ReceiverError> {
    if (min..=max).contains(&value) {
        Ok(value)
    } else {
        Err(ReceiverError::OutOfRange {
            field,
            value,
            min,
            max,
        })
    }
}

fn parse_tag(text: &str) -> Result<u32, ReceiverError> {
    let ok = !text.is_empty() && text.len() <= 10 && text.bytes().all(|b| b.is_ascii_digit());
    match text.parse::<u32>() {
        Ok(v) if ok => Ok(v),
        _ => Err(ReceiverError::BadNumber {
            field: "tag",
            text: text.chars().take(32).collect(),
        }),
    }
}

/// `hhmmss` or `hhmmss.s` / `hhmmss.ss`.
fn parse_time(text: &str) -> Result<NmeaTime, ReceiverError> {
    let bad = || ReceiverError::BadField {
        field: "time",
        text: text.chars().take(32).collect(),
    };
    if text.len() < 6 || !text.is_char_boundary(4) || !text[..4].bytes().all(|b| b.is_ascii_digit())
    {
        return Err(bad());
    }
    let hour: u8 = text[0..2].parse().map_err(|_| bad())?;
    let minute: u8 = text[2..4].parse().map_err(|_| bad())?;
    let seconds = &text[4..];
    if seconds.starts_with('-') || seconds.split('.').next().map(str::len) != Some(2) {
        return Err(bad());
    }
    let second = decimal("time", seconds, 2).map_err(|_| bad())?;
    if hour > 23 || minute > 59 || second >= 61.0 {
        return Err(bad());
    }
    Ok(NmeaTime {
        hour,
        minute,
        second,
    })
}

/// `ddmmyy`, a valid day and month.
fn parse_date(text: &str) -> Result<NmeaDate, ReceiverError> {
    let bad = || ReceiverError::BadField {
        field: "date",
        text: text.chars().take(32).collect(),
    };
    if text.len() != 6 || !text.bytes().all(|b| b.is_ascii_digit()) {
        return Err(bad());
    }
    let n = |i: usize| text[i..i + 2].parse::<u8>().map_err(|_| bad());
    let (day, month, year) = (n(0)?, n(2)?, n(4)?);
    if !(1..=31).contains(&day) || !(1..=12).contains(&month) {
        return Err(bad());
    }
    Ok(NmeaDate { day, month, year })
}

/// Parses a line given as bytes (non-UTF-8 is garbage).
pub fn parse_bytes<F: ReceiverFormat>(
    format: &F,
    line: &[u8],
) -> Result<RawDetection, ReceiverError> {
    match std::str::from_utf8(line) {
        Ok(text) => format.parse(text),
        Err(_) => Err(SentenceError::Garbage {
            len: line.len(),
            text: String::from_utf8_lossy(line).escape_default().to_string(),
        }
        .into()),
    }
}

/// One decoded line: as received (lossy UTF-8, without `\r\n`) and what it parsed to.
#[derive(Debug, Clone, PartialEq)]
pub struct ReceivedLine {
    pub line: String,
    pub result: Result<RawDetection, ReceiverError>,
}

/// Counts of decoded detections and of each error class.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ReceiverCounters {
    pub detections: u64,
    errors: [u64; ReceiverErrorClass::ALL.len()],
}

impl ReceiverCounters {
    pub fn get(&self, class: ReceiverErrorClass) -> u64 {
        self.errors[class.index()]
    }
    /// All errors of every class.
    pub fn errors(&self) -> u64 {
        self.errors.iter().sum()
    }
    /// Every line decoded, good or bad.
    pub fn lines(&self) -> u64 {
        self.detections + self.errors()
    }
    /// (class, count) for every class, in [`ReceiverErrorClass::ALL`] order.
    pub fn named(&self) -> impl Iterator<Item = (ReceiverErrorClass, u64)> + '_ {
        ReceiverErrorClass::ALL.iter().map(|&c| (c, self.get(c)))
    }
}

/// The receiver's framing codec over a [`ReceiverFormat`]. Decodes to [`ReceivedLine`]s
/// (never an `Err`: defects are items, counted by class); encodes [`RawDetection`]s and raw lines.
#[derive(Debug, Clone)]
pub struct ReceiverCodec<F: ReceiverFormat> {
    format: F,
    framer: LineFramer,
    counters: ReceiverCounters,
}

impl Default for ReceiverCodec<CircumFormat> {
    fn default() -> Self {
        Self::new(CircumFormat)
    }
}

impl<F: ReceiverFormat> ReceiverCodec<F> {
    pub fn new(format: F) -> Self {
        Self::with_max_line(format, DEFAULT_MAX_LINE)
    }
    /// `max_line`: longest accepted line in bytes without `\r\n` (at least 16).
    pub fn with_max_line(format: F, max_line: usize) -> Self {
        ReceiverCodec {
            format,
            framer: LineFramer::new(max_line),
            counters: ReceiverCounters::default(),
        }
    }
    pub fn format(&self) -> &F {
        &self.format
    }
    pub fn counters(&self) -> &ReceiverCounters {
        &self.counters
    }

    fn item(
        &mut self,
        (line, result): (String, Result<RawDetection, ReceiverError>),
    ) -> ReceivedLine {
        match &result {
            Ok(_) => self.counters.detections += 1,
            Err(e) => self.counters.errors[e.class().index()] += 1,
        }
        ReceivedLine { line, result }
    }
}

impl<F: ReceiverFormat> ReceiverCodec<F> {
    /// The next line in `buf`, or `None` when it needs more bytes.
    pub fn decode_item(&mut self, buf: &mut BytesMut) -> Option<ReceivedLine> {
        let format = &self.format;
        let item = self.framer.decode(buf, |line| parse_bytes(format, line));
        item.map(|item| self.item(item))
    }

    /// At the end of the stream: the next line, then what is left as a last (partial) one.
    pub fn decode_item_eof(&mut self, buf: &mut BytesMut) -> Option<ReceivedLine> {
        let format = &self.format;
        let item = self
            .framer
            .decode_eof(buf, |line| parse_bytes(format, line));
        item.map(|item| self.item(item))
    }
}

#[cfg(feature = "io")]
impl<F: ReceiverFormat> Decoder for ReceiverCodec<F> {
    type Item = ReceivedLine;
    type Error = std::io::Error;

    fn decode(&mut self, buf: &mut BytesMut) -> Result<Option<ReceivedLine>, std::io::Error> {
        Ok(self.decode_item(buf))
    }

    fn decode_eof(&mut self, buf: &mut BytesMut) -> Result<Option<ReceivedLine>, std::io::Error> {
        Ok(self.decode_item_eof(buf))
    }
}

#[cfg(feature = "io")]
impl<F: ReceiverFormat> Encoder<&RawDetection> for ReceiverCodec<F> {
    type Error = std::io::Error;
    fn encode(&mut self, item: &RawDetection, dst: &mut BytesMut) -> Result<(), std::io::Error> {
        dst.put_slice(self.format.format(item).as_bytes());
        Ok(())
    }
}

#[cfg(feature = "io")]
impl<F: ReceiverFormat> Encoder<RawDetection> for ReceiverCodec<F> {
    type Error = std::io::Error;
    fn encode(&mut self, item: RawDetection, dst: &mut BytesMut) -> Result<(), std::io::Error> {
        self.encode(&item, dst)
    }
}

/// Writes a line as given (tests and fault injection).
#[cfg(feature = "io")]
impl<F: ReceiverFormat> Encoder<&str> for ReceiverCodec<F> {
    type Error = std::io::Error;
    fn encode(&mut self, item: &str, dst: &mut BytesMut) -> Result<(), std::io::Error> {
        dst.put_slice(item.as_bytes());
        Ok(())
    }
}

/// The receiver decoder's invariants over arbitrary bytes, shared by the fuzz target and the
/// corpus replay test: the first byte picks the read chunk size and the line limit; every decoded
/// detection formats canonically (format, parse, format gives the same line); every item is
/// counted; nothing is left buffered. Panics on a violation. Returns (items, detections).
pub fn check_receiver_invariants(data: &[u8]) -> (u64, u64) {
    let Some((&head, input)) = data.split_first() else {
        return (0, 0);
    };
    let head = head as usize;
    let chunk = 1 + head % 64;
    let mut codec = ReceiverCodec::with_max_line(CircumFormat, 16 + (head % 4) * 40);
    let mut buf = BytesMut::new();
    let mut items = 0u64;
    let mut check = |d: ReceivedLine| {
        items += 1;
        if let Ok(det) = d.result {
            let line = CircumFormat.format(&det);
            let again = CircumFormat
                .parse(&line)
                .unwrap_or_else(|e| panic!("{line:?} from {:?} does not parse: {e}", d.line));
            assert_eq!(CircumFormat.format(&again), line);
        }
    };
    for piece in input.chunks(chunk) {
        buf.extend_from_slice(piece);
        while let Some(d) = codec.decode_item(&mut buf) {
            check(d);
        }
    }
    while let Some(d) = codec.decode_item_eof(&mut buf) {
        check(d);
    }
    let c = codec.counters();
    assert_eq!(items, c.lines());
    assert!(buf.is_empty());
    (items, c.detections)
}
