//! One way to turn a scenario file into a mission: load it, apply `--reserve`, plan with
//! [`plan_checked`] (which validates before anything is served). The `plan` and `serve` commands,
//! `sim` and the test harness all go through here.

use agcvg_planner::{plan_checked, Method, PlanError, PlanOptions, ScenarioError, World};
use agcvg_shared::Plan;
use std::path::{Path, PathBuf};

/// Why a scenario did not become a mission.
#[derive(Debug, thiserror::Error)]
pub enum MissionError {
    /// The scenario file is at fault.
    #[error(transparent)]
    Scenario(Box<ScenarioError>),
    /// `--reserve` does not fit the scenario's battery.
    #[error("{path}: --reserve: {message}")]
    Reserve {
        /// The scenario file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// No plan (or a plan that fails validation).
    #[error("{path}: cannot plan: {source}")]
    Plan {
        /// The scenario file.
        path: PathBuf,
        /// Why.
        source: Box<PlanError>,
    },
}

/// Reads a scenario file; `-` reads it from stdin (its files are then found from the working
/// directory).
pub fn read_world(path: &Path) -> Result<World, ScenarioError> {
    let outside = ALLOW_OUTSIDE.load(std::sync::atomic::Ordering::Relaxed);
    if !crate::is_stdio(path) {
        return World::load_with(path, outside);
    }
    let stdin = Path::new("<stdin>");
    let mut text = String::new();
    std::io::Read::read_to_string(&mut std::io::stdin(), &mut text).map_err(|error| {
        ScenarioError::Read {
            path: stdin.to_path_buf(),
            field: "scenario".into(),
            error,
        }
    })?;
    World::parse_with(&text, stdin, Path::new("."), outside)
}

/// Whether scenarios may name files outside their folder (`--allow-outside`); off by default.
static ALLOW_OUTSIDE: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Lets every scenario this process reads name files outside its own folder (absolute paths,
/// `..`, links out): for scenarios one trusts that share maps. Off by default.
pub fn allow_outside(on: bool) {
    ALLOW_OUTSIDE.store(on, std::sync::atomic::Ordering::Relaxed);
}

/// Loads a scenario and applies a battery reserve (overriding `[uav] reserve`).
pub fn load_world(path: &Path, reserve: Option<f64>) -> Result<World, MissionError> {
    let mut world = read_world(path).map_err(|e| MissionError::Scenario(Box::new(e)))?;
    if let Some(r) = reserve {
        world
            .set_reserve(r)
            .map_err(|message| MissionError::Reserve {
                path: path.to_path_buf(),
                message,
            })?;
    }
    Ok(world)
}

/// Loads, plans and validates one mission.
pub fn plan_mission(
    path: &Path,
    reserve: Option<f64>,
    method: Method,
    options: &PlanOptions,
) -> Result<(World, Plan), MissionError> {
    let world = load_world(path, reserve)?;
    // Planned as given, but a value no vehicle has (a typo such as `speed = 500`) is said.
    for w in world.implausible() {
        tracing::warn!(scenario = %path.display(), "implausible: {w}");
    }
    let plan = plan_checked(&world, method, options).map_err(|source| MissionError::Plan {
        path: path.to_path_buf(),
        source: Box::new(source),
    })?;
    Ok((world, plan))
}
