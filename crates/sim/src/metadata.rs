//! What a run's `summary.json` records about how it was made, so a result can be traced to
//! its inputs: the scenario file and its hash, the overrides, the robot, the settings, the
//! version and the date.

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::scenario::Scenario;

/// The `run` object of `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunMetadata {
    /// The scenario file as given to `rauv sim` (a path).
    pub scenario_file: String,
    /// SHA-256 of the scenario file's bytes, before overrides (hex).
    pub scenario_sha256: String,
    /// The `--set KEY=VALUE` overrides applied on top of the file, in order.
    pub overrides: Vec<String>,
    /// The robot file the scenario names (a path).
    pub robot_file: String,
    /// The robot's name.
    pub robot: String,
    /// Control and allocation sample (s).
    pub dt_s: f64,
    /// Simulated time (s).
    pub duration_s: f64,
    /// The allocator settings every case ran with (each case sets its own mode).
    pub allocator: rauv_allocator::Settings,
    /// Version of rauv that ran it.
    pub rauv_version: String,
    /// When the run was written (UTC, RFC 3339).
    pub created_utc: String,
}

impl RunMetadata {
    /// The metadata of a run of `scenario`, stamped now.
    pub fn of(scenario: &Scenario) -> Self {
        Self {
            scenario_file: scenario.path.display().to_string(),
            scenario_sha256: scenario.source.sha256.clone(),
            overrides: scenario.source.overrides.clone(),
            robot_file: scenario.source.robot_file.display().to_string(),
            robot: scenario.robot.name().to_string(),
            dt_s: scenario.timing.dt_s,
            duration_s: scenario.timing.duration_s,
            allocator: scenario.allocator.clone(),
            rauv_version: env!("CARGO_PKG_VERSION").to_string(),
            created_utc: humantime::format_rfc3339_seconds(std::time::SystemTime::now())
                .to_string(),
        }
    }
}

/// SHA-256 of `bytes`, as lowercase hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sha256_of_a_known_text() {
        // The published test vector of FIPS 180-2 for "abc".
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }
}
