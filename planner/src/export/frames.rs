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

/// Where the UAV's goal frame has its origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum UavOrigin {
    /// The UAV's own start (its first track point).
    Start,
    /// A point given in the UGV's frame, metres (the paper: 1 m ahead, `(0, 1)` in its frame).
    InUgvFrame(f64, f64),
}

/// The two vehicles' goal frames. The UGV's origin is always its start.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frames {
    /// Axes of the UGV frame.
    pub ugv_axes: Axes,
    /// Axes of the UAV frame.
    pub uav_axes: Axes,
    /// Origin of the UAV frame.
    pub uav_origin: UavOrigin,
}

/// A named pair of frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum FramePreset {
    /// ROS REP-103, as the paper's field stack really uses them: UGV goals in `odom` (x forward,
    /// y left, origin at the UGV's start) for `move_base`; UAV goals in ENU local (x east,
    /// y north, origin at the UAV's start) for MAVROS `setpoint_position/local`.
    #[default]
    Rep103,
    /// The frames the paper's text describes: UGV x left, y forward; UAV x forward, y right,
    /// its origin 1 m ahead of the UGV's.
    Paper,
}

impl FramePreset {
    /// The frames of the preset.
    pub fn frames(self) -> Frames {
        match self {
            FramePreset::Rep103 => Frames {
                ugv_axes: Axes(Axis::Forward, Axis::Left),
                uav_axes: Axes(Axis::East, Axis::North),
                uav_origin: UavOrigin::Start,
            },
            FramePreset::Paper => Frames {
                ugv_axes: Axes(Axis::Left, Axis::Forward),
                uav_axes: Axes(Axis::Forward, Axis::Right),
                uav_origin: UavOrigin::InUgvFrame(0.0, 1.0),
            },
        }
    }
}

impl Default for Frames {
    fn default() -> Self {
        FramePreset::default().frames()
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
    fn rep103_frames_are_right_handed_and_enu() {
        let f = FramePreset::Rep103.frames();
        let ugv = Frame::new(Point::new(0.0, 0.0), f.ugv_axes, 90.0);
        // Heading east: one metre east is x forward, one metre north is y left.
        let (x, y) = ugv.local(Point::new(1.0, 0.0));
        assert!((x - 1.0).abs() < 1e-12 && y.abs() < 1e-12);
        let (x, y) = ugv.local(Point::new(0.0, 1.0));
        assert!(x.abs() < 1e-12 && (y - 1.0).abs() < 1e-12);
        // ENU does not turn with the heading.
        let uav = Frame::new(Point::new(2.0, 3.0), f.uav_axes, 37.0);
        let (x, y) = uav.local(Point::new(3.0, 5.0));
        assert!((x - 1.0).abs() < 1e-12 && (y - 2.0).abs() < 1e-12);
    }

    #[test]
    fn heading_east_turns_forward_to_east() {
        let f = Axis::Forward.unit(90.0);
        assert!((f.x - 1.0).abs() < 1e-12 && f.y.abs() < 1e-12);
        assert!("left,up".parse::<Axes>().is_err());
    }
}
