//! The reader's walk over a log's top-level records: framing each from the source, the header
//! checked, whole chunks decoded, and schemas, channels, messages, metadata and the config
//! applied.

use std::collections::BTreeMap;
use std::io::Read;
use std::sync::atomic::Ordering;
use std::sync::Arc;

use mcap::records::{op, Record as McapRecord};
use mcap::sans_io::LinearReadEvent;

use super::chunk::{attachment_well_formed, ChunkDecoder};
use super::{
    ChannelInfo, LogMessage, LogReader, ReadError, SkipReason, Skipped, MAGIC_LEN, READ_SIZE,
    RECORD_PREFIX,
};
use crate::write::{keys, Geodetic, CONFIG_ATTACHMENT, METADATA_NAME, PROFILE};

impl<R: Read> LogReader<R> {
    /// Handle one top-level record. False once nothing more can be read.
    pub(super) fn pump(&mut self) -> Result<bool, ReadError> {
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

    pub(super) fn apply(&mut self, record: McapRecord<'_>) {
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
            (Some(lat_deg), Some(lon_deg), Some(alt_m)) => Some(Geodetic {
                lat_deg,
                lon_deg,
                alt_m,
            }),
            _ => None,
        };
        self.info.metadata = m;
    }
}
