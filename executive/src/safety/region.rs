//! The operating region: a lat/lon polygon, unwrapped across the 180th meridian.

use geo::{Area, BoundingRect, Contains, LineString, Point, Polygon, Validation};

use super::SafetyConfigError;

/// The operating region as a polygon in (longitude, latitude), longitudes unwrapped so that a
/// region across the 180th meridian is one polygon.
#[derive(Debug, Clone, PartialEq)]
pub struct OperatingRegion {
    polygon: Polygon<f64>,
}

impl OperatingRegion {
    /// From [lat_deg, lon_deg] vertices (see [`SafetyConfig::region`](super::SafetyConfig::region)).
    pub fn new(vertices: &[[f64; 2]]) -> Result<Self, SafetyConfigError> {
        if vertices.len() < 3 {
            return Err(SafetyConfigError::RegionTooFew {
                count: vertices.len(),
            });
        }
        let mut coords: Vec<(f64, f64)> = Vec::with_capacity(vertices.len() + 1);
        for (index, &[lat_deg, lon_deg]) in vertices.iter().enumerate() {
            let vertex_error = |reason| SafetyConfigError::RegionVertex {
                index,
                lat_deg,
                lon_deg,
                reason,
            };
            if !(lat_deg.is_finite() && (-90.0..=90.0).contains(&lat_deg)) {
                return Err(vertex_error("latitude outside [-90, 90]"));
            }
            if !(lon_deg.is_finite() && (-180.0..=180.0).contains(&lon_deg)) {
                return Err(vertex_error("longitude outside [-180, 180]"));
            }
            // Each edge takes the short way round: continue from the previous vertex.
            let lon = match coords.last() {
                Some(&(previous, _)) => previous + wrap_180(lon_deg - previous),
                None => lon_deg,
            };
            coords.push((lon, lat_deg));
        }
        let (first_lon, _) = coords[0];
        let (last_lon, _) = coords[coords.len() - 1];
        let closing = last_lon + wrap_180(first_lon - last_lon);
        let turns = ((closing - first_lon) / 360.0).round() as i64;
        if turns != 0 {
            return Err(SafetyConfigError::RegionAroundPole { turns });
        }
        let polygon = Polygon::new(LineString::from(coords), vec![]);
        polygon
            .check_validation()
            .map_err(|e| SafetyConfigError::RegionInvalid {
                reason: e.to_string(),
            })?;
        // Collinear vertices pass the validation above yet enclose nothing: every fix would
        // be outside. Against the extent squared, so the test does not depend on the size.
        let rect = polygon.bounding_rect();
        let extent = rect.map_or(0.0, |r| r.width().max(r.height()));
        if polygon.unsigned_area() <= 1e-9 * extent * extent {
            return Err(SafetyConfigError::RegionInvalid {
                reason: "it encloses no area (its vertices lie on one line)".to_string(),
            });
        }
        Ok(Self { polygon })
    }

    /// Whether the point is strictly inside (a point on the boundary is outside).
    pub fn contains(&self, lat_deg: f64, lon_deg: f64) -> bool {
        // The polygon's longitudes may run past +-180; try the point's equivalents.
        [lon_deg, lon_deg + 360.0, lon_deg - 360.0]
            .iter()
            .any(|&lon| self.polygon.contains(&Point::new(lon, lat_deg)))
    }
}

/// `degrees` wrapped to [-180, 180).
fn wrap_180(degrees: f64) -> f64 {
    (degrees + 180.0).rem_euclid(360.0) - 180.0
}
