//! The predictor's QP for many thrusters: a primal active-set method whose subproblems
//! eliminate the thrusts through the 6-dimensional wrench space.
//!
//! The QP of [`crate::predictor`] is `min 1/2 dx^T T dx + q^T dx` over the step box, with
//! `T = H + rho B^T B` and `dx = (da, dF)`. Its thrust block `2 I + rho A^T A` is a
//! diagonal plus a rank-6 term, and each thruster is coupled to its own joint only (by
//! `e_i = H_{alpha_j F_i}`) and to the angles through `B = [J_alpha, A]`. With the free
//! thrusts `s` and free angles `f` of a subproblem, `N = 2 I + rho A_s A_s^T` (6 x 6),
//! `m_j = sum e_i a_i` and `eps_j = sum e_i^2` over the free thrusts on joint `j`, and
//! `p_j = J_alpha,j - m_j / 2`, the Schur complement of the free thrust block is
//!
//! `S = diag(h_jj - eps_j / 2) + 2 rho P^T N^-1 P`   (f x f),
//!
//! from `(2 I + rho A^T A)^-1 = 1/2 (I - rho A^T N^-1 A)` and `A (2 I + rho A^T A)^-1 =
//! N^-1 A`. From a point with gradient `g`, the subproblem's minimiser is `x + d` with
//! `S d_a = -g_a + eta / 2 + rho Z^T u` (`Z = N^-1 P`, `u = A_s g_F`, `eta_j = sum e_i g_i`)
//! and `d_F = 1/2 (y - rho A_s^T N^-1 A_s y)`, `y = -g_F - E^T d_a - rho A_s^T J_f d_a`.
//!
//! # Work
//! Per active-set iteration about `90 n` flops for the gradient, `N`, the sums and the
//! thrust step, plus `36 f^2 + f^3 / 3` for `S` and its Cholesky factor, against the dense
//! path's `(n + J)^3 / 3` per build; the same method (ratio test, release of the most
//! violated bound) as [`crate::lsq::BoxLsq`], so the same minimiser of the strictly convex
//! QP.
//!
//! # Memory
//! [`LowRankQp::new`] allocates every buffer; the rest allocates nothing.

use nalgebra::{Cholesky, Matrix6, Vector6, U6};

use super::kernels::cholesky_columns;
use super::qp::StepQp;
use crate::lsq::{project_start, step_free_variables, LsqOutcome, AT_LO, FREE};

/// A bound is released only when its multiplier has the wrong sign by more than this
/// fraction of the magnitude of the terms summed into it (their rounding scale).
const MULTIPLIER_TOLERANCE: f64 = 1e-12;

/// The predictor's QP with the angle block's diagonal raised by `shift` (0: exact) and
/// the step box `lo..hi`; steps in the `dx` order (angles, then thrusts).
#[derive(Clone, Copy, Debug)]
pub(super) struct StructuredQp<'a> {
    pub qp: &'a StepQp,
    pub shift: f64,
    pub lo: &'a [f64],
    pub hi: &'a [f64],
}

impl StructuredQp<'_> {
    /// Columns of `A`, one per thruster.
    fn columns(&self) -> &[Vector6<f64>] {
        &self.qp.b_factor[..self.qp.thrusters]
    }

    /// Columns of `J_alpha`, one per joint.
    fn jacobian(&self) -> &[Vector6<f64>] {
        &self.qp.b_factor[self.qp.thrusters..]
    }

    /// The diagonal entry `j` of the angle block used.
    fn angle_curvature(&self, j: usize) -> f64 {
        self.qp.h_aa[j] + self.shift
    }
}

/// Sums over the free thrusts on one joint.
#[derive(Clone, Copy, Debug, Default)]
struct JointSums {
    /// `m_j = sum e_i a_i`.
    m: Vector6<f64>,
    /// `eps_j = sum e_i^2`.
    eps: f64,
    /// `eta_j = sum e_i g_i`.
    eta: f64,
}

/// What [`LowRankQp::reduce`] leaves besides `Z` and `S`: over the free thrusts, the
/// Cholesky factor of `N`, the Gram matrix `A_s A_s^T` and `u = A_s g_F`.
struct Reduction {
    chol: Cholesky<f64, U6>,
    gram: Matrix6<f64>,
    u: Vector6<f64>,
}

/// Active-set solver for [`StructuredQp`]s with a preallocated workspace (empty by
/// default, which allocates nothing).
#[derive(Clone, Debug, Default)]
pub(super) struct LowRankQp {
    /// Per variable: FREE, AT_LO or AT_HI. Kept between calls as the warm start.
    state: Vec<i8>,
    /// Gradient `T x + q` at the current point, and its rounding scale.
    grad: Vec<f64>,
    scale: Vec<f64>,
    /// The subproblem's step.
    dir: Vec<f64>,
    sums: Vec<JointSums>,
    /// The free angles, `Z = N^-1 P` for them, `S` (then its factor, column-major f x f)
    /// and the right-hand side (then `d_a`).
    free_angles: Vec<usize>,
    z: Vec<Vector6<f64>>,
    s: Vec<f64>,
    rhs: Vec<f64>,
}

impl LowRankQp {
    /// Workspace for `joints` angles and `thrusters` thrusts.
    pub fn new(joints: usize, thrusters: usize) -> Self {
        let dim = joints + thrusters;
        Self {
            state: vec![FREE; dim],
            grad: vec![0.0; dim],
            scale: vec![0.0; dim],
            dir: vec![0.0; dim],
            sums: vec![JointSums::default(); joints],
            free_angles: vec![0; joints],
            z: vec![Vector6::zeros(); joints],
            s: vec![0.0; joints * joints],
            rhs: vec![0.0; joints],
        }
    }

    /// The Schur complement of the whole thrust block (every thrust and angle free) into
    /// `out`, column-major J x J: what [`crate::predictor`] convexifies. `None` when `N`
    /// is not positive definite (rounding only: it is `>= 2 I`).
    pub fn schur_complement(&mut self, p: &StructuredQp, out: &mut [f64]) -> Option<()> {
        let nj = p.qp.joints;
        // Every thrust free, whatever the warm start says (it is kept for `solve`).
        self.grad.fill(0.0);
        for (a, j) in self.free_angles.iter_mut().enumerate() {
            *j = a;
        }
        self.reduce(p, nj, true)?;
        out.copy_from_slice(&self.s[..nj * nj]);
        Some(())
    }

    /// Solves `p` from `x` (projected onto the box) and the previous call's active set,
    /// as [`crate::lsq::BoxLsq::solve`] does. Allocates nothing.
    ///
    /// # Panics
    /// If a slice length does not match the workspace.
    pub fn solve(&mut self, p: &StructuredQp, x: &mut [f64], max_iterations: usize) -> LsqOutcome {
        let dim = self.state.len();
        assert!(x.len() == dim && p.lo.len() == dim && p.hi.len() == dim);
        project_start(&mut self.state, x, p.lo, p.hi);
        let mut iterations = 0;
        let mut converged = false;
        let mut gradient_current = false;
        while iterations < max_iterations {
            iterations += 1;
            // After a release `x` has not moved: the gradient of the multiplier test holds.
            if !gradient_current {
                self.gradient(p, x);
            }
            if self.direction(p).is_none() {
                break;
            }
            if step_free_variables(&mut self.state, &self.dir, x, p.lo, p.hi).is_some() {
                gradient_current = false;
                continue;
            }
            // At the subproblem's minimiser: release the most violated bound, if any.
            self.gradient(p, x);
            gradient_current = true;
            let mut worst = None;
            let mut worst_violation = 0.0;
            for k in 0..dim {
                let side = self.state[k];
                if side == FREE || p.lo[k] == p.hi[k] {
                    continue;
                }
                let violation = if side == AT_LO {
                    -self.grad[k]
                } else {
                    self.grad[k]
                };
                if violation > MULTIPLIER_TOLERANCE * self.scale[k] && violation > worst_violation {
                    worst_violation = violation;
                    worst = Some(k);
                }
            }
            match worst {
                None => {
                    converged = true;
                    break;
                }
                Some(k) => self.state[k] = FREE,
            }
        }
        LsqOutcome {
            iterations,
            converged,
        }
    }

    /// Forgets the active set, so the next solve starts cold.
    pub fn forget_active_set(&mut self) {
        self.state.fill(FREE);
    }

    /// `grad = T x + q` and, per entry, the sum of the magnitudes of its terms.
    fn gradient(&mut self, p: &StructuredQp, x: &[f64]) {
        let nj = p.qp.joints;
        let (angles, thrusts) = x.split_at(nj);
        let mut made = -p.qp.r;
        let mut made_scale = p.qp.r.norm();
        for (b, &v) in p.jacobian().iter().chain(p.columns()).zip(x) {
            made += b * v;
            made_scale += b.norm() * v.abs();
        }
        for (j, (b, &da)) in p.jacobian().iter().zip(angles).enumerate() {
            let own = p.angle_curvature(j) * da;
            self.grad[j] = own + p.qp.rho * b.dot(&made);
            self.scale[j] = own.abs() + p.qp.rho * b.norm() * made_scale;
        }
        for (i, (a, &f)) in p.columns().iter().zip(thrusts).enumerate() {
            let k = nj + i;
            let own = 2.0 * (f + p.qp.forces[i]);
            self.grad[k] = own + p.qp.rho * a.dot(&made);
            self.scale[k] =
                2.0 * (f.abs() + p.qp.forces[i].abs()) + p.qp.rho * a.norm() * made_scale;
            if let Some(j) = p.qp.joint_of[i] {
                let e = p.qp.h_af[i];
                self.grad[k] += e * angles[j];
                self.grad[j] += e * f;
                self.scale[k] += (e * angles[j]).abs();
                self.scale[j] += (e * f).abs();
            }
        }
    }

    /// The subproblem's step from the current point (gradient in `grad`) into `dir`; `None`
    /// on a factorisation that fails (rounding only: the QP is strictly convex).
    fn direction(&mut self, p: &StructuredQp) -> Option<()> {
        let (nj, n) = (p.qp.joints, p.qp.thrusters);
        let mut f = 0;
        for j in 0..nj {
            if self.state[j] == FREE {
                self.free_angles[f] = j;
                f += 1;
            }
        }
        let Reduction { chol, gram, u } = self.reduce(p, f, false)?;
        // S d_a = -g_a + eta / 2 + rho Z^T u, by Cholesky in place.
        for a in 0..f {
            let j = self.free_angles[a];
            self.rhs[a] = -self.grad[j] + 0.5 * self.sums[j].eta + p.qp.rho * self.z[a].dot(&u);
        }
        let s = &mut self.s[..f * f];
        cholesky_columns(s, f, 0, f);
        // A pivot that is not positive comes out of the square root as 0 or NaN.
        if (0..f).any(|k| s[k * f + k] <= 0.0 || s[k * f + k].is_nan()) {
            return None;
        }
        let d = &mut self.rhs[..f];
        for k in 0..f {
            d[k] = (d[k] - (0..k).map(|q| s[q * f + k] * d[q]).sum::<f64>()) / s[k * f + k];
        }
        for k in (0..f).rev() {
            d[k] = (d[k] - (k + 1..f).map(|q| s[k * f + q] * d[q]).sum::<f64>()) / s[k * f + k];
        }
        // The angles' step, and what it does to the wrench.
        self.dir[..nj].fill(0.0);
        let mut turned = Vector6::zeros();
        let mut coupled = Vector6::zeros();
        for (a, &da) in d.iter().enumerate() {
            let j = self.free_angles[a];
            self.dir[j] = da;
            turned += p.jacobian()[j] * da;
            coupled += self.sums[j].m * da;
        }
        // d_F = 1/2 (y - rho A_s^T N^-1 A_s y), with A_s y = -u - sum m_j d_j - rho G J_f d_a.
        let a_y = -u - coupled - gram * turned * p.qp.rho;
        let back = chol.solve(&a_y);
        for i in 0..n {
            let k = nj + i;
            self.dir[k] = if self.state[k] == FREE {
                let a = &p.columns()[i];
                let mut y = -self.grad[k] - p.qp.rho * a.dot(&turned);
                if let Some(j) = p.qp.joint_of[i] {
                    y -= p.qp.h_af[i] * self.dir[j];
                }
                0.5 * (y - p.qp.rho * a.dot(&back))
            } else {
                0.0
            };
        }
        Some(())
    }

    /// Over the free thrusts (every thrust with `all_thrusts`): the [`Reduction`] and the
    /// per-joint sums; for the first `f` entries of `free_angles`, `Z` and `S` (f x f,
    /// column-major, in `s`).
    fn reduce(&mut self, p: &StructuredQp, f: usize, all_thrusts: bool) -> Option<Reduction> {
        let nj = p.qp.joints;
        self.sums.fill(JointSums::default());
        let mut gram = Matrix6::zeros();
        let mut u = Vector6::zeros();
        for (i, a) in p.columns().iter().enumerate() {
            let k = nj + i;
            if !all_thrusts && self.state[k] != FREE {
                continue;
            }
            gram.syger(1.0, a, a, 1.0);
            let g = self.grad[k];
            u += a * g;
            if let Some(j) = p.qp.joint_of[i] {
                let e = p.qp.h_af[i];
                let sums = &mut self.sums[j];
                sums.m += a * e;
                sums.eps += e * e;
                sums.eta += e * g;
            }
        }
        // `syger` fills the lower triangle only.
        gram.fill_upper_triangle_with_lower_triangle();
        let chol = (Matrix6::identity() * 2.0 + gram * p.qp.rho).cholesky()?;
        for a in 0..f {
            let j = self.free_angles[a];
            self.z[a] = chol.solve(&(p.jacobian()[j] - self.sums[j].m * 0.5));
        }
        for a in 0..f {
            let j = self.free_angles[a];
            let pj = p.jacobian()[j] - self.sums[j].m * 0.5;
            for b in 0..f {
                self.s[b * f + a] = 2.0 * p.qp.rho * pj.dot(&self.z[b]);
            }
            self.s[a * f + a] += p.angle_curvature(j) - 0.5 * self.sums[j].eps;
        }
        Some(Reduction { chol, gram, u })
    }
}
