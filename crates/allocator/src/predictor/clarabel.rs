//! The reference solve of the predictor's QP by Clarabel (tests and benchmarks).

use nalgebra::DMatrix;

use super::qp::WRENCH;
use super::Predictor;
use crate::lsq::LsqProblem;
use crate::reference;

impl Predictor {
    /// Solves the built QP with Clarabel, then sets the step and multipliers as
    /// [`Predictor::solve`] does: the reference for tests and benchmarks (it allocates and
    /// is far slower; no negative-curvature steps). Independent of the dense path's
    /// factorisation: `T = H + rho B^T B` and `q = g - rho B^T r` are formed here from the
    /// Hessian blocks, B and r, factored by nalgebra's Cholesky `T = L L^T`, and
    /// `min ||L^T dx + L^-1 q||^2` over the step box goes to
    /// `reference::solve_with_clarabel` (feature `reference`), whose interior-point method needs this
    /// least-squares form: on `1/2 dx^T T dx + q^T dx` directly its relative gap criterion
    /// stops far from the optimum, the objective being of order `rho ||r||^2`.
    ///
    /// # Errors
    /// When `T` is not positive definite (it always is after convexification) or Clarabel
    /// fails.
    pub fn solve_with_clarabel(&mut self) -> Result<(), String> {
        let dim = self.dim();
        let b = DMatrix::from_column_slice(WRENCH, dim, &self.qp.b_mat);
        let t = self.hessian() + self.qp.rho * b.transpose() * &b;
        let mut q = -self.qp.rho * b.transpose() * self.qp.r;
        for i in 0..self.qp.thrusters {
            q[self.qp.joints + i] += 2.0 * self.qp.forces[i];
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
            lo: &self.qp.lo,
            hi: &self.qp.hi,
        };
        let x = reference::solve_with_clarabel(&problem)?;
        // Clip to the box: an interior-point solution may sit a hair outside.
        for (k, xk) in x.iter().enumerate() {
            self.step[k] = xk.clamp(self.qp.lo[k], self.qp.hi[k]);
        }
        self.update_multipliers();
        Ok(())
    }
}
