//! The MCAP log writer (placeholder; owned by the log branch).
