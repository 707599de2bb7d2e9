//! `circum-bench-report`: turns criterion's saved estimates and the bench binaries' printed
//! figures into `bench/run`'s summary, one line per figure.
//!
//! Usage: `circum-bench-report --criterion DIR --since UNIX_SECONDS < SPEC`, where each SPEC line
//! (blank lines and `#` comments skipped) is one of
//!   `C | label | criterion full id`         median time of one iteration
//!   `T | label | criterion full id | noun`  throughput (elements/s) at the median time
//!   `F | path of a bench's output`          every `bench-figure: label | value` line in it
//! Criterion results older than `--since` count as missing, so a bench that did not run cannot
//! pass off an old number. Any missing figure is shown as MISSING and the exit status is 1.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use anyhow::{bail, Context, Result};
use serde_json::Value;

/// The prefix a bench binary puts before a figure it measured itself.
const FIGURE_PREFIX: &str = "bench-figure: ";

/// One criterion benchmark's saved result (`new/benchmark.json` + `new/estimates.json`).
#[derive(Debug, Clone, PartialEq)]
struct Saved {
    median_ns: f64,
    /// Elements per iteration, when the bench declares `Throughput::Elements`.
    elements: Option<u64>,
    modified: SystemTime,
}

/// A line of the summary: a label and either its value or why it is missing.
type Figure = (String, Result<String, String>);

fn main() -> Result<()> {
    let mut criterion_dir = None;
    let mut since = None;
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--criterion" => criterion_dir = args.next().map(PathBuf::from),
            "--since" => {
                let s = args.next().context("--since needs a value")?;
                let secs: u64 = s
                    .parse()
                    .with_context(|| format!("--since {s:?} is not whole seconds"))?;
                since = Some(UNIX_EPOCH + Duration::from_secs(secs));
            }
            other => bail!(
                "unknown argument {other:?} (usage: --criterion DIR --since UNIX_SECONDS < SPEC)"
            ),
        }
    }
    let criterion_dir = criterion_dir.context("--criterion DIR is required")?;
    let since = since.unwrap_or(UNIX_EPOCH);
    let saved = load_criterion(&criterion_dir)?;
    let spec = std::io::read_to_string(std::io::stdin()).context("reading the spec on stdin")?;
    let figures = figures(&spec, &saved, since, |p| {
        std::fs::read_to_string(p).map_err(|e| format!("cannot read {}: {e}", p.display()))
    })?;
    print!("{}", render(&figures));
    let missing = figures.iter().filter(|f| f.1.is_err()).count();
    if missing > 0 {
        eprintln!(
            "circum-bench-report: {missing} of {} figures missing",
            figures.len()
        );
        std::process::exit(1);
    }
    Ok(())
}

/// Every benchmark under criterion's output directory, by its full id (`group/function`).
fn load_criterion(dir: &Path) -> Result<HashMap<String, Saved>> {
    let mut found = HashMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let entries = match std::fs::read_dir(&d) {
            Ok(e) => e,
            // No criterion directory yet: every criterion figure will show as missing.
            Err(_) if d == dir => return Ok(found),
            Err(e) => return Err(e).with_context(|| format!("listing {}", d.display())),
        };
        for entry in entries {
            let path = entry?.path();
            if !path.is_dir() {
                continue;
            }
            if path.file_name().is_some_and(|n| n == "new") {
                if path.join("benchmark.json").is_file() {
                    let (id, saved) = read_saved(&path)?;
                    found.insert(id, saved);
                }
            } else {
                stack.push(path);
            }
        }
    }
    Ok(found)
}

/// Reads one `new/` directory: the full id and throughput from `benchmark.json`, the median from
/// `estimates.json`, and when that was written.
fn read_saved(new_dir: &Path) -> Result<(String, Saved)> {
    let read = |name: &str| -> Result<Value> {
        let path = new_dir.join(name);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
    };
    let benchmark = read("benchmark.json")?;
    let estimates = read("estimates.json")?;
    let id = benchmark["full_id"]
        .as_str()
        .with_context(|| format!("no full_id in {}/benchmark.json", new_dir.display()))?
        .to_string();
    let median_ns = estimates["median"]["point_estimate"]
        .as_f64()
        .with_context(|| format!("no median in {}/estimates.json", new_dir.display()))?;
    let throughput = &benchmark["throughput"];
    let elements = throughput["Elements"]
        .as_u64()
        .or_else(|| throughput["ElementsAndBytes"]["elements"].as_u64());
    let modified = std::fs::metadata(new_dir.join("estimates.json"))?.modified()?;
    Ok((
        id,
        Saved {
            median_ns,
            elements,
            modified,
        },
    ))
}

/// Evaluates the spec into figures; `read` gives a bench output file's text.
fn figures(
    spec: &str,
    saved: &HashMap<String, Saved>,
    since: SystemTime,
    read: impl Fn(&Path) -> Result<String, String>,
) -> Result<Vec<Figure>> {
    let mut out = Vec::new();
    for (n, line) in spec.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split('|').map(str::trim).collect();
        let fresh = |id: &str| -> Result<&Saved, String> {
            let s = saved
                .get(id)
                .ok_or_else(|| format!("MISSING: no criterion result for {id:?}"))?;
            if s.modified < since {
                return Err(format!(
                    "MISSING: criterion result for {id:?} is from an earlier run"
                ));
            }
            Ok(s)
        };
        match fields.as_slice() {
            ["C", label, id] => {
                out.push((label.to_string(), fresh(id).map(|s| duration(s.median_ns))));
            }
            ["T", label, id, noun] => {
                let value = fresh(id).and_then(|s| {
                    let e = s
                        .elements
                        .ok_or_else(|| format!("MISSING: {id:?} declares no element throughput"))?;
                    Ok(throughput(e, s.median_ns, noun))
                });
                out.push((label.to_string(), value));
            }
            ["F", path] => {
                let path = Path::new(path);
                let before = out.len();
                match read(path) {
                    Ok(text) => out.extend(printed_figures(&text)),
                    Err(why) => out.push((path.display().to_string(), Err(format!("MISSING: {why}")))),
                }
                if out.len() == before {
                    out.push((
                        path.display().to_string(),
                        Err(format!("MISSING: no `{}` lines in it", FIGURE_PREFIX.trim())),
                    ));
                }
            }
            _ => bail!("spec line {}: {line:?} is not `C | label | id`, `T | label | id | noun` or `F | path`", n + 1),
        }
    }
    Ok(out)
}

/// The `bench-figure: label | value` lines of a bench binary's output.
fn printed_figures(text: &str) -> Vec<Figure> {
    text.lines()
        .filter_map(|l| l.trim().strip_prefix(FIGURE_PREFIX))
        .map(|rest| match rest.split_once('|') {
            Some((label, value)) => (label.trim().to_string(), Ok(value.trim().to_string())),
            None => (
                rest.trim().to_string(),
                Err("MISSING: no `| value`".to_string()),
            ),
        })
        .collect()
}

/// The summary: each label, dots out to a common column, then the value.
fn render(figures: &[Figure]) -> String {
    let width = figures
        .iter()
        .map(|f| f.0.chars().count())
        .max()
        .unwrap_or(0)
        + 4;
    let mut out = String::new();
    for (label, value) in figures {
        let dots = ".".repeat(width - label.chars().count() - 1);
        let value = match value {
            Ok(v) | Err(v) => v,
        };
        out.push_str(&format!("{label} {dots} {value}\n"));
    }
    out
}

/// Three significant figures: 6.40, 64.0, 640.
fn three_figures(x: f64) -> String {
    if x.abs() >= 99.95 {
        format!("{x:.0}")
    } else if x.abs() >= 9.995 {
        format!("{x:.1}")
    } else {
        format!("{x:.2}")
    }
}

/// A time in nanoseconds in the unit that puts it in [1, 1000).
fn duration(ns: f64) -> String {
    let (value, unit) = if ns < 999.5 {
        (ns, "ns")
    } else if ns < 999.5e3 {
        (ns / 1e3, "us")
    } else if ns < 999.5e6 {
        (ns / 1e6, "ms")
    } else {
        (ns / 1e9, "s")
    };
    format!("{} {unit}", three_figures(value))
}

/// Elements per second with an SI prefix, and the time of one iteration beside it.
fn throughput(elements: u64, median_ns: f64, noun: &str) -> String {
    let per_s = elements as f64 / (median_ns * 1e-9);
    let (value, prefix) = if per_s < 999.5 {
        (per_s, "")
    } else if per_s < 999.5e3 {
        (per_s / 1e3, "k ")
    } else if per_s < 999.5e6 {
        (per_s / 1e6, "M ")
    } else {
        (per_s / 1e9, "G ")
    };
    format!(
        "{} {prefix}{noun}/s ({elements} {noun} in {})",
        three_figures(value),
        duration(median_ns)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn saved(median_ns: f64, elements: Option<u64>) -> Saved {
        Saved {
            median_ns,
            elements,
            modified: UNIX_EPOCH + Duration::from_secs(2_000),
        }
    }

    #[test]
    fn durations_and_throughputs_read_in_three_figures() {
        assert_eq!(duration(6_412.0), "6.41 us");
        assert_eq!(duration(999.7), "1.00 us");
        assert_eq!(duration(31_260.0), "31.3 us");
        assert_eq!(duration(127_000_000.0), "127 ms");
        assert_eq!(duration(3.5e9), "3.50 s");
        // 1_000_000 messages in 3.846 s: 260 k/s.
        assert_eq!(
            throughput(1_000_000, 3.846e9, "msg"),
            "260 k msg/s (1000000 msg in 3.85 s)"
        );
        // 1000 lines in 465 us: 2.15 M/s.
        assert_eq!(
            throughput(1000, 465_000.0, "lines"),
            "2.15 M lines/s (1000 lines in 465 us)"
        );
    }

    #[test]
    fn spec_evaluates_to_aligned_lines_and_flags_stale_or_absent_results() {
        let mut map = HashMap::new();
        map.insert("sim step".to_string(), saved(6_400.0, None));
        map.insert("decode/clean".to_string(), saved(465_000.0, Some(1000)));
        let mut old = saved(1.0, None);
        old.modified = UNIX_EPOCH + Duration::from_secs(500);
        map.insert("old".to_string(), old);
        let spec = "# comment\n\
            C | sim: one step | sim step\n\
            T | codec: decode | decode/clean | lines\n\
            C | stale | old\n\
            C | absent | nope\n\
            T | no throughput | sim step | msg\n\
            F | exec.log\n";
        let read = |p: &Path| {
            assert_eq!(p, Path::new("exec.log"));
            Ok(
                "noise\nbench-figure: executive: latency p50 / p99 | 0.031 / 0.127 ms\n"
                    .to_string(),
            )
        };
        let since = UNIX_EPOCH + Duration::from_secs(1_000);
        let figs = figures(spec, &map, since, read).unwrap();
        assert_eq!(figs.len(), 6);
        assert_eq!(figs[0], ("sim: one step".into(), Ok("6.40 us".into())));
        assert!(figs[2].1.as_ref().unwrap_err().contains("earlier run"));
        assert!(figs[3]
            .1
            .as_ref()
            .unwrap_err()
            .contains("no criterion result"));
        assert!(figs[4]
            .1
            .as_ref()
            .unwrap_err()
            .contains("no element throughput"));
        let text = render(&figs[..2]);
        assert_eq!(
            text,
            "sim: one step ... 6.40 us\n\
             codec: decode ... 2.15 M lines/s (1000 lines in 465 us)\n"
        );
        assert_eq!(
            render(&figs[5..]),
            "executive: latency p50 / p99 ... 0.031 / 0.127 ms\n"
        );
    }

    #[test]
    fn a_bench_output_without_figures_or_a_bad_spec_line_is_an_error() {
        let map = HashMap::new();
        let figs = figures("F | x.log\n", &map, UNIX_EPOCH, |_| Ok("nothing\n".into())).unwrap();
        assert_eq!(figs.len(), 1);
        assert!(figs[0].1.is_err());
        assert!(figures(
            "C | only a label\n",
            &map,
            UNIX_EPOCH,
            |_| Ok(String::new())
        )
        .is_err());
    }

    #[test]
    fn reads_a_criterion_directory_by_full_id() {
        let dir = tempfile::tempdir().unwrap();
        let new = dir
            .path()
            .join("decode")
            .join("clean_stream_lines")
            .join("new");
        std::fs::create_dir_all(&new).unwrap();
        std::fs::write(
            new.join("benchmark.json"),
            r#"{"group_id":"decode","function_id":"clean_stream_lines","value_str":null,
                "throughput":{"Elements":1000},"full_id":"decode/clean_stream_lines",
                "directory_name":"decode/clean_stream_lines","title":"decode/clean_stream_lines"}"#,
        )
        .unwrap();
        std::fs::write(
            new.join("estimates.json"),
            r#"{"mean":{"confidence_interval":{"confidence_level":0.95,"lower_bound":1.0,"upper_bound":2.0},"point_estimate":1.5,"standard_error":0.1},
                "median":{"confidence_interval":{"confidence_level":0.95,"lower_bound":1.0,"upper_bound":2.0},"point_estimate":465000.0,"standard_error":0.1}}"#,
        )
        .unwrap();
        // a `base/` beside `new/` is the previous run and must be ignored
        let base = new.parent().unwrap().join("base");
        std::fs::create_dir_all(&base).unwrap();
        std::fs::write(base.join("benchmark.json"), "not json").unwrap();
        let map = load_criterion(dir.path()).unwrap();
        assert_eq!(map.len(), 1);
        let s = &map["decode/clean_stream_lines"];
        assert_eq!(s.median_ns, 465_000.0);
        assert_eq!(s.elements, Some(1000));
        assert!(load_criterion(&dir.path().join("absent"))
            .unwrap()
            .is_empty());
    }
}
