//! The MCAP log writer: one file per run, JSON messages with generated `jsonschema` schemas,
//! crash-safe (no-seek, small chunks written whole, flushed on a timer), rotated by size.
//!
//! Crash safety: the mcap crate's default seekable writer streams a chunk into the file and
//! patches its header at the end, so a crash leaves a chunk no reader can use. Here the writer
//! runs in no-seek mode: each chunk is built in memory and written whole when it is closed, which
//! happens when it reaches `chunk_bytes` or is `flush_interval_s` old (checked on every write and
//! by [`LogWriter::maybe_flush`], which the caller runs on a timer). A timer flush also `fsync`s,
//! so a SIGKILL or a power cut loses only the open chunk: at most `flush_interval_s` of records.
//!
//! Every file (also each rotated part) starts with a `circum` metadata record (vehicle, start
//! time, ENU origin, part number) and the mission config as the attachment `mission.toml`, so a
//! log, or any part of it, explains itself. `finish` writes the summary and indexes.

mod config;
mod run;
mod utc;

pub use config::{LogCompression, LogConfig, MAX_CHUNK_BYTES, MIN_CHUNK_BYTES, MIN_FILE_BYTES};
pub use run::{epoch_run_id, new_run_id, Geodetic, RunInfo};
pub use utc::{utc_compact, utc_rfc3339};

use std::collections::{BTreeMap, HashMap};
use std::fs::{File, OpenOptions};
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use mcap::records::{MessageHeader, Metadata};
use mcap::write::NoSeek;
use message_text::Num;

use crate::record::{secs_to_ns, Record, Telemetry};

/// MCAP header profile of circum logs (the reader refuses files without it).
pub const PROFILE: &str = "circum";
/// Name of the metadata record that describes the run.
pub const METADATA_NAME: &str = "circum";
/// Name of the attachment holding the mission config (TOML text).
pub const CONFIG_ATTACHMENT: &str = "mission.toml";
/// Version of the log layout, in the metadata key `format_version`.
pub const FORMAT_VERSION: &str = "1";

/// Metadata keys (all values are strings).
pub mod keys {
    pub const FORMAT_VERSION: &str = "format_version";
    pub const VEHICLE: &str = "vehicle";
    pub const START_UTC: &str = "start_utc";
    pub const START_UNIX_NS: &str = "start_unix_ns";
    pub const PART: &str = "part";
    pub const ORIGIN_LAT_DEG: &str = "origin_lat_deg";
    pub const ORIGIN_LON_DEG: &str = "origin_lon_deg";
    pub const ORIGIN_ALT_M: &str = "origin_alt_m";
    pub const SOFTWARE: &str = "software";
    pub const RUN_ID: &str = "run_id";
}

/// Runs may start in the same second: the name takes a suffix `-1`, `-2`, ... up to this many.
const MAX_NAME_SUFFIX: u32 = 1000;

/// A log file created (exclusively, empty) before its writer: a run opens it before it connects
/// to anything, so it fails at once when the log cannot be written. Dropped unused, it removes
/// the empty file, so a failed start leaves nothing behind.
#[derive(Debug)]
pub struct LogFile {
    path: PathBuf,
    stem: String,
    file: Option<File>,
}

impl LogFile {
    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for LogFile {
    fn drop(&mut self) {
        if self.file.take().is_some() {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// Why the log could not be written.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    #[error("bad log config: {0}")]
    Config(String),
    #[error("vehicle id {0:?} cannot name a log file: use letters, digits, '-', '_' or '.'")]
    BadVehicleId(String),
    #[error("run start time is before 1970")]
    StartBeforeEpoch,
    #[error("cannot create log directory {dir}: {source}")]
    CreateDir {
        dir: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot create a log file in {dir}: {tried} names for {stem} are taken")]
    NamesTaken {
        dir: PathBuf,
        stem: String,
        tried: u32,
    },
    #[error("cannot create log file {path}: {source}")]
    CreateFile {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("log file {path} was deleted while it was written (its directory removed?): nothing written from now on would be kept")]
    Deleted { path: PathBuf },
    #[error("writing log file {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("writing log file {path}: {source}")]
    Mcap {
        path: PathBuf,
        source: mcap::McapError,
    },
    #[error("no log file is open (opening the next part failed earlier)")]
    NoOpenFile,
    #[error("time {} s cannot be a log time (must be finite and >= 0)", Num(*.t))]
    BadTime { t: f64 },
    #[error("cannot serialize a {schema} record: {source}")]
    Serialize {
        schema: &'static str,
        source: serde_json::Error,
    },
}

/// What a finished log wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct LogSummary {
    /// Every file of the run, in order.
    pub files: Vec<PathBuf>,
    /// Messages written, all files.
    pub messages: u64,
    /// Messages per topic, all files.
    pub per_topic: BTreeMap<String, u64>,
}

type McapFile = mcap::Writer<NoSeek<BufWriter<File>>>;

/// One open file of the run.
struct Part {
    path: PathBuf,
    mcap: McapFile,
    /// A second handle on the same file, to `fsync` and to read its length.
    sync_handle: File,
    schemas: HashMap<&'static str, u16>,
    channels: HashMap<&'static str, u16>,
}

/// The run's MCAP log. See the module docs for the crash-safety rules.
pub struct LogWriter {
    config: LogConfig,
    run: RunInfo,
    /// File name stem: `{vehicle}_{YYYYmmddTHHMMSSZ}`.
    stem: String,
    part: Option<Part>,
    part_index: u32,
    files: Vec<PathBuf>,
    /// Generated schemas, kept across parts.
    schema_json: HashMap<&'static str, Vec<u8>>,
    sequences: HashMap<&'static str, u32>,
    per_topic: BTreeMap<String, u64>,
    messages: u64,
    /// Approximate uncompressed bytes in the open chunk.
    open_chunk_bytes: u64,
    /// Log time of the first record in the open chunk, s.
    open_chunk_since: Option<f64>,
    json: Vec<u8>,
    /// The reserved first file, until the first part opens it.
    first: Option<(PathBuf, File)>,
}

impl LogWriter {
    /// Checks the config and the vehicle id, creates the directory and, exclusively, the run's
    /// first file `dir/{vehicle}_{YYYYmmddTHHMMSSZ}.mcap` (with a suffix `-N` when a run of the
    /// same second has the name). [`LogWriter::create_in`] writes into it.
    pub fn reserve(
        config: &LogConfig,
        vehicle: &str,
        start: SystemTime,
    ) -> Result<LogFile, LogError> {
        if !(config.flush_interval_s.is_finite() && config.flush_interval_s > 0.0) {
            return Err(LogError::Config(format!(
                "flush_interval_s = {} must be > 0",
                Num(config.flush_interval_s)
            )));
        }
        if config.chunk_bytes == 0 || config.max_file_bytes == 0 {
            return Err(LogError::Config(format!(
                "chunk_bytes = {} and max_file_bytes = {} must be > 0",
                config.chunk_bytes, config.max_file_bytes
            )));
        }
        let id_ok = |c: char| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.');
        if vehicle.is_empty() || vehicle.starts_with('.') || !vehicle.chars().all(id_ok) {
            return Err(LogError::BadVehicleId(vehicle.to_string()));
        }
        let start = start
            .duration_since(UNIX_EPOCH)
            .map_err(|_| LogError::StartBeforeEpoch)?;
        std::fs::create_dir_all(&config.dir).map_err(|source| LogError::CreateDir {
            dir: config.dir.clone(),
            source,
        })?;
        let base = format!("{}_{}", vehicle, utc_compact(start.as_secs()));
        for n in 0..MAX_NAME_SUFFIX {
            let stem = if n == 0 {
                base.clone()
            } else {
                format!("{base}-{n}")
            };
            let path = config.dir.join(format!("{stem}.mcap"));
            match OpenOptions::new().write(true).create_new(true).open(&path) {
                Ok(file) => {
                    return Ok(LogFile {
                        path,
                        stem,
                        file: Some(file),
                    })
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
                Err(source) => return Err(LogError::CreateFile { path, source }),
            }
        }
        Err(LogError::NamesTaken {
            dir: config.dir.clone(),
            stem: base,
            tried: MAX_NAME_SUFFIX,
        })
    }

    /// Start the run's log: [`LogWriter::reserve`], then [`LogWriter::create_in`].
    pub fn create(config: LogConfig, run: RunInfo) -> Result<LogWriter, LogError> {
        let file = Self::reserve(&config, &run.vehicle, run.start)?;
        Self::create_in(file, config, run)
    }

    /// Start the run's log in a file [`LogWriter::reserve`] made, with its metadata.
    pub fn create_in(
        mut file: LogFile,
        config: LogConfig,
        run: RunInfo,
    ) -> Result<LogWriter, LogError> {
        run.start
            .duration_since(UNIX_EPOCH)
            .map_err(|_| LogError::StartBeforeEpoch)?;
        let stem = file.stem.clone();
        let first = file.file.take().map(|f| (file.path.clone(), f));
        let mut writer = LogWriter {
            config,
            run,
            stem,
            part: None,
            part_index: 0,
            files: Vec::new(),
            schema_json: HashMap::new(),
            sequences: HashMap::new(),
            per_topic: BTreeMap::new(),
            messages: 0,
            open_chunk_bytes: 0,
            open_chunk_since: None,
            json: Vec::with_capacity(1024),
            first,
        };
        if let Err(e) = writer.open_part() {
            // Nothing usable was written: leave no stub behind.
            let _ = std::fs::remove_file(&file.path);
            return Err(e);
        }
        Ok(writer)
    }

    /// Log `record` on its topic. `log_time` is when the executive received or produced it,
    /// `publish_time` the source's own time (both mission seconds). Closes the chunk if it is
    /// full or older than the flush interval.
    pub fn write<R: Record>(
        &mut self,
        log_time: f64,
        publish_time: f64,
        record: &R,
    ) -> Result<(), LogError> {
        let log_ns = checked_ns(log_time)?;
        let publish_ns = checked_ns(publish_time)?;
        self.json.clear();
        serde_json::to_writer(&mut self.json, record).map_err(|source| LogError::Serialize {
            schema: R::SCHEMA_NAME,
            source,
        })?;
        let topic = record.topic();
        let channel_id = self.channel_for::<R>(topic)?;
        let sequence = self.sequences.entry(topic).or_insert(0);
        *sequence = sequence.wrapping_add(1);
        let header = MessageHeader {
            channel_id,
            sequence: *sequence,
            log_time: log_ns,
            publish_time: publish_ns,
        };
        let part = self.part.as_mut().ok_or(LogError::NoOpenFile)?;
        let path = &part.path;
        part.mcap
            .write_to_known_channel(&header, &self.json)
            .map_err(|source| LogError::Mcap {
                path: path.clone(),
                source,
            })?;
        self.messages += 1;
        match self.per_topic.get_mut(topic) {
            Some(n) => *n += 1,
            None => {
                self.per_topic.insert(topic.to_string(), 1);
            }
        }
        // Message record: opcode, length, channel, sequence, two times, data.
        self.open_chunk_bytes += 9 + 22 + self.json.len() as u64;
        self.open_chunk_since.get_or_insert(log_time);
        if self.open_chunk_bytes >= self.config.chunk_bytes {
            self.close_chunk(false)?;
        } else {
            self.maybe_flush(log_time)?;
        }
        Ok(())
    }

    /// Log any telemetry record on its topic (see [`LogWriter::write`]).
    pub fn write_telemetry(
        &mut self,
        log_time: f64,
        publish_time: f64,
        record: &Telemetry,
    ) -> Result<(), LogError> {
        let (l, p) = (log_time, publish_time);
        match record {
            Telemetry::FrontseatSentence(r) => self.write(l, p, r),
            Telemetry::LocationFix(r) => self.write(l, p, r),
            Telemetry::EnuFix(r) => self.write(l, p, r),
            Telemetry::CompassHeading(r) => self.write(l, p, r),
            Telemetry::PoseInFrame(r) => self.write(l, p, r),
            Telemetry::MotionEstimate(r) => self.write(l, p, r),
            Telemetry::ControlState(r) => self.write(l, p, r),
            Telemetry::Command(r) => self.write(l, p, r),
            Telemetry::PeerReport(r) => self.write(l, p, r),
            Telemetry::TargetSet(r) => self.write(l, p, r),
            Telemetry::LinkState(r) => self.write(l, p, r),
            Telemetry::LinkCounters(r) => self.write(l, p, r),
            Telemetry::LogEvent(r) => self.write(l, p, r),
            Telemetry::Condition(r) => self.write(l, p, r),
            Telemetry::FrontseatState(r) => self.write(l, p, r),
            Telemetry::Truth(r) => self.write(l, p, r),
            Telemetry::ReceiverLine(r) => self.write(l, p, r),
            Telemetry::TagDetection(r) => self.write(l, p, r),
            Telemetry::TrackerEstimate(r) => self.write(l, p, r),
            Telemetry::TrackerState(r) => self.write(l, p, r),
            Telemetry::PointCloud(r) => self.write(l, p, r),
            Telemetry::AnimalTruth(r) => self.write(l, p, r),
        }
    }

    /// Log `record` with publish time = log time.
    pub fn write_now<R: Record>(&mut self, now: f64, record: &R) -> Result<(), LogError> {
        self.write(now, now, record)
    }

    /// Close and `fsync` the open chunk if its first record is at least the flush interval old
    /// at `now` (mission seconds). Call this on a timer (e.g. every 0.1 s). True if it flushed.
    pub fn maybe_flush(&mut self, now: f64) -> Result<bool, LogError> {
        match self.open_chunk_since {
            Some(since) if now - since >= self.config.flush_interval_s => {
                self.close_chunk(true)?;
                Ok(true)
            }
            _ => Ok(false),
        }
    }

    /// Close the open chunk (if any), write it to the file and `fsync` (if configured).
    pub fn flush(&mut self) -> Result<(), LogError> {
        self.close_chunk(true)
    }

    /// Finish the current file with its summary and indexes, and return what the run wrote.
    pub fn finish(mut self) -> Result<LogSummary, LogError> {
        self.finish_part()?;
        Ok(LogSummary {
            files: std::mem::take(&mut self.files),
            messages: self.messages,
            per_topic: std::mem::take(&mut self.per_topic),
        })
    }

    /// The file being written.
    pub fn current_path(&self) -> Option<&Path> {
        self.part.as_ref().map(|p| p.path.as_path())
    }

    /// Every file of the run so far, in order.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    fn part_mut(&mut self) -> Result<&mut Part, LogError> {
        // A part is open from `create` on, unless opening the next part failed.
        self.part.as_mut().ok_or(LogError::NoOpenFile)
    }

    fn channel_for<R: Record>(&mut self, topic: &'static str) -> Result<u16, LogError> {
        if let Some(&id) = self.part_mut()?.channels.get(topic) {
            return Ok(id);
        }
        let schema = self
            .schema_json
            .entry(R::SCHEMA_NAME)
            .or_insert_with(|| R::schema_json().to_string().into_bytes())
            .clone();
        let part = self.part.as_mut().ok_or(LogError::NoOpenFile)?;
        let mcap_err = |source| LogError::Mcap {
            path: part.path.clone(),
            source,
        };
        let schema_id = match part.schemas.get(R::SCHEMA_NAME) {
            Some(&id) => id,
            None => {
                let id = part
                    .mcap
                    .add_schema(R::SCHEMA_NAME, "jsonschema", &schema)
                    .map_err(mcap_err)?;
                part.schemas.insert(R::SCHEMA_NAME, id);
                self.open_chunk_bytes += schema.len() as u64 + 64;
                id
            }
        };
        let id = part
            .mcap
            .add_channel(schema_id, topic, "json", &BTreeMap::new())
            .map_err(|source| LogError::Mcap {
                path: part.path.clone(),
                source,
            })?;
        part.channels.insert(topic, id);
        self.open_chunk_bytes += topic.len() as u64 + 64;
        Ok(id)
    }

    /// Write the open chunk whole; with `sync`, also `fsync`. Rotates a file grown too big.
    fn close_chunk(&mut self, sync: bool) -> Result<(), LogError> {
        let do_sync = sync && self.config.sync;
        let part = self.part_mut()?;
        part.mcap.flush().map_err(|source| LogError::Mcap {
            path: part.path.clone(),
            source,
        })?;
        if do_sync {
            part.sync_handle
                .sync_data()
                .map_err(|source| LogError::Io {
                    path: part.path.clone(),
                    source,
                })?;
        }
        let meta = part.sync_handle.metadata().map_err(|source| LogError::Io {
            path: part.path.clone(),
            source,
        })?;
        // An open file with no name left: every later write would go nowhere a reader can find.
        #[cfg(unix)]
        if std::os::unix::fs::MetadataExt::nlink(&meta) == 0 {
            return Err(LogError::Deleted {
                path: part.path.clone(),
            });
        }
        let len = meta.len();
        self.open_chunk_bytes = 0;
        self.open_chunk_since = None;
        if len >= self.config.max_file_bytes {
            self.finish_part()?;
            self.part_index += 1;
            self.open_part()?;
        }
        Ok(())
    }

    fn finish_part(&mut self) -> Result<(), LogError> {
        let Some(mut part) = self.part.take() else {
            return Ok(());
        };
        let path = part.path.clone();
        part.mcap.finish().map_err(|source| LogError::Mcap {
            path: path.clone(),
            source,
        })?;
        let mut inner = part.mcap.into_inner().into_inner();
        std::io::Write::flush(&mut inner).map_err(|source| LogError::Io {
            path: path.clone(),
            source,
        })?;
        if self.config.sync {
            part.sync_handle
                .sync_all()
                .map_err(|source| LogError::Io { path, source })?;
        }
        self.open_chunk_bytes = 0;
        self.open_chunk_since = None;
        Ok(())
    }

    fn open_part(&mut self) -> Result<(), LogError> {
        let (path, file) = match self.first.take() {
            Some(first) => first,
            None => {
                let name = format!("{}_{:03}.mcap", self.stem, self.part_index);
                let path = self.config.dir.join(name);
                let file = OpenOptions::new()
                    .write(true)
                    .create_new(true)
                    .open(&path)
                    .map_err(|source| LogError::CreateFile {
                        path: path.clone(),
                        source,
                    })?;
                (path, file)
            }
        };
        let io_err = |source| LogError::Io {
            path: path.clone(),
            source,
        };
        let sync_handle = file.try_clone().map_err(io_err)?;
        let compression = match self.config.compression {
            LogCompression::None => None,
            LogCompression::Lz4 => Some(mcap::Compression::Lz4),
            LogCompression::Zstd => Some(mcap::Compression::Zstd),
        };
        let options = mcap::WriteOptions::new()
            .profile(PROFILE)
            .library(concat!("circum/", env!("CARGO_PKG_VERSION")))
            .compression(compression)
            // We close chunks ourselves (size and age), so the crate never splits one.
            .chunk_size(None)
            .disable_seeking(true)
            // One thread: chunks are small and the machine's cores belong to the control loop.
            .compression_threads(0);
        let mcap_err = |source| LogError::Mcap {
            path: path.clone(),
            source,
        };
        let mut mcap = options
            .create(NoSeek::new(BufWriter::with_capacity(64 * 1024, file)))
            .map_err(mcap_err)?;
        let start_ns = self
            .run
            .start
            .duration_since(UNIX_EPOCH)
            .map_err(|_| LogError::StartBeforeEpoch)?
            .as_nanos() as u64;
        mcap.write_metadata(&Metadata {
            name: METADATA_NAME.into(),
            metadata: self.metadata(start_ns),
        })
        .map_err(mcap_err)?;
        mcap.attach(&mcap::Attachment {
            log_time: start_ns,
            create_time: start_ns,
            name: CONFIG_ATTACHMENT.into(),
            media_type: "application/toml".into(),
            data: self.run.config_toml.as_bytes().into(),
        })
        .map_err(mcap_err)?;
        mcap.flush().map_err(mcap_err)?;
        if self.config.sync {
            sync_handle.sync_all().map_err(io_err)?;
        }
        self.files.push(path.clone());
        self.part = Some(Part {
            path,
            mcap,
            sync_handle,
            schemas: HashMap::new(),
            channels: HashMap::new(),
        });
        Ok(())
    }

    fn metadata(&self, start_ns: u64) -> BTreeMap<String, String> {
        let o = self.run.origin;
        [
            (keys::FORMAT_VERSION, FORMAT_VERSION.to_string()),
            (keys::VEHICLE, self.run.vehicle.clone()),
            (keys::START_UTC, utc_rfc3339(start_ns / 1_000_000_000)),
            (keys::START_UNIX_NS, start_ns.to_string()),
            (keys::PART, self.part_index.to_string()),
            (keys::RUN_ID, self.run.run_id.clone()),
            // `{:?}` prints the shortest text that parses back to the same f64.
            (keys::ORIGIN_LAT_DEG, format!("{:?}", o.lat_deg)),
            (keys::ORIGIN_LON_DEG, format!("{:?}", o.lon_deg)),
            (keys::ORIGIN_ALT_M, format!("{:?}", o.alt_m)),
            (
                keys::SOFTWARE,
                concat!("circum ", env!("CARGO_PKG_VERSION")).to_string(),
            ),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect()
    }
}

fn checked_ns(t: f64) -> Result<u64, LogError> {
    if t.is_finite() && t >= 0.0 {
        Ok(secs_to_ns(t))
    } else {
        Err(LogError::BadTime { t })
    }
}
