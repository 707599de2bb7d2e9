//! Line framing of Remote Helm sentences as a tokio-util `Decoder`/`Encoder`.
//!
//! Decoding never fails and never stops: every defect (garbage, partial or overlong lines, bad
//! checksums, wrong field counts, bad numbers) becomes an in-band [`Decoded`] item carrying a
//! typed [`SentenceError`], is counted, and decoding resumes at the next `$`.

use bytes::{Buf, BufMut, BytesMut};
use tokio_util::codec::{Decoder, Encoder};

use crate::sentence::{ErrorClass, Sentence, SentenceError};

/// Default longest line in bytes, without `\r\n` (NMEA allows 82; Iver3 `$OSI` lines run longer).
pub const DEFAULT_MAX_LINE: usize = 256;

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
    max_line: usize,
    /// Inside an overlong line: drop bytes up to its end.
    skipping: bool,
    counters: DecodeCounters,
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
            max_line: max_line.max(16),
            skipping: false,
            counters: DecodeCounters::default(),
        }
    }
    pub fn max_line(&self) -> usize {
        self.max_line
    }
    pub fn counters(&self) -> &DecodeCounters {
        &self.counters
    }

    fn item(&mut self, line: &[u8], result: Result<Sentence, SentenceError>) -> Decoded {
        match &result {
            Ok(_) => self.counters.sentences += 1,
            Err(e) => self.counters.count(e.class()),
        }
        Decoded {
            line: String::from_utf8_lossy(line).into_owned(),
            result,
        }
    }

    fn garbage(&mut self, bytes: &[u8]) -> Decoded {
        let text = String::from_utf8_lossy(bytes).escape_default().to_string();
        let e = SentenceError::Garbage {
            len: bytes.len(),
            text,
        };
        self.item(bytes, Err(e))
    }
}

fn is_line_end(b: u8) -> bool {
    b == b'\r' || b == b'\n'
}

impl Decoder for SentenceCodec {
    type Item = Decoded;
    type Error = std::io::Error;

    fn decode(&mut self, buf: &mut BytesMut) -> Result<Option<Decoded>, std::io::Error> {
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
                        return Ok(None);
                    }
                }
            }
            // Line ends between sentences are not garbage.
            let blank = buf.iter().take_while(|&&b| is_line_end(b)).count();
            buf.advance(blank);
            if buf.is_empty() {
                return Ok(None);
            }
            if buf[0] != b'$' {
                // Garbage runs to the next '$' (or to the end of what we have).
                let end = buf.iter().position(|&b| b == b'$').unwrap_or(buf.len());
                let bytes = buf.split_to(end);
                let trimmed = trim_line_ends(&bytes);
                if trimmed.is_empty() {
                    continue;
                }
                return Ok(Some(self.garbage(trimmed)));
            }
            // A line: from '$' to '\n', or cut off by the next '$'.
            let window = buf.len().min(self.max_line + 2);
            let end = buf[1..window]
                .iter()
                .position(|&b| b == b'\n' || b == b'$')
                .map(|i| i + 1);
            match end {
                Some(i) if buf[i] == b'\n' => {
                    let line = buf.split_to(i + 1);
                    let line = trim_line_ends(&line);
                    if line.len() > self.max_line {
                        let e = SentenceError::Overlong {
                            len: line.len(),
                            max: self.max_line,
                        };
                        return Ok(Some(self.item(line, Err(e))));
                    }
                    let result = Sentence::parse_bytes(line);
                    return Ok(Some(self.item(line, result)));
                }
                Some(i) => {
                    // Cut off by a new '$': accept it if it is whole and valid, else it is partial.
                    let line = buf.split_to(i);
                    let line = trim_line_ends(&line);
                    let result = match Sentence::parse_bytes(line) {
                        Ok(s) => Ok(s),
                        Err(_) => Err(SentenceError::Partial {
                            len: line.len(),
                            text: String::from_utf8_lossy(line).escape_default().to_string(),
                        }),
                    };
                    return Ok(Some(self.item(line, result)));
                }
                None if buf.len() > self.max_line + 1 => {
                    let len = buf.len();
                    let head = buf.split_to(self.max_line + 1);
                    self.skipping = true;
                    let e = SentenceError::Overlong {
                        len,
                        max: self.max_line,
                    };
                    return Ok(Some(self.item(&head[..head.len().min(32)], Err(e))));
                }
                None => return Ok(None),
            }
        }
    }

    fn decode_eof(&mut self, buf: &mut BytesMut) -> Result<Option<Decoded>, std::io::Error> {
        if let Some(item) = self.decode(buf)? {
            return Ok(Some(item));
        }
        if self.skipping {
            buf.clear();
            self.skipping = false;
            return Ok(None);
        }
        let rest = buf.split();
        let rest = trim_line_ends(&rest);
        if rest.is_empty() {
            return Ok(None);
        }
        // A whole sentence without its line end is still a sentence.
        let result = match Sentence::parse_bytes(rest) {
            Ok(s) => Ok(s),
            Err(_) => Err(SentenceError::Partial {
                len: rest.len(),
                text: String::from_utf8_lossy(rest).escape_default().to_string(),
            }),
        };
        Ok(Some(self.item(rest, result)))
    }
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

impl Encoder<Sentence> for SentenceCodec {
    type Error = std::io::Error;
    fn encode(&mut self, item: Sentence, dst: &mut BytesMut) -> Result<(), std::io::Error> {
        self.encode(&item, dst)
    }
}

impl Encoder<&Sentence> for SentenceCodec {
    type Error = std::io::Error;
    fn encode(&mut self, item: &Sentence, dst: &mut BytesMut) -> Result<(), std::io::Error> {
        dst.put_slice(item.to_line().as_bytes());
        Ok(())
    }
}

/// Writes a line as given (tests and fault injection: bad checksums, garbage).
impl Encoder<&str> for SentenceCodec {
    type Error = std::io::Error;
    fn encode(&mut self, item: &str, dst: &mut BytesMut) -> Result<(), std::io::Error> {
        dst.put_slice(item.as_bytes());
        Ok(())
    }
}
