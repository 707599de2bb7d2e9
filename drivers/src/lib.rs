//! Iver2 Remote Helm sentence codec, transports, frontseat link, simulated frontseat, and the UDP fleet link.
pub mod uvc_sim;
