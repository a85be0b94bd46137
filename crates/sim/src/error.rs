//! Errors of the simulator crate.

use std::path::PathBuf;

/// What went wrong loading a scenario or running it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// A file could not be read or written.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The system's message.
        message: String,
    },
    /// A CSV file (a case log read back) is malformed.
    #[error("{path}, line {line}: {message}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// Line number (from 1; 1 is the header).
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A scenario file is not valid TOML or has an unknown, missing or mistyped key (the
    /// parser's message names the key and the line).
    #[error("{path}: {message}")]
    Parse {
        /// The scenario file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// A key of a scenario file has a value the simulator cannot use.
    #[error("{path}: `{key}`: {reason}")]
    Invalid {
        /// The scenario file.
        path: PathBuf,
        /// Dotted key, e.g. `cases[2].alpha_deg`.
        key: String,
        /// What is wrong.
        reason: String,
    },
    /// The robot file the scenario names is missing or invalid.
    #[error("{path}: key `robot`: {error}")]
    Robot {
        /// The scenario file.
        path: PathBuf,
        /// The robot file's error (it names the robot file).
        error: rauv_geometry::GeometryError,
    },
    /// `--case` names no case of the scenario.
    #[error("no case named `{name}` (cases: {available})")]
    UnknownCase {
        /// The name asked for.
        name: String,
        /// The scenario's case names, comma separated.
        available: String,
    },
    /// Another run holds the output folder.
    #[error("{path}: another rauv run is writing to this folder; wait for it or write elsewhere")]
    OutputInUse {
        /// The output folder.
        path: PathBuf,
    },
    /// The output folder holds something rauv did not write, which a run must not replace.
    #[error("{path}: not an output folder of rauv ({reason}); choose a new or empty folder")]
    OutputNotOurs {
        /// The folder.
        path: PathBuf,
        /// Why it is not replaceable.
        reason: String,
    },
    /// A run failed at some sample (a component reported an error).
    #[error("case `{case}` at t = {time_s:.2} s: {message}")]
    Run {
        /// The case.
        case: String,
        /// Simulated time of the failure (s).
        time_s: f64,
        /// The component's error.
        message: String,
    },
    /// A configuration-map grid step that is not a finite number > 0.
    #[error("step {step_deg} deg must be a finite number > 0")]
    MapStep {
        /// The step asked for (deg).
        step_deg: f64,
    },
    /// A configuration-map grid with more points than the limit.
    #[error(
        "a step of {step_deg} deg gives {points:.0} grid points, more than the limit of \
         {max_points}: take a larger step"
    )]
    MapTooLarge {
        /// Points the grid would have (a float: it may exceed any integer).
        points: f64,
        /// The limit.
        max_points: usize,
        /// The step asked for (deg).
        step_deg: f64,
    },
    /// A configuration-map region factor that is not a finite number >= 1.
    #[error("region factor {factor} must be a finite number >= 1")]
    MapRegionFactor {
        /// The factor asked for.
        factor: f64,
    },
    /// The LP or QP solver failed at a configuration-map point.
    #[error("map point at {alpha_deg:?} deg: {message}")]
    MapSolver {
        /// The point's joint angles (deg).
        alpha_deg: Vec<f64>,
        /// The solver's message.
        message: String,
    },
}
