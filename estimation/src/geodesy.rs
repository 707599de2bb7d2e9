//! WGS84 geodetic <-> ECEF <-> local ENU (east, north, up) about an origin, and how the origin is chosen.

use message_text::Num;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// WGS84 semi-major axis (m).
pub const WGS84_A: f64 = 6_378_137.0;
/// WGS84 flattening.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;
/// WGS84 semi-minor axis (m).
pub const WGS84_B: f64 = WGS84_A * (1.0 - WGS84_F);
/// WGS84 first eccentricity squared.
pub const WGS84_E2: f64 = WGS84_F * (2.0 - WGS84_F);

/// A geodetic position on WGS84: latitude and longitude in degrees, height above the ellipsoid in metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Geodetic {
    pub lat_deg: f64,
    pub lon_deg: f64,
    #[serde(default)]
    pub alt_m: f64,
}

/// Earth-centred, earth-fixed Cartesian coordinates (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ecef {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// Local east, north, up coordinates (m) about a [`LocalFrame`]'s origin.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Enu {
    pub e: f64,
    pub n: f64,
    #[serde(default)]
    pub u: f64,
}

/// Why a geodetic position cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeodesyError {
    #[error("latitude {} deg is not a finite value in [-90, 90]", Num(*.lat_deg))]
    BadLatitude { lat_deg: f64 },
    #[error("longitude {} deg is not a finite value", Num(*.lon_deg))]
    BadLongitude { lon_deg: f64 },
    #[error("altitude {} m is not a finite value", Num(*.alt_m))]
    BadAltitude { alt_m: f64 },
}

impl Geodetic {
    pub fn new(lat_deg: f64, lon_deg: f64, alt_m: f64) -> Self {
        Self {
            lat_deg,
            lon_deg,
            alt_m,
        }
    }

    /// Checks the position is finite and its latitude within [-90, 90].
    pub fn validate(&self) -> Result<(), GeodesyError> {
        if !self.lat_deg.is_finite() || self.lat_deg.abs() > 90.0 {
            return Err(GeodesyError::BadLatitude {
                lat_deg: self.lat_deg,
            });
        }
        if !self.lon_deg.is_finite() {
            return Err(GeodesyError::BadLongitude {
                lon_deg: self.lon_deg,
            });
        }
        if !self.alt_m.is_finite() {
            return Err(GeodesyError::BadAltitude { alt_m: self.alt_m });
        }
        Ok(())
    }
}

impl Ecef {
    pub fn to_vector(self) -> Vector3<f64> {
        Vector3::new(self.x, self.y, self.z)
    }

    pub fn from_vector(v: &Vector3<f64>) -> Self {
        Self {
            x: v.x,
            y: v.y,
            z: v.z,
        }
    }
}

impl Enu {
    pub fn new(e: f64, n: f64, u: f64) -> Self {
        Self { e, n, u }
    }
}

/// Geodetic -> ECEF (exact).
pub fn geodetic_to_ecef(p: &Geodetic) -> Ecef {
    let (sin_lat, cos_lat) = p.lat_deg.to_radians().sin_cos();
    let (sin_lon, cos_lon) = p.lon_deg.to_radians().sin_cos();
    // prime vertical radius of curvature
    let n = WGS84_A / (1.0 - WGS84_E2 * sin_lat * sin_lat).sqrt();
    Ecef {
        x: (n + p.alt_m) * cos_lat * cos_lon,
        y: (n + p.alt_m) * cos_lat * sin_lon,
        z: (n * (1.0 - WGS84_E2) + p.alt_m) * sin_lat,
    }
}

/// ECEF -> geodetic, by Heikkinen's closed form (Zhu 1993) followed by one Newton step on the
/// latitude, which takes it to round-off (sub-micrometre) for any point above a few km below the surface.
/// Longitude is in (-180, 180].
pub fn ecef_to_geodetic(p: &Ecef) -> Geodetic {
    let a = WGS84_A;
    let b = WGS84_B;
    let e2 = WGS84_E2;
    let ep2 = (a * a - b * b) / (b * b);
    let (x, y, z) = (p.x, p.y, p.z);
    let r2 = x * x + y * y;
    let r = r2.sqrt();
    let lon = y.atan2(x);

    let big_f = 54.0 * b * b * z * z;
    let g = r2 + (1.0 - e2) * z * z - e2 * (a * a - b * b);
    let c = e2 * e2 * big_f * r2 / (g * g * g);
    let s = (1.0 + c + (c * c + 2.0 * c).sqrt()).cbrt();
    let k = s + 1.0 + 1.0 / s;
    let big_p = big_f / (3.0 * k * k * g * g);
    let q = (1.0 + 2.0 * e2 * e2 * big_p).sqrt();
    let r0_sq = 0.5 * a * a * (1.0 + 1.0 / q)
        - big_p * (1.0 - e2) * z * z / (q * (1.0 + q))
        - 0.5 * big_p * r2;
    let r0 = -(big_p * e2 * r) / (1.0 + q) + r0_sq.max(0.0).sqrt();
    let dr = r - e2 * r0;
    let v = (dr * dr + (1.0 - e2) * z * z).sqrt();
    let z0 = b * b * z / (a * v);
    let mut lat = (z + ep2 * z0).atan2(r);

    // One Newton step on f(lat) = r sin(lat) - z cos(lat) - e2 N sin(lat) cos(lat) = 0 polishes the
    // closed form, whose cancellations cost a few digits.
    let (sin_lat, cos_lat) = lat.sin_cos();
    let n = a / (1.0 - e2 * sin_lat * sin_lat).sqrt();
    let f = r * sin_lat - z * cos_lat - e2 * n * sin_lat * cos_lat;
    let df = r * cos_lat + z * sin_lat - e2 * n * (cos_lat * cos_lat - sin_lat * sin_lat);
    if df.abs() > f64::EPSILON {
        lat -= f / df;
    }

    let (sin_lat, cos_lat) = lat.sin_cos();
    let n = a / (1.0 - e2 * sin_lat * sin_lat).sqrt();
    // height from whichever of cos/sin is better conditioned
    let alt = if cos_lat.abs() > 0.5 {
        r / cos_lat - n
    } else {
        z / sin_lat - n * (1.0 - e2)
    };
    Geodetic {
        lat_deg: lat.to_degrees(),
        lon_deg: lon.to_degrees(),
        alt_m: alt,
    }
}

/// The ECEF -> ENU rotation at a geodetic latitude and longitude (rows: east, north, up).
fn ecef_to_enu_rotation(lat_deg: f64, lon_deg: f64) -> Matrix3<f64> {
    let (sl, cl) = lat_deg.to_radians().sin_cos();
    let (so, co) = lon_deg.to_radians().sin_cos();
    Matrix3::new(-so, co, 0.0, -sl * co, -sl * so, cl, cl * co, cl * so, sl)
}

/// A local tangent-plane frame (ENU) about a geodetic origin.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Geodetic", into = "Geodetic")]
pub struct LocalFrame {
    origin: Geodetic,
    origin_ecef: Vector3<f64>,
    ecef_to_enu: Matrix3<f64>,
}

impl TryFrom<Geodetic> for LocalFrame {
    type Error = GeodesyError;
    fn try_from(origin: Geodetic) -> Result<Self, GeodesyError> {
        Self::new(origin)
    }
}

impl From<LocalFrame> for Geodetic {
    fn from(frame: LocalFrame) -> Geodetic {
        frame.origin
    }
}

impl LocalFrame {
    /// A frame about `origin`; refuses a non-finite origin or a latitude beyond +-90 deg.
    pub fn new(origin: Geodetic) -> Result<Self, GeodesyError> {
        origin.validate()?;
        Ok(Self {
            origin,
            origin_ecef: geodetic_to_ecef(&origin).to_vector(),
            ecef_to_enu: ecef_to_enu_rotation(origin.lat_deg, origin.lon_deg),
        })
    }

    /// A frame about the first good fix (the field convenience): same as [`LocalFrame::new`].
    pub fn from_first_fix(fix: &Geodetic) -> Result<Self, GeodesyError> {
        Self::new(*fix)
    }

    pub fn origin(&self) -> Geodetic {
        self.origin
    }

    pub fn ecef_to_enu(&self, p: &Ecef) -> Enu {
        let d = self.ecef_to_enu * (p.to_vector() - self.origin_ecef);
        Enu {
            e: d.x,
            n: d.y,
            u: d.z,
        }
    }

    pub fn enu_to_ecef(&self, p: &Enu) -> Ecef {
        let v = self.origin_ecef + self.ecef_to_enu.transpose() * Vector3::new(p.e, p.n, p.u);
        Ecef::from_vector(&v)
    }

    pub fn to_enu(&self, p: &Geodetic) -> Enu {
        self.ecef_to_enu(&geodetic_to_ecef(p))
    }

    pub fn to_geodetic(&self, p: &Enu) -> Geodetic {
        ecef_to_geodetic(&self.enu_to_ecef(p))
    }
}

/// Where the local frame's origin comes from (mission config).
///
/// TOML: `origin = { kind = "fixed", lat_deg = 34.1, lon_deg = -118.1, alt_m = 0.0 }` or
/// `origin = { kind = "first_fix" }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum OriginPolicy {
    Fixed {
        lat_deg: f64,
        lon_deg: f64,
        #[serde(default)]
        alt_m: f64,
    },
    FirstFix,
}

/// Holds the frame once known: at once for a fixed origin, at the first good fix otherwise.
#[derive(Debug, Clone, PartialEq)]
pub struct OriginSelector {
    policy: OriginPolicy,
    frame: Option<LocalFrame>,
}

impl OriginSelector {
    /// Builds the fixed frame now (so a bad configured origin is refused at load time).
    pub fn new(policy: OriginPolicy) -> Result<Self, GeodesyError> {
        let frame = match &policy {
            OriginPolicy::Fixed {
                lat_deg,
                lon_deg,
                alt_m,
            } => Some(LocalFrame::new(Geodetic::new(*lat_deg, *lon_deg, *alt_m))?),
            OriginPolicy::FirstFix => None,
        };
        Ok(Self { policy, frame })
    }

    pub fn policy(&self) -> &OriginPolicy {
        &self.policy
    }

    pub fn frame(&self) -> Option<&LocalFrame> {
        self.frame.as_ref()
    }

    /// Offers a fix. Returns `Ok(Some(frame))` exactly once: when this fix became the origin (the
    /// caller logs it). A bad fix is refused and leaves the selector waiting.
    pub fn offer_fix(&mut self, fix: &Geodetic) -> Result<Option<&LocalFrame>, GeodesyError> {
        if self.frame.is_some() {
            return Ok(None);
        }
        self.frame = Some(LocalFrame::from_first_fix(fix)?);
        Ok(self.frame.as_ref())
    }
}
