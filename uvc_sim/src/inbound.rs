//! The simulated UVC's own reading of what the backseat sends: line framing (a tokio-util
//! `Decoder`), checksum verification and field parsing into [`Request`]s.
//!
//! It shares nothing with the executive's codec (`drivers::codec`, `drivers::sentence`) but the
//! [`Actuators`] and `$ACK` code types: a formatting error there (a wrong field order, count or
//! precision) reaches the simulator as a refused or unanswered line, as it would reach a real
//! frontseat, instead of being read back by the same code that wrote it.
//!
//! A line is `$BODY*hh` ended by `\n` (a `\r` before it is dropped); its sentence starts at its
//! last `$`, so a line cut off by the next sentence loses only its own start. The checksum is
//! required: a line without one, with a malformed one or a wrong one is a [`LineDefect`] and gets
//! no answer, as the real UVC gives none.

use tokio_util::bytes::{Buf, BytesMut};
use tokio_util::codec::Decoder;

use drivers::sentence::AckType;

use super::uvc::Request;
use super::vehicle::Actuators;

/// Longest line (without its line end) the simulated UVC reads; longer ones are skipped whole.
pub const MAX_INBOUND_LINE: usize = 512;

/// Why a line was not read at all (no answer goes back).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LineDefect {
    #[error("{len} bytes with no '$' before the line end")]
    NoSentence { len: usize },
    #[error("a line of {len} bytes, over the {max}-byte limit")]
    Overlong { len: usize, max: usize },
    #[error("no '*hh' checksum in {text:?}")]
    MissingChecksum { text: String },
    #[error("checksum {text:?} is not two hex digits")]
    MalformedChecksum { text: String },
    #[error("checksum computed {computed:02X}, the line says {stated:02X}")]
    BadChecksum { computed: u8, stated: u8 },
    #[error("a byte 0x{byte:02X} that is not printable ASCII")]
    Unprintable { byte: u8 },
}

/// What one line is to the simulated UVC.
#[derive(Debug, Clone, PartialEq)]
pub enum Inbound {
    /// A request it answers.
    Request(Request),
    /// A checksum-valid sentence it has no answer for (another talker, an unknown command).
    Ignored { address: String },
    /// A line it could not read.
    Defect(LineDefect),
}

/// Counts of what the decoder read, for tests and the server's counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct InboundCounters {
    pub requests: u64,
    pub ignored: u64,
    pub defects: u64,
}

/// The framing decoder: one [`Inbound`] per line.
#[derive(Debug, Default)]
pub struct InboundCodec {
    /// Inside an overlong line: bytes are dropped up to its end.
    skipping: bool,
    counters: InboundCounters,
}

impl InboundCodec {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn counters(&self) -> InboundCounters {
        self.counters
    }

    fn counted(&mut self, item: Inbound) -> Inbound {
        match &item {
            Inbound::Request(_) => self.counters.requests += 1,
            Inbound::Ignored { .. } => self.counters.ignored += 1,
            Inbound::Defect(_) => self.counters.defects += 1,
        }
        item
    }
}

impl Decoder for InboundCodec {
    type Item = Inbound;
    type Error = std::io::Error;

    fn decode(&mut self, buf: &mut BytesMut) -> Result<Option<Inbound>, std::io::Error> {
        loop {
            let Some(end) = buf.iter().position(|&b| b == b'\n') else {
                if buf.len() > MAX_INBOUND_LINE + 1 {
                    let len = buf.len();
                    buf.clear();
                    if !self.skipping {
                        self.skipping = true;
                        let defect = LineDefect::Overlong {
                            len,
                            max: MAX_INBOUND_LINE,
                        };
                        return Ok(Some(self.counted(Inbound::Defect(defect))));
                    }
                }
                return Ok(None);
            };
            let line = buf.split_to(end + 1);
            if std::mem::take(&mut self.skipping) {
                // the end of an overlong line, already reported
                continue;
            }
            let line = line.strip_suffix(b"\n").unwrap_or(&line);
            let line = line.strip_suffix(b"\r").unwrap_or(line);
            if line.is_empty() {
                continue;
            }
            if line.len() > MAX_INBOUND_LINE {
                let defect = LineDefect::Overlong {
                    len: line.len(),
                    max: MAX_INBOUND_LINE,
                };
                return Ok(Some(self.counted(Inbound::Defect(defect))));
            }
            return Ok(Some(self.counted(read_line(line))));
        }
    }

    fn decode_eof(&mut self, buf: &mut BytesMut) -> Result<Option<Inbound>, std::io::Error> {
        if let Some(item) = self.decode(buf)? {
            return Ok(Some(item));
        }
        // A last line without its line end is still read.
        let rest = buf.split();
        buf.advance(0);
        if rest.is_empty() || std::mem::take(&mut self.skipping) {
            return Ok(None);
        }
        let line = rest.strip_suffix(b"\r").unwrap_or(&rest);
        Ok(Some(self.counted(read_line(line))))
    }
}

/// One line (without its line end): checksum checked, then its fields read.
pub fn read_line(line: &[u8]) -> Inbound {
    match checked_body(line) {
        Ok(body) => read_body(body),
        Err(defect) => Inbound::Defect(defect),
    }
}

/// The body between the last `$` and `*`, once its checksum is verified.
fn checked_body(line: &[u8]) -> Result<&str, LineDefect> {
    let Some(dollar) = line.iter().rposition(|&b| b == b'$') else {
        return Err(LineDefect::NoSentence { len: line.len() });
    };
    let sentence = &line[dollar + 1..];
    if let Some(&byte) = sentence.iter().find(|&&b| !(0x20..0x7f).contains(&b)) {
        return Err(LineDefect::Unprintable { byte });
    }
    // printable ASCII: valid UTF-8
    let text = std::str::from_utf8(sentence).unwrap_or_default();
    let Some((body, stated)) = text.rsplit_once('*') else {
        return Err(LineDefect::MissingChecksum {
            text: text.to_string(),
        });
    };
    let stated = match (stated.len(), u8::from_str_radix(stated, 16)) {
        (2, Ok(n)) => n,
        _ => {
            return Err(LineDefect::MalformedChecksum {
                text: stated.to_string(),
            })
        }
    };
    let computed = body.bytes().fold(0u8, |acc, b| acc ^ b);
    if computed != stated {
        return Err(LineDefect::BadChecksum { computed, stated });
    }
    Ok(body)
}

/// A finite decimal number, as the UVC would take it.
fn number(field: &str) -> Option<f64> {
    let t = field.trim();
    let plain = !t.is_empty()
        && t.bytes()
            .all(|b| b.is_ascii_digit() || matches!(b, b'.' | b'-' | b'+'));
    plain.then(|| t.parse::<f64>().ok()).flatten()
}

/// Five bytes written as ten hex digits (`YTYBPLPRMO`).
fn five_bytes(field: &str) -> Option<Actuators> {
    if field.len() != 10 || !field.bytes().all(|b| b.is_ascii_hexdigit()) {
        return None;
    }
    let byte = |i: usize| u8::from_str_radix(&field[2 * i..2 * i + 2], 16).ok();
    Some(Actuators {
        yaw_top: byte(0)?,
        yaw_bottom: byte(1)?,
        pitch_left: byte(2)?,
        pitch_right: byte(3)?,
        motor: byte(4)?,
    })
}

fn read_body(body: &str) -> Inbound {
    let mut parts = body.split(',');
    let address = parts.next().unwrap_or_default();
    let fields: Vec<&str> = parts.collect();
    let unreadable = |ack_type| Inbound::Request(Request::Unreadable { ack_type });
    let request = match address {
        "OSD" => Request::Data {
            fields: fields.iter().map(|f| f.trim().to_string()).collect(),
        },
        "OMP" => {
            let read = || {
                let [bytes, literal, timeout] = fields.as_slice() else {
                    return None;
                };
                if literal.len() != 2 {
                    return None;
                }
                Some(Request::Primitive {
                    actuators: five_bytes(bytes)?,
                    timeout_s: number(timeout)?,
                })
            };
            match read() {
                Some(r) => r,
                None => return unreadable(AckType::Omp),
            }
        }
        "OMS" => {
            let read = || {
                let [heading, depth, pitch, speed, timeout] = fields.as_slice() else {
                    return None;
                };
                Some(Request::Servo {
                    heading_deg: number(heading)?,
                    depth: number(depth)?,
                    max_pitch_deg: number(pitch)?,
                    speed_kn: number(speed)?,
                    timeout_s: number(timeout)?,
                })
            };
            match read() {
                Some(r) => r,
                None => return unreadable(AckType::Oms),
            }
        }
        // ignore GPS, sounder, pressure calibration, mission type, mission file[, SRP file]
        "OMSTART" if (5..=6).contains(&fields.len()) => Request::Start,
        "OMSTART" => return unreadable(AckType::OmStart),
        "OMSTOP" => Request::Stop,
        "OJW" => match fields.as_slice() {
            [w] => match w.trim().parse::<i64>() {
                Ok(waypoint) => Request::JumpToWaypoint { waypoint },
                Err(_) => return unreadable(AckType::Ojw),
            },
            _ => return unreadable(AckType::Ojw),
        },
        "OPOS" => {
            let read = || {
                let lat_deg = number(fields.first()?)?;
                let lon_deg = number(fields.get(1)?)?;
                Some(Request::Position { lat_deg, lon_deg })
            };
            match read() {
                Some(r) => r,
                None => return unreadable(AckType::Opos),
            }
        }
        other => {
            return Inbound::Ignored {
                address: other.to_string(),
            }
        }
    };
    Inbound::Request(request)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `$body*HH` written here, not by the executive's formatter.
    fn line(body: &str) -> Vec<u8> {
        let sum = body.bytes().fold(0u8, |a, b| a ^ b);
        format!("${body}*{sum:02X}\r\n").into_bytes()
    }

    fn decode_all(bytes: &[u8]) -> Vec<Inbound> {
        let mut codec = InboundCodec::new();
        let mut buf = BytesMut::from(bytes);
        let mut out = Vec::new();
        for _ in 0..100 {
            match codec.decode_eof(&mut buf).unwrap() {
                Some(item) => out.push(item),
                None => break,
            }
        }
        out
    }

    #[test]
    fn the_protocol_pages_known_lines_read() {
        // Known-good lines of the protocol page: their checksums are right.
        assert_eq!(
            read_line(b"$OSD,C,G,Y,S,D*3E"),
            Inbound::Request(Request::Data {
                fields: ["C", "G", "Y", "S", "D"].map(String::from).to_vec()
            })
        );
        assert_eq!(read_line(b"$OMSTOP,0*06"), Inbound::Request(Request::Stop));
        assert_eq!(
            read_line(b"$ACK,8,0,0*5D"),
            Inbound::Ignored {
                address: "ACK".into()
            }
        );
    }

    #[test]
    fn checksums_are_verified() {
        assert_eq!(
            read_line(b"$OMSTOP,0*07"),
            Inbound::Defect(LineDefect::BadChecksum {
                computed: 0x06,
                stated: 0x07
            })
        );
        assert_eq!(
            read_line(b"$OMSTOP,0"),
            Inbound::Defect(LineDefect::MissingChecksum {
                text: "OMSTOP,0".into()
            })
        );
        assert_eq!(
            read_line(b"$OMSTOP,0*6"),
            Inbound::Defect(LineDefect::MalformedChecksum { text: "6".into() })
        );
        // lower-case hex is still a checksum
        assert_eq!(
            read_line(b"$OSD,C,G,Y,S,D*3e").clone(),
            read_line(b"$OSD,C,G,Y,S,D*3E")
        );
    }

    #[test]
    fn commands_read_field_by_field() {
        let omp = decode_all(&line("OMP,94948080BD,00,5"));
        assert_eq!(
            omp,
            vec![Inbound::Request(Request::Primitive {
                actuators: Actuators::with_motor_and_fin(189, 148),
                timeout_s: 5.0
            })]
        );
        let oms = decode_all(&line("OMS,90.0,1.5,20.0,2.0,5"));
        assert_eq!(
            oms,
            vec![Inbound::Request(Request::Servo {
                heading_deg: 90.0,
                depth: 1.5,
                max_pitch_deg: 20.0,
                speed_kn: 2.0,
                timeout_s: 5.0
            })]
        );
        let bad = |body: &str, ack_type| {
            assert_eq!(
                decode_all(&line(body)),
                vec![Inbound::Request(Request::Unreadable { ack_type })],
                "{body}"
            )
        };
        bad("OMP,94948080ZZ,00,5", AckType::Omp);
        bad("OMP,94948080BD,5", AckType::Omp);
        bad("OMP,94948080BD,00,inf", AckType::Omp);
        // a field too many (the heading reference appended, say) is not an $OMS the UVC reads
        bad("OMS,90.0,0.0,20.0,2.0,5,T", AckType::Oms);
        bad("OMS,90.0,0.0,20.0,2.0", AckType::Oms);
        bad("OMS,NaN,0.0,20.0,2.0,5", AckType::Oms);
        bad("OJW,x", AckType::Ojw);
        bad("OPOS,40.1", AckType::Opos);
        bad("OMSTART,0,1,1,0", AckType::OmStart);
        assert_eq!(
            decode_all(&line("OMSTART,0,1,1,0,backseat.mis")),
            vec![Inbound::Request(Request::Start)]
        );
    }

    #[test]
    fn framing_survives_noise_cut_lines_and_overlong_lines() {
        let mut bytes = b"\xff\xfegarbage".to_vec();
        bytes.extend_from_slice(b"$OMP,9494");
        bytes.extend_from_slice(&line("OMSTOP,0"));
        bytes.extend_from_slice(&vec![b'A'; 2000]);
        bytes.extend_from_slice(b"\r\n");
        bytes.extend_from_slice(&line("OSD,G"));
        let items = decode_all(&bytes);
        assert_eq!(
            items,
            vec![
                Inbound::Request(Request::Stop),
                Inbound::Defect(LineDefect::Overlong {
                    len: 2000,
                    max: MAX_INBOUND_LINE
                }),
                Inbound::Request(Request::Data {
                    fields: vec!["G".into()]
                }),
            ]
        );
    }
}
