//! The fleet datagram (sans-IO): versioned binary header, JSON payload, HMAC-SHA256 tag; and the
//! receiver that verifies it and refuses forged, replayed, late, malformed and own datagrams.
//!
//! Layout (all integers big-endian):
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 2 | magic `b"CF"` |
//! | 2 | 1 | version, [`VERSION`] = 1 |
//! | 3 | 1 | flags, must be 0 |
//! | 4 | 4 | sender id (u32) |
//! | 8 | 8 | sender epoch (u64): fixed for one run of the sender, larger after each restart |
//! | 16 | 8 | sequence number (u64), counts up from 0 within an epoch |
//! | 24 | 8 | timestamp (f64 bits), seconds on the sender's clock |
//! | 32 | n | payload, the JSON of the caller's type |
//! | 32+n | 32 | HMAC-SHA256 over bytes `0 .. 32+n` |
//!
//! Replay: a datagram is accepted only if its (epoch, sequence) is lexicographically newer than
//! the last accepted from that sender. A restarted sender starts a new, larger epoch (the shell
//! uses its start time in microseconds, [`super::boot_epoch_now`]) so its sequence may restart at
//! 0; datagrams recorded from an earlier run stay refused. A sender whose clock went back across
//! a restart is refused as replayed until the receiver restarts or [`Receiver::forget`]s it; that
//! shows as a climbing `replayed` count. A receiver that restarts has no memory, so a recorded
//! datagram younger than `max_age_s` can be accepted once after it restarts; the age check bounds
//! that window.

use std::collections::HashMap;

use hmac::{Hmac, Mac};
use message_text::Num;
use serde::{de::DeserializeOwned, Deserialize, Serialize};
use sha2::Sha256;

use super::config::FleetKey;

type HmacSha256 = Hmac<Sha256>;

/// First two bytes of every datagram.
pub const MAGIC: [u8; 2] = *b"CF";
/// Wire format version written and accepted.
pub const VERSION: u8 = 1;
/// Header bytes before the payload.
pub const HEADER_LEN: usize = 32;
/// HMAC-SHA256 tag bytes after the payload.
pub const TAG_LEN: usize = 32;
/// Shortest possible datagram (empty payload).
pub const MIN_DATAGRAM_LEN: usize = HEADER_LEN + TAG_LEN;
/// Largest UDP payload over IPv4.
pub const MAX_DATAGRAM_LEN: usize = 65_507;

/// One datagram's content before encoding or after acceptance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Datagram<T> {
    pub sender: u32,
    pub epoch: u64,
    pub seq: u64,
    /// Seconds on the sender's clock when sent.
    pub sent_at: f64,
    pub payload: T,
}

/// Why a datagram could not be encoded.
#[derive(Debug, thiserror::Error)]
pub enum EncodeError {
    #[error("payload does not serialize to JSON: {0}")]
    Payload(#[from] serde_json::Error),
    #[error("datagram would be {len} bytes, more than the {max} a UDP datagram holds")]
    TooLarge { len: usize, max: usize },
    #[error("timestamp {} is not finite", Num(*.0))]
    Timestamp(f64),
}

/// The keyed MAC, keyed once and cloned per datagram (re-keying costs two compressions).
#[derive(Clone)]
struct Keyed(HmacSha256);

impl Keyed {
    fn new(key: &FleetKey) -> Self {
        // HMAC takes a key of any length, so this cannot fail.
        Self(HmacSha256::new_from_slice(key.bytes()).expect("HMAC accepts any key length"))
    }
}

/// Encodes one datagram with `key`: header, payload JSON, tag.
pub fn encode<T: Serialize>(
    key: &FleetKey,
    datagram: &Datagram<T>,
) -> Result<Vec<u8>, EncodeError> {
    encode_keyed(&Keyed::new(key), datagram)
}

fn encode_keyed<T: Serialize>(keyed: &Keyed, d: &Datagram<T>) -> Result<Vec<u8>, EncodeError> {
    if !d.sent_at.is_finite() {
        return Err(EncodeError::Timestamp(d.sent_at));
    }
    let mut out = Vec::with_capacity(256);
    out.extend_from_slice(&MAGIC);
    out.push(VERSION);
    out.push(0);
    out.extend_from_slice(&d.sender.to_be_bytes());
    out.extend_from_slice(&d.epoch.to_be_bytes());
    out.extend_from_slice(&d.seq.to_be_bytes());
    out.extend_from_slice(&d.sent_at.to_bits().to_be_bytes());
    serde_json::to_writer(&mut out, &d.payload)?;
    let len = out.len() + TAG_LEN;
    if len > MAX_DATAGRAM_LEN {
        return Err(EncodeError::TooLarge {
            len,
            max: MAX_DATAGRAM_LEN,
        });
    }
    let mut mac = keyed.0.clone();
    mac.update(&out);
    out.extend_from_slice(&mac.finalize().into_bytes());
    Ok(out)
}

/// The sending side of one endpoint: numbers its datagrams within its epoch.
#[derive(Clone)]
pub struct Sender {
    id: u32,
    epoch: u64,
    next_seq: u64,
    keyed: Keyed,
}

impl Sender {
    /// `epoch` must be larger than any earlier run's of the same `id` (see the module doc).
    pub fn new(id: u32, epoch: u64, key: &FleetKey) -> Self {
        Self {
            id,
            epoch,
            next_seq: 0,
            keyed: Keyed::new(key),
        }
    }

    pub fn id(&self) -> u32 {
        self.id
    }

    pub fn epoch(&self) -> u64 {
        self.epoch
    }

    /// The sequence number the next datagram gets.
    pub fn next_seq(&self) -> u64 {
        self.next_seq
    }

    /// Encodes `payload` stamped `now` (seconds, this sender's clock) with the next sequence number.
    pub fn encode<T: Serialize>(&mut self, now: f64, payload: &T) -> Result<Vec<u8>, EncodeError> {
        let bytes = encode_keyed(
            &self.keyed,
            &Datagram {
                sender: self.id,
                epoch: self.epoch,
                seq: self.next_seq,
                sent_at: now,
                payload,
            },
        )?;
        self.next_seq += 1;
        Ok(bytes)
    }
}

/// A datagram the receiver accepted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Accepted<T> {
    pub datagram: Datagram<T>,
    /// Receiver's `now` minus the sender's timestamp, seconds (negative if the sender's clock is ahead).
    pub age_s: f64,
}

/// Why a datagram was dropped; each names its numbers.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Dropped {
    #[error("malformed: {len} bytes, shorter than the {min} of an empty datagram")]
    TooShort { len: usize, min: usize },
    #[error("malformed: bad magic {got:02x?}, expected {MAGIC:02x?}")]
    BadMagic { got: [u8; 2] },
    #[error("malformed: version {got}, this receiver speaks {VERSION}")]
    BadVersion { got: u8 },
    #[error("malformed: flags {got:#04x}, expected 0")]
    BadFlags { got: u8 },
    #[error("forged: HMAC does not verify (claimed sender {claimed_sender})")]
    Forged { claimed_sender: u32 },
    #[error("from self: sender id {sender} is our own")]
    FromSelf { sender: u32 },
    #[error("malformed: timestamp {} from sender {sender} is not finite", Num(*.sent_at))]
    BadTimestamp { sender: u32, sent_at: f64 },
    #[error("late: from sender {sender}, {age_s:.3} s old > max age {} s", Num(*.max_age_s))]
    Late {
        sender: u32,
        age_s: f64,
        max_age_s: f64,
    },
    #[error("future: from sender {sender}, {ahead_s:.3} s ahead of our clock > {} s", Num(*.max_age_s))]
    Future {
        sender: u32,
        ahead_s: f64,
        max_age_s: f64,
    },
    #[error(
        "replayed: sender {sender} epoch {epoch} seq {seq} is not newer than the last accepted \
         (epoch {last_epoch} seq {last_seq})"
    )]
    Replayed {
        sender: u32,
        epoch: u64,
        seq: u64,
        last_epoch: u64,
        last_seq: u64,
    },
    #[error("malformed: payload from sender {sender} does not decode: {reason}")]
    BadPayload { sender: u32, reason: String },
}

/// Counts of what the receiver did with each datagram, for the executive to log.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RxCounters {
    pub accepted: u64,
    /// Bad MAC (wrong key, or altered in transit).
    pub forged: u64,
    /// (epoch, seq) not newer than the last accepted from that sender.
    pub replayed: u64,
    /// Timestamp older than `max_age_s`.
    pub late: u64,
    /// Timestamp more than `max_age_s` ahead of the receiver's clock.
    pub future: u64,
    /// Too short, bad magic/version/flags, non-finite timestamp, or payload that does not decode.
    pub malformed: u64,
    /// Authentic datagrams carrying our own sender id (multicast loopback, ourselves in `peers`).
    pub from_self: u64,
}

impl RxCounters {
    /// Every datagram dropped, whatever the reason.
    pub fn dropped(&self) -> u64 {
        self.forged + self.replayed + self.late + self.future + self.malformed + self.from_self
    }

    /// Each counter with its name, for a log record of named counts.
    pub fn named(&self) -> [(&'static str, u64); 7] {
        [
            ("accepted", self.accepted),
            ("forged", self.forged),
            ("replayed", self.replayed),
            ("late", self.late),
            ("future", self.future),
            ("malformed", self.malformed),
            ("from_self", self.from_self),
        ]
    }

    fn count(&mut self, outcome: Result<(), &Dropped>) {
        let counter = match outcome {
            Ok(()) => &mut self.accepted,
            Err(Dropped::Forged { .. }) => &mut self.forged,
            Err(Dropped::Replayed { .. }) => &mut self.replayed,
            Err(Dropped::Late { .. }) => &mut self.late,
            Err(Dropped::Future { .. }) => &mut self.future,
            Err(Dropped::FromSelf { .. }) => &mut self.from_self,
            Err(
                Dropped::TooShort { .. }
                | Dropped::BadMagic { .. }
                | Dropped::BadVersion { .. }
                | Dropped::BadFlags { .. }
                | Dropped::BadTimestamp { .. }
                | Dropped::BadPayload { .. },
            ) => &mut self.malformed,
        };
        *counter += 1;
    }
}

/// The receiving side of one endpoint: verifies, de-duplicates and decodes datagrams.
#[derive(Clone)]
pub struct Receiver {
    own_id: u32,
    max_age_s: f64,
    /// Allowed clock difference; none: `max_age_s` bounds the lead too.
    clock_skew_s: Option<f64>,
    keyed: Keyed,
    /// Last accepted (epoch, seq) per sender.
    last: HashMap<u32, (u64, u64)>,
    counters: RxCounters,
}

impl Receiver {
    /// `own_id` is refused as a sender; `max_age_s` bounds the age (and the lead) of timestamps.
    pub fn new(own_id: u32, key: &FleetKey, max_age_s: f64) -> Self {
        Self {
            own_id,
            max_age_s,
            clock_skew_s: None,
            keyed: Keyed::new(key),
            last: HashMap::new(),
            counters: RxCounters::default(),
        }
    }

    /// Allows the sender's clock to differ from ours by `skew_s`: late past `max_age_s +
    /// skew_s`, from the future past `skew_s`.
    pub fn with_clock_skew(mut self, skew_s: Option<f64>) -> Self {
        self.clock_skew_s = skew_s;
        self
    }

    pub fn counters(&self) -> RxCounters {
        self.counters
    }

    /// Last accepted (epoch, seq) from `sender`.
    pub fn last_accepted(&self, sender: u32) -> Option<(u64, u64)> {
        self.last.get(&sender).copied()
    }

    /// Forgets what was accepted from `sender`, so its next fresh datagram is accepted whatever its
    /// epoch (an operator's answer to a sender whose clock went back across a restart).
    pub fn forget(&mut self, sender: u32) {
        self.last.remove(&sender);
    }

    /// Checks one datagram received at `now` (receiver's clock, seconds) and decodes its payload.
    /// Every outcome is counted.
    pub fn accept<T: DeserializeOwned>(
        &mut self,
        bytes: &[u8],
        now: f64,
    ) -> Result<Accepted<T>, Dropped> {
        let outcome = self.check(bytes, now);
        self.counters.count(outcome.as_ref().map(|_| ()));
        outcome
    }

    fn check<T: DeserializeOwned>(
        &mut self,
        bytes: &[u8],
        now: f64,
    ) -> Result<Accepted<T>, Dropped> {
        let (sender, signed) = self.authenticate(bytes)?;
        let epoch = u64::from_be_bytes(array(&bytes[8..16]));
        let seq = u64::from_be_bytes(array(&bytes[16..24]));
        let sent_at = f64::from_bits(u64::from_be_bytes(array(&bytes[24..32])));
        if !sent_at.is_finite() {
            return Err(Dropped::BadTimestamp { sender, sent_at });
        }
        let age_s = self.check_age(sender, sent_at, now)?;
        self.check_not_replayed(sender, epoch, seq)?;
        let payload: T =
            serde_json::from_slice(&signed[HEADER_LEN..]).map_err(|e| Dropped::BadPayload {
                sender,
                reason: e.to_string(),
            })?;
        // Only a datagram that decoded moves the sequence on.
        self.last.insert(sender, (epoch, seq));
        Ok(Accepted {
            datagram: Datagram {
                sender,
                epoch,
                seq,
                sent_at,
                payload,
            },
            age_s,
        })
    }

    /// The frame's length, magic, version and tag, then its flags and sender: the sender and the
    /// signed bytes (header and payload) of a datagram the fleet's key signed.
    fn authenticate<'a>(&self, bytes: &'a [u8]) -> Result<(u32, &'a [u8]), Dropped> {
        if bytes.len() < MIN_DATAGRAM_LEN {
            return Err(Dropped::TooShort {
                len: bytes.len(),
                min: MIN_DATAGRAM_LEN,
            });
        }
        let magic = [bytes[0], bytes[1]];
        if magic != MAGIC {
            return Err(Dropped::BadMagic { got: magic });
        }
        if bytes[2] != VERSION {
            return Err(Dropped::BadVersion { got: bytes[2] });
        }
        let sender = u32::from_be_bytes(array(&bytes[4..8]));
        let (signed, tag) = bytes.split_at(bytes.len() - TAG_LEN);
        let mut mac = self.keyed.0.clone();
        mac.update(signed);
        // Constant-time comparison.
        mac.verify_slice(tag).map_err(|_| Dropped::Forged {
            claimed_sender: sender,
        })?;
        if bytes[3] != 0 {
            return Err(Dropped::BadFlags { got: bytes[3] });
        }
        if sender == self.own_id {
            return Err(Dropped::FromSelf { sender });
        }
        Ok((sender, signed))
    }

    /// The datagram's age at `now` (s), if neither too late nor too far ahead.
    fn check_age(&self, sender: u32, sent_at: f64, now: f64) -> Result<f64, Dropped> {
        let age_s = now - sent_at;
        let (late_after, ahead_limit) = match self.clock_skew_s {
            Some(skew) => (self.max_age_s + skew, skew),
            None => (self.max_age_s, self.max_age_s),
        };
        if age_s > late_after {
            return Err(Dropped::Late {
                sender,
                age_s,
                max_age_s: late_after,
            });
        }
        if -age_s > ahead_limit {
            return Err(Dropped::Future {
                sender,
                ahead_s: -age_s,
                max_age_s: ahead_limit,
            });
        }
        Ok(age_s)
    }

    /// Refuses an (epoch, seq) at or before the last one accepted from `sender`.
    fn check_not_replayed(&self, sender: u32, epoch: u64, seq: u64) -> Result<(), Dropped> {
        if let Some(&(last_epoch, last_seq)) = self.last.get(&sender) {
            if (epoch, seq) <= (last_epoch, last_seq) {
                return Err(Dropped::Replayed {
                    sender,
                    epoch,
                    seq,
                    last_epoch,
                    last_seq,
                });
            }
        }
        Ok(())
    }
}

/// The 8 (or 4) bytes of a slice whose length the caller has checked.
fn array<const N: usize>(bytes: &[u8]) -> [u8; N] {
    let mut out = [0u8; N];
    out.copy_from_slice(bytes);
    out
}
