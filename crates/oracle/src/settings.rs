//! The oracle's settings, with documented defaults.

use serde::{Deserialize, Serialize};

use crate::error::OracleError;

/// How the sequential convex programme searches.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OracleSettings {
    /// Constant-configuration starts: this many angles per joint, at the centres of as many
    /// equal cells of its range (`points^joints` starts; the limits themselves are
    /// avoided: karst's 45/45 is singular). Default 3 (52.5, 67.5, 82.5 deg on karst).
    pub start_grid_points: usize,
    /// Initial trust-region radius (deg): each angle moves at most this far from the
    /// linearisation point in one iteration. Default 5.
    pub trust_region_deg: f64,
    /// Largest trust-region radius (deg). Default 45.
    pub max_trust_region_deg: f64,
    /// A start stops when the trust region shrinks below this (deg). Default 1e-4.
    pub min_trust_region_deg: f64,
    /// Every start is searched until the quadratic model predicts a decrease below this
    /// fraction of the objective's thrust part `sum ||W_F F||^2` (not of the whole
    /// objective: a large unattainable-demand penalty would stop the search at once).
    /// Default 1e-3.
    pub screening_tolerance: f64,
    /// The best starts after screening are searched on until the model predicts a decrease
    /// below this fraction of the objective's thrust part. Default 1e-5.
    pub tolerance: f64,
    /// How many of the best starts after screening are refined. Default 3.
    pub refined_starts: usize,
    /// Iteration cap of a start's screening: a start still far from converged after it
    /// (e.g. one where much of the demand is unattainable) stops there. Default 10.
    pub screening_max_iterations: usize,
    /// Iteration cap per start, screening and refinement together (each iteration one
    /// sparse QP over the whole horizon). Default 60.
    pub max_iterations: usize,
    /// Active-set iteration cap of the thrust solve at fixed angles. Default 100.
    pub thrust_max_iterations: usize,
    /// Smallest curvature (N^2/rad^2) of the quadratic model in each angle, after the
    /// Lagrangian's Hessian is convexified. Default 1e-3.
    pub min_curvature: f64,
    /// Worker threads for the starts (each start on one thread). Default 1.
    pub threads: usize,
}

impl Default for OracleSettings {
    fn default() -> Self {
        Self {
            start_grid_points: 3,
            trust_region_deg: 5.0,
            max_trust_region_deg: 45.0,
            min_trust_region_deg: 1e-4,
            screening_tolerance: 1e-3,
            tolerance: 1e-5,
            refined_starts: 3,
            screening_max_iterations: 10,
            max_iterations: 60,
            thrust_max_iterations: 100,
            min_curvature: 1e-3,
            threads: 1,
        }
    }
}

impl OracleSettings {
    /// Checks every setting's range.
    pub fn validate(&self) -> Result<(), OracleError> {
        let invalid = |name, value, reason| OracleError::InvalidSetting {
            name,
            value,
            reason,
        };
        let counts = [
            ("start_grid_points", self.start_grid_points),
            ("refined_starts", self.refined_starts),
            ("screening_max_iterations", self.screening_max_iterations),
            ("max_iterations", self.max_iterations),
            ("thrust_max_iterations", self.thrust_max_iterations),
            ("threads", self.threads),
        ];
        for (name, value) in counts {
            if value == 0 {
                return Err(invalid(name, 0.0, "must be at least 1"));
            }
        }
        let radii = [
            ("trust_region_deg", self.trust_region_deg),
            ("max_trust_region_deg", self.max_trust_region_deg),
            ("min_trust_region_deg", self.min_trust_region_deg),
            ("screening_tolerance", self.screening_tolerance),
            ("tolerance", self.tolerance),
            ("min_curvature", self.min_curvature),
        ];
        for (name, value) in radii {
            if !(value.is_finite() && value > 0.0) {
                return Err(invalid(name, value, "must be finite and positive"));
            }
        }
        if self.min_trust_region_deg > self.trust_region_deg
            || self.trust_region_deg > self.max_trust_region_deg
        {
            return Err(invalid(
                "trust_region_deg",
                self.trust_region_deg,
                "must lie between min_trust_region_deg and max_trust_region_deg",
            ));
        }
        Ok(())
    }
}
