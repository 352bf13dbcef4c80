//! A polyline whose every segment carries a mode: the coverage paths `pi_a'` and `pi_g`.

use agcvg_shared::{Mode, Point};

/// Vertices and the mode of each segment (`modes[k]` is the segment from `points[k]` to
/// `points[k + 1]`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Path {
    /// Vertices, map frame.
    pub points: Vec<Point>,
    /// One mode per segment.
    pub modes: Vec<Mode>,
}

impl Path {
    /// A path starting at `p`.
    pub fn start(p: Point) -> Path {
        Path {
            points: vec![p],
            modes: Vec::new(),
        }
    }

    /// The last vertex.
    pub fn end(&self) -> Option<Point> {
        self.points.last().copied()
    }

    /// Appends a segment to `p` (a zero-length step is dropped; on an empty path `p` starts it).
    pub fn line_to(&mut self, p: Point, mode: Mode) {
        match self.points.last() {
            None => self.points.push(p),
            Some(last) if last.dist(p) <= 1e-9 => {}
            Some(_) => {
                self.points.push(p);
                self.modes.push(mode);
            }
        }
    }

    /// Total length, metres.
    pub fn length(&self) -> f64 {
        self.points.windows(2).map(|w| w[0].dist(w[1])).sum()
    }

    /// Length of the segments in `mode`, metres.
    pub fn length_in(&self, mode: Mode) -> f64 {
        self.points
            .windows(2)
            .zip(&self.modes)
            .filter(|(_, m)| **m == mode)
            .map(|(w, _)| w[0].dist(w[1]))
            .sum()
    }

    /// The same path with vertices inserted so that no segment is longer than `max_step`.
    pub fn densified(&self, max_step: f64) -> Path {
        let mut out = Path {
            points: Vec::with_capacity(self.points.len()),
            modes: Vec::with_capacity(self.modes.len()),
        };
        let Some(&first) = self.points.first() else {
            return out;
        };
        out.points.push(first);
        for (w, &m) in self.points.windows(2).zip(&self.modes) {
            let n = (w[0].dist(w[1]) / max_step).ceil().max(1.0) as usize;
            for k in 1..=n {
                out.points.push(w[0].lerp(w[1], k as f64 / n as f64));
                out.modes.push(m);
            }
        }
        out
    }

    /// Drops vertices in the middle of straight runs of one mode.
    pub fn simplified(&self) -> Path {
        let mut out = Path::default();
        for (k, &p) in self.points.iter().enumerate() {
            if k == 0 {
                out.points.push(p);
                continue;
            }
            let m = self.modes[k - 1];
            let n = out.points.len();
            if n >= 2 && out.modes[n - 2] == m {
                let (a, b) = (out.points[n - 2], out.points[n - 1]);
                let cross = (b - a).x * (p - b).y - (b - a).y * (p - b).x;
                if cross.abs() <= 1e-9 * (b - a).norm().max(1.0) * (p - b).norm().max(1.0)
                    && (b - a).dot(p - b) > 0.0
                {
                    out.points[n - 1] = p;
                    continue;
                }
            }
            out.line_to(p, m);
        }
        out
    }

    /// The same path walked from its end to its start.
    pub fn reversed(&self) -> Path {
        let mut points = self.points.clone();
        let mut modes = self.modes.clone();
        points.reverse();
        modes.reverse();
        Path { points, modes }
    }

    /// Appends `other`, joining at its first vertex with `join` mode.
    pub fn extend(&mut self, other: &Path, join: Mode) {
        let Some(&first) = other.points.first() else {
            return;
        };
        self.line_to(first, join);
        for (k, &m) in other.modes.iter().enumerate() {
            self.line_to(other.points[k + 1], m);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn densified_keeps_length_and_bounds_steps() {
        let mut p = Path::start(Point::new(0.0, 0.0));
        p.line_to(Point::new(10.0, 0.0), Mode::Cover);
        p.line_to(Point::new(10.0, 3.0), Mode::Drive);
        let d = p.densified(4.0);
        assert!((d.length() - p.length()).abs() < 1e-9);
        assert!(d.points.windows(2).all(|w| w[0].dist(w[1]) <= 4.0 + 1e-9));
        assert_eq!(d.modes.iter().filter(|m| **m == Mode::Drive).count(), 1);
    }

    #[test]
    fn simplified_merges_collinear_runs_of_one_mode_only() {
        let mut p = Path::start(Point::new(0.0, 0.0));
        p.line_to(Point::new(1.0, 0.0), Mode::Cover);
        p.line_to(Point::new(2.0, 0.0), Mode::Cover);
        p.line_to(Point::new(3.0, 0.0), Mode::Drive);
        let s = p.simplified();
        assert_eq!(s.points.len(), 3);
        assert_eq!(s.modes, vec![Mode::Cover, Mode::Drive]);
    }
}

/// A path with its cumulative arc length, for positions and pieces by distance along it.
#[derive(Clone, Debug)]
pub struct ArcPath {
    /// The path.
    pub path: Path,
    /// `cum[k]`: distance along the path to `points[k]`.
    pub cum: Vec<f64>,
}

impl ArcPath {
    /// Measures `path`.
    pub fn new(path: Path) -> Self {
        let mut cum = Vec::with_capacity(path.points.len());
        let mut acc = 0.0;
        for (k, p) in path.points.iter().enumerate() {
            if k > 0 {
                acc += path.points[k - 1].dist(*p);
            }
            cum.push(acc);
        }
        ArcPath { path, cum }
    }

    /// Total length.
    pub fn length(&self) -> f64 {
        self.cum.last().copied().unwrap_or(0.0)
    }

    /// Index of the segment containing distance `s` (clamped).
    fn segment_at(&self, s: f64) -> usize {
        let k = self.cum.partition_point(|&c| c <= s);
        k.saturating_sub(1).min(self.cum.len().saturating_sub(2))
    }

    /// The point at distance `s` along the path (clamped to its ends).
    pub fn point_at(&self, s: f64) -> Point {
        let pts = &self.path.points;
        if pts.len() < 2 {
            return pts.first().copied().unwrap_or_default();
        }
        let s = s.clamp(0.0, self.length());
        let k = self.segment_at(s);
        let seg = self.cum[k + 1] - self.cum[k];
        let f = if seg > 0.0 {
            (s - self.cum[k]) / seg
        } else {
            0.0
        };
        pts[k].lerp(pts[k + 1], f)
    }

    /// The piece between distances `s0 <= s1`, with its modes, interpolated at both ends.
    pub fn slice(&self, s0: f64, s1: f64) -> Path {
        let mut out = Path::start(self.point_at(s0));
        if self.path.points.len() < 2 {
            return out;
        }
        let k0 = self.segment_at(s0);
        let k1 = self.segment_at(s1);
        for k in k0..=k1 {
            let to = if k == k1 {
                self.point_at(s1)
            } else {
                self.path.points[k + 1]
            };
            out.line_to(to, self.path.modes[k]);
        }
        out
    }

    /// The vertices strictly between distances `s0 < s1`, then the point at `s1`: each with the
    /// mode of the segment that leads to it and its distance along the path.
    pub fn walk(&self, s0: f64, s1: f64) -> Vec<(Point, Mode, f64)> {
        let mut out = Vec::new();
        if self.path.points.len() < 2 || s1 <= s0 {
            return out;
        }
        let k0 = self.segment_at(s0);
        let k1 = self.segment_at(s1);
        for k in k0..k1 {
            out.push((self.path.points[k + 1], self.path.modes[k], self.cum[k + 1]));
        }
        out.push((self.point_at(s1), self.path.modes[k1], s1));
        out
    }
}

#[cfg(test)]
mod arc_tests {
    use super::*;

    fn l_path() -> ArcPath {
        let mut p = Path::start(Point::new(0.0, 0.0));
        p.line_to(Point::new(4.0, 0.0), Mode::Cover);
        p.line_to(Point::new(4.0, 3.0), Mode::Drive);
        ArcPath::new(p)
    }

    #[test]
    fn point_at_interpolates_and_clamps() {
        let a = l_path();
        assert_eq!(a.point_at(5.0), Point::new(4.0, 1.0));
        assert_eq!(a.point_at(-1.0), Point::new(0.0, 0.0));
        assert_eq!(a.point_at(99.0), Point::new(4.0, 3.0));
    }

    #[test]
    fn slice_keeps_modes_and_length() {
        let a = l_path();
        let s = a.slice(2.0, 6.0);
        assert!((s.length() - 4.0).abs() < 1e-12);
        assert_eq!(s.modes, vec![Mode::Cover, Mode::Drive]);
        let w = a.walk(2.0, 6.0);
        assert_eq!(w.len(), 2);
        assert_eq!(w[1], (Point::new(4.0, 2.0), Mode::Drive, 6.0));
    }
}
