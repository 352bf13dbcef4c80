//! The `.plan`'s geofence and rally points, from the plan alone: an inclusion polygon around
//! everything the plan flies or drives (the convex hull of both tracks, grown by a margin), and
//! a rally point at each rendezvous (where the UGV stands for the UAV to land).

use agcvg_shared::{Plan, Point};

/// Default margin of the fence beyond the tracks, metres.
pub const DEFAULT_FENCE_MARGIN: f64 = 5.0;

/// The inclusion fence: the convex hull of both tracks' points, each grown to a 16-gon of
/// radius `margin` (the hull of those lies within 2% of `margin` inside the true offset), in
/// counter-clockwise order without repeating the first vertex. Empty without points.
pub fn fence(plan: &Plan, margin: f64) -> Vec<Point> {
    const SIDES: usize = 16;
    let mut pts: Vec<Point> = Vec::new();
    for v in &plan.vehicles {
        for p in &v.track {
            if margin > 0.0 {
                for k in 0..SIDES {
                    let a = std::f64::consts::TAU * k as f64 / SIDES as f64;
                    pts.push(Point::new(p.x + margin * a.cos(), p.y + margin * a.sin()));
                }
            } else {
                pts.push(p.pos());
            }
        }
    }
    hull(pts)
}

/// Where the UAV can land on its UGV: each rendezvous point, in order.
pub fn rally_points(plan: &Plan) -> Vec<Point> {
    plan.rendezvous
        .iter()
        .map(|r| Point::new(r.x, r.y))
        .collect()
}

/// Andrew's monotone chain: the convex hull, counter-clockwise, collinear points dropped.
fn hull(mut pts: Vec<Point>) -> Vec<Point> {
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    pts.dedup_by(|a, b| a.x == b.x && a.y == b.y);
    if pts.len() < 3 {
        return pts;
    }
    let cross =
        |o: Point, a: Point, b: Point| (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
    let mut lower: Vec<Point> = Vec::new();
    for &p in &pts {
        while lower.len() >= 2 && cross(lower[lower.len() - 2], lower[lower.len() - 1], p) <= 0.0 {
            lower.pop();
        }
        lower.push(p);
    }
    let mut upper: Vec<Point> = Vec::new();
    for &p in pts.iter().rev() {
        while upper.len() >= 2 && cross(upper[upper.len() - 2], upper[upper.len() - 1], p) <= 0.0 {
            upper.pop();
        }
        upper.push(p);
    }
    lower.pop();
    upper.pop();
    lower.extend(upper);
    lower
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hull_of_a_square_with_an_inner_point_is_its_corners_counter_clockwise() {
        let pts = vec![
            Point::new(0.0, 0.0),
            Point::new(2.0, 0.0),
            Point::new(1.0, 1.0),
            Point::new(2.0, 2.0),
            Point::new(0.0, 2.0),
            Point::new(1.0, 0.0),
        ];
        let h = hull(pts);
        assert_eq!(
            h,
            vec![
                Point::new(0.0, 0.0),
                Point::new(2.0, 0.0),
                Point::new(2.0, 2.0),
                Point::new(0.0, 2.0)
            ]
        );
    }
}
