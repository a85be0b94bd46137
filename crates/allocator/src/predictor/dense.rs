//! The predictor's dense path: the Cholesky factor `T = L L^T` of the whole QP Hessian
//! (thrusts first, so that it leaves the Schur complement on the way), the optimum with
//! the thrusts free (the angles' own J x J box problem, the thrusts by back substitution),
//! and [`BoxLsq`] on `M = L^T` when a thrust leaves its box (see "Least-squares form" in
//! [`crate::predictor`]). Fastest for few thrusters.

use super::curvature::Curvature;
use super::kernels::{cholesky_columns, with_const_size};
use super::qp::StepQp;
use crate::lsq::{BoxLsq, LsqOutcome, LsqProblem};

/// The dense path's buffers.
#[derive(Clone, Debug)]
pub(super) struct DenseSolver {
    /// `T = H + rho B^T B` with thrusts first, overwritten by its Cholesky factor `L`
    /// (lower triangle), column-major dim x dim.
    t: Vec<f64>,
    /// `q = g - rho B^T r` in the same order, then `c = -L^-1 q`.
    q: Vec<f64>,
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
    /// `M = L^T` with columns in the `dx` order, column-major dim x dim, and whether it
    /// is formed for the current build.
    m: Vec<f64>,
    m_formed: bool,
    /// The full active-set solvers of the step and of the negative-curvature candidates.
    lsq: BoxLsq,
    cand_lsq: BoxLsq,
}

impl DenseSolver {
    pub fn new(joints: usize, thrusters: usize) -> Self {
        let dim = joints + thrusters;
        Self {
            t: vec![0.0; dim * dim],
            q: vec![0.0; dim],
            y: vec![0.0; dim],
            angle_m: vec![0.0; joints * joints],
            angle_step: vec![0.0; joints],
            angle_lsq: BoxLsq::new(joints, joints),
            held: vec![false; joints],
            free: vec![0; joints],
            free_s: vec![0.0; joints * joints],
            free_rhs: vec![0.0; joints],
            m: vec![0.0; dim * dim],
            m_formed: false,
            lsq: BoxLsq::new(dim, dim),
            cand_lsq: BoxLsq::new(dim, dim),
        }
    }

    /// Forms `T` and `q`, factors `T` (convexifying its Schur complement on the way, in
    /// `curvature`) and turns `q` into `b = c = -L^-1 q` (`M = L^T` waits for
    /// [`Self::form_m`]).
    pub fn factor(&mut self, qp: &StepQp, curvature: &mut Curvature, min_eigenvalue: f64) {
        let dim = qp.dim();
        with_const_size!(dim, D => self.factor_sized::<D>(qp, curvature, min_eigenvalue))
    }

    /// The built QP's minimiser into `step` (the `dx` order), from `dx = 0` and the
    /// previous active set: the optimum with the thrusts free when its thrusts are inside
    /// their box, else the full active-set solver.
    pub fn solve(
        &mut self,
        qp: &StepQp,
        schur: &[f64],
        step: &mut [f64],
        max_iterations: usize,
    ) -> LsqOutcome {
        if let Some(outcome) = self.thrusts_free_step_fits(qp, schur, step, max_iterations) {
            return outcome;
        }
        self.form_m(qp);
        step.fill(0.0);
        let problem = LsqProblem {
            rows: qp.dim(),
            cols: qp.dim(),
            m: &self.m,
            b: &self.q,
            lo: &qp.lo,
            hi: &qp.hi,
        };
        self.lsq.solve(&problem, step, max_iterations)
    }

    /// The QP over a candidate box `lo..hi` whose angles are pinned, into `step`: the
    /// thrusts by back substitution, or the full solver when one leaves its box.
    pub fn solve_candidate(
        &mut self,
        qp: &StepQp,
        lo: &[f64],
        hi: &[f64],
        step: &mut [f64],
        max_iterations: usize,
    ) -> LsqOutcome {
        let (nj, n) = (qp.joints, qp.thrusters);
        // The thrusts for these angles, unless one leaves its box.
        self.y[n..].copy_from_slice(&lo[..nj]);
        if self.thrusts_fit(qp) {
            step[nj..].copy_from_slice(&self.y[..n]);
            step[..nj].copy_from_slice(&lo[..nj]);
            return LsqOutcome {
                iterations: 1,
                converged: true,
            };
        }
        self.form_m(qp);
        let problem = LsqProblem {
            rows: qp.dim(),
            cols: qp.dim(),
            m: &self.m,
            b: &self.q,
            lo,
            hi,
        };
        self.cand_lsq.solve(&problem, step, max_iterations)
    }

    /// Forgets the active sets, so the next solve starts cold.
    pub fn forget_active_set(&mut self) {
        self.lsq.forget_active_set();
        self.angle_lsq.forget_active_set();
    }

    /// [`Self::factor`] with `dim = D` known at compile time (any size when `D` is 0).
    fn factor_sized<const D: usize>(
        &mut self,
        qp: &StepQp,
        curvature: &mut Curvature,
        min_eigenvalue: f64,
    ) {
        let (nj, n) = (qp.joints, qp.thrusters);
        let dim = if D > 0 { D } else { nj + n };
        assert!(self.t.len() == dim * dim && self.q.len() == dim && qp.b_factor.len() == dim);
        let schur = &mut curvature.schur;
        // T = rho B^T B (lower triangle, factorisation order), q = g - rho B^T r ...
        for c in 0..dim {
            let bc = qp.b_factor[c];
            for r in c..dim {
                self.t[c * dim + r] = qp.rho * bc.dot(&qp.b_factor[r]);
            }
            self.q[c] = -qp.rho * bc.dot(&qp.r);
        }
        // ... plus the Hessian's blocks and the gradient g = (0, 2 F).
        for i in 0..n {
            self.t[i * dim + i] += 2.0;
            self.q[i] += 2.0 * qp.forces[i];
            if let Some(j) = qp.joint_of[i] {
                self.t[i * dim + n + j] += qp.h_af[i];
            }
        }
        for j in 0..nj {
            self.t[(n + j) * dim + n + j] += qp.h_aa[j];
        }
        // Right-looking Cholesky of the thrust block (2 I + rho A^T A: positive definite);
        // it leaves the Schur complement S in the trailing block.
        cholesky_columns(&mut self.t, dim, 0, n);
        for j in 0..nj {
            for i in 0..nj {
                schur[j * nj + i] = self.t[(n + i.min(j)) * dim + n + i.max(j)];
            }
        }
        curvature.convexify(min_eigenvalue);
        for j in 0..nj {
            self.t[(n + j) * dim + n + j] += curvature.shift;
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
    fn form_m(&mut self, qp: &StepQp) {
        if self.m_formed {
            return;
        }
        let dim = qp.dim();
        // Row k of M is column k of L.
        self.m.fill(0.0);
        for c in 0..dim {
            let ec = qp.external(c);
            for k in 0..=c {
                self.m[ec * dim + k] = self.t[k * dim + c];
            }
        }
        self.m_formed = true;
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
    fn thrusts_free_step_fits(
        &mut self,
        qp: &StepQp,
        schur: &[f64],
        step: &mut [f64],
        max_iterations: usize,
    ) -> Option<LsqOutcome> {
        let (nj, n) = (qp.joints, qp.thrusters);
        let mut outcome = LsqOutcome {
            iterations: 1,
            converged: true,
        };
        // The unconstrained minimiser's angles (the trailing part of the back substitution).
        self.back_substitute(qp.dim(), n, qp.dim());
        let inside = |j: usize, y: f64| qp.lo[j] <= y && y <= qp.hi[j];
        if (0..nj).all(|j| inside(j, self.y[n + j])) || self.held_angles_fit(qp, schur) {
            // The unconstrained angles, or those that left the box held at the bounds
            // they crossed with the others re-optimised, are optimal.
        } else {
            // The angles' box QP: M = L_S^T (upper triangular, column-major J x J), b = c_a,
            // from the guess projected onto the box (the joints that left it at the bound
            // they crossed).
            for j in 0..nj {
                for p in 0..nj {
                    self.angle_m[j * nj + p] = if p <= j {
                        self.t[(n + p) * qp.dim() + n + j]
                    } else {
                        0.0
                    };
                }
                self.angle_step[j] = self.y[n + j].clamp(qp.lo[j], qp.hi[j]);
            }
            let problem = LsqProblem {
                rows: nj,
                cols: nj,
                m: &self.angle_m,
                b: &self.q[n..],
                lo: &qp.lo[..nj],
                hi: &qp.hi[..nj],
            };
            outcome = self
                .angle_lsq
                .solve(&problem, &mut self.angle_step, max_iterations);
            if !outcome.converged {
                return None;
            }
            self.y[n..].copy_from_slice(&self.angle_step);
        }
        if !self.thrusts_fit(qp) {
            return None;
        }
        for k in 0..qp.dim() {
            let e = qp.external(k);
            step[e] = self.y[k];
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
    fn held_angles_fit(&mut self, qp: &StepQp, schur: &[f64]) -> bool {
        let (nj, n, dim) = (qp.joints, qp.thrusters, qp.dim());
        // L_S[(j, p)], p <= j.
        let l_s = |t: &[f64], j: usize, p: usize| t[(n + p) * dim + n + j];
        let mut free = 0;
        for j in 0..nj {
            let y = self.y[n + j];
            self.held[j] = !(qp.lo[j] <= y && y <= qp.hi[j]);
            if self.held[j] {
                self.y[n + j] = y.clamp(qp.lo[j], qp.hi[j]);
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
                        rhs -= schur[l * nj + j] * self.y[n + l];
                    }
                }
                self.free_rhs[a] = rhs;
                for (b, &l) in self.free[..free].iter().enumerate() {
                    self.free_s[b * free + a] = schur[l * nj + j];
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
                if !(qp.lo[j] <= y && y <= qp.hi[j]) {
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
            let (at_lo, at_hi) = (self.y[n + j] == qp.lo[j], self.y[n + j] == qp.hi[j]);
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
    fn back_substitute(&mut self, dim: usize, from: usize, to: usize) {
        with_const_size!(dim, D => self.back_substitute_sized::<D>(dim, from, to))
    }

    /// [`Self::back_substitute`] with `dim = D` known at compile time (any size when `D`
    /// is 0).
    fn back_substitute_sized<const D: usize>(&mut self, dim: usize, from: usize, to: usize) {
        let dim = if D > 0 { D } else { dim };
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
    fn thrusts_fit(&mut self, qp: &StepQp) -> bool {
        let (nj, n) = (qp.joints, qp.thrusters);
        self.back_substitute(qp.dim(), 0, n);
        (0..n).all(|i| qp.lo[nj + i] <= self.y[i] && self.y[i] <= qp.hi[nj + i])
    }
}
