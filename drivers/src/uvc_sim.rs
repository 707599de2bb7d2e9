//! Simulated Iver2 frontseat (placeholder; owned by the uvc branch).
