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
//! with `M = L^T` (columns in the `dx` order above), `b = c`, solved by [`BoxLsq`]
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
//! # Memory
//! [`Predictor::new`] allocates every buffer; [`Predictor::build`] and [`Predictor::solve`]
//! allocate nothing. [`Predictor::solve_with_clarabel`] and [`Predictor::hessian`] allocate
//! (tests and benchmarks only).

use nalgebra::{DMatrix, Vector6};
use rauv_geometry::{ColumnDerivatives, Robot};

use crate::lsq::{BoxLsq, LsqOutcome, LsqProblem};
use crate::predictor_low_rank::{LowRankQp, StructuredQp};
use crate::reference;

/// Rows of a wrench.
const WRENCH: usize = 6;
/// The step size (joints + thrusters) for which the hot loops (the factorisation, the
/// back substitution) are also compiled with it as a constant, so that the compiler
/// unrolls them and drops their bounds checks: karst's 2 + 7. Any other size runs the same
/// code with run-time bounds, with the same results.
const SIZED_DIM: usize = 9;
/// The joint count for which the eigenvalue solve is compiled the same way: karst's 2.
const SIZED_JOINTS: usize = 2;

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
    /// Dense Cholesky factor of the whole `(J + n) x (J + n)` Hessian and [`BoxLsq`] on
    /// `M = L^T`: fastest for few thrusters.
    Dense,
    /// The thrusts eliminated through the wrench space in every active-set subproblem
    /// (`crate::predictor_low_rank`): linear in the thruster count.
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
    /// Thrust box (N): `[min, max]`, the same for every thruster.
    pub thrust_box_n: [f64; 2],
    /// Slack weight rho.
    pub slack_weight: f64,
    /// Smallest accepted eigenvalue eps of the Schur complement.
    pub min_eigenvalue: f64,
    /// Largest multiplier norm the slack may imply: the slack weight used is
    /// `min(rho, limit / ||r||)` (see the module docs).
    pub multiplier_limit: f64,
}

/// One SQP step's QP, built in preallocated buffers, and its solution.
#[derive(Clone, Debug)]
pub struct Predictor {
    joints: usize,
    thrusters: usize,
    path: PredictorPath,
    /// Joint of each thruster.
    joint_of: Vec<Option<usize>>,
    /// Columns of A and their derivatives at the linearisation point.
    columns: Vec<ColumnDerivatives>,
    /// `B = [J_alpha, A_k]`, column-major 6 x (J + n).
    b_mat: Vec<f64>,
    /// The columns of B in the factorisation order (thrusts, then angles).
    b_factor: Vec<Vector6<f64>>,
    /// `r = w - A_k F_k`.
    r: Vector6<f64>,
    /// `-lambda^T a_i'` per thruster (the nonzero entry of column i of `H_aF`).
    h_af: Vec<f64>,
    /// Diagonal of the exact `H_aa`.
    h_aa: Vec<f64>,
    /// The shift added to `H_aa`'s diagonal (0 when the Hessian is exact).
    shift: f64,
    /// `T = H + rho B^T B` with thrusts first, overwritten by its Cholesky factor `L`
    /// (lower triangle), column-major dim x dim.
    t: Vec<f64>,
    /// `q = g - rho B^T r` in the same order, then `c = -L^-1 q`.
    q: Vec<f64>,
    /// Schur complement `S` (after the shift), column-major J x J.
    schur: Vec<f64>,
    /// Scratch for the eigenvalue solve, J x J, and its eigenvectors.
    eig: Vec<f64>,
    eigvec: Vec<f64>,
    /// Smallest eigenvalue of the exact Schur complement, and its unit eigenvector.
    curvature: f64,
    direction: Vec<f64>,
    /// A step in the factorisation order (thrusts, then angles).
    y: Vec<f64>,
    /// The angles' box QP with the thrusts free (`L_S^T`, J x J column-major), its step
    /// and solver.
    angle_m: Vec<f64>,
    angle_step: Vec<f64>,
    angle_lsq: BoxLsq,
    /// The held joints' guess: which joints are held, the free ones, and `S_ff` and the
    /// right-hand side of their equations (then their solution).
    held: Vec<bool>,
    free: Vec<usize>,
    free_s: Vec<f64>,
    free_rhs: Vec<f64>,
    /// Bounds, step and solver of the negative-curvature candidates.
    cand_lo: Vec<f64>,
    cand_hi: Vec<f64>,
    cand_step: Vec<f64>,
    cand_lsq: BoxLsq,
    curvature_step: bool,
    /// `F_k`, for the gradient.
    forces: Vec<f64>,
    rho: f64,
    convexified: bool,
    /// `M = L^T` with columns in the `dx` order, column-major dim x dim, and whether it
    /// is formed for the current build.
    m: Vec<f64>,
    m_formed: bool,
    lo: Vec<f64>,
    hi: Vec<f64>,
    /// The step dx.
    step: Vec<f64>,
    /// `lambda_{k+1}`.
    multipliers: Vector6<f64>,
    lsq: BoxLsq,
    /// The low-rank path's solvers (main step and negative-curvature candidates) and the
    /// diagonal of the angle block it solves with (`H_aa` plus the shift). Sized for the
    /// path taken, as the dense path's buffers are.
    low_rank: LowRankQp,
    cand_low_rank: LowRankQp,
    angle_curvature: Vec<f64>,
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
        // Each path's own buffers, empty on the other.
        let (dense, low_rank) = match path {
            PredictorPath::Dense => (dim, (0, 0)),
            PredictorPath::LowRank => (0, (joints, thrusters)),
        };
        let alpha0: Vec<f64> = robot.joints.iter().map(|j| j.min_rad).collect();
        Self {
            joints,
            thrusters,
            path,
            joint_of: robot.mounts.iter().map(|m| m.joint).collect(),
            columns: (0..thrusters).map(|i| robot.column(i, &alpha0)).collect(),
            b_mat: vec![0.0; WRENCH * dim],
            b_factor: vec![Vector6::zeros(); dim],
            r: Vector6::zeros(),
            h_af: vec![0.0; thrusters],
            h_aa: vec![0.0; joints],
            shift: 0.0,
            t: vec![0.0; dense * dense],
            q: vec![0.0; dense],
            schur: vec![0.0; joints * joints],
            eig: vec![0.0; joints * joints],
            eigvec: vec![0.0; joints * joints],
            curvature: 0.0,
            direction: vec![0.0; joints],
            y: vec![0.0; dense],
            angle_m: vec![0.0; joints * joints],
            angle_step: vec![0.0; joints],
            angle_lsq: BoxLsq::new(joints, joints),
            held: vec![false; joints],
            free: vec![0; joints],
            free_s: vec![0.0; joints * joints],
            free_rhs: vec![0.0; joints],
            cand_lo: vec![0.0; dim],
            cand_hi: vec![0.0; dim],
            cand_step: vec![0.0; dim],
            cand_lsq: BoxLsq::new(dense, dense),
            curvature_step: false,
            forces: vec![0.0; thrusters],
            rho: 1.0,
            convexified: false,
            m: vec![0.0; dense * dense],
            m_formed: false,
            lo: vec![0.0; dim],
            hi: vec![0.0; dim],
            step: vec![0.0; dim],
            multipliers: Vector6::zeros(),
            lsq: BoxLsq::new(dense, dense),
            low_rank: LowRankQp::new(low_rank.0, low_rank.1),
            cand_low_rank: LowRankQp::new(low_rank.0, low_rank.1),
            angle_curvature: vec![0.0; low_rank.0],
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
        // Taken out and put back so that `assemble` can borrow it (no allocation).
        let mut columns = std::mem::take(&mut self.columns);
        robot.columns_into(at.alpha_rad, &mut columns);
        self.assemble(&columns, at);
        self.columns = columns;
    }

    /// As [`Predictor::build`], with the columns of A and their derivatives at
    /// `at.alpha_rad` already evaluated (`columns[i] = robot.column(i, alpha)`): the
    /// allocator keeps them from the previous sample's corrector.
    ///
    /// # Panics
    /// As [`Predictor::build`], or if `columns` is not one per thruster.
    pub fn build_with_columns(&mut self, columns: &[ColumnDerivatives], at: &Linearisation) {
        assert_eq!(columns.len(), self.thrusters, "one column per thruster");
        self.assemble(columns, at);
    }

    fn assemble(&mut self, columns: &[ColumnDerivatives], at: &Linearisation) {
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

        self.factor(at.min_eigenvalue);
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

    /// Index in `dx` of position `k` of the factorisation order (thrusts, then angles).
    fn external(&self, k: usize) -> usize {
        if k < self.thrusters {
            self.joints + k
        } else {
            k - self.thrusters
        }
    }

    /// Forms `T` and `q`, factors `T` (convexifying its Schur complement on the way) and
    /// turns `q` into `b = c = -L^-1 q` (`M = L^T` waits for [`Self::form_m`]).
    fn factor(&mut self, min_eigenvalue: f64) {
        // The same code with the size a compile-time constant where it pays (see
        // `cholesky_columns`).
        match (self.path, self.dim()) {
            (PredictorPath::LowRank, _) => self.convexify_low_rank(min_eigenvalue),
            (PredictorPath::Dense, SIZED_DIM) => self.factor_sized::<SIZED_DIM>(min_eigenvalue),
            (PredictorPath::Dense, _) => self.factor_sized::<0>(min_eigenvalue),
        }
    }

    /// The low-rank path's part of [`Self::factor`]: the Schur complement `S` from the
    /// wrench space, its smallest eigenpair and the shift (no `T`, no factor).
    fn convexify_low_rank(&mut self, min_eigenvalue: f64) {
        self.angle_curvature.copy_from_slice(&self.h_aa);
        let mut schur = std::mem::take(&mut self.schur);
        let mut solver = std::mem::take(&mut self.low_rank);
        // `N >= 2 I`: its factorisation fails only on non-finite input, which the
        // allocator's checks keep out; S is then left non-finite and so is the step.
        if solver
            .schur_complement(&self.structured(&self.lo, &self.hi), &mut schur)
            .is_none()
        {
            schur.fill(f64::NAN);
        }
        (self.low_rank, self.schur) = (solver, schur);
        self.set_curvature_and_shift(min_eigenvalue);
        for j in 0..self.joints {
            self.angle_curvature[j] = self.h_aa[j] + self.shift;
        }
    }

    /// The QP in the low-rank path's form, with step box `lo..hi`.
    fn structured<'a>(&'a self, lo: &'a [f64], hi: &'a [f64]) -> StructuredQp<'a> {
        let n = self.thrusters;
        StructuredQp {
            joint_of: &self.joint_of,
            columns: &self.b_factor[..n],
            jacobian: &self.b_factor[n..],
            coupling: &self.h_af,
            angle_curvature: &self.angle_curvature,
            forces: &self.forces,
            residual: self.r,
            rho: self.rho,
            lo,
            hi,
        }
    }

    /// From the exact Schur complement in `schur`: its smallest eigenvalue and unit
    /// eigenvector (the negative-curvature direction), whether to convexify and the shift,
    /// added to `schur`'s diagonal.
    fn set_curvature_and_shift(&mut self, min_eigenvalue: f64) {
        let nj = self.joints;
        self.eig.copy_from_slice(&self.schur);
        let smallest = smallest_eigenpair(&mut self.eig, &mut self.eigvec, nj);
        self.curvature = smallest;
        let lowest = (0..nj)
            .min_by(|&x, &y| self.eig[x * nj + x].total_cmp(&self.eig[y * nj + y]))
            .unwrap_or(0);
        for j in 0..nj {
            self.direction[j] = self.eigvec[lowest * nj + j];
        }
        self.shift = 0.0;
        self.convexified = smallest < min_eigenvalue;
        if self.convexified {
            self.shift = min_eigenvalue - smallest;
            for j in 0..nj {
                self.schur[j * nj + j] += self.shift;
            }
        }
    }

    /// [`Self::factor`] with `dim = D` known at compile time (any size when `D` is 0).
    fn factor_sized<const D: usize>(&mut self, min_eigenvalue: f64) {
        let (nj, n) = (self.joints, self.thrusters);
        let dim = if D > 0 { D } else { nj + n };
        assert!(self.t.len() == dim * dim && self.q.len() == dim && self.b_factor.len() == dim);
        // T = rho B^T B (lower triangle, factorisation order), q = g - rho B^T r ...
        for c in 0..dim {
            let bc = self.b_factor[c];
            for r in c..dim {
                self.t[c * dim + r] = self.rho * bc.dot(&self.b_factor[r]);
            }
            self.q[c] = -self.rho * bc.dot(&self.r);
        }
        // ... plus the Hessian's blocks and the gradient g = (0, 2 F).
        for i in 0..n {
            self.t[i * dim + i] += 2.0;
            self.q[i] += 2.0 * self.forces[i];
            if let Some(j) = self.joint_of[i] {
                self.t[i * dim + n + j] += self.h_af[i];
            }
        }
        for j in 0..nj {
            self.t[(n + j) * dim + n + j] += self.h_aa[j];
        }
        // Right-looking Cholesky of the thrust block (2 I + rho A^T A: positive definite);
        // it leaves the Schur complement S in the trailing block.
        cholesky_columns(&mut self.t, dim, 0, n);
        for j in 0..nj {
            for i in 0..nj {
                self.schur[j * nj + i] = self.t[(n + i.min(j)) * dim + n + i.max(j)];
            }
        }
        self.set_curvature_and_shift(min_eigenvalue);
        for j in 0..nj {
            self.t[(n + j) * dim + n + j] += self.shift;
        }
        cholesky_columns(&mut self.t, dim, n, dim);
        // c = -L^-1 q by forward substitution, in place.
        for k in 0..dim {
            let mut v = -self.q[k];
            for p in 0..k {
                v -= self.t[p * dim + k] * self.q[p];
            }
            self.q[k] = v / self.t[k * dim + k];
        }
        self.m_formed = false;
    }

    /// `M = L^T` with its columns in the `dx` order, for [`BoxLsq`]: formed only when the
    /// full active-set solver is needed.
    fn form_m(&mut self) {
        if self.m_formed {
            return;
        }
        let dim = self.dim();
        // Row k of M is column k of L.
        self.m.fill(0.0);
        for c in 0..dim {
            let ec = self.external(c);
            for k in 0..=c {
                self.m[ec * dim + k] = self.t[k * dim + c];
            }
        }
        self.m_formed = true;
    }

    /// Solves the built QP with the dense active-set solver, from `dx = 0` and the previous
    /// active set, then sets the multipliers. Allocates nothing.
    pub fn solve(&mut self, max_iterations: usize) -> LsqOutcome {
        // The QP is convex: a point satisfying its KKT conditions is its minimiser. The
        // optimum with the thrusts free comes first (the angles' own small box QP, see
        // `thrusts_free_step_fits`); the full active-set solver only when it puts a thrust
        // outside its box.
        let fits = match self.path {
            PredictorPath::Dense => self.thrusts_free_step_fits(max_iterations),
            PredictorPath::LowRank => None,
        };
        let mut outcome = match (self.path, fits) {
            (_, Some(outcome)) => outcome,
            (PredictorPath::LowRank, None) => {
                self.step.fill(0.0);
                self.solve_low_rank(false, max_iterations)
            }
            (PredictorPath::Dense, None) => {
                self.form_m();
                self.step.fill(0.0);
                let problem = LsqProblem {
                    rows: self.dim(),
                    cols: self.dim(),
                    m: &self.m,
                    b: &self.q,
                    lo: &self.lo,
                    hi: &self.hi,
                };
                self.lsq.solve(&problem, &mut self.step, max_iterations)
            }
        };
        self.curvature_step = false;
        if self.curvature < 0.0 {
            let extra = self.try_curvature_steps(max_iterations);
            outcome.iterations += extra.iterations;
            outcome.converged &= extra.converged;
        }
        self.update_multipliers();
        outcome
    }

    /// The QP's optimum if no thrust bound is active at it, written to the step; `None`
    /// when the thrusts it needs leave their box (the step is then overwritten).
    ///
    /// With `L = [L_FF 0; L_aF L_S]` and `c = (c_F, c_a)` (factorisation order), the
    /// least-squares objective is `||L_FF^T dF + L_aF^T da - c_F||^2 + ||L_S^T da - c_a||^2`.
    /// For any angle step the first term vanishes at `dF = L_FF^-T (c_F - L_aF^T da)`, so
    /// with the thrusts free the angles solve `min ||L_S^T da - c_a||^2` over their own box
    /// (J x J: a back substitution when its minimiser is inside the box, else the
    /// `held_angles_fit` guess, else [`BoxLsq`] warm-started from the last sample's joint
    /// active set). If the thrusts of that `da` are inside their box, the point satisfies
    /// the full QP's KKT conditions (thrust gradients zero; the angle gradients are the
    /// reduced problem's).
    fn thrusts_free_step_fits(&mut self, max_iterations: usize) -> Option<LsqOutcome> {
        let (nj, n) = (self.joints, self.thrusters);
        let mut outcome = LsqOutcome {
            iterations: 1,
            converged: true,
        };
        // The unconstrained minimiser's angles (the trailing part of the back substitution).
        self.back_substitute(n, self.dim());
        let inside = |j: usize, y: f64| self.lo[j] <= y && y <= self.hi[j];
        if (0..nj).all(|j| inside(j, self.y[n + j])) || self.held_angles_fit() {
            // The unconstrained angles, or those that left the box held at the bounds
            // they crossed with the others re-optimised, are optimal.
        } else {
            // The angles' box QP: M = L_S^T (upper triangular, column-major J x J), b = c_a,
            // from the guess projected onto the box (the joints that left it at the bound
            // they crossed).
            for j in 0..nj {
                for p in 0..nj {
                    self.angle_m[j * nj + p] = if p <= j {
                        self.t[(n + p) * self.dim() + n + j]
                    } else {
                        0.0
                    };
                }
                self.angle_step[j] = self.y[n + j].clamp(self.lo[j], self.hi[j]);
            }
            let problem = LsqProblem {
                rows: nj,
                cols: nj,
                m: &self.angle_m,
                b: &self.q[n..],
                lo: &self.lo[..nj],
                hi: &self.hi[..nj],
            };
            outcome = self
                .angle_lsq
                .solve(&problem, &mut self.angle_step, max_iterations);
            if !outcome.converged {
                return None;
            }
            self.y[n..].copy_from_slice(&self.angle_step);
        }
        if !self.thrusts_fit() {
            return None;
        }
        for k in 0..self.dim() {
            let e = self.external(k);
            self.step[e] = self.y[k];
        }
        Some(outcome)
    }

    /// After the unconstrained angles (in `y`) left their box in some joints: holds those
    /// at the bound they crossed, minimises over the others with them held, and says
    /// whether that is the optimum of the angles' box QP `min ||L_S^T da - c_a||^2`: the
    /// free angles inside their box, and the gradient `L_S (L_S^T da - c_a)` pointing out
    /// of the box (`<= 0` at an upper bound, `>= 0` at a lower one) at every held joint.
    ///
    /// The free angles solve `S_ff da_f = L_S_f. c_a - S_fh da_h`, with `S = L_S L_S^T`
    /// (the convexified Schur complement), by a Cholesky factorisation of `S_ff`.
    fn held_angles_fit(&mut self) -> bool {
        let (nj, n, dim) = (self.joints, self.thrusters, self.dim());
        // L_S[(j, p)], p <= j.
        let l_s = |t: &[f64], j: usize, p: usize| t[(n + p) * dim + n + j];
        let mut free = 0;
        for j in 0..nj {
            let y = self.y[n + j];
            self.held[j] = !(self.lo[j] <= y && y <= self.hi[j]);
            if self.held[j] {
                self.y[n + j] = y.clamp(self.lo[j], self.hi[j]);
            } else {
                self.free[free] = j;
                free += 1;
            }
        }
        if free > 0 {
            for (a, &j) in self.free[..free].iter().enumerate() {
                let mut rhs: f64 = (0..=j).map(|p| l_s(&self.t, j, p) * self.q[n + p]).sum();
                for l in 0..nj {
                    if self.held[l] {
                        rhs -= self.schur[l * nj + j] * self.y[n + l];
                    }
                }
                self.free_rhs[a] = rhs;
                for (b, &l) in self.free[..free].iter().enumerate() {
                    self.free_s[b * free + a] = self.schur[l * nj + j];
                }
            }
            let s_ff = &mut self.free_s[..free * free];
            // Positive definite: S >= eps I after convexification.
            cholesky_columns(s_ff, free, 0, free);
            let x = &mut self.free_rhs[..free];
            for k in 0..free {
                let v = x[k] - (0..k).map(|p| s_ff[p * free + k] * x[p]).sum::<f64>();
                x[k] = v / s_ff[k * free + k];
            }
            for k in (0..free).rev() {
                let v = x[k]
                    - (k + 1..free)
                        .map(|i| s_ff[k * free + i] * x[i])
                        .sum::<f64>();
                x[k] = v / s_ff[k * free + k];
            }
            for (a, &j) in self.free[..free].iter().enumerate() {
                let y = x[a];
                if !(self.lo[j] <= y && y <= self.hi[j]) {
                    return false;
                }
                self.y[n + j] = y;
            }
        }
        // Residual u = L_S^T da - c_a (L_S^T is upper triangular) ...
        for p in 0..nj {
            let mut v = -self.q[n + p];
            for j in p..nj {
                v += l_s(&self.t, j, p) * self.y[n + j];
            }
            self.angle_step[p] = v;
        }
        // ... and the gradient L_S u at the held joints.
        (0..nj).filter(|&j| self.held[j]).all(|j| {
            let gradient: f64 = (0..=j)
                .map(|p| l_s(&self.t, j, p) * self.angle_step[p])
                .sum();
            let (at_lo, at_hi) = (self.y[n + j] == self.lo[j], self.y[n + j] == self.hi[j]);
            match (at_lo, at_hi) {
                (true, true) => true, // a zero-width box: any gradient
                (false, true) => gradient <= 0.0,
                (true, false) => gradient >= 0.0,
                (false, false) => false,
            }
        })
    }

    /// Back substitution with `L^T` for rows `from..to` of `y` (factorisation
    /// order), given its rows from `to` on: `L^T y = c`.
    fn back_substitute(&mut self, from: usize, to: usize) {
        match self.dim() {
            SIZED_DIM => self.back_substitute_sized::<SIZED_DIM>(from, to),
            _ => self.back_substitute_sized::<0>(from, to),
        }
    }

    /// [`Self::back_substitute`] with `dim = D` known at compile time (any size when `D`
    /// is 0).
    fn back_substitute_sized<const D: usize>(&mut self, from: usize, to: usize) {
        let dim = if D > 0 { D } else { self.dim() };
        assert!(to <= dim && self.t.len() == dim * dim && self.y.len() == dim);
        for k in (from..to).rev() {
            let column = &self.t[k * dim..(k + 1) * dim];
            let below: f64 = column[k + 1..]
                .iter()
                .zip(&self.y[k + 1..dim])
                .map(|(l, y)| l * y)
                .sum();
            self.y[k] = (self.q[k] - below) / column[k];
        }
    }

    /// The thrust step minimising the objective for the angle step in `y` (its
    /// trailing J entries), written to `y`'s leading n entries; whether it lies in
    /// the thrust box.
    fn thrusts_fit(&mut self) -> bool {
        let (nj, n) = (self.joints, self.thrusters);
        self.back_substitute(0, n);
        (0..n).all(|i| self.lo[nj + i] <= self.y[i] && self.y[i] <= self.hi[nj + i])
    }

    /// Where the exact QP is nonconvex in the angles, the convexified step can stall at a
    /// saddle (e.g. 45/45 on karst asked for heave, where the first-order effect of a joint
    /// is nil). Try an angle step along the negative-curvature direction, both signs, as
    /// long as the box allows, with the thrust step re-optimised (convex for fixed angles),
    /// and keep whichever of the three steps has the lowest exact QP objective.
    fn try_curvature_steps(&mut self, max_iterations: usize) -> LsqOutcome {
        let nj = self.joints;
        let mut best = self.exact_objective(&self.step);
        let mut outcome = LsqOutcome {
            iterations: 0,
            converged: true,
        };
        // Scale the direction so its largest component spans the widest angle range, then
        // clip to the box: at a corner of the box only the feasible part of it remains.
        let widest = (0..nj).map(|j| self.hi[j] - self.lo[j]).fold(0.0, f64::max);
        let largest = self.direction.iter().fold(0.0, |m: f64, v| m.max(v.abs()));
        if !(widest > 0.0 && largest > 0.0) {
            return outcome;
        }
        for sign in [1.0, -1.0] {
            self.cand_lo.copy_from_slice(&self.lo);
            self.cand_hi.copy_from_slice(&self.hi);
            self.cand_step.copy_from_slice(&self.step);
            let mut moves = false;
            for j in 0..nj {
                let d = (sign * self.direction[j] * widest / largest).clamp(self.lo[j], self.hi[j]);
                moves |= d != 0.0;
                self.cand_lo[j] = d;
                self.cand_hi[j] = d;
            }
            if !moves {
                continue;
            }
            let o = self.solve_candidate(max_iterations);
            outcome.iterations += o.iterations;
            outcome.converged &= o.converged;
            let value = self.exact_objective(&self.cand_step);
            if value < best {
                best = value;
                self.step.copy_from_slice(&self.cand_step);
                self.curvature_step = true;
            }
        }
        outcome
    }

    /// The low-rank path's solve: over the step box into `step`, or with `candidate` over
    /// the candidate box into `cand_step`, each with its own warm start.
    fn solve_low_rank(&mut self, candidate: bool, max_iterations: usize) -> LsqOutcome {
        // Taken out and put back so that the problem can borrow the rest (no allocation).
        let (solver, step) = if candidate {
            (&mut self.cand_low_rank, &mut self.cand_step)
        } else {
            (&mut self.low_rank, &mut self.step)
        };
        let (mut solver, mut step) = (std::mem::take(solver), std::mem::take(step));
        let (lo, hi) = if candidate {
            (&self.cand_lo, &self.cand_hi)
        } else {
            (&self.lo, &self.hi)
        };
        let outcome = solver.solve(&self.structured(lo, hi), &mut step, max_iterations);
        if candidate {
            (self.cand_low_rank, self.cand_step) = (solver, step);
        } else {
            (self.low_rank, self.step) = (solver, step);
        }
        outcome
    }

    /// The QP over the candidate box (`cand_lo..cand_hi`, the angles pinned) into
    /// `cand_step`.
    fn solve_candidate(&mut self, max_iterations: usize) -> LsqOutcome {
        let (nj, n, dim) = (self.joints, self.thrusters, self.dim());
        match self.path {
            PredictorPath::LowRank => self.solve_low_rank(true, max_iterations),
            PredictorPath::Dense => {
                // The thrusts for these angles, unless one leaves its box.
                self.y[n..].copy_from_slice(&self.cand_lo[..nj]);
                if self.thrusts_fit() {
                    self.cand_step[nj..].copy_from_slice(&self.y[..n]);
                    self.cand_step[..nj].copy_from_slice(&self.cand_lo[..nj]);
                    return LsqOutcome {
                        iterations: 1,
                        converged: true,
                    };
                }
                self.form_m();
                let problem = LsqProblem {
                    rows: dim,
                    cols: dim,
                    m: &self.m,
                    b: &self.q,
                    lo: &self.cand_lo,
                    hi: &self.cand_hi,
                };
                self.cand_lsq
                    .solve(&problem, &mut self.cand_step, max_iterations)
            }
        }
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

    /// Whether the last solve took a negative-curvature step instead of the convexified one.
    pub fn took_curvature_step(&self) -> bool {
        self.curvature_step
    }

    /// Solves the built QP with Clarabel, then sets the step and multipliers as
    /// [`Predictor::solve`] does: the reference for tests and benchmarks (it allocates and
    /// is far slower; no negative-curvature steps). Independent of the dense path's
    /// factorisation: `T = H + rho B^T B` and `q = g - rho B^T r` are formed here from the
    /// Hessian blocks, B and r, factored by nalgebra's Cholesky `T = L L^T`, and
    /// `min ||L^T dx + L^-1 q||^2` over the step box goes to
    /// [`reference::solve_with_clarabel`], whose interior-point method needs this
    /// least-squares form: on `1/2 dx^T T dx + q^T dx` directly its relative gap criterion
    /// stops far from the optimum, the objective being of order `rho ||r||^2`.
    ///
    /// # Errors
    /// When `T` is not positive definite (it always is after convexification) or Clarabel
    /// fails.
    pub fn solve_with_clarabel(&mut self) -> Result<(), String> {
        let dim = self.dim();
        let b = DMatrix::from_column_slice(WRENCH, dim, &self.b_mat);
        let t = self.hessian() + self.rho * b.transpose() * &b;
        let mut q = -self.rho * b.transpose() * self.r;
        for i in 0..self.thrusters {
            q[self.joints + i] += 2.0 * self.forces[i];
        }
        let l = t
            .cholesky()
            .ok_or("the QP Hessian is not positive definite")?
            .l();
        let c = -l
            .solve_lower_triangular(&q)
            .ok_or("singular Cholesky factor")?;
        let m = l.transpose();
        let problem = LsqProblem {
            rows: dim,
            cols: dim,
            m: m.as_slice(),
            b: c.as_slice(),
            lo: &self.lo,
            hi: &self.hi,
        };
        let x = reference::solve_with_clarabel(&problem)?;
        // Clip to the box: an interior-point solution may sit a hair outside.
        for (k, xk) in x.iter().enumerate() {
            self.step[k] = xk.clamp(self.lo[k], self.hi[k]);
        }
        self.update_multipliers();
        Ok(())
    }

    /// `B dx` for a step in the dx order.
    fn b_times(&self, dx: &[f64]) -> Vector6<f64> {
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

    /// `lambda_{k+1} = rho (r - B dx)`.
    fn update_multipliers(&mut self) {
        self.multipliers = (self.r - self.b_times(&self.step)) * self.rho;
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

    /// The slack weight used by the last build, `min(rho, lambda_max / ||r||)`.
    pub fn slack_weight_used(&self) -> f64 {
        self.rho
    }

    /// Whether the last build raised the Hessian's angle block.
    pub fn convexified(&self) -> bool {
        self.convexified
    }

    /// The Schur complement `S` of the QP's Hessian used (after convexification), J x J
    /// column-major.
    pub fn schur_complement(&self) -> &[f64] {
        &self.schur
    }

    /// How much the Hessian's angle block was raised (`0` when it is exact).
    pub fn hessian_shift(&self) -> f64 {
        self.shift
    }

    /// `B = [J_alpha, A_k]` of the last build, column-major 6 x dim.
    pub fn constraint_jacobian(&self) -> &[f64] {
        &self.b_mat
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
            h[(j, j)] = self.h_aa[j] + self.shift;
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
        self.angle_lsq.forget_active_set();
        self.low_rank.forget_active_set();
    }
}

/// Cholesky on columns `from..to` of the lower triangle of the symmetric `dim x dim`
/// matrix `a` (column-major), whose columns before `from` are already factored and have
/// updated it; the trailing block after `to` is updated too (it becomes the Schur
/// complement). The pivots must be positive (the callers guarantee it). Each entry
/// receives its updates `-l_ip l_jp` in increasing `p`, as in the right-looking order.
pub(crate) fn cholesky_columns(a: &mut [f64], dim: usize, from: usize, to: usize) {
    // The same loops with the size a compile-time constant, for the sizes worth it, so
    // that the compiler can unroll them and drop the bounds checks.
    match dim {
        SIZED_DIM => cholesky_columns_sized::<SIZED_DIM>(a, dim, from, to),
        _ => cholesky_columns_sized::<0>(a, dim, from, to),
    }
}

/// [`cholesky_columns`] with `dim = D` known at compile time, or given at run time when
/// `D` is 0.
fn cholesky_columns_sized<const D: usize>(a: &mut [f64], dim: usize, from: usize, to: usize) {
    let dim = if D > 0 { D } else { dim };
    assert!(from <= to && to <= dim && a.len() >= dim * dim);
    for k in from..to {
        let mut pivot = a[k * dim + k];
        for p in from..k {
            pivot -= a[p * dim + k] * a[p * dim + k];
        }
        let pivot = pivot.sqrt();
        a[k * dim + k] = pivot;
        for i in k + 1..dim {
            let mut v = a[k * dim + i];
            for p in from..k {
                v -= a[p * dim + i] * a[p * dim + k];
            }
            a[k * dim + i] = v / pivot;
        }
    }
    for j in to..dim {
        for i in j..dim {
            let mut v = a[j * dim + i];
            for p in from..to {
                v -= a[p * dim + i] * a[p * dim + j];
            }
            a[j * dim + i] = v;
        }
    }
}

/// Eigenvalues of the symmetric `n x n` matrix `a` (column-major) by cyclic Jacobi
/// rotations: on return `a` is diagonal (the eigenvalues) and `v`'s columns are the unit
/// eigenvectors. Returns the smallest eigenvalue. `n` is the joint count: tiny.
fn smallest_eigenpair(a: &mut [f64], v: &mut [f64], n: usize) -> f64 {
    // As for `cholesky_columns`: karst's joint count also compiled as a constant.
    match n {
        SIZED_JOINTS => smallest_eigenpair_sized::<SIZED_JOINTS>(a, v, n),
        _ => smallest_eigenpair_sized::<0>(a, v, n),
    }
}

/// [`smallest_eigenpair`] with `n = N` known at compile time (any size when `N` is 0).
fn smallest_eigenpair_sized<const N: usize>(a: &mut [f64], v: &mut [f64], n: usize) -> f64 {
    let n = if N > 0 { N } else { n };
    assert!(a.len() == n * n && v.len() == n * n);
    // Jacobi converges quadratically; this many sweeps is far beyond what n <= 10 needs.
    const MAX_SWEEPS: usize = 50;
    v.fill(0.0);
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    for _ in 0..MAX_SWEEPS {
        let mut off = 0.0;
        let mut diag = 0.0;
        for j in 0..n {
            for i in 0..n {
                let x = a[j * n + i] * a[j * n + i];
                if i == j {
                    diag += x;
                } else {
                    off += x;
                }
            }
        }
        if off <= f64::EPSILON * f64::EPSILON * diag || off == 0.0 {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[q * n + p];
                if apq == 0.0 {
                    continue;
                }
                let theta = (a[q * n + q] - a[p * n + p]) / (2.0 * apq);
                let t = if theta == 0.0 {
                    1.0
                } else {
                    theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt())
                };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                // A <- G^T A G and V <- V G for the rotation G in the (p, q) plane.
                for m in [&mut *a, &mut *v] {
                    for k in 0..n {
                        let (xp, xq) = (m[p * n + k], m[q * n + k]);
                        m[p * n + k] = c * xp - s * xq;
                        m[q * n + k] = s * xp + c * xq;
                    }
                }
                for k in 0..n {
                    let (xp, xq) = (a[k * n + p], a[k * n + q]);
                    a[k * n + p] = c * xp - s * xq;
                    a[k * n + q] = s * xp + c * xq;
                }
            }
        }
    }
    (0..n).map(|i| a[i * n + i]).fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobi_finds_the_smallest_eigenvalue() {
        // [[2, 1], [1, 2]]: eigenvalues 1 and 3.
        let (mut a, mut v) = ([2.0, 1.0, 1.0, 2.0], [0.0; 4]);
        assert!((smallest_eigenpair(&mut a, &mut v, 2) - 1.0).abs() < 1e-14);
        // The eigenvector of 1 is (1, -1)/sqrt 2, in the column whose diagonal is 1.
        let k = if a[0] < a[3] { 0 } else { 1 };
        assert!((v[2 * k] + v[2 * k + 1]).abs() < 1e-14);
        // A 3x3 with eigenvalues -1, 2, 4 (Q diag Q^T with a rotation Q).
        let q = nalgebra::Rotation3::from_euler_angles(0.3, -0.7, 1.1).into_inner();
        let m = q
            * nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(2.0, -1.0, 4.0))
            * q.transpose();
        let mut a: Vec<f64> = m.as_slice().to_vec();
        let mut v = [0.0; 9];
        assert!((smallest_eigenpair(&mut a, &mut v, 3) + 1.0).abs() < 1e-12);
        let vm = nalgebra::Matrix3::from_column_slice(&v);
        let d = nalgebra::Matrix3::from_column_slice(&a);
        assert!((vm * d * vm.transpose() - m).norm() < 1e-12);
    }

    /// A random linearisation point of `robot` with a random rate box (tens of joints'
    /// worth of instances hold some joints and thrusts at their bounds).
    struct RandomPoint {
        alpha: Vec<f64>,
        forces: Vec<f64>,
        lambda: Vector6<f64>,
        w: Vector6<f64>,
        lo: Vec<f64>,
        hi: Vec<f64>,
    }

    impl RandomPoint {
        /// Thrusts up to `reach` of their box, demands up to `demand` (N, N m / 10).
        fn new(robot: &Robot, rng: &mut crate::lsq::tests::Rng, reach: f64, demand: f64) -> Self {
            let n = robot.thruster_count();
            let thrust_box = [robot.thruster.min_thrust_n(), robot.thruster.max_thrust_n()];
            let alpha: Vec<f64> = robot
                .joints
                .iter()
                .map(|j| rng.uniform(j.min_rad, j.max_rad))
                .collect();
            let forces = (0..n)
                .map(|_| rng.uniform(reach * thrust_box[0], reach * thrust_box[1]))
                .collect();
            let lambda = Vector6::from_fn(|_, _| rng.uniform(-20.0, 20.0));
            let w = Vector6::from_fn(|k, _| {
                rng.uniform(-1.0, 1.0) * if k < 3 { demand } else { 0.1 * demand }
            });
            let rate = rng.uniform(0.001, 0.5);
            let (lo, hi) = robot
                .joints
                .iter()
                .zip(&alpha)
                .map(|(j, a)| ((j.min_rad - a).max(-rate), (j.max_rad - a).min(rate)))
                .unzip();
            Self {
                alpha,
                forces,
                lambda,
                w,
                lo,
                hi,
            }
        }

        /// The point with the slack weight capped by `multiplier_limit`.
        fn at(&self, robot: &Robot, multiplier_limit: f64) -> Linearisation<'_> {
            Linearisation {
                alpha_rad: &self.alpha,
                forces_n: &self.forces,
                multipliers: &self.lambda,
                wrench: &self.w,
                dalpha_lo: &self.lo,
                dalpha_hi: &self.hi,
                thrust_box_n: [robot.thruster.min_thrust_n(), robot.thruster.max_thrust_n()],
                slack_weight: 1e6,
                min_eigenvalue: 1e-3,
                multiplier_limit,
            }
        }
    }

    fn karst() -> Robot {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenarios/robots/karst.toml"
        );
        Robot::from_file(path).expect("karst loads")
    }

    /// Karst with its last thruster on a third joint (a copy of the second).
    fn karst_three_joints() -> Robot {
        let mut robot = karst();
        robot.joints.push(robot.joints[1].clone());
        let last = robot.mounts.len() - 1;
        robot.mounts[last].joint = Some(2);
        robot
    }

    /// Karst with one of its aft thrusters on a third joint (a copy of the aft one): three
    /// joints, step size 10, so the generic (not size-specialised) loops, and guesses with
    /// several free joints. On random instances with rate boxes from tight to wide (some
    /// joints held, some free) the dense step has the Clarabel reference's objective (or
    /// lower, for a negative-curvature step) and lies in the step box.
    #[test]
    fn three_joints_match_clarabel() {
        let robot = karst_three_joints();
        let nj = robot.joint_count();
        let mut rng = crate::lsq::tests::Rng::new(7);
        let mut held = 0;
        for case in 0..200 {
            let point = RandomPoint::new(&robot, &mut rng, 0.5, 30.0);
            let at = point.at(&robot, 100.0);
            let mut dense = Predictor::new(&robot);
            dense.build(&robot, &at);
            assert!(dense.solve(100).converged, "case {case}");
            let mut reference = Predictor::new(&robot);
            reference.build(&robot, &at);
            reference.solve_with_clarabel().expect("clarabel solves");
            let (vd, vr) = (
                dense.exact_objective(dense.step()),
                dense.exact_objective(reference.step()),
            );
            assert!(
                vd <= vr + 1e-8 * (1.0 + vr.abs()),
                "case {case}: {vd} vs {vr}"
            );
            for (k, d) in dense.step().iter().enumerate() {
                assert!(dense.lo[k] <= *d && *d <= dense.hi[k], "case {case}: {k}");
            }
            let at_bound = (0..nj).filter(|&j| {
                let d = dense.step()[j];
                d == dense.lo[j] || d == dense.hi[j]
            });
            held += usize::from(at_bound.count() > 0);
        }
        // The instances do exercise held joints.
        assert!(held > 20, "{held}");
    }

    /// The low-rank path solves the same QP as the dense one: the same Schur complement
    /// and shift, the same optimal objective (the QP is strictly convex, so the same step)
    /// and multipliers, on karst, a 3-joint robot and modular robots up to 16 joints, with
    /// thrusts and joints at their bounds in many instances and negative curvature (the
    /// candidate steps tried) in some.
    #[test]
    fn low_rank_path_matches_dense() {
        let robots = [
            karst(),
            karst_three_joints(),
            rauv_geometry::ModularSpec::new(16, 4)
                .build(karst().thruster)
                .unwrap(),
            rauv_geometry::ModularSpec::new(32, 16)
                .build(karst().thruster)
                .unwrap(),
        ];
        let mut rng = crate::lsq::tests::Rng::new(11);
        let (mut thrust_held, mut joint_held, mut curvature, mut convexified) = (0, 0, 0, 0);
        for robot in &robots {
            let (nj, n) = (robot.joint_count(), robot.thruster_count());
            let mut dense = Predictor::with_path(robot, PredictorPath::Dense);
            let mut low = Predictor::with_path(robot, PredictorPath::LowRank);
            for case in 0..150 {
                // Thrusts near their limits, demands beyond the attainable set and a slack
                // weight that insists on them in some.
                let reach = if case % 2 == 0 { 0.5 } else { 0.95 };
                let demand = rng.uniform(1.0, 20.0) * n as f64;
                let limit = if case % 3 == 0 { 100.0 } else { 1e5 };
                let point = RandomPoint::new(robot, &mut rng, reach, demand);
                let at = point.at(robot, limit);
                dense.build(robot, &at);
                low.build(robot, &at);
                let scale = dense.schur.iter().fold(1.0, |m: f64, v| m.max(v.abs()));
                for (d, l) in dense.schur_complement().iter().zip(low.schur_complement()) {
                    assert!(
                        (d - l).abs() <= 1e-9 * scale,
                        "{n}/{nj} case {case}: S {d} vs {l}"
                    );
                }
                assert_eq!(
                    dense.convexified(),
                    low.convexified(),
                    "{n}/{nj} case {case}"
                );
                assert!((dense.hessian_shift() - low.hessian_shift()).abs() <= 1e-9 * scale);
                assert!(dense.solve(200).converged && low.solve(200).converged);
                let (vd, vl) = (
                    dense.exact_objective(dense.step()),
                    dense.exact_objective(low.step()),
                );
                assert!(
                    (vd - vl).abs() <= 1e-9 * (1.0 + vd.abs()),
                    "{n}/{nj} case {case}: {vd} vs {vl}"
                );
                for (k, d) in low.step().iter().enumerate() {
                    assert!(
                        low.lo[k] <= *d && *d <= low.hi[k],
                        "{n}/{nj} case {case}: {k}"
                    );
                }
                let gap = (dense.multipliers() - low.multipliers()).norm();
                assert!(
                    gap <= 1e-5 * (1.0 + dense.multipliers().norm()),
                    "{n}/{nj} case {case}: multipliers {gap}"
                );
                let at_bound = |k: usize| low.step()[k] == low.lo[k] || low.step()[k] == low.hi[k];
                thrust_held += usize::from((nj..nj + n).any(at_bound));
                joint_held += usize::from((0..nj).any(at_bound));
                // Where the exact S has negative curvature both paths try the candidate
                // steps (a tie between a candidate and the convexified step may go
                // either way: the objectives above agree).
                curvature += usize::from(low.curvature < 0.0);
                convexified += usize::from(low.convexified());
            }
        }
        // The instances exercise every branch of the active-set method.
        assert!(
            thrust_held > 100 && joint_held > 100,
            "{thrust_held} {joint_held}"
        );
        assert!(
            curvature > 50 && convexified > 50,
            "{curvature} {convexified}"
        );
    }

    #[test]
    fn cholesky_columns_factors() {
        let m = nalgebra::Matrix3::new(4.0, 2.0, 0.6, 2.0, 5.0, 1.0, 0.6, 1.0, 3.0);
        let mut a: Vec<f64> = m.as_slice().to_vec();
        cholesky_columns(&mut a, 3, 0, 1);
        cholesky_columns(&mut a, 3, 1, 3);
        let l = nalgebra::Matrix3::from_column_slice(&a).lower_triangle();
        assert!((l * l.transpose() - m).norm() < 1e-12);
    }
}
