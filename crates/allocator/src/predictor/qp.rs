//! The QP of one SQP step as built at a linearisation point: `B`, `r`, the Hessian's
//! blocks, the gradient's data and the step box (see the module docs of
//! [`crate::predictor`]). Both solver paths read it.

use nalgebra::Vector6;
use rauv_geometry::{ColumnDerivatives, Robot};

use super::Linearisation;

/// Rows of a wrench.
pub(super) const WRENCH: usize = 6;

/// The built QP. Sized by [`StepQp::new`]; [`StepQp::assemble`] allocates nothing.
#[derive(Clone, Debug)]
pub(super) struct StepQp {
    pub joints: usize,
    pub thrusters: usize,
    /// Joint of each thruster.
    pub joint_of: Vec<Option<usize>>,
    /// The columns of `B = [J_alpha, A_k]` in the factorisation order: `A_k`'s (one per
    /// thruster), then `J_alpha`'s (one per joint).
    pub b_factor: Vec<Vector6<f64>>,
    /// `B` in the `dx` order, column-major 6 x (J + n).
    pub b_mat: Vec<f64>,
    /// `r = w - A_k F_k`.
    pub r: Vector6<f64>,
    /// `-lambda^T a_i'` per thruster (the nonzero entry of column i of `H_aF`).
    pub h_af: Vec<f64>,
    /// Diagonal of the exact `H_aa`.
    pub h_aa: Vec<f64>,
    /// `F_k`, for the gradient `2 F_k`.
    pub forces: Vec<f64>,
    /// The slack weight used, `min(rho, lambda_max / ||r||)`.
    pub rho: f64,
    /// The step box, in the `dx` order.
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
}

impl StepQp {
    pub fn new(robot: &Robot) -> Self {
        let (joints, thrusters) = (robot.joint_count(), robot.thruster_count());
        let dim = joints + thrusters;
        Self {
            joints,
            thrusters,
            joint_of: robot.mounts().iter().map(|m| m.joint()).collect(),
            b_factor: vec![Vector6::zeros(); dim],
            b_mat: vec![0.0; WRENCH * dim],
            r: Vector6::zeros(),
            h_af: vec![0.0; thrusters],
            h_aa: vec![0.0; joints],
            forces: vec![0.0; thrusters],
            rho: 1.0,
            lo: vec![0.0; dim],
            hi: vec![0.0; dim],
        }
    }

    /// Number of step variables, `J + n`.
    pub fn dim(&self) -> usize {
        self.joints + self.thrusters
    }

    /// Index in `dx` of position `k` of the factorisation order (thrusts, then angles).
    pub fn external(&self, k: usize) -> usize {
        if k < self.thrusters {
            self.joints + k
        } else {
            k - self.thrusters
        }
    }

    /// Everything but the factorisation: `B`, `r`, the Hessian's blocks, the slack weight
    /// and the step box at `at`, with `columns` the columns of A and their derivatives there.
    pub fn assemble(&mut self, columns: &[ColumnDerivatives], at: &Linearisation) {
        let (nj, n) = (self.joints, self.thrusters);
        assert_eq!(at.alpha_rad.len(), nj, "one angle per joint");
        assert_eq!(at.forces_n.len(), n, "one thrust per thruster");
        let lambda = at.multipliers;
        self.forces.copy_from_slice(at.forces_n);
        self.rho = at.slack_weight;
        self.h_aa.fill(0.0);
        // B's columns in the factorisation order: A_k, then J_alpha.
        self.b_factor[n..].fill(Vector6::zeros());
        let mut achieved = Vector6::zeros();
        for (i, col) in columns.iter().enumerate() {
            let f = at.forces_n[i];
            achieved += col.column * f;
            self.b_factor[i] = col.column;
            self.h_af[i] = 0.0;
            if let Some(j) = self.joint_of[i] {
                self.b_factor[n + j] += col.first * f;
                self.h_af[i] = -lambda.dot(&col.first);
                self.h_aa[j] -= lambda.dot(&col.second) * f;
            }
        }
        self.r = at.wrench - achieved;
        // B in the dx order, column-major, for the accessor and the reference path.
        for c in 0..n + nj {
            let e = self.external(c);
            self.b_mat[e * WRENCH..(e + 1) * WRENCH].copy_from_slice(self.b_factor[c].as_slice());
        }
        // Exact-penalty cap: a unit of unattained wrench is worth at most `limit`.
        let norm = self.r.norm();
        if norm * self.rho > at.multiplier_limit {
            self.rho = at.multiplier_limit / norm;
        }
        // Step box: the given angle box; thrusts stay in their box.
        for j in 0..nj {
            self.lo[j] = at.dalpha_lo[j];
            self.hi[j] = at.dalpha_hi[j];
        }
        for i in 0..n {
            self.lo[nj + i] = at.thrust_lo_n[i] - at.forces_n[i];
            self.hi[nj + i] = at.thrust_hi_n[i] - at.forces_n[i];
        }
    }

    /// `B dx` for a step in the dx order.
    pub fn b_times(&self, dx: &[f64]) -> Vector6<f64> {
        let mut bdx = Vector6::zeros();
        for (c, &d) in dx.iter().enumerate() {
            // Column c of B (dx order) is b_factor[internal(c)].
            let k = if c < self.joints {
                self.thrusters + c
            } else {
                c - self.joints
            };
            bdx += self.b_factor[k] * d;
        }
        bdx
    }

    /// The QP objective with the exact Hessian at a step `dx`:
    /// `1/2 dx^T H dx + g^T dx + rho/2 ||B dx - r||^2`.
    pub fn exact_objective(&self, dx: &[f64]) -> f64 {
        let nj = self.joints;
        let mut quad: f64 = self.h_aa.iter().zip(dx).map(|(h, d)| h * d * d).sum();
        let mut linear = 0.0;
        for i in 0..self.thrusters {
            let df = dx[nj + i];
            quad += 2.0 * df * df;
            if let Some(j) = self.joint_of[i] {
                quad += 2.0 * self.h_af[i] * dx[j] * df;
            }
            linear += 2.0 * self.forces[i] * df;
        }
        let s = self.b_times(dx) - self.r;
        0.5 * quad + linear + 0.5 * self.rho * s.norm_squared()
    }
}
