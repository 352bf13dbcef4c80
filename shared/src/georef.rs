//! Georeference: map-frame metres to WGS-84 latitude/longitude and back.

use crate::geometry::Point;
use serde::{Deserialize, Serialize};

/// Mean Earth radius, metres (IUGG).
pub const EARTH_RADIUS: f64 = 6_371_008.8;

/// A map between the map frame and latitude/longitude (degrees).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Georef {
    /// `lat = a . (x, y, 1)`, `lon = b . (x, y, 1)`, fitted to a world file's control points.
    Affine {
        /// Coefficients of latitude.
        lat: [f64; 3],
        /// Coefficients of longitude.
        lon: [f64; 3],
        /// Largest distance between a control point and the fit, metres.
        residual_m: f64,
    },
    /// Equirectangular tangent plane: map point `(x0, y0)` is at `(lat0, lon0)`.
    Tangent {
        /// Latitude of the anchor, degrees.
        lat0: f64,
        /// Longitude of the anchor, degrees.
        lon0: f64,
        /// Map-frame x of the anchor, metres.
        #[serde(default)]
        x0: f64,
        /// Map-frame y of the anchor, metres.
        #[serde(default)]
        y0: f64,
    },
}

impl Georef {
    /// A tangent plane anchored at map point `at`, which is at (`lat0`, `lon0`).
    pub fn tangent(lat0: f64, lon0: f64, at: Point) -> Georef {
        Georef::Tangent {
            lat0,
            lon0,
            x0: at.x,
            y0: at.y,
        }
    }

    /// Latitude and longitude (degrees) of a map-frame point.
    pub fn to_latlon(&self, p: Point) -> (f64, f64) {
        match self {
            Georef::Affine { lat, lon, .. } => (
                lat[0] * p.x + lat[1] * p.y + lat[2],
                lon[0] * p.x + lon[1] * p.y + lon[2],
            ),
            Georef::Tangent { lat0, lon0, x0, y0 } => {
                let lat = lat0 + ((p.y - y0) / EARTH_RADIUS).to_degrees();
                let lon =
                    lon0 + ((p.x - x0) / (EARTH_RADIUS * lat0.to_radians().cos())).to_degrees();
                (lat, lon)
            }
        }
    }

    /// Map-frame point of a latitude/longitude (degrees).
    pub fn to_map(&self, lat_deg: f64, lon_deg: f64) -> Point {
        match self {
            Georef::Affine { lat, lon, .. } => {
                let det = lat[0] * lon[1] - lat[1] * lon[0];
                let a = lat_deg - lat[2];
                let b = lon_deg - lon[2];
                Point::new(
                    (a * lon[1] - b * lat[1]) / det,
                    (lat[0] * b - lon[0] * a) / det,
                )
            }
            Georef::Tangent { lat0, lon0, x0, y0 } => Point::new(
                x0 + (lon_deg - lon0).to_radians() * EARTH_RADIUS * lat0.to_radians().cos(),
                y0 + (lat_deg - lat0).to_radians() * EARTH_RADIUS,
            ),
        }
    }
}

/// Great-circle distance, metres.
pub fn haversine(lat1: f64, lon1: f64, lat2: f64, lon2: f64) -> f64 {
    let (p1, p2) = (lat1.to_radians(), lat2.to_radians());
    let dp = p2 - p1;
    let dl = (lon2 - lon1).to_radians();
    let h = (dp / 2.0).sin().powi(2) + p1.cos() * p2.cos() * (dl / 2.0).sin().powi(2);
    2.0 * EARTH_RADIUS * h.sqrt().asin()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tangent_round_trip_is_within_a_centimetre() {
        let g = Georef::tangent(38.98, -76.94, Point::new(100.0, 50.0));
        for p in [
            Point::new(100.0, 50.0),
            Point::new(1234.5, 6789.0),
            Point::new(-300.0, 2.0),
        ] {
            let (la, lo) = g.to_latlon(p);
            assert!(g.to_map(la, lo).dist(p) < 0.01);
        }
        assert_eq!(g.to_latlon(Point::new(100.0, 50.0)), (38.98, -76.94));
    }

    #[test]
    fn a_kilometre_north_is_a_kilometre_on_the_sphere() {
        let g = Georef::tangent(45.0, 7.0, Point::new(0.0, 0.0));
        let (la, lo) = g.to_latlon(Point::new(0.0, 1000.0));
        assert!((haversine(45.0, 7.0, la, lo) - 1000.0).abs() < 0.01);
    }
}
