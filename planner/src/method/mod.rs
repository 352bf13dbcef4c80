//! The planning methods, and the step that turns a method's timeline into a checked plan file:
//! `agcvg` (the paper's method), `greedy` (the paper's baseline) and `agcvg+` (beyond the paper,
//! see `plus`), all starting from a [`Prepared`] scenario. `repair` fixes sorties over the
//! battery for all three; `sortie_dp` and `moving_base` are `agcvg+`'s constructions.

pub mod agcvg;
pub mod greedy;
pub mod moving_base;
pub mod plus;
pub mod repair;
pub mod sortie_dp;

use crate::check::metrics;
use crate::check::validate::{validate, ValidateOptions};
use crate::error::PlanError;
use crate::map::world::World;
use crate::prepare::{Outcome, PlanOptions, Prepared};
use agcvg::plan_agcvg;
use agcvg_shared::Launch;
use agcvg_shared::{Plan, PlanParams, Vehicle, VehicleKind, PLAN_FORMAT, PLAN_VERSION};
use greedy::plan_greedy;
use plus::plan_plus;
use std::str::FromStr;

/// A planning method.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// AG-Cvg as in the paper.
    Agcvg,
    /// The paper's greedy baseline.
    Greedy,
    /// Beyond the paper: see the `plus` module.
    AgcvgPlus,
}

impl Method {
    /// Every method, in the order `compare` shows them.
    pub const ALL: [Method; 3] = [Method::Agcvg, Method::Greedy, Method::AgcvgPlus];

    /// The name used on the command line and in plan files.
    pub fn name(self) -> &'static str {
        match self {
            Method::Agcvg => "agcvg",
            Method::Greedy => "greedy",
            Method::AgcvgPlus => "agcvg+",
        }
    }
}

impl FromStr for Method {
    type Err = PlanError;
    fn from_str(s: &str) -> Result<Self, PlanError> {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| PlanError::UnknownMethod(s.to_string()))
    }
}

impl Prepared<'_> {
    /// Runs `method`.
    pub fn plan(&self, method: Method) -> Result<Plan, PlanError> {
        let outcome = match method {
            Method::Agcvg => plan_agcvg(self)?,
            Method::Greedy => plan_greedy(self)?,
            Method::AgcvgPlus => plan_plus(self)?.0,
        };
        Ok(self.to_plan(method.name(), outcome))
    }

    fn to_plan(&self, method: &str, o: Outcome) -> Plan {
        let world = self.world;
        let tl = o.timeline;
        let mut m = metrics::compute(world, &tl.uav, &tl.ugv, tl.rendezvous.len());
        m.t_max = Some(self.t_max);
        m.repairs = Some(o.repairs);
        let lb = self.lower_bound();
        m.overhead_lower_bound = Some(lb.overhead);
        m.makespan_lower_bound = Some(lb.makespan);
        if let Some(opt) = self.optimum() {
            m.optimal_overhead = Some(opt.overhead);
            m.optimal_makespan = Some(opt.makespan);
        }
        Plan {
            format: PLAN_FORMAT.into(),
            version: PLAN_VERSION,
            scenario: world.file.name.clone(),
            method: method.into(),
            params: PlanParams {
                uav: world.file.uav.clone(),
                ugv: world.file.ugv.clone(),
                launch: Launch {
                    x: world.launch.x,
                    y: world.launch.y,
                },
            },
            vehicles: vec![
                Vehicle {
                    id: world.file.uav_id().into(),
                    kind: VehicleKind::Uav,
                    track: tl.uav,
                },
                Vehicle {
                    id: world.file.ugv_id().into(),
                    kind: VehicleKind::Ugv,
                    track: tl.ugv,
                },
            ],
            rendezvous: tl.rendezvous,
            metrics: m,
            georef: world.georef.clone(),
            provenance: Vec::new(),
            tolerance: None,
            commands: Vec::new(),
        }
    }
}

/// Plans a loaded scenario with one method and default options.
pub fn plan(world: &World, method: Method) -> Result<Plan, PlanError> {
    Prepared::new(world, &PlanOptions::default())?.plan(method)
}

/// Plans a loaded scenario with `method` and `options`, and validates the plan against the
/// scenario before returning it: every entry point (the `plan` command, the planner service,
/// `sim`, the test harness) plans through here, so no plan that breaks the model is ever
/// written or served. `planning_ms` is left at 0 (the plan stays deterministic); a caller that
/// reports it times the call.
pub fn plan_checked(
    world: &World,
    method: Method,
    options: &PlanOptions,
) -> Result<Plan, PlanError> {
    let plan = Prepared::new(world, options)?.plan(method)?;
    let report = validate(&plan, world, ValidateOptions::default());
    if !report.is_valid() {
        return Err(PlanError::Invalid {
            method: method.name().into(),
            violations: report.violations,
        });
    }
    Ok(plan)
}
