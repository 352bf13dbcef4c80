//! Vehicle frames for the exports: axes named relative to the vehicle at launch (forward, left,
//! ...) or to the map (east, north, ...), origin at the launch point.

use agcvg_shared::Point;
use std::str::FromStr;

/// A direction an axis of a vehicle frame points to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Axis {
    /// The vehicle's front at launch.
    Forward,
    /// Behind it.
    Back,
    /// Its left.
    Left,
    /// Its right.
    Right,
    /// Map east.
    East,
    /// Map west.
    West,
    /// Map north.
    North,
    /// Map south.
    South,
}

/// The x and y axes of a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Axes(pub Axis, pub Axis);

impl FromStr for Axis {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Ok(match s.trim() {
            "forward" => Axis::Forward,
            "back" => Axis::Back,
            "left" => Axis::Left,
            "right" => Axis::Right,
            "east" => Axis::East,
            "west" => Axis::West,
            "north" => Axis::North,
            "south" => Axis::South,
            other => {
                return Err(format!(
                    "unknown axis `{other}` (forward, back, left, right, east, west, north, south)"
                ))
            }
        })
    }
}

impl FromStr for Axes {
    type Err = String;
    /// `X,Y`, for instance `left,forward`.
    fn from_str(s: &str) -> Result<Self, String> {
        let (x, y) = s
            .split_once(',')
            .ok_or_else(|| format!("axes must be X,Y (like left,forward), got `{s}`"))?;
        Ok(Axes(x.parse()?, y.parse()?))
    }
}

impl Axis {
    /// Unit vector in the map frame, for a vehicle whose front points `heading_deg` clockwise
    /// from north.
    pub fn unit(self, heading_deg: f64) -> Point {
        let h = heading_deg.to_radians();
        let forward = Point::new(h.sin(), h.cos());
        let left = Point::new(-h.cos(), h.sin());
        match self {
            Axis::Forward => forward,
            Axis::Back => forward * -1.0,
            Axis::Left => left,
            Axis::Right => left * -1.0,
            Axis::East => Point::new(1.0, 0.0),
            Axis::West => Point::new(-1.0, 0.0),
            Axis::North => Point::new(0.0, 1.0),
            Axis::South => Point::new(0.0, -1.0),
        }
    }
}

/// A frame: origin in the map and its two axes.
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    origin: Point,
    x: Point,
    y: Point,
}

impl Frame {
    /// A frame at `origin` with `axes` for a vehicle heading `heading_deg`.
    pub fn new(origin: Point, axes: Axes, heading_deg: f64) -> Frame {
        Frame {
            origin,
            x: axes.0.unit(heading_deg),
            y: axes.1.unit(heading_deg),
        }
    }

    /// Coordinates of map point `p` in this frame.
    pub fn local(&self, p: Point) -> (f64, f64) {
        let d = p - self.origin;
        (d.dot(self.x), d.dot(self.y))
    }

    /// Map point of frame coordinates.
    pub fn map(&self, x: f64, y: f64) -> Point {
        self.origin + self.x * x + self.y * y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_frames_at_north_heading() {
        let ugv = Frame::new(Point::new(10.0, 4.0), Axes(Axis::Left, Axis::Forward), 0.0);
        // One metre north is one metre forward; one metre west is one metre left.
        let (x, y) = ugv.local(Point::new(10.0, 5.0));
        assert!(x.abs() < 1e-12 && (y - 1.0).abs() < 1e-12);
        let (x, y) = ugv.local(Point::new(9.0, 4.0));
        assert!((x - 1.0).abs() < 1e-12 && y.abs() < 1e-12);
        let uav = Frame::new(ugv.map(0.0, 1.0), Axes(Axis::Forward, Axis::Right), 0.0);
        let (x, y) = uav.local(Point::new(11.0, 5.0));
        assert!(x.abs() < 1e-12 && (y - 1.0).abs() < 1e-12, "{x} {y}");
    }

    #[test]
    fn heading_east_turns_forward_to_east() {
        let f = Axis::Forward.unit(90.0);
        assert!((f.x - 1.0).abs() < 1e-12 && f.y.abs() < 1e-12);
        assert!("left,up".parse::<Axes>().is_err());
    }
}
