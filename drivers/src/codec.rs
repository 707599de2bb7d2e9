//! Line framing of Remote Helm sentences: sans-IO ([`SentenceCodec::decode_item`] on a byte
//! buffer), and as a tokio-util `Decoder`/`Encoder` with the `io` feature.
//!
//! Decoding never fails and never stops: every defect (garbage, partial or overlong lines, bad
//! checksums, wrong field counts, bad numbers) becomes an in-band [`Decoded`] item carrying a
//! typed [`SentenceError`], is counted, and decoding resumes at the next `$`.

#[cfg(feature = "io")]
use bytes::BufMut;
use bytes::{Buf, BytesMut};
#[cfg(feature = "io")]
use tokio_util::codec::{Decoder, Encoder};

use crate::sentence::{ChecksumPolicy, ErrorClass, Sentence, SentenceError};

/// Default longest line in bytes, without `\r\n`. NMEA allows 82; an Iver3 `$OSI` carries about
/// 22 fields, among them the mission's file name (up to 255 characters on the UVC's Windows), so a
/// real `$OSI` runs to about 400 bytes: 512 fits it with room.
pub const DEFAULT_MAX_LINE: usize = 512;

/// One decoded item: the line as received (lossy UTF-8, without `\r\n`) and what it parsed to.
#[derive(Debug, Clone, PartialEq)]
pub struct Decoded {
    pub line: String,
    pub result: Result<Sentence, SentenceError>,
}

/// Counts of decoded lines and of each error class.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct DecodeCounters {
    pub sentences: u64,
    pub garbage: u64,
    pub partial: u64,
    pub overlong: u64,
    pub missing_checksum: u64,
    pub malformed_checksum: u64,
    pub bad_checksum: u64,
    pub field_count: u64,
    pub bad_number: u64,
    pub bad_field: u64,
}

impl DecodeCounters {
    pub fn get(&self, class: ErrorClass) -> u64 {
        match class {
            ErrorClass::Garbage => self.garbage,
            ErrorClass::Partial => self.partial,
            ErrorClass::Overlong => self.overlong,
            ErrorClass::MissingChecksum => self.missing_checksum,
            ErrorClass::MalformedChecksum => self.malformed_checksum,
            ErrorClass::BadChecksum => self.bad_checksum,
            ErrorClass::FieldCount => self.field_count,
            ErrorClass::BadNumber => self.bad_number,
            ErrorClass::BadField => self.bad_field,
        }
    }
    fn count(&mut self, class: ErrorClass) {
        let c = match class {
            ErrorClass::Garbage => &mut self.garbage,
            ErrorClass::Partial => &mut self.partial,
            ErrorClass::Overlong => &mut self.overlong,
            ErrorClass::MissingChecksum => &mut self.missing_checksum,
            ErrorClass::MalformedChecksum => &mut self.malformed_checksum,
            ErrorClass::BadChecksum => &mut self.bad_checksum,
            ErrorClass::FieldCount => &mut self.field_count,
            ErrorClass::BadNumber => &mut self.bad_number,
            ErrorClass::BadField => &mut self.bad_field,
        };
        *c += 1;
    }
    /// All errors of every class.
    pub fn errors(&self) -> u64 {
        ErrorClass::ALL.iter().map(|c| self.get(*c)).sum()
    }
}

/// The framing codec. Decodes to [`Decoded`]; encodes [`Sentence`]s (and raw `&str` lines).
#[derive(Debug, Clone)]
pub struct SentenceCodec {
    framer: LineFramer,
    counters: DecodeCounters,
    checksum: ChecksumPolicy,
}

impl Default for SentenceCodec {
    fn default() -> Self {
        Self::new()
    }
}

impl SentenceCodec {
    pub fn new() -> Self {
        Self::with_max_line(DEFAULT_MAX_LINE)
    }
    /// `max_line`: longest accepted line in bytes without `\r\n` (at least 16).
    pub fn with_max_line(max_line: usize) -> Self {
        SentenceCodec {
            framer: LineFramer::new(max_line),
            counters: DecodeCounters::default(),
            checksum: ChecksumPolicy::Required,
        }
    }
    /// Whether lines without `*hh` are accepted (default: required).
    pub fn set_checksum_policy(&mut self, policy: ChecksumPolicy) {
        self.checksum = policy;
    }
    pub fn checksum_policy(&self) -> ChecksumPolicy {
        self.checksum
    }
    pub fn max_line(&self) -> usize {
        self.framer.max_line()
    }
    pub fn counters(&self) -> &DecodeCounters {
        &self.counters
    }

    fn item(&mut self, (line, result): (String, Result<Sentence, SentenceError>)) -> Decoded {
        match &result {
            Ok(_) => self.counters.sentences += 1,
            Err(e) => self.counters.count(e.class()),
        }
        Decoded { line, result }
    }
}

impl SentenceCodec {
    /// The next item in `buf`, or `None` when it needs more bytes.
    pub fn decode_item(&mut self, buf: &mut BytesMut) -> Option<Decoded> {
        let policy = self.checksum;
        self.framer
            .decode(buf, |line| Sentence::parse_bytes_with(line, policy))
            .map(|item| self.item(item))
    }

    /// At the end of the stream: the next item, then what is left as a last (partial) line.
    pub fn decode_item_eof(&mut self, buf: &mut BytesMut) -> Option<Decoded> {
        let policy = self.checksum;
        self.framer
            .decode_eof(buf, |line| Sentence::parse_bytes_with(line, policy))
            .map(|item| self.item(item))
    }
}

#[cfg(feature = "io")]
impl Decoder for SentenceCodec {
    type Item = Decoded;
    type Error = std::io::Error;

    fn decode(&mut self, buf: &mut BytesMut) -> Result<Option<Decoded>, std::io::Error> {
        Ok(self.decode_item(buf))
    }

    fn decode_eof(&mut self, buf: &mut BytesMut) -> Result<Option<Decoded>, std::io::Error> {
        Ok(self.decode_item_eof(buf))
    }
}

/// The framing of `$`-led lines ended by `\n` (or `\r\n`), shared by every line codec (the
/// sentence codec here, the acoustic receiver's in [`crate::receiver`]). It never fails and
/// never stops: bytes before a `$` are garbage up to the next `$`; a line cut off by the next
/// `$` (or by the end of the stream) is partial unless it parses whole; a line longer than
/// `max_line` is overlong and skipped to its end. Each call gives one item: the line as received
/// (lossy UTF-8, without its line end) and what `parse` made of it, or the framing defect as a
/// [`SentenceError`] converted into the parser's error type.
#[derive(Debug, Clone)]
pub struct LineFramer {
    max_line: usize,
    /// Inside an overlong line: drop bytes up to its end.
    skipping: bool,
}

type Framed<T, E> = (String, Result<T, E>);

fn lossy(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn escaped(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).escape_default().to_string()
}

impl LineFramer {
    /// `max_line`: longest accepted line in bytes without `\r\n` (at least 16).
    pub fn new(max_line: usize) -> Self {
        LineFramer {
            max_line: max_line.max(16),
            skipping: false,
        }
    }

    pub fn max_line(&self) -> usize {
        self.max_line
    }

    /// The next item in `buf`, or `None` when it needs more bytes.
    pub fn decode<T, E: From<SentenceError>>(
        &mut self,
        buf: &mut BytesMut,
        parse: impl Fn(&[u8]) -> Result<T, E>,
    ) -> Option<Framed<T, E>> {
        loop {
            if self.skipping {
                match buf.iter().position(|&b| b == b'$' || b == b'\n') {
                    Some(i) => {
                        let newline = buf[i] == b'\n';
                        buf.advance(if newline { i + 1 } else { i });
                        self.skipping = false;
                    }
                    None => {
                        buf.clear();
                        return None;
                    }
                }
            }
            // Line ends between sentences are not garbage.
            let blank = buf.iter().take_while(|&&b| is_line_end(b)).count();
            buf.advance(blank);
            if buf.is_empty() {
                return None;
            }
            if buf[0] != b'$' {
                // Garbage runs to the next '$' (or to the end of what we have).
                let end = buf.iter().position(|&b| b == b'$').unwrap_or(buf.len());
                let bytes = buf.split_to(end);
                let trimmed = trim_line_ends(&bytes);
                if trimmed.is_empty() {
                    continue;
                }
                let e = SentenceError::Garbage {
                    len: trimmed.len(),
                    text: escaped(trimmed),
                };
                return Some((lossy(trimmed), Err(e.into())));
            }
            // A line: from '$' to '\n', or cut off by the next '$'.
            let window = buf.len().min(self.max_line + 2);
            let end = buf[1..window]
                .iter()
                .position(|&b| b == b'\n' || b == b'$')
                .map(|i| i + 1);
            return match end {
                Some(i) if buf[i] == b'\n' => {
                    let line = buf.split_to(i + 1);
                    let line = trim_line_ends(&line);
                    if line.len() > self.max_line {
                        let e = SentenceError::Overlong {
                            len: line.len(),
                            max: self.max_line,
                        };
                        return Some((lossy(line), Err(e.into())));
                    }
                    Some((lossy(line), parse(line)))
                }
                Some(i) => {
                    // Cut off by a new '$': accept it if it is whole and valid, else it is partial.
                    let line = buf.split_to(i);
                    let line = trim_line_ends(&line);
                    Some((lossy(line), whole_or_partial(line, &parse)))
                }
                None if buf.len() > self.max_line + 1 => {
                    let len = buf.len();
                    let head = buf.split_to(self.max_line + 1);
                    self.skipping = true;
                    let e = SentenceError::Overlong {
                        len,
                        max: self.max_line,
                    };
                    Some((lossy(&head[..head.len().min(32)]), Err(e.into())))
                }
                None => None,
            };
        }
    }

    /// At the end of the stream: the next item, then what is left as a last (partial) line.
    pub fn decode_eof<T, E: From<SentenceError>>(
        &mut self,
        buf: &mut BytesMut,
        parse: impl Fn(&[u8]) -> Result<T, E>,
    ) -> Option<Framed<T, E>> {
        if let Some(item) = self.decode(buf, &parse) {
            return Some(item);
        }
        if self.skipping {
            buf.clear();
            self.skipping = false;
            return None;
        }
        let rest = buf.split();
        let rest = trim_line_ends(&rest);
        if rest.is_empty() {
            return None;
        }
        // A whole sentence without its line end is still a sentence.
        Some((lossy(rest), whole_or_partial(rest, &parse)))
    }
}

fn whole_or_partial<T, E: From<SentenceError>>(
    line: &[u8],
    parse: impl Fn(&[u8]) -> Result<T, E>,
) -> Result<T, E> {
    parse(line).map_err(|_| {
        SentenceError::Partial {
            len: line.len(),
            text: escaped(line),
        }
        .into()
    })
}

fn is_line_end(b: u8) -> bool {
    b == b'\r' || b == b'\n'
}

fn trim_line_ends(bytes: &[u8]) -> &[u8] {
    let start = bytes.iter().take_while(|&&b| is_line_end(b)).count();
    let end = bytes.len()
        - bytes[start..]
            .iter()
            .rev()
            .take_while(|&&b| is_line_end(b))
            .count();
    &bytes[start..end]
}

#[cfg(feature = "io")]
impl Encoder<Sentence> for SentenceCodec {
    type Error = std::io::Error;
    fn encode(&mut self, item: Sentence, dst: &mut BytesMut) -> Result<(), std::io::Error> {
        self.encode(&item, dst)
    }
}

#[cfg(feature = "io")]
impl Encoder<&Sentence> for SentenceCodec {
    type Error = std::io::Error;
    fn encode(&mut self, item: &Sentence, dst: &mut BytesMut) -> Result<(), std::io::Error> {
        dst.put_slice(item.to_line().as_bytes());
        Ok(())
    }
}

/// Writes a line as given (tests and fault injection: bad checksums, garbage).
#[cfg(feature = "io")]
impl Encoder<&str> for SentenceCodec {
    type Error = std::io::Error;
    fn encode(&mut self, item: &str, dst: &mut BytesMut) -> Result<(), std::io::Error> {
        dst.put_slice(item.as_bytes());
        Ok(())
    }
}
