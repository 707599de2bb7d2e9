//! The pure kinematic simulator (placeholder; owned by the sim branch).
