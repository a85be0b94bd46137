//! The predictor: one exact-Hessian SQP step of
//! `min ||F||^2  s.t.  A(alpha) F = w,  F box,  alpha box,  |dalpha| <= rate * dt`.
//!
//! Variables of the step, in this order: `dx = (dalpha_1..dalpha_J, dF_1..dF_n)`. With the
//! Lagrangian `L = ||F||^2 - lambda^T (A(alpha) F - w)` evaluated at the linearisation point
//! `(alpha_k, F_k, lambda_k)`, writing `a_i, a_i', a_i''` for column `i` of A and its first
//! and second derivative with respect to its own joint angle:
//! - gradient `g = (0, 2 F_k)`;
//! - Hessian `H_FF = 2 I`, `H_{alpha_j F_i} = -lambda^T a_i'` for the thrusters `i` on
//!   joint `j` (0 otherwise), `H_{alpha_j alpha_j} = -lambda^T sum_{i on j} a_i'' F_i`,
//!   `H_{alpha_j alpha_l} = 0` for `j != l` (each joint moves only its own columns);
//! - linearised equality with slack `s`: `B dx - s = r`, `B = [J_alpha, A_k]`,
//!   `J_alpha[:, j] = sum_{i on j} a_i' F_i`, `r = w - A_k F_k`.
//!
//! The QP `min 1/2 dx^T H dx + g^T dx + rho/2 ||s||^2` over the step box, with `s`
//! eliminated, is `min 1/2 dx^T H dx + g^T dx + rho/2 ||B dx - r||^2`.
//!
//! **Convexification.** The QP's Hessian is `T = H + rho B^T B`; it is convex iff the
//! Schur complement of its (always positive definite) thrust block,
//! `S = T_aa - T_aF T_FF^-1 T_Fa` (J x J), is positive semidefinite. Where the smallest
//! eigenvalue of `S` is below `eps`, `H_aa` is raised by `(eps - lambda_min(S)) I`, the
//! least multiple of the identity making `S >= eps I`; otherwise the Hessian is exact. (The
//! Schur complement of `H` alone, `H_aa - 1/2 H_aF H_aF^T`, is negative at many strict
//! local minima, where only the Hessian on the constraints' null space is positive, and
//! raising it there would break Theorem 1; `rho B^T B` supplies that curvature off the
//! null space.)
//!
//! **Least-squares form.** `T = L L^T` by Cholesky with the thrusts ordered first (so the
//! factor's trailing J x J block is the Cholesky factor of `S`, computed on the way);
//! with `q = g - rho B^T r` and `L c = -q`, `||L^T dx - c||^2 = dx^T T dx + 2 q^T dx +
//! ||c||^2`, twice the QP objective up to a constant. So the QP is `min ||M dx - b||^2`
//! with `M = L^T` (columns in the `dx` order above), `b = c`, solved by [`crate::lsq::BoxLsq`]
//! warm-started from the previous active set, unless the optimum with the thrusts free
//! already has them inside their box: with the thrusts eliminated, the angles solve a
//! J x J box least-squares problem in the trailing block of `L` (a back substitution when
//! its minimiser is inside the angle box, or the joints that left it held at their bound
//! and the others re-optimised when that satisfies its KKT conditions), and the thrusts
//! follow by back substitution.
//!
//! **Slack weight.** Where `w` is far from attainable at the current angles (45/45 on karst
//! asked for heave) a large fixed rho makes the model value nothing but the residual, and
//! `lambda = rho r` huge; the step then rushes toward the nearest configuration that
//! attains `w`, often a poor corner (90/45), and with uncapped multipliers the iteration
//! overflows. So the weight used is `rho_k = min(rho, lambda_max / ||r||)`: the squared
//! penalty scaled to the exact penalty `lambda_max ||A F - w||` with the same slope at the
//! current residual. When `w` is met to `lambda_max / rho` (always near a solution) it is
//! rho itself. The allocator also projects the carried multipliers onto
//! `||lambda|| <= lambda_max`.
//!
//! **Negative curvature.** Where the exact QP is nonconvex in the angles, the convexified
//! step can stall at a saddle: at 45/45 the first-order effect of a joint on the wrench
//! vanishes for symmetric thrusts, and only the bilinear term `-lambda^T a_i' dalpha dF_i`
//! shows that turning a joint while redistributing thrust reaches the missing wrench.
//! Then two more steps are tried, the angle step along the eigenvector of the smallest
//! eigenvalue of the exact `S` (either sign, scaled to the step box and clipped to it)
//! with the thrust step re-optimised (convex for fixed angles), and the step with the
//! lowest exact QP objective is kept.
//!
//! **Multipliers.** The QP's Lagrangian, with the NLP's sign convention, has the term
//! `-lambda^T (B dx - s - r)`; stationarity in `s` gives `lambda_{k+1} = -rho s =
//! rho (r - B dx)`. With this convention `dJ*/dw = lambda` (tested by finite differences).
//!
//! # Files
//! This file holds the step (build, solve, the negative-curvature candidates, the
//! multipliers); `qp.rs` the built QP, `curvature.rs` the convexification, `dense.rs` and
//! `low_rank.rs` the two solver paths ([`PredictorPath`]), `kernels.rs` the small dense
//! Cholesky and Jacobi kernels, `clarabel.rs` the reference solve.
//!
//! # Memory
//! [`Predictor::new`] allocates every buffer; [`Predictor::build`] and [`Predictor::solve`]
//! allocate nothing. [`Predictor::solve_with_clarabel`] and [`Predictor::hessian`] allocate
//! (tests and benchmarks only).

use nalgebra::{DMatrix, Vector6};
use rauv_geometry::{ColumnDerivatives, Robot};

use crate::lsq::LsqOutcome;

mod clarabel;
mod curvature;
mod dense;
mod kernels;
mod low_rank;
mod qp;
#[cfg(test)]
mod tests;
mod weights;

use curvature::Curvature;
use dense::DenseSolver;
use low_rank::{LowRankQp, StructuredQp};
use qp::StepQp;
pub(crate) use weights::ThrustScaling;

/// From this many thrusters on, and with at least [`LOW_RANK_THRUSTERS_PER_JOINT`]
/// thrusters per joint, [`Predictor::new`] takes the [`PredictorPath::LowRank`] path: its
/// subproblems cost `O(n + J^3)` each where the dense factor costs `(n + J)^3 / 3` once,
/// so it wins when the thrusters outnumber the joints. Measured crossover: see
/// `docs/performance.md` ("Scale") and the `predictor_paths` bench.
pub const LOW_RANK_MIN_THRUSTERS: usize = 24;
/// See [`LOW_RANK_MIN_THRUSTERS`].
pub const LOW_RANK_THRUSTERS_PER_JOINT: usize = 3;

/// How [`Predictor`] solves its QP.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PredictorPath {
    /// Dense Cholesky factor of the whole `(J + n) x (J + n)` Hessian and [`crate::lsq::BoxLsq`] on
    /// `M = L^T`: fastest for few thrusters.
    Dense,
    /// The thrusts eliminated through the wrench space in every active-set subproblem
    /// (`low_rank.rs`): linear in the thruster count.
    LowRank,
}

impl PredictorPath {
    /// The path for `n` thrusters on `joints` joints: [`PredictorPath::LowRank`] from
    /// [`LOW_RANK_MIN_THRUSTERS`] on with [`LOW_RANK_THRUSTERS_PER_JOINT`] per joint.
    pub fn for_size(n: usize, joints: usize) -> Self {
        if n >= LOW_RANK_MIN_THRUSTERS && n >= LOW_RANK_THRUSTERS_PER_JOINT * joints {
            Self::LowRank
        } else {
            Self::Dense
        }
    }
}
/// Where the SQP step is taken from and what it aims at.
#[derive(Clone, Copy, Debug)]
pub struct Linearisation<'a> {
    /// Joint angles `alpha_k` (rad), one per joint.
    pub alpha_rad: &'a [f64],
    /// Thrusts `F_k` (N), one per thruster, inside the thrust box.
    pub forces_n: &'a [f64],
    /// Multipliers `lambda_k` of `A F = w`.
    pub multipliers: &'a Vector6<f64>,
    /// Desired wrench `w`.
    pub wrench: &'a Vector6<f64>,
    /// Lower bounds of the angle step (rad), one per joint, `<= 0`.
    pub dalpha_lo: &'a [f64],
    /// Upper bounds of the angle step (rad), one per joint, `>= 0`.
    pub dalpha_hi: &'a [f64],
    /// Lower thrust bounds (N), one per thruster.
    pub thrust_lo_n: &'a [f64],
    /// Upper thrust bounds (N), one per thruster.
    pub thrust_hi_n: &'a [f64],
    /// Slack weight rho.
    pub slack_weight: f64,
    /// Smallest accepted eigenvalue eps of the Schur complement.
    pub min_eigenvalue: f64,
    /// Largest multiplier norm the slack may imply: the slack weight used is
    /// `min(rho, limit / ||r||)` (see the module docs).
    pub multiplier_limit: f64,
}

/// The solver of each path, with its own buffers.
#[derive(Clone, Debug)]
enum PathSolver {
    /// Boxed: its solvers' workspaces are far larger than the low-rank path's.
    Dense(Box<DenseSolver>),
    /// The step's and the negative-curvature candidates' solvers (separate warm starts).
    LowRank {
        main: Box<LowRankQp>,
        candidate: Box<LowRankQp>,
    },
}

/// One SQP step's QP, built in preallocated buffers, and its solution.
#[derive(Clone, Debug)]
pub struct Predictor {
    qp: StepQp,
    curvature: Curvature,
    solver: PathSolver,
    /// Columns of A and their derivatives at the linearisation point.
    columns: Vec<ColumnDerivatives>,
    /// The step dx.
    step: Vec<f64>,
    /// Bounds and step of the negative-curvature candidates, and whether one was taken.
    cand_lo: Vec<f64>,
    cand_hi: Vec<f64>,
    cand_step: Vec<f64>,
    curvature_step: bool,
    /// `lambda_{k+1}`.
    multipliers: Vector6<f64>,
}

impl Predictor {
    /// Buffers for `robot` (its joint and thruster counts), on the path for its size.
    pub fn new(robot: &Robot) -> Self {
        let size = (robot.thruster_count(), robot.joint_count());
        Self::with_path(robot, PredictorPath::for_size(size.0, size.1))
    }

    /// Buffers for `robot` on a given path (both give the same step up to rounding).
    pub fn with_path(robot: &Robot, path: PredictorPath) -> Self {
        let (joints, thrusters) = (robot.joint_count(), robot.thruster_count());
        let dim = joints + thrusters;
        let alpha0: Vec<f64> = robot.joints().iter().map(|j| j.min_rad).collect();
        let solver = match path {
            PredictorPath::Dense => {
                PathSolver::Dense(Box::new(DenseSolver::new(joints, thrusters)))
            }
            PredictorPath::LowRank => PathSolver::LowRank {
                main: Box::new(LowRankQp::new(joints, thrusters)),
                candidate: Box::new(LowRankQp::new(joints, thrusters)),
            },
        };
        Self {
            qp: StepQp::new(robot),
            curvature: Curvature::new(joints),
            solver,
            columns: (0..thrusters).map(|i| robot.column(i, &alpha0)).collect(),
            step: vec![0.0; dim],
            cand_lo: vec![0.0; dim],
            cand_hi: vec![0.0; dim],
            cand_step: vec![0.0; dim],
            curvature_step: false,
            multipliers: Vector6::zeros(),
        }
    }

    /// The path this predictor solves on.
    pub fn path(&self) -> PredictorPath {
        match self.solver {
            PathSolver::Dense(_) => PredictorPath::Dense,
            PathSolver::LowRank { .. } => PredictorPath::LowRank,
        }
    }

    /// Number of step variables, `J + n`.
    pub fn dim(&self) -> usize {
        self.qp.dim()
    }

    /// Builds the QP at `at` (derivatives from [`Robot::column`], convexification, the
    /// path's factorisation and the step box). Allocates nothing.
    ///
    /// # Panics
    /// If a slice length does not match the robot this predictor was made for.
    pub fn build(&mut self, robot: &Robot, at: &Linearisation) {
        robot.columns_into(at.alpha_rad, &mut self.columns);
        self.qp.assemble(&self.columns, at);
        self.factor(at.min_eigenvalue);
    }

    /// As [`Predictor::build`], with the columns of A and their derivatives at
    /// `at.alpha_rad` already evaluated (`columns[i] = robot.column(i, alpha)`): the
    /// allocator keeps them from the previous sample's corrector.
    ///
    /// # Panics
    /// As [`Predictor::build`], or if `columns` is not one per thruster.
    pub fn build_with_columns(&mut self, columns: &[ColumnDerivatives], at: &Linearisation) {
        assert_eq!(columns.len(), self.qp.thrusters, "one column per thruster");
        self.qp.assemble(columns, at);
        self.factor(at.min_eigenvalue);
    }

    /// The Schur complement, its convexification and, on the dense path, the factor.
    fn factor(&mut self, min_eigenvalue: f64) {
        match &mut self.solver {
            PathSolver::Dense(dense) => dense.factor(&self.qp, &mut self.curvature, min_eigenvalue),
            PathSolver::LowRank { main, .. } => {
                let exact = StructuredQp {
                    qp: &self.qp,
                    shift: 0.0,
                    lo: &self.qp.lo,
                    hi: &self.qp.hi,
                };
                // `N >= 2 I`: its factorisation fails only on non-finite input, which the
                // allocator's checks keep out; S is then non-finite and so is the step.
                if main
                    .schur_complement(&exact, &mut self.curvature.schur)
                    .is_none()
                {
                    self.curvature.schur.fill(f64::NAN);
                }
                self.curvature.convexify(min_eigenvalue);
            }
        }
    }

    /// Solves the built QP from `dx = 0` and the previous active set on this predictor's
    /// path, tries the negative-curvature steps where the exact Schur complement has a
    /// negative eigenvalue, then sets the multipliers. Allocates nothing.
    pub fn solve(&mut self, max_iterations: usize) -> LsqOutcome {
        let mut outcome = match &mut self.solver {
            PathSolver::Dense(dense) => dense.solve(
                &self.qp,
                &self.curvature.schur,
                &mut self.step,
                max_iterations,
            ),
            PathSolver::LowRank { main, .. } => {
                self.step.fill(0.0);
                let problem = StructuredQp {
                    qp: &self.qp,
                    shift: self.curvature.shift,
                    lo: &self.qp.lo,
                    hi: &self.qp.hi,
                };
                main.solve(&problem, &mut self.step, max_iterations)
            }
        };
        self.curvature_step = false;
        if self.curvature.smallest < 0.0 {
            let extra = self.try_curvature_steps(max_iterations);
            outcome.iterations += extra.iterations;
            outcome.converged &= extra.converged;
        }
        self.update_multipliers();
        outcome
    }

    /// Where the exact QP is nonconvex in the angles, the convexified step can stall at a
    /// saddle (e.g. 45/45 on karst asked for heave, where the first-order effect of a joint
    /// is nil). Try an angle step along the negative-curvature direction, both signs, as
    /// long as the box allows, with the thrust step re-optimised (convex for fixed angles),
    /// and keep whichever of the three steps has the lowest exact QP objective.
    fn try_curvature_steps(&mut self, max_iterations: usize) -> LsqOutcome {
        let nj = self.qp.joints;
        let (lo, hi) = (&self.qp.lo, &self.qp.hi);
        let mut best = self.qp.exact_objective(&self.step);
        let mut outcome = LsqOutcome {
            iterations: 0,
            converged: true,
        };
        // Scale the direction so its largest component spans the widest angle range, then
        // clip to the box: at a corner of the box only the feasible part of it remains.
        let direction = &self.curvature.direction;
        let widest = (0..nj).map(|j| hi[j] - lo[j]).fold(0.0, f64::max);
        let largest = direction.iter().fold(0.0, |m: f64, v| m.max(v.abs()));
        if !(widest > 0.0 && largest > 0.0) {
            return outcome;
        }
        for sign in [1.0, -1.0] {
            self.cand_lo.copy_from_slice(lo);
            self.cand_hi.copy_from_slice(hi);
            self.cand_step.copy_from_slice(&self.step);
            let mut moves = false;
            for j in 0..nj {
                let d = (sign * direction[j] * widest / largest).clamp(lo[j], hi[j]);
                moves |= d != 0.0;
                self.cand_lo[j] = d;
                self.cand_hi[j] = d;
            }
            if !moves {
                continue;
            }
            let o = match &mut self.solver {
                PathSolver::Dense(dense) => dense.solve_candidate(
                    &self.qp,
                    &self.cand_lo,
                    &self.cand_hi,
                    &mut self.cand_step,
                    max_iterations,
                ),
                PathSolver::LowRank { candidate, .. } => {
                    let problem = StructuredQp {
                        qp: &self.qp,
                        shift: self.curvature.shift,
                        lo: &self.cand_lo,
                        hi: &self.cand_hi,
                    };
                    candidate.solve(&problem, &mut self.cand_step, max_iterations)
                }
            };
            outcome.iterations += o.iterations;
            outcome.converged &= o.converged;
            let value = self.qp.exact_objective(&self.cand_step);
            if value < best {
                best = value;
                self.step.copy_from_slice(&self.cand_step);
                self.curvature_step = true;
            }
        }
        outcome
    }

    /// The QP objective with the exact Hessian at a step `dx`:
    /// `1/2 dx^T H dx + g^T dx + rho/2 ||B dx - r||^2`.
    pub fn exact_objective(&self, dx: &[f64]) -> f64 {
        self.qp.exact_objective(dx)
    }

    /// Whether the last solve took a negative-curvature step instead of the convexified one.
    pub fn took_curvature_step(&self) -> bool {
        self.curvature_step
    }

    /// `lambda_{k+1} = rho (r - B dx)`.
    fn update_multipliers(&mut self) {
        self.multipliers = (self.qp.r - self.qp.b_times(&self.step)) * self.qp.rho;
    }

    /// The step `dx = (dalpha, dF)` of the last solve.
    pub fn step(&self) -> &[f64] {
        &self.step
    }

    /// The multipliers `lambda_{k+1}` of the last solve.
    pub fn multipliers(&self) -> &Vector6<f64> {
        &self.multipliers
    }

    /// The slack `s = B dx - r = -lambda_{k+1} / rho` of the last solve.
    pub fn slack(&self) -> Vector6<f64> {
        -self.multipliers / self.qp.rho
    }

    /// The slack weight used by the last build, `min(rho, lambda_max / ||r||)`.
    pub fn slack_weight_used(&self) -> f64 {
        self.qp.rho
    }

    /// Whether the last build raised the Hessian's angle block.
    pub fn convexified(&self) -> bool {
        self.curvature.convexified
    }

    /// The Schur complement `S` of the QP's Hessian used (after convexification), J x J
    /// column-major.
    pub fn schur_complement(&self) -> &[f64] {
        &self.curvature.schur
    }

    /// How much the Hessian's angle block was raised (`0` when it is exact).
    pub fn hessian_shift(&self) -> f64 {
        self.curvature.shift
    }

    /// `B = [J_alpha, A_k]` of the last build, column-major 6 x dim.
    pub fn constraint_jacobian(&self) -> &[f64] {
        &self.qp.b_mat
    }

    /// `r = w - A_k F_k` of the last build.
    pub fn wrench_residual(&self) -> &Vector6<f64> {
        &self.qp.r
    }

    /// The Hessian used (after convexification) as a dense `dim x dim` matrix, assembled
    /// from its blocks. Allocates: for tests and the Clarabel path.
    pub fn hessian(&self) -> DMatrix<f64> {
        let (nj, n) = (self.qp.joints, self.qp.thrusters);
        let mut h = DMatrix::zeros(nj + n, nj + n);
        for j in 0..nj {
            h[(j, j)] = self.qp.h_aa[j] + self.curvature.shift;
        }
        for i in 0..n {
            h[(nj + i, nj + i)] = 2.0;
            if let Some(j) = self.qp.joint_of[i] {
                h[(j, nj + i)] = self.qp.h_af[i];
                h[(nj + i, j)] = self.qp.h_af[i];
            }
        }
        h
    }

    /// Forgets the active set, so the next solve starts cold.
    pub fn forget_active_set(&mut self) {
        match &mut self.solver {
            PathSolver::Dense(dense) => dense.forget_active_set(),
            PathSolver::LowRank { main, .. } => main.forget_active_set(),
        }
    }
}
