//! The live view's settings (`[executive.live]` on a vehicle, `[live]` at the shore station).

use std::collections::BTreeMap;
use std::net::SocketAddr;

use message_text::Num;
use serde::{Deserialize, Serialize};

use crate::limit::Rate;

/// Where the Foxglove WebSocket server listens and what it sends how often.
///
/// ```toml
/// bind = "127.0.0.1:8765"      # port 0: any free port (printed at start)
/// raw_sentences = false        # /frontseat/rx and /frontseat/tx, off unless asked for
/// default_rate_hz = 5.0
/// [rate_hz]                    # per base topic, for every vehicle's copy of it
/// "/control" = 10.0
/// "/scene" = { hz = 2.0, burst = 1 }
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LiveConfig {
    pub bind: SocketAddr,
    /// Stream the raw frontseat sentences too (they are most of the bytes).
    #[serde(default)]
    pub raw_sentences: bool,
    /// Messages per wall second for a topic not in `rate_hz`.
    #[serde(default = "default_rate_hz")]
    pub default_rate_hz: f64,
    /// Limits by base topic (`/control`, not `/auv1/control`), overriding the built-in ones.
    #[serde(default)]
    pub rate_hz: BTreeMap<String, RateSetting>,
    /// Records the publish queue holds before it drops (the control loop never waits).
    #[serde(default = "default_queue")]
    pub queue: usize,
    /// Messages the server holds per client before it drops that client's oldest.
    #[serde(default = "default_client_backlog")]
    pub client_backlog: usize,
    /// Trail points kept per vehicle in the scene.
    #[serde(default = "default_trail_points")]
    pub trail_points: usize,
    /// Mission seconds between trail points.
    #[serde(default = "default_trail_spacing_s")]
    pub trail_spacing_s: f64,
}

/// A rate as a bare number (Hz, burst 1) or a table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum RateSetting {
    Hz(f64),
    Rate(Rate),
}

impl RateSetting {
    pub fn rate(self) -> Rate {
        match self {
            RateSetting::Hz(hz) => Rate::hz(hz),
            RateSetting::Rate(r) => r,
        }
    }
}

fn default_rate_hz() -> f64 {
    5.0
}
fn default_queue() -> usize {
    4096
}
fn default_client_backlog() -> usize {
    256
}
fn default_trail_points() -> usize {
    60
}
fn default_trail_spacing_s() -> f64 {
    2.0
}

/// A setting the live view refuses; each names its key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LiveConfigError {
    #[error("live.{key} = {} must be {expected}", Num(*.value))]
    BadValue {
        key: String,
        value: f64,
        expected: &'static str,
    },
    #[error("live.rate_hz: {topic:?} is not a topic (it must start with '/')")]
    BadTopic { topic: String },
}

impl LiveConfig {
    /// The defaults, listening on `bind`.
    pub fn new(bind: SocketAddr) -> LiveConfig {
        LiveConfig {
            bind,
            raw_sentences: false,
            default_rate_hz: default_rate_hz(),
            rate_hz: BTreeMap::new(),
            queue: default_queue(),
            client_backlog: default_client_backlog(),
            trail_points: default_trail_points(),
            trail_spacing_s: default_trail_spacing_s(),
        }
    }

    pub fn validate(&self) -> Result<(), LiveConfigError> {
        let bad = |key: &str, value: f64, expected| LiveConfigError::BadValue {
            key: key.to_string(),
            value,
            expected,
        };
        let rate_ok = |hz: f64| hz.is_finite() && hz >= 0.0;
        if !rate_ok(self.default_rate_hz) {
            return Err(bad(
                "default_rate_hz",
                self.default_rate_hz,
                "finite and >= 0",
            ));
        }
        for (topic, setting) in &self.rate_hz {
            if !topic.starts_with('/') {
                return Err(LiveConfigError::BadTopic {
                    topic: topic.clone(),
                });
            }
            let rate = setting.rate();
            if !rate_ok(rate.hz) {
                return Err(bad(
                    &format!("rate_hz.{topic:?}"),
                    rate.hz,
                    "finite and >= 0",
                ));
            }
        }
        if self.queue == 0 {
            return Err(bad("queue", 0.0, ">= 1"));
        }
        if self.client_backlog == 0 {
            return Err(bad("client_backlog", 0.0, ">= 1"));
        }
        if !(self.trail_spacing_s.is_finite() && self.trail_spacing_s > 0.0) {
            return Err(bad(
                "trail_spacing_s",
                self.trail_spacing_s,
                "finite and > 0",
            ));
        }
        Ok(())
    }

    /// The built-in limits with this config's on top; raw sentences get 0 Hz unless asked for.
    pub fn limits(&self) -> BTreeMap<String, Rate> {
        let mut limits: BTreeMap<String, Rate> = [
            (telemetry::live::TOPIC_SCENE, Rate::hz(2.0)),
            (telemetry::live::TOPIC_STATUS, Rate::hz(1.0)),
            (crate::server::TOPIC_LOCATION, Rate::hz(1.0)),
            (telemetry::TOPIC_CONTROL, Rate::hz(10.0)),
            // Events are rare and matter: let a burst through whole.
            (telemetry::TOPIC_EVENTS, Rate::burst(10.0, 20)),
            (telemetry::TOPIC_LINK_STATE, Rate::burst(10.0, 20)),
            (telemetry::TOPIC_TARGETS, Rate::burst(1.0, 2)),
        ]
        .into_iter()
        .map(|(t, r)| (t.to_string(), r))
        .collect();
        for (topic, setting) in &self.rate_hz {
            limits.insert(topic.clone(), setting.rate());
        }
        for raw in [telemetry::TOPIC_FRONTSEAT_RX, telemetry::TOPIC_FRONTSEAT_TX] {
            if !self.raw_sentences {
                limits.insert(raw.to_string(), Rate::hz(0.0));
            }
        }
        limits
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_table_parses_with_bare_and_full_rates() {
        let c: LiveConfig = toml::from_str(
            "bind = \"127.0.0.1:0\"\n[rate_hz]\n\"/control\" = 3.0\n\"/scene\" = { hz = 1.0, burst = 2 }\n",
        )
        .unwrap();
        c.validate().unwrap();
        let limits = c.limits();
        assert_eq!(limits["/control"], Rate::hz(3.0));
        assert_eq!(limits["/scene"], Rate::burst(1.0, 2));
        assert_eq!(limits["/frontseat/rx"].hz, 0.0);
    }

    #[test]
    fn raw_sentences_when_asked_for_take_the_default_or_their_own_rate() {
        let mut c = LiveConfig::new("127.0.0.1:0".parse().unwrap());
        c.raw_sentences = true;
        assert!(!c.limits().contains_key("/frontseat/rx"));
        c.rate_hz
            .insert("/frontseat/tx".into(), RateSetting::Hz(1.0));
        assert_eq!(c.limits()["/frontseat/tx"], Rate::hz(1.0));
    }

    #[test]
    fn bad_values_name_their_key() {
        let mut c = LiveConfig::new("127.0.0.1:0".parse().unwrap());
        c.rate_hz.insert("control".into(), RateSetting::Hz(1.0));
        assert!(matches!(
            c.validate(),
            Err(LiveConfigError::BadTopic { .. })
        ));
        c.rate_hz.clear();
        c.rate_hz.insert("/control".into(), RateSetting::Hz(-1.0));
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("/control"), "{e}");
        c.rate_hz.clear();
        c.queue = 0;
        assert!(c.validate().unwrap_err().to_string().contains("queue"));
    }
}
