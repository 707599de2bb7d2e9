//! UTC dates for file names and metadata, from Unix seconds, without a date library.

/// (year, month, day, hour, minute, second) of a Unix time, UTC (proleptic Gregorian).
fn utc_fields(unix_s: u64) -> (i64, u32, u32, u32, u32, u32) {
    let days = (unix_s / 86_400) as i64;
    let secs = (unix_s % 86_400) as u32;
    // Civil-from-days (H. Hinnant): eras of 400 years starting 0000-03-01.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let month = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let year = yoe + era * 400 + i64::from(month <= 2);
    (year, month, day, secs / 3600, secs / 60 % 60, secs % 60)
}

/// `YYYYmmddTHHMMSSZ`, for file names.
pub fn utc_compact(unix_s: u64) -> String {
    let (y, mo, d, h, mi, s) = utc_fields(unix_s);
    format!("{y:04}{mo:02}{d:02}T{h:02}{mi:02}{s:02}Z")
}

/// `YYYY-mm-ddTHH:MM:SSZ`.
pub fn utc_rfc3339(unix_s: u64) -> String {
    let (y, mo, d, h, mi, s) = utc_fields(unix_s);
    format!("{y:04}-{mo:02}-{d:02}T{h:02}:{mi:02}:{s:02}Z")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_formatting_matches_known_dates() {
        assert_eq!(utc_compact(0), "19700101T000000Z");
        // 2000-02-29 is a leap day (divisible by 400).
        assert_eq!(utc_rfc3339(951_782_400), "2000-02-29T00:00:00Z");
        // 2026-12-13 14:15:00 UTC = 20800 days * 86400 + 51300 s.
        assert_eq!(utc_compact(20_800 * 86_400 + 51_300), "20261213T141500Z");
        assert_eq!(utc_rfc3339(4_102_444_799), "2099-12-31T23:59:59Z");
    }
}
