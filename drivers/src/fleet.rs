//! The UDP fleet link: HMAC-SHA256-authenticated, replay-protected datagrams carrying any serde
//! payload (vehicle reports between vehicles, or the shore station's target sets).
//!
//! The core is sans-IO ([`encode`], [`Sender`], [`Receiver::accept`]); [`FleetLink`] is the tokio
//! UDP shell around it (the `io` feature). Nothing here knows what the payload means.

mod config;
#[cfg(feature = "io")]
mod socket;
mod wire;

pub use config::{
    FleetConfig, FleetConfigError, FleetKey, KeyError, KeySource, MulticastConfig, MIN_KEY_LEN,
};
#[cfg(feature = "io")]
pub use socket::{boot_epoch_now, FleetError, FleetLink, FleetRx, FleetTx, SendOutcome};
pub use wire::{
    encode, Accepted, Datagram, Dropped, EncodeError, Receiver, RxCounters, Sender, HEADER_LEN,
    MAGIC, MAX_DATAGRAM_LEN, MIN_DATAGRAM_LEN, TAG_LEN, VERSION,
};
