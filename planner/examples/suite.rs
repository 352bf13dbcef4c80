//! The real-like suite (`agcvg_planner::synthetic::suite`): plans every map with every method and
//! prints, per map and method, refusals, planning time, overhead, makespan, path / ideal for both
//! vehicles, the most sorties flown from one point and the mean UAV transit per sortie; then the
//! mean overhead reduction against `greedy`. With `--variants N`, N seeded variants are planned
//! too and summarised (refusals, invalid plans, agcvg+ dominance).
//!
//! ```sh
//! cargo run --release -p agcvg-planner --example suite                  # the base maps
//! cargo run --release -p agcvg-planner --example suite -- --variants 200
//! cargo run --release -p agcvg-planner --example suite -- --write suite  # scenario folders
//! cargo run --release -p agcvg-planner --example suite -- --only lake
//! ```

use agcvg_planner::synthetic::suite::{suite, variant, SiteMap};
use agcvg_planner::{validate, Method, PlanOptions, Prepared, ValidateOptions, World};
use agcvg_shared::{Mode, Plan, VehicleKind};
use std::time::Instant;

struct Row {
    map: String,
    method: Method,
    result: Result<Measure, String>,
}

struct Measure {
    ms: f64,
    overhead: f64,
    makespan: f64,
    uav_ratio: f64,
    ugv_ratio: f64,
    fan: usize,
    transit: f64,
    sorties: usize,
    valid: bool,
}

/// The most take-offs from one point (to 0.5 m).
fn fan(plan: &Plan) -> usize {
    let uav = plan.vehicle(VehicleKind::Uav).expect("uav");
    let mut pts: Vec<(i64, i64)> = uav
        .track
        .iter()
        .filter(|p| p.mode == Mode::Takeoff)
        .map(|p| ((p.x * 2.0).round() as i64, (p.y * 2.0).round() as i64))
        .collect();
    pts.sort_unstable();
    let mut best = 0;
    let mut k = 0;
    while k < pts.len() {
        let e = pts[k..].iter().take_while(|q| **q == pts[k]).count();
        best = best.max(e);
        k += e;
    }
    best
}

fn measure(world: &World, method: Method) -> Result<Measure, String> {
    let t0 = Instant::now();
    let prep = Prepared::new(world, &PlanOptions::default()).map_err(|e| e.to_string())?;
    let plan = prep.plan(method).map_err(|e| e.to_string())?;
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    let report = validate(&plan, world, ValidateOptions::default());
    if let Ok(dir) = std::env::var("SUITE_DUMP") {
        let name = format!("{dir}/{}-{}.json", world.file.name, method.name());
        std::fs::write(&name, serde_json::to_string(&plan).expect("plan as JSON")).expect("dump");
        for v in report.violations.iter().take(3) {
            eprintln!("{name}: {v}");
        }
    }
    let r2 = world.grid.resolution * world.grid.resolution;
    let f = &world.file;
    let ideal_a = world.uav_region.count() as f64 * r2 / f.uav.footprint;
    let ideal_g = world.ugv_work().count() as f64 * r2 / f.ugv.footprint;
    let m = &plan.metrics;
    Ok(Measure {
        ms,
        overhead: m.overhead,
        makespan: m.makespan,
        uav_ratio: prep.uav_path.length() / ideal_a,
        ugv_ratio: prep.ugv_path.length() / ideal_g,
        fan: fan(&plan),
        transit: (m.uav_length - m.uav_coverage_length) / m.sorties.max(1) as f64,
        sorties: m.sorties,
        valid: report.violations.is_empty(),
    })
}

fn run(site: SiteMap) -> Vec<Row> {
    let name = site.file.name.clone();
    let world = site.world();
    Method::ALL
        .into_iter()
        .map(|method| Row {
            map: name.clone(),
            method,
            result: measure(&world, method),
        })
        .collect()
}

fn print(rows: &[Row]) {
    println!(
        "| map | method | refused | ms | overhead | makespan s | UAV path/ideal | UGV path/ideal | sorties | most from one point | transit/sortie m | valid |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in rows {
        match &r.result {
            Ok(m) => println!(
                "| {} | {} | no | {:.0} | {:.1}% | {:.0} | {:.2} | {:.2} | {} | {} | {:.0} | {} |",
                r.map,
                r.method.name(),
                m.ms,
                100.0 * m.overhead,
                m.makespan,
                m.uav_ratio,
                m.ugv_ratio,
                m.sorties,
                m.fan,
                m.transit,
                if m.valid { "yes" } else { "NO" }
            ),
            Err(e) => println!(
                "| {} | {} | {} | | | | | | | | | |",
                r.map,
                r.method.name(),
                e
            ),
        }
    }
}

fn get<'a>(rows: &'a [Row], map: &str, method: Method) -> Option<&'a Measure> {
    rows.iter()
        .find(|r| r.map == map && r.method == method)
        .and_then(|r| r.result.as_ref().ok())
}

/// Mean overhead reduction against greedy, and agcvg+'s dominance count.
fn summary(rows: &[Row]) {
    let mut maps: Vec<&str> = rows.iter().map(|r| r.map.as_str()).collect();
    maps.dedup();
    let mut red = [Vec::new(), Vec::new()];
    let (mut refusals, mut false_refusals, mut invalid, mut dominated, mut slow) = (0, 0, 0, 0, 0);
    let mut worst_ratio: f64 = 0.0;
    for map in &maps {
        let any = Method::ALL.iter().any(|&m| get(rows, map, m).is_some());
        for r in rows.iter().filter(|r| r.map == *map) {
            match &r.result {
                Err(_) => {
                    refusals += 1;
                    if any {
                        false_refusals += 1;
                    }
                }
                Ok(m) => {
                    invalid += usize::from(!m.valid);
                    slow += usize::from(m.ms > 5000.0);
                    worst_ratio = worst_ratio.max(m.uav_ratio);
                }
            }
        }
        let g = get(rows, map, Method::Greedy);
        for (k, method) in [Method::Agcvg, Method::AgcvgPlus].into_iter().enumerate() {
            if let (Some(g), Some(m)) = (g, get(rows, map, method)) {
                if g.overhead > 0.0 {
                    red[k].push(1.0 - m.overhead / g.overhead);
                }
            }
        }
        if let Some(p) = get(rows, map, Method::AgcvgPlus) {
            let beaten = [Method::Agcvg, Method::Greedy].iter().any(|&o| {
                get(rows, map, o).is_some_and(|q| {
                    q.overhead < p.overhead - 1e-9 || q.makespan < p.makespan - 1e-6
                })
            });
            dominated += usize::from(beaten);
        }
    }
    let mean = |v: &Vec<f64>| 100.0 * v.iter().sum::<f64>() / v.len().max(1) as f64;
    println!(
        "\n{} maps: {refusals} refusals ({false_refusals} false), {invalid} invalid plans, {slow} plans over 5 s, agcvg+ beaten by agcvg or greedy on {dominated}; worst UAV path/ideal {worst_ratio:.2}",
        maps.len()
    );
    println!(
        "mean overhead reduction against greedy: agcvg {:.1}%, agcvg+ {:.1}%",
        mean(&red[0]),
        mean(&red[1])
    );
}

fn write(dir: &std::path::Path, site: &SiteMap) {
    let d = dir.join(&site.file.name);
    std::fs::create_dir_all(&d).expect("create folder");
    for (name, m) in [
        ("uav.png", &site.uav),
        ("ugv.png", &site.ugv),
        ("drive.png", &site.drive),
    ] {
        let g = m.grid;
        let img = image::GrayImage::from_fn(g.width as u32, g.height as u32, |col, row| {
            let j = g.height - 1 - row as usize;
            image::Luma([if m.get(col as usize, j) { 255 } else { 0 }])
        });
        img.save(d.join(name)).expect("write mask");
    }
    let toml = toml::to_string(&site.file).expect("scenario as TOML");
    std::fs::write(d.join("scenario.toml"), toml).expect("write scenario");
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let flag = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|k| args.get(k + 1))
            .cloned()
    };
    let variants: u64 = flag("--variants").map_or(0, |v| v.parse().expect("--variants N"));
    let only = flag("--only");
    if let Some(dir) = flag("--write") {
        for s in suite() {
            write(std::path::Path::new(&dir), &s);
        }
        eprintln!("wrote the suite's scenario folders under {dir}");
        return;
    }
    let keep = |s: &SiteMap| {
        only.as_ref()
            .is_none_or(|o| s.file.name.contains(o.as_str()))
    };
    let mut rows = Vec::new();
    for s in suite().into_iter().filter(keep) {
        eprintln!("planning {}", s.file.name);
        rows.extend(run(s));
    }
    print(&rows);
    summary(&rows);
    if variants > 0 {
        let mut vrows = Vec::new();
        for seed in 0..variants {
            let s = variant(seed);
            if !keep(&s) {
                continue;
            }
            eprintln!("planning {}", s.file.name);
            vrows.extend(run(s));
        }
        println!("\nvariants:");
        print(&vrows);
        summary(&vrows);
    }
}
