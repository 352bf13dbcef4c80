//! One team (a UAV and its UGV) per scenario, planned on every core.

use super::SimError;
use crate::mission::plan_mission;
use agcvg_planner::{Method, PlanOptions, World};
use agcvg_shared::Plan;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Mutex;

/// One team of the simulation.
#[derive(Clone, Debug)]
pub struct Team {
    /// Team name (the mission id): the scenario's name, made unique.
    pub name: String,
    /// The scenario file.
    pub scenario: PathBuf,
    /// Its world.
    pub world: World,
    /// Its plan, vehicle ids prefixed with the team name.
    pub plan: Plan,
}

/// Team names from scenario names (a repeated scenario gets `-2`, `-3`, ...) and vehicle ids
/// `<team>-<id>`, so no two teams share a key.
pub fn name_teams(teams: &mut [Team]) {
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    for t in teams.iter_mut() {
        let base = t.world.file.name.clone();
        let n = seen.entry(base.clone()).or_insert(0);
        *n += 1;
        t.name = if *n == 1 { base } else { format!("{base}-{n}") };
        for v in &mut t.plan.vehicles {
            v.id = format!("{}-{}", t.name, v.id);
        }
    }
}

/// Plans every scenario, one team each, on every core (each plan is deterministic on its own,
/// so the teams do not depend on the order or the number of threads).
pub fn plan_teams(
    scenarios: &[PathBuf],
    method: Method,
    reserve: Option<f64>,
) -> Result<Vec<Team>, SimError> {
    let plan_one = |path: &PathBuf| -> Result<Team, SimError> {
        let (world, plan) = plan_mission(path, reserve, method, &PlanOptions::default())?;
        Ok(Team {
            name: String::new(),
            scenario: path.clone(),
            world,
            plan,
        })
    };
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(scenarios.len().max(1));
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<Team, SimError>>>> =
        Mutex::new((0..scenarios.len()).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(path) = scenarios.get(i) else { break };
                let r = plan_one(path);
                results.lock().expect("results")[i] = Some(r);
            });
        }
    });
    let mut teams = Vec::new();
    for r in results.into_inner().expect("results") {
        teams.push(r.expect("every scenario planned")?);
    }
    name_teams(&mut teams);
    Ok(teams)
}
