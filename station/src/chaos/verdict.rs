//! A run's verdict: the record (the service's, or the vehicles' journals when the service is
//! gone for good) checked as the field would, and the store damage of the `store-damaged`
//! fault.

use super::run::{RunOutcome, Setup};
use agcvg_planner::{validate, ValidateOptions};
use agcvg_shared::Plan;
use std::path::Path;

/// Cuts the store at `path` to half its size (a disk that lost its tail).
pub(super) fn damage_store(path: &Path) -> Result<(), String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    std::fs::write(path, &bytes[..bytes.len() / 2]).map_err(|e| format!("{}: {e}", path.display()))
}

/// The record (the service's, or the journals' when the service is gone for good), checked.
pub(super) fn verdict(s: &Setup<'_>, out: &mut RunOutcome, service_gone: bool) {
    let world = &s.mission.world;
    let plan = &s.mission.plan;
    let exec: Option<Plan> = if service_gone {
        out.record_from = Some("journals".into());
        let mut rec = crate::Recorder::new(plan);
        for v in &plan.vehicles {
            let path = s.dir.join(format!("{}.journal", v.id));
            match agcvg_agent::journal::Journal::read(&path) {
                Ok(states) => {
                    let of: Vec<_> = states
                        .into_iter()
                        .filter(|st| st.mission == world.file.name)
                        .collect();
                    rec.rebuild(&v.id, &of);
                }
                Err(e) => out.problems.push(e),
            }
        }
        if rec.complete() {
            let mut exec = rec.execution(world, plan);
            // As the service writes it: an autopilot's record with its tolerance.
            exec.tolerance = super::autopilots::tolerance(s.opts);
            Some(exec)
        } else {
            out.problems
                .push("the journals do not say every vehicle is done".into());
            None
        }
    } else {
        out.record_from = Some("service".into());
        let path = s.dir.join("record.json");
        match std::fs::read_to_string(&path) {
            Ok(text) => match serde_json::from_str::<Plan>(&text) {
                Ok(p) if p.method == "executed" => Some(p),
                Ok(p) => {
                    out.problems.push(format!(
                        "the record is `{}`, not a complete execution",
                        p.method
                    ));
                    // What it holds still says how low the battery went.
                    out.battery_margin = Some(plan.params.uav.battery - p.metrics.max_airborne);
                    None
                }
                Err(e) => {
                    out.problems.push(format!("{}: {e}", path.display()));
                    None
                }
            },
            Err(e) => {
                out.problems.push(format!("{}: {e}", path.display()));
                None
            }
        }
    };
    let Some(exec) = exec else { return };
    out.completed = true;
    let report = validate(&exec, world, ValidateOptions::default());
    out.valid = Some(report.is_valid());
    if !report.is_valid() {
        let first: Vec<&str> = report
            .violations
            .iter()
            .take(3)
            .map(|v| v.as_str())
            .collect();
        out.problems.push(format!(
            "the record does not validate: {}",
            first.join("; ")
        ));
    }
    let margin = plan.params.uav.battery - exec.metrics.max_airborne;
    out.battery_margin = Some(margin);
    if margin < -agcvg_shared::TIME_EPS {
        out.problems.push(format!(
            "the UAV's battery went {:.2} s below zero",
            -margin
        ));
    }
    out.extra_makespan = Some(exec.metrics.makespan - plan.metrics.makespan);
}
