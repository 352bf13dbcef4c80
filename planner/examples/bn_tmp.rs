use agcvg_planner::{bottleneck, best_coverage_path, Coverer, SWEEP_ANGLES, World, ArcPath};
fn main() {
    let w = World::load(std::env::args().nth(1).unwrap()).unwrap();
    let t0 = std::time::Instant::now();
    let f = &w.file;
    let uav = best_coverage_path(&w.uav_sweep_region(), f.uav.footprint, &Coverer::Uav, w.launch, &SWEEP_ANGLES).unwrap();
    let ugv = best_coverage_path(&w.ugv_work(), f.ugv.footprint, &Coverer::Ugv{traversable:&w.traversable, launch: w.launch}, w.launch, &SWEEP_ANGLES).unwrap();
    let a = ArcPath::new(uav.path.densified(f.uav.footprint));
    let g = ArcPath::new(ugv.path.densified(f.ugv.footprint));
    eprintln!("paths {:?} na={} ng={}", t0.elapsed(), a.path.points.len(), g.path.points.len());
    let t0 = std::time::Instant::now();
    let b = bottleneck(&a.path.points, &g.path.points);
    eprintln!("bottleneck {:?} {:?}", t0.elapsed(), b);
}
