//! Each vehicle's ground truth: its CSV file, written row by row, and the server's truth channel.

use std::io::Write;
use std::path::{Path, PathBuf};

use tokio::sync::mpsc;

use super::ServerError;
use crate::uvc::TruthRow;

pub(super) struct Truth {
    vehicle: String,
    path: PathBuf,
    out: std::io::BufWriter<std::fs::File>,
    /// One row's text, reused.
    line: String,
}

pub(super) fn open_truth(vehicle: &str, path: &Path) -> Result<Truth, ServerError> {
    let err = |source| ServerError::Truth {
        vehicle: vehicle.to_string(),
        path: path.to_path_buf(),
        source,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(err)?;
    }
    let file = std::fs::File::create(path).map_err(err)?;
    let mut out = std::io::BufWriter::new(file);
    out.write_all(TruthRow::CSV_HEADER.as_bytes())
        .map_err(err)?;
    Ok(Truth {
        vehicle: vehicle.to_string(),
        path: path.to_path_buf(),
        out,
        line: String::with_capacity(160),
    })
}

impl Truth {
    fn error(&self, source: std::io::Error) -> ServerError {
        ServerError::Truth {
            vehicle: self.vehicle.clone(),
            path: self.path.clone(),
            source,
        }
    }
    pub(super) fn write(&mut self, row: &TruthRow) -> Result<(), ServerError> {
        self.line.clear();
        row.push_csv_line(&mut self.line);
        self.out
            .write_all(self.line.as_bytes())
            .map_err(|e| self.error(e))
    }
    pub(super) fn flush(&mut self) -> Result<(), ServerError> {
        self.out.flush().map_err(|e| self.error(e))
    }
}

/// Where a vehicle's ground truth goes: its CSV file, and the server's truth channel.
pub(super) struct TruthSinks {
    pub(super) csv: Option<Truth>,
    pub(super) tx: Option<(usize, mpsc::UnboundedSender<(usize, TruthRow)>)>,
}

impl TruthSinks {
    pub(super) fn as_mut(&mut self) -> Option<&mut Truth> {
        self.csv.as_mut()
    }
}
