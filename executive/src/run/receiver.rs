//! The acoustic receiver's task: connects its transport (TCP or serial, as the frontseat's),
//! frames and parses `$CRDET` lines with [`ReceiverCodec`], and forwards every line (good or
//! not) to the shell; reconnects with a doubling wait when the link drops.

use std::time::Duration;

use drivers::receiver::{CircumFormat, ReceivedLine, ReceiverCodec};
use drivers::transport::TransportConfig;
use futures::StreamExt;
use tokio::sync::mpsc;
use tokio::task::JoinHandle;
use tokio_util::codec::FramedRead;

/// First and longest wait before reconnecting (wall seconds).
const RECONNECT_S: (f64, f64) = (0.2, 5.0);
const CONNECT_TIMEOUT: Duration = Duration::from_secs(2);

/// Starts the task; its lines come out of the returned channel.
pub(super) fn spawn(transport: TransportConfig) -> (mpsc::Receiver<ReceivedLine>, JoinHandle<()>) {
    let (tx, rx) = mpsc::channel(256);
    (rx, tokio::spawn(run(transport, tx)))
}

async fn run(transport: TransportConfig, tx: mpsc::Sender<ReceivedLine>) {
    let mut wait = RECONNECT_S.0;
    loop {
        match transport.connect_stream(CONNECT_TIMEOUT).await {
            Ok(stream) => {
                wait = RECONNECT_S.0;
                let mut lines = FramedRead::new(stream, ReceiverCodec::new(CircumFormat));
                while let Some(item) = lines.next().await {
                    let Ok(line) = item else { break };
                    if tx.send(line).await.is_err() {
                        return;
                    }
                }
                tracing::warn!(%transport, "receiver link closed; reconnecting");
            }
            Err(e) => tracing::debug!(error = %e, "receiver not connected"),
        }
        if tx.is_closed() {
            return;
        }
        tokio::time::sleep(Duration::from_secs_f64(wait)).await;
        wait = (wait * 2.0).min(RECONNECT_S.1);
    }
}
