//! How our messages quote what caused them: numbers at a sensible precision and long input
//! elided in the middle, so an error stays one readable line whatever the value or the line.
//!
//! Every crate's errors use these (it depends on nothing), so `0.30000000000000004` shows as
//! `0.3` and a 100 kB garbage line as its two ends and the count of bytes left out.

use std::fmt;

/// Significant digits a number is shown with: enough for every value a person types, few enough
/// to drop the binary noise of a computed one (`0.1 + 0.2` shows as `0.3`).
pub const SIGNIFICANT_DIGITS: i32 = 10;

/// A number as a message shows it: at most [`SIGNIFICANT_DIGITS`] significant digits, trailing
/// zeros dropped, whole numbers below 1e15 in full (`1000000000`), others in exponent form
/// (`1e-300`, `1.5e20`); `NaN`, `inf` and `-inf` as Rust writes them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Num(pub f64);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let x = self.0;
        if !x.is_finite() || x == 0.0 {
            return write!(f, "{x}");
        }
        let magnitude = x.abs().log10().floor() as i32;
        if !(-4..15).contains(&magnitude) {
            let text = format!("{:.*e}", (SIGNIFICANT_DIGITS - 1) as usize, x);
            let (mantissa, exponent) = text.split_once('e').unwrap_or((&text, "0"));
            return write!(f, "{}e{exponent}", trim_zeros(mantissa));
        }
        let decimals = (SIGNIFICANT_DIGITS - 1 - magnitude).max(0) as usize;
        let text = format!("{x:.decimals$}");
        f.write_str(trim_zeros(&text))
    }
}

/// Digits a number written in full may have before [`shorten_numbers`] rewrites it: no integer a
/// program holds has more (`u64::MAX` has 20), so a longer run is a float printed whole.
pub const MAX_WHOLE_DIGITS: usize = 20;

/// `text` with every number of more than [`MAX_WHOLE_DIGITS`] digits rewritten as [`Num`] shows
/// it (`1` and 300 zeros -> `1e300`): the safety net for a message whose float another crate
/// printed with `{}` (serde's "invalid type: floating point `1000...`").
pub fn shorten_numbers(text: &str) -> String {
    let bytes = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut copied = 0;
    let mut i = 0;
    while i < bytes.len() {
        if !bytes[i].is_ascii_digit() || (i > 0 && bytes[i - 1].is_ascii_digit()) {
            i += 1;
            continue;
        }
        let start = if i > 0 && bytes[i - 1] == b'-' {
            i - 1
        } else {
            i
        };
        let mut end = i;
        while end < bytes.len() && bytes[end].is_ascii_digit() {
            end += 1;
        }
        let mut digits = end - i;
        if end + 1 < bytes.len() && bytes[end] == b'.' && bytes[end + 1].is_ascii_digit() {
            let fraction = end + 1;
            end = fraction;
            while end < bytes.len() && bytes[end].is_ascii_digit() {
                end += 1;
            }
            digits += end - fraction;
        }
        match text[start..end].parse::<f64>() {
            Ok(value) if digits > MAX_WHOLE_DIGITS => {
                out.push_str(&text[copied..start]);
                out.push_str(&Num(value).to_string());
                copied = end;
            }
            _ => {}
        }
        i = end;
    }
    out.push_str(&text[copied..]);
    out
}

/// `1.500` -> `1.5`, `2.000` -> `2`; text without a decimal point stays.
fn trim_zeros(text: &str) -> &str {
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.')
    } else {
        text
    }
}

/// Longest quoted input shown whole, in bytes; longer is elided in the middle.
pub const MAX_QUOTED_BYTES: usize = 160;

/// Longest line of a whole message shown whole, in bytes: the safety net for input quoted
/// anywhere (a config line in a parse error), generous so the message's own words survive.
pub const MAX_LINE_BYTES: usize = 1000;

/// Input text as a message quotes it: whole up to [`MAX_QUOTED_BYTES`], else its two ends
/// around `[... N bytes elided ...]` (cut at character boundaries).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Elided<'a>(pub &'a str);

impl fmt::Display for Elided<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write_elided(f, self.0, MAX_QUOTED_BYTES)
    }
}

/// Writes `text` whole if it has at most `max` bytes, else its first and last `max * 3 / 8`
/// bytes around the count of bytes left out.
fn write_elided(f: &mut impl fmt::Write, text: &str, max: usize) -> fmt::Result {
    if text.len() <= max {
        return f.write_str(text);
    }
    let kept = max * 3 / 8;
    let mut head = kept;
    while !text.is_char_boundary(head) {
        head -= 1;
    }
    let mut tail = text.len() - kept;
    while !text.is_char_boundary(tail) {
        tail += 1;
    }
    write!(
        f,
        "{}[... {} bytes elided ...]{}",
        &text[..head],
        tail - head,
        &text[tail..]
    )
}

/// [`Elided`] as an owned string, for error fields that hold the text they quote.
pub fn elide(text: &str) -> String {
    Elided(text).to_string()
}

/// Every line of a message longer than [`MAX_LINE_BYTES`] elided on its own (a multi-line
/// message keeps its shape).
pub fn elide_lines(text: &str) -> String {
    let mut out = String::with_capacity(text.len().min(4 * MAX_LINE_BYTES));
    for (i, line) in text.split('\n').enumerate() {
        if i > 0 {
            out.push('\n');
        }
        write_elided(&mut out, line, MAX_LINE_BYTES).expect("writing to a String cannot fail");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shown(x: f64) -> String {
        Num(x).to_string()
    }

    #[test]
    fn numbers_drop_binary_noise_and_keep_what_a_person_types() {
        assert_eq!(shown(0.1 + 0.2), "0.3");
        assert_eq!(shown(20.0 * 3.0 * 0.1), "6");
        assert_eq!(shown(0.09000000000000001), "0.09");
        assert_eq!(shown(40.3378), "40.3378");
        assert_eq!(shown(-74.6336), "-74.6336");
        assert_eq!(shown(-1.0), "-1");
        assert_eq!(shown(2.5), "2.5");
        assert_eq!(shown(1e9), "1000000000");
        assert_eq!(shown(1765432109.0), "1765432109");
        assert_eq!(shown(123456.789), "123456.789");
        assert_eq!(shown(0.001234), "0.001234");
        assert_eq!(shown(0.8912345678912), "0.8912345679");
        assert_eq!(shown(1e-300), "1e-300");
        assert_eq!(shown(1e300), "1e300");
        assert_eq!(shown(-1.5e20), "-1.5e20");
        assert_eq!(shown(0.0), "0");
        assert_eq!(shown(f64::NAN), "NaN");
        assert_eq!(shown(f64::INFINITY), "inf");
        assert_eq!(shown(f64::NEG_INFINITY), "-inf");
        // Rounding up across a power of ten stays short.
        assert_eq!(shown(9.99999999999), "10");
        assert_eq!(shown(0.00009999999999999), "1e-4");
    }

    #[test]
    fn numbers_printed_whole_are_shortened_and_integers_kept() {
        let whole = format!("{}", 1e300);
        let text = format!("invalid type: floating point `{whole}`, expected u64");
        assert_eq!(
            shorten_numbers(&text),
            "invalid type: floating point `1e300`, expected u64"
        );
        assert_eq!(shorten_numbers(&format!("x = -{whole}.5;")), "x = -1e300;");
        // A u64, a nanosecond time, a date and short numbers stay as they are.
        for kept in [
            "id 18446744073709551615",
            "run 1766601234567890123-42",
            "20261224T194333Z",
            "1.25 and -3",
        ] {
            assert_eq!(shorten_numbers(kept), kept);
        }
    }

    #[test]
    fn long_text_is_elided_in_the_middle_with_the_count() {
        assert_eq!(elide("short"), "short");
        let exact = "x".repeat(MAX_QUOTED_BYTES);
        assert_eq!(elide(&exact), exact);
        let long = format!(
            "{}{}{}",
            "a".repeat(60),
            "b".repeat(100_000),
            "c".repeat(60)
        );
        let shown = elide(&long);
        assert_eq!(
            shown,
            format!(
                "{}[... 100000 bytes elided ...]{}",
                "a".repeat(60),
                "c".repeat(60)
            )
        );
        // Multi-byte characters are never cut.
        let wide = "é".repeat(1000);
        let shown = elide(&wide);
        assert!(shown.len() < 200, "{}", shown.len());
        assert!(shown.starts_with("éé") && shown.ends_with("éé"));
        let lines = elide_lines(&format!("a\n{long}\nb"));
        assert_eq!(lines.lines().count(), 3);
        assert!(lines.contains("bytes elided") && lines.len() < 2 * MAX_LINE_BYTES);
        assert_eq!(elide_lines("one\ntwo"), "one\ntwo");
    }
}
