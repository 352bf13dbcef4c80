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
    /// Where the vehicles start (latitude, longitude), when the file says.
    pub start: Option<(f64, f64)>,
}

/// A `key: value` line: the key lower-cased with its spaces collapsed, the value trimmed.
fn key_value(line: &str) -> Option<(String, &str)> {
    let (k, v) = line.split_once(':').or_else(|| line.split_once('='))?;
    let key = k
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
        .to_lowercase();
    Some((key, v.trim()))
}

/// Parses a world file: the "VC World File" of the BCD data (`X Resolution`, control points; see
/// shared/data/bcd-satellite/NOTICE.md), or the variant written by the first author's coverage
/// tools (`Upper Left Latitude/Longitude`, `Bottom Right Latitude/Longitude`, `Image
/// Width/Height`, `Meters Per Pixel`, `Start Point LAT/LONG`), whose corners become control
/// points of a north-up image.
pub fn parse_world_file(text: &str) -> Result<WorldFile, String> {
    let mut resolution = None;
    let mut control_points = Vec::new();
    let mut fields: Vec<(String, f64, usize)> = Vec::new();
    let mut start_pair: Option<(f64, f64)> = None;
    let number = |v: &str, what: &str, n: usize| -> Result<f64, String> {
        v.trim_end_matches(';')
            .trim()
            .parse::<f64>()
            .map_err(|e| format!("line {}: {what}: {e}", n + 1))
    };
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if let Some(rest) = line.strip_prefix("PixelXY:") {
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
            continue;
        }
        let Some((key, value)) = key_value(line) else {
            continue;
        };
        match key.as_str() {
            "x resolution" | "meters per pixel" | "metres per pixel" => {
                resolution = Some(number(value, &key, n)?);
            }
            "start point lat/long" | "start point lat/lon" | "start point" => {
                let v: Vec<&str> = value.split(',').collect();
                if v.len() != 2 {
                    return Err(format!("line {}: {key} needs latitude, longitude", n + 1));
                }
                start_pair = Some((number(v[0], &key, n)?, number(v[1], &key, n)?));
            }
            "upper left latitude"
            | "upper left longitude"
            | "bottom right latitude"
            | "bottom right longitude"
            | "image width"
            | "image height"
            | "start point lat"
            | "start point long"
            | "start point lon" => {
                fields.push((key.clone(), number(value, &key, n)?, n));
            }
            _ => {}
        }
    }
    let get = |k: &str| fields.iter().find(|f| f.0 == k).map(|f| f.1);
    let corners = (
        get("upper left latitude"),
        get("upper left longitude"),
        get("bottom right latitude"),
        get("bottom right longitude"),
        get("image width"),
        get("image height"),
    );
    if control_points.is_empty() {
        if let (Some(ula), Some(ulo), Some(bra), Some(bro), Some(w), Some(h)) = corners {
            if !(w > 0.0 && h > 0.0) {
                return Err(format!(
                    "Image Width and Height must be positive, got {w} x {h}"
                ));
            }
            control_points = vec![
                (0.0, 0.0, ula, ulo),
                (w, 0.0, ula, bro),
                (w, h, bra, bro),
                (0.0, h, bra, ulo),
            ];
            if resolution.is_none() {
                resolution = Some(haversine(ula, ulo, ula, bro) / w);
            }
        }
    }
    let start = start_pair.or_else(|| {
        let lat = get("start point lat")?;
        let lon = get("start point long").or_else(|| get("start point lon"))?;
        Some((lat, lon))
    });
    let resolution = resolution.ok_or(
        "no `X Resolution:` (or `Meters Per Pixel:`) line, and no image corners and size to derive it",
    )?;
    if !(resolution.is_finite() && resolution > 0.0) {
        return Err(format!("the resolution must be positive, got {resolution}"));
    }
    if let Some((la, lo)) = start {
        if !(la.abs() <= 90.0 && lo.abs() <= 180.0) {
            return Err(format!(
                "Start Point ({la}, {lo}) is not a latitude and longitude"
            ));
        }
    }
    Ok(WorldFile {
        resolution,
        control_points,
        start,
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

    const SATELLITE_WF: &str = include_str!("../../../scenarios/satellite/img.wf");

    /// The variant of the first author's coverage tools: corners, size, metres per pixel and a
    /// start point, no control points.
    const VARIANT_WF: &str = "Upper Left Latitude: 46.31334525308972
Upper Left Longitude: -74.13127012367480
Bottom Right Latitude: 46.22588200227774
Bottom Right Longitude: -73.94603228015356
Image Width: 1024
Image Height: 700
Meters Per Pixel : 13.9
Start Point LAT: 46.27
Start Point LONG: -74.03
";

    #[test]
    fn the_authors_variant_gives_corners_resolution_and_start() {
        let wf = parse_world_file(VARIANT_WF).unwrap();
        assert_eq!(wf.resolution, 13.9);
        assert_eq!(wf.control_points.len(), 4);
        assert_eq!(wf.start, Some((46.27, -74.03)));
        // Its affine fit agrees with the VC file of the same image within a pixel or two.
        let vc = fit_world_file(&parse_world_file(SATELLITE_WF).unwrap(), 700).unwrap();
        let var = fit_world_file(&wf, 700).unwrap();
        let p = Point::new(5000.0, 4000.0);
        let (a, b) = (vc.to_latlon(p), var.to_latlon(p));
        assert!(haversine(a.0, a.1, b.0, b.1) < 30.0, "{a:?} {b:?}");
        // Without a resolution line it is derived from the corners.
        let no_res: String = VARIANT_WF
            .lines()
            .filter(|l| !l.starts_with("Meters"))
            .map(|l| format!("{l}\n"))
            .collect();
        let wf = parse_world_file(&no_res).unwrap();
        assert!((wf.resolution - 13.9).abs() < 0.2, "{}", wf.resolution);
        // Bad values are refused with the line.
        let bad = VARIANT_WF.replace("Image Width: 1024", "Image Width: wide");
        assert!(parse_world_file(&bad).unwrap_err().contains("image width"));
        assert!(parse_world_file("Image Width: 3\n")
            .unwrap_err()
            .contains("Meters Per Pixel"));
    }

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
