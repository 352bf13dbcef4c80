//! Real-like maps for measuring the planner beyond the shipped scenarios: the kinds of site that
//! broke it when tried from outside. Every map is drawn from a seed, so a kind has as many
//! variants as seeds, and every one is feasible by construction (each point of the UAV's region
//! lies within a round trip of the UGV's ground on one battery), so a refusal is always false.
//!
//! - [`Kind::River`]: a long winding river at 2 to 4 m per pixel, covered from the air; a boat
//!   (the "UGV") sweeps a strip along the centreline and stays in the water away from the banks.
//! - [`Kind::FloorPlan`]: a noisy floor-plan scan at 0.1 m per pixel: rooms behind thin walls
//!   with door gaps, scanner noise (many small holes, ragged edges); the UGV is confined to the
//!   corridors and covers them, the UAV covers every floor pixel.
//! - [`Kind::Fields`]: farmland cut by a slanted road network with a perimeter road and woods;
//!   the UGV covers and drives only the roads, the UAV covers the fields.
//! - [`Kind::Lake`]: a large lake with islands (780 x 558 px at about 3.95 m per pixel for the
//!   base map), the UAV over the water, the UGV on a shore ring, free to drive on all land.

use super::{draw, file, Rng};
use crate::map::grid::{Grid, Mask};
use crate::map::world::World;
use agcvg_shared::{Launch, ScenarioFile};
use std::f64::consts::PI;
use std::path::Path;

/// A kind of real-like site.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A winding river with a boat on its centreline.
    River,
    /// A noisy floor plan with a corridor-bound UGV.
    FloorPlan,
    /// Fields and a road network.
    Fields,
    /// A large lake and its shore.
    Lake,
}

impl Kind {
    /// Every kind, in the order the suite lists them.
    pub const ALL: [Kind; 4] = [Kind::River, Kind::FloorPlan, Kind::Fields, Kind::Lake];

    /// The kind's name, as map names start.
    pub fn name(self) -> &'static str {
        match self {
            Kind::River => "river",
            Kind::FloorPlan => "floorplan",
            Kind::Fields => "fields",
            Kind::Lake => "lake",
        }
    }
}

/// The masks and scenario of one real-like map, before it becomes a [`World`].
pub struct SiteMap {
    /// Scenario (regions named `uav.png`, `ugv.png`, `drive.png`).
    pub file: ScenarioFile,
    /// `M_a`.
    pub uav: Mask,
    /// `M_g`.
    pub ugv: Mask,
    /// Where the UGV may drive.
    pub drive: Mask,
}

impl SiteMap {
    /// The map as a world (the same checks as a scenario file gets).
    pub fn world(self) -> World {
        let name = self.file.name.clone();
        World::from_masks(
            self.file,
            Path::new(&name),
            self.uav,
            self.ugv,
            Some(self.drive),
        )
        .unwrap_or_else(|e| panic!("real-like map {name} is valid by construction: {e}"))
    }
}

/// The suite's base maps: three rivers (the third with a tributary), two floor plans, two farms,
/// the large lake.
pub fn suite() -> Vec<SiteMap> {
    vec![
        site(Kind::River, 1, "river-a"),
        site(Kind::River, 2, "river-b"),
        site(Kind::River, 3, "river-c"),
        site(Kind::FloorPlan, 1, "floorplan-a"),
        site(Kind::FloorPlan, 2, "floorplan-b"),
        site(Kind::Fields, 1, "fields-a"),
        site(Kind::Fields, 2, "fields-b"),
        base_lake(),
    ]
}

/// Variant `seed` of the suite: kinds in turn, each with its own seeded geometry and vehicles.
pub fn variant(seed: u64) -> SiteMap {
    let kind = Kind::ALL[(seed % 4) as usize];
    site(kind, 1000 + seed, &format!("{}-v{seed}", kind.name()))
}

/// A map of `kind` drawn from `seed`.
pub fn site(kind: Kind, seed: u64, name: &str) -> SiteMap {
    let mut rng = Rng(seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ kind as u64);
    match kind {
        Kind::River => river(&mut rng, name, seed % 3 == 0),
        Kind::FloorPlan => floor_plan(&mut rng, name),
        Kind::Fields => fields(&mut rng, name),
        Kind::Lake => lake(&mut rng, name, rng_resolution(seed)),
    }
}

fn rng_resolution(seed: u64) -> f64 {
    3.5 + (seed % 5) as f64 * 0.2
}

fn base_lake() -> SiteMap {
    let mut rng = Rng(0x1A4E);
    lake(&mut rng, "lake", 3.95)
}

fn scenario(
    name: &str,
    resolution: f64,
    uav: (f64, f64, f64, f64),
    ugv: (f64, f64),
    recharge: f64,
    launch: (f64, f64),
) -> ScenarioFile {
    let mut f = file(name, uav, ugv, recharge);
    f.map.resolution = Some(resolution);
    f.uav.region = "uav.png".into();
    f.ugv.region = "ugv.png".into();
    f.ugv.traversable = Some("drive.png".into());
    f.launch = Some(Launch {
        x: launch.0,
        y: launch.1,
    });
    f
}

fn river(rng: &mut Rng, name: &str, tributary: bool) -> SiteMap {
    let r = rng.range(2.0, 4.0);
    let grid = Grid {
        width: 1200,
        height: 400,
        resolution: r,
    };
    let (w, h) = grid.extent();
    let amp = rng.range(0.12, 0.22) * h;
    let lambda = rng.range(0.4, 0.7) * w;
    let (p1, p2, p3) = (
        rng.range(0.0, 2.0 * PI),
        rng.range(0.0, 2.0 * PI),
        rng.range(0.0, PI),
    );
    let width0 = rng.range(60.0, 130.0);
    let centre = move |x: f64| {
        h / 2.0
            + amp * (2.0 * PI * x / lambda + p1).sin()
            + 0.3 * amp * (2.0 * PI * x / (0.37 * lambda) + p2).sin()
    };
    let half =
        move |x: f64| width0 / 2.0 * (1.0 + 0.25 * (2.0 * PI * x / (0.8 * lambda) + p3).sin());
    let (x0, x1) = (0.02 * w, 0.98 * w);
    // A tributary from the main river's centre at x_t, running up and to the right.
    let x_t = 0.45 * w;
    let trib = move |x: f64, y: f64| -> Option<f64> {
        if !tributary || x < x_t {
            return None;
        }
        let yc = centre(x_t) + (x - x_t) * 0.8;
        (yc < h - 0.05 * h).then_some(y - yc)
    };
    let in_water = move |x: f64, y: f64, shrink: f64| {
        let main = x > x0 && x < x1 && (y - centre(x)).abs() < half(x) - shrink;
        main || trib(x, y).is_some_and(|d| d.abs() < 0.35 * width0 - shrink)
    };
    let on_strip = move |x: f64, y: f64| {
        let main = x > x0 + 5.0 && x < x1 - 5.0 && (y - centre(x)).abs() < 6.0;
        main || trib(x, y).is_some_and(|d| d.abs() < 6.0)
    };
    let uav = draw(grid, move |x, y| in_water(x, y, 0.0));
    let drive = draw(grid, move |x, y| in_water(x, y, 8.0));
    let ugv = draw(grid, move |x, y| on_strip(x, y) && in_water(x, y, 8.0));
    let launch = (x0 + 10.0, centre(x0 + 10.0));
    let fleet = Fleet {
        uav_footprint: (15.0, 25.0),
        uav_speed: (6.0, 10.0),
        takeoff: (10.0, 20.0),
        battery: (200.0, 400.0),
        recharge: (60.0, 300.0),
        ugv_speed: (1.5, 3.0),
        ugv_footprint: Footprint::Fixed(8.0),
    };
    fleet.site(rng, name, r, (uav, ugv, drive), launch)
}

fn floor_plan(rng: &mut Rng, name: &str) -> SiteMap {
    let r = 0.1;
    let grid = Grid {
        width: 1000,
        height: 600,
        resolution: r,
    };
    let (w, h) = grid.extent();
    let (b0, bx, by) = (1.0, w - 1.0, h - 1.0);
    let cw = rng.range(2.0, 2.4);
    let yc = rng.range(0.42, 0.52) * h;
    let xs: Vec<f64> = (1..=3)
        .map(|k| k as f64 * w / 4.0 + rng.range(-6.0, 6.0))
        .collect();
    let corridor = {
        let xs = xs.clone();
        move |x: f64, y: f64| {
            let inside = x > b0 + 0.2 && x < bx - 0.2 && y > b0 + 0.2 && y < by - 0.2;
            inside && ((y >= yc && y < yc + cw) || xs.iter().any(|&xv| x >= xv && x < xv + cw))
        }
    };
    // Room walls: every few metres along x, in each block above and below the main corridor.
    let mut walls_x: Vec<f64> = Vec::new();
    let mut x = b0;
    while x < bx {
        x += rng.range(6.0, 12.0);
        walls_x.push(x);
    }
    let depth_split = rng.range(0.4, 0.6);
    let door = |rng: &mut Rng| rng.range(0.0, 1.0);
    let doors: Vec<f64> = (0..walls_x.len() * 2 + 2).map(|_| door(rng)).collect();
    let wall_t = 0.2;
    let floor = {
        let corridor = corridor.clone();
        let walls_x = walls_x.clone();
        move |x: f64, y: f64| {
            if x <= b0 || x >= bx || y <= b0 || y >= by {
                return false;
            }
            if corridor(x, y) {
                return true;
            }
            // Walls around the corridors, with a 1 m door into every room.
            let near_corridor =
                (y >= yc - wall_t && y < yc) || (y >= yc + cw && y < yc + cw + wall_t);
            let k = walls_x.partition_point(|&wx| wx < x);
            let room_lo = if k == 0 { b0 } else { walls_x[k - 1] };
            let door_at = room_lo + 1.0 + doors[k] * 3.0;
            if near_corridor && !(x > door_at && x < door_at + 1.0) {
                return false;
            }
            if walls_x.iter().any(|&wx| x >= wx && x < wx + wall_t) {
                return false;
            }
            // A wall splitting the deep blocks into two rows of rooms, with its own door.
            let split_y = if y > yc {
                yc + cw + depth_split * (by - yc - cw)
            } else {
                b0 + depth_split * (yc - b0)
            };
            let d2 = room_lo + 1.5 + doors[k + walls_x.len()] * 3.0;
            if y >= split_y && y < split_y + wall_t && !(x > d2 && x < d2 + 1.0) {
                return false;
            }
            true
        }
    };
    let mut uav = draw(grid, &floor);
    let mut drive = draw(grid, &corridor);
    // Scanner noise: small holes in the rooms, ragged edges everywhere.
    let holes = 400 + rng.next() % 600;
    for _ in 0..holes {
        let (cx, cy) = (rng.range(0.0, w), rng.range(0.0, h));
        let rad = rng.range(0.05, 0.25);
        if corridor(cx, cy) {
            continue;
        }
        stamp(&mut uav, cx, cy, rad, false);
    }
    ragged(&mut uav, rng, 0.25);
    ragged(&mut drive, rng, 0.15);
    let launch = (b0 + 1.5, yc + cw / 2.0);
    let drive = largest_component(&drive.and(&uav), launch);
    let ugv = drive.clone();
    let fleet = Fleet {
        uav_footprint: (1.5, 2.5),
        uav_speed: (1.2, 2.0),
        takeoff: (3.0, 6.0),
        battery: (80.0, 150.0),
        recharge: (30.0, 120.0),
        ugv_speed: (0.4, 0.8),
        ugv_footprint: Footprint::Drawn(0.8, 1.2),
    };
    fleet.site(rng, name, r, (uav, ugv, drive), launch)
}

fn fields(rng: &mut Rng, name: &str) -> SiteMap {
    let r = 1.0;
    let grid = Grid {
        width: 1200,
        height: 900,
        resolution: r,
    };
    let (w, h) = grid.extent();
    let theta = rng.range(0.0, 40.0).to_radians();
    let (s, c) = theta.sin_cos();
    let (su, sv) = (rng.range(180.0, 320.0), rng.range(180.0, 320.0));
    let (ou, ov) = (rng.range(0.0, su), rng.range(0.0, sv));
    let road_w = rng.range(5.0, 7.0);
    let woods: Vec<(f64, f64, f64)> = (0..1 + rng.next() % 3)
        .map(|_| {
            (
                rng.range(0.15, 0.85) * w,
                rng.range(0.15, 0.85) * h,
                rng.range(30.0, 70.0),
            )
        })
        .collect();
    let margin = 10.0;
    let road = move |x: f64, y: f64| {
        let perimeter = (x > margin && x < margin + road_w)
            || (x > w - margin - road_w && x < w - margin)
            || (y > margin && y < margin + road_w)
            || (y > h - margin - road_w && y < h - margin);
        let within = x > margin && x < w - margin && y > margin && y < h - margin;
        let u = c * x + s * y - ou;
        let v = -s * x + c * y - ov;
        let grid_road = u.rem_euclid(su) < road_w || v.rem_euclid(sv) < road_w;
        within && (perimeter || grid_road)
    };
    let wood = {
        let woods = woods.clone();
        move |x: f64, y: f64| {
            woods
                .iter()
                .any(|&(cx, cy, rr)| (x - cx).powi(2) + (y - cy).powi(2) < rr * rr)
        }
    };
    let inner = move |x: f64, y: f64| x > margin && x < w - margin && y > margin && y < h - margin;
    let uav = draw(grid, |x, y| inner(x, y) && !road(x, y) && !wood(x, y));
    let drive = draw(grid, move |x, y| road(x, y) && !wood(x, y));
    let drive = largest_component(&drive, (margin + road_w / 2.0, margin + road_w / 2.0));
    let ugv = drive.clone();
    let launch = (margin + road_w / 2.0, margin + road_w / 2.0);
    let fleet = Fleet {
        uav_footprint: (20.0, 30.0),
        uav_speed: (8.0, 12.0),
        takeoff: (15.0, 25.0),
        battery: (300.0, 600.0),
        recharge: (120.0, 600.0),
        ugv_speed: (2.0, 4.0),
        ugv_footprint: Footprint::Fixed(6.0),
    };
    fleet.site(rng, name, r, (uav, ugv, drive), launch)
}

fn lake(rng: &mut Rng, name: &str, r: f64) -> SiteMap {
    let grid = Grid {
        width: 780,
        height: 558,
        resolution: r,
    };
    let (w, h) = grid.extent();
    let (cx, cy) = (w / 2.0, h / 2.0);
    let (ax, ay) = (0.42 * w, 0.40 * h);
    let (a, b, cph) = (
        rng.range(0.0, 2.0 * PI),
        rng.range(0.0, 2.0 * PI),
        rng.range(0.0, 2.0 * PI),
    );
    let wobble = move |phi: f64| {
        1.0 + 0.08 * (3.0 * phi + a).sin()
            + 0.05 * (5.0 * phi + b).sin()
            + 0.03 * (9.0 * phi + cph).sin()
    };
    // Distance-like measure: < 1 inside the lake; `grow` metres of shore added outside.
    let level = move |x: f64, y: f64, grow: f64| {
        let (dx, dy) = (x - cx, y - cy);
        let phi = dy.atan2(dx);
        let k = wobble(phi);
        (dx / ((ax + grow) * k)).powi(2) + (dy / ((ay + grow) * k)).powi(2)
    };
    let islands: Vec<(f64, f64, f64)> = (0..1 + rng.next() % 3)
        .map(|_| {
            (
                cx + rng.range(-0.5, 0.5) * ax,
                cy + rng.range(-0.5, 0.5) * ay,
                rng.range(40.0, 90.0),
            )
        })
        .collect();
    let island = move |x: f64, y: f64| {
        islands
            .iter()
            .any(|&(ix, iy, rr)| (x - ix).powi(2) + (y - iy).powi(2) < rr * rr)
    };
    let water = move |x: f64, y: f64| level(x, y, 0.0) < 1.0 && !island(x, y);
    let shore = move |x: f64, y: f64| level(x, y, 0.0) >= 1.0 && level(x, y, 45.0) < 1.0;
    let uav = draw(grid, water);
    let ugv = draw(grid, shore);
    let drive = draw(grid, move |x, y| level(x, y, 0.0) >= 1.0);
    // Launch on the shore ring, west of the lake.
    let mut lx = cx;
    while level(lx, cy, 0.0) < 1.0 && lx > 0.0 {
        lx -= 1.0;
    }
    let launch = (lx - 15.0, cy);
    let fleet = Fleet {
        uav_footprint: (13.0, 17.0),
        uav_speed: (9.5, 12.0),
        takeoff: (12.0, 18.0),
        battery: (320.0, 420.0),
        recharge: (120.0, 300.0),
        ugv_speed: (1.5, 3.0),
        ugv_footprint: Footprint::Drawn(10.0, 15.0),
    };
    fleet.site(rng, name, r, (uav, ugv, drive), launch)
}

/// The UGV's footprint: fixed by the site (a road, a boat's swath) or drawn.
enum Footprint {
    Fixed(f64),
    Drawn(f64, f64),
}

/// The ranges a site draws its vehicles from, in this order (the maps depend on it).
struct Fleet {
    uav_footprint: (f64, f64),
    uav_speed: (f64, f64),
    takeoff: (f64, f64),
    battery: (f64, f64),
    /// Half the sites swap batteries (0), the others recharge in a time from this range.
    recharge: (f64, f64),
    ugv_speed: (f64, f64),
    ugv_footprint: Footprint,
}

impl Fleet {
    fn site(
        self,
        rng: &mut Rng,
        name: &str,
        r: f64,
        (uav, ugv, drive): (Mask, Mask, Mask),
        launch: (f64, f64),
    ) -> SiteMap {
        let mut draw = |(lo, hi): (f64, f64)| rng.range(lo, hi);
        let fa = draw(self.uav_footprint);
        let va = draw(self.uav_speed);
        let t_off = draw(self.takeoff);
        let battery = draw(self.battery);
        let recharge = if rng.next() % 2 == 0 {
            0.0
        } else {
            rng.range(self.recharge.0, self.recharge.1)
        };
        let vg = rng.range(self.ugv_speed.0, self.ugv_speed.1);
        let fg = match self.ugv_footprint {
            Footprint::Fixed(f) => f,
            Footprint::Drawn(lo, hi) => rng.range(lo, hi),
        };
        let file = scenario(
            name,
            r,
            (fa, va, battery, t_off),
            (fg, vg),
            recharge,
            launch,
        );
        SiteMap {
            file,
            uav,
            ugv,
            drive,
        }
    }
}

/// Sets (or clears) a disc of pixels.
fn stamp(m: &mut Mask, cx: f64, cy: f64, rad: f64, v: bool) {
    let g = m.grid;
    let r = g.resolution;
    let (i0, i1) = (
        ((cx - rad) / r).floor().max(0.0) as usize,
        ((cx + rad) / r).ceil() as usize,
    );
    let (j0, j1) = (
        ((cy - rad) / r).floor().max(0.0) as usize,
        ((cy + rad) / r).ceil() as usize,
    );
    for j in j0..j1.min(g.height) {
        for i in i0..i1.min(g.width) {
            if g.center(i, j).dist(agcvg_shared::Point::new(cx, cy)) <= rad.max(0.5 * r) {
                m.set(i, j, v);
            }
        }
    }
}

/// Flips boundary pixels at random: a scan's ragged edges.
fn ragged(m: &mut Mask, rng: &mut Rng, p: f64) {
    let g = m.grid;
    let orig = m.clone();
    for j in 1..g.height - 1 {
        for i in 1..g.width - 1 {
            let v = orig.get(i, j);
            let edge = orig.get(i + 1, j) != v
                || orig.get(i - 1, j) != v
                || orig.get(i, j + 1) != v
                || orig.get(i, j - 1) != v;
            if edge && rng.range(0.0, 1.0) < p {
                m.set(i, j, !v);
            }
        }
    }
}

/// The 4-connected part of `m` holding (or nearest to) the point `p`.
fn largest_component(m: &Mask, p: (f64, f64)) -> Mask {
    let g = m.grid;
    let (mut i, mut j) = g
        .pixel_of(agcvg_shared::Point::new(p.0, p.1))
        .unwrap_or((0, 0));
    if !m.get(i, j) {
        // The nearest set pixel along the diagonal.
        while (i + 1 < g.width && j + 1 < g.height) && !m.get(i, j) {
            i += 1;
            j += 1;
        }
    }
    m.component_of(i, j)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_base_map_loads_as_a_world() {
        for s in suite() {
            let name = s.file.name.clone();
            let w = s.world();
            assert!(w.uav_region.count() > 1000, "{name}");
            assert!(w.ugv_work().count() > 100, "{name}");
        }
    }

    #[test]
    fn variants_are_deterministic() {
        let a = variant(7);
        let b = variant(7);
        assert_eq!(a.uav, b.uav);
        assert_eq!(a.file, b.file);
    }
}
