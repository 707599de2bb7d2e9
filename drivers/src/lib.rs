//! Iver2 Remote Helm sentence codec, transports, frontseat link, and the UDP fleet link.

pub mod actuator;
pub mod codec;
pub mod fleet;
pub mod frontseat;
pub mod receiver;
pub mod sentence;
#[cfg(feature = "test-support")]
pub mod test_support;
pub mod transport;
