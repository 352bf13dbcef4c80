//! Criterion benchmarks of each planning stage and of planning end to end, on the synthetic farm
//! (the fixture of the scaling test) at 500, 1000 and 2000 pixels a side, on shipped maps, on the
//! real-like suite, and of rendezvous planning against the number of sorties (50 to 400).
//! Run with `cargo bench -p agcvg-planner`.

use agcvg_planner::synthetic::suite::suite;
use agcvg_planner::synthetic::{farm, long_field};
use agcvg_planner::{
    assign, best_coverage_path, bottleneck, cut, decompose, lower_bound, Coverer, Method,
    PlanOptions, Prepared, Sampling, World, SWEEP_ANGLES,
};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::hint::black_box;

fn stages(c: &mut Criterion) {
    let world = farm(2000);
    let prep = Prepared::new(&world, &PlanOptions::default()).expect("farm plans");
    let mut g = c.benchmark_group("stage/farm-2000");
    g.sample_size(10);
    g.bench_function("decomposition (uav, one angle)", |b| {
        b.iter(|| decompose(black_box(&world.uav_region), 0.3, Sampling::Dilate))
    });
    g.bench_function("coverage path (uav, angle search)", |b| {
        b.iter(|| {
            best_coverage_path(
                &world.uav_region,
                40.0,
                &Coverer::Uav,
                world.launch,
                &SWEEP_ANGLES,
            )
        })
    });
    let work = world.ugv_work();
    g.bench_function("coverage path (ugv, angle search)", |b| {
        b.iter(|| {
            let cov = Coverer::Ugv {
                traversable: &world.traversable,
                launch: Some(world.launch),
            };
            best_coverage_path(&work, 10.0, &cov, world.launch, &SWEEP_ANGLES)
        })
    });
    g.bench_function("t_max (bottleneck matching)", |b| {
        b.iter(|| bottleneck(&prep.uav_path.path.points, &prep.ugv_path.path.points))
    });
    let budget = prep.cluster_budget().unwrap() * prep.model.uav_speed;
    g.bench_function("clustering (cut and slice pi_a')", |b| {
        b.iter(|| {
            let cuts = cut(prep.uav_path.length(), budget);
            cuts.windows(2)
                .map(|w| prep.uav_path.slice(w[0], w[1]).points.len())
                .sum::<usize>()
        })
    });
    let cuts = cut(prep.uav_path.length(), budget);
    let legs = prep.legs();
    let (k_a, k_g) = (cuts.len() - 1, legs.len() - 1);
    let cols = k_a.max(k_g);
    let cost: Vec<f64> = (0..k_a)
        .flat_map(|i| {
            let end = prep.uav_path.point_at(cuts[i + 1]);
            let prep = &prep;
            let legs = &legs;
            (0..cols).map(move |j| end.dist(prep.ugv_path.point_at(legs[(j + 1).min(k_g)])))
        })
        .collect();
    g.bench_function(
        BenchmarkId::new("matching (hungarian)", format!("{k_a}x{cols}")),
        |b| b.iter(|| assign(black_box(&cost), k_a, cols)),
    );
    g.bench_function("schedule and repairs (agcvg steps 3-6)", |b| {
        b.iter(|| prep.plan(Method::Agcvg).unwrap())
    });
    g.bench_function("greedy baseline (steps 3-6)", |b| {
        b.iter(|| prep.plan(Method::Greedy).unwrap())
    });
    g.bench_function("agcvg+ (steps 3-6, every candidate)", |b| {
        b.iter(|| prep.plan(Method::AgcvgPlus).unwrap())
    });
    g.bench_function("lower bound", |b| b.iter(|| lower_bound(prep.paths())));
    g.finish();
}

fn end_to_end(c: &mut Criterion) {
    let mut g = c.benchmark_group("end-to-end/farm");
    g.sample_size(10);
    for side in [500usize, 1000, 2000] {
        let world = farm(side);
        for m in [Method::Agcvg, Method::AgcvgPlus] {
            g.bench_function(BenchmarkId::new(m.name(), side), |b| {
                b.iter(|| {
                    Prepared::new(&world, &PlanOptions::default())
                        .unwrap()
                        .plan(m)
                        .unwrap()
                })
            });
        }
    }
    g.finish();
    let mut g = c.benchmark_group("end-to-end/scenario");
    g.sample_size(10);
    for name in ["orchard", "satellite"] {
        let path = format!(
            "{}/../scenarios/{name}/scenario.toml",
            env!("CARGO_MANIFEST_DIR")
        );
        let world = World::load(&path).unwrap();
        g.bench_function(name, |b| {
            b.iter(|| agcvg_planner::plan(&world, Method::Agcvg).unwrap())
        });
    }
    g.finish();
}

/// Rendezvous planning (everything after the coverage paths and `t_max`) as the number of
/// sorties grows: each method should grow about linearly.
fn growth(c: &mut Criterion) {
    let mut g = c.benchmark_group("rendezvous/sorties");
    g.sample_size(10);
    for n in [50usize, 100, 200, 400] {
        let world = long_field(n);
        let prep = Prepared::new(&world, &PlanOptions::default()).expect("the field plans");
        for m in Method::ALL {
            g.bench_function(BenchmarkId::new(m.name(), n), |b| {
                b.iter(|| prep.plan(m).unwrap())
            });
        }
    }
    g.finish();
}

/// Every method end to end on the real-like suite (coverage paths included), one core.
fn real_like(c: &mut Criterion) {
    let mut g = c.benchmark_group("end-to-end/real-like");
    g.sample_size(10);
    for site in suite() {
        let name = site.file.name.clone();
        let world = site.world();
        for m in Method::ALL {
            g.bench_function(BenchmarkId::new(m.name(), &name), |b| {
                b.iter(|| {
                    Prepared::new(&world, &PlanOptions::default())
                        .unwrap()
                        .plan(m)
                        .unwrap()
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, stages, end_to_end, growth, real_like);
criterion_main!(benches);
