//! Settings of the async frontseat task: transport, link, timeouts and reconnect backoff.

use super::link::LinkConfig;
use crate::codec::DEFAULT_MAX_LINE;
use crate::transport::TransportConfig;

/// Settings of the async frontseat task. TOML table, e.g.
/// `transport = { kind = "tcp", address = "127.0.0.1:5000" }`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrontseatConfig {
    pub transport: TransportConfig,
    #[serde(default)]
    pub link: LinkConfig,
    /// Longest line accepted (bytes).
    #[serde(default = "default_max_line")]
    pub max_line: usize,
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
