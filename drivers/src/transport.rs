//! Serial and TCP transports behind one interface: a config, and `connect` giving a framed stream.

use std::time::Duration;

use tokio::io::{AsyncRead, AsyncWrite};
use tokio_serial::SerialPortBuilderExt;
use tokio_util::codec::Framed;

use crate::codec::{SentenceCodec, DEFAULT_MAX_LINE};

/// Default serial rate of the Iver2 (57600 was seen on an Iver3: it is a setting).
pub const DEFAULT_BAUD: u32 = 19200;

/// Where the frontseat is. TOML: `kind = "serial"`, `path = "/dev/ttyUSB0"`, `baud = 19200`;
/// or `kind = "tcp"`, `address = "127.0.0.1:5000"`.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TransportConfig {
    /// A serial port, 8N1, no flow control.
    Serial {
        path: String,
        #[serde(default = "default_baud")]
        baud: u32,
    },
    /// A TCP client (lab use, serial-to-ethernet bridges, the simulator).
    Tcp { address: String },
}

fn default_baud() -> u32 {
    DEFAULT_BAUD
}

impl std::fmt::Display for TransportConfig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TransportConfig::Serial { path, baud } => write!(f, "serial {path} at {baud} baud 8N1"),
            TransportConfig::Tcp { address } => write!(f, "tcp {address}"),
        }
    }
}

/// Why a connection could not be made.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    #[error("cannot open {target}: {source}")]
    Open {
        target: String,
        #[source]
        source: std::io::Error,
    },
    #[error("connecting to {target} took longer than {timeout_s} s")]
    Timeout { target: String, timeout_s: f64 },
}

/// Any byte stream a transport gives.
pub trait ByteStream: AsyncRead + AsyncWrite + Send + Unpin {}
impl<T: AsyncRead + AsyncWrite + Send + Unpin> ByteStream for T {}

/// A connected transport, framed into sentences.
pub type FramedTransport = Framed<Box<dyn ByteStream>, SentenceCodec>;

/// Frames any byte stream with a [`SentenceCodec`] of the given line limit.
pub fn framed<S: ByteStream + 'static>(stream: S, max_line: usize) -> FramedTransport {
    Framed::new(Box::new(stream), SentenceCodec::with_max_line(max_line))
}

impl TransportConfig {
    /// Opens the port or connects, within `timeout`.
    pub async fn connect_stream(
        &self,
        timeout: Duration,
    ) -> Result<Box<dyn ByteStream>, TransportError> {
        let target = self.to_string();
        let open = async {
            match self {
                TransportConfig::Tcp { address } => {
                    let s = tokio::net::TcpStream::connect(address.as_str()).await?;
                    s.set_nodelay(true)?;
                    Ok::<Box<dyn ByteStream>, std::io::Error>(Box::new(s))
                }
                TransportConfig::Serial { path, baud } => {
                    let port = tokio_serial::new(path.as_str(), *baud)
                        .data_bits(tokio_serial::DataBits::Eight)
                        .parity(tokio_serial::Parity::None)
                        .stop_bits(tokio_serial::StopBits::One)
                        .flow_control(tokio_serial::FlowControl::None)
                        .open_native_async()
                        .map_err(std::io::Error::from)?;
                    Ok::<Box<dyn ByteStream>, std::io::Error>(Box::new(port))
                }
            }
        };
        match tokio::time::timeout(timeout, open).await {
            Ok(Ok(stream)) => Ok(stream),
            Ok(Err(source)) => Err(TransportError::Open { target, source }),
            Err(_) => Err(TransportError::Timeout {
                target,
                timeout_s: timeout.as_secs_f64(),
            }),
        }
    }

    /// Connects and frames with the default line limit.
    pub async fn connect(&self, timeout: Duration) -> Result<FramedTransport, TransportError> {
        self.connect_with_max_line(timeout, DEFAULT_MAX_LINE).await
    }

    pub async fn connect_with_max_line(
        &self,
        timeout: Duration,
        max_line: usize,
    ) -> Result<FramedTransport, TransportError> {
        Ok(Framed::new(
            self.connect_stream(timeout).await?,
            SentenceCodec::with_max_line(max_line),
        ))
    }
}
