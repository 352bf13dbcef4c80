//! Lists where a plan leaves pixels of a region uncovered (a debugging aid).
//! `cargo run --release -p agcvg-planner --example uncovered -- SCENARIO [agcvg|greedy]`
use agcvg_planner::{plan, Method, Sweep, World};
use agcvg_shared::{Mode, VehicleKind};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let world = World::load(&args[1]).expect("scenario");
    let method: Method = args
        .get(2)
        .map(|s| s.parse().expect("method"))
        .unwrap_or(Method::Agcvg);
    let p = plan(&world, method).expect("plan");
    for (kind, region, fp) in [
        (
            VehicleKind::Uav,
            &world.uav_region,
            world.file.uav.footprint,
        ),
        (
            VehicleKind::Ugv,
            &world.ugv_region,
            world.file.ugv.footprint,
        ),
    ] {
        let track = &p.vehicle(kind).unwrap().track;
        let mut s = Sweep::new(world.grid);
        for w in track.windows(2) {
            if w[0].mode == Mode::Cover {
                s.segment(w[0].pos(), w[1].pos(), fp / 2.0);
            }
        }
        let seen = s.mask();
        let mut missed = Vec::new();
        for j in 0..world.grid.height {
            for i in 0..world.grid.width {
                if region.get(i, j) && !seen.get(i, j) {
                    missed.push(world.grid.center(i, j));
                }
            }
        }
        println!(
            "{kind:?}: {} of {} pixels missed ({:.3}%)",
            missed.len(),
            region.count(),
            s.ratio(region) * 100.0
        );
        for m in missed.iter().step_by((missed.len() / 25).max(1)) {
            println!("  ({:.1}, {:.1})", m.x, m.y);
        }
    }
}
