//! Field helpers shared by parse and format: the split fields of one sentence, fixed-precision numbers.

use super::SentenceError;

pub(super) struct Fields<'a> {
    sentence: &'static str,
    fields: Vec<&'a str>,
}

impl<'a> Fields<'a> {
    /// How many fields the sentence has (optional trailing ones change the layout).
    pub(super) fn count(&self) -> usize {
        self.fields.len()
    }

    pub(super) fn new(
        sentence: &'static str,
        rest: &'a str,
        min: usize,
        max: Option<usize>,
    ) -> Result<Self, SentenceError> {
        let fields: Vec<&str> = rest.split(',').collect();
        let n = fields.len();
        if n < min || max.is_some_and(|max| n > max) {
            return Err(SentenceError::FieldCount {
                sentence,
                actual: n,
                min,
                max,
            });
        }
        Ok(Fields { sentence, fields })
    }
    pub(super) fn text(&self, i: usize) -> &'a str {
        self.fields.get(i).copied().unwrap_or("")
    }
    pub(super) fn f64(&self, i: usize, field: &'static str) -> Result<f64, SentenceError> {
        parse_f64(self.sentence, field, self.text(i))
    }
    pub(super) fn opt_f64(
        &self,
        i: usize,
        field: &'static str,
    ) -> Result<Option<f64>, SentenceError> {
        match self.text(i) {
            "" => Ok(None),
            t => parse_f64(self.sentence, field, t).map(Some),
        }
    }
    pub(super) fn int<T: std::str::FromStr>(
        &self,
        i: usize,
        field: &'static str,
    ) -> Result<T, SentenceError> {
        let text = self.text(i);
        text.parse().map_err(|_| SentenceError::BadNumber {
            sentence: self.sentence,
            field,
            text: text.to_string(),
        })
    }
    pub(super) fn flag(&self, i: usize, field: &'static str) -> Result<bool, SentenceError> {
        match self.text(i) {
            "0" => Ok(false),
            "1" => Ok(true),
            t => Err(SentenceError::BadField {
                sentence: self.sentence,
                field,
                text: t.to_string(),
            }),
        }
    }
    pub(super) fn rest(&self, from: usize) -> Vec<String> {
        self.fields
            .iter()
            .skip(from)
            .map(|s| s.to_string())
            .collect()
    }
}

pub(super) fn parse_f64(
    sentence: &'static str,
    field: &'static str,
    text: &str,
) -> Result<f64, SentenceError> {
    // Only plain decimal numbers: Rust's parser also takes "inf" and "NaN", which no UVC sends.
    let plain = !text.is_empty()
        && text
            .bytes()
            .all(|b| b.is_ascii_digit() || b == b'.' || b == b'-' || b == b'+');
    match text.parse::<f64>() {
        Ok(x) if plain && x.is_finite() => Ok(x),
        _ => Err(SentenceError::BadNumber {
            sentence,
            field,
            text: text.to_string(),
        }),
    }
}

/// Appends `,field` for each field (the raw extras a sentence carries through).
pub(super) fn push_fields(b: &mut String, fields: &[String]) {
    for f in fields {
        b.push(',');
        b.push_str(f);
    }
}

pub(super) fn fixed(x: f64, decimals: usize) -> String {
    let s = format!("{x:.decimals$}");
    // "-0.0" would not survive a compare of texts; write zero without a sign.
    if s.starts_with('-') && s[1..].bytes().all(|b| b == b'0' || b == b'.') {
        s[1..].to_string()
    } else {
        s
    }
}

pub(super) fn has_nonzero_digit(text: &str) -> bool {
    text.bytes().any(|b| (b'1'..=b'9').contains(&b))
}

pub(super) fn fixed_opt(x: Option<f64>, decimals: usize) -> String {
    x.map(|x| fixed(x, decimals)).unwrap_or_default()
}
