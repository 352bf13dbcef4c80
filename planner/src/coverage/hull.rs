//! Sweep directions a region's shape suggests: the convex hull of its pixel centres (Andrew's
//! monotone chain) and, by rotating calipers, the direction of least width (lanes along it need
//! the fewest lanes, Huang 2001's optimal sweep direction for a convex polygon) and the
//! directions of the hull's longest edges. Angles are sweep angles as the decomposition uses
//! them (lanes along the map's `y` turned by the angle), in whole degrees in `[0, 180)`.

use agcvg_shared::Point;

/// The convex hull of `points`, counter-clockwise, without collinear points.
pub fn convex_hull(points: &[Point]) -> Vec<Point> {
    let mut p: Vec<Point> = points.to_vec();
    p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross =
        |o: Point, a: Point, b: Point| (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
    let mut hull: Vec<Point> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &Point>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// Sweep angle (degrees, `[0, 180)`) whose lanes run along direction `d`.
fn lanes_along(d: Point) -> f64 {
    // Lanes run along the map's y turned by the angle: direction (-sin a, cos a).
    let a = (-d.x).atan2(d.y).to_degrees();
    let a = a.rem_euclid(180.0);
    if a >= 179.5 {
        0.0
    } else {
        a.round()
    }
}

/// Sweep angles suggested by the shape of `points`: lanes along the direction of least width
/// first, then along the hull's two longest edges (deduplicated).
pub fn suggested_angles(points: &[Point]) -> Vec<f64> {
    let h = convex_hull(points);
    if h.len() < 3 {
        return Vec::new();
    }
    let n = h.len();
    let mut widths: Vec<(f64, f64, Point)> = Vec::with_capacity(n); // (width, edge length, dir)
    for k in 0..n {
        let (a, b) = (h[k], h[(k + 1) % n]);
        let e = b - a;
        let len = e.norm();
        if len <= 0.0 {
            continue;
        }
        let width = h
            .iter()
            .map(|&q| ((q - a).x * e.y - (q - a).y * e.x).abs() / len)
            .fold(0.0, f64::max);
        widths.push((width, len, e));
    }
    let mut out = Vec::new();
    if let Some(w) = widths.iter().min_by(|x, y| x.0.total_cmp(&y.0)) {
        out.push(lanes_along(w.2));
    }
    widths.sort_by(|x, y| y.1.total_cmp(&x.1));
    for w in widths.iter().take(2) {
        out.push(lanes_along(w.2));
    }
    let mut seen = Vec::new();
    out.retain(|a| {
        let new = !seen.contains(a);
        seen.push(*a);
        new
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_of_a_square_with_inner_points() {
        let pts = [
            Point::new(0.0, 0.0),
            Point::new(2.0, 0.0),
            Point::new(2.0, 2.0),
            Point::new(0.0, 2.0),
            Point::new(1.0, 1.0),
            Point::new(1.0, 0.0),
        ];
        assert_eq!(convex_hull(&pts).len(), 4);
    }

    #[test]
    fn a_long_strip_suggests_lanes_along_it() {
        // A strip along the x axis: lanes along x are the sweep angle 90.
        let pts: Vec<Point> = (0..50)
            .flat_map(|i| (0..4).map(move |j| Point::new(i as f64, j as f64)))
            .collect();
        assert_eq!(suggested_angles(&pts)[0], 90.0);
        // The same strip turned by 30 degrees (lanes along it: 90 + 30 = 120).
        let turned: Vec<Point> = pts.iter().map(|p| p.rotated(30f64.to_radians())).collect();
        assert_eq!(suggested_angles(&turned)[0], 120.0);
    }
}
