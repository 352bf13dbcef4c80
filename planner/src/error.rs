//! Errors of the planning library. Every variant names the file and the field at fault.

use agcvg_shared::Point;
use std::path::PathBuf;

/// A scenario that cannot be planned, and why.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// A file could not be read.
    #[error("{path}: cannot read ({field}): {error}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The scenario field that names it.
        field: String,
        /// The I/O error (in the message, not a separate cause, so an error chain says it once).
        error: std::io::Error,
    },
    /// The TOML does not parse or does not fit the schema (unknown keys included).
    #[error("{path}: {message}")]
    Toml {
        /// The scenario file.
        path: PathBuf,
        /// The parser's message, with line and key.
        message: String,
    },
    /// A field holds a value the model cannot use.
    #[error("{path}: field `{field}` {problem}")]
    Field {
        /// The scenario file.
        path: PathBuf,
        /// Dotted field name.
        field: String,
        /// What is wrong.
        problem: String,
    },
    /// A mask or GeoJSON file is not usable.
    #[error("{path}: field `{field}`: {message}")]
    Region {
        /// The mask or GeoJSON file.
        path: PathBuf,
        /// The scenario field that names it.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// Masks of one scenario must share a size.
    #[error("{path}: field `{field}` is {got:?} pixels but `{reference}` is {expected:?}")]
    MaskSizeMismatch {
        /// The mask at fault.
        path: PathBuf,
        /// Its field.
        field: String,
        /// The field whose size is the reference.
        reference: String,
        /// (width, height) of the reference.
        expected: (usize, usize),
        /// (width, height) of this mask.
        got: (usize, usize),
    },
    /// A region with nothing to cover.
    #[error("{path}: field `{field}`: the region is empty (no pixel to cover)")]
    EmptyRegion {
        /// The scenario file.
        path: PathBuf,
        /// `uav.region` or `ugv.region`.
        field: String,
    },
    /// Part of the UGV's region cannot be reached on traversable ground.
    #[error("{path}: field `ugv.region`: {pixels} pixels cannot be reached from the launch point on `ugv.traversable` (one is at ({x:.2}, {y:.2}) m)", x = example.x, y = example.y)]
    Unreachable {
        /// The scenario file.
        path: PathBuf,
        /// Unreachable pixels.
        pixels: usize,
        /// One unreachable place, map frame.
        example: Point,
    },
    /// The battery cannot pay for even one sortie.
    #[error("{path}: field `uav.battery`: {message}")]
    BatteryTooSmall {
        /// The scenario file.
        path: PathBuf,
        /// What the numbers are.
        message: String,
    },
}

/// Why the planner could not produce a plan for a loaded scenario.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// The scenario itself is at fault.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// No plan within the model exists for this method (after repairs).
    #[error("no feasible plan ({method}): {reason}")]
    Infeasible {
        /// Method name.
        method: String,
        /// What could not be satisfied.
        reason: String,
    },
    /// A method produced a plan that breaks the model (a bug; the plan is never served).
    #[error("internal error: the {method} plan fails validation (not written): {}", violations.join("; "))]
    Invalid {
        /// The method.
        method: String,
        /// What the validator found.
        violations: Vec<String>,
    },
    /// The method name is not known.
    #[error("unknown method `{0}` (known: agcvg, greedy, agcvg+)")]
    UnknownMethod(String),
}
