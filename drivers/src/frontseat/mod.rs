//! The frontseat link: a sans-IO state machine ([`FrontseatLink`]) and the async task around it
//! ([`FrontseatClient`] / [`run`]) that owns the transport, reconnects, and talks to the executive.
//!
//! Split as [`crate::fleet`] is: `link` is the sans-IO core (what to send and when, the link's
//! state and conditions; time is an argument), `event` what the task reports, `client` the tokio
//! shell (the `io` feature), `config` its settings.
//!
//! The executive's use of the async part:
//!
//! ```no_run
//! # async fn demo() {
//! use drivers::frontseat::{FrontseatClient, FrontseatConfig, FrontseatEvent, HelmCommand};
//! use drivers::sentence::{Actuators, Omp};
//! use drivers::transport::TransportConfig;
//!
//! let config = FrontseatConfig::new(TransportConfig::Tcp { address: "127.0.0.1:5000".into() });
//! let mut client = FrontseatClient::spawn(config, tokio::time::Instant::now());
//! let omp = Omp::from_actuators(Actuators { motor: 0xA0, ..Actuators::NEUTRAL }, 4);
//! client.hold(HelmCommand::Primitive(omp)).await.unwrap();
//! while let Some(event) = client.next_event().await {
//!     if let FrontseatEvent::Osi { t, osi } = event {
//!         println!("{t}: mode {:?} at {:?} {:?}", osi.mode, osi.lat_deg, osi.lon_deg);
//!     }
//! }
//! client.shutdown().await;
//! # }
//! ```

#[cfg(feature = "io")]
mod client;
mod config;
mod event;
mod link;
mod settings;

#[cfg(feature = "io")]
pub use client::{instant_at, run, EventSink, FrontseatClient, FrontseatCommand, TaskEnded};
pub use config::{FrontseatConfig, FrontseatConfigError};
pub use event::{Direction, FrontseatEvent};
pub use link::{Condition, FrontseatLink, LinkEvent, LinkState, MissionEvent};
pub use settings::{
    Course, HelmCommand, LinkConfig, ModePolicy, HEADING_REQUIRED, VERSION_REQUIRED,
};
