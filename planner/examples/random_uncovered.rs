//! Draws a seeded random map (`synthetic::random_world`) and what a plan leaves uncovered of one
//! vehicle's region (a debugging aid):
//! `cargo run --release -p agcvg-planner --example random_uncovered -- SEED SIDE [uav|ugv] [METHOD]`.
//! `X` a pixel of the region left uncovered, `.` covered, `o` a vertex of the path on the region,
//! `,` swept outside the region, `#` ground the UGV may not drive on, `~` the other region.
use agcvg_planner::synthetic::random_world;
use agcvg_planner::{Method, PlanOptions, Prepared, Sweep};
use agcvg_shared::{Mode, VehicleKind};

fn main() {
    if std::env::var("RUST_LOG").is_ok() {
        tracing_subscriber::fmt()
            .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
            .with_writer(std::io::stderr)
            .init();
    }
    let args: Vec<String> = std::env::args().collect();
    let seed: u64 = args[1].parse().expect("seed");
    let side: usize = args[2].parse().expect("side");
    let kind = match args.get(3).map(String::as_str) {
        Some("uav") => VehicleKind::Uav,
        _ => VehicleKind::Ugv,
    };
    let method: Method = args
        .get(4)
        .map(|s| s.parse().expect("method"))
        .unwrap_or(Method::Agcvg);
    let world = random_world(seed, side).expect("world");
    let prep = Prepared::new(&world, &PlanOptions::default()).expect("prepared");
    let p = prep.plan(method).expect("plan");
    let (region, other, fp) = match kind {
        VehicleKind::Uav => (
            &world.uav_region,
            &world.ugv_region,
            world.file.uav.footprint,
        ),
        VehicleKind::Ugv => (
            &world.ugv_region,
            &world.uav_region,
            world.file.ugv.footprint,
        ),
    };
    println!("resolution {} footprint {fp}", world.grid.resolution);
    let track = &p.vehicle(kind).expect("the vehicle").track;
    let mut s = Sweep::new(world.grid);
    for w in track.windows(2) {
        if w[0].mode == Mode::Cover {
            s.segment(w[0].pos(), w[1].pos(), fp / 2.0);
        }
    }
    let seen = s.mask();
    let on_track: std::collections::BTreeSet<(usize, usize)> = track
        .iter()
        .filter_map(|t| world.grid.pixel_of(t.pos()))
        .collect();
    for j in (0..world.grid.height).rev() {
        let line: String = (0..world.grid.width)
            .map(
                |i| match (region.get(i, j), seen.get(i, j), on_track.contains(&(i, j))) {
                    (true, false, _) => 'X',
                    (_, _, true) => 'o',
                    (true, true, _) => '.',
                    (false, true, _) => ',',
                    (false, false, _)
                        if kind == VehicleKind::Ugv && !world.traversable.get(i, j) =>
                    {
                        '#'
                    }
                    (false, false, _) if other.get(i, j) => '~',
                    _ => ' ',
                },
            )
            .collect();
        println!("{line}");
    }
    println!("coverage {:.4}", s.ratio(region));
    if std::env::var("TRACK").is_ok() {
        for w in track.windows(2) {
            println!(
                "{:?} ({:.15},{:.15}) -> ({:.15},{:.15}) t {:.1}",
                w[0].mode, w[0].x, w[0].y, w[1].x, w[1].y, w[0].t
            );
        }
        for j in (0..world.grid.height).rev() {
            let line: String = (0..world.grid.width)
                .map(|i| {
                    if world.traversable.get(i, j) {
                        '.'
                    } else {
                        '#'
                    }
                })
                .collect();
            println!("traversable {j:>3} {line}");
        }
        for j in 0..world.grid.height {
            for i in 0..world.grid.width {
                if region.get(i, j) && !seen.get(i, j) {
                    let c = world.grid.center(i, j);
                    println!("missed ({i},{j}) at ({:.2},{:.2})", c.x, c.y);
                }
            }
        }
    }
}
