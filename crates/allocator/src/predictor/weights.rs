//! Per-thruster thrust weights in the predictor, by a change of variables.
//!
//! The predictor's QP minimises `||F||^2` (a thrust Hessian of `2 I`, which its dense,
//! low-rank and reference paths all rely on). With weights `W_F = diag(w)` the objective
//! `||W_F F||^2` is `||F~||^2` in the scaled thrusts `F~ = W_F F`, and `A F = A W_F^-1 F~`:
//! the same QP on columns (and their angle derivatives) divided by `w_i`, thrusts and
//! their bounds multiplied by `w_i`. Its angle step is the weighted problem's, its thrust
//! step `dF = W_F^-1 dF~` and its multipliers are those of `A F = w` unchanged. With every
//! weight 1 nothing is scaled (and no bit changes).
//!
//! # Memory
//! [`ThrustScaling::new`] allocates every buffer; the rest allocates nothing.

use nalgebra::Vector6;
use rauv_geometry::ColumnDerivatives;

/// The scaled inputs of one predictor build.
pub(crate) struct Scaled<'a> {
    pub columns: &'a [ColumnDerivatives],
    pub forces_n: &'a [f64],
    pub thrust_lo_n: &'a [f64],
    pub thrust_hi_n: &'a [f64],
}

/// The weights and the scratch for the scaled inputs.
#[derive(Clone, Debug)]
pub(crate) struct ThrustScaling {
    /// `w_i`, or `None` when every weight is 1.
    weights: Option<Vec<f64>>,
    columns: Vec<ColumnDerivatives>,
    forces: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
}

impl ThrustScaling {
    /// For the thrust weights `weights` (positive, one per thruster).
    pub(crate) fn new(weights: &[f64]) -> Self {
        let n = weights.len();
        let column = ColumnDerivatives {
            column: Vector6::zeros(),
            first: Vector6::zeros(),
            second: Vector6::zeros(),
        };
        let uniform_one = weights.iter().all(|&w| w == 1.0);
        // No scratch when nothing is scaled.
        let len = if uniform_one { 0 } else { n };
        Self {
            weights: (!uniform_one).then(|| weights.to_vec()),
            columns: vec![column; len],
            forces: vec![0.0; len],
            lo: vec![0.0; len],
            hi: vec![0.0; len],
        }
    }

    /// The predictor's inputs in the scaled thrusts (the given ones when every weight is 1).
    pub(crate) fn scale<'a>(
        &'a mut self,
        columns: &'a [ColumnDerivatives],
        forces_n: &'a [f64],
        thrust_lo_n: &'a [f64],
        thrust_hi_n: &'a [f64],
    ) -> Scaled<'a> {
        let Some(w) = &self.weights else {
            return Scaled {
                columns,
                forces_n,
                thrust_lo_n,
                thrust_hi_n,
            };
        };
        for (i, &wi) in w.iter().enumerate() {
            let c = &columns[i];
            self.columns[i] = ColumnDerivatives {
                column: c.column / wi,
                first: c.first / wi,
                second: c.second / wi,
            };
            self.forces[i] = forces_n[i] * wi;
            self.lo[i] = thrust_lo_n[i] * wi;
            self.hi[i] = thrust_hi_n[i] * wi;
        }
        Scaled {
            columns: &self.columns,
            forces_n: &self.forces,
            thrust_lo_n: &self.lo,
            thrust_hi_n: &self.hi,
        }
    }

    /// The thrust step of thruster `i` (N) from its scaled step.
    pub(crate) fn thrust_step(&self, i: usize, scaled_step: f64) -> f64 {
        self.weights
            .as_ref()
            .map_or(scaled_step, |w| scaled_step / w[i])
    }
}
