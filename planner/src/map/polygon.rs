//! Regions given as GeoJSON polygons (holes are obstacles), and their rasterisation onto the
//! scenario's grid by the even-odd rule at pixel centres.

use crate::map::grid::{Grid, Mask};
use agcvg_shared::Point;
use geojson::{GeoJson, GeometryValue};

/// A polygon: its outer ring, then its holes. Rings are closed or not; both are accepted.
pub type Polygon = Vec<Vec<Point>>;

/// Reads every Polygon and MultiPolygon of a GeoJSON Geometry, Feature or FeatureCollection,
/// with raw coordinates (`x` = first, `y` = second).
pub fn parse_polygons(text: &str) -> Result<Vec<Polygon>, String> {
    let gj: GeoJson = text
        .parse()
        .map_err(|e| format!("not valid GeoJSON: {e}"))?;
    let mut geometries = Vec::new();
    match gj {
        GeoJson::Geometry(g) => geometries.push(g),
        GeoJson::Feature(f) => geometries.extend(f.geometry),
        GeoJson::FeatureCollection(fc) => {
            geometries.extend(fc.features.into_iter().filter_map(|f| f.geometry))
        }
    }
    let mut out = Vec::new();
    let mut stack: Vec<_> = geometries.into_iter().map(|g| g.value).collect();
    while let Some(v) = stack.pop() {
        match v {
            GeometryValue::Polygon { coordinates } => out.push(rings(coordinates)?),
            GeometryValue::MultiPolygon { coordinates } => {
                for p in coordinates {
                    out.push(rings(p)?);
                }
            }
            GeometryValue::GeometryCollection { geometries } => {
                stack.extend(geometries.into_iter().map(|g| g.value))
            }
            other => {
                return Err(format!(
                    "a region must be a Polygon or MultiPolygon, found a {}",
                    other.type_name()
                ))
            }
        }
    }
    out.reverse();
    if out.is_empty() {
        return Err("no Polygon or MultiPolygon in the file".into());
    }
    Ok(out)
}

fn rings(coords: Vec<Vec<geojson::Position>>) -> Result<Polygon, String> {
    let mut out = Vec::new();
    for (k, ring) in coords.into_iter().enumerate() {
        let pts: Vec<Point> = ring
            .iter()
            .map(|p| {
                let s = p.as_slice();
                if s.len() < 2 || !s[0].is_finite() || !s[1].is_finite() {
                    Err(format!(
                        "ring {k} has a position without two finite numbers"
                    ))
                } else {
                    Ok(Point::new(s[0], s[1]))
                }
            })
            .collect::<Result<_, _>>()?;
        if pts.len() < 3 {
            return Err(format!("ring {k} has fewer than 3 positions"));
        }
        out.push(pts);
    }
    if out.is_empty() {
        return Err("a polygon without rings".into());
    }
    Ok(out)
}

/// Marks the pixels whose centre lies inside one of `polygons` (holes excluded).
pub fn rasterize(polygons: &[Polygon], grid: Grid) -> Mask {
    let mut mask = Mask::empty(grid);
    let r = grid.resolution;
    let mut xs: Vec<f64> = Vec::new();
    for poly in polygons {
        let (lo, hi) = poly[0].iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| {
            (lo.min(p.y), hi.max(p.y))
        });
        let j0 = ((lo / r - 0.5).floor().max(0.0)) as usize;
        let j1 = ((hi / r - 0.5).ceil().max(0.0) as usize).min(grid.height.saturating_sub(1));
        for j in j0..=j1 {
            let y = (j as f64 + 0.5) * r;
            xs.clear();
            for ring in poly {
                for k in 0..ring.len() {
                    let a = ring[k];
                    let b = ring[(k + 1) % ring.len()];
                    // Half-open rule so a vertex on the scan line counts once.
                    if (a.y <= y) != (b.y <= y) {
                        xs.push(a.x + (y - a.y) / (b.y - a.y) * (b.x - a.x));
                    }
                }
            }
            xs.sort_by(f64::total_cmp);
            for pair in xs.chunks_exact(2) {
                let i0 = (pair[0] / r - 0.5).ceil().max(0.0) as usize;
                let i1 = (pair[1] / r - 0.5).floor();
                if i1 < 0.0 {
                    continue;
                }
                let i1 = (i1 as usize).min(grid.width.saturating_sub(1));
                for i in i0..=i1 {
                    if i < grid.width {
                        mask.set(i, j, true);
                    }
                }
            }
        }
    }
    mask
}

#[cfg(test)]
mod tests {
    use super::*;

    const SQUARE_WITH_HOLE: &str = r#"{"type":"Feature","properties":{},"geometry":{"type":"Polygon",
      "coordinates":[[[0,0],[10,0],[10,10],[0,10],[0,0]],[[4,4],[6,4],[6,6],[4,6],[4,4]]]}}"#;

    #[test]
    fn hole_is_left_out_of_the_raster() {
        let polys = parse_polygons(SQUARE_WITH_HOLE).unwrap();
        let g = Grid {
            width: 10,
            height: 10,
            resolution: 1.0,
        };
        let m = rasterize(&polys, g);
        assert_eq!(m.count(), 100 - 4);
        assert!(!m.get(4, 4) && !m.get(5, 5) && m.get(3, 3));
    }

    #[test]
    fn line_string_is_refused_with_its_type() {
        let e = parse_polygons(r#"{"type":"LineString","coordinates":[[0,0],[1,1]]}"#).unwrap_err();
        assert!(e.contains("LineString"), "{e}");
    }

    #[test]
    fn malformed_json_is_refused() {
        assert!(parse_polygons("{ not json").is_err());
    }
}
