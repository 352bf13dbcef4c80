//! The plan file (docs/plan-file.md). The same format records an execution.

use crate::geometry::Point;
use crate::georef::Georef;
use crate::scenario::{Launch, UavSection, UgvSection};
use serde::{Deserialize, Serialize};

/// Value of the plan file's `format` field.
pub const PLAN_FORMAT: &str = "agcvg-plan";
/// Version of the plan file written by this crate.
pub const PLAN_VERSION: u32 = 1;

/// What a vehicle does from a track point to the next.
#[derive(
    Clone,
    Copy,
    Debug,
    PartialEq,
    Eq,
    Hash,
    PartialOrd,
    Ord,
    Serialize,
    Deserialize,
    schemars::JsonSchema,
)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// UAV on the UGV's pad, moving with it, charging.
    Docked,
    /// UAV taking off (in place).
    Takeoff,
    /// UAV flying in transit (off its coverage path).
    Fly,
    /// Moving along the coverage path (UAV or UGV).
    Cover,
    /// UAV hovering in place, waiting for the UGV.
    Hover,
    /// UAV landing on the UGV (in place).
    Landing,
    /// UGV driving off its coverage lanes (transits).
    Drive,
    /// UGV standing still.
    Wait,
}

impl Mode {
    /// Whether the UAV is in the air in this mode.
    pub fn airborne(self) -> bool {
        matches!(
            self,
            Mode::Takeoff | Mode::Fly | Mode::Cover | Mode::Hover | Mode::Landing
        )
    }

    /// The name used in the plan file.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Docked => "docked",
            Mode::Takeoff => "takeoff",
            Mode::Fly => "fly",
            Mode::Cover => "cover",
            Mode::Hover => "hover",
            Mode::Landing => "landing",
            Mode::Drive => "drive",
            Mode::Wait => "wait",
        }
    }
}

/// One point of a track: from here to the next point the vehicle moves linearly in `mode`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct TrackPoint {
    /// Mission time, seconds.
    pub t: f64,
    /// East, metres.
    pub x: f64,
    /// North, metres.
    pub y: f64,
    /// What happens from this point to the next.
    pub mode: Mode,
}

impl TrackPoint {
    /// The position of this point.
    pub fn pos(&self) -> Point {
        Point::new(self.x, self.y)
    }
}

/// Kind of vehicle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum VehicleKind {
    /// The energy-limited aerial vehicle.
    Uav,
    /// The ground vehicle carrying the charging pad.
    Ugv,
}

/// A vehicle and its time-ordered track.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Vehicle {
    /// Vehicle id, one zenoh key chunk.
    pub id: String,
    /// UAV or UGV.
    pub kind: VehicleKind,
    /// Time-ordered points; the last one ends the track.
    pub track: Vec<TrackPoint>,
}

/// One rendezvous: the UAV lands on the UGV at (x, y).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Rendezvous {
    /// 0-based, in time order.
    pub index: usize,
    /// East, metres.
    pub x: f64,
    /// North, metres.
    pub y: f64,
    /// When the UAV reaches the point (then hovers if the UGV is not there yet).
    pub uav_arrival: f64,
    /// When the UGV reaches the point.
    pub ugv_arrival: f64,
    /// When the landing is complete.
    pub landed: f64,
    /// When the UGV goes on (after the UAV's next take-off, when it takes off here).
    pub departure: f64,
}

/// Where both vehicles start.
pub type PlanLaunch = Launch;

/// The scenario's vehicle parameters, as the plan's `params`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct PlanParams {
    /// The scenario's `[uav]` table.
    pub uav: UavSection,
    /// The scenario's `[ugv]` table.
    pub ugv: UgvSection,
    /// The launch point actually used.
    pub launch: PlanLaunch,
}

/// Metrics of a plan or of an execution (docs/model.md).
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Metrics {
    /// `L2`: length of the UAV coverage path `pi_a'`, metres.
    pub uav_coverage_length: f64,
    /// `L1`: length flown by the UAV (docked distance excluded), metres.
    pub uav_length: f64,
    /// Rendezvous overhead `(L1 - L2) / L1`.
    pub overhead: f64,
    /// Time until both paths are done and the UAV has landed, seconds.
    pub makespan: f64,
    /// Total UAV hover time, seconds.
    pub uav_hover: f64,
    /// Total time the UGV stands still before its path is done, seconds.
    pub ugv_wait: f64,
    /// Number of sorties (take-off to landing).
    pub sorties: usize,
    /// Longest airborne interval, seconds.
    pub max_airborne: f64,
    /// Length driven by the UGV, metres.
    pub ugv_length: f64,
    /// Fraction of `M_a`'s pixels covered by the UAV's swath.
    pub uav_coverage: f64,
    /// Fraction of `M_g`'s pixels covered by the UGV's swath.
    pub ugv_coverage: f64,
    /// Wall time the planner took, milliseconds (0 when not measured).
    pub planning_ms: f64,
    /// Number of rendezvous.
    #[serde(default)]
    pub rendezvous: usize,
    /// Worst-case rendezvous cost `t_max` used for the clusters, seconds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t_max: Option<f64>,
    /// Sorties repaired (clusters split) to respect the battery.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub repairs: Option<usize>,
    /// Lower bound on the rendezvous overhead for these coverage paths (the optimality gap is
    /// `(overhead - bound) / overhead`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub overhead_lower_bound: Option<f64>,
    /// Lower bound on the makespan for these coverage paths, seconds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub makespan_lower_bound: Option<f64>,
    /// On small instances: the least overhead of any plan that flies `pi_a'` in order, one piece
    /// per sortie, rendezvous at waypoints of `pi_g` (found exactly; see the planner's `optimum`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub optimal_overhead: Option<f64>,
    /// On small instances: the least makespan of such a plan, seconds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub optimal_makespan: Option<f64>,
}

impl Metrics {
    /// `(value - bound) / value` of the overhead and of the makespan, when the bounds are known.
    pub fn gaps(&self) -> Option<(f64, f64)> {
        // A plan exactly at its bound may come out a rounding error below it.
        let gap = |v: f64, b: f64| {
            if v > 0.0 {
                let g = (v - b) / v;
                if g > -1e-9 {
                    g.max(0.0)
                } else {
                    g
                }
            } else {
                0.0
            }
        };
        Some((
            gap(self.overhead, self.overhead_lower_bound?),
            gap(self.makespan, self.makespan_lower_bound?),
        ))
    }
}

/// A whole plan file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Plan {
    /// Always `agcvg-plan`.
    pub format: String,
    /// Format version, 1.
    pub version: u32,
    /// Scenario name.
    pub scenario: String,
    /// Planning method (`agcvg`, `greedy`, ...), or `executed` for a recorded execution.
    pub method: String,
    /// Vehicle parameters and launch point.
    pub params: PlanParams,
    /// The UAV and the UGV with their tracks.
    pub vehicles: Vec<Vehicle>,
    /// Rendezvous in time order.
    pub rendezvous: Vec<Rendezvous>,
    /// Metrics of this plan.
    pub metrics: Metrics,
    /// Map frame to latitude/longitude, when the scenario is georeferenced (exports use it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub georef: Option<Georef>,
    /// A record's sources, per vehicle: what the service received live, what it filled in from
    /// the vehicle's journal, and the journal reads it refused (none in a plan).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub provenance: Vec<Provenance>,
    /// A record of vehicles that report where they are (autopilots): how far what they
    /// reported may stray from the model and still validate. None: the model exactly (a plan,
    /// or a record of simulated vehicles, which are where they are told).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<Tolerance>,
    /// A record's operator commands, as the vehicles accepted them, in time order (none in a
    /// plan).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub commands: Vec<CommandRecord>,
}

/// An operator's command a vehicle accepted, as the execution record keeps it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct CommandRecord {
    /// The vehicle that accepted it.
    pub vehicle: String,
    /// The command's id (the sender's).
    pub id: u64,
    /// What it was: `hold`, `resume`, `abort` or `end`.
    pub order: crate::wire::Order,
    /// Mission time the vehicle accepted it.
    pub t: f64,
}

/// How far a recorded execution of real vehicles may stray from the model and still validate.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Tolerance {
    /// Metres between a reported position and where the model puts it (the agents'
    /// acceptance radius: a point is reached within it).
    pub position_m: f64,
    /// Seconds a take-off or a landing may last beyond the model's (the autopilot's own climb
    /// and descent).
    pub time_s: f64,
}

/// Where one vehicle's recorded track points came from.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Provenance {
    /// The vehicle.
    pub vehicle: String,
    /// Points taken from the states the service received live.
    pub live_points: usize,
    /// Points the service had not received live, filled in from the vehicle's onboard journal.
    pub journal_points: usize,
    /// Journal reads not merged, each with why (a journal that lacks a point the vehicle
    /// reported live is damaged, or is not the vehicle's: what came in live stands).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub journals_refused: Vec<String>,
}

/// The plan file's JSON schema, as checked in at `docs/schemas/plan.v<PLAN_VERSION>.json`
/// (generated from the types; `format` and `version` fixed to what this crate writes). A
/// recorded execution is a plan file too (`method` `executed`, with `provenance` and
/// `tolerance`).
pub fn plan_schema() -> (String, serde_json::Value) {
    let name = format!("plan.v{PLAN_VERSION}.json");
    let mut v = schemars::schema_for!(Plan).to_value();
    if let Some(o) = v.as_object_mut() {
        o.insert("$id".into(), name.clone().into());
        o.insert(
            "description".into(),
            "A plan file of agcvg (docs/plan-file.md), or a recorded execution in the same format"
                .into(),
        );
    }
    if let Some(p) = v.get_mut("properties") {
        p["format"]["const"] = PLAN_FORMAT.into();
        p["version"]["const"] = PLAN_VERSION.into();
    }
    (name, v)
}

/// The largest magnitude a coordinate or time in a plan may have (as on the wire): a plan
/// beyond it is not a plan of any map, and an export of it would be garbage.
pub const PLAN_LIMIT: f64 = 1e9;

impl Plan {
    /// Whether the file is plausibly a plan at all, before any check against a scenario: the
    /// format and version this code knows, vehicle ids that are key chunks, one vehicle of
    /// each kind, every time and coordinate finite and within [`PLAN_LIMIT`], rendezvous
    /// indexed 0, 1, 2, ... in order. `validate`, `export` and `render` refuse anything else.
    pub fn plausible(&self) -> Result<(), String> {
        if self.format != PLAN_FORMAT {
            return Err(format!(
                "`format` is `{}`, not `{PLAN_FORMAT}`",
                self.format
            ));
        }
        if self.version != PLAN_VERSION {
            return Err(format!(
                "`version` {} is not the plan format this program reads ({PLAN_VERSION})",
                self.version
            ));
        }
        let num = |what: &str, v: f64| {
            if v.is_finite() && v.abs() <= PLAN_LIMIT {
                Ok(())
            } else {
                Err(format!(
                    "{what} = {v} is not a finite number within ±{PLAN_LIMIT:e}"
                ))
            }
        };
        for (i, v) in self.vehicles.iter().enumerate() {
            crate::keys::check_id(&v.id).map_err(|e| format!("vehicle {i}: {e}"))?;
            if self.vehicles[..i].iter().any(|o| o.id == v.id) {
                return Err(format!("vehicle `{}` is in the plan twice", v.id));
            }
            if self.vehicles[..i].iter().any(|o| o.kind == v.kind) {
                return Err(format!(
                    "vehicle `{}` is a second {:?}: a plan has one UAV and one UGV",
                    v.id, v.kind
                ));
            }
            for (k, p) in v.track.iter().enumerate() {
                let at = |f: &str| format!("`{}` track point {k} {f}", v.id);
                num(&at("t"), p.t)?;
                num(&at("x"), p.x)?;
                num(&at("y"), p.y)?;
            }
        }
        for (i, r) in self.rendezvous.iter().enumerate() {
            if r.index != i {
                return Err(format!(
                    "rendezvous {i} has index {}: rendezvous are indexed 0, 1, 2, ... in order",
                    r.index
                ));
            }
            let at = |f: &str| format!("rendezvous {i} {f}");
            for (f, v) in [
                ("x", r.x),
                ("y", r.y),
                ("uav_arrival", r.uav_arrival),
                ("ugv_arrival", r.ugv_arrival),
                ("landed", r.landed),
                ("departure", r.departure),
            ] {
                num(&at(f), v)?;
            }
        }
        Ok(())
    }

    /// The first vehicle of a kind.
    pub fn vehicle(&self, kind: VehicleKind) -> Option<&Vehicle> {
        self.vehicles.iter().find(|v| v.kind == kind)
    }

    /// How far a record strays from `plan`: for each vehicle of this one (by position), the
    /// largest distance, m, from one of its points to the nearest point of the same vehicle's
    /// track in `plan` (0 where the plan has no such vehicle's points). A record of vehicles
    /// that report where they are lies off the plan's points by up to their acceptance radius.
    pub fn farthest_from(&self, plan: &Plan) -> Vec<f64> {
        self.vehicles
            .iter()
            .zip(&plan.vehicles)
            .map(|(done, planned)| {
                done.track
                    .iter()
                    .map(|p| {
                        planned
                            .track
                            .iter()
                            .map(|q| q.pos().dist(p.pos()))
                            .fold(f64::INFINITY, f64::min)
                    })
                    .filter(|d| d.is_finite())
                    .fold(0.0, f64::max)
            })
            .collect()
    }
}
