//! The mission TOML configuration and its validation (placeholder; owned by the sim branch).
