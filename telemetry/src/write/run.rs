//! What a log says about its run, and the ids that tell one run's logs from another's.

use std::time::{SystemTime, UNIX_EPOCH};

/// The mission's local ENU origin (WGS84) is a [`Geodetic`], the one geodetic position type.
pub use estimation::geodesy::Geodetic;

/// What a log says about its run, stored in every file.
#[derive(Debug, Clone, PartialEq)]
pub struct RunInfo {
    /// Vehicle id (letters, digits, `-`, `_`, `.`): names the files.
    pub vehicle: String,
    /// UTC start of the run (the caller reads the clock).
    pub start: SystemTime,
    /// The mission config, as TOML text.
    pub config_toml: String,
    pub origin: Geodetic,
    /// Names the run: every log of one run (each vehicle's, each part) carries the same id, so a
    /// reader can tell logs of one run from logs of several. See [`new_run_id`].
    pub run_id: String,
}

/// A run id no other run shares: the wall clock in nanoseconds, the process id and a counter.
pub fn new_run_id() -> String {
    use std::sync::atomic::{AtomicU64, Ordering};
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let ns = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    format!("{ns:x}-{:x}-{n}", std::process::id())
}

/// The run id of executives (and the demo's truth) that share a mission epoch: they are one run.
pub fn epoch_run_id(epoch: SystemTime) -> String {
    let ns = epoch
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    format!("epoch-{ns}")
}
