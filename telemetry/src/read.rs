//! Streaming, truncation-tolerant reading of circum's MCAP logs, one file or several merged by time.
//!
//! The file is read front to back through the mcap crate's sans-IO linear reader, one top-level
//! record at a time, so memory is bounded by the largest record (a chunk), not the file. Records
//! are only yielded from whole chunks whose CRC checks, so a file cut off anywhere (a power loss)
//! gives every complete chunk before the cut and nothing after, and a longer prefix never gives
//! fewer records. What could not be read is reported in a [`ReadReport`] (offset, bytes, records),
//! never as a failure. A file that is not MCAP, or not one of ours (header profile `circum`), is a
//! [`ReadError`].

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::fmt;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use crate::record::{ns_to_secs, DecodeError, Telemetry};
use crate::write::{keys, GeoOrigin, CONFIG_ATTACHMENT, METADATA_NAME, PROFILE};
use mcap::records::{op, Record as McapRecord};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use serde::de::DeserializeOwned;

mod chunk;
mod lz4_frame;
mod merge;

use chunk::{
    attachment_well_formed, chunk_at, decode_chunk, record_at, ChunkDecoder, ChunkMessage,
};
pub use merge::MergedReader;

/// Largest record (a chunk, compressed or not) the reader will hold in memory.
pub const RECORD_LENGTH_LIMIT: usize = 256 * 1024 * 1024;
/// Bytes asked of the source per read.
const READ_SIZE: usize = 256 * 1024;
/// Opcode and length prefix of every MCAP record.
const RECORD_PREFIX: u64 = 9;
const MAGIC_LEN: u64 = 8;

/// Why a log could not be read at all.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("cannot open {path}: {source}")]
    Open {
        path: String,
        source: std::io::Error,
    },
    #[error("reading {name} at byte {offset}: {source}")]
    Io {
        name: String,
        offset: u64,
        source: std::io::Error,
    },
    #[error("{name} is not an MCAP file: {detail}")]
    NotMcap { name: String, detail: String },
    #[error("{name} is an MCAP file but not a circum log (profile {profile:?}, written by {library:?}; ours have profile \"circum\")")]
    Foreign {
        name: String,
        profile: String,
        library: String,
    },
    #[error("{name}: {source}")]
    Decode { name: String, source: DecodeError },
    #[error("{name}: message on {topic} is not a valid {target}: {source}")]
    Json {
        name: String,
        topic: String,
        target: &'static str,
        source: serde_json::Error,
    },
}

/// What a log says about its run (from its `circum` metadata and `mission.toml` attachment).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LogInfo {
    pub profile: String,
    pub library: String,
    pub vehicle: Option<String>,
    pub start_utc: Option<String>,
    pub start_unix_ns: Option<u64>,
    /// Rotation part: 0 for the first file of a run.
    pub part: Option<u32>,
    /// The run the log belongs to (logs older than the key have none).
    pub run_id: Option<String>,
    pub origin: Option<GeoOrigin>,
    /// The mission config as TOML text.
    pub config_toml: Option<String>,
    /// Every key of the `circum` metadata record.
    pub metadata: BTreeMap<String, String>,
}

/// One logged message.
#[derive(Debug, Clone, PartialEq)]
pub struct LogMessage {
    pub topic: Arc<str>,
    pub schema_name: Arc<str>,
    pub sequence: u32,
    /// When the executive received or produced it, ns (mission time).
    pub log_time: u64,
    /// The source's own time, ns.
    pub publish_time: u64,
    /// The JSON message.
    pub data: Vec<u8>,
}

impl LogMessage {
    pub fn log_time_s(&self) -> f64 {
        ns_to_secs(self.log_time)
    }

    pub fn publish_time_s(&self) -> f64 {
        ns_to_secs(self.publish_time)
    }

    /// Decode the JSON into any serde type.
    pub fn decode<T: DeserializeOwned>(&self) -> Result<T, serde_json::Error> {
        serde_json::from_slice(&self.data)
    }

    /// Decode into the telemetry record of its topic.
    pub fn telemetry(&self) -> Result<Telemetry, DecodeError> {
        Telemetry::decode(&self.topic, &self.data)
    }
}

/// A message as read, borrowed from its reader until the reader moves on (no copy of its data).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MessageView<'a> {
    pub topic: &'a Arc<str>,
    pub schema_name: &'a Arc<str>,
    pub sequence: u32,
    /// When the executive received or produced it, ns (mission time).
    pub log_time: u64,
    /// The source's own time, ns.
    pub publish_time: u64,
    /// The JSON message.
    pub data: &'a [u8],
}

impl MessageView<'_> {
    pub fn log_time_s(&self) -> f64 {
        ns_to_secs(self.log_time)
    }

    /// The message, copied out of the reader.
    pub fn to_message(&self) -> LogMessage {
        LogMessage {
            topic: self.topic.clone(),
            schema_name: self.schema_name.clone(),
            sequence: self.sequence,
            log_time: self.log_time,
            publish_time: self.publish_time,
            data: self.data.to_vec(),
        }
    }

    /// Decode into the telemetry record of its topic.
    pub fn telemetry(&self) -> Result<Telemetry, DecodeError> {
        Telemetry::decode(self.topic, self.data)
    }
}

/// Why a stretch of the file was skipped.
#[derive(Debug, Clone, PartialEq)]
pub enum SkipReason {
    /// The file ends inside a record (a power loss or crash while writing).
    Truncated,
    /// A whole chunk that failed to decompress or failed its CRC.
    BadChunk(String),
    /// A record the reader could not frame or parse; nothing after it can be read.
    Corrupt(String),
}

/// A stretch of the file that could not be read.
#[derive(Debug, Clone, PartialEq)]
pub struct Skipped {
    /// Byte offset where the unreadable stretch starts.
    pub offset: u64,
    /// How many bytes were skipped.
    pub bytes: u64,
    /// Top-level MCAP records skipped (a chunk counts as one; an incomplete record as one).
    pub records: u64,
    pub reason: SkipReason,
}

/// What was read from a log and what could not be.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReadReport {
    pub name: String,
    /// Bytes taken from the source.
    pub bytes_read: u64,
    /// Offset just past the last record read whole.
    pub good_bytes: u64,
    pub messages: u64,
    /// True once the file's end (footer and end magic) was read: it was closed cleanly.
    pub complete: bool,
    /// True once the data section's end was reached (all messages of the file were seen).
    pub data_end_seen: bool,
    pub skipped: Vec<Skipped>,
    /// Messages on a channel never defined (its definition was in a skipped chunk).
    pub unknown_channel_messages: u64,
}

impl ReadReport {
    /// Nothing was lost: every message of the file was read.
    pub fn is_clean(&self) -> bool {
        self.data_end_seen && self.skipped.is_empty() && self.unknown_channel_messages == 0
    }
}

impl fmt::Display for ReadReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}: {} messages, {} of {} bytes read",
            self.name, self.messages, self.good_bytes, self.bytes_read
        )?;
        if !self.complete {
            write!(f, ", not closed cleanly (no summary)")?;
        }
        for s in &self.skipped {
            let why = match &s.reason {
                SkipReason::Truncated => "file ends inside a record".to_string(),
                SkipReason::BadChunk(e) => format!("bad chunk: {e}"),
                SkipReason::Corrupt(e) => format!("unreadable record: {e}"),
            };
            write!(
                f,
                "; could not read {} bytes at offset {} ({} record{}: {why})",
                s.bytes,
                s.offset,
                s.records,
                if s.records == 1 { "" } else { "s" }
            )?;
        }
        if self.unknown_channel_messages > 0 {
            write!(
                f,
                "; {} messages on undefined channels dropped",
                self.unknown_channel_messages
            )?;
        }
        Ok(())
    }
}

struct ChannelInfo {
    topic: Arc<str>,
    schema_name: Arc<str>,
}

/// The message a reader is at.
enum Current {
    None,
    /// The message at this index of `chunk_messages`.
    Chunk(usize),
    /// A message read outside the last chunk (a top-level message, or recovered by resync).
    Owned(LogMessage),
}

/// Streams the messages of one circum log, in file order.
pub struct LogReader<R> {
    name: String,
    src: R,
    linear: LinearReader,
    /// Offset of the next top-level record.
    offset: u64,
    header_seen: bool,
    in_summary: bool,
    done: bool,
    schemas: HashMap<u16, Arc<str>>,
    /// Channel id to its index in `channel_list` (a redefined id gets a new entry).
    channels: HashMap<u16, usize>,
    channel_list: Vec<ChannelInfo>,
    /// Messages outside the last chunk, in file order (none while `chunk_messages` has any).
    pending: VecDeque<LogMessage>,
    /// The last chunk's decoder, which holds its records.
    chunk: ChunkDecoder,
    /// The last chunk's messages (with their channel's index), read up to `chunk_next`.
    chunk_messages: Vec<(ChunkMessage, usize)>,
    chunk_next: usize,
    current: Current,
    /// The top-level record being handled (kept to reuse its allocation).
    record: Vec<u8>,
    info: LogInfo,
    report: ReadReport,
    progress: Option<Arc<AtomicU64>>,
    /// The bytes read from `offset` on (the record being framed), kept so that a corrupt
    /// record can be scanned past for the next good chunk (see [`LogReader::resync`]).
    raw: Vec<u8>,
}

/// Most bytes after a corrupt record that are scanned for good chunks.
const RESYNC_LIMIT: u64 = RECORD_LENGTH_LIMIT as u64 * 4;

impl LogReader<BufReader<File>> {
    /// Open a log file and read its header and run info.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, ReadError> {
        let path = path.as_ref();
        let file = File::open(path).map_err(|source| ReadError::Open {
            path: path.display().to_string(),
            source,
        })?;
        LogReader::new(
            path.display().to_string(),
            BufReader::with_capacity(READ_SIZE, file),
        )
    }
}

impl<R: Read> LogReader<R> {
    /// Read a log from any byte source (`name` is used in messages). Reads up to the first
    /// messages, so the header and run info are known when this returns.
    pub fn new(name: impl Into<String>, src: R) -> Result<Self, ReadError> {
        let name = name.into();
        let options = LinearReaderOptions::default()
            .with_emit_chunks(true)
            .with_record_length_limit(RECORD_LENGTH_LIMIT);
        let mut reader = LogReader {
            report: ReadReport {
                name: name.clone(),
                ..ReadReport::default()
            },
            name,
            src,
            linear: LinearReader::new_with_options(options),
            offset: 0,
            raw: Vec::new(),
            header_seen: false,
            in_summary: false,
            done: false,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            channel_list: Vec::new(),
            pending: VecDeque::new(),
            chunk: ChunkDecoder::new(),
            chunk_messages: Vec::new(),
            chunk_next: 0,
            current: Current::None,
            record: Vec::new(),
            info: LogInfo::default(),
            progress: None,
        };
        // The metadata and config come right after the header, before any chunk.
        while !reader.has_queued() && reader.pump()? {}
        Ok(reader)
    }

    /// Add every byte read from now on to `counter` (shared by several readers for one bar).
    pub fn with_progress(mut self, counter: Arc<AtomicU64>) -> Self {
        counter.fetch_add(self.report.bytes_read, Ordering::Relaxed);
        self.progress = Some(counter);
        self
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn info(&self) -> &LogInfo {
        &self.info
    }

    /// What was read and skipped so far (final once `next_message` returned `None`).
    pub fn report(&self) -> &ReadReport {
        &self.report
    }

    pub fn bytes_read(&self) -> u64 {
        self.report.bytes_read
    }

    /// The next message, or `None` at the end of what could be read.
    pub fn next_message(&mut self) -> Result<Option<LogMessage>, ReadError> {
        if !self.advance()? {
            return Ok(None);
        }
        match std::mem::replace(&mut self.current, Current::None) {
            // Taken: nobody looks at it again.
            Current::Owned(m) => Ok(Some(m)),
            at_chunk => {
                self.current = at_chunk;
                Ok(self.current_at_chunk().map(|m| m.to_message()))
            }
        }
    }

    /// Moves to the next message, which [`LogReader::current`] then shows without copying it.
    /// False at the end of what could be read.
    pub fn advance(&mut self) -> Result<bool, ReadError> {
        loop {
            if self.chunk_next < self.chunk_messages.len() {
                self.current = Current::Chunk(self.chunk_next);
                self.chunk_next += 1;
                return Ok(true);
            }
            if let Some(m) = self.pending.pop_front() {
                self.current = Current::Owned(m);
                return Ok(true);
            }
            self.current = Current::None;
            if !self.pump()? {
                return Ok(false);
            }
        }
    }

    /// The message [`LogReader::advance`] moved to (none before the first, or at the end).
    pub fn current(&self) -> Option<MessageView<'_>> {
        match &self.current {
            Current::None => None,
            Current::Chunk(_) => self.current_at_chunk(),
            Current::Owned(m) => Some(MessageView {
                topic: &m.topic,
                schema_name: &m.schema_name,
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
                data: &m.data,
            }),
        }
    }

    fn current_at_chunk(&self) -> Option<MessageView<'_>> {
        let Current::Chunk(i) = self.current else {
            return None;
        };
        let (m, channel) = self.chunk_messages[i];
        let ch = &self.channel_list[channel];
        Some(MessageView {
            topic: &ch.topic,
            schema_name: &ch.schema_name,
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
            data: &self.chunk.records()[m.data_at..m.data_at + m.data_len],
        })
    }

    /// Messages read but not yet moved to.
    fn has_queued(&self) -> bool {
        self.chunk_next < self.chunk_messages.len() || !self.pending.is_empty()
    }

    /// Handle one top-level record. False once nothing more can be read.
    fn pump(&mut self) -> Result<bool, ReadError> {
        if self.done {
            return Ok(false);
        }
        loop {
            let event = match self.linear.next_event() {
                None => {
                    self.done = true;
                    self.report.complete = true;
                    self.report.good_bytes = self.offset + MAGIC_LEN;
                    return Ok(false);
                }
                Some(event) => event,
            };
            match event {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let want = need.clamp(1, READ_SIZE);
                    let buf = self.linear.insert(want);
                    let n = loop {
                        match self.src.read(buf) {
                            Ok(n) => break n,
                            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                            Err(source) => {
                                return Err(ReadError::Io {
                                    name: self.name.clone(),
                                    offset: self.report.bytes_read,
                                    source,
                                })
                            }
                        }
                    };
                    self.raw.extend_from_slice(&buf[..n]);
                    self.linear.notify_read(n);
                    self.report.bytes_read += n as u64;
                    if let Some(p) = &self.progress {
                        p.fetch_add(n as u64, Ordering::Relaxed);
                    }
                }
                Ok(LinearReadEvent::Record { opcode, data }) => {
                    let start = if self.header_seen {
                        self.offset
                    } else {
                        MAGIC_LEN
                    };
                    let len = data.len() as u64;
                    self.offset = start + RECORD_PREFIX + len;
                    // Copy out so the linear reader's buffer is free for the next read.
                    let mut record = std::mem::take(&mut self.record);
                    record.clear();
                    record.extend_from_slice(data);
                    // Keep only the bytes past this record.
                    let raw_start = self.report.bytes_read - self.raw.len() as u64;
                    let done = (self.offset.saturating_sub(raw_start) as usize).min(self.raw.len());
                    self.raw.drain(..done);
                    let handled = self.handle_record(opcode, &record, start);
                    self.record = record;
                    handled?;
                    self.report.good_bytes = self.offset;
                    return Ok(true);
                }
                Err(err) => {
                    if !self.header_seen {
                        return Err(self.not_mcap(&err));
                    }
                    let reason = match err {
                        mcap::McapError::UnexpectedEof => SkipReason::Truncated,
                        other => SkipReason::Corrupt(other.to_string()),
                    };
                    let bytes = self.report.bytes_read.saturating_sub(self.offset);
                    // Ending cleanly between records (a crash between chunks) loses nothing.
                    if bytes > 0 || reason != SkipReason::Truncated {
                        self.done = true;
                        return self.resync(reason);
                    }
                    self.done = true;
                    return Ok(false);
                }
            }
        }
    }

    /// A record could not be framed at `offset`: scan what follows for chunks whose CRC checks
    /// and read those, reporting each unreadable stretch. True if messages were recovered.
    fn resync(&mut self, reason: SkipReason) -> Result<bool, ReadError> {
        let raw_start = self.report.bytes_read - self.raw.len() as u64;
        let mut bytes = std::mem::take(&mut self.raw);
        let from = (self.offset.saturating_sub(raw_start) as usize).min(bytes.len());
        bytes.drain(..from);
        let base = self.offset;
        let mut rest = Vec::new();
        let limit = RESYNC_LIMIT.saturating_sub(bytes.len() as u64);
        let n = (&mut self.src)
            .take(limit)
            .read_to_end(&mut rest)
            .map_err(|source| ReadError::Io {
                name: self.name.clone(),
                offset: self.report.bytes_read,
                source,
            })?;
        self.report.bytes_read += n as u64;
        if let Some(p) = &self.progress {
            p.fetch_add(n as u64, Ordering::Relaxed);
        }
        bytes.extend_from_slice(&rest);
        drop(rest);
        let before = self.report.messages;
        // A finished file's summary repeats every schema and channel: learn them first, so the
        // messages of chunks after a lost one still have their channels.
        self.summary_channels(&bytes, base);
        // The stretch not read yet: from `gap` (relative to `base`), for `reason`.
        let mut gap = 0usize;
        let mut gap_reason = reason;
        let mut at = 1usize;
        while at + RECORD_PREFIX as usize <= bytes.len() {
            let Some(len) = chunk_at(&bytes, at) else {
                at += 1;
                continue;
            };
            let body = &bytes[at + RECORD_PREFIX as usize..at + RECORD_PREFIX as usize + len];
            let Ok(records) = decode_chunk(body) else {
                at += 1;
                continue;
            };
            self.report.skipped.push(Skipped {
                offset: base + gap as u64,
                bytes: (at - gap) as u64,
                records: 1,
                reason: gap_reason.clone(),
            });
            for record in records {
                self.apply(record);
            }
            at += RECORD_PREFIX as usize + len;
            // The chunk's message indexes follow it: nothing lost there.
            while let Some(n) = record_at(&bytes, at, op::MESSAGE_INDEX) {
                at += RECORD_PREFIX as usize + n;
            }
            gap = at;
            gap_reason = SkipReason::Corrupt("no chunk whose CRC checks".into());
            self.report.good_bytes = base + at as u64;
        }
        if gap < bytes.len() {
            self.report.skipped.push(Skipped {
                offset: base + gap as u64,
                bytes: (bytes.len() - gap) as u64,
                records: 1,
                reason: gap_reason,
            });
        }
        Ok(self.report.messages > before)
    }

    /// Applies the schema and channel records of the summary section, found from the footer at
    /// the end of `bytes` (which start at file offset `base`).
    fn summary_channels(&mut self, bytes: &[u8], base: u64) {
        const FOOTER: usize = RECORD_PREFIX as usize + 20 + MAGIC_LEN as usize;
        let Some(footer) = bytes.len().checked_sub(FOOTER) else {
            return;
        };
        if bytes[footer] != op::FOOTER {
            return;
        }
        let Some(start) = bytes
            .get(footer + 9..footer + 17)
            .and_then(|b| b.try_into().ok())
            .map(u64::from_le_bytes)
        else {
            return;
        };
        let Some(mut at) = start.checked_sub(base).map(|a| a as usize) else {
            return;
        };
        while at < footer {
            let Some(len) = record_at(bytes, at, bytes[at]) else {
                return;
            };
            let opcode = bytes[at];
            let body = &bytes[at + RECORD_PREFIX as usize..at + RECORD_PREFIX as usize + len];
            if matches!(opcode, op::SCHEMA | op::CHANNEL) {
                if let Ok(record) = mcap::parse_record(opcode, body) {
                    let record = record.into_owned();
                    self.apply(record);
                }
            }
            at += RECORD_PREFIX as usize + len;
        }
    }

    fn not_mcap(&self, err: &mcap::McapError) -> ReadError {
        let detail = match err {
            mcap::McapError::BadMagic => "it does not start with the MCAP magic bytes".to_string(),
            mcap::McapError::UnexpectedEof => format!(
                "it ends after {} bytes, before its header record",
                self.report.bytes_read
            ),
            other => format!("its header cannot be read: {other}"),
        };
        ReadError::NotMcap {
            name: self.name.clone(),
            detail,
        }
    }

    fn handle_record(&mut self, opcode: u8, data: &[u8], start: u64) -> Result<(), ReadError> {
        if !self.header_seen {
            if opcode != op::HEADER {
                return Err(ReadError::NotMcap {
                    name: self.name.clone(),
                    detail: format!("its first record has opcode {opcode:#04x}, not a header"),
                });
            }
            let header = match mcap::parse_record(opcode, data) {
                Ok(McapRecord::Header(h)) => h,
                Ok(_) | Err(_) => {
                    return Err(ReadError::NotMcap {
                        name: self.name.clone(),
                        detail: "its header record cannot be parsed".into(),
                    })
                }
            };
            if header.profile != PROFILE {
                return Err(ReadError::Foreign {
                    name: self.name.clone(),
                    profile: header.profile,
                    library: header.library,
                });
            }
            self.info.profile = header.profile;
            self.info.library = header.library;
            self.header_seen = true;
            return Ok(());
        }
        match opcode {
            op::DATA_END => {
                self.in_summary = true;
                self.report.data_end_seen = true;
            }
            // The summary repeats schemas and channels already seen in the data section.
            _ if self.in_summary => {}
            op::CHUNK => self.handle_chunk(data, start),
            op::ATTACHMENT if !attachment_well_formed(data) => {
                self.skip_record(start, data.len(), "malformed attachment record".into())
            }
            op::SCHEMA | op::CHANNEL | op::MESSAGE | op::METADATA | op::ATTACHMENT => {
                match mcap::parse_record(opcode, data) {
                    Ok(record) => self.apply(record),
                    Err(e) => self.skip_record(start, data.len(), e.to_string()),
                }
            }
            // Message indexes, private records: nothing for us.
            _ => {}
        }
        Ok(())
    }

    /// A whole record that did not parse: skip it and go on.
    fn skip_record(&mut self, start: u64, len: usize, why: String) {
        self.report.skipped.push(Skipped {
            offset: start,
            bytes: RECORD_PREFIX + len as u64,
            records: 1,
            reason: SkipReason::Corrupt(why),
        });
    }

    /// Decode a whole chunk; apply its records only if all of it (and its CRC) is good. Its
    /// messages stay in the decoder's buffer, read in place by [`LogReader::current`].
    fn handle_chunk(&mut self, data: &[u8], start: u64) {
        if let Err(e) = self.chunk.decode(data) {
            self.report.skipped.push(Skipped {
                offset: start,
                bytes: RECORD_PREFIX + data.len() as u64,
                records: 1,
                reason: SkipReason::BadChunk(e),
            });
            return;
        }
        self.chunk_messages.clear();
        self.chunk_next = 0;
        let chunk = std::mem::replace(&mut self.chunk, ChunkDecoder::new());
        for (opcode, body, len) in chunk.each_record() {
            if opcode == op::MESSAGE {
                let m = chunk.message(body, len);
                match self.channels.get(&m.channel_id) {
                    Some(&channel) => {
                        self.report.messages += 1;
                        self.chunk_messages.push((m, channel));
                    }
                    None => self.report.unknown_channel_messages += 1,
                }
            } else if let Ok(record) =
                mcap::parse_record(opcode, &chunk.records()[body..body + len])
            {
                self.apply(record);
            }
        }
        self.chunk = chunk;
    }

    fn apply(&mut self, record: McapRecord<'_>) {
        match record {
            McapRecord::Schema { header, .. } => {
                self.schemas.insert(header.id, header.name.into());
            }
            McapRecord::Channel(c) => {
                let schema_name = self
                    .schemas
                    .get(&c.schema_id)
                    .cloned()
                    .unwrap_or_else(|| Arc::from(""));
                self.channels.insert(c.id, self.channel_list.len());
                self.channel_list.push(ChannelInfo {
                    topic: c.topic.into(),
                    schema_name,
                });
            }
            McapRecord::Message { header, data } => match self.channels.get(&header.channel_id) {
                Some(&ch) => {
                    let ch = &self.channel_list[ch];
                    self.report.messages += 1;
                    self.pending.push_back(LogMessage {
                        topic: ch.topic.clone(),
                        schema_name: ch.schema_name.clone(),
                        sequence: header.sequence,
                        log_time: header.log_time,
                        publish_time: header.publish_time,
                        data: data.into_owned(),
                    });
                }
                None => self.report.unknown_channel_messages += 1,
            },
            McapRecord::Metadata(m) if m.name == METADATA_NAME => self.read_metadata(m.metadata),
            McapRecord::Attachment { header, data, .. } if header.name == CONFIG_ATTACHMENT => {
                self.info.config_toml = Some(String::from_utf8_lossy(&data).into_owned());
            }
            _ => {}
        }
    }

    fn read_metadata(&mut self, m: BTreeMap<String, String>) {
        let get = |k: &str| m.get(k).cloned();
        let num = |k: &str| m.get(k).and_then(|v| v.parse::<f64>().ok());
        self.info.vehicle = get(keys::VEHICLE);
        self.info.start_utc = get(keys::START_UTC);
        self.info.start_unix_ns = m.get(keys::START_UNIX_NS).and_then(|v| v.parse().ok());
        self.info.part = m.get(keys::PART).and_then(|v| v.parse().ok());
        self.info.run_id = get(keys::RUN_ID);
        self.info.origin = match (
            num(keys::ORIGIN_LAT_DEG),
            num(keys::ORIGIN_LON_DEG),
            num(keys::ORIGIN_ALT_M),
        ) {
            (Some(lat_deg), Some(lon_deg), Some(alt_m)) => Some(GeoOrigin {
                lat_deg,
                lon_deg,
                alt_m,
            }),
            _ => None,
        };
        self.info.metadata = m;
    }
}

impl<R: Read> Iterator for LogReader<R> {
    type Item = Result<LogMessage, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        self.next_message().transpose()
    }
}

/// Read a whole log into memory (for tests and small files): info, messages, report.
pub fn read_all(
    path: impl AsRef<Path>,
) -> Result<(LogInfo, Vec<LogMessage>, ReadReport), ReadError> {
    let mut reader = LogReader::open(path)?;
    let mut messages = Vec::new();
    while let Some(m) = reader.next_message()? {
        messages.push(m);
    }
    Ok((reader.info.clone(), messages, reader.report.clone()))
}
