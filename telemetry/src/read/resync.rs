//! Recovery past a record that cannot be framed: the rest of the file scanned for chunks whose
//! CRC checks, each unreadable stretch reported.

use std::io::Read;
use std::sync::atomic::Ordering;

use mcap::records::op;

use super::chunk::{chunk_at, decode_chunk, record_at};
use super::{LogReader, ReadError, SkipReason, Skipped, MAGIC_LEN, RECORD_PREFIX, RESYNC_LIMIT};

impl<R: Read> LogReader<R> {
    /// A record could not be framed at `offset`: scan what follows for chunks whose CRC checks
    /// and read those, reporting each unreadable stretch. True if messages were recovered.
    pub(super) fn resync(&mut self, reason: SkipReason) -> Result<bool, ReadError> {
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
}
