//! Iver2 Remote Helm sentence codec, transports, frontseat link, and the UDP fleet link.
//!
//! The default `io` feature is the tokio side: the codecs' tokio-util impls, the transports,
//! the frontseat task and the fleet link's sockets. Without it what is left is sans-IO (codecs,
//! the frontseat link, the fleet wire format, configs): what the executive's core builds on.

pub mod actuator;
pub mod codec;
pub mod fleet;
pub mod frontseat;
pub mod receiver;
pub mod sentence;
#[cfg(feature = "test-support")]
pub mod test_support;
pub mod transport;
