//! Reports of rauv runs, apart from the simulator as a testbed is apart from its engine:
//! the SVG figures of a mission ([`figures`]) and of a configuration map ([`map_figures`]),
//! drawn by a small hand-written SVG plotter ([`plot`]), the comparison table of `rauv sim`,
//! and the writing of a run's or a map's whole output folder.

pub mod figures;
pub mod map_figures;
pub mod plot;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use rauv_sim::config_map::ConfigMap;
use rauv_sim::{CaseResult, FailedCase, OutputDir, Scenario, SimError};

pub use figures::Figure;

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

fn io_error(path: &Path, e: std::io::Error) -> SimError {
    SimError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Writes `figures` into `dir`; returns the paths written.
fn write_figures(dir: &Path, figures: Vec<Figure>) -> Result<Vec<PathBuf>, SimError> {
    figures
        .into_iter()
        .map(|figure| {
            let path = dir.join(&figure.file_name);
            std::fs::write(&path, figure.svg).map_err(|e| io_error(&path, e))?;
            Ok(path)
        })
        .collect()
}

/// Writes a run's outputs into `dir` (the staging folder of an [`OutputDir`]): the data of
/// [`rauv_sim::write_data`] (summary.json, one CSV per case) and the figures. Returns the
/// paths written.
pub fn write_outputs(
    dir: &Path,
    scenario: &Scenario,
    results: &[CaseResult],
    failed: &[FailedCase],
) -> Result<Vec<PathBuf>, SimError> {
    let mut written = rauv_sim::write_data(dir, scenario, results, failed)?;
    written.extend(write_figures(dir, figures::figures(scenario, results))?);
    Ok(written)
}

/// Writes a configuration map's outputs (map.json and its figures) into `claim`'s staging
/// folder and puts them in place; returns the folder.
pub fn write_map(claim: OutputDir, map: &ConfigMap) -> Result<PathBuf, SimError> {
    let path = claim.staging().join("map.json");
    let json = map.to_json().map_err(|e| SimError::Io {
        path: path.clone(),
        message: e.to_string(),
    })?;
    std::fs::write(&path, json).map_err(|e| io_error(&path, e))?;
    write_figures(claim.staging(), map_figures::figures(map))?;
    claim.commit()
}
