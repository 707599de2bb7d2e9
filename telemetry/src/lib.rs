//! The one vocabulary of circum: every record that crosses a boundary (a sentence in or out, a
//! fix, a heading, an estimate, the controller's state, a command, a peer's report, a target set,
//! a link change, an event, the simulator's truth), the crash-safe MCAP writer that logs them and
//! the tolerant reader that gives them back. Writer and reader live together so the file format
//! has one owner.
//!
//! - [`record`] (re-exported at the root): the record types, one MCAP topic each, with generated
//!   JSON schemas.
//! - `write` (feature `mcap`, on by default): the no-seek MCAP writer (whole chunks, timed
//!   flush, rotation).
//! - [`lock`]: one run per output directory.
//! - `read` (feature `mcap`): the streaming, truncation-tolerant reader and the merge of several
//!   logs by time.
//! - `testing` (feature `test-support`): synthetic logs for tests and benches, here and downstream.
//!
//! Without `mcap` the crate is the records alone (no file format, no codec): what `mission`
//! builds on, so the pure crates stay pure by build, not by convention.

pub mod live;
pub mod lock;
#[cfg(feature = "mcap")]
pub mod read;
pub mod record;
#[cfg(feature = "test-support")]
pub mod testing;
#[cfg(feature = "mcap")]
pub mod write;

pub use record::*;
