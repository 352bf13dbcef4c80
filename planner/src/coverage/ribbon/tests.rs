use super::skeleton::{graph_of, prune, thin};
use super::*;
use crate::map::grid::Grid;

fn strip(w: usize, h: usize, width: f64) -> Mask {
    let g = Grid {
        width: w,
        height: h,
        resolution: 1.0,
    };
    let mut m = Mask::empty(g);
    for j in 0..h {
        for i in 0..w {
            let c = g.center(i, j);
            let yc = h as f64 / 2.0 + 25.0 * (c.x / 40.0).sin();
            m.set(
                i,
                j,
                (c.y - yc).abs() < width / 2.0 && c.x > 3.0 && c.x < w as f64 - 3.0,
            );
        }
    }
    m
}

#[test]
fn a_winding_strip_is_swept_along_its_axis() {
    let m = strip(300, 90, 20.0);
    let skel = thin(&m);
    let outside: Vec<bool> = m.bits().iter().map(|b| !b).collect();
    let half: Vec<f64> = squared_distance(&outside, 300, 90)
        .iter()
        .map(|d| d.sqrt() - 1.0)
        .collect();
    let mut g = graph_of(&skel, &m, &half);
    prune(&mut g);
    assert!(g.edges.len() <= 3, "{} edges", g.edges.len());
    let p = ribbon_path(&m, 5.0, &Coverer::Uav, Point::new(0.0, 45.0)).unwrap();
    let ideal = m.count() as f64 / 5.0;
    assert!(p.coverage >= 0.995, "coverage {}", p.coverage);
    assert!(
        p.path.length() < 1.25 * ideal,
        "length {} ideal {ideal}",
        p.path.length()
    );
}

/// A river 24 m wide from west to east with a tributary 14 m wide joining it from the
/// north-east, on a 1 m grid.
fn river_with_tributary() -> Mask {
    let g = Grid {
        width: 400,
        height: 200,
        resolution: 1.0,
    };
    let mut m = Mask::empty(g);
    for j in 0..g.height {
        for i in 0..g.width {
            let c = g.center(i, j);
            let yc = 60.0 + 20.0 * (c.x / 70.0).sin();
            let main = c.x > 5.0 && c.x < 395.0 && (c.y - yc).abs() < 12.0;
            let yt = 60.0 + 20.0 * (200.0f64 / 70.0).sin() + (c.x - 200.0) * 0.9;
            let trib = c.x > 200.0 && c.y < 190.0 && (c.y - yt).abs() < 7.0;
            m.set(i, j, main || trib);
        }
    }
    m
}

#[test]
fn a_tributary_stays_joined_to_its_river_in_the_skeleton() {
    let m = river_with_tributary();
    let g = skeleton(&m, 4.0).expect("a ribbon");
    let deg = g.degrees();
    assert!(deg.contains(&3), "no junction: degrees {deg:?}");
    assert_eq!(
        deg.iter().filter(|&&d| d == 1).count(),
        3,
        "free ends: degrees {deg:?}"
    );
    // One component: the edges join every node.
    let mut seen = vec![false; g.nodes.len()];
    let mut stack = vec![g.edges[0].a];
    while let Some(n) = stack.pop() {
        if std::mem::replace(&mut seen[n], true) {
            continue;
        }
        for e in &g.edges {
            if e.a == n {
                stack.push(e.b);
            }
            if e.b == n {
                stack.push(e.a);
            }
        }
    }
    assert!(seen.iter().all(|s| *s), "more than one component");
}

#[test]
fn lanes_across_a_winding_river_cost_little_more_than_its_area() {
    for (m, fp) in [(strip(300, 90, 20.0), 5.0), (river_with_tributary(), 4.0)] {
        let p = cross_ribbon_path(&m, fp, Point::new(0.0, 45.0)).expect("a path");
        let ideal = m.count() as f64 * m.grid.resolution.powi(2) / fp;
        assert!(p.coverage >= 0.99, "coverage {}", p.coverage);
        assert!(
            p.path.length() < 1.2 * ideal,
            "length {} ideal {ideal}",
            p.path.length()
        );
    }
}
