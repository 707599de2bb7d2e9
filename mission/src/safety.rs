//! The executive safety envelope (placeholder; owned by a later branch).
