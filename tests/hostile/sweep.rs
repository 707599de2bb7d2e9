//! `circum sweep` on a bad day (issue 28, items 2 and 12): an earlier sweep's table and runs are
//! not replaced unasked, `--force` removes only what the sweep wrote, and `--jobs` is bounded
//! where it is read.

use std::path::Path;
use std::time::Duration;

use crate::common::{circum_in, table2_sweep_args};

/// A 200 s sweep of one point takes under 1 s in virtual time (measured 0.27 s); the bound is
/// for a loaded CI machine.
const SWEEP_LIMIT: Duration = Duration::from_secs(60);

/// `circum sweep GRID` of Table 2's single target for 200 mission s into `out`, with `extra`.
fn table2_sweep(dir: &Path, out: &Path, extra: &[&str]) -> (Option<i32>, String, String) {
    let args = table2_sweep_args(&dir.join("grid.toml"), out, extra);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    circum_in(dir, &args, SWEEP_LIMIT)
}

/// Without `--force` an earlier sweep is refused, naming what is there (it once deleted
/// `D/run-NNNN` whole, the user's files in it included); with it, the note the user left in a
/// run's directory outlives the sweep. `--jobs 100000` once started 2,945 threads and never ran.
#[test]
fn an_earlier_sweep_is_not_replaced_unasked_and_jobs_are_bounded() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("grid.toml"),
        "[grid]\ngps_latency_s = [1.0]\n",
    )
    .unwrap();
    let out = dir.path().join("sweep");
    let sweep = |extra: &[&str]| table2_sweep(dir.path(), &out, extra);
    let (code, stdout, stderr) = sweep(&["--keep-logs"]);
    assert_eq!(code, Some(0), "{stdout}\n{stderr}");
    let note = out.join("run-0000/notes.txt");
    std::fs::write(&note, "the user's own").unwrap();
    let table = std::fs::read(out.join("sweep.csv")).unwrap();

    let (code, _, stderr) = sweep(&[]);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("already holds run-0000, sweep.csv; give another directory, or --force"),
        "{stderr}"
    );
    assert!(note.exists());
    assert_eq!(std::fs::read(out.join("sweep.csv")).unwrap(), table);

    let files = || {
        let mut names: Vec<String> = std::fs::read_dir(out.join("run-0000"))
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    };
    let before = files();
    assert!(before.contains(&"notes.txt".to_string()), "{before:?}");
    let (code, stdout, stderr) = sweep(&["--force"]);
    assert_eq!(code, Some(0), "{stdout}\n{stderr}");
    // This run's log and truth (which replaced the first's truth, as --force says) are removed;
    // the note and the first sweep's log, named for its start, are not.
    let kept: Vec<String> = before
        .into_iter()
        .filter(|n| !n.ends_with("-truth.csv"))
        .collect();
    assert_eq!(files(), kept);

    for jobs in ["100000", "257"] {
        let (code, _, stderr) = sweep(&["--force", "--jobs", jobs]);
        assert_eq!(code, Some(1), "{stderr}");
        assert!(
            stderr.contains(&format!("{jobs} is not in 0..=256")),
            "{stderr}"
        );
    }
}
