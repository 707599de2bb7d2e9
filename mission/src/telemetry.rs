//! Typed telemetry records logged on MCAP topics (placeholder; owned by the log branch).
