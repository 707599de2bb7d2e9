//! Fleet link configuration (serde) and the pre-shared key, read from a file or an environment variable.

use std::fmt;
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4};
use std::path::{Path, PathBuf};

use message_text::Num;
use serde::{Deserialize, Serialize};

/// Shortest key accepted, in bytes (the SHA-256 block strength; e.g. `openssl rand -hex 32`).
pub const MIN_KEY_LEN: usize = 32;

/// One endpoint of an authenticated UDP link: the fleet link between vehicles, or the shore
/// station's target-set feed (a second instance with its own key and port).
///
/// ```toml
/// bind = "0.0.0.0:7400"
/// peers = ["10.0.0.2:7400", "10.0.0.3:7400"]   # or: multicast = { group = "239.255.70.1:7400" }
/// rate_hz = 2.0
/// key_env = "CIRCUM_FLEET_KEY"                  # or: key_file = "/etc/circum/fleet.key"
/// max_age_s = 5.0
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FleetConfig {
    /// Local address the socket binds to.
    pub bind: SocketAddr,
    /// Unicast destinations. Empty (and no `multicast`) makes a receive-only endpoint.
    #[serde(default)]
    pub peers: Vec<SocketAddr>,
    /// Multicast group instead of `peers`.
    #[serde(default)]
    pub multicast: Option<MulticastConfig>,
    /// How often this endpoint sends (the caller's timer uses it; the link itself does not).
    pub rate_hz: f64,
    /// File holding the key as text (surrounding whitespace trimmed).
    #[serde(default)]
    pub key_file: Option<PathBuf>,
    /// Name of the environment variable holding the key as text.
    #[serde(default)]
    pub key_env: Option<String>,
    /// Datagrams older than this (receiver's clock minus sender's timestamp), or this far in the
    /// future, are dropped.
    pub max_age_s: f64,
    /// How far the sender's and the receiver's UTC clocks may differ (s). Set, a datagram is
    /// late past `max_age_s + clock_skew_s` and from the future past `clock_skew_s`; unset,
    /// `max_age_s` bounds both.
    #[serde(default)]
    pub clock_skew_s: Option<f64>,
}

/// IPv4 multicast: send to `group`, join it on `interface`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MulticastConfig {
    /// Group address and port, e.g. "239.255.70.1:7400".
    pub group: SocketAddrV4,
    /// Local interface address to join on and send from; 0.0.0.0 lets the system choose.
    #[serde(default = "unspecified_v4")]
    pub interface: Ipv4Addr,
    /// IP time-to-live of sent datagrams (1 = the local network only).
    #[serde(default = "default_ttl")]
    pub ttl: u32,
    /// Deliver our own datagrams to sockets on this host (several vehicles on one lab machine);
    /// our own come back and are dropped as `from_self`.
    #[serde(default = "default_true")]
    pub loopback: bool,
}

fn unspecified_v4() -> Ipv4Addr {
    Ipv4Addr::UNSPECIFIED
}
fn default_ttl() -> u32 {
    1
}
fn default_true() -> bool {
    true
}

/// A configuration the link refuses; each names the key at fault.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum FleetConfigError {
    #[error("`peers` and `multicast` are both set; choose one")]
    PeersAndMulticast,
    #[error("`multicast.group` = {0} is not an IPv4 multicast address (224.0.0.0/4)")]
    NotMulticast(Ipv4Addr),
    #[error("`rate_hz` = {} must be finite and > 0", Num(*.0))]
    Rate(f64),
    #[error("`max_age_s` = {} must be finite and > 0", Num(*.0))]
    MaxAge(f64),
    #[error("`clock_skew_s` = {} must be finite and >= 0", Num(*.0))]
    ClockSkew(f64),
    #[error("`key_file` and `key_env` are both set; choose one")]
    BothKeySources,
    #[error("neither `key_file` nor `key_env` is set; the key never goes in the config itself")]
    NoKeySource,
}

/// Why the key could not be had.
#[derive(Debug, thiserror::Error)]
pub enum KeyError {
    #[error("key_file {path}: {source}")]
    File {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("key_file {path} is a directory, not a file holding the key")]
    NotAFile { path: PathBuf },
    #[error("key_file {path} has mode {mode:04o}: group or others may read or write it (chmod 600 {path})")]
    Exposed { path: PathBuf, mode: u32 },
    #[error("key_env: environment variable {name} is not set (or not UTF-8)")]
    EnvUnset { name: String },
    #[error("{origin}: key is {len} bytes, at least {min} needed")]
    TooShort {
        origin: String,
        len: usize,
        min: usize,
    },
    #[error(transparent)]
    Config(#[from] FleetConfigError),
}

impl FleetConfig {
    /// Checks everything that does not need the file system or the environment.
    pub fn validate(&self) -> Result<(), FleetConfigError> {
        if !self.peers.is_empty() && self.multicast.is_some() {
            return Err(FleetConfigError::PeersAndMulticast);
        }
        if let Some(m) = &self.multicast {
            if !m.group.ip().is_multicast() {
                return Err(FleetConfigError::NotMulticast(*m.group.ip()));
            }
        }
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0) {
            return Err(FleetConfigError::Rate(self.rate_hz));
        }
        if !(self.max_age_s.is_finite() && self.max_age_s > 0.0) {
            return Err(FleetConfigError::MaxAge(self.max_age_s));
        }
        if let Some(skew) = self.clock_skew_s.filter(|s| !(s.is_finite() && *s >= 0.0)) {
            return Err(FleetConfigError::ClockSkew(skew));
        }
        self.key_source().map(|_| ())
    }

    /// Where the key comes from (exactly one of `key_file`, `key_env`).
    pub fn key_source(&self) -> Result<KeySource<'_>, FleetConfigError> {
        match (&self.key_file, &self.key_env) {
            (Some(_), Some(_)) => Err(FleetConfigError::BothKeySources),
            (None, None) => Err(FleetConfigError::NoKeySource),
            (Some(path), None) => Ok(KeySource::File(path)),
            (None, Some(name)) => Ok(KeySource::Env(name)),
        }
    }

    /// Reads the key from the process environment or the file system.
    pub fn load_key(&self) -> Result<FleetKey, KeyError> {
        self.load_key_with(|name| std::env::var(name).ok())
    }

    /// Reads the key, looking environment variables up with `env` (tests pass a map).
    pub fn load_key_with(
        &self,
        env: impl Fn(&str) -> Option<String>,
    ) -> Result<FleetKey, KeyError> {
        match self.key_source()? {
            KeySource::File(path) => {
                check_key_file(path)?;
                let text = std::fs::read_to_string(path).map_err(|source| KeyError::File {
                    path: path.to_path_buf(),
                    source,
                })?;
                FleetKey::from_text(&text, &format!("key_file {}", path.display()))
            }
            KeySource::Env(name) => {
                let text = env(name).ok_or_else(|| KeyError::EnvUnset {
                    name: name.to_string(),
                })?;
                FleetKey::from_text(&text, &format!("key_env {name}"))
            }
        }
    }

    /// Where each datagram is sent: the peers, or the multicast group.
    pub fn destinations(&self) -> Vec<SocketAddr> {
        match &self.multicast {
            Some(m) => vec![SocketAddr::V4(m.group)],
            None => self.peers.clone(),
        }
    }

    /// Seconds between sends.
    pub fn period_s(&self) -> f64 {
        1.0 / self.rate_hz
    }
}

/// A key file is a file, and its owner's alone (mode 0600 or stricter): what `circum preflight`
/// calls GO is what the link accepts, and a key others may read is no secret.
fn check_key_file(path: &Path) -> Result<(), KeyError> {
    let meta = std::fs::metadata(path).map_err(|source| KeyError::File {
        path: path.to_path_buf(),
        source,
    })?;
    if meta.is_dir() {
        return Err(KeyError::NotAFile {
            path: path.to_path_buf(),
        });
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        let mode = meta.permissions().mode() & 0o7777;
        if mode & 0o077 != 0 {
            return Err(KeyError::Exposed {
                path: path.to_path_buf(),
                mode,
            });
        }
    }
    Ok(())
}

/// Where the key is read from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum KeySource<'a> {
    File(&'a Path),
    Env(&'a str),
}

/// The pre-shared HMAC key. Its `Debug` never shows the bytes.
#[derive(Clone, PartialEq)]
pub struct FleetKey(Vec<u8>);

impl FleetKey {
    /// A key of at least [`MIN_KEY_LEN`] bytes.
    pub fn new(bytes: impl Into<Vec<u8>>) -> Result<Self, KeyError> {
        Self::checked(bytes.into(), "key")
    }

    /// The key as the UTF-8 bytes of `text` with surrounding whitespace trimmed (so a trailing
    /// newline in the file or variable does not count).
    pub fn from_text(text: &str, origin: &str) -> Result<Self, KeyError> {
        Self::checked(text.trim().as_bytes().to_vec(), origin)
    }

    fn checked(bytes: Vec<u8>, origin: &str) -> Result<Self, KeyError> {
        if bytes.len() < MIN_KEY_LEN {
            return Err(KeyError::TooShort {
                origin: origin.to_string(),
                len: bytes.len(),
                min: MIN_KEY_LEN,
            });
        }
        Ok(Self(bytes))
    }

    pub(crate) fn bytes(&self) -> &[u8] {
        &self.0
    }

    /// The key's length in bytes (what `circum preflight` reports; the bytes stay private).
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// Never true for a key made by [`FleetKey::new`] or [`FleetKey::from_text`].
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

impl fmt::Debug for FleetKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "FleetKey({} bytes)", self.0.len())
    }
}
