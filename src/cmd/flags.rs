//! The documented ranges of the command line's time-like and count-like flags, checked before
//! any value is used, each error naming the flag as the user typed it.

use anyhow::bail;
use message_text::{Elided, Num};

/// Mission seconds per wall second: below, a run would take years; above, the 0.1 s control
/// period would be shorter than the scheduler's timer resolution.
pub const TIME_SCALE: (f64, f64) = (1e-2, 1e3);
/// Mission seconds a run may last (about 116 days).
pub const MAX_DURATION_S: f64 = 1e7;
/// The latest epoch accepted, 2100-01-01T00:00:00Z, as Unix seconds.
pub const MAX_EPOCH_UNIX: f64 = 4_102_444_800.0;

/// `--live`: an address to serve the live view on (port 0: any free one), or `off`.
pub fn live(flag: &str, value: &str) -> anyhow::Result<Option<std::net::SocketAddr>> {
    if value == "off" {
        return Ok(None);
    }
    match value.parse() {
        Ok(address) => Ok(Some(address)),
        Err(_) => bail!(
            "{flag} {:?} must be an address such as 127.0.0.1:8765, or off",
            Elided(value).to_string()
        ),
    }
}

/// `--time-scale`: finite, within [`TIME_SCALE`].
pub fn time_scale(flag: &str, value: f64) -> anyhow::Result<f64> {
    let (low, high) = TIME_SCALE;
    if !(value.is_finite() && (low..=high).contains(&value)) {
        bail!(
            "{flag} {} must be a number in [{low}, {high}] (mission seconds per wall second)",
            Num(value)
        );
    }
    Ok(value)
}

/// A duration in seconds: finite, > 0 and at most [`MAX_DURATION_S`].
pub fn duration(flag: &str, value: f64) -> anyhow::Result<f64> {
    if !(value.is_finite() && value > 0.0 && value <= MAX_DURATION_S) {
        bail!(
            "{flag} {} must be a number of seconds in (0, {}]",
            Num(value),
            Num(MAX_DURATION_S)
        );
    }
    Ok(value)
}

/// A count that sizes threads or buffers: at most `max`, checked where it is read (clap's own
/// range error would exit 2, a usage error, where every refusal of ours exits 1).
pub fn count(flag: &str, value: u64, max: usize) -> anyhow::Result<usize> {
    match usize::try_from(value) {
        Ok(n) if n <= max => Ok(n),
        _ => bail!("{flag} {value} is not in 0..={max}"),
    }
}

/// A time from the start of a run in seconds: finite, >= 0 and below `limit`.
pub fn offset(flag: &str, value: f64, limit: f64) -> anyhow::Result<f64> {
    if !(value.is_finite() && value >= 0.0 && value < limit) {
        bail!(
            "{flag} {} must be a number of seconds in [0, {})",
            Num(value),
            Num(limit)
        );
    }
    Ok(value)
}

/// The first instant a clock may read: 2000-01-01T00:00:00Z (Unix seconds).
pub const MIN_UTC_UNIX: f64 = 946_684_800.0;

/// The calendar year of Unix seconds `t` (for messages).
fn year_of(t: f64) -> i64 {
    (1970.0 + t / (365.2425 * 86_400.0)).floor() as i64
}

/// A clock reading `start` now and `end` at the mission's end stays within 2000-2100 (UTC).
pub fn utc_window(start: f64, end: f64) -> Result<(), String> {
    let inside = |t: f64| t.is_finite() && (MIN_UTC_UNIX..MAX_EPOCH_UNIX).contains(&t);
    if inside(start) && inside(end) {
        return Ok(());
    }
    Err(format!(
        "the clock would read {} (year {}) now and {} (year {}) at the mission's end; it must \
         stay within 2000-2100 UTC ([{}, {}) Unix seconds)",
        Num(start),
        year_of(start),
        Num(end),
        year_of(end),
        Num(MIN_UTC_UNIX),
        Num(MAX_EPOCH_UNIX)
    ))
}

/// Unix seconds: finite, in [0, [`MAX_EPOCH_UNIX`]].
pub fn epoch_unix(flag: &str, value: f64) -> anyhow::Result<f64> {
    if !(value.is_finite() && (0.0..=MAX_EPOCH_UNIX).contains(&value)) {
        bail!(
            "{flag} {} must be Unix seconds in [0, {}] (1970 to 2100)",
            Num(value),
            Num(MAX_EPOCH_UNIX)
        );
    }
    Ok(value)
}

/// The mission of `--config` (the built-in configs/demo.toml without one), parsed and checked:
/// its name for errors, the config and its facts.
pub fn mission(
    config: Option<&std::path::Path>,
    paper_faithful: bool,
) -> anyhow::Result<(
    String,
    mission::config::MissionConfig,
    mission::config::Facts,
)> {
    use anyhow::Context;
    let (source, text) = match config {
        Some(path) => (
            path.display().to_string(),
            std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?,
        ),
        None => (
            "built-in configs/demo.toml".to_string(),
            lab::demo::DEMO_CONFIG.to_string(),
        ),
    };
    let mut mission = mission::config::MissionConfig::from_toml_str(&text)
        .map_err(|e| anyhow::anyhow!("{source}: {e}"))?;
    if paper_faithful && !executive::config::make_paper_faithful(&mut mission) {
        anyhow::bail!("{source}: --paper-faithful needs an [executive] table to change");
    }
    let facts = mission
        .check()
        .map_err(|e| anyhow::anyhow!("{source}: {e}"))?;
    Ok((source, mission, facts))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_check_names_the_flag_and_refuses_what_panicked_before() {
        for bad in [0.0, -1.0, 1e-300, 1e9, f64::NAN, f64::INFINITY] {
            let err = time_scale("--time-scale", bad).unwrap_err().to_string();
            assert!(err.starts_with("--time-scale "), "{err}");
        }
        assert_eq!(time_scale("--time-scale", 40.0).unwrap(), 40.0);
        for bad in [0.0, -5.0, f64::NAN, 1e300] {
            assert!(duration("--duration", bad).is_err());
        }
        assert!(offset("--settle", 599.0, 600.0).is_ok());
        assert!(offset("--settle", 600.0, 600.0).is_err());
        assert!(epoch_unix("--epoch-unix", 1e30).is_err());
        assert!(epoch_unix("--epoch-unix", 1.7e9).is_ok());
        assert!(utc_window(1.8e9, 1.8e9 + 600.0).is_ok());
        let far = utc_window(7.2e10, 7.2e10 + 600.0).expect_err("year 4251");
        assert!(far.contains("(year 4251)"), "{far}");
        assert!(utc_window(0.0, 600.0)
            .expect_err("1970")
            .contains("(year 1970)"));
        assert!(utc_window(4.1e9, 4.2e9).is_err());
    }
}
