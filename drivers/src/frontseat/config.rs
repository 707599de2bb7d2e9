//! Settings of the async frontseat task: transport, link, timeouts and reconnect backoff.

use super::settings::LinkConfig;
use crate::codec::DEFAULT_MAX_LINE;
use crate::sentence::ChecksumPolicy;
use crate::transport::TransportConfig;

/// Settings of the async frontseat task. TOML table, e.g.
/// `transport = { kind = "tcp", address = "127.0.0.1:5000" }`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrontseatConfig {
    pub transport: TransportConfig,
    /// Required: it must name the Remote Helm version and the `$OMS` heading reference.
    pub link: LinkConfig,
    /// Longest line accepted (bytes).
    #[serde(default = "default_max_line")]
    pub max_line: usize,
    /// Whether lines without `*hh` are accepted (`required` or `accept_missing`). Goby accepts
    /// them by default; the safer default here requires a checksum.
    #[serde(default)]
    pub checksum: ChecksumPolicy,
    #[serde(default = "default_connect_timeout")]
    pub connect_timeout_s: f64,
    #[serde(default = "default_write_timeout")]
    pub write_timeout_s: f64,
    /// First reconnect delay; doubles per failed attempt up to `reconnect_max_s`.
    #[serde(default = "default_reconnect_initial")]
    pub reconnect_initial_s: f64,
    #[serde(default = "default_reconnect_max")]
    pub reconnect_max_s: f64,
    /// Drop and reopen the transport after this long without any bytes (None: never).
    #[serde(default = "default_silence_reconnect")]
    pub silence_reconnect_s: Option<f64>,
    /// Events buffered for the executive; more are dropped (and counted) rather than stall the link.
    #[serde(default = "default_event_capacity")]
    pub event_capacity: usize,
}

fn default_max_line() -> usize {
    DEFAULT_MAX_LINE
}
fn default_connect_timeout() -> f64 {
    5.0
}
fn default_write_timeout() -> f64 {
    2.0
}
fn default_reconnect_initial() -> f64 {
    0.5
}
fn default_reconnect_max() -> f64 {
    10.0
}
fn default_silence_reconnect() -> Option<f64> {
    Some(30.0)
}
fn default_event_capacity() -> usize {
    4096
}

impl FrontseatConfig {
    /// Defaults around a transport.
    pub fn new(transport: TransportConfig) -> Self {
        FrontseatConfig {
            transport,
            link: LinkConfig::default(),
            max_line: default_max_line(),
            checksum: ChecksumPolicy::Required,
            connect_timeout_s: default_connect_timeout(),
            write_timeout_s: default_write_timeout(),
            reconnect_initial_s: default_reconnect_initial(),
            reconnect_max_s: default_reconnect_max(),
            silence_reconnect_s: default_silence_reconnect(),
            event_capacity: default_event_capacity(),
        }
    }

    /// Delay before reconnect attempt `attempt` (0-based): initial * 2^attempt, capped.
    pub fn backoff_s(&self, attempt: u32) -> f64 {
        (self.reconnect_initial_s * 2f64.powi(attempt.min(30) as i32)).min(self.reconnect_max_s)
    }
}

/// A frontseat table the task would misuse; each names the key and its value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FrontseatConfigError {
    #[error("frontseat.{0}")]
    Transport(#[from] crate::transport::TransportConfigError),
    #[error("frontseat.{key} = {} must be {expected}", message_text::Num(*.value))]
    BadValue {
        key: &'static str,
        value: f64,
        expected: &'static str,
    },
}

impl FrontseatConfig {
    /// Checks the transport's shape and every duration and count.
    pub fn validate(&self) -> Result<(), FrontseatConfigError> {
        self.transport.validate()?;
        self.validate_durations()?;
        self.validate_link()?;
        self.validate_sizes()
    }

    /// The connection's timeouts and back-offs.
    fn validate_durations(&self) -> Result<(), FrontseatConfigError> {
        // Durations: finite and > 0, at most a day (a longer one is a typo, and would overflow
        // `Instant + Duration` at large time scales).
        let positive = [
            ("connect_timeout_s", self.connect_timeout_s),
            ("write_timeout_s", self.write_timeout_s),
            ("reconnect_initial_s", self.reconnect_initial_s),
            ("reconnect_max_s", self.reconnect_max_s),
            ("link.poll_period_s", self.link.poll_period_s),
            ("link.no_data_timeout_s", self.link.no_data_timeout_s),
        ];
        for (key, value) in positive {
            if !(value.is_finite() && value > 0.0 && value <= 86_400.0) {
                return Err(bad(key, value, "in (0, 86400] s"));
            }
        }
        if let Some(s) = self.silence_reconnect_s {
            if !(s.is_finite() && s > 0.0 && s <= 86_400.0) {
                return Err(bad("silence_reconnect_s", s, "in (0, 86400] s"));
            }
        }
        if self.reconnect_max_s < self.reconnect_initial_s {
            return Err(bad(
                "reconnect_max_s",
                self.reconnect_max_s,
                ">= reconnect_initial_s",
            ));
        }
        Ok(())
    }

    /// The link's command pacing and mission control.
    fn validate_link(&self) -> Result<(), FrontseatConfigError> {
        let l = &self.link;
        if !(l.min_command_interval_s.is_finite()
            && (0.0..=60.0).contains(&l.min_command_interval_s))
        {
            return Err(bad(
                "link.min_command_interval_s",
                l.min_command_interval_s,
                "in [0, 60] s",
            ));
        }
        // `--start-mission` waits ack timeout x attempts: both bounded, or the wait overflows.
        if !(l.omstart_ack_timeout_s.is_finite()
            && (0.0..=600.0).contains(&l.omstart_ack_timeout_s))
        {
            return Err(bad(
                "link.omstart_ack_timeout_s",
                l.omstart_ack_timeout_s,
                "in [0, 600] s",
            ));
        }
        if !(1..=100).contains(&l.omstart_attempts) {
            return Err(bad(
                "link.omstart_attempts",
                f64::from(l.omstart_attempts),
                "in 1..=100",
            ));
        }
        // An end of run waits resend x attempts for the `$OMSTOP`'s answer: both bounded.
        if !(l.omstop_resend_s.is_finite() && l.omstop_resend_s > 0.0 && l.omstop_resend_s <= 600.0)
        {
            return Err(bad(
                "link.omstop_resend_s",
                l.omstop_resend_s,
                "in (0, 600] s",
            ));
        }
        if !(1..=99).contains(&l.remote_helm_version_major) {
            return Err(bad(
                "link.remote_helm_version_major",
                f64::from(l.remote_helm_version_major),
                "an integer in 1..=99 (below 5: $OMS depth in feet; from 5 on: metres)",
            ));
        }
        if !(1..=100).contains(&l.omstop_attempts) {
            return Err(bad(
                "link.omstop_attempts",
                f64::from(l.omstop_attempts),
                "in 1..=100",
            ));
        }
        if !(l.resend_fraction.is_finite() && l.resend_fraction > 0.0 && l.resend_fraction <= 1.0) {
            return Err(bad("link.resend_fraction", l.resend_fraction, "in (0, 1]"));
        }
        Ok(())
    }

    /// The line and channel bounds.
    fn validate_sizes(&self) -> Result<(), FrontseatConfigError> {
        if !(16..=1 << 20).contains(&self.max_line) {
            return Err(bad(
                "max_line",
                self.max_line as f64,
                "in 16..=1048576 bytes",
            ));
        }
        if !(1..=1 << 20).contains(&self.event_capacity) {
            return Err(bad(
                "event_capacity",
                self.event_capacity as f64,
                "in 1..=1048576",
            ));
        }
        Ok(())
    }
}

/// A setting out of its range.
fn bad(key: &'static str, value: f64, expected: &'static str) -> FrontseatConfigError {
    FrontseatConfigError::BadValue {
        key,
        value,
        expected,
    }
}
