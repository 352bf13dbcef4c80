//! Latitude/longitude and metres east/north of an origin on the WGS-84 ellipsoid, exact over
//! kilometres: the azimuthal equidistant projection about the origin (as GeographicLib's
//! `AzimuthalEquidistant`), computed with `geographiclib-rs`'s geodesics. A point's distance and
//! bearing from the origin are the geodesic's, so a track of a few kilometres keeps its lengths
//! to the millimetre, where the spherical tangent plane of [`crate::Georef`] is off by about
//! 0.3%.

use geographiclib_rs::{DirectGeodesic, Geodesic, InverseGeodesic};

/// A local frame: metres east (`x`) and north (`y`) of an origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalFrame {
    /// Origin latitude, degrees.
    pub lat0: f64,
    /// Origin longitude, degrees.
    pub lon0: f64,
}

impl LocalFrame {
    /// The frame about (`lat0`, `lon0`), degrees; `None` off the globe.
    pub fn new(lat0: f64, lon0: f64) -> Option<LocalFrame> {
        ((-90.0..=90.0).contains(&lat0) && (-180.0..=180.0).contains(&lon0))
            .then_some(LocalFrame { lat0, lon0 })
    }

    /// Latitude and longitude (degrees) of the point `x` m east and `y` m north of the origin.
    pub fn to_lat_lon(&self, x: f64, y: f64) -> (f64, f64) {
        let s = x.hypot(y);
        if s < 1e-9 {
            return (self.lat0, self.lon0);
        }
        let azi = x.atan2(y).to_degrees();
        let (lat, lon): (f64, f64) = Geodesic::wgs84().direct(self.lat0, self.lon0, azi, s);
        (lat, wrap(lon))
    }

    /// Metres east and north of the origin of (`lat`, `lon`), degrees.
    pub fn to_local(&self, lat: f64, lon: f64) -> (f64, f64) {
        let (s, azi, _, _): (f64, f64, f64, f64) =
            Geodesic::wgs84().inverse(self.lat0, self.lon0, lat, lon);
        let a = azi.to_radians();
        (s * a.sin(), s * a.cos())
    }
}

fn wrap(lon: f64) -> f64 {
    let l = (lon + 180.0).rem_euclid(360.0) - 180.0;
    if l == -180.0 && lon > 0.0 {
        180.0
    } else {
        l
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_point_goes_there_and_back_to_the_millimetre() {
        let f = LocalFrame::new(47.397742, 8.545594).unwrap();
        for (x, y) in [(0.0, 0.0), (100.0, 0.0), (0.0, -2500.0), (-3210.5, 1777.25)] {
            let (lat, lon) = f.to_lat_lon(x, y);
            let (x2, y2) = f.to_local(lat, lon);
            assert!(
                (x - x2).abs() < 1e-3 && (y - y2).abs() < 1e-3,
                "{x},{y} -> {x2},{y2}"
            );
        }
    }

    #[test]
    fn distances_from_the_origin_are_the_ellipsoids() {
        // One minute of latitude at 45 degrees is 1852.2 m on WGS-84 (a sphere says 1853.2).
        let f = LocalFrame::new(44.991667, 0.0).unwrap();
        let (_, y) = f.to_local(45.008333, 0.0);
        assert!((y - 1852.25).abs() < 0.5, "{y}");
        assert!(LocalFrame::new(91.0, 0.0).is_none());
    }
}
