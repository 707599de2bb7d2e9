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
use crate::write::Geodetic;
use mcap::sans_io::{LinearReader, LinearReaderOptions};
use serde::de::DeserializeOwned;

mod chunk;
mod lz4_frame;
mod merge;
mod records;
mod resync;

use chunk::{ChunkDecoder, ChunkMessage};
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
    pub origin: Option<Geodetic>,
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
