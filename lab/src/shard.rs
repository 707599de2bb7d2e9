//! Sweeps on a cluster: `circum sweep GRID --shard K/N` runs every N-th point of the grid from K
//! on (an array job's task K of N) and writes its rows under its own name with a manifest of the
//! points it ran; `circum sweep merge DIR...` joins the shards into the table and `sweep.csv` one
//! whole run would have written, and names every point no shard delivered. Each point's runs and
//! seeds are the grid's, so a point's rows are the same whatever the sharding.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::demo::LabError;

/// Most shards of one sweep (an array job's tasks).
pub const MAX_SHARDS: usize = 10_000;

/// Shard `index` of `count` (`K/N` on the command line, 0 <= K < N).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        let bad = || format!("{text:?} is not K/N with 0 <= K < N <= {MAX_SHARDS} (e.g. 0/4)");
        let (k, n) = text.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) = (
            k.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if count == 0 || count > MAX_SHARDS || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl Shard {
    /// Whether the grid's point `index` is this shard's.
    pub fn has(&self, index: usize) -> bool {
        index % self.count == self.index
    }

    /// The shard's file stem in the sweep's directory (`sweep-shard-0003-of-0010`).
    pub fn name(&self) -> String {
        format!("sweep-shard-{:04}-of-{:04}", self.index, self.count)
    }
}

/// What a shard leaves beside its rows (`<name>.toml`): what a merge checks and joins by.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    pub shard: usize,
    pub of: usize,
    /// Points in the whole grid.
    pub points: usize,
    /// The table's header lines (the convention's), as a whole run prints them.
    pub table_header: String,
    /// The CSV's header line.
    pub csv_header: String,
    /// The grid's points this shard ran and took rows from.
    pub done: Vec<usize>,
    /// The grid's points this shard ran and that failed, with why.
    pub failed: BTreeMap<String, String>,
}

impl Manifest {
    pub fn path(dir: &Path, shard: Shard) -> PathBuf {
        dir.join(format!("{}.toml", shard.name()))
    }
    pub fn csv_path(dir: &Path, shard: Shard) -> PathBuf {
        dir.join(format!("{}.csv", shard.name()))
    }
}

/// The shards of a sweep joined.
#[derive(Debug, Clone, PartialEq)]
pub struct Merged {
    pub table_header: String,
    pub csv_header: String,
    /// Every row's cells, in the grid's order (a point's rows in their vehicles' order).
    pub rows: Vec<Vec<String>>,
    pub shards: usize,
    pub points: usize,
    /// Points without rows, with why: failed in a shard, or their shard's files absent.
    pub missing: Vec<(usize, String)>,
}

fn read(path: &Path) -> Result<String, LabError> {
    std::fs::read_to_string(path).map_err(|source| LabError::Io {
        what: format!("cannot read {}", path.display()),
        source,
    })
}

/// Joins every shard found in `dirs` (their `sweep-shard-*.toml` manifests and CSVs): they must
/// be of one sweep (the same grid size, shard count and columns), each shard once.
pub fn merge(dirs: &[PathBuf]) -> Result<Merged, LabError> {
    let manifests = read_manifests(dirs)?;
    let Some((first, first_path)) = manifests.values().next().cloned() else {
        return Err(bad(format!(
            "no sweep-shard-*.toml in {}",
            dirs.iter()
                .map(|d| d.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    };
    let mut rows: Vec<(usize, usize, Vec<String>)> = Vec::new();
    let mut delivered = BTreeSet::new();
    let mut failed: BTreeMap<usize, String> = BTreeMap::new();
    for (m, path) in manifests.values() {
        check_same_sweep(m, path, &first, &first_path)?;
        rows.extend(shard_rows(m, path)?);
        delivered.extend(m.done.iter().copied());
        for (point, why) in &m.failed {
            if let Ok(p) = point.parse::<usize>() {
                failed.insert(p, why.clone());
            }
        }
    }
    rows.sort_by_key(|(run, order, _)| (*run, *order));
    let missing = (0..first.points)
        .filter(|p| !delivered.contains(p))
        .map(|p| {
            let why = failed.get(&p).cloned().unwrap_or_else(|| {
                format!("no files of its shard, {} of {}", p % first.of, first.of)
            });
            (p, why)
        })
        .collect();
    Ok(Merged {
        table_header: first.table_header,
        csv_header: first.csv_header,
        rows: rows.into_iter().map(|(_, _, cells)| cells).collect(),
        shards: manifests.len(),
        points: first.points,
        missing,
    })
}

/// Why `circum sweep merge` cannot join the shards.
fn bad(m: String) -> LabError {
    LabError::Mission(format!("sweep merge: {m}"))
}

/// Every shard manifest in `dirs` (in name order within each), by shard; a shard found twice is
/// refused.
fn read_manifests(dirs: &[PathBuf]) -> Result<BTreeMap<usize, (Manifest, PathBuf)>, LabError> {
    let mut manifests: BTreeMap<usize, (Manifest, PathBuf)> = BTreeMap::new();
    for dir in dirs {
        let entries = std::fs::read_dir(dir).map_err(|source| LabError::Io {
            what: format!("cannot read the directory {}", dir.display()),
            source,
        })?;
        let mut names: Vec<PathBuf> = entries
            .flatten()
            .map(|e| e.path())
            .filter(|p| {
                let name = p.file_name().map(|n| n.to_string_lossy().into_owned());
                name.is_some_and(|n| n.starts_with("sweep-shard-") && n.ends_with(".toml"))
            })
            .collect();
        names.sort();
        for path in names {
            let manifest: Manifest = toml::from_str(&read(&path)?)
                .map_err(|e| bad(format!("{}: {}", path.display(), e.message())))?;
            if let Some((_, first)) = manifests.get(&manifest.shard) {
                return Err(bad(format!(
                    "shard {} of {} is in both {} and {}",
                    manifest.shard,
                    manifest.of,
                    first.display(),
                    path.display()
                )));
            }
            manifests.insert(manifest.shard, (manifest, path));
        }
    }
    Ok(manifests)
}

/// Refuses shard `m` (at `path`) when it is of another sweep than `first`.
fn check_same_sweep(
    m: &Manifest,
    path: &Path,
    first: &Manifest,
    first_path: &Path,
) -> Result<(), LabError> {
    let same = (m.of, m.points, &m.csv_header, &m.table_header)
        == (
            first.of,
            first.points,
            &first.csv_header,
            &first.table_header,
        );
    if !same {
        return Err(bad(format!(
            "{} is of another sweep than {} ({} shards of {} points against {} of {}, or \
             other columns)",
            path.display(),
            first_path.display(),
            m.of,
            m.points,
            first.of,
            first.points
        )));
    }
    Ok(())
}

/// Shard `m`'s rows from its CSV beside `path`: (run, order in the file, cells), each of a
/// point the shard ran.
fn shard_rows(m: &Manifest, path: &Path) -> Result<Vec<(usize, usize, Vec<String>)>, LabError> {
    let mut rows = Vec::new();
    let csv_path = path.with_extension("csv");
    let text = read(&csv_path)?;
    let mut lines = text.lines();
    if lines.next() != Some(m.csv_header.as_str()) {
        return Err(bad(format!(
            "{}: its header is not its manifest's",
            csv_path.display()
        )));
    }
    for (order, line) in lines.enumerate() {
        let cells: Vec<String> = line.split(',').map(str::to_string).collect();
        let run = cells.first().and_then(|c| c.parse::<usize>().ok());
        match run {
            Some(run) if m.done.contains(&run) => rows.push((run, order, cells)),
            _ => {
                return Err(bad(format!(
                    "{}: the row {line:?} is of no point the shard ran",
                    csv_path.display()
                )))
            }
        }
    }
    Ok(rows)
}

impl Merged {
    /// The table as a whole run prints it.
    pub fn table(&self) -> String {
        let header: Vec<String> = self.csv_header.split(',').map(str::to_string).collect();
        crate::sweep::table_of_cells(&self.table_header, header, self.rows.clone())
    }

    /// `sweep.csv` as a whole run writes it.
    pub fn csv(&self) -> String {
        let mut out = format!("{}\n", self.csv_header);
        for row in &self.rows {
            let _ = writeln!(out, "{}", row.join(","));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shard_is_k_of_n_and_takes_every_nth_point() {
        let s: Shard = "1/3".parse().unwrap();
        assert_eq!(s, Shard { index: 1, count: 3 });
        let mine: Vec<usize> = (0..8).filter(|&p| s.has(p)).collect();
        assert_eq!(mine, [1, 4, 7]);
        assert_eq!(s.name(), "sweep-shard-0001-of-0003");
        for bad in ["3/3", "0/0", "a/2", "1", "-1/2", "0/10001"] {
            let e = bad.parse::<Shard>().unwrap_err();
            assert!(e.contains("is not K/N"), "{bad}: {e}");
        }
    }
}
