//! Reading a "VC World File" and fitting its pixel-to-latitude/longitude control points with an
//! affine map (least squares, the largest residual kept). The map itself is
//! [`agcvg_shared::Georef`].

use agcvg_shared::{haversine, Georef, Point};

/// What a world file says.
#[derive(Clone, Debug, PartialEq)]
pub struct WorldFile {
    /// Metres per pixel (X resolution).
    pub resolution: f64,
    /// Control points: (column, row from the top, latitude, longitude), pixel corners.
    pub control_points: Vec<(f64, f64, f64, f64)>,
}

/// Parses a "VC World File" (see shared/data/bcd-satellite/NOTICE.md).
pub fn parse_world_file(text: &str) -> Result<WorldFile, String> {
    let mut resolution = None;
    let mut control_points = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if let Some(v) = line.strip_prefix("X Resolution:") {
            resolution = Some(
                v.trim()
                    .parse::<f64>()
                    .map_err(|e| format!("line {}: X Resolution: {e}", n + 1))?,
            );
        } else if let Some(rest) = line.strip_prefix("PixelXY:") {
            let parse = |s: &str| -> Result<Vec<f64>, String> {
                s.split(',')
                    .map(|p| {
                        p.trim()
                            .trim_end_matches(';')
                            .parse::<f64>()
                            .map_err(|e| format!("line {}: control point: {e}", n + 1))
                    })
                    .collect()
            };
            let (px, ll) = rest
                .split_once("LatLonAlt:")
                .ok_or_else(|| format!("line {}: control point without LatLonAlt", n + 1))?;
            let px = parse(px.trim().trim_end_matches(';'))?;
            let ll = parse(ll)?;
            if px.len() != 2 || ll.len() < 2 {
                return Err(format!(
                    "line {}: control point needs x, y and lat, lon",
                    n + 1
                ));
            }
            control_points.push((px[0], px[1], ll[0], ll[1]));
        }
    }
    let resolution = resolution.ok_or("no `X Resolution:` line")?;
    if !(resolution.is_finite() && resolution > 0.0) {
        return Err(format!("X Resolution must be positive, got {resolution}"));
    }
    Ok(WorldFile {
        resolution,
        control_points,
    })
}

/// Fits an affine map to a world file's control points for a raster `height` pixels tall.
/// `None` when there are fewer than 3 non-collinear control points.
pub fn fit_world_file(wf: &WorldFile, height: usize) -> Option<Georef> {
    let pts: Vec<(f64, f64, f64, f64)> = wf
        .control_points
        .iter()
        .map(|&(c, r, la, lo)| {
            (
                c * wf.resolution,
                (height as f64 - r) * wf.resolution,
                la,
                lo,
            )
        })
        .collect();
    let lat = fit_plane(pts.iter().map(|p| (p.0, p.1, p.2)))?;
    let lon = fit_plane(pts.iter().map(|p| (p.0, p.1, p.3)))?;
    let mut g = Georef::Affine {
        lat,
        lon,
        residual_m: 0.0,
    };
    let residual = pts
        .iter()
        .map(|p| {
            let (la, lo) = g.to_latlon(Point::new(p.0, p.1));
            haversine(la, lo, p.2, p.3)
        })
        .fold(0.0, f64::max);
    if let Georef::Affine { residual_m, .. } = &mut g {
        *residual_m = residual;
    }
    Some(g)
}

/// Least-squares `z = a x + b y + c` through the points.
fn fit_plane(points: impl Iterator<Item = (f64, f64, f64)>) -> Option<[f64; 3]> {
    // Normal equations, centred for conditioning.
    let pts: Vec<_> = points.collect();
    if pts.len() < 3 {
        return None;
    }
    let n = pts.len() as f64;
    let (mx, my, mz) = pts.iter().fold((0.0, 0.0, 0.0), |acc, p| {
        (acc.0 + p.0 / n, acc.1 + p.1 / n, acc.2 + p.2 / n)
    });
    let (mut sxx, mut sxy, mut syy, mut sxz, mut syz) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for p in &pts {
        let (x, y, z) = (p.0 - mx, p.1 - my, p.2 - mz);
        sxx += x * x;
        sxy += x * y;
        syy += y * y;
        sxz += x * z;
        syz += y * z;
    }
    let det = sxx * syy - sxy * sxy;
    if det.abs() < 1e-12 * (sxx * syy).max(1e-300) {
        return None;
    }
    let a = (sxz * syy - syz * sxy) / det;
    let b = (syz * sxx - sxz * sxy) / det;
    Some([a, b, mz - a * mx - b * my])
}

#[cfg(test)]
mod tests {
    use super::*;

    const SATELLITE_WF: &str = include_str!("../../scenarios/satellite/img.wf");

    #[test]
    fn world_file_of_the_satellite_map_fits_within_a_pixel() {
        let wf = parse_world_file(SATELLITE_WF).unwrap();
        assert!((wf.resolution - 13.888).abs() < 1e-3);
        assert_eq!(wf.control_points.len(), 4);
        let g = fit_world_file(&wf, 700).unwrap();
        let Georef::Affine { residual_m, .. } = g else {
            panic!("affine")
        };
        assert!(residual_m < 50.0, "residual {residual_m} m");
    }

    #[test]
    fn latlon_round_trip_is_within_a_centimetre() {
        let wf = parse_world_file(SATELLITE_WF).unwrap();
        let affine = fit_world_file(&wf, 700).unwrap();
        let tangent = Georef::tangent(38.98, -76.94, agcvg_shared::Point::new(0.0, 0.0));
        for g in [affine, tangent] {
            for p in [
                agcvg_shared::Point::new(0.0, 0.0),
                agcvg_shared::Point::new(1234.5, 6789.0),
            ] {
                let (la, lo) = g.to_latlon(p);
                assert!(g.to_map(la, lo).dist(p) < 0.01);
            }
        }
    }

    #[test]
    fn world_file_without_resolution_is_refused() {
        assert!(parse_world_file("Format: VC World File version 1.0\n").is_err());
    }
}
