//! Record-level checks the linear reader needs before it trusts a length: whole records and
//! plausible chunks at an offset (for resync after a corrupt record), chunk decoding with every
//! length bounded and the CRC checked, and well-formed attachments.

use std::io::Read;

use mcap::records::{op, Record as McapRecord};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use super::{READ_SIZE, RECORD_LENGTH_LIMIT, RECORD_PREFIX};

/// The body length of a whole record of `opcode` at `at`; none if there is none.
pub(super) fn record_at(bytes: &[u8], at: usize, opcode: u8) -> Option<usize> {
    if *bytes.get(at)? != opcode {
        return None;
    }
    let len = u64::from_le_bytes(bytes.get(at + 1..at + 9)?.try_into().ok()?);
    let len = usize::try_from(len).ok()?;
    let end = (at + RECORD_PREFIX as usize).checked_add(len)?;
    (end <= bytes.len()).then_some(len)
}

/// The body length of a plausible chunk record at `at` (opcode, length in the file, a nonzero
/// CRC to check against, a known compression); none if there is none.
pub(super) fn chunk_at(bytes: &[u8], at: usize) -> Option<usize> {
    if bytes[at] != op::CHUNK {
        return None;
    }
    let len = u64::from_le_bytes(bytes.get(at + 1..at + 9)?.try_into().ok()?);
    let body_at = at + RECORD_PREFIX as usize;
    let len = usize::try_from(len).ok()?;
    let body = bytes.get(body_at..body_at.checked_add(len)?)?;
    // start time, end time, uncompressed size, uncompressed crc, compression.
    let crc = u32::from_le_bytes(body.get(24..28)?.try_into().ok()?);
    let name_len = u32::from_le_bytes(body.get(28..32)?.try_into().ok()?) as usize;
    let name = body.get(32..32 + name_len.min(16))?;
    let known = matches!(name, b"" | b"zstd" | b"lz4");
    (crc != 0 && known && name_len <= 16).then_some(len)
}

/// The records of one chunk record (its body `data`), all or none.
///
/// The mcap crate's `ChunkReader` trusts the lengths inside a chunk (a corrupt one can ask for
/// exabytes), so the chunk goes through a linear reader of its own, which checks the CRC of the
/// whole decompressed chunk before yielding anything and bounds every length.
pub(super) fn decode_chunk(data: &[u8]) -> Result<Vec<McapRecord<'static>>, mcap::McapError> {
    let options = LinearReaderOptions::default()
        .with_skip_start_magic(true)
        .with_skip_end_magic(true)
        .with_prevalidate_chunk_crcs(true)
        .with_record_length_limit(RECORD_LENGTH_LIMIT);
    let mut reader = LinearReader::new_with_options(options);
    let mut prefix = [0u8; RECORD_PREFIX as usize];
    prefix[0] = op::CHUNK;
    prefix[1..].copy_from_slice(&(data.len() as u64).to_le_bytes());
    let mut src = (&prefix[..]).chain(data);
    let mut records = Vec::new();
    while let Some(event) = reader.next_event() {
        match event? {
            LinearReadEvent::ReadRequest(need) => {
                let n = src.read(reader.insert(need.clamp(1, READ_SIZE)))?;
                reader.notify_read(n);
            }
            LinearReadEvent::Record { opcode, data } => {
                records.push(mcap::parse_record(opcode, data)?.into_owned());
            }
        }
    }
    Ok(records)
}

/// The mcap crate slices an attachment's body assuming its lengths are consistent; check first.
pub(super) fn attachment_well_formed(body: &[u8]) -> bool {
    let u32_at = |at: usize| -> Option<usize> {
        Some(u32::from_le_bytes(body.get(at..at + 4)?.try_into().ok()?) as usize)
    };
    let u64_at = |at: usize| -> Option<u64> {
        Some(u64::from_le_bytes(body.get(at..at + 8)?.try_into().ok()?))
    };
    let check = || -> Option<bool> {
        // log_time, create_time, name, media_type, data length, data, crc.
        let name_end = 20usize.checked_add(u32_at(16)?)?;
        let media_end = name_end.checked_add(4)?.checked_add(u32_at(name_end)?)?;
        let data_len = u64_at(media_end)?;
        let need = (media_end as u64)
            .checked_add(8)?
            .checked_add(data_len)?
            .checked_add(4)?;
        Some(need <= body.len() as u64)
    };
    check().unwrap_or(false)
}

/// Bytes of a message record's header before its data: channel id, sequence, log and publish time.
const MESSAGE_HEADER: usize = 2 + 4 + 8 + 8;

/// A message record inside the last chunk [`ChunkDecoder`] decoded: its header and where its
/// data lies in [`ChunkDecoder::records`].
#[derive(Debug, Clone, Copy)]
pub(super) struct ChunkMessage {
    pub channel_id: u16,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data_at: usize,
    pub data_len: usize,
}

/// Decodes chunks one after another with the decompression context and the output buffer kept
/// from one chunk to the next: the logs close a chunk every few hundred milliseconds, so a chunk
/// is a couple of kB and creating a zstd context per chunk cost more than decompressing it.
/// Every length is checked against the chunk and [`RECORD_LENGTH_LIMIT`], the CRC of the
/// decompressed records is checked (when the writer stored one), and every record is framed and
/// parsed before any is used, so a chunk is taken all or none, as [`decode_chunk`] does.
pub(super) struct ChunkDecoder {
    zstd: Option<zstd::bulk::Decompressor<'static>>,
    lz4: Option<super::lz4_frame::Lz4Frames>,
    records: Vec<u8>,
}

impl ChunkDecoder {
    pub fn new() -> Self {
        ChunkDecoder {
            zstd: None,
            lz4: None,
            records: Vec::new(),
        }
    }

    /// The decompressed records of the last chunk decoded.
    pub fn records(&self) -> &[u8] {
        &self.records
    }

    /// Decodes the chunk record body `data` into [`ChunkDecoder::records`] and checks it whole.
    pub fn decode(&mut self, data: &[u8]) -> Result<(), String> {
        let ChunkHeader {
            size,
            crc,
            compression,
            body,
        } = chunk_header(data)?;
        self.decompress(compression, body, size, crc)?;
        if self.records.len() != size {
            return Err(format!(
                "decompressed to {} bytes, the chunk says {size}",
                self.records.len()
            ));
        }
        if crc != 0 {
            let found = crc32fast::hash(&self.records);
            if found != crc {
                return Err(format!(
                    "CRC of the decompressed records is {found:#010x}, the chunk says {crc:#010x}"
                ));
            }
        }
        check_records(&self.records)
    }

    /// Decompresses `body` (by `compression`, to `size` bytes) into [`ChunkDecoder::records`],
    /// keeping the decompression contexts for the next chunk.
    fn decompress(
        &mut self,
        compression: &[u8],
        body: &[u8],
        size: usize,
        crc: u32,
    ) -> Result<(), String> {
        self.records.clear();
        match compression {
            b"" => self.records.extend_from_slice(body),
            b"zstd" => {
                let zstd = match &mut self.zstd {
                    Some(z) => z,
                    None => self.zstd.insert(
                        zstd::bulk::Decompressor::new()
                            .map_err(|e| format!("zstd context: {e}"))?,
                    ),
                };
                self.records.reserve(size);
                zstd.decompress_to_buffer(body, &mut self.records)
                    .map_err(|e| format!("zstd: {e}"))?;
            }
            b"lz4" => {
                let lz4 = match &mut self.lz4 {
                    Some(d) => d,
                    None => self.lz4.insert(super::lz4_frame::Lz4Frames::new()?),
                };
                // the chunk's CRC, when stored, is checked below
                lz4.decompress(body, size, crc == 0, &mut self.records)?;
            }
            other => {
                return Err(format!(
                    "unsupported compression {:?}",
                    String::from_utf8_lossy(other)
                ))
            }
        }
        Ok(())
    }

    /// The records of the last chunk decoded, in order: (opcode, body start, body length).
    pub fn each_record(&self) -> impl Iterator<Item = (u8, usize, usize)> + '_ {
        let bytes = &self.records;
        let mut at = 0usize;
        std::iter::from_fn(move || {
            let (opcode, len) = frame(bytes, at).ok()?;
            let body = at + RECORD_PREFIX as usize;
            at = body + len;
            Some((opcode, body, len))
        })
    }

    /// The message at `body` (of `len` bytes) of the last chunk decoded (checked by `decode`).
    pub fn message(&self, body: usize, len: usize) -> ChunkMessage {
        let b = &self.records[body..body + len];
        let u64_at = |at: usize| u64::from_le_bytes(b[at..at + 8].try_into().expect("8 bytes"));
        ChunkMessage {
            channel_id: u16::from_le_bytes([b[0], b[1]]),
            sequence: u32::from_le_bytes(b[2..6].try_into().expect("4 bytes")),
            log_time: u64_at(6),
            publish_time: u64_at(14),
            data_at: body + MESSAGE_HEADER,
            data_len: len - MESSAGE_HEADER,
        }
    }
}

/// The fields of a chunk record body that decoding needs.
struct ChunkHeader<'a> {
    /// Uncompressed size of the records, within [`RECORD_LENGTH_LIMIT`].
    size: usize,
    /// CRC of the uncompressed records (0: none stored).
    crc: u32,
    compression: &'a [u8],
    /// The (compressed) records.
    body: &'a [u8],
}

/// Reads the header of the chunk record body `data`, every length checked against it.
fn chunk_header(data: &[u8]) -> Result<ChunkHeader<'_>, String> {
    let u64_at = |at: usize| -> Result<u64, String> {
        data.get(at..at + 8)
            .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")))
            .ok_or_else(|| format!("chunk header cut short at byte {at} of {}", data.len()))
    };
    // message start time, message end time, uncompressed size, uncompressed crc,
    // compression, records.
    let uncompressed = u64_at(16)?;
    let crc = data
        .get(24..28)
        .map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")))
        .ok_or("chunk header cut short at its CRC")?;
    let name_len = data
        .get(28..32)
        .map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")) as usize)
        .ok_or("chunk header cut short at its compression")?;
    let name_end = 32usize
        .checked_add(name_len)
        .filter(|&e| e <= data.len())
        .ok_or_else(|| format!("compression name of {name_len} bytes past the chunk's end"))?;
    let name = &data[32..name_end];
    let records_len = u64_at(name_end)?;
    let body_at = name_end + 8;
    let body = usize::try_from(records_len)
        .ok()
        .and_then(|n| data.get(body_at..body_at.checked_add(n)?))
        .ok_or_else(|| {
            format!(
                "records of {records_len} bytes past the chunk's end ({} bytes)",
                data.len()
            )
        })?;
    let size = usize::try_from(uncompressed)
        .ok()
        .filter(|&n| n <= RECORD_LENGTH_LIMIT)
        .ok_or_else(|| {
            format!("uncompressed size {uncompressed} over the {RECORD_LENGTH_LIMIT}-byte limit")
        })?;
    Ok(ChunkHeader {
        size,
        crc,
        compression: name,
        body,
    })
}

/// The opcode and body length of the record at `at`, which must lie whole within `bytes`.
fn frame(bytes: &[u8], at: usize) -> Result<(u8, usize), String> {
    let prefix = bytes
        .get(at..at + RECORD_PREFIX as usize)
        .ok_or_else(|| format!("record cut short at byte {at} of {}", bytes.len()))?;
    let len = u64::from_le_bytes(prefix[1..].try_into().expect("8 bytes"));
    let body = at + RECORD_PREFIX as usize;
    usize::try_from(len)
        .ok()
        .filter(|&n| body.checked_add(n).is_some_and(|end| end <= bytes.len()))
        .map(|n| (prefix[0], n))
        .ok_or_else(|| format!("record of {len} bytes at byte {at} past the chunk's end"))
}

/// Every record of a chunk's records framed, message headers whole, other records parsed.
fn check_records(bytes: &[u8]) -> Result<(), String> {
    let mut at = 0usize;
    while at < bytes.len() {
        let (opcode, len) = frame(bytes, at)?;
        let body = &bytes[at + RECORD_PREFIX as usize..at + RECORD_PREFIX as usize + len];
        if opcode == op::MESSAGE {
            if len < MESSAGE_HEADER {
                return Err(format!("message record of {len} bytes at byte {at}"));
            }
        } else {
            mcap::parse_record(opcode, body).map_err(|e| e.to_string())?;
        }
        at += RECORD_PREFIX as usize + len;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{config, write_log};
    use crate::write::LogCompression;

    /// The body of the first chunk record of a log written with `compression`.
    fn first_chunk(compression: LogCompression) -> Vec<u8> {
        let dir = tempfile::tempdir().unwrap();
        let (summary, _) = write_log(config(dir.path(), compression), "c", 200, 0.01);
        let bytes = std::fs::read(&summary.files[0]).unwrap();
        let mut at = 8;
        loop {
            let len = record_at(&bytes, at, bytes[at]).expect("a whole record");
            if bytes[at] == op::CHUNK {
                return bytes[at + 9..at + 9 + len].to_vec();
            }
            at += 9 + len;
        }
    }

    /// Every byte of a chunk flipped in turn, for each compression: the decoder never panics,
    /// and whatever it takes frames whole (a flip in the records themselves fails the CRC).
    #[test]
    fn a_flipped_byte_anywhere_in_a_chunk_is_an_error_or_a_whole_chunk_never_a_panic() {
        for compression in [
            LogCompression::Zstd,
            LogCompression::Lz4,
            LogCompression::None,
        ] {
            let chunk = first_chunk(compression);
            let mut decoder = ChunkDecoder::new();
            decoder.decode(&chunk).unwrap();
            let messages = decoder.each_record().filter(|r| r.0 == op::MESSAGE).count();
            assert!(messages > 0, "{compression:?}");
            let (mut taken, mut refused) = (0, 0);
            for i in 0..chunk.len() {
                let mut bad = chunk.clone();
                bad[i] ^= 0xff;
                match decoder.decode(&bad) {
                    Ok(()) => {
                        taken += 1;
                        assert!(decoder.each_record().count() > 0);
                    }
                    Err(_) => refused += 1,
                }
            }
            // The CRC covers the records, so what decodes after a flip is the 16 bytes of the two
            // message times and a few frame-header bits that leave the output as it was:
            // measured 18 of 9057 bytes taken with zstd, 16 of 34556 uncompressed, and 22 of
            // 12634 with lz4 (the stream with `/conditions` and `/frontseat/status`; 21 of 10735
            // before them): its last 4 are
            // the frame's own checksum, which the reader leaves to the chunk's CRC.
            assert!(
                (16..=22).contains(&taken),
                "{compression:?}: {taken} of {} flips taken ({refused} refused)",
                chunk.len()
            );
            decoder.decode(&chunk).unwrap();
        }
    }
}
