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
//! **Convexification.** Because `H_FF = 2 I`, `H` is positive definite iff the Schur
//! complement `S = H_aa - 1/2 H_aF H_aF^T` is. Each thruster moves with one joint at most,
//! so the rows of `H_aF` have disjoint supports and `S` is diagonal: its eigenvalues are its
//! diagonal entries `S_j`. Where `S_j < eps` the predictor raises `H_{alpha_j alpha_j}` by
//! `eps - S_j`, the least increase making `S >= eps I`; elsewhere the Hessian is exact.
//!
//! **Least-squares form.** With `R = [[sqrt(S), 0], [H_Fa / sqrt 2, sqrt 2 I]]` (square,
//! block lower triangular) `R^T R = H`, and with `c = (H_aF F_k / sqrt(S), -sqrt 2 F_k)`
//! `R^T c = -g`, so `||R dx - c||^2 = dx^T H dx + 2 g^T dx + ||c||^2`. Hence the QP is
//! `min ||M dx - b||^2` with `M = [R; sqrt(rho) B]`, `b = [c; sqrt(rho) r]` (twice the QP
//! objective plus a constant), solved by [`BoxLsq`] warm-started from the previous active
//! set.
//!
//! **Multipliers.** The QP's Lagrangian, with the NLP's sign convention, has the term
//! `-lambda^T (B dx - s - r)`; stationarity in `s` gives `lambda_{k+1} = -rho s =
//! rho (r - B dx)`. With this convention `dJ*/dw = lambda` (tested by finite differences).
//!
//! # Memory
//! [`Predictor::new`] allocates every buffer; [`Predictor::build`] and [`Predictor::solve`]
//! allocate nothing. [`Predictor::solve_with_clarabel`] and [`Predictor::hessian`] allocate
//! (tests and benchmarks only).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, Vector6};
use rauv_geometry::Robot;

use crate::lsq::{BoxLsq, LsqOutcome, LsqProblem};

/// Rows of a wrench.
const WRENCH: usize = 6;
/// Clarabel's tolerance for the reference path (its default is 1e-8).
const CLARABEL_TOLERANCE: f64 = 1e-12;
/// Clarabel's iteration limit for the reference path.
const CLARABEL_MAX_ITERATIONS: u32 = 500;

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
    /// Thrust box (N): `[min, max]`, the same for every thruster.
    pub thrust_box_n: [f64; 2],
    /// Slack weight rho.
    pub slack_weight: f64,
    /// Smallest accepted eigenvalue eps of the Schur complement.
    pub min_eigenvalue: f64,
}

/// One SQP step's QP, built in preallocated buffers, and its solution.
#[derive(Clone, Debug)]
pub struct Predictor {
    joints: usize,
    thrusters: usize,
    /// Joint of each thruster.
    joint_of: Vec<Option<usize>>,
    /// `A_k`, column-major 6 x n.
    a: Vec<f64>,
    /// `B = [J_alpha, A_k]`, column-major 6 x (J + n).
    b_mat: Vec<f64>,
    /// `r = w - A_k F_k`.
    r: Vector6<f64>,
    /// `-lambda^T a_i'` per thruster (the nonzero entry of column i of `H_aF`).
    h_af: Vec<f64>,
    /// Diagonal of the (possibly raised) `H_aa`.
    h_aa: Vec<f64>,
    /// Schur complement diagonal after convexification.
    schur: Vec<f64>,
    /// `F_k`, for the gradient.
    forces: Vec<f64>,
    rho: f64,
    convexified: bool,
    /// `M = [R; sqrt(rho) B]`, column-major (dim + 6) x dim.
    m: Vec<f64>,
    /// `b = [c; sqrt(rho) r]`.
    rhs: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    /// The step dx.
    step: Vec<f64>,
    /// `lambda_{k+1}`.
    multipliers: Vector6<f64>,
    lsq: BoxLsq,
}

impl Predictor {
    /// Buffers for `robot` (its joint and thruster counts).
    pub fn new(robot: &Robot) -> Self {
        let (joints, thrusters) = (robot.joint_count(), robot.thruster_count());
        let dim = joints + thrusters;
        Self {
            joints,
            thrusters,
            joint_of: robot.mounts.iter().map(|m| m.joint).collect(),
            a: vec![0.0; WRENCH * thrusters],
            b_mat: vec![0.0; WRENCH * dim],
            r: Vector6::zeros(),
            h_af: vec![0.0; thrusters],
            h_aa: vec![0.0; joints],
            schur: vec![0.0; joints],
            forces: vec![0.0; thrusters],
            rho: 1.0,
            convexified: false,
            m: vec![0.0; (dim + WRENCH) * dim],
            rhs: vec![0.0; dim + WRENCH],
            lo: vec![0.0; dim],
            hi: vec![0.0; dim],
            step: vec![0.0; dim],
            multipliers: Vector6::zeros(),
            lsq: BoxLsq::new(dim + WRENCH, dim),
        }
    }

    /// Number of step variables, `J + n`.
    pub fn dim(&self) -> usize {
        self.joints + self.thrusters
    }

    /// Builds the QP at `at` (derivatives from [`Robot::column`], convexification, the
    /// least-squares form and the step box). Allocates nothing.
    ///
    /// # Panics
    /// If a slice length does not match the robot this predictor was made for.
    pub fn build(&mut self, robot: &Robot, at: &Linearisation) {
        let (nj, n) = (self.joints, self.thrusters);
        let dim = nj + n;
        assert_eq!(at.alpha_rad.len(), nj, "one angle per joint");
        assert_eq!(at.forces_n.len(), n, "one thrust per thruster");
        let lambda = at.multipliers;
        self.forces.copy_from_slice(at.forces_n);
        self.rho = at.slack_weight;
        self.b_mat.fill(0.0);
        self.h_aa.fill(0.0);
        let mut achieved = Vector6::zeros();
        for i in 0..n {
            let col = robot.column(i, at.alpha_rad);
            let f = at.forces_n[i];
            achieved += col.column * f;
            self.a[i * WRENCH..(i + 1) * WRENCH].copy_from_slice(col.column.as_slice());
            self.b_mat[(nj + i) * WRENCH..(nj + i + 1) * WRENCH]
                .copy_from_slice(col.column.as_slice());
            self.h_af[i] = 0.0;
            if let Some(j) = self.joint_of[i] {
                for (row, d) in col.first.iter().enumerate() {
                    self.b_mat[j * WRENCH + row] += d * f;
                }
                self.h_af[i] = -lambda.dot(&col.first);
                self.h_aa[j] -= lambda.dot(&col.second) * f;
            }
        }
        self.r = at.wrench - achieved;

        // Schur complement (diagonal) and the least increase of H_aa making it >= eps.
        self.schur.copy_from_slice(&self.h_aa);
        for i in 0..n {
            if let Some(j) = self.joint_of[i] {
                self.schur[j] -= 0.5 * self.h_af[i] * self.h_af[i];
            }
        }
        self.convexified = false;
        for j in 0..nj {
            if self.schur[j] < at.min_eigenvalue {
                self.h_aa[j] += at.min_eigenvalue - self.schur[j];
                self.schur[j] = at.min_eigenvalue;
                self.convexified = true;
            }
        }

        // M = [R; sqrt(rho) B], b = [c; sqrt(rho) r].
        let rows = dim + WRENCH;
        let sqrt2 = std::f64::consts::SQRT_2;
        let sqrt_rho = at.slack_weight.sqrt();
        self.m.fill(0.0);
        for j in 0..nj {
            self.m[j * rows + j] = self.schur[j].sqrt();
            self.rhs[j] = 0.0;
        }
        for i in 0..n {
            let col = nj + i;
            self.m[col * rows + col] = sqrt2;
            self.rhs[col] = -sqrt2 * at.forces_n[i];
            if let Some(j) = self.joint_of[i] {
                self.m[j * rows + col] = self.h_af[i] / sqrt2;
                self.rhs[j] += self.h_af[i] * at.forces_n[i];
            }
        }
        for j in 0..nj {
            self.rhs[j] /= self.schur[j].sqrt();
        }
        for c in 0..dim {
            for row in 0..WRENCH {
                self.m[c * rows + dim + row] = sqrt_rho * self.b_mat[c * WRENCH + row];
            }
        }
        for row in 0..WRENCH {
            self.rhs[dim + row] = sqrt_rho * self.r[row];
        }

        // Step box: the given angle box; thrusts stay in their box.
        let [f_min, f_max] = at.thrust_box_n;
        for j in 0..nj {
            self.lo[j] = at.dalpha_lo[j];
            self.hi[j] = at.dalpha_hi[j];
        }
        for i in 0..n {
            self.lo[nj + i] = f_min - at.forces_n[i];
            self.hi[nj + i] = f_max - at.forces_n[i];
        }
    }

    /// Solves the built QP with the dense active-set solver, from `dx = 0` and the previous
    /// active set, then sets the multipliers. Allocates nothing.
    pub fn solve(&mut self, max_iterations: usize) -> LsqOutcome {
        let dim = self.dim();
        self.step.fill(0.0);
        let problem = LsqProblem {
            rows: dim + WRENCH,
            cols: dim,
            m: &self.m,
            b: &self.rhs,
            lo: &self.lo,
            hi: &self.hi,
        };
        let outcome = self.lsq.solve(&problem, &mut self.step, max_iterations);
        self.update_multipliers();
        outcome
    }

    /// Solves the built QP in its original form (variables `dx` and the slack `s`, the
    /// equality `B dx - s = r`, objective `1/2 dx^T H dx + g^T dx + rho/2 ||s||^2`) with
    /// Clarabel, then sets the step and multipliers as [`Predictor::solve`] does. The
    /// reference for tests and benchmarks: it allocates and is far slower.
    ///
    /// # Errors
    /// Clarabel's status when it does not report `Solved` or `AlmostSolved`, or its setup
    /// error.
    pub fn solve_with_clarabel(&mut self) -> Result<(), String> {
        let dim = self.dim();
        let n_var = dim + WRENCH;
        let h = self.hessian();
        // P = blockdiag(H, rho I), upper triangle.
        let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
        for c in 0..dim {
            for row in 0..=c {
                if h[(row, c)] != 0.0 {
                    pi.push(row);
                    pj.push(c);
                    pv.push(h[(row, c)]);
                }
            }
        }
        for k in 0..WRENCH {
            pi.push(dim + k);
            pj.push(dim + k);
            pv.push(self.rho);
        }
        let p_mat = CscMatrix::new_from_triplets(n_var, n_var, pi, pj, pv);
        let mut q = vec![0.0; n_var];
        for i in 0..self.thrusters {
            q[self.joints + i] = 2.0 * self.forces[i];
        }
        // Zero cone B dx - s = r, pinned step variables; then the box as a nonnegative cone.
        let (mut ai, mut aj, mut av, mut rhs) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for row in 0..WRENCH {
            for c in 0..dim {
                let v = self.b_mat[c * WRENCH + row];
                if v != 0.0 {
                    ai.push(row);
                    aj.push(c);
                    av.push(v);
                }
            }
            ai.push(row);
            aj.push(dim + row);
            av.push(-1.0);
            rhs.push(self.r[row]);
        }
        for c in (0..dim).filter(|&c| self.lo[c] == self.hi[c]) {
            ai.push(rhs.len());
            aj.push(c);
            av.push(1.0);
            rhs.push(self.lo[c]);
        }
        let n_zero = rhs.len();
        for c in (0..dim).filter(|&c| self.lo[c] != self.hi[c]) {
            for (sign, bound) in [(1.0, self.hi[c]), (-1.0, -self.lo[c])] {
                ai.push(rhs.len());
                aj.push(c);
                av.push(sign);
                rhs.push(bound);
            }
        }
        let n_nonneg = rhs.len() - n_zero;
        let a_mat = CscMatrix::new_from_triplets(rhs.len(), n_var, ai, aj, av);
        let mut cones = vec![SupportedConeT::ZeroConeT(n_zero)];
        if n_nonneg > 0 {
            cones.push(SupportedConeT::NonnegativeConeT(n_nonneg));
        }
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(CLARABEL_MAX_ITERATIONS)
            .tol_gap_abs(CLARABEL_TOLERANCE)
            .tol_gap_rel(CLARABEL_TOLERANCE)
            .tol_feas(CLARABEL_TOLERANCE)
            .tol_ktratio(CLARABEL_TOLERANCE)
            .build()
            .map_err(|e| format!("clarabel settings: {e}"))?;
        let mut solver = DefaultSolver::new(&p_mat, &q, &a_mat, &rhs, &cones, settings)
            .map_err(|e| format!("clarabel setup: {e}"))?;
        solver.solve();
        match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                // Clip to the box: an interior-point solution may sit a hair outside.
                for c in 0..dim {
                    self.step[c] = solver.solution.x[c].clamp(self.lo[c], self.hi[c]);
                }
                self.update_multipliers();
                Ok(())
            }
            status => Err(format!("clarabel status {status:?}")),
        }
    }

    /// `lambda_{k+1} = rho (r - B dx)`.
    fn update_multipliers(&mut self) {
        let mut bdx = Vector6::zeros();
        for (c, &d) in self.step.iter().enumerate() {
            for row in 0..WRENCH {
                bdx[row] += self.b_mat[c * WRENCH + row] * d;
            }
        }
        self.multipliers = (self.r - bdx) * self.rho;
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
        -self.multipliers / self.rho
    }

    /// Whether the last build raised the Hessian's angle block.
    pub fn convexified(&self) -> bool {
        self.convexified
    }

    /// Diagonal of the Schur complement `S` of the Hessian used (after convexification).
    pub fn schur_complement(&self) -> &[f64] {
        &self.schur
    }

    /// `r = w - A_k F_k` of the last build.
    pub fn wrench_residual(&self) -> &Vector6<f64> {
        &self.r
    }

    /// The Hessian used (after convexification) as a dense `dim x dim` matrix, assembled
    /// from its blocks. Allocates: for tests and the Clarabel path.
    pub fn hessian(&self) -> DMatrix<f64> {
        let (nj, n) = (self.joints, self.thrusters);
        let mut h = DMatrix::zeros(nj + n, nj + n);
        for j in 0..nj {
            h[(j, j)] = self.h_aa[j];
        }
        for i in 0..n {
            h[(nj + i, nj + i)] = 2.0;
            if let Some(j) = self.joint_of[i] {
                h[(j, nj + i)] = self.h_af[i];
                h[(nj + i, j)] = self.h_af[i];
            }
        }
        h
    }

    /// Forgets the active set, so the next solve starts cold.
    pub fn forget_active_set(&mut self) {
        self.lsq.forget_active_set();
    }
}
