//! The corrector's box least squares through the 6-dimensional wrench space, for many
//! thrusters.
//!
//! Solves `min sum_i d_i x_i^2 + ||W (A x - w)||^2  s.t.  lo <= x <= hi` with `A` of size
//! `6 x n`, every `d_i > 0` and a diagonal `W > 0`: the corrector's eq. (15) with
//! `d_i = W_F,i^2`. It runs the same primal active-set method as [`crate::lsq::BoxLsq`]
//! (same warm start, same ratio test, same multiplier test and tolerance, so the same
//! sequence of working sets up to rounding, and the same unique minimiser: the objective
//! is strictly convex when every `d_i > 0`), but solves each subproblem in the wrench
//! space instead of by QR of the `(6 + n) x n` matrix `[W A; D^1/2]`.
//!
//! With the free set `S` and the held thrusts fixed, the subproblem's normal equations
//! are `(D_S + A_S^T W^2 A_S) x_S = A_S^T W^2 r`, `r = w - A_H x_H`: a diagonal plus a
//! rank-6 term. In the scaled variables `u = D^1/2 x_S` it is
//! `min ||u||^2 + ||C_S u - t||^2` with `C_S = W A_S D_S^-1/2` (`6 x s`) and `t = W r`,
//! solved through the QR factorisation of `C_S^T` (`s x 6`): see
//! `LowRankLsq::subproblem`. `y = W^2 (w - A x)` is the wrench-error price at the
//! subproblem minimiser, and the bound multipliers are `d_i x_i - a_i^T y`. (The Woodbury
//! form `x_S = D_S^-1 A_S^T (W^-2 + A_S D_S^-1 A_S^T)^-1 r` is shorter but forms the
//! thrusts from `y`, which is `W^2 ~ 1e10` times the wrench error of an unattainable
//! demand: that cancels to about `1e-4` N. The QR form never does.)
//!
//! # Work
//! Per active-set iteration, with `s` free variables: gathering and QR of `C_S^T`
//! (`~84 s` flops), a 12 x 6 Givens solve (constant), `u = Q_1 v` (`24 s`), and `O(n)`
//! for the held thrusts' residual, the ratio test and, at a subproblem minimiser, the
//! multipliers: about `150 n` flops, against the dense solver's `O(n^2)` column updates
//! per iteration and `O(n^3)` factorisation per solve. The QR is rebuilt at every
//! iteration (no updating), so on solves with many active-set changes the dense solver's
//! cheap updates win up to a few tens of variables (see `docs/performance.md`).
//!
//! # Memory
//! [`LowRankLsq::new`] allocates every buffer; [`LowRankLsq::solve`] allocates nothing.

use std::cmp::Ordering;

use nalgebra::{Matrix6, Vector6};

use crate::lsq::{project_start, step_free_variables, LsqOutcome, LsqSettings, AT_LO, FREE};

/// Number of wrench components.
const WRENCH: usize = 6;

/// A problem for [`LowRankLsq`]: `min sum d_i x_i^2 + ||W (A x - w)||^2`, `lo <= x <= hi`.
#[derive(Clone, Copy, Debug)]
pub struct LowRankProblem<'a> {
    /// `A`, column-major `6 x n`.
    pub a: &'a [f64],
    /// The diagonal of `W` (all `> 0`).
    pub wrench_weights: &'a [f64; WRENCH],
    /// `d`, `n` entries, all `> 0`.
    pub thrust_costs: &'a [f64],
    /// `w`.
    pub wrench: &'a [f64; WRENCH],
    /// Lower bounds, `n` entries.
    pub lo: &'a [f64],
    /// Upper bounds, `n` entries, each `>= lo`.
    pub hi: &'a [f64],
}

impl LowRankProblem<'_> {
    fn column(&self, i: usize) -> Vector6<f64> {
        Vector6::from_column_slice(&self.a[i * WRENCH..(i + 1) * WRENCH])
    }
}

/// Active-set solver for [`LowRankProblem`]s with a preallocated workspace.
#[derive(Clone, Debug)]
pub struct LowRankLsq {
    settings: LsqSettings,
    /// Per variable: FREE, AT_LO or AT_HI. Kept between calls as the warm start.
    state: Vec<i8>,
    /// `n` of the call that left `state`; 0 when there is none.
    state_cols: usize,
    /// `W a_i / sqrt(d_i)` per variable (column-major `6 x n`) of the current solve.
    scaled: Vec<f64>,
    /// The free variables of the current subproblem, `s` of them.
    free: Vec<usize>,
    /// Householder QR of `C_S^T`, column-major `s x 6`.
    work: Vec<f64>,
    /// `u = Q_1 v`, per free position.
    u: Vec<f64>,
    /// Subproblem step, per variable (0 on held ones).
    step: Vec<f64>,
    /// `d_i x_i - a_i^T W^2 (w - A x)` at the last solution.
    grad: Vec<f64>,
    grad_len: usize,
}

impl LowRankLsq {
    /// Workspace for up to `max_cols` variables, with default [`LsqSettings`].
    pub fn new(max_cols: usize) -> Self {
        Self {
            settings: LsqSettings::default(),
            state: vec![FREE; max_cols],
            state_cols: 0,
            scaled: vec![0.0; WRENCH * max_cols],
            free: vec![0; max_cols],
            work: vec![0.0; WRENCH * max_cols],
            u: vec![0.0; max_cols],
            step: vec![0.0; max_cols],
            grad: vec![0.0; max_cols],
            grad_len: 0,
        }
    }

    /// Solves `p` in place, as [`crate::lsq::BoxLsq::solve`] does (warm start, iteration
    /// limit, `x` on entry and exit). Allocates nothing. Input must be finite (bounds may
    /// be infinite).
    ///
    /// # Panics
    /// If the problem is larger than the workspace, a slice length does not match, or a
    /// weight is not positive.
    pub fn solve(
        &mut self,
        p: &LowRankProblem,
        x: &mut [f64],
        max_iterations: usize,
    ) -> LsqOutcome {
        let n = p.thrust_costs.len();
        assert!(n <= self.state.len(), "problem exceeds workspace");
        assert_eq!(p.a.len(), WRENCH * n, "a must be 6 x n");
        assert_eq!(p.lo.len(), n, "lo must have n entries");
        assert_eq!(p.hi.len(), n, "hi must have n entries");
        assert_eq!(x.len(), n, "x must have n entries");
        assert!(
            p.thrust_costs
                .iter()
                .chain(p.wrench_weights)
                .all(|&d| d > 0.0),
            "weights must be positive"
        );
        assert!(
            p.lo.iter()
                .zip(p.hi)
                .all(|(l, h)| l.partial_cmp(h) != Some(Ordering::Greater)),
            "lo must not exceed hi"
        );
        if self.state_cols != n {
            self.forget_active_set();
        }
        project_start(&mut self.state[..n], x, p.lo, p.hi);
        self.state_cols = n;

        let w2 = Vector6::from_fn(|k, _| p.wrench_weights[k].powi(2));
        let w = Vector6::from_column_slice(p.wrench);
        let wv = Vector6::from_column_slice(p.wrench_weights);
        let bnorm = w.component_mul(&wv).norm();
        for i in 0..n {
            let c = p.column(i).component_mul(&wv) / p.thrust_costs[i].sqrt();
            self.scaled[i * WRENCH..(i + 1) * WRENCH].copy_from_slice(c.as_slice());
        }
        let mut y = Vector6::zeros();
        let mut iterations = 0;
        let mut converged = false;
        while iterations < max_iterations {
            iterations += 1;
            let mut r = w;
            for i in (0..n).filter(|&i| self.state[i] != FREE) {
                r -= p.column(i) * x[i];
            }
            // The subproblem minimiser, as `u = D^1/2 x_S`, into `step`.
            let t = r.component_mul(&wv);
            let Some(price) = self.subproblem(n, &t) else {
                break;
            };
            y = price.component_mul(&wv);
            for (i, xi) in x.iter().enumerate() {
                self.step[i] = if self.state[i] == FREE {
                    self.step[i] / p.thrust_costs[i].sqrt() - xi
                } else {
                    0.0
                };
            }
            let (state, step) = (&mut self.state[..n], &self.step[..n]);
            if step_free_variables(state, step, x, p.lo, p.hi).is_some() {
                continue;
            }

            // At the subproblem minimiser: `y = W^2 (w - A x)`; check the held bounds.
            let mxnorm = self.objective_norm(p, x, &w, &y, &w2);
            let mut worst = None;
            let mut worst_violation = 0.0;
            for (i, xi) in x.iter().enumerate() {
                let side = self.state[i];
                if side == FREE || p.lo[i] == p.hi[i] {
                    continue;
                }
                let a = p.column(i);
                let g = p.thrust_costs[i] * xi - a.dot(&y);
                let violation = if side == AT_LO { -g } else { g };
                let colnorm = (p.thrust_costs[i] + a.dot(&a.component_mul(&w2))).sqrt();
                let tolerance = self.settings.multiplier_tolerance * colnorm * (mxnorm + bnorm);
                if violation > tolerance && violation > worst_violation {
                    worst_violation = violation;
                    worst = Some(i);
                }
            }
            match worst {
                None => {
                    converged = true;
                    break;
                }
                Some(i) => {
                    self.state[i] = FREE;
                }
            }
        }

        if !converged {
            // The price at the returned point itself (not at a subproblem minimiser).
            let mut made = Vector6::zeros();
            for (i, xi) in x.iter().enumerate() {
                made += p.column(i) * *xi;
            }
            y = (w - made).component_mul(&w2);
        }
        for (i, xi) in x.iter().enumerate() {
            self.grad[i] = p.thrust_costs[i] * xi - p.column(i).dot(&y);
        }
        self.grad_len = n;
        LsqOutcome {
            iterations,
            converged,
        }
    }

    /// The subproblem `min ||u||^2 + ||C_S u - t||^2` over the free variables (`C_S` their
    /// scaled columns `W a_i / sqrt(d_i)`, `u_i = sqrt(d_i) x_i`, `t = W r`), solved
    /// without forming a 6 x 6 normal matrix: Householder QR `C_S^T = Q_1 R_1` (`s x 6`,
    /// `72 s` flops), then the 12 x 6 problem `min ||v||^2 + ||R_1^T v - t||^2` by Givens
    /// rotations, and `u = Q_1 v` (`24 s`). Forming `u` from the dual `W^2`-scaled price
    /// instead would cancel: that price is `1e10` times the wrench error, `u` is not.
    /// Writes `u_i` into `step[i]` and returns `t - C_S u`, the scaled wrench error;
    /// `None` on a singular triangle (rounding only: it is `>= I`).
    fn subproblem(&mut self, n: usize, t: &Vector6<f64>) -> Option<Vector6<f64>> {
        let mut s = 0;
        for i in (0..n).filter(|&i| self.state[i] == FREE) {
            self.free[s] = i;
            s += 1;
        }
        for k in 0..WRENCH {
            for (q, &i) in self.free[..s].iter().enumerate() {
                self.work[k * s + q] = self.scaled[i * WRENCH + k];
            }
        }
        let mut r1 = Matrix6::<f64>::zeros();
        let mut beta = [0.0; WRENCH];
        let kmax = s.min(WRENCH);
        for k in 0..kmax {
            let (head, tail) = self.work.split_at_mut((k + 1) * s);
            let v = &mut head[k * s + k..(k + 1) * s];
            let sigma = v.iter().map(|e| e * e).sum::<f64>().sqrt();
            if sigma > 0.0 {
                let alpha = if v[0] > 0.0 { -sigma } else { sigma };
                beta[k] = 1.0 / (sigma * (sigma + v[0].abs()));
                v[0] -= alpha;
                r1[(k, k)] = alpha;
                for j in (k + 1)..WRENCH {
                    let col = &mut tail[(j - k - 1) * s + k..(j - k) * s];
                    let d = beta[k] * v.iter().zip(col.iter()).map(|(a, b)| a * b).sum::<f64>();
                    col.iter_mut().zip(v.iter()).for_each(|(c, a)| *c -= d * a);
                }
            }
            for j in (k + 1)..WRENCH {
                r1[(k, j)] = self.work[j * s + k];
            }
        }
        // min ||v||^2 + ||R_1^T v - t||^2: fold the rows of R_1^T into the triangle of I.
        let mut tri = Matrix6::<f64>::identity();
        let mut qtb = Vector6::zeros();
        for k in 0..WRENCH {
            let mut row = r1.column(k).into_owned();
            let mut rhs = t[k];
            for m in 0..WRENCH {
                if row[m] == 0.0 {
                    continue;
                }
                let h = tri[(m, m)].hypot(row[m]);
                let (c, sn) = (tri[(m, m)] / h, row[m] / h);
                for j in m..WRENCH {
                    let (a, b) = (tri[(m, j)], row[j]);
                    tri[(m, j)] = c * a + sn * b;
                    row[j] = c * b - sn * a;
                }
                let (a, b) = (qtb[m], rhs);
                qtb[m] = c * a + sn * b;
                rhs = c * b - sn * a;
            }
        }
        let mut v = qtb;
        for k in (0..WRENCH).rev() {
            let tail: f64 = ((k + 1)..WRENCH).map(|j| tri[(k, j)] * v[j]).sum();
            if tri[(k, k)] == 0.0 || !tri[(k, k)].is_finite() {
                return None;
            }
            v[k] = (v[k] - tail) / tri[(k, k)];
        }
        // u = Q_1 [v; 0] = H_0 ... H_{kmax-1} [v; 0].
        let u = &mut self.u[..s];
        u.fill(0.0);
        u[..kmax].copy_from_slice(&v.as_slice()[..kmax]);
        for k in (0..kmax).rev() {
            let h = &self.work[k * s + k..(k + 1) * s];
            let d = beta[k] * h.iter().zip(&u[k..]).map(|(a, b)| a * b).sum::<f64>();
            u[k..].iter_mut().zip(h).for_each(|(e, a)| *e -= d * a);
        }
        for (q, &i) in self.free[..s].iter().enumerate() {
            self.step[i] = u[q];
        }
        Some(t - r1.transpose() * v)
    }

    /// `||M x||` of the stacked form `M = [W A; D^1/2]`, with `A x = w - W^-2 y`.
    fn objective_norm(
        &self,
        p: &LowRankProblem,
        x: &[f64],
        w: &Vector6<f64>,
        y: &Vector6<f64>,
        w2: &Vector6<f64>,
    ) -> f64 {
        let made = w - y.component_div(w2);
        let wrench_part = made.component_mul(&w2.map(f64::sqrt)).norm_squared();
        let thrust_part: f64 = x.iter().zip(p.thrust_costs).map(|(x, d)| d * x * x).sum();
        (wrench_part + thrust_part).sqrt()
    }

    /// Gradient of `1/2` the objective at the last solution: the bound multipliers, as
    /// [`crate::lsq::BoxLsq::gradient`]. Empty before the first solve.
    pub fn gradient(&self) -> &[f64] {
        &self.grad[..self.grad_len]
    }

    /// Forgets the working set, so the next solve starts cold.
    pub fn forget_active_set(&mut self) {
        self.state.fill(FREE);
        self.state_cols = 0;
    }
}
