//! The corrector: constrained weighted least squares for the thrusts (the paper's eq. 15).
//!
//! `min_F ||W_F F||^2 + ||W_B (A F - w)||^2  s.t.  f_min <= F <= f_max`, with diagonal
//! weights, solved as the box-constrained least-squares problem `min ||M F - b||^2` with
//! `M = [W_B A; W_F]`, `b = [W_B w; 0]` by [`BoxLsq`], warm-started from the previous
//! call's active set.
//!
//! # Memory
//! [`Corrector::new`] allocates `M`, `b` and the solver workspace; [`Corrector::solve`]
//! allocates nothing.

use crate::lsq::{BoxLsq, LsqOutcome, LsqProblem};

/// Number of wrench components (force and torque in the body frame).
const WRENCH: usize = 6;

/// Solver of eq. (15) for a fixed number of thrusters and fixed diagonal weights.
#[derive(Clone, Debug)]
pub struct Corrector {
    n: usize,
    wrench_weights: [f64; WRENCH],
    /// `M = [W_B A; W_F]`, column-major `(6 + n) x n`; the `W_F` rows never change.
    m: Vec<f64>,
    /// `b = [W_B w; 0]`.
    b: Vec<f64>,
    lsq: BoxLsq,
}

impl Corrector {
    /// Corrector for `n` thrusters with diagonal weights: `thrust_weights` (`W_F`, length
    /// `n`, `1/N`) and `wrench_weights` (`W_B`, length 6, per unit of each wrench
    /// component). Zero thrust weights are allowed (the solver handles the rank loss).
    ///
    /// # Panics
    /// If a slice has the wrong length or a weight is negative or not finite (the caller
    /// validates its settings first).
    pub fn new(n: usize, thrust_weights: &[f64], wrench_weights: &[f64]) -> Self {
        assert_eq!(
            thrust_weights.len(),
            n,
            "thrust_weights must have n entries"
        );
        assert_eq!(
            wrench_weights.len(),
            WRENCH,
            "wrench_weights must have 6 entries"
        );
        let valid = |w: &f64| w.is_finite() && *w >= 0.0;
        assert!(
            thrust_weights.iter().all(valid) && wrench_weights.iter().all(valid),
            "weights must be finite and non-negative"
        );
        let rows = WRENCH + n;
        let mut m = vec![0.0; rows * n];
        for (j, &wf) in thrust_weights.iter().enumerate() {
            m[j * rows + WRENCH + j] = wf;
        }
        let mut ww = [0.0; WRENCH];
        ww.copy_from_slice(wrench_weights);
        Self {
            n,
            wrench_weights: ww,
            m,
            b: vec![0.0; rows],
            lsq: BoxLsq::new(rows, n),
        }
    }

    /// Solves eq. (15) for the `6 x n` column-major configuration matrix `a` and the
    /// desired `wrench`, with thrust bounds `lo`, `hi` (N). `forces` is the warm start on
    /// entry and the solution on exit; see [`BoxLsq::solve`] for the iteration limit and
    /// the warm start. Allocates nothing. Input must be finite (the caller checks).
    ///
    /// # Panics
    /// If a slice length does not match `n`, or some `lo[i] > hi[i]`.
    pub fn solve(
        &mut self,
        a: &[f64],
        wrench: &[f64; 6],
        lo: &[f64],
        hi: &[f64],
        forces: &mut [f64],
        max_iterations: usize,
    ) -> LsqOutcome {
        let n = self.n;
        assert_eq!(a.len(), WRENCH * n, "a must be 6 x n");
        let rows = WRENCH + n;
        for j in 0..n {
            for i in 0..WRENCH {
                self.m[j * rows + i] = self.wrench_weights[i] * a[j * WRENCH + i];
            }
        }
        for ((bi, wi), w) in self.b.iter_mut().zip(&self.wrench_weights).zip(wrench) {
            *bi = wi * w;
        }
        let problem = LsqProblem {
            rows,
            cols: n,
            m: &self.m,
            b: &self.b,
            lo,
            hi,
        };
        self.lsq.solve(&problem, forces, max_iterations)
    }

    /// Gradient of `1/2` the objective at the last solution (see [`BoxLsq::gradient`]):
    /// the thrust-bound multipliers.
    pub fn gradient(&self) -> &[f64] {
        self.lsq.gradient()
    }

    /// Forgets the active set, so the next solve starts cold.
    pub fn forget_active_set(&mut self) {
        self.lsq.forget_active_set();
    }
}
