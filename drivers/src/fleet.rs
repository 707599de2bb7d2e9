//! UDP fleet link (placeholder; owned by the fleet branch).
