//! CSV export: one table per topic, nested JSON flattened into `a.b.c` columns, arrays indexed `a.0.x`.
//!
//! Two passes over the log keep memory independent of its length: the first collects each topic's
//! columns ([`Columns::observe`]), the second writes rows ([`CsvTable::write_row`]).

use std::collections::HashMap;
use std::io::{self, Write};

use serde_json::Value;

/// Flattens a JSON value into (column, cell) pairs. Objects join keys with '.', arrays use the
/// index as key, scalars become their text (strings unquoted, null empty).
pub fn flatten(value: &Value) -> Vec<(String, String)> {
    let mut out = Vec::new();
    flatten_into(value, String::new(), &mut out);
    out
}

fn flatten_into(value: &Value, prefix: String, out: &mut Vec<(String, String)>) {
    let join = |key: &str| {
        if prefix.is_empty() {
            key.to_string()
        } else {
            format!("{prefix}.{key}")
        }
    };
    match value {
        Value::Object(map) => {
            for (key, inner) in map {
                flatten_into(inner, join(key), out);
            }
        }
        Value::Array(items) => {
            for (i, inner) in items.iter().enumerate() {
                flatten_into(inner, join(&i.to_string()), out);
            }
        }
        Value::Null => out.push((prefix, String::new())),
        Value::Bool(b) => out.push((prefix, b.to_string())),
        Value::Number(n) => out.push((prefix, n.to_string())),
        Value::String(s) => out.push((prefix, s.clone())),
    }
}

/// The columns of one topic, in first-seen order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Columns {
    names: Vec<String>,
    index: HashMap<String, usize>,
}

impl Columns {
    /// Adds the columns of one message.
    pub fn observe(&mut self, value: &Value) {
        for (name, _) in flatten(value) {
            if !self.index.contains_key(&name) {
                self.index.insert(name.clone(), self.names.len());
                self.names.push(name);
            }
        }
    }

    pub fn names(&self) -> &[String] {
        &self.names
    }
}

/// Quotes a CSV cell when it holds a comma, quote or line break (RFC 4180).
pub fn csv_cell(cell: &str) -> String {
    if cell.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", cell.replace('"', "\"\""))
    } else {
        cell.to_string()
    }
}

/// A CSV table being written: `log_time` (s), then the topic's columns.
pub struct CsvTable<W: Write> {
    out: W,
    columns: Columns,
    cells: Vec<String>,
    /// Rows with a column the first pass did not see (the file changed between passes).
    pub unknown_columns: u64,
}

impl<W: Write> CsvTable<W> {
    /// Writes the header row.
    pub fn new(mut out: W, columns: Columns) -> io::Result<Self> {
        let mut header = vec!["log_time".to_string()];
        header.extend(columns.names().iter().map(|n| csv_cell(n)));
        writeln!(out, "{}", header.join(","))?;
        let cells = vec![String::new(); columns.names.len()];
        Ok(CsvTable {
            out,
            columns,
            cells,
            unknown_columns: 0,
        })
    }

    /// Writes one message; columns it lacks stay empty.
    pub fn write_row(&mut self, log_time: f64, value: &Value) -> io::Result<()> {
        self.cells.iter_mut().for_each(String::clear);
        for (name, cell) in flatten(value) {
            match self.columns.index.get(&name) {
                Some(&i) => self.cells[i] = csv_cell(&cell),
                None => self.unknown_columns += 1,
            }
        }
        write!(self.out, "{log_time}")?;
        for cell in &self.cells {
            write!(self.out, ",{cell}")?;
        }
        writeln!(self.out)
    }

    pub fn finish(mut self) -> io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

/// A file name for a topic: '/' and other awkward characters become '_'.
pub fn topic_file_name(topic: &str) -> String {
    let name: String = topic
        .trim_start_matches('/')
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("{}.csv", if name.is_empty() { "topic" } else { &name })
}
