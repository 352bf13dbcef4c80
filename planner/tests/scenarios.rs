//! Every shipped scenario, planned by every method, passes the validator with full coverage, and
//! planning is deterministic.

use agcvg_planner::{validate, Method, PlanOptions, Prepared, ValidateOptions, World};
use std::path::PathBuf;

fn scenario_files() -> Vec<PathBuf> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&root)
        .expect("scenarios folder")
        .filter_map(|e| {
            let p = e.ok()?.path().join("scenario.toml");
            p.is_file().then_some(p)
        })
        .collect();
    files.sort();
    files
}

/// One check per scenario: every method plans, validates and covers at least 99% of each region;
/// the lower bounds lie below every plan. Returns (overhead, makespan) per method.
fn check(path: &PathBuf) -> Vec<(f64, f64)> {
    let world = World::load(path).unwrap_or_else(|e| panic!("{e}"));
    let prep = Prepared::new(&world, &PlanOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let lb = prep.lower_bound();
    let mut out = Vec::new();
    for m in Method::ALL {
        let plan = prep
            .plan(m)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let report = validate(&plan, &world, ValidateOptions::default());
        assert!(
            report.is_valid(),
            "{} / {}: {:?}",
            world.file.name,
            m.name(),
            report.violations
        );
        assert!(report.metrics.uav_coverage >= 0.99 && report.metrics.ugv_coverage >= 0.99);
        // Every landing ends in a docked point, even when the next take-off follows at once.
        let uav = &plan.vehicles[0].track;
        for k in 0..uav.len().saturating_sub(1) {
            if uav[k].mode == agcvg_shared::Mode::Landing {
                assert_eq!(
                    uav[k + 1].mode,
                    agcvg_shared::Mode::Docked,
                    "{} / {}: point {}",
                    world.file.name,
                    m.name(),
                    k + 1
                );
            }
        }
        let (o, mk) = (plan.metrics.overhead, plan.metrics.makespan);
        assert!(
            lb.overhead <= o + 1e-12,
            "{}: bound {lb:?} above {o}",
            m.name()
        );
        assert!(
            lb.makespan <= mk + 1e-6,
            "{}: bound {lb:?} above {mk}",
            m.name()
        );
        assert!(lb.sorties <= plan.metrics.sorties);
        // Every plan reports its bounds, hence its optimality gap.
        assert_eq!(plan.metrics.overhead_lower_bound, Some(lb.overhead));
        let (g_o, g_m) = plan.metrics.gaps().unwrap();
        assert!((0.0..=1.0).contains(&g_o) && (0.0..=1.0).contains(&g_m));
        out.push((o, mk));
    }
    out
}

/// The suite must hold the paper's variety: at least 11 scenarios.
#[test]
fn at_least_eleven_scenarios_ship() {
    assert!(scenario_files().len() >= 11, "{:?}", scenario_files());
}

/// The contract: no plan that breaks the model ever leaves the planner, on any shipped map; and
/// the measured claims: AG-Cvg beats greedy on average, agcvg+ is never worse than AG-Cvg and at
/// least 30% below greedy on average.
#[test]
fn every_shipped_scenario_plans_valid_for_every_method() {
    let (mut agcvg, mut greedy, mut plus) = (Vec::new(), Vec::new(), Vec::new());
    for f in scenario_files() {
        let r = check(&f);
        let [a, g, p] = [r[0], r[1], r[2]];
        assert!(
            p.0 <= a.0 + 1e-12,
            "{}: agcvg+ overhead {} > agcvg {}",
            f.display(),
            p.0,
            a.0
        );
        assert!(
            p.1 <= a.1 + 1e-9,
            "{}: agcvg+ makespan {} > agcvg {}",
            f.display(),
            p.1,
            a.1
        );
        agcvg.push(a.0);
        greedy.push(g.0);
        plus.push(p.0);
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (a, g, p) = (mean(&agcvg), mean(&greedy), mean(&plus));
    assert!(a < g, "agcvg {a:.4} vs greedy {g:.4}");
    assert!(p <= 0.7 * g, "agcvg+ {p:.4} is not 30% below greedy {g:.4}");
}

/// The paper's field trials: batteries set for at least three and four rendezvous.
#[test]
fn field_trials_have_their_rendezvous() {
    for (name, want) in [("field-trial-small", 3), ("field-trial-large", 4)] {
        let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../scenarios")
            .join(name)
            .join("scenario.toml");
        let world = World::load(&p).unwrap();
        let (w, h) = world.grid.extent();
        let plan = agcvg_planner::plan(&world, Method::Agcvg).unwrap();
        assert!(
            plan.rendezvous.len() >= want,
            "{name}: {}",
            plan.rendezvous.len()
        );
        assert!(w * h <= 250.0 + 1e-9, "{name} is {w} x {h} m");
    }
}

/// Same scenario, same plan, byte for byte: replays and comparisons depend on it.
#[test]
fn planning_is_deterministic() {
    for name in ["orchard", "river", "satellite"] {
        let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../scenarios")
            .join(name)
            .join("scenario.toml");
        let a = serde_json::to_string(
            &agcvg_planner::plan(&World::load(&p).unwrap(), Method::Agcvg).unwrap(),
        )
        .unwrap();
        let b = serde_json::to_string(
            &agcvg_planner::plan(&World::load(&p).unwrap(), Method::Agcvg).unwrap(),
        )
        .unwrap();
        assert_eq!(a, b, "{name}");
    }
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/orchard/scenario.toml");
    let world = World::load(&p).unwrap();
    let a =
        serde_json::to_string(&agcvg_planner::plan(&world, Method::AgcvgPlus).unwrap()).unwrap();
    let b =
        serde_json::to_string(&agcvg_planner::plan(&world, Method::AgcvgPlus).unwrap()).unwrap();
    assert_eq!(a, b, "agcvg+");
}

/// The validator is not a rubber stamp: a plan with a sortie stretched past the battery fails.
#[test]
fn validator_rejects_a_tampered_plan() {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/campus/scenario.toml");
    let world = World::load(&p).unwrap();
    let plan = agcvg_planner::plan(&world, Method::Agcvg).unwrap();
    assert!(validate(&plan, &world, ValidateOptions::default()).is_valid());

    // Shift everything after the first take-off by 10 minutes: the UAV now waits in the air.
    let mut late = plan.clone();
    let uav = late.vehicles.iter_mut().find(|v| v.id == "uav1").unwrap();
    let k = uav
        .track
        .iter()
        .position(|p| p.mode == agcvg_shared::Mode::Fly)
        .unwrap();
    for pt in &mut uav.track[k..] {
        pt.t += 600.0;
    }
    let r = validate(&late, &world, ValidateOptions::default());
    assert!(!r.is_valid());

    // Move a UGV point into a building: off traversable ground.
    let mut off = plan.clone();
    let ugv = off.vehicles.iter_mut().find(|v| v.id == "ugv1").unwrap();
    let mid = ugv.track.len() / 2;
    ugv.track[mid].x = 60.0;
    ugv.track[mid].y = 50.0;
    let r = validate(&off, &world, ValidateOptions::default());
    assert!(
        r.violations
            .iter()
            .any(|v| v.contains("traversable") || v.contains("faster")),
        "{:?}",
        r.violations
    );

    // Drop the UAV's second half (after half of its coverage segments): coverage falls and the
    // metrics no longer match.
    let mut short = plan;
    let uav = short.vehicles.iter_mut().find(|v| v.id == "uav1").unwrap();
    let covers: Vec<usize> = (0..uav.track.len())
        .filter(|&k| uav.track[k].mode == agcvg_shared::Mode::Cover)
        .collect();
    uav.track.truncate(covers[covers.len() / 2]);
    let r = validate(&short, &world, ValidateOptions::default());
    assert!(
        r.violations.iter().any(|v| v.contains("coverage")),
        "{:?}",
        r.violations
    );
}

/// The first author's world-file variant (corners, size, metres per pixel, start point) loads,
/// and its start point is the default launch point.
#[test]
fn the_authors_world_file_variant_sets_the_launch_point() {
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/satellite");
    let dir = std::env::temp_dir().join(format!("agcvg-variant-wf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for f in ["img.map.png", "ugv.png"] {
        std::fs::copy(src.join(f), dir.join(f)).unwrap();
    }
    std::fs::write(
        dir.join("site.wf"),
        "Upper Left Latitude: 46.31334525308972\nUpper Left Longitude: -74.13127012367480\n\
         Bottom Right Latitude: 46.22588200227774\nBottom Right Longitude: -73.94603228015356\n\
         Image Width: 1027\nImage Height: 700\nMeters Per Pixel : 13.89\n\
         Start Point LAT: 46.2700\nStart Point LONG: -74.0300\n",
    )
    .unwrap();
    let toml = std::fs::read_to_string(src.join("scenario.toml"))
        .unwrap()
        .replace("world_file = \"img.wf\"", "world_file = \"site.wf\"")
        .replace("image = \"img.png\"\n", "");
    std::fs::write(dir.join("scenario.toml"), toml).unwrap();
    let world = World::load(dir.join("scenario.toml")).unwrap_or_else(|e| panic!("{e}"));
    let g = world.georef.clone().expect("a georeference");
    let (lat, lon) = g.to_latlon(world.launch);
    let d = agcvg_shared::haversine(lat, lon, 46.27, -74.03);
    assert!(
        d < 5.0 * 13.89,
        "launch {lat}, {lon} is {d} m from the start point"
    );
    std::fs::remove_dir_all(&dir).ok();
}
