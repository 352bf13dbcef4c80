//! What every method starts from: the coverage paths of both vehicles (densified to one
//! footprint), the worst-case rendezvous cost `t_max`, and the options of the run.

use crate::bound::optimum::{exact_optimum, Optimum};
use crate::bound::{lower_bound, LowerBound, Paths};
use crate::coverage::cell_paths::coverage_path;
use crate::coverage::coverage_path::{fly_over_gaps, Coverer, SWEEP_ANGLES};
use crate::coverage::path::ArcPath;
use crate::coverage::path::Path;
use crate::error::{PlanError, ScenarioError};
use crate::map::world::World;
use crate::rendezvous::bottleneck::{bottleneck, Bottleneck};
use crate::rendezvous::cluster::cut;
use crate::rendezvous::schedule::Timeline;
use agcvg_shared::{EnergyModel, Mode, Point};

/// Where progress lines of a long plan go (the binary prints them on stderr).
pub type ProgressSink = std::sync::Arc<dyn Fn(&str) + Send + Sync>;

/// Planner settings beyond the scenario.
#[derive(Clone)]
pub struct PlanOptions {
    /// Sweep angles tried, degrees.
    pub angles: Vec<f64>,
    /// `agcvg+` stops trying constructions after this long and returns the best found so far
    /// (none: it tries them all, and the plan is deterministic).
    pub time_limit: Option<std::time::Duration>,
    /// Receives a line now and then while a plan takes more than 2 s.
    pub progress: Option<ProgressSink>,
}

impl std::fmt::Debug for PlanOptions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlanOptions")
            .field("angles", &self.angles)
            .field("time_limit", &self.time_limit)
            .field("progress", &self.progress.is_some())
            .finish()
    }
}

impl Default for PlanOptions {
    fn default() -> Self {
        PlanOptions {
            angles: SWEEP_ANGLES.to_vec(),
            time_limit: None,
            progress: None,
        }
    }
}

impl PlanOptions {
    /// Sends a progress line, if anyone listens.
    pub fn report(&self, line: &str) {
        if let Some(p) = &self.progress {
            p(line);
        }
    }
}

/// What every method starts from: the coverage paths (densified to one footprint) and `t_max`.
pub struct Prepared<'w> {
    /// The scenario.
    pub world: &'w World,
    /// Its model.
    pub model: EnergyModel,
    /// `pi_a'`.
    pub uav_path: ArcPath,
    /// `pi_g`, from the launch point.
    pub ugv_path: ArcPath,
    /// Sweep angle of `pi_a'`, degrees.
    pub uav_angle: f64,
    /// Sweep angle of `pi_g`, degrees.
    pub ugv_angle: f64,
    /// Cells of the two decompositions (UAV, UGV).
    pub cells: (usize, usize),
    /// The bottleneck matching behind `t_max`.
    pub bottleneck: Bottleneck,
    /// `t_max`, seconds.
    pub t_max: f64,
    /// The options it was prepared with.
    pub options: PlanOptions,
    /// Lower bounds for these coverage paths, computed once on first use.
    bound: std::sync::OnceLock<LowerBound>,
    /// The exact optima of small instances, computed once on first use.
    optimum: std::sync::OnceLock<Option<Optimum>>,
}

/// A method's result before it becomes a plan file.
pub struct Outcome {
    /// Tracks and rendezvous.
    pub timeline: Timeline,
    /// Clusters split to respect the battery.
    pub repairs: usize,
}

/// `path` touched up (`touch_up`) to reach the coverage target of `region` itself when it falls
/// short (the touched path only when it covers more).
fn covered_enough(
    path: Path,
    region: &crate::map::grid::Mask,
    footprint: f64,
    coverer: &Coverer,
) -> Path {
    use crate::coverage::coverage_path::{swept_ratio, COVERAGE_TARGET};
    let before = swept_ratio(region, &path, footprint);
    if before >= COVERAGE_TARGET {
        return path;
    }
    crate::coverage::touch_up::to_target(&path, before, region, footprint, coverer)
        .map_or(path, |(touched, _)| touched)
}

impl<'w> Prepared<'w> {
    /// Coverage paths and `t_max` of a scenario.
    pub fn new(world: &'w World, options: &PlanOptions) -> Result<Prepared<'w>, PlanError> {
        let f = &world.file;
        let uav = coverage_path(
            &world.uav_sweep_region(),
            f.uav.footprint,
            &Coverer::Uav,
            world.launch,
            &options.angles,
        )
        .ok_or_else(|| ScenarioError::EmptyRegion {
            path: world.path.clone(),
            field: "uav.region".into(),
        })?;
        let ugv = coverage_path(
            &world.ugv_work(),
            f.ugv.footprint,
            &Coverer::Ugv {
                traversable: &world.traversable,
                launch: Some(world.launch),
            },
            world.launch,
            &options.angles,
        )
        .ok_or_else(|| PlanError::Infeasible {
            method: "coverage".into(),
            reason: "no sweep angle gives a UGV path on traversable ground".into(),
        })?;
        // The UAV's lanes sweep the region with its narrow gaps closed, and its coverage was
        // judged there; what counts is the region itself (a small one misses its target by a
        // pixel the closed region hides among more pixels).
        let uav_path = covered_enough(uav.path, &world.uav_region, f.uav.footprint, &Coverer::Uav);
        let uav_flown = fly_over_gaps(
            &uav_path,
            &world.uav_region,
            f.uav.footprint,
            f.uav.footprint,
        );
        let p = Prepared::from_arc_paths(
            world,
            ArcPath::new(uav_flown.densified(f.uav.footprint)),
            ArcPath::new(ugv.path.densified(f.ugv.footprint)),
            (uav.angle_deg, ugv.angle_deg),
            (uav.cells, ugv.cells),
            options,
        );
        tracing::info!(
            uav_angle = p.uav_angle,
            ugv_angle = p.ugv_angle,
            uav_cells = p.cells.0,
            ugv_cells = p.cells.1,
            uav_length = p.uav_path.length(),
            ugv_length = p.ugv_path.length(),
            t_max = p.t_max,
            "coverage paths ready"
        );
        Ok(p)
    }

    /// The rest of a preparation once both coverage paths are densified: their bottleneck
    /// matching, `t_max`, and empty caches.
    fn from_arc_paths(
        world: &'w World,
        uav_path: ArcPath,
        ugv_path: ArcPath,
        angles: (f64, f64),
        cells: (usize, usize),
        options: &PlanOptions,
    ) -> Prepared<'w> {
        let b = bottleneck(&uav_path.path.points, &ugv_path.path.points);
        let model = world.planning_model();
        Prepared {
            world,
            model,
            t_max: model.uav_time(b.distance),
            uav_angle: angles.0,
            ugv_angle: angles.1,
            cells,
            uav_path,
            ugv_path,
            bottleneck: b,
            options: options.clone(),
            bound: std::sync::OnceLock::new(),
            optimum: std::sync::OnceLock::new(),
        }
    }

    /// The same from coverage paths given as points (both starting where the vehicles stand:
    /// `world.launch`), for planning the rest of a mission (`replan`): the UAV's path is
    /// densified to its footprint, the UGV's to its own; no sweep angle or cells.
    pub fn from_paths(
        world: &'w World,
        uav: &[Point],
        ugv: &[Point],
        options: &PlanOptions,
    ) -> Prepared<'w> {
        let f = &world.file;
        let path_of = |points: &[Point], mode: Mode| {
            let mut p = Path::start(world.launch);
            for q in points {
                if p.end().is_none_or(|e| e.dist(*q) > 1e-9) {
                    p.line_to(*q, mode);
                }
            }
            p
        };
        Prepared::from_arc_paths(
            world,
            ArcPath::new(path_of(uav, Mode::Cover).densified(f.uav.footprint)),
            ArcPath::new(path_of(ugv, Mode::Cover).densified(f.ugv.footprint)),
            (0.0, 0.0),
            (0, 0),
            options,
        )
    }

    /// Flight time of one cluster: `T - t_off - t_lnd - 2 t_max`.
    pub fn cluster_budget(&self) -> Result<f64, PlanError> {
        let flight = self
            .model
            .flight_budget()
            .map_err(|e| ScenarioError::BatteryTooSmall {
                path: self.world.path.clone(),
                message: e.to_string(),
            })?;
        let c = flight - 2.0 * self.t_max;
        if c <= 0.0 {
            return Err(ScenarioError::BatteryTooSmall {
                path: self.world.path.clone(),
                message: format!(
                    "{} s minus take-off and landing leaves {flight:.1} s of flight, less than twice the worst-case rendezvous cost t_max = {:.1} s: no sortie can cover anything",
                    self.model.battery, self.t_max
                ),
            }
            .into());
        }
        Ok(c)
    }

    /// The model and the two coverage paths, as the bounds read them.
    pub fn paths(&self) -> Paths<'_> {
        Paths {
            model: self.model,
            uav: &self.uav_path,
            ugv: &self.ugv_path,
        }
    }

    /// Lower bounds on overhead and makespan for these coverage paths (computed once).
    pub fn lower_bound(&self) -> LowerBound {
        *self.bound.get_or_init(|| lower_bound(self.paths()))
    }

    /// Leg boundaries along `pi_g` (distances; legs of `T - t_off - t_lnd` of driving).
    pub fn legs(&self) -> Vec<f64> {
        let flight = self.model.flight_budget().unwrap_or(f64::MIN_POSITIVE);
        cut(self.ugv_path.length(), flight * self.model.ugv_speed)
    }

    /// Clusters shorter than this are not split further.
    pub fn min_cluster(&self) -> f64 {
        (self.world.file.uav.footprint * 0.25).max(1e-3)
    }

    /// The exact optima over the in-order plan class, on instances small enough (see
    /// `optimum`); computed once.
    pub fn optimum(&self) -> Option<Optimum> {
        *self.optimum.get_or_init(|| exact_optimum(self.paths()))
    }
}
