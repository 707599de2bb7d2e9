//! Standard output for every subcommand ([`outln!`] and [`out!`]): a failed write never stops
//! the work a command was asked for (`circum demo | head -1` still runs the replay and writes the
//! figures). The first failure is kept and later output dropped; [`finish`] flushes and says
//! what became of standard output, for `main` to report once the command is done.

use std::io::Write as _;
use std::sync::Mutex;

/// The first error standard output gave, if any.
static FAILED: Mutex<Option<std::io::Error>> = Mutex::new(None);

/// Writes `args` to standard output, unless an earlier write failed; a failure is remembered.
/// Always `Ok`: the callers' `?` stays, and nothing stops for a reader that went away.
pub fn write(args: std::fmt::Arguments<'_>) -> std::io::Result<()> {
    let mut failed = FAILED.lock().unwrap_or_else(|e| e.into_inner());
    if failed.is_none() {
        if let Err(e) = std::io::stdout().lock().write_fmt(args) {
            *failed = Some(e);
        }
    }
    Ok(())
}

/// Flushes standard output; the first error it gave (a write's or this flush's), if any.
pub fn finish() -> Option<std::io::Error> {
    let mut failed = FAILED.lock().unwrap_or_else(|e| e.into_inner());
    if failed.is_none() {
        if let Err(e) = std::io::stdout().lock().flush() {
            *failed = Some(e);
        }
    }
    failed.take()
}
