//! A record's tolerance (`Plan::tolerance`, docs/plan-file.md): what real vehicles report may
//! stray from the model by it, and no more.

use agcvg_planner::{validate, Method, PlanOptions, Prepared, ValidateOptions, World};
use agcvg_shared::{Mode, Tolerance, VehicleKind};

#[test]
fn a_record_strays_from_the_model_within_its_tolerance_and_no_further() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/field-trial-small/scenario.toml"
    );
    let world = World::load(path).unwrap();
    let plan = Prepared::new(&world, &PlanOptions::default())
        .unwrap()
        .plan(Method::Agcvg)
        .unwrap();
    let opts = ValidateOptions {
        check_metrics: false,
        ..ValidateOptions::default()
    };
    assert!(validate(&plan, &world, opts).is_valid());
    // The UAV reported 0.2 m east of its pad at the start, and its first landing 0.3 s longer.
    let mut rec = plan.clone();
    let uav = rec
        .vehicles
        .iter_mut()
        .find(|v| v.kind == VehicleKind::Uav)
        .unwrap();
    uav.track[0].x += 0.2;
    let k = uav
        .track
        .iter()
        .position(|p| p.mode == Mode::Landing)
        .unwrap();
    assert!(uav.track[k - 1].mode == Mode::Hover || uav.track[k - 1].t < uav.track[k].t - 0.3);
    uav.track[k].t -= 0.3;
    let with = |position_m, time_s| {
        let mut r = rec.clone();
        r.tolerance = Some(Tolerance { position_m, time_s });
        validate(&r, &world, opts)
    };
    let exact = validate(&rec, &world, opts);
    assert!(
        exact.violations.iter().any(|v| v.contains("launch point"))
            && exact.violations.iter().any(|v| v.contains("lasts")),
        "{:?}",
        exact.violations
    );
    let within = with(0.25, 0.5);
    assert!(within.is_valid(), "{:?}", within.violations);
    let short = with(0.05, 0.5);
    assert!(
        short.violations.iter().any(|v| v.contains("launch point")),
        "{:?}",
        short.violations
    );
    let quick = with(0.25, 0.1);
    assert!(
        quick.violations.iter().any(|v| v.contains("lasts")),
        "{:?}",
        quick.violations
    );
}
