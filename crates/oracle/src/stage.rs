//! The thrusts at fixed angles: per sample, the allocator's corrector problem (eq. 15),
//! `min_F ||W_F F||^2 + ||W_B (A(alpha) F - w)||^2  s.t.  F_min <= F <= F_max`, solved
//! exactly by the allocator's active-set solver. The oracle's objective is the sum of
//! these optima over the samples, so every schedule it reports is priced exactly.

use rauv_allocator::corrector::Corrector;
use rauv_allocator::Settings;
use rauv_geometry::{ColumnDerivatives, Robot};

use crate::error::OracleError;

/// Wrench components.
pub(crate) const WRENCH: usize = 6;

/// The exact per-sample thrust solve, with its buffers.
pub(crate) struct Stages<'a> {
    robot: &'a Robot,
    corrector: Corrector,
    lo: Vec<f64>,
    hi: Vec<f64>,
    columns: Vec<ColumnDerivatives>,
    /// A(alpha), column-major 6 x n.
    a: Vec<f64>,
    max_iterations: usize,
    thrust_weight: f64,
}

/// An angle trajectory priced sample by sample (all sample-major).
#[derive(Clone, Debug)]
pub(crate) struct Priced {
    /// Angles, `samples x joints` (rad).
    pub alpha: Vec<f64>,
    /// The optimal thrusts at those angles, `samples x thrusters` (N).
    pub forces: Vec<f64>,
    /// Sum over the samples of the corrector objective (N^2, not yet times dt).
    pub total: f64,
    /// Its thrust part, the sum of `||W_F F||^2` (N^2): the scale of the stopping test,
    /// since where demand is unattainable the weighted slack can exceed it by orders of
    /// magnitude and would hide every saving of thrust.
    pub effort: f64,
}

impl<'a> Stages<'a> {
    pub fn new(robot: &'a Robot, allocator: &Settings, max_iterations: usize) -> Self {
        let n = robot.thruster_count();
        let (lo, hi) = robot.thrust_limits_n();
        Self {
            robot,
            corrector: Corrector::new(
                n,
                &vec![allocator.thrust_weight; n],
                &allocator.wrench_weights,
            ),
            lo,
            hi,
            columns: column_buffer(n),
            a: vec![0.0; WRENCH * n],
            max_iterations,
            thrust_weight: allocator.thrust_weight,
        }
    }

    /// The optimal thrusts of sample `sample` at angles `alpha` for demand `w` into
    /// `forces` (also the warm start), and their objective.
    pub fn solve(
        &mut self,
        sample: usize,
        alpha: &[f64],
        w: &[f64; WRENCH],
        forces: &mut [f64],
    ) -> Result<f64, OracleError> {
        self.robot.columns_into(alpha, &mut self.columns);
        for (c, col) in self.columns.iter().zip(self.a.chunks_exact_mut(WRENCH)) {
            col.copy_from_slice(c.column.as_slice());
        }
        let outcome =
            self.corrector
                .solve(&self.a, w, &self.lo, &self.hi, forces, self.max_iterations);
        if !outcome.converged {
            return Err(OracleError::ThrustSolve {
                sample,
                iterations: outcome.iterations,
            });
        }
        Ok(self.corrector.objective(forces))
    }

    /// Prices the angle trajectory `alpha` (`samples x joints`), warm-starting each
    /// sample's thrusts from `warm` (`samples x thrusters`) when given.
    pub fn price(
        &mut self,
        demands: &[[f64; WRENCH]],
        alpha: Vec<f64>,
        warm: Option<&[f64]>,
    ) -> Result<Priced, OracleError> {
        let (n, nj) = (self.robot.thruster_count(), self.robot.joint_count());
        let mut forces = warm.map_or_else(|| vec![0.0; demands.len() * n], <[f64]>::to_vec);
        let mut total = 0.0;
        for (k, w) in demands.iter().enumerate() {
            let angles = &alpha[k * nj..(k + 1) * nj];
            total += self.solve(k, angles, w, &mut forces[k * n..(k + 1) * n])?;
        }
        let effort = self.thrust_weight.powi(2) * forces.iter().map(|f| f * f).sum::<f64>();
        Ok(Priced {
            alpha,
            forces,
            total,
            effort,
        })
    }
}

/// A buffer for the `n` columns of A and their derivatives.
pub(crate) fn column_buffer(n: usize) -> Vec<ColumnDerivatives> {
    let zero = ColumnDerivatives {
        column: Default::default(),
        first: Default::default(),
        second: Default::default(),
    };
    vec![zero; n]
}
