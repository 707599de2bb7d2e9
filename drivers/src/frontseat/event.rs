//! What the frontseat task reports to the executive: every line in and out, each parsed
//! sentence, the link's events and the connection's (sans-IO: plain data, times given).

use super::link::LinkEvent;
use crate::sentence::{Ack, Compass, Gprmc, Opi, Osi, SentenceError};

/// Direction of a raw line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Direction {
    /// From the frontseat.
    In,
    /// To the frontseat.
    Out,
}

/// What the task reports. `t` is seconds since the task's epoch.
#[derive(Debug, Clone, PartialEq)]
pub enum FrontseatEvent {
    /// Every line in or out, as on the wire without `\r\n` (bad ones too). `t` of a line in:
    /// when its last byte was read; of a line out: when its last byte left, i.e. the write
    /// returned, plus its time on the wire at the baud rate on a serial line.
    Line {
        t: f64,
        direction: Direction,
        line: String,
    },
    /// A received line that did not decode.
    DecodeError {
        t: f64,
        error: SentenceError,
    },
    Osi {
        t: f64,
        osi: Osi,
    },
    Compass {
        t: f64,
        compass: Compass,
    },
    Gprmc {
        t: f64,
        gprmc: Gprmc,
    },
    Opi {
        t: f64,
        opi: Opi,
    },
    Ack {
        t: f64,
        ack: Ack,
    },
    /// State changes and conditions raised or cleared.
    Link(LinkEvent),
    Connected {
        t: f64,
        target: String,
    },
    Disconnected {
        t: f64,
        reason: String,
    },
    /// The next connection attempt, `attempt` (1-based) after `delay_s`.
    Reconnecting {
        t: f64,
        attempt: u32,
        delay_s: f64,
    },
}
