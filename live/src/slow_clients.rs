//! Slow clients, counted from the SDK's own word for them. The foxglove SDK (0.30) gives each
//! client a bounded backlog; when it is full it drops that client's oldest messages and says so
//! only as a `tracing` event, "outbox for client ADDR full" (target [`SDK_OUTBOX_TARGET`], level
//! info), throttled to one every 30 s for the whole process. It counts no drops and tells no
//! listener. [`slow_client_layer`] is a `tracing` layer that counts those events.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use tracing::field::{Field, Visit};
use tracing::{Event, Level, Subscriber};
use tracing_subscriber::filter::{Filtered, Targets};
use tracing_subscriber::layer::{Context, Layer};
use tracing_subscriber::registry::LookupSpan;

/// The module of the SDK (0.30.3) that drops a slow client's oldest messages and says so.
pub const SDK_OUTBOX_TARGET: &str = "foxglove::websocket::connected_client::send_lossy";

/// The SDK's warnings are process-wide (one throttle for all its servers), so is the count.
static EPISODES: AtomicU64 = AtomicU64::new(0);
static INSTALLED: AtomicBool = AtomicBool::new(false);

/// Slow-client episodes seen in this process: each is one "outbox ... full" event of the SDK,
/// which it throttles to one per 30 s over all clients and servers, so a client that stays slow
/// for a minute counts about twice, and drops in between are not counted at all. None when no
/// [`slow_client_layer`] was installed (then nothing is known, which is not zero).
pub fn slow_client_episodes() -> Option<u64> {
    INSTALLED
        .load(Ordering::Relaxed)
        .then(|| EPISODES.load(Ordering::Relaxed))
}

/// Counts the SDK's "outbox for client ... full" events into [`slow_client_episodes`].
#[derive(Debug, Clone, Copy, Default)]
pub struct SlowClientEpisodes;

/// The counting layer with its own filter (only [`SDK_OUTBOX_TARGET`] at info), so it sees the
/// SDK's events whatever the log output's filter says. Install it beside the output layer,
/// each layer with its own filter (a global filter such as `RUST_LOG=warn` would hide them).
pub fn slow_client_layer<S>() -> Filtered<SlowClientEpisodes, Targets, S>
where
    S: Subscriber + for<'a> LookupSpan<'a>,
{
    SlowClientEpisodes.with_filter(Targets::new().with_target(SDK_OUTBOX_TARGET, Level::INFO))
}

impl<S: Subscriber> Layer<S> for SlowClientEpisodes {
    fn on_layer(&mut self, _subscriber: &mut S) {
        INSTALLED.store(true, Ordering::Relaxed);
    }

    fn on_event(&self, event: &Event<'_>, _ctx: Context<'_, S>) {
        if !event.metadata().target().starts_with(SDK_OUTBOX_TARGET) {
            return;
        }
        let mut message = MessageText(String::new());
        event.record(&mut message);
        if is_outbox_full(&message.0) {
            EPISODES.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// The SDK's words for a full client backlog (and nothing else from that module).
fn is_outbox_full(message: &str) -> bool {
    message.starts_with("outbox for client ") && message.ends_with(" full")
}

struct MessageText(String);

impl Visit for MessageText {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            self.0 = format!("{value:?}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tracing_subscriber::layer::SubscriberExt;

    #[test]
    fn only_the_sdk_s_outbox_full_events_count() {
        // A thread-local subscriber: events of other tests' threads are not seen here (deltas,
        // since the count is process-wide).
        let subscriber = tracing_subscriber::registry().with(slow_client_layer());
        tracing::subscriber::with_default(subscriber, || {
            let before = slow_client_episodes().expect("installed");
            let addr = "127.0.0.1:50123";
            tracing::info!(target: SDK_OUTBOX_TARGET, "outbox for client {addr} full");
            tracing::info!(target: SDK_OUTBOX_TARGET, "outbox for client {addr} full");
            // Other words, another module, a lower level: not counted.
            tracing::info!(target: SDK_OUTBOX_TARGET, "something else");
            tracing::info!(target: "foxglove::websocket::server", "outbox for client {addr} full");
            tracing::debug!(target: SDK_OUTBOX_TARGET, "outbox for client {addr} full");
            assert_eq!(slow_client_episodes(), Some(before + 2));
        });
    }
}
