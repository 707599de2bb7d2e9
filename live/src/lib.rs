//! The live view: what an operator watches while a mission runs, in Foxglove over its WebSocket
//! protocol. The same records the MCAP log gets, with the same schemas and the same bytes, each
//! topic under a rate limit (the link ashore is thin), plus what only the live view draws: the
//! fleet's scene, one status row per vehicle and a map fix per vehicle.
//!
//! - [`config`]: `[executive.live]` / the station's `[live]` table.
//! - [`limit`]: per-topic token buckets (pure).
//! - [`view`]: the fleet as last seen, kept up from the records (pure).
//! - [`scene`], [`status`]: `/scene` and `/auvN/status` from the view (pure).
//! - [`server`]: the Foxglove server and the task that feeds it; [`LiveTx`] never blocks.
//! - [`front`]: the listener in front of the SDK's server that accepts both names of the
//!   subprotocol (`foxglove.websocket.v1`, `foxglove.sdk.v1`).
//! - [`slow_clients`]: a `tracing` layer counting the SDK's slow-client warnings.

pub mod config;
pub mod front;
pub mod limit;
pub mod scene;
pub mod server;
pub mod slow_clients;
pub mod status;
pub mod view;

pub use config::{LiveConfig, LiveConfigError};
pub use server::{
    vehicle_topic, LiveCounts, LiveError, LiveOptions, LiveServer, LiveTx, MissionNow, LIVE_LINK,
};
pub use slow_clients::{slow_client_episodes, slow_client_layer};
