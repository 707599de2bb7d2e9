//! Per-topic rate limits for the live view (pure: time comes in as an argument).
//!
//! The link ashore is thin, so each topic gets a token bucket on wall-clock time: `rate_hz`
//! messages a second with bursts of up to `burst`. A message over the limit is dropped and counted
//! (decimation: the next one that fits goes out), never queued.

use std::collections::{BTreeMap, HashMap};
use std::time::Duration;

use serde::{Deserialize, Serialize};

/// One topic's limit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rate {
    /// Messages per wall-clock second; 0 turns the topic off.
    pub hz: f64,
    /// Messages that may go out back to back after a quiet spell (at least 1).
    #[serde(default = "one")]
    pub burst: u32,
}

fn one() -> u32 {
    1
}

impl Rate {
    pub const fn hz(hz: f64) -> Rate {
        Rate { hz, burst: 1 }
    }
    pub const fn burst(hz: f64, burst: u32) -> Rate {
        Rate { hz, burst }
    }
}

/// What happened to one topic's messages so far.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct TopicCounts {
    pub passed: u64,
    /// Dropped by the limit (decimated).
    pub limited: u64,
}

#[derive(Debug, Clone, Copy)]
struct Bucket {
    tokens: f64,
    at: Duration,
}

/// Token buckets by topic. Limits are looked up by the topic's base name (e.g. `/control` for
/// `/auv1/control`) so one setting covers every vehicle, while each full topic has its own bucket.
#[derive(Debug, Clone)]
pub struct RateLimiter {
    default: Rate,
    limits: BTreeMap<String, Rate>,
    buckets: HashMap<String, Bucket>,
    counts: BTreeMap<String, TopicCounts>,
}

impl RateLimiter {
    pub fn new(default: Rate, limits: BTreeMap<String, Rate>) -> RateLimiter {
        RateLimiter {
            default,
            limits,
            buckets: HashMap::new(),
            counts: BTreeMap::new(),
        }
    }

    /// The limit for base topic `base`.
    pub fn rate(&self, base: &str) -> Rate {
        self.limits.get(base).copied().unwrap_or(self.default)
    }

    /// Whether a message on `topic` (limited as `base`) may go out at `now` (monotonic); counts it.
    pub fn admit(&mut self, base: &str, topic: &str, now: Duration) -> bool {
        let rate = self.rate(base);
        let capacity = f64::from(rate.burst.max(1));
        let passed = if !(rate.hz.is_finite() && rate.hz > 0.0) {
            false
        } else {
            let bucket = self.buckets.entry(topic.to_string()).or_insert(Bucket {
                tokens: capacity,
                at: now,
            });
            let elapsed = now.saturating_sub(bucket.at).as_secs_f64();
            bucket.tokens = (bucket.tokens + elapsed * rate.hz).min(capacity);
            bucket.at = bucket.at.max(now);
            if bucket.tokens >= 1.0 {
                bucket.tokens -= 1.0;
                true
            } else {
                false
            }
        };
        let counts = match self.counts.get_mut(topic) {
            Some(c) => c,
            None => self.counts.entry(topic.to_string()).or_default(),
        };
        if passed {
            counts.passed += 1;
        } else {
            counts.limited += 1;
        }
        passed
    }

    /// Counts by full topic.
    pub fn counts(&self) -> &BTreeMap<String, TopicCounts> {
        &self.counts
    }

    /// Messages dropped by the limits, all topics.
    pub fn limited(&self) -> u64 {
        self.counts.values().map(|c| c.limited).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(n: u64) -> Duration {
        Duration::from_millis(n)
    }

    #[test]
    fn a_fast_source_is_decimated_to_the_rate_and_counted() {
        let mut limiter = RateLimiter::new(Rate::hz(2.0), BTreeMap::new());
        // 100 Hz for 10 s: 2 Hz lets 20 through, plus the full bucket at the start.
        let passed = (0..1000)
            .filter(|i| limiter.admit("/control", "/auv1/control", ms(i * 10)))
            .count();
        assert_eq!(passed, 20);
        let c = limiter.counts()["/auv1/control"];
        assert_eq!((c.passed, c.limited), (20, 980));
        assert_eq!(limiter.limited(), 980);
    }

    #[test]
    fn a_slow_source_passes_whole() {
        let mut limiter = RateLimiter::new(Rate::hz(10.0), BTreeMap::new());
        assert!((0..50).all(|i| limiter.admit("/control", "/control", ms(i * 200))));
    }

    #[test]
    fn each_full_topic_has_its_own_bucket_under_the_base_topics_limit() {
        let limits = BTreeMap::from([("/control".to_string(), Rate::hz(1.0))]);
        let mut limiter = RateLimiter::new(Rate::hz(100.0), limits);
        assert!(limiter.admit("/control", "/auv1/control", ms(0)));
        assert!(limiter.admit("/control", "/auv2/control", ms(0)));
        assert!(!limiter.admit("/control", "/auv1/control", ms(500)));
        assert!(limiter.admit("/control", "/auv1/control", ms(1000)));
        // Unlisted base topics take the default.
        assert!(limiter.admit("/compass", "/auv1/compass", ms(0)));
        assert!(limiter.admit("/compass", "/auv1/compass", ms(10)));
    }

    #[test]
    fn a_burst_passes_after_a_quiet_spell_then_the_rate_holds() {
        let mut limiter = RateLimiter::new(Rate::burst(1.0, 5), BTreeMap::new());
        let first: Vec<bool> = (0..8)
            .map(|i| limiter.admit("/events", "/events", ms(i)))
            .collect();
        assert_eq!(first.iter().filter(|p| **p).count(), 5);
        // Three quiet seconds refill three tokens.
        let later = (0..8)
            .filter(|i| limiter.admit("/events", "/events", ms(3008 + i)))
            .count();
        assert_eq!(later, 3);
    }

    #[test]
    fn zero_or_bad_rates_turn_a_topic_off() {
        let limits = BTreeMap::from([
            ("/frontseat/rx".to_string(), Rate::hz(0.0)),
            ("/bad".to_string(), Rate::hz(f64::NAN)),
        ]);
        let mut limiter = RateLimiter::new(Rate::hz(10.0), limits);
        assert!(!limiter.admit("/frontseat/rx", "/frontseat/rx", ms(0)));
        assert!(!limiter.admit("/bad", "/bad", ms(5000)));
    }

    #[test]
    fn time_going_back_neither_refills_nor_panics() {
        let mut limiter = RateLimiter::new(Rate::hz(1.0), BTreeMap::new());
        assert!(limiter.admit("/a", "/a", ms(5000)));
        assert!(!limiter.admit("/a", "/a", ms(1000)));
        assert!(!limiter.admit("/a", "/a", ms(5500)));
        assert!(limiter.admit("/a", "/a", ms(6000)));
    }
}
