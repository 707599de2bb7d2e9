//! Serial, TCP and in-memory transports behind one interface: a config, and `connect` giving a
//! framed stream; and [`memory`], the in-process stream listeners and datagram bus the lab's
//! virtual-time runs join their parts with. Without the `io` feature only the config is here.

#[cfg(feature = "io")]
use std::time::Duration;

use message_text::Num;
#[cfg(feature = "io")]
use tokio::io::{AsyncRead, AsyncWrite};
#[cfg(feature = "io")]
use tokio_serial::SerialPortBuilderExt;
#[cfg(feature = "io")]
use tokio_util::codec::Framed;

#[cfg(feature = "io")]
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
    /// An in-process listener of this name ([`memory::MemoryListener`]): the lab's virtual-time
    /// runs, where the simulator runs in the same process.
    Memory { name: String },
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
            TransportConfig::Tcp { .. } | TransportConfig::Memory { .. } => 0.0,
        }
    }
}

impl std::fmt::Display for TransportConfig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TransportConfig::Serial { path, baud } => write!(f, "serial {path} at {baud} baud 8N1"),
            TransportConfig::Tcp { address } => write!(f, "tcp {address}"),
            TransportConfig::Memory { name } => write!(f, "in-memory {name}"),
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
#[cfg(feature = "io")]
pub trait ByteStream: AsyncRead + AsyncWrite + Send + Unpin {}
#[cfg(feature = "io")]
impl<T: AsyncRead + AsyncWrite + Send + Unpin> ByteStream for T {}

/// A connected transport, framed into sentences.
#[cfg(feature = "io")]
pub type FramedTransport = Framed<Box<dyn ByteStream>, SentenceCodec>;

/// Frames any byte stream with a [`SentenceCodec`] of the given line limit.
#[cfg(feature = "io")]
pub fn framed<S: ByteStream + 'static>(stream: S, max_line: usize) -> FramedTransport {
    Framed::new(Box::new(stream), SentenceCodec::with_max_line(max_line))
}

#[cfg(feature = "io")]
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
                TransportConfig::Memory { name } => {
                    Ok::<Box<dyn ByteStream>, std::io::Error>(Box::new(memory::connect(name)?))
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
    #[error("transport.name is empty: an in-memory transport names its listener")]
    NoName,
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
            TransportConfig::Memory { name } if name.is_empty() => {
                Err(TransportConfigError::NoName)
            }
            TransportConfig::Memory { .. } => Ok(()),
        }
    }
}

/// In-process transports: a paused tokio clock moves on only while every task idles, and bytes
/// on a socket arrive from outside the runtime, so a run on virtual time could jump past them.
/// These wake the reading task inside the runtime instead: byte streams are
/// [`tokio::io::duplex`] pairs handed out by a named [`MemoryListener`] (one registry per
/// process, like the OS's ports), datagrams go through a [`DatagramBus`] (one per run).
#[cfg(feature = "io")]
pub mod memory {
    use std::collections::HashMap;
    use std::io;
    use std::net::{IpAddr, Ipv4Addr, SocketAddr};
    use std::sync::atomic::{AtomicU64, Ordering};
    use std::sync::{Arc, LazyLock, Mutex, MutexGuard, PoisonError};

    use tokio::io::DuplexStream;
    use tokio::sync::mpsc;

    /// Bytes a stream buffers each way before a writer waits (a TCP socket's order of size).
    pub const STREAM_BUFFER: usize = 64 * 1024;

    /// Datagrams a port holds unread before newer ones are dropped, as a full UDP receive
    /// buffer drops them.
    pub const PORT_QUEUE: usize = 1024;

    type Listeners = HashMap<String, mpsc::UnboundedSender<DuplexStream>>;

    static LISTENERS: LazyLock<Mutex<Listeners>> = LazyLock::new(Mutex::default);
    static NEXT_PREFIX: AtomicU64 = AtomicU64::new(1);

    /// A lock that a panicking holder left is still a consistent map (each change is one call).
    fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
        m.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// `base-N`, a prefix no other call in this process returns: listeners named under it
    /// cannot meet another run's.
    pub fn unique_prefix(base: &str) -> String {
        format!("{base}-{}", NEXT_PREFIX.fetch_add(1, Ordering::Relaxed))
    }

    /// An in-process listener: [`TransportConfig::Memory`](super::TransportConfig::Memory)
    /// with its name connects to it. Its name is free again once it is dropped.
    #[derive(Debug)]
    pub struct MemoryListener {
        name: String,
        incoming: mpsc::UnboundedReceiver<DuplexStream>,
    }

    impl MemoryListener {
        /// Listens as `name`; `AddrInUse` if another listener has it.
        pub fn bind(name: &str) -> io::Result<MemoryListener> {
            let mut listeners = lock(&LISTENERS);
            if listeners.contains_key(name) {
                return Err(io::Error::new(
                    io::ErrorKind::AddrInUse,
                    format!("an in-memory listener named {name:?} already exists"),
                ));
            }
            let (tx, incoming) = mpsc::unbounded_channel();
            listeners.insert(name.to_string(), tx);
            Ok(MemoryListener {
                name: name.to_string(),
                incoming,
            })
        }

        pub fn name(&self) -> &str {
            &self.name
        }

        /// The next connection (its server end); cancel-safe.
        pub async fn accept(&mut self) -> io::Result<DuplexStream> {
            self.incoming.recv().await.ok_or_else(|| {
                io::Error::new(io::ErrorKind::BrokenPipe, "in-memory listener closed")
            })
        }
    }

    impl Drop for MemoryListener {
        fn drop(&mut self) {
            lock(&LISTENERS).remove(&self.name);
        }
    }

    /// Connects to the listener `name`: its end of a fresh duplex pair; `ConnectionRefused`
    /// when no listener has that name.
    pub fn connect(name: &str) -> io::Result<DuplexStream> {
        let refused = || {
            io::Error::new(
                io::ErrorKind::ConnectionRefused,
                format!("no in-memory listener named {name:?} in this process"),
            )
        };
        let listeners = lock(&LISTENERS);
        let listener = listeners.get(name).ok_or_else(refused)?;
        let (client, server) = tokio::io::duplex(STREAM_BUFFER);
        listener.send(server).map_err(|_| refused())?;
        Ok(client)
    }

    /// A datagram and the address it came from.
    pub type Datagram = (Vec<u8>, SocketAddr);

    /// An in-process datagram network: ports bound to socket addresses, each datagram delivered
    /// whole to the port bound to its destination (or to the port on `0.0.0.0` with its port
    /// number), or lost, as UDP on loopback. Clones share the network.
    #[derive(Debug, Clone, Default)]
    pub struct DatagramBus {
        ports: Arc<Mutex<HashMap<SocketAddr, mpsc::Sender<Datagram>>>>,
    }

    /// First port a bind to port 0 is given (the usual ephemeral range).
    const FIRST_EPHEMERAL: u16 = 49_152;

    impl DatagramBus {
        pub fn new() -> DatagramBus {
            DatagramBus::default()
        }

        /// A port at `address` (port 0: the first free ephemeral port); `AddrInUse` when taken.
        pub fn bind(&self, address: SocketAddr) -> io::Result<DatagramPort> {
            let mut ports = lock(&self.ports);
            let mut address = address;
            if address.port() == 0 {
                let free = (FIRST_EPHEMERAL..=u16::MAX)
                    .find(|p| !ports.contains_key(&SocketAddr::new(address.ip(), *p)));
                let port = free.ok_or_else(|| {
                    io::Error::new(io::ErrorKind::AddrInUse, "no free in-memory port")
                })?;
                address.set_port(port);
            }
            if ports.contains_key(&address) {
                return Err(io::Error::new(
                    io::ErrorKind::AddrInUse,
                    format!("in-memory datagram port {address} is taken"),
                ));
            }
            let (tx, inbox) = mpsc::channel(PORT_QUEUE);
            ports.insert(address, tx);
            Ok(DatagramPort {
                bus: self.clone(),
                address,
                inbox,
            })
        }

        /// Hands `bytes` to the port at `to`; false when none is bound there or its queue is
        /// full (the datagram is lost).
        fn deliver(&self, bytes: &[u8], from: SocketAddr, to: SocketAddr) -> bool {
            let ports = lock(&self.ports);
            let any = SocketAddr::new(IpAddr::V4(Ipv4Addr::UNSPECIFIED), to.port());
            let Some(port) = ports.get(&to).or_else(|| ports.get(&any)) else {
                return false;
            };
            port.try_send((bytes.to_vec(), from)).is_ok()
        }
    }

    /// A bound port of a [`DatagramBus`]: receives what is sent to its address.
    #[derive(Debug)]
    pub struct DatagramPort {
        bus: DatagramBus,
        address: SocketAddr,
        inbox: mpsc::Receiver<Datagram>,
    }

    impl DatagramPort {
        pub fn local_addr(&self) -> SocketAddr {
            self.address
        }

        /// A sender whose datagrams come from this port's address.
        pub fn sender(&self) -> DatagramSender {
            DatagramSender {
                bus: self.bus.clone(),
                from: self.address,
            }
        }

        /// The next datagram; cancel-safe. Never ends while the port is bound.
        pub async fn recv_from(&mut self) -> io::Result<Datagram> {
            self.inbox
                .recv()
                .await
                .ok_or_else(|| io::Error::new(io::ErrorKind::BrokenPipe, "datagram bus closed"))
        }
    }

    impl Drop for DatagramPort {
        fn drop(&mut self) {
            lock(&self.bus.ports).remove(&self.address);
        }
    }

    /// Sends from one port's address.
    #[derive(Debug, Clone)]
    pub struct DatagramSender {
        bus: DatagramBus,
        from: SocketAddr,
    }

    impl DatagramSender {
        /// Sends `bytes` to `to`; false when it was lost (nobody there, or a full queue).
        pub fn send_to(&self, bytes: &[u8], to: SocketAddr) -> bool {
            self.bus.deliver(bytes, self.from, to)
        }

        pub fn local_addr(&self) -> SocketAddr {
            self.from
        }
    }

    #[cfg(test)]
    mod tests {
        use super::*;
        use tokio::io::{AsyncReadExt, AsyncWriteExt};

        #[tokio::test]
        async fn a_listener_hands_out_duplex_pairs_and_frees_its_name_when_dropped() {
            let name = unique_prefix("test");
            let mut listener = MemoryListener::bind(&name).unwrap();
            let taken = MemoryListener::bind(&name).unwrap_err();
            assert_eq!(taken.kind(), io::ErrorKind::AddrInUse);
            let mut client = connect(&name).unwrap();
            let mut server = listener.accept().await.unwrap();
            client.write_all(b"$OSD\r\n").await.unwrap();
            let mut got = [0u8; 6];
            server.read_exact(&mut got).await.unwrap();
            assert_eq!(&got, b"$OSD\r\n");
            drop(listener);
            let refused = connect(&name).unwrap_err();
            assert_eq!(refused.kind(), io::ErrorKind::ConnectionRefused);
            assert!(refused.to_string().contains(&name), "{refused}");
            MemoryListener::bind(&name).expect("the name is free again");
        }

        #[tokio::test]
        async fn datagrams_reach_the_bound_port_whole_and_are_lost_elsewhere() {
            let bus = DatagramBus::new();
            let a: SocketAddr = "127.0.0.1:7400".parse().unwrap();
            let b: SocketAddr = "127.0.0.1:7401".parse().unwrap();
            let pa = bus.bind(a).unwrap();
            let mut pb = bus.bind(b).unwrap();
            assert_eq!(bus.bind(a).unwrap_err().kind(), io::ErrorKind::AddrInUse);
            assert!(pa.sender().send_to(b"report", b));
            assert_eq!(pb.recv_from().await.unwrap(), (b"report".to_vec(), a));
            let nobody: SocketAddr = "127.0.0.1:7402".parse().unwrap();
            assert!(!pa.sender().send_to(b"lost", nobody));
            // A port on 0.0.0.0 takes what is sent to its port number on any address.
            let mut any = bus.bind("0.0.0.0:7402".parse().unwrap()).unwrap();
            assert!(pa.sender().send_to(b"any", nobody));
            assert_eq!(any.recv_from().await.unwrap().0, b"any".to_vec());
            let ephemeral = bus.bind("127.0.0.1:0".parse().unwrap()).unwrap();
            assert_eq!(ephemeral.local_addr().port(), FIRST_EPHEMERAL);
            drop(pb);
            assert!(
                !pa.sender().send_to(b"gone", b),
                "a dropped port frees its address"
            );
        }

        #[tokio::test]
        async fn a_full_port_loses_the_newest_datagrams() {
            let bus = DatagramBus::new();
            let mut port = bus.bind("127.0.0.1:7400".parse().unwrap()).unwrap();
            let tx = port.sender();
            let to = port.local_addr();
            let sent = (0..PORT_QUEUE + 5)
                .filter(|i| tx.send_to(&i.to_le_bytes(), to))
                .count();
            assert_eq!(sent, PORT_QUEUE);
            let (first, _) = port.recv_from().await.unwrap();
            assert_eq!(first, 0usize.to_le_bytes().to_vec());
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
        let memory = |n: &str| TransportConfig::Memory { name: n.into() };
        assert_eq!(memory("uvc-sim-1/auv0").validate(), Ok(()));
        assert_eq!(memory("").validate(), Err(TransportConfigError::NoName));
    }
}
