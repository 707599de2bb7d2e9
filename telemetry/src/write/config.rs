//! The `[log]` section: where and how a run's log is written, and the sizes a mission may set.

use std::path::PathBuf;

use message_text::Num;
use serde::{Deserialize, Serialize};

/// Chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LogCompression {
    None,
    Lz4,
    Zstd,
}

/// Where and how the log is written (the `[log]` section of a mission config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LogConfig {
    /// Directory for the run's files (created if missing).
    pub dir: PathBuf,
    /// A file reaching this size is finished and the next part begun.
    pub max_file_bytes: u64,
    /// A chunk is closed (written whole) when its records reach this many bytes.
    pub chunk_bytes: u64,
    /// A chunk is closed and the file synced when its first record is this old, s.
    pub flush_interval_s: f64,
    /// `fsync` on every timer flush (power-cut safety); off only for benchmarks.
    pub sync: bool,
    /// lz4 by default: a chunk closed every half second holds a couple of kB, which zstd shrinks
    /// only a third more (the demo's log: 4.6 against 6.2 kB per mission s) while costing more to
    /// write and about 1.5x as much to read, its entropy tables rebuilt for every chunk.
    pub compression: LogCompression,
}

impl Default for LogConfig {
    fn default() -> Self {
        LogConfig {
            dir: PathBuf::from("logs"),
            max_file_bytes: 256 * 1024 * 1024,
            chunk_bytes: 256 * 1024,
            flush_interval_s: 0.5,
            sync: true,
            compression: LogCompression::Lz4,
        }
    }
}

/// Smallest `max_file_bytes` a config may set: each file repeats the header, the metadata and
/// the mission's attachment, so smaller parts would be mostly that (`max_file_bytes = 1` made
/// one file per chunk).
pub const MIN_FILE_BYTES: u64 = 1 << 20;
/// Smallest `chunk_bytes` a config may set: a chunk per record would multiply the file by its
/// framing.
pub const MIN_CHUNK_BYTES: u64 = 1 << 10;
/// Largest `chunk_bytes` a config may set: the open chunk is held in memory.
pub const MAX_CHUNK_BYTES: u64 = 64 << 20;

impl LogConfig {
    /// The sizes a mission file may give, each bounded (`key: why`, the key as in `[log]`).
    /// The writer itself takes any positive sizes (tests rotate small files).
    pub fn validate(&self) -> Result<(), String> {
        if !(self.flush_interval_s.is_finite() && self.flush_interval_s > 0.0) {
            return Err(format!(
                "flush_interval_s = {} must be > 0",
                Num(self.flush_interval_s)
            ));
        }
        if !(MIN_CHUNK_BYTES..=MAX_CHUNK_BYTES).contains(&self.chunk_bytes) {
            return Err(format!(
                "chunk_bytes = {} must be in [{MIN_CHUNK_BYTES}, {MAX_CHUNK_BYTES}] (1 kiB to 64 MiB: the open chunk is held in memory)",
                self.chunk_bytes
            ));
        }
        let least = MIN_FILE_BYTES.max(self.chunk_bytes);
        if self.max_file_bytes < least {
            return Err(format!(
                "max_file_bytes = {} must be at least {least} (1 MiB and chunk_bytes = {}): each part repeats the header, metadata and mission",
                self.max_file_bytes, self.chunk_bytes
            ));
        }
        Ok(())
    }
}
