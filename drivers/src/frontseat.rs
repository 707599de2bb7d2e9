//! The frontseat link: sans-IO state machine and the async task around it.
