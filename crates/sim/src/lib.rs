//! Closed-loop simulation of the reconfigurable robot from scenario files.
//!
//! A [`Scenario`] names a robot, a plant, controller gains, a mission (LOS path following,
//! station keeping, or legs) and a list of cases that fly the same mission with different
//! allocation (fixed angles, the paper's dynamic scheme, pseudo-inverse, a schedule of
//! angles). [`run_cases`] runs them in parallel; [`write_outputs`] writes what a reader of
//! the paper wants to compare: `summary.json`, one CSV per case and SVG figures like the
//! paper's Figures 6-11.
//!
//! ```no_run
//! use std::sync::atomic::AtomicUsize;
//! let scenario = rauv_sim::Scenario::load("scenarios/ellipse.toml").unwrap();
//! let progress: Vec<AtomicUsize> = scenario.cases.iter().map(|_| AtomicUsize::new(0)).collect();
//! let results: Vec<_> = rauv_sim::run_cases(&scenario, 2, &progress)
//!     .into_iter()
//!     .collect::<Result<_, _>>()
//!     .unwrap();
//! println!("{}", rauv_sim::comparison_table(&results));
//! ```

pub mod config_map;
mod error;
pub mod figures;
pub mod log;
pub mod metadata;
pub mod mission;
pub mod output;
pub mod overrides;
pub mod plot;
mod run;
pub mod scenario;
pub mod summary;
pub mod sweep;
pub mod trace;

use std::fmt::Write as _;
use std::path::Path;

pub use error::SimError;
pub use log::Log;
pub use output::OutputDir;
pub use overrides::Override;
pub use run::{allocator_mode, run_case, run_cases, thruster_labels, CaseResult};
pub use scenario::{Case, CaseMode, Mission, Scenario};
pub use summary::{CaseSummary, FailedCase, Summary};
pub use trace::{Sample, Trace, DEMAND_COLUMNS, RESIDUAL_COLUMNS};

/// The comparison table printed by `rauv sim`: one line per case.
pub fn comparison_table(results: &[CaseResult]) -> String {
    let mut out = String::new();
    let width = results
        .iter()
        .map(|r| r.name.len())
        .max()
        .unwrap_or(4)
        .max(4);
    let _ = writeln!(
        out,
        "{:<width$}  {:>12}  {:>9}  {:>9}  {:>9}  {:>13}  {:>8}  {:>7}  {:>9}  {:>9}  {:>7}",
        "case",
        "sum|F|^2dt",
        "energy",
        "err rms",
        "err max",
        "final alpha",
        "travel",
        "sat",
        "res F rms",
        "res T rms",
        "wall",
    );
    let _ = writeln!(
        out,
        "{:<width$}  {:>12}  {:>9}  {:>9}  {:>9}  {:>13}  {:>8}  {:>7}  {:>9}  {:>9}  {:>7}",
        "", "(N^2 s)", "(Wh)", "(m)", "(m)", "(deg)", "(deg)", "(%)", "(N)", "(N m)", "(s)",
    );
    for r in results {
        let s = &r.summary;
        let alpha = if s.final_alpha_deg.is_empty() {
            "-".to_string()
        } else {
            s.final_alpha_deg
                .iter()
                .map(|a| format!("{a:.1}"))
                .collect::<Vec<_>>()
                .join("/")
        };
        // No tracking statistic when the run ended before `metrics.settle_s`.
        let error = |e: Option<f64>| e.map_or("-".to_string(), |e| format!("{e:.3}"));
        let _ = writeln!(
            out,
            "{:<width$}  {:>12.1}  {:>9.3}  {:>9}  {:>9}  {:>13}  {:>8.1}  {:>7.1}  {:>9.3}  {:>9.3}  {:>7.2}",
            r.name,
            s.energy_criterion_n2_s,
            s.electrical_energy_wh,
            error(s.error_rms_m),
            error(s.error_max_m),
            alpha,
            s.joint_travel_deg,
            100.0 * s.saturated_fraction,
            s.residual_force_rms_n,
            s.residual_torque_rms_n_m,
            r.wall_time_s,
        );
    }
    let legs: Vec<String> = results
        .iter()
        .filter_map(|r| {
            let l = r.summary.legs?;
            let warning = if l.completed < l.total {
                " (unfinished)"
            } else {
                ""
            };
            Some(format!("{} {}/{}{warning}", r.name, l.completed, l.total))
        })
        .collect();
    if !legs.is_empty() {
        let _ = writeln!(out, "legs completed: {}", legs.join(", "));
    }
    out
}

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

/// Writes `summary.json` (the finished cases, the `failed` ones and the run's metadata),
/// `<case>.csv` per finished case and the SVG figures into `dir`, an existing folder (the
/// staging folder of an [`OutputDir`]). Returns the paths written.
pub fn write_outputs(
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
    let figures = figures::figures(scenario, results);
    for figure in figures {
        let path = dir.join(&figure.file_name);
        std::fs::write(&path, figure.svg).map_err(|e| io_error(&path, e))?;
        written.push(path);
    }
    Ok(written)
}
