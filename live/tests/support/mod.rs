//! A minimal Foxglove WebSocket client for tests, over tokio-tungstenite: reads the server's JSON
//! operations and its binary message frames, subscribes, or stops reading. Every wait is bounded.
//!
//! The protocol is Foxglove's v1 WebSocket protocol. The published spec names it
//! `foxglove.websocket.v1`, the SDK's server `foxglove.sdk.v1`; the live view accepts either.
//! [`Client::connect`] offers both names, as Foxglove's own app does, and checks the server chose
//! the SDK's; [`Client::connect_offering`] offers what it is told.

#![allow(dead_code)]

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::time::Duration;

use futures::{SinkExt, StreamExt};
use serde_json::{json, Value};
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::http::HeaderValue;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream};

/// The v1 protocol's name in the published spec (foxglove/ws-protocol), which its clients offer.
pub const SUBPROTOCOL_LEGACY: &str = "foxglove.websocket.v1";
/// The same protocol as the SDK names it (and chooses).
pub const SUBPROTOCOL: &str = "foxglove.sdk.v1";

/// A channel the server advertised.
#[derive(Debug, Clone)]
pub struct Advertised {
    pub id: u64,
    pub topic: String,
    pub encoding: String,
    pub schema_name: String,
    pub schema: String,
    pub schema_encoding: String,
}

/// One binary message frame.
#[derive(Debug, Clone)]
pub struct Frame {
    pub subscription: u32,
    pub log_time_ns: u64,
    pub payload: Vec<u8>,
}

pub struct Client {
    ws: WebSocketStream<MaybeTlsStream<TcpStream>>,
    pub server_info: Option<Value>,
    /// By topic.
    pub channels: BTreeMap<String, Advertised>,
    /// Subscription id -> topic.
    pub subscriptions: BTreeMap<u32, String>,
    next_subscription: u32,
}

impl Client {
    /// Connects over the Foxglove subprotocol; the server must agree to it.
    pub async fn connect(address: SocketAddr) -> Client {
        let offer = format!("{SUBPROTOCOL_LEGACY}, {SUBPROTOCOL}");
        let (client, agreed) = Client::connect_offering(address, &offer)
            .await
            .expect("connect failed");
        assert_eq!(agreed.as_deref(), Some(SUBPROTOCOL));
        client
    }

    /// Connects offering `offer` (a `Sec-WebSocket-Protocol` value, comma-separated names);
    /// the client and the subprotocol the server agreed to, or why the handshake failed (an
    /// HTTP refusal with its status). Bounded by 10 s.
    pub async fn connect_offering(
        address: SocketAddr,
        offer: &str,
    ) -> Result<(Client, Option<String>), String> {
        let mut request = format!("ws://{address}").into_client_request().unwrap();
        request.headers_mut().insert(
            "Sec-WebSocket-Protocol",
            HeaderValue::from_str(offer).unwrap(),
        );
        let (ws, response) = tokio::time::timeout(
            Duration::from_secs(10),
            tokio_tungstenite::connect_async(request),
        )
        .await
        .map_err(|_| "connect timed out".to_string())?
        .map_err(|e| match e {
            tokio_tungstenite::tungstenite::Error::Http(r) => format!("HTTP {}", r.status()),
            e => e.to_string(),
        })?;
        let agreed = response
            .headers()
            .get("Sec-WebSocket-Protocol")
            .map(|v| v.to_str().unwrap().to_string());
        let client = Client {
            ws,
            server_info: None,
            channels: BTreeMap::new(),
            subscriptions: BTreeMap::new(),
            next_subscription: 1,
        };
        Ok((client, agreed))
    }

    /// Connects like [`Client::connect`] over a socket whose receive buffer is `rcvbuf` bytes, so
    /// a client that stops reading stalls the server's sending to it soon.
    pub async fn connect_small_window(address: SocketAddr, rcvbuf: u32) -> Client {
        let socket = tokio::net::TcpSocket::new_v4().unwrap();
        socket.set_recv_buffer_size(rcvbuf).unwrap();
        let stream = tokio::time::timeout(Duration::from_secs(10), socket.connect(address))
            .await
            .expect("connect timed out")
            .expect("connect failed");
        let mut request = format!("ws://{address}").into_client_request().unwrap();
        request.headers_mut().insert(
            "Sec-WebSocket-Protocol",
            HeaderValue::from_static("foxglove.websocket.v1, foxglove.sdk.v1"),
        );
        let (ws, _) = tokio::time::timeout(
            Duration::from_secs(10),
            tokio_tungstenite::client_async(request, MaybeTlsStream::Plain(stream)),
        )
        .await
        .expect("handshake timed out")
        .expect("handshake failed");
        Client {
            ws,
            server_info: None,
            channels: BTreeMap::new(),
            subscriptions: BTreeMap::new(),
            next_subscription: 1,
        }
    }

    /// Subscribes to every channel advertised so far.
    pub async fn subscribe_all(&mut self) {
        let topics: Vec<String> = self.channels.keys().cloned().collect();
        for t in topics {
            self.subscribe(&t).await;
        }
    }

    /// Next frame or operation within `within`; JSON operations are taken in (server info,
    /// advertisements) and returned as `Err(op)`.
    pub async fn next(&mut self, within: Duration) -> Option<Result<Frame, String>> {
        loop {
            let msg = tokio::time::timeout(within, self.ws.next()).await.ok()??;
            match msg.ok()? {
                Message::Binary(bytes) => {
                    assert_eq!(bytes[0], 0x01, "not a message-data frame");
                    return Some(Ok(Frame {
                        subscription: u32::from_le_bytes(bytes[1..5].try_into().unwrap()),
                        log_time_ns: u64::from_le_bytes(bytes[5..13].try_into().unwrap()),
                        payload: bytes[13..].to_vec(),
                    }));
                }
                Message::Text(text) => {
                    let v: Value = serde_json::from_str(&text).unwrap();
                    let op = v["op"].as_str().unwrap_or("").to_string();
                    match op.as_str() {
                        "serverInfo" => self.server_info = Some(v),
                        "advertise" => {
                            for c in v["channels"].as_array().unwrap() {
                                let a = Advertised {
                                    id: c["id"].as_u64().unwrap(),
                                    topic: c["topic"].as_str().unwrap().into(),
                                    encoding: c["encoding"].as_str().unwrap().into(),
                                    schema_name: c["schemaName"].as_str().unwrap().into(),
                                    schema: c["schema"].as_str().unwrap_or("").into(),
                                    schema_encoding: c["schemaEncoding"]
                                        .as_str()
                                        .unwrap_or("")
                                        .into(),
                                };
                                self.channels.insert(a.topic.clone(), a);
                            }
                        }
                        _ => {}
                    }
                    return Some(Err(op));
                }
                _ => {}
            }
        }
    }

    /// Reads until `topics` are all advertised, at most `within`.
    pub async fn wait_for_topics(&mut self, topics: &[&str], within: Duration) -> bool {
        let deadline = tokio::time::Instant::now() + within;
        while !topics.iter().all(|t| self.channels.contains_key(*t)) {
            let left = deadline.saturating_duration_since(tokio::time::Instant::now());
            if left.is_zero() || self.next(left).await.is_none() {
                return false;
            }
        }
        true
    }

    /// Subscribes to `topic` (advertised already); returns the subscription id.
    pub async fn subscribe(&mut self, topic: &str) -> u32 {
        let channel = self.channels[topic].id;
        let id = self.next_subscription;
        self.next_subscription += 1;
        let op = json!({"op": "subscribe", "subscriptions": [{"id": id, "channelId": channel}]});
        self.ws
            .send(Message::Text(op.to_string().into()))
            .await
            .unwrap();
        self.subscriptions.insert(id, topic.to_string());
        id
    }

    /// Frames on subscribed topics within `within`, at most `max`, by topic.
    pub async fn collect(&mut self, max: usize, within: Duration) -> Vec<(String, Frame)> {
        let deadline = tokio::time::Instant::now() + within;
        let mut out = Vec::new();
        while out.len() < max {
            let left = deadline.saturating_duration_since(tokio::time::Instant::now());
            if left.is_zero() {
                break;
            }
            match self.next(left).await {
                None => break,
                Some(Ok(frame)) => {
                    let topic = self.subscriptions[&frame.subscription].clone();
                    out.push((topic, frame));
                }
                Some(Err(_)) => {}
            }
        }
        out
    }
}
