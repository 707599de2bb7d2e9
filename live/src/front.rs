//! The live view's front door: the listener clients connect to, in front of the SDK's server, so
//! the view accepts both names of Foxglove's v1 WebSocket subprotocol.
//!
//! The published protocol (foxglove/ws-protocol, `docs/spec.md`) names it `foxglove.websocket.v1`,
//! and Lichtblick and every client built on `@foxglove/ws-protocol` offer only that name. The
//! official SDK (`foxglove` 0.30.3, the newest release) serves the same protocol as
//! `foxglove.sdk.v1` (inline schemas in `advertise`) and `foxglove.sdk.v1.1` (a schema table), and
//! answers any other offer with HTTP 400. Its choice is crate-private (`websocket/handshake.rs`:
//! an exact match on its two names), its builder has no setting for it, and its server accepts
//! only from a listener it binds itself; so the SDK cannot be configured or handed a connection,
//! and short of a fork the one way to keep it is to stand in front of it.
//!
//! The SDK listens on a loopback port of its own; this listener takes each connection, reads its
//! HTTP upgrade request (at most [`MAX_HEAD`] bytes within [`HANDSHAKE_TIMEOUT`]) and connects to
//! the SDK. A request that offers one of the SDK's names goes through unchanged (the SDK picks, as
//! it would alone). One that offers `foxglove.websocket.v1` and none of the SDK's is sent on
//! offering `foxglove.sdk.v1` instead, and the SDK's answer `foxglove.sdk.v1` goes back to the
//! client as `foxglove.websocket.v1`: the same protocol under the name the client asked for.
//! Anything else goes through unchanged too (the SDK refuses it). After the handshake the bytes
//! are copied both ways untouched, so channels, messages and a slow client's backlog are the
//! SDK's exactly; the copy adds one loopback hop and its socket buffers.
//!
//! Each relayed client holds three descriptors (its socket, ours to the SDK and the SDK's), so
//! the relays at once are bounded by the process's descriptor limit as well as by
//! [`MAX_CONNECTIONS`]: a flood of idle connections under `ulimit -n 128` is closed at the door
//! ([`FrontCounts::refused`]) before the SDK's listener runs out, and an accept that fails (no
//! descriptor left for it) is counted and retried, never the end of the listener.

use std::io;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use tokio::io::{AsyncRead, AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::task::JoinSet;

/// The name the published protocol and its clients use.
pub const SUBPROTOCOL_WS_PROTOCOL: &str = "foxglove.websocket.v1";
/// The SDK's names for the same protocol (inline schemas; a schema table).
pub const SUBPROTOCOLS_SDK: [&str; 2] = ["foxglove.sdk.v1", "foxglove.sdk.v1.1"];
/// The longest HTTP head (request or response) read during a handshake.
pub const MAX_HEAD: usize = 16 * 1024;
/// How long a client (and the SDK) may take to send its head, and the SDK to accept.
pub const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(10);
/// Connections being relayed at once; further ones are closed at once.
pub const MAX_CONNECTIONS: usize = 256;
/// Descriptors per relayed client: its socket, ours to the SDK, and the SDK's end of that.
const DESCRIPTORS_PER_RELAY: u64 = 3;
/// Descriptors kept for the rest of the process (logs, the frontseat, peers, the runtime).
const DESCRIPTORS_KEPT: u64 = 64;
/// Wait after a failed accept before the next (the failure is most likely no descriptor left).
const ACCEPT_RETRY: Duration = Duration::from_millis(100);
const HEADER: &str = "sec-websocket-protocol";

/// The front door's listener, bound but not yet relaying (so a taken port is known first).
pub(crate) struct FrontListener {
    listener: TcpListener,
    address: SocketAddr,
}

/// The running front door: its listener's task, which owns every relay.
pub(crate) struct Front {
    task: tokio::task::JoinHandle<()>,
}

/// What the front door turned away, since the start.
#[derive(Debug, Default)]
pub(crate) struct FrontCounts {
    /// Connections closed at once: the relays were at their bound ([`relay_bound`]).
    pub refused: AtomicU64,
    /// Accepts that failed (most likely no descriptor left), each retried after a pause.
    pub accept_failed: AtomicU64,
}

/// The relays at once for a process allowed `descriptors` open files (`None`: unknown):
/// what is left after [`DESCRIPTORS_KEPT`], three a relay, at most [`MAX_CONNECTIONS`] and at
/// least one.
pub fn relay_bound(descriptors: Option<u64>) -> usize {
    let Some(limit) = descriptors else {
        return MAX_CONNECTIONS;
    };
    let spare = limit.saturating_sub(DESCRIPTORS_KEPT) / DESCRIPTORS_PER_RELAY;
    (spare as usize).clamp(1, MAX_CONNECTIONS)
}

/// The process's soft limit on open files.
fn descriptor_limit() -> Option<u64> {
    nix::sys::resource::getrlimit(nix::sys::resource::Resource::RLIMIT_NOFILE)
        .ok()
        .map(|(soft, _)| soft)
}

impl Front {
    /// Listens on `bind` (port 0: any free one).
    pub(crate) async fn bind(bind: SocketAddr) -> io::Result<FrontListener> {
        let listener = TcpListener::bind(bind).await?;
        let address = listener.local_addr()?;
        Ok(FrontListener { listener, address })
    }

    /// Stops listening and drops every relayed connection.
    pub(crate) async fn stop(self) {
        self.task.abort();
        let _ = self.task.await;
    }
}

impl FrontListener {
    pub(crate) fn address(&self) -> SocketAddr {
        self.address
    }

    /// Relays each connection to the SDK's server at `backend`, on the current runtime,
    /// counting what it turns away in `counts`.
    pub(crate) fn start(self, backend: SocketAddr, counts: Arc<FrontCounts>) -> Front {
        let bound = relay_bound(descriptor_limit());
        Front {
            task: tokio::spawn(accept(self.listener, backend, bound, counts)),
        }
    }
}

async fn accept(
    listener: TcpListener,
    backend: SocketAddr,
    bound: usize,
    counts: Arc<FrontCounts>,
) {
    let mut relays = JoinSet::new();
    loop {
        tokio::select! {
            accepted = listener.accept() => match accepted {
                Ok((client, _)) if relays.len() < bound => {
                    relays.spawn(relay(client, backend));
                }
                Ok(_) => {
                    // the first of each hundred said: a flood must not flood the log too
                    if counts.refused.fetch_add(1, Ordering::Relaxed).is_multiple_of(100) {
                        tracing::warn!(bound, "live view: too many clients; one closed");
                    }
                }
                Err(e) => {
                    if counts.accept_failed.fetch_add(1, Ordering::Relaxed).is_multiple_of(100) {
                        tracing::warn!(error = %e, "live view: accept failed; retrying");
                    }
                    tokio::time::sleep(ACCEPT_RETRY).await;
                }
            },
            Some(_) = relays.join_next(), if !relays.is_empty() => {}
        }
    }
}

/// One client: the handshake with its subprotocol renamed where needed, then the bytes.
async fn relay(mut client: TcpStream, backend: SocketAddr) {
    let handshake = async {
        let (head, rest) = read_head(&mut client).await?;
        let (request, renamed) = match rename_request(&head) {
            Some(r) => (r, true),
            None => (head, false),
        };
        let mut sdk = TcpStream::connect(backend).await?;
        sdk.write_all(&request).await?;
        sdk.write_all(&rest).await?;
        let (head, rest) = read_head(&mut sdk).await?;
        let response = if renamed {
            rename_response(&head)
        } else {
            head
        };
        client.write_all(&response).await?;
        client.write_all(&rest).await?;
        io::Result::Ok(sdk)
    };
    let mut sdk = match tokio::time::timeout(HANDSHAKE_TIMEOUT, handshake).await {
        Ok(Ok(sdk)) => sdk,
        Ok(Err(e)) => {
            tracing::debug!(error = %e, "live view: handshake not relayed");
            return;
        }
        Err(_) => {
            tracing::debug!("live view: handshake timed out");
            return;
        }
    };
    let _ = client.set_nodelay(true);
    let _ = sdk.set_nodelay(true);
    let _ = tokio::io::copy_bidirectional(&mut client, &mut sdk).await;
}

/// Reads an HTTP head (through its blank line) and whatever came after it in the same reads.
async fn read_head<S: AsyncRead + Unpin>(stream: &mut S) -> io::Result<(Vec<u8>, Vec<u8>)> {
    let mut buffer = Vec::with_capacity(1024);
    let mut chunk = [0u8; 2048];
    while buffer.len() < MAX_HEAD {
        let n = stream.read(&mut chunk).await?;
        if n == 0 {
            return Err(io::Error::new(
                io::ErrorKind::UnexpectedEof,
                "closed during the handshake",
            ));
        }
        buffer.extend_from_slice(&chunk[..n]);
        if let Some(end) = head_len(&buffer) {
            let rest = buffer.split_off(end);
            return Ok((buffer, rest));
        }
    }
    Err(io::Error::new(
        io::ErrorKind::InvalidData,
        format!("an HTTP head longer than {MAX_HEAD} bytes"),
    ))
}

/// The length of the head at the start of `bytes`, through its `\r\n\r\n`, once it is all there.
pub fn head_len(bytes: &[u8]) -> Option<usize> {
    bytes
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .map(|i| i + 4)
}

/// The subprotocols a head's `Sec-WebSocket-Protocol` headers list, in order.
pub fn offered(head: &[u8]) -> Vec<String> {
    header_lines(head)
        .filter_map(|line| header_value(line, HEADER))
        .flat_map(|value| value.split(',').map(|s| s.trim().to_string()))
        .filter(|s| !s.is_empty())
        .collect()
}

/// The request to send the SDK when `head` offers `foxglove.websocket.v1` and none of the SDK's
/// names: every `Sec-WebSocket-Protocol` header replaced by one offering `foxglove.sdk.v1`. None:
/// send `head` as it is.
pub fn rename_request(head: &[u8]) -> Option<Vec<u8>> {
    let offers = offered(head);
    if offers
        .iter()
        .any(|o| SUBPROTOCOLS_SDK.contains(&o.as_str()))
        || !offers.iter().any(|o| o == SUBPROTOCOL_WS_PROTOCOL)
    {
        return None;
    }
    let mut out = Vec::with_capacity(head.len());
    let mut replaced = false;
    for line in head_lines(head) {
        if header_value(line, HEADER).is_some() {
            if !replaced {
                out.extend_from_slice(b"Sec-WebSocket-Protocol: ");
                out.extend_from_slice(SUBPROTOCOLS_SDK[0].as_bytes());
                out.extend_from_slice(b"\r\n");
                replaced = true;
            }
        } else {
            out.extend_from_slice(line);
            out.extend_from_slice(b"\r\n");
        }
    }
    out.extend_from_slice(b"\r\n");
    Some(out)
}

/// The SDK's answer to a renamed request as the client expects it: its `Sec-WebSocket-Protocol:
/// foxglove.sdk.v1` is `foxglove.websocket.v1`; anything else (a refusal) is left as it is.
pub fn rename_response(head: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(head.len() + 8);
    for line in head_lines(head) {
        match header_value(line, HEADER) {
            Some(v) if v.trim() == SUBPROTOCOLS_SDK[0] => {
                out.extend_from_slice(b"Sec-WebSocket-Protocol: ");
                out.extend_from_slice(SUBPROTOCOL_WS_PROTOCOL.as_bytes());
            }
            _ => out.extend_from_slice(line),
        }
        out.extend_from_slice(b"\r\n");
    }
    out.extend_from_slice(b"\r\n");
    out
}

/// The head's lines without their `\r\n`, the start line first, the blank last line left out.
fn head_lines(head: &[u8]) -> impl Iterator<Item = &[u8]> {
    let body = head.strip_suffix(b"\r\n\r\n").unwrap_or(head);
    body.split(|&b| b == b'\n')
        .map(|line| line.strip_suffix(b"\r").unwrap_or(line))
}

/// The header lines (every line but the start line).
fn header_lines(head: &[u8]) -> impl Iterator<Item = &[u8]> {
    head_lines(head).skip(1)
}

/// The value of `line` when it is a header named `name` (any case).
fn header_value<'a>(line: &'a [u8], name: &str) -> Option<&'a str> {
    let text = std::str::from_utf8(line).ok()?;
    let (key, value) = text.split_once(':')?;
    key.trim().eq_ignore_ascii_case(name).then_some(value)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_relays_are_bounded_by_what_the_descriptor_limit_leaves() {
        assert_eq!(relay_bound(None), MAX_CONNECTIONS);
        // ulimit -n 128: 64 kept, three a relay
        assert_eq!(relay_bound(Some(128)), 21);
        assert_eq!(relay_bound(Some(1_048_576)), MAX_CONNECTIONS);
        // a limit under what is kept still serves one client
        assert_eq!(relay_bound(Some(16)), 1);
    }

    fn request(protocols: &[&str]) -> Vec<u8> {
        let mut head =
            "GET / HTTP/1.1\r\nHost: 127.0.0.1:8765\r\nUpgrade: websocket\r\n".to_string();
        for p in protocols {
            head.push_str(&format!("sec-websocket-protocol: {p}\r\n"));
        }
        head.push_str("Sec-WebSocket-Version: 13\r\n\r\n");
        head.into_bytes()
    }

    #[test]
    fn the_published_name_alone_is_renamed_and_nothing_else_is() {
        let renamed = rename_request(&request(&["foxglove.websocket.v1"])).unwrap();
        assert_eq!(offered(&renamed), vec!["foxglove.sdk.v1"]);
        assert_eq!(head_len(&renamed), Some(renamed.len()));
        let text = String::from_utf8(renamed).unwrap();
        assert!(text.starts_with("GET / HTTP/1.1\r\nHost: 127.0.0.1:8765\r\n"));
        assert!(text.ends_with("Sec-WebSocket-Version: 13\r\n\r\n"));
        // Two headers, one list: still one offer of the SDK's name.
        let two = rename_request(&request(&["x.y", "foxglove.websocket.v1"])).unwrap();
        assert_eq!(offered(&two), vec!["foxglove.sdk.v1"]);
        // An offer the SDK takes as it is goes through untouched; so does one nobody takes.
        for kept in [
            &["foxglove.websocket.v1, foxglove.sdk.v1"][..],
            &["foxglove.sdk.v1.1"],
            &["foxglove.websocket.v2"],
            &[],
        ] {
            assert_eq!(rename_request(&request(kept)), None, "{kept:?}");
        }
    }

    #[test]
    fn the_answer_takes_the_clients_name_and_a_refusal_is_kept() {
        let ok = b"HTTP/1.1 101 Switching Protocols\r\nConnection: Upgrade\r\nsec-websocket-protocol: foxglove.sdk.v1\r\n\r\n";
        let out = rename_response(ok);
        assert_eq!(offered(&out), vec!["foxglove.websocket.v1"]);
        assert!(out.starts_with(b"HTTP/1.1 101 Switching Protocols\r\nConnection: Upgrade\r\n"));
        let refused = b"HTTP/1.1 400 Bad Request\r\ncontent-length: 4\r\n\r\n";
        assert_eq!(rename_response(refused), refused.to_vec());
    }

    #[test]
    fn a_head_ends_at_its_blank_line() {
        assert_eq!(head_len(b"GET / HTTP/1.1\r\n\r\nabc"), Some(18));
        assert_eq!(head_len(b"GET / HTTP/1.1\r\nHost: x\r\n"), None);
    }
}
