//! What a simulation did, per team and in all, and the report as a table.

use super::{SimError, SimOptions, Team};
use agcvg_planner::render_panels;
use agcvg_shared::{Plan, VehicleKind};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Per-team outcome.
#[derive(Clone, Debug, Serialize)]
pub struct TeamReport {
    /// Team (mission) name.
    pub team: String,
    /// Scenario file.
    pub scenario: PathBuf,
    /// Vehicle ids, UAV first.
    pub vehicles: Vec<String>,
    /// Whether the mission completed.
    pub completed: bool,
    /// Planned makespan, s.
    pub planned_makespan: f64,
    /// Makespan of the recorded execution, s.
    pub executed_makespan: Option<f64>,
    /// Mission time on the agents' clocks when the last vehicle reported done, s. In virtual
    /// time this is the executed makespan; with a scaled or real clock it measures how well
    /// wall-clock pacing kept to the plan.
    pub clock_makespan: Option<f64>,
    /// Mission time the team stood at its start until both agents had heard from each other
    /// (the team starts together, docs/runtime.md; wall clocks only), s.
    pub start_wait: Option<f64>,
    /// (clock makespan - start wait - planned) / planned: the pacing's error alone.
    pub clock_error: Option<f64>,
    /// Planned overhead (fraction).
    pub planned_overhead: f64,
    /// Executed overhead.
    pub executed_overhead: Option<f64>,
    /// Planned rendezvous.
    pub planned_rendezvous: usize,
    /// Rendezvous that took place.
    pub executed_rendezvous: Option<usize>,
    /// UAV hover in the execution (planned in brackets of the table), s.
    pub uav_hover: Option<f64>,
    /// Planned UAV hover, s.
    pub planned_uav_hover: f64,
    /// UGV wait in the execution, s.
    pub ugv_wait: Option<f64>,
    /// Planned UGV wait, s.
    pub planned_ugv_wait: f64,
    /// Battery capacity T, s.
    pub battery: f64,
    /// Longest airborne interval executed, s.
    pub max_airborne: Option<f64>,
    /// Smallest battery left at a landing: T - longest airborne interval, s.
    pub battery_margin: Option<f64>,
    /// Whether the execution passed the validator (a mission the operator ended: what ran,
    /// coverage aside).
    pub valid: Option<bool>,
    /// The operator ended the mission (`end`): the record is of what ran.
    pub ended: bool,
    /// The operator's commands the vehicles accepted.
    pub commands: Vec<agcvg_shared::CommandRecord>,
    /// The validator's findings.
    pub violations: Vec<String>,
    /// The recorded execution, when written.
    pub record: Option<PathBuf>,
    /// The planned-against-executed picture, when written.
    pub svg: Option<PathBuf>,
}

/// A process that ended badly.
#[derive(Clone, Debug, Serialize)]
pub struct ProcessFailure {
    /// Its name (the vehicle id).
    pub name: String,
    /// Its process id.
    pub pid: u32,
    /// Its exit status, as the system reports it.
    pub status: String,
    /// Its last log lines.
    pub last_lines: Vec<String>,
}

/// What a simulation did.
#[derive(Clone, Debug, Serialize)]
pub struct SimReport {
    /// Fleet id.
    pub fleet: String,
    /// The agents' clock.
    pub clock: String,
    /// Per team.
    pub teams: Vec<TeamReport>,
    /// Processes: this one (planner service) and one per vehicle.
    pub processes: usize,
    /// The endpoints the router listened on, the agents spread over them (`--listeners`).
    pub listeners: usize,
    /// Wall time planning, s.
    pub planning_s: f64,
    /// Wall time from the first agent started to the last mission completed, s.
    pub execution_s: f64,
    /// Wall time in all, s.
    pub wall_s: f64,
    /// Sum over every process of its peak resident memory (VmHWM, sampled while it ran), MB:
    /// an upper bound of the peak total.
    pub peak_rss_mb: f64,
    /// Processes that died or failed.
    pub failures: Vec<ProcessFailure>,
    /// Agents that died and were started again (`--restart-agents`).
    pub restarts: Vec<ProcessFailure>,
    /// Why the simulation stopped early, if it did.
    pub stopped: Option<String>,
    /// Whether every mission completed and validated and no process failed.
    pub ok: bool,
    /// The web view's address (`--http`), if it served one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub web: Option<String>,
}

/// One team's report: plan against execution, the execution validated (and drawn, with a
/// record directory).
pub(super) fn team_report(
    t: &Team,
    exec: Option<&Plan>,
    finals: &BTreeMap<String, f64>,
    starts: &BTreeMap<String, f64>,
    opts: &SimOptions,
) -> Result<TeamReport, SimError> {
    let pm = &t.plan.metrics;
    let mut vehicles: Vec<(VehicleKind, String)> = t
        .plan
        .vehicles
        .iter()
        .map(|v| (v.kind, v.id.clone()))
        .collect();
    vehicles.sort_by_key(|v| (v.0 != VehicleKind::Uav, v.1.clone()));
    let clock_makespan = exec.and_then(|_| {
        t.plan
            .vehicles
            .iter()
            .map(|v| finals.get(&v.id).copied())
            .collect::<Option<Vec<f64>>>()
            .map(|v| v.into_iter().fold(0.0, f64::max))
    });
    // The later vehicle's delay at its first point: the time both stood waiting.
    let start_wait = t
        .plan
        .vehicles
        .iter()
        .filter_map(|v| starts.get(&v.id).copied())
        .reduce(f64::max);
    let battery = t.plan.params.uav.battery;
    let mut r = TeamReport {
        team: t.name.clone(),
        scenario: t.scenario.clone(),
        vehicles: vehicles.into_iter().map(|v| v.1).collect(),
        completed: exec.is_some(),
        planned_makespan: pm.makespan,
        executed_makespan: exec.map(|e| e.metrics.makespan),
        clock_makespan,
        start_wait,
        clock_error: clock_makespan
            .map(|c| (c - start_wait.unwrap_or(0.0) - pm.makespan) / pm.makespan),
        planned_overhead: pm.overhead,
        executed_overhead: exec.map(|e| e.metrics.overhead),
        planned_rendezvous: t.plan.rendezvous.len(),
        executed_rendezvous: exec.map(|e| e.rendezvous.len()),
        uav_hover: exec.map(|e| e.metrics.uav_hover),
        planned_uav_hover: pm.uav_hover,
        ugv_wait: exec.map(|e| e.metrics.ugv_wait),
        planned_ugv_wait: pm.ugv_wait,
        battery,
        max_airborne: exec.map(|e| e.metrics.max_airborne),
        battery_margin: exec.map(|e| battery - e.metrics.max_airborne),
        valid: None,
        ended: exec.is_some_and(|e| e.method == crate::record::ENDED),
        commands: exec.map(|e| e.commands.clone()).unwrap_or_default(),
        violations: vec![],
        record: None,
        svg: None,
    };
    if let Some(e) = exec {
        let report = crate::record::judge(e, &t.world);
        r.valid = Some(report.is_valid());
        r.violations = report.violations;
        if let Some(dir) = &opts.record_dir {
            let json = dir.join(format!("{}.json", t.name));
            let svg = dir.join(format!("{}.svg", t.name));
            let picture = render_panels(
                &t.world,
                &[
                    (&format!("{}: planned", t.name), &t.plan),
                    (&format!("{}: executed", t.name), e),
                ],
            );
            std::fs::write(&svg, picture).map_err(|source| SimError::Io {
                path: svg.clone(),
                source,
            })?;
            r.record = Some(json);
            r.svg = Some(svg);
        }
    }
    Ok(r)
}

/// The report as a table.
pub fn format_report(r: &SimReport) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<22} {:>10} {:>10} {:>10} {:>8} {:>8} {:>7} {:>13} {:>13} {:>9} {:>6}",
        "team",
        "planned s",
        "executed s",
        "clock s",
        "ovh plan",
        "ovh exec",
        "rdv",
        "hover s",
        "wait s",
        "margin s",
        "valid"
    );
    let o = |v: Option<f64>, d: usize| v.map_or("-".into(), |v| format!("{v:.d$}"));
    for t in &r.teams {
        let _ = writeln!(
            s,
            "{:<22} {:>10.1} {:>10} {:>10} {:>7.2}% {:>7}% {:>7} {:>13} {:>13} {:>9} {:>6}",
            t.team,
            t.planned_makespan,
            o(t.executed_makespan, 1),
            o(t.clock_makespan, 1),
            t.planned_overhead * 100.0,
            o(t.executed_overhead.map(|v| v * 100.0), 2),
            format!(
                "{}/{}",
                t.executed_rendezvous
                    .map_or("-".into(), |v: usize| v.to_string()),
                t.planned_rendezvous
            ),
            format!("{} ({:.1})", o(t.uav_hover, 1), t.planned_uav_hover),
            format!("{} ({:.1})", o(t.ugv_wait, 1), t.planned_ugv_wait),
            o(t.battery_margin, 1),
            match t.valid {
                Some(true) => "yes",
                Some(false) => "NO",
                None => "-",
            }
        );
        for v in &t.violations {
            let _ = writeln!(s, "    violation: {v}");
        }
        for c in &t.commands {
            let _ = writeln!(
                s,
                "    operator: {} accepted by {} at t = {} s",
                c.order,
                c.vehicle,
                agcvg_shared::fixed(c.t, 1)
            );
        }
        if t.ended {
            let _ = writeln!(
                s,
                "    ended by the operator at t = {} s: the record is of what ran (validated, coverage aside)",
                o(t.executed_makespan, 1)
            );
        }
    }
    let _ = writeln!(
        s,
        "\n{} teams, {} processes, clock {}: planning {:.2} s, execution {:.2} s, wall {:.2} s, peak memory {:.0} MB (sum of per-process peaks)",
        r.teams.len(),
        r.processes,
        r.clock,
        r.planning_s,
        r.execution_s,
        r.wall_s,
        r.peak_rss_mb
    );
    let errs: Vec<f64> = r.teams.iter().filter_map(|t| t.clock_error).collect();
    if r.clock != "virtual" && !errs.is_empty() {
        let worst = errs.iter().fold(0.0f64, |a, e| a.max(e.abs()));
        let _ = writeln!(
            s,
            "clock makespan against planned: worst {:.3}%",
            worst * 100.0
        );
    }
    for f in &r.failures {
        let _ = writeln!(s, "FAILED: {} (pid {}): {}", f.name, f.pid, f.status);
        for l in &f.last_lines {
            let _ = writeln!(s, "    | {l}");
        }
    }
    if let Some(why) = &r.stopped {
        let _ = writeln!(s, "stopped early: {why}");
    }
    for t in &r.teams {
        if let Some(p) = &t.record {
            let _ = writeln!(
                s,
                "{}: execution {} , picture {}",
                t.team,
                p.display(),
                t.svg
                    .as_deref()
                    .map(Path::display)
                    .map_or(String::new(), |d| d.to_string())
            );
        }
    }
    s
}
