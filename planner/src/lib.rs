//! agcvg-planner: coverage planning for an energy-limited UAV and a UGV that recharges it
//! (AG-Cvg, Karapetyan et al., ICRA 2024), from a scenario file to a validated plan.
//!
//! The folders follow the pipeline, in the paper's order:
//! - `map`: a scenario file loaded into masks on one grid (`world`, with `grid`, `polygon`,
//!   `georef`, `morphology`).
//! - `coverage`: step 1, the coverage paths (Boustrophedon decomposition, the Chinese Postman
//!   cell order, lanes and directions, ribbons along skeletons, touch-ups).
//! - `rendezvous`: steps 2 to 4 as every method uses them: `t_max` (`bottleneck`), clusters and
//!   legs (`cluster`), their assignment (`hungarian`), and sorties played against the UGV's path
//!   under the time and energy model (`schedule`).
//! - `prepare`: what every method starts from ([`Prepared`]: both paths and `t_max`).
//! - `method`: the methods on top of it (`agcvg`, `greedy`, `plus` with `sortie_dp` and
//!   `moving_base`, the shared `repair`), the plan file, and [`plan_checked`], the one way
//!   every entry point plans.
//! - `bound`: lower bounds and exact optima of small instances, for the optimality gap.
//! - `check`: the validator, metrics and swept coverage, for any plan or execution.
//! - `render`, `export`: SVG pictures; WPL, QGroundControl plan, field-stack goals, GeoJSON and
//!   CSV exports.
//! - `segments`: a plan cut into the mission segments the runtime serves.
//! - `compare`: every method on many scenarios (the paper's experiment); `synthetic`: seeded
//!   maps for tests and benchmarks, and the real-like suite.
//!
//! The library is synchronous and deterministic and knows nothing of zenoh, tokio or wall
//! clocks: the ground station (`agcvg-station`) and the agents run it.
#![deny(missing_docs)]

mod bound;
mod check;
mod compare;
mod coverage;
mod error;
mod export;
mod map;
mod method;
mod prepare;
mod render;
mod rendezvous;
mod replan;
mod segments;
pub mod synthetic;

pub use bound::optimum::{exact_optimum, Optimum};
pub use bound::{lower_bound, LowerBound, Paths};
pub use check::coverage::Sweep;
pub use check::metrics::compute as compute_metrics;
pub use check::validate::{position_at, validate, Report, ValidateOptions};
pub use compare::{compare, compare_loaded, format_table, CompareRow, MethodResult};
pub use coverage::coverage_path::{best_coverage_path, CoveragePath, Coverer, SWEEP_ANGLES};
pub use coverage::decomposition::{decompose, Decomposition, Sampling};
pub use coverage::grid_path::Router;
pub use coverage::path::{ArcPath, Path};
pub use error::{PlanError, ScenarioError};
pub use export::{
    export, fence, keep_inside, land_style, rally_points, sorties, Axes, Axis, Export, ExportError,
    ExportOptions, Firmware, Format as ExportFormat, FramePreset, Frames, MissionItem, Moved,
    SortieSpan, UavOrigin, DEFAULT_FENCE_MARGIN, INSIDE_SEARCH_M,
};
pub use map::files::{read_limited, read_text_limited, MAX_PLAN, MAX_TEXT};
pub use map::georef::{fit_world_file, parse_world_file, WorldFile};
pub use map::grid::{Grid, Mask};
pub use map::morphology::open as open_mask;
pub use map::world::World;
pub use method::plus::{candidates, Candidate, WEIGHTS};
pub use method::sortie_dp::{sortie_dp, Hold, Shape, SortieProgram};
pub use method::{plan, plan_checked, Method};
pub use prepare::{Outcome, PlanOptions, Prepared, ProgressSink};
pub use render::{render_panels, render_svg};
pub use rendezvous::bottleneck::{bottleneck, Bottleneck};
pub use rendezvous::cluster::cut;
pub use rendezvous::hungarian::assign;
pub use rendezvous::schedule::{Simulator, Sortie, SortieTiming, Timeline};
pub use replan::{replan_rest, Abandoned};
pub use segments::split;
