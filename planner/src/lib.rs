//! agcvg-planner: coverage planning for an energy-limited UAV and a UGV that recharges it
//! (AG-Cvg, Karapetyan et al., ICRA 2024), from a scenario file to a validated plan.
//!
//! Layout:
//! - `world`: loading a scenario file into masks on one grid (with `grid`, `polygon`, `georef`,
//!   `morphology`).
//! - `decomposition`: Boustrophedon Cell Decomposition and its Reeb graph.
//! - `postman`: cell order by a Chinese Postman walk.
//! - `coverage_path`: lanes, transits and the sweep direction (with `grid_path`, `path`, `hull`);
//!   `cell_paths`: the entry point choosing among one direction, a direction per cell and
//!   `ribbon` (strips swept along their skeleton), with `touch_up` for missed patches.
//! - `bottleneck`: the worst-case rendezvous cost `t_max` (with `kdtree`).
//! - `cluster`, `hungarian`: cutting paths into clusters and legs, and assigning them.
//! - `schedule`: playing sorties against the UGV's path under the time and energy model;
//!   `repair`: fixing a sortie over the battery where it stands.
//! - `agcvg`, `greedy`: the paper's method and baseline; `plus`: `agcvg+`, beyond the paper,
//!   with `sortie_dp` and `moving_base`; `bound`: lower bounds and `optimum`: exact optima of
//!   small instances, for the optimality gap; `planner` runs them and builds the plan file.
//! - `validate`, `metrics`, `coverage`: checking any plan against its scenario.
//! - `export`: WPL, QGroundControl plan, field-stack goals, GeoJSON and CSV exports.
//! - `synthetic`: seeded maps for tests and benchmarks, and the real-like suite.
//!
//! - `segments`: a plan cut into mission segments, an execution put back into a plan file.
//! - `service` (feature `service`): the ground-station planner service on zenoh.
//!
//! The planning library is synchronous, deterministic and knows nothing of zenoh, tokio or wall
//! clocks; only the `service` module, behind its feature, uses them.
#![deny(missing_docs)]

mod agcvg;
mod bottleneck;
mod bound;
mod cell_paths;
mod cluster;
mod compare;
mod coverage;
mod coverage_path;
mod decomposition;
mod error;
mod export;
mod georef;
mod greedy;
mod grid;
mod grid_path;
mod hull;
mod hungarian;
mod kdtree;
mod metrics;
mod morphology;
mod moving_base;
mod optimum;
mod path;
mod planner;
mod plus;
mod polygon;
mod postman;
mod render;
mod repair;
mod ribbon;
mod schedule;
mod segments;
#[cfg(feature = "service")]
mod service;
#[cfg(feature = "service")]
pub mod sim;
mod sortie_dp;
#[cfg(feature = "service")]
pub mod status;
pub mod synthetic;
mod touch_up;
mod validate;
mod world;

pub use bottleneck::{bottleneck, Bottleneck};
pub use bound::{lower_bound, LowerBound};
pub use cluster::cut;
pub use compare::{compare, format_table, CompareRow, MethodResult};
pub use coverage::Sweep;
pub use coverage_path::{best_coverage_path, CoveragePath, Coverer, SWEEP_ANGLES};
pub use decomposition::{decompose, Decomposition, Sampling};
pub use error::{PlanError, ScenarioError};
pub use export::{export, Axes, Axis, ExportError, ExportOptions, Format as ExportFormat};
pub use georef::{fit_world_file, parse_world_file, WorldFile};
pub use grid::{Grid, Mask};
pub use grid_path::Router;
pub use hungarian::assign;
pub use morphology::open as open_mask;
pub use optimum::{exact_optimum, Optimum};
pub use path::{ArcPath, Path};
pub use planner::{plan, Method, Outcome, PlanOptions, Prepared, ProgressSink};
pub use plus::{candidates, Candidate, WEIGHTS};
pub use render::{render_panels, render_svg};
pub use schedule::{Simulator, Sortie, SortieTiming, Timeline};
pub use segments::{execution_plan, split};
#[cfg(feature = "service")]
pub use service::{serve, Mission, ServeConfig, ServeError, ServeOutcome};
pub use sortie_dp::{sortie_dp, Hold, Shape, SortieProgram};
pub use validate::{position_at, validate, Report, ValidateOptions};
pub use world::World;
