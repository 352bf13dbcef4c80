//! Synthetic scenarios made in memory, for property tests and benchmarks: a seeded random map
//! generator, a farm of any size, and the real-like suite (`suite`). Deterministic: the same arguments give the same world.

use crate::error::ScenarioError;
use crate::map::grid::{Grid, Mask};
use crate::map::world::World;
use agcvg_shared::{MapSection, ScenarioFile, UavSection, UgvSection};
use std::path::Path;

pub mod suite;

/// SplitMix64: a small seeded generator, so that maps need no external randomness.
pub(crate) struct Rng(pub(crate) u64);

impl Rng {
    pub(crate) fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[lo, hi)`.
    pub(crate) fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

pub(crate) fn draw(grid: Grid, f: impl Fn(f64, f64) -> bool) -> Mask {
    let mut m = Mask::empty(grid);
    for j in 0..grid.height {
        for i in 0..grid.width {
            let c = grid.center(i, j);
            m.set(i, j, f(c.x, c.y));
        }
    }
    m
}

pub(crate) fn file(
    name: &str,
    uav: (f64, f64, f64, f64),
    ugv: (f64, f64),
    recharge: f64,
) -> ScenarioFile {
    ScenarioFile {
        name: name.into(),
        description: None,
        map: MapSection::default(),
        uav: UavSection {
            id: None,
            region: "synthetic".into(),
            footprint: uav.0,
            speed: uav.1,
            battery: uav.2,
            takeoff: uav.3,
            landing: uav.3,
            recharge,
            reserve: None,
            min_hole: None,
            altitude: None,
            rendezvous: None,
            rendezvous_altitude: None,
        },
        ugv: UgvSection {
            id: None,
            region: "synthetic".into(),
            traversable: Some("synthetic".into()),
            footprint: ugv.0,
            speed: ugv.1,
        },
        launch: None,
    }
}

/// A `side` x `side` farm at 1 m per pixel: the UAV covers all of it, the UGV sweeps a cross of
/// 100 m wide tracks and drives around two ponds; the battery gives tens of rendezvous at 2000 px.
pub fn farm(side: usize) -> World {
    let grid = Grid {
        width: side,
        height: side,
        resolution: 1.0,
    };
    let s = side as f64;
    let pond = move |x: f64, y: f64| {
        ((x - 0.3 * s) / (0.06 * s)).powi(2) + ((y - 0.7 * s) / (0.04 * s)).powi(2) <= 1.0
            || ((x - 0.75 * s) / (0.05 * s)).powi(2) + ((y - 0.25 * s) / (0.07 * s)).powi(2) <= 1.0
    };
    let uav = draw(grid, |_, _| true);
    let ugv = draw(grid, move |x, y| {
        !pond(x, y) && ((x - 0.5 * s).abs() < 50.0 || (y - 0.5 * s).abs() < 50.0)
    });
    let drive = draw(grid, move |x, y| !pond(x, y));
    let f = file(
        &format!("farm-{side}"),
        (40.0, 15.0, 300.0, 10.0),
        (10.0, 2.0),
        60.0,
    );
    World::from_masks(f, Path::new("synthetic"), uav, ugv, Some(drive)).expect("farm is valid")
}

/// A random scenario from `seed` on a `side` x `side` raster: blobs for the UAV, a band with
/// obstacles for the UGV, random speeds, footprints and battery. It may be refused (an unreachable
/// region, say): that refusal is part of what property tests check.
pub fn random_world(seed: u64, side: usize) -> Result<World, ScenarioError> {
    let mut rng = Rng(seed);
    let r = rng.range(0.5, 2.0);
    let grid = Grid {
        width: side,
        height: side,
        resolution: r,
    };
    let extent = side as f64 * r;
    let blobs: Vec<(f64, f64, f64, f64)> = (0..1 + rng.next() % 4)
        .map(|_| {
            (
                rng.range(0.1, 0.9) * extent,
                rng.range(0.1, 0.9) * extent,
                rng.range(0.05, 0.3) * extent,
                rng.range(0.05, 0.3) * extent,
            )
        })
        .collect();
    let holes: Vec<(f64, f64, f64)> = (0..rng.next() % 4)
        .map(|_| {
            (
                rng.range(0.0, 1.0) * extent,
                rng.range(0.0, 1.0) * extent,
                rng.range(0.02, 0.12) * extent,
            )
        })
        .collect();
    let (b0, b1) = (rng.range(0.0, 0.5) * extent, rng.range(0.15, 0.5) * extent);
    let horizontal = rng.next() % 2 == 0;
    let uav = draw(grid, |x, y| {
        blobs
            .iter()
            .any(|&(cx, cy, rx, ry)| ((x - cx) / rx).powi(2) + ((y - cy) / ry).powi(2) <= 1.0)
    });
    let free = |x: f64, y: f64| {
        holes
            .iter()
            .all(|&(cx, cy, rr)| (x - cx).powi(2) + (y - cy).powi(2) > rr * rr)
    };
    let ugv = draw(grid, |x, y| {
        let v = if horizontal { y } else { x };
        free(x, y) && v >= b0 && v <= b0 + b1
    });
    let drive = draw(grid, free);
    let fa = rng.range(4.0, 12.0) * r;
    let fg = rng.range(2.0, 6.0) * r;
    let speed_a = rng.range(2.0, 10.0);
    let speed_g = rng.range(0.5, 2.0);
    let t_off = rng.range(0.0, 15.0);
    let battery = rng.range(
        2.0 * t_off + 20.0,
        2.0 * t_off + 20.0 + 4.0 * extent / speed_a,
    );
    let recharge = if rng.next() % 3 == 0 {
        0.0
    } else {
        rng.range(10.0, 300.0)
    };
    let f = file(
        &format!("random-{seed}"),
        (fa, speed_a, battery, t_off),
        (fg, speed_g),
        recharge,
    );
    World::from_masks(f, Path::new("synthetic"), uav, ugv, Some(drive))
}

/// A long field, 400 m deep, with a road along its southern edge: the UAV covers the field, the
/// UGV the road. Its width is set so that planning needs about `sorties` sorties (a 20 m swath,
/// 10 m/s, 300 s batteries), for measuring how planning time grows with the number of sorties.
pub fn long_field(sorties: usize) -> World {
    let r = 5.0;
    let width = ((sorties as f64 * 90.0) / r).ceil() as usize + 8;
    let grid = Grid {
        width,
        height: 88,
        resolution: r,
    };
    let uav = draw(grid, |_, y| y > 20.0 && y < 420.0);
    let ugv = draw(grid, |x, y| {
        y > 5.0 && y < 15.0 && x > 5.0 && x < width as f64 * r - 5.0
    });
    let f = file(
        &format!("long-field-{sorties}"),
        (20.0, 10.0, 300.0, 10.0),
        (8.0, 2.0),
        0.0,
    );
    World::from_masks(f, Path::new("synthetic"), uav, ugv.clone(), Some(ugv))
        .expect("the long field is valid")
}
