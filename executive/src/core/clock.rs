//! The executive's one time base: UTC, as Unix seconds. The core never reads a clock; the shell
//! reads a [`Clock`] once per event and hands the time in.
//!
//! On the vehicle the clock is the system's UTC ([`SystemUtc`], chrony/GPS-disciplined). In the
//! lab it is a simulated UTC that runs at a time scale from a chosen instant ([`ScaledUtc`]), the
//! same for the simulator and every executive. Tests use a [`ManualClock`] or (in the shell) a
//! clock on tokio's pausable `Instant`.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// A source of UTC time.
pub trait Clock: Send + Sync + std::fmt::Debug {
    /// UTC now, as Unix seconds.
    fn now(&self) -> f64;
}

/// Unix seconds of a `SystemTime` (negative before 1970).
pub fn unix_s(t: SystemTime) -> f64 {
    match t.duration_since(UNIX_EPOCH) {
        Ok(d) => d.as_secs_f64(),
        Err(e) => -e.duration().as_secs_f64(),
    }
}

/// Wall (tokio) time for `utc_s` UTC seconds at time scale `scale`: the one conversion the
/// executive's shell and the station use. Saturating, so a period of 1 / rate from a tiny rate
/// or a negative remainder never panics.
pub fn wall(utc_s: f64, scale: f64) -> Duration {
    Duration::try_from_secs_f64((utc_s / scale).max(0.0)).unwrap_or(Duration::MAX)
}

/// The system's UTC: the vehicle's clock.
#[derive(Debug, Clone, Copy, Default)]
pub struct SystemUtc;

impl Clock for SystemUtc {
    fn now(&self) -> f64 {
        unix_s(SystemTime::now())
    }
}

/// The lab's simulated UTC: it reads `start_unix` at the wall instant `start_unix` and runs
/// `scale` times faster than the wall from there (before it, it runs backwards as fast). Every
/// process given the same `start_unix` and `scale` reads the same time; at scale 1 it is the
/// system's UTC whatever the start.
#[derive(Debug, Clone, Copy)]
pub struct ScaledUtc {
    start_unix: f64,
    scale: f64,
}

impl ScaledUtc {
    /// `scale` must be finite and > 0 (the caller checks it).
    pub fn new(start_unix: f64, scale: f64) -> Self {
        ScaledUtc { start_unix, scale }
    }

    /// The simulated UTC of the wall instant `wall_unix`.
    pub fn at(&self, wall_unix: f64) -> f64 {
        self.start_unix + (wall_unix - self.start_unix) * self.scale
    }
}

impl Clock for ScaledUtc {
    fn now(&self) -> f64 {
        self.at(unix_s(SystemTime::now()))
    }
}

/// A clock that reads what it was set to; shared by its clones.
#[derive(Debug, Clone, Default)]
pub struct ManualClock {
    bits: Arc<AtomicU64>,
}

impl ManualClock {
    pub fn new(unix_s: f64) -> Self {
        ManualClock {
            bits: Arc::new(AtomicU64::new(unix_s.to_bits())),
        }
    }

    pub fn set(&self, unix_s: f64) {
        self.bits.store(unix_s.to_bits(), Ordering::SeqCst);
    }

    pub fn advance(&self, s: f64) {
        self.set(self.now() + s);
    }
}

impl Clock for ManualClock {
    fn now(&self) -> f64 {
        f64::from_bits(self.bits.load(Ordering::SeqCst))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scaled_utc_is_shared_by_its_start_and_is_utc_at_scale_one() {
        let a = ScaledUtc::new(1.8e9, 40.0);
        assert_eq!(a.at(1.8e9), 1.8e9);
        assert!((a.at(1.8e9 + 1.0) - (1.8e9 + 40.0)).abs() < 1e-6);
        let one = ScaledUtc::new(1.0e9, 1.0);
        assert!((one.at(1.8e9) - 1.8e9).abs() < 1e-6);
    }

    #[test]
    fn manual_clock_clones_share_the_time() {
        let c = ManualClock::new(10.0);
        let d = c.clone();
        d.advance(2.5);
        assert_eq!(c.now(), 12.5);
    }
}
