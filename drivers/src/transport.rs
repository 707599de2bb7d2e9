//! Serial and TCP transports behind one interface: a config, and `connect` giving a framed stream.

use std::time::Duration;

use message_text::Num;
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

impl TransportConfig {
    /// Seconds `bytes` take on the wire once written: 10 bits a byte at the baud rate on a
    /// serial line (8N1: start, 8 data, stop), nothing on TCP (the OS takes them at once).
    pub fn wire_seconds(&self, bytes: usize) -> f64 {
        match self {
            TransportConfig::Serial { baud, .. } => bytes as f64 * 10.0 / f64::from((*baud).max(1)),
            TransportConfig::Tcp { .. } => 0.0,
        }
    }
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
    #[error("connecting to {target} took longer than {} s", Num(*.timeout_s))]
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

/// A transport the link would retry forever; each names the value at fault.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TransportConfigError {
    #[error("transport.address = {:?} is not host:port (e.g. \"127.0.0.1:5000\")", message_text::elide(.0))]
    NotHostPort(String),
    #[error("transport.address = {:?}: port {:?} is not in 1..=65535", message_text::elide(.address), message_text::elide(.port))]
    BadPort { address: String, port: String },
    #[error("transport.path = {:?} is not a serial device (\"/dev/...\" or \"COMn\")", message_text::elide(.0))]
    NotSerialPath(String),
    #[error("transport.baud = {0} is not a serial rate (300..=4000000)")]
    BadBaud(u32),
}

impl TransportConfig {
    /// Checks the address's or the path's shape (not that it answers: that is `connect`'s).
    pub fn validate(&self) -> Result<(), TransportConfigError> {
        match self {
            TransportConfig::Tcp { address } => {
                let Some((host, port)) = address.rsplit_once(':') else {
                    return Err(TransportConfigError::NotHostPort(address.clone()));
                };
                let host = host.trim_start_matches('[').trim_end_matches(']');
                let host_ok = !host.is_empty()
                    && (host.parse::<std::net::IpAddr>().is_ok()
                        || host.split('.').all(|label| {
                            !label.is_empty()
                                && label.len() <= 63
                                && label.chars().all(|c| c.is_ascii_alphanumeric() || c == '-')
                        }));
                if !host_ok {
                    return Err(TransportConfigError::NotHostPort(address.clone()));
                }
                match port.parse::<u16>() {
                    Ok(p) if p > 0 => Ok(()),
                    _ => Err(TransportConfigError::BadPort {
                        address: address.clone(),
                        port: port.to_string(),
                    }),
                }
            }
            TransportConfig::Serial { path, baud } => {
                let com = path
                    .strip_prefix("COM")
                    .is_some_and(|n| !n.is_empty() && n.chars().all(|c| c.is_ascii_digit()));
                let unix = path.starts_with('/') && path.len() > 1 && !path.ends_with('/');
                if !(com || unix) || path.chars().any(char::is_control) {
                    return Err(TransportConfigError::NotSerialPath(path.clone()));
                }
                if !(300..=4_000_000).contains(baud) {
                    return Err(TransportConfigError::BadBaud(*baud));
                }
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod validate_tests {
    use super::*;

    fn tcp(a: &str) -> TransportConfig {
        TransportConfig::Tcp { address: a.into() }
    }

    #[test]
    fn a_line_takes_ten_bits_a_byte_on_a_serial_wire_and_nothing_on_tcp() {
        let serial = TransportConfig::Serial {
            path: "/dev/ttyUSB0".into(),
            baud: 19200,
        };
        // A 40-byte $OMP line at 19200 baud: 400 bits, 20.8 ms.
        assert!((serial.wire_seconds(40) - 400.0 / 19200.0).abs() < 1e-12);
        assert_eq!(tcp("127.0.0.1:5000").wire_seconds(40), 0.0);
    }

    #[test]
    fn addresses_are_checked_for_shape() {
        for ok in [
            "127.0.0.1:5000",
            "localhost:1",
            "iver-2.lab:5000",
            "[::1]:5000",
        ] {
            assert_eq!(tcp(ok).validate(), Ok(()), "{ok}");
        }
        for bad in [
            "not-an-address",
            ":5000",
            "host:",
            "host:0",
            "host:70000",
            "a b:1",
        ] {
            assert!(tcp(bad).validate().is_err(), "{bad}");
        }
        let serial = |p: &str, baud| TransportConfig::Serial {
            path: p.into(),
            baud,
        };
        assert_eq!(serial("/dev/ttyUSB0", 19200).validate(), Ok(()));
        assert_eq!(serial("COM3", 19200).validate(), Ok(()));
        assert!(serial("ttyUSB0", 19200).validate().is_err());
        assert!(serial("/dev/ttyUSB0", 0).validate().is_err());
    }
}
