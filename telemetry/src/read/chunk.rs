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
