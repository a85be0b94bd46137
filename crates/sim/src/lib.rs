//! Closed-loop simulation of the reconfigurable robot from scenario files.
//!
//! A [`Scenario`] names a robot, a plant, controller gains, a mission (LOS path following,
//! station keeping, or legs) and a list of cases that fly the same mission with different
//! allocation (fixed angles, the paper's dynamic scheme, pseudo-inverse, a schedule of
//! angles). [`run_cases`] runs them in parallel; [`write_data`] writes the numbers a reader
//! compares: `summary.json` and one CSV per case (the figures and the comparison table are
//! drawn by `rauv-report`).
//!
//! ```no_run
//! use std::sync::atomic::AtomicUsize;
//! let scenario = rauv_sim::Scenario::load("scenarios/ellipse.toml").unwrap();
//! let progress: Vec<AtomicUsize> = scenario.cases.iter().map(|_| AtomicUsize::new(0)).collect();
//! let results: Vec<_> = rauv_sim::run_cases(&scenario, 2, &progress)
//!     .into_iter()
//!     .collect::<Result<_, _>>()
//!     .unwrap();
//! println!("{:.1}", results[0].summary.energy_criterion_n2_s);
//! ```

pub mod config_map;
mod error;
pub mod log;
pub mod metadata;
pub mod mission;
pub mod output;
pub mod overrides;
mod run;
pub mod scenario;
pub mod summary;
pub mod sweep;
pub mod trace;

use std::path::Path;

pub use error::SimError;
pub use log::Log;
pub use output::OutputDir;
pub use overrides::Override;
pub use run::{allocator_mode, run_case, run_cases, thruster_labels, CaseResult};
pub use scenario::{Case, CaseMode, Mission, Scenario};
pub use summary::{CaseSummary, FailedCase, Summary};
pub use trace::{Sample, Trace, DEMAND_COLUMNS, RESIDUAL_COLUMNS};

/// The finished cases and the failed ones, each in case order.
pub fn split_failures(
    scenario: &Scenario,
    results: Vec<Result<CaseResult, SimError>>,
) -> (Vec<CaseResult>, Vec<FailedCase>) {
    let mut finished = Vec::new();
    let mut failed = Vec::new();
    for (case, result) in scenario.cases.iter().zip(results) {
        match result {
            Ok(r) => finished.push(r),
            Err(e) => failed.push(FailedCase {
                name: case.name.clone(),
                error: e.to_string(),
            }),
        }
    }
    (finished, failed)
}

fn io_error(path: &Path, e: std::io::Error) -> SimError {
    SimError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Writes `summary.json` (the finished cases, the `failed` ones and the run's metadata) and
/// `<case>.csv` per finished case into `dir`, an existing folder (the staging folder of an
/// [`OutputDir`]). Returns the paths written.
pub fn write_data(
    dir: &Path,
    scenario: &Scenario,
    results: &[CaseResult],
    failed: &[FailedCase],
) -> Result<Vec<std::path::PathBuf>, SimError> {
    let mut written = Vec::new();
    let summary = Summary {
        scenario: scenario.name.clone(),
        run: metadata::RunMetadata::of(scenario),
        cases: results.iter().map(|r| r.summary.clone()).collect(),
        failed: failed.to_vec(),
    };
    let path = dir.join("summary.json");
    let json = serde_json::to_string_pretty(&summary).map_err(|e| SimError::Io {
        path: path.clone(),
        message: e.to_string(),
    })?;
    std::fs::write(&path, json + "\n").map_err(|e| io_error(&path, e))?;
    written.push(path);
    for r in results {
        let path = dir.join(format!("{}.csv", r.name));
        r.trace.write_csv(&path)?;
        written.push(path);
    }
    Ok(written)
}
