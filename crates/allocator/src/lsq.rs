//! Box-constrained linear least squares by a warm-started primal active-set method.
//!
//! Solves `min ||M x - b||^2  s.t.  lo <= x <= hi` (Harkegard 2002, the method of QCAT's
//! `wls_alloc`):
//! 1. with the working set `W` (variables held at a bound) fixed, solve the unconstrained
//!    least-squares problem in the free variables;
//! 2. if that point is outside the box, step toward it until the first bound blocks and add
//!    that bound to `W`;
//! 3. otherwise move there; if every held variable has a multiplier of the right sign
//!    (gradient `>= 0` at a lower bound, `<= 0` at an upper one) the point satisfies the KKT
//!    conditions and is optimal (the problem is convex); else release the variable with the
//!    most violating multiplier.
//!
//! Every step lowers the objective (or leaves it unchanged), so the method is finite.
//!
//! Each subproblem is solved by Householder QR of the free columns, never through the
//! normal equations: with a residual weight of `1e5` the normal matrix would have a
//! condition number near `1e10` or more, QR works with the square root of it. The QR is
//! kept across iterations: releasing a variable appends its column (one column's work),
//! blocking one refactors only the columns after it.
//!
//! Rank-deficient free columns (e.g. a thruster with no thrust penalty whose column is a
//! combination of others) are handled by a greedy rank decision: a column whose part
//! orthogonal to the previous free columns is negligible (see
//! [`LsqSettings::rank_tolerance`]) keeps its current value in that subproblem. That still
//! gives a minimiser of the subproblem, so optimality and finiteness are unaffected.
//!
//! # Memory
//! [`BoxLsq::new`] allocates every buffer; [`BoxLsq::solve`] allocates nothing.
//!
//! # Non-finite input
//! The solver does not check its input for NaN or infinity in `m` and `b` (bounds may be
//! infinite). The caller checks finiteness; with non-finite data the result is unspecified,
//! but `solve` still returns after at most `max_iterations` iterations. Entries are
//! assumed well inside the `f64` range (column norms are formed from squares).

use std::cmp::Ordering;

use serde::{Deserialize, Serialize};

/// A box-constrained linear least-squares problem: `min ||M x - b||^2  s.t.  lo <= x <= hi`.
///
/// `m` is column-major (`rows x cols`), as nalgebra stores matrices. Bounds may be
/// infinite; `lo[i] == hi[i]` pins variable `i`.
#[derive(Clone, Copy, Debug)]
pub struct LsqProblem<'a> {
    /// Number of rows of `M` (length of `b`).
    pub rows: usize,
    /// Number of columns of `M` (number of variables).
    pub cols: usize,
    /// `M`, column-major, `rows * cols` entries.
    pub m: &'a [f64],
    /// Right-hand side, `rows` entries.
    pub b: &'a [f64],
    /// Lower bounds, `cols` entries.
    pub lo: &'a [f64],
    /// Upper bounds, `cols` entries, each `>= lo`.
    pub hi: &'a [f64],
}

/// What a call to [`BoxLsq::solve`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LsqOutcome {
    /// Subproblems solved (one per active-set change, plus the final check).
    pub iterations: usize,
    /// `true` when the KKT conditions hold at the returned point; `false` when the
    /// iteration limit stopped the solver first.
    pub converged: bool,
}

/// Numerical tolerances of [`BoxLsq`].
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct LsqSettings {
    /// A free column counts as linearly dependent on the free columns before it when its
    /// component orthogonal to them is at most this fraction of its norm (dimensionless,
    /// in `[0, 1)`). Default `1e-10`.
    pub rank_tolerance: f64,
    /// A bound is released only when its multiplier has the wrong sign by more than this
    /// fraction of `||column|| * (||M x|| + ||b||)`, the size of its rounding error
    /// (dimensionless, in `[0, 1)`). Default `1e-10`.
    pub multiplier_tolerance: f64,
}

impl Default for LsqSettings {
    fn default() -> Self {
        Self {
            rank_tolerance: 1e-10,
            multiplier_tolerance: 1e-10,
        }
    }
}

/// An [`LsqSettings`] field outside its range.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LsqSettingsError {
    /// The named tolerance is not a finite number in `[0, 1)`.
    #[error("lsq setting `{name}` = {value} must be a finite number in [0, 1)")]
    OutOfRange {
        /// Field name.
        name: &'static str,
        /// Offending value.
        value: f64,
    },
}

impl LsqSettings {
    /// Checks that both tolerances are finite and in `[0, 1)`.
    pub fn validate(&self) -> Result<(), LsqSettingsError> {
        for (name, value) in [
            ("rank_tolerance", self.rank_tolerance),
            ("multiplier_tolerance", self.multiplier_tolerance),
        ] {
            if !(0.0..1.0).contains(&value) {
                return Err(LsqSettingsError::OutOfRange { name, value });
            }
        }
        Ok(())
    }
}

/// Working-set state of one variable.
const FREE: i8 = 0;
const AT_LO: i8 = -1;
const AT_HI: i8 = 1;

/// Active-set solver for [`LsqProblem`]s with a preallocated workspace.
///
/// # Memory
/// All buffers are sized by [`BoxLsq::new`]; `solve` allocates nothing.
#[derive(Clone, Debug)]
pub struct BoxLsq {
    max_rows: usize,
    max_cols: usize,
    settings: LsqSettings,
    /// Per variable: FREE, AT_LO or AT_HI. Kept between calls as the warm start.
    state: Vec<i8>,
    /// `cols` of the call that left `state`; 0 when there is none.
    state_cols: usize,
    /// Free variables in factorisation order, `n_free` of them.
    order: Vec<usize>,
    /// Per position of `order`: whether that column got a Householder reflector.
    basic: Vec<bool>,
    n_free: usize,
    /// Variable of each reflector, `n_basic` of them.
    basic_var: Vec<usize>,
    n_basic: usize,
    /// Column `k` (leading dimension `rows`): `R[0..k, k]` above the diagonal, reflector
    /// `k` from row `k` on.
    qr: Vec<f64>,
    /// `2 / (v^T v)` of each reflector.
    tau: Vec<f64>,
    /// Reciprocal of the diagonal of `R` (non-zero by the rank decision).
    rdiag_inv: Vec<f64>,
    /// Norm of each column of `M`.
    colnorm: Vec<f64>,
    /// `b - M x`.
    resid: Vec<f64>,
    /// `Q^T (b - M x)`.
    work: Vec<f64>,
    /// Subproblem step, per reflector.
    step: Vec<f64>,
    /// `M^T (M x - b)` at the last solution; `grad_len` entries valid.
    grad: Vec<f64>,
    grad_len: usize,
}

impl BoxLsq {
    /// Workspace for problems up to `max_rows x max_cols`, with default [`LsqSettings`].
    /// Allocates every buffer here.
    pub fn new(max_rows: usize, max_cols: usize) -> Self {
        Self::with_settings(max_rows, max_cols, LsqSettings::default())
            .expect("default settings are valid")
    }

    /// Like [`BoxLsq::new`] with explicit tolerances; fails if they do not validate.
    pub fn with_settings(
        max_rows: usize,
        max_cols: usize,
        settings: LsqSettings,
    ) -> Result<Self, LsqSettingsError> {
        settings.validate()?;
        Ok(Self {
            max_rows,
            max_cols,
            settings,
            state: vec![FREE; max_cols],
            state_cols: 0,
            order: vec![0; max_cols],
            basic: vec![false; max_cols],
            n_free: 0,
            basic_var: vec![0; max_cols],
            n_basic: 0,
            qr: vec![0.0; max_rows * max_cols],
            tau: vec![0.0; max_cols],
            rdiag_inv: vec![0.0; max_cols],
            colnorm: vec![0.0; max_cols],
            resid: vec![0.0; max_rows],
            work: vec![0.0; max_rows],
            step: vec![0.0; max_cols],
            grad: vec![0.0; max_cols],
            grad_len: 0,
        })
    }

    /// Solves `p` in place. `x` holds the start point on entry (projected onto the box)
    /// and the solution on exit.
    ///
    /// The working set of the previous call with the same `cols` is the warm start (a
    /// member whose start value is not at its bound is dropped from it);
    /// [`BoxLsq::forget_active_set`] makes the start cold. Stops after `max_iterations`
    /// subproblems: then `converged` is `false`, and `x` is still inside the box and no
    /// worse than the projected start.
    ///
    /// Allocates nothing. Input must be finite (bounds may be infinite): see the module
    /// docs.
    ///
    /// # Panics
    /// If the problem is larger than the workspace, a slice length does not match
    /// `rows`/`cols`, or some `lo[i] > hi[i]`.
    pub fn solve(&mut self, p: &LsqProblem, x: &mut [f64], max_iterations: usize) -> LsqOutcome {
        let (rows, cols) = (p.rows, p.cols);
        assert!(
            rows <= self.max_rows && cols <= self.max_cols,
            "problem exceeds workspace"
        );
        assert_eq!(p.m.len(), rows * cols, "m must have rows * cols entries");
        assert_eq!(p.b.len(), rows, "b must have rows entries");
        assert_eq!(p.lo.len(), cols, "lo must have cols entries");
        assert_eq!(p.hi.len(), cols, "hi must have cols entries");
        assert_eq!(x.len(), cols, "x must have cols entries");
        assert!(
            p.lo.iter()
                .zip(p.hi)
                .all(|(l, h)| l.partial_cmp(h) != Some(Ordering::Greater)),
            "lo must not exceed hi"
        );
        if self.state_cols != cols {
            self.forget_active_set();
        }

        // Project the start and keep only the consistent part of the warm working set.
        for (i, xi) in x.iter_mut().enumerate() {
            let (lo, hi) = (p.lo[i], p.hi[i]);
            *xi = clamp(*xi, lo, hi);
            self.state[i] = if lo == hi {
                *xi = lo;
                AT_LO
            } else {
                match self.state[i] {
                    AT_LO if *xi == lo => AT_LO,
                    AT_HI if *xi == hi => AT_HI,
                    _ => FREE,
                }
            };
        }
        self.state_cols = cols;

        for j in 0..cols {
            self.colnorm[j] = norm(&p.m[j * rows..(j + 1) * rows]);
        }
        let bnorm = norm(p.b);
        self.n_free = 0;
        for i in 0..cols {
            if self.state[i] == FREE {
                self.order[self.n_free] = i;
                self.n_free += 1;
            }
        }
        self.factor_from(p, 0);
        self.update_residual(p, x);

        let mut iterations = 0;
        let mut converged = false;
        while iterations < max_iterations {
            iterations += 1;
            self.subproblem_step(rows);

            // Longest step toward the subproblem minimiser that stays in the box.
            let mut alpha = 1.0;
            let mut blocking = None;
            for k in 0..self.n_basic {
                let (i, s) = (self.basic_var[k], self.step[k]);
                let target = x[i] + s;
                if s < 0.0 && target < p.lo[i] {
                    let t = (p.lo[i] - x[i]) / s;
                    if t < alpha {
                        alpha = t;
                        blocking = Some((i, AT_LO));
                    }
                } else if s > 0.0 && target > p.hi[i] {
                    let t = (p.hi[i] - x[i]) / s;
                    if t < alpha {
                        alpha = t;
                        blocking = Some((i, AT_HI));
                    }
                }
            }
            for k in 0..self.n_basic {
                let i = self.basic_var[k];
                x[i] = clamp(x[i] + alpha * self.step[k], p.lo[i], p.hi[i]);
            }

            if let Some((i, side)) = blocking {
                x[i] = if side == AT_LO { p.lo[i] } else { p.hi[i] };
                self.state[i] = side;
                let pos = self.order[..self.n_free]
                    .iter()
                    .position(|&v| v == i)
                    .expect("a blocking variable is free");
                self.order.copy_within(pos + 1..self.n_free, pos);
                self.basic.copy_within(pos + 1..self.n_free, pos);
                self.n_free -= 1;
                self.factor_from(p, pos);
                self.update_residual(p, x);
                continue;
            }

            // At the subproblem minimiser: check the multipliers of the held bounds.
            self.update_residual(p, x);
            let mxnorm = mx_norm(&self.resid[..rows], p.b);
            let mut worst = None;
            let mut worst_violation = 0.0;
            for i in 0..cols {
                let side = self.state[i];
                if side == FREE || p.lo[i] == p.hi[i] {
                    continue;
                }
                // gradient g_i = m_i^T (M x - b) = -m_i^T resid; violation > 0 is wrong sign.
                let g = -dot(&p.m[i * rows..(i + 1) * rows], &self.resid[..rows]);
                let violation = if side == AT_LO { -g } else { g };
                let tolerance =
                    self.settings.multiplier_tolerance * self.colnorm[i] * (mxnorm + bnorm);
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
                    self.order[self.n_free] = i;
                    self.n_free += 1;
                    self.factor_from(p, self.n_free - 1);
                }
            }
        }

        // Gradient M^T (M x - b) = -M^T resid for the caller.
        for j in 0..cols {
            self.grad[j] = -dot(&p.m[j * rows..(j + 1) * rows], &self.resid[..rows]);
        }
        self.grad_len = cols;
        LsqOutcome {
            iterations,
            converged,
        }
    }

    /// Gradient of `1/2 ||M x - b||^2` at the last solution, `M^T (M x - b)`: the bound
    /// multipliers (`>= 0` on active lower bounds, `<= 0` on active upper bounds, about 0
    /// on free variables). Empty before the first solve.
    pub fn gradient(&self) -> &[f64] {
        &self.grad[..self.grad_len]
    }

    /// Forgets the working set, so the next solve starts cold (every variable free).
    pub fn forget_active_set(&mut self) {
        self.state.fill(FREE);
        self.state_cols = 0;
    }

    /// `resid = b - M x`.
    fn update_residual(&mut self, p: &LsqProblem, x: &[f64]) {
        let rows = p.rows;
        let resid = &mut self.resid[..rows];
        resid.copy_from_slice(p.b);
        for (j, &xj) in x.iter().enumerate() {
            if xj != 0.0 {
                for (r, &mij) in resid.iter_mut().zip(&p.m[j * rows..(j + 1) * rows]) {
                    *r -= mij * xj;
                }
            }
        }
    }

    /// Householder QR of the free columns `order[pos..n_free]`, keeping the reflectors of
    /// the columns before `pos`.
    fn factor_from(&mut self, p: &LsqProblem, pos: usize) {
        let rows = p.rows;
        let mut k = self.basic[..pos].iter().filter(|&&b| b).count();
        for q in pos..self.n_free {
            let var = self.order[q];
            let (done, rest) = self.qr.split_at_mut(k * rows);
            let col = &mut rest[..rows];
            col.copy_from_slice(&p.m[var * rows..(var + 1) * rows]);
            for r in 0..k {
                reflect(&done[r * rows..(r + 1) * rows], self.tau[r], r, col);
            }
            let s = norm(&col[k.min(rows)..]);
            let independent = k < rows && s > self.settings.rank_tolerance * self.colnorm[var];
            self.basic[q] = independent;
            if independent {
                let alpha = if col[k] > 0.0 { -s } else { s };
                let tail = s * s - col[k] * col[k];
                col[k] -= alpha;
                self.tau[k] = 2.0 / (col[k] * col[k] + tail);
                self.rdiag_inv[k] = 1.0 / alpha;
                self.basic_var[k] = var;
                k += 1;
            }
        }
        self.n_basic = k;
    }

    /// Step of the free subproblem: `step = argmin ||M_basic step - (b - M x)||`.
    fn subproblem_step(&mut self, rows: usize) {
        let work = &mut self.work[..rows];
        work.copy_from_slice(&self.resid[..rows]);
        for r in 0..self.n_basic {
            reflect(&self.qr[r * rows..(r + 1) * rows], self.tau[r], r, work);
        }
        for i in (0..self.n_basic).rev() {
            let mut acc = work[i];
            for j in i + 1..self.n_basic {
                acc -= self.qr[j * rows + i] * self.step[j];
            }
            self.step[i] = acc * self.rdiag_inv[i];
        }
    }
}

/// Applies the reflector `I - tau v v^T` stored in `v[k..]` to `y[k..]`.
fn reflect(v: &[f64], tau: f64, k: usize, y: &mut [f64]) {
    let s = tau * dot(&v[k..], &y[k..]);
    for (yi, vi) in y[k..].iter_mut().zip(&v[k..]) {
        *yi -= s * vi;
    }
}

/// `a . b` over the shorter length, with four partial sums so that the additions do not
/// wait on each other (the vectors here are 6..22 long; this is the solver's inner loop).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for l in 0..4 {
            acc[l] += x[l] * y[l];
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// `||M x||` from `resid = b - M x`.
fn mx_norm(resid: &[f64], b: &[f64]) -> f64 {
    resid
        .iter()
        .zip(b)
        .map(|(r, b)| (b - r) * (b - r))
        .sum::<f64>()
        .sqrt()
}

/// `x` clamped to `[lo, hi]`; NaN stays NaN.
fn clamp(x: f64, lo: f64, hi: f64) -> f64 {
    if x < lo {
        lo
    } else if x > hi {
        hi
    } else {
        x
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // index loops read like the matrix algebra
pub(crate) mod tests {
    use super::*;
    use crate::reference::solve_with_clarabel;
    use proptest::prelude::*;

    /// Small deterministic generator (xorshift64*), so instances are reproducible from a seed.
    pub(crate) struct Rng(u64);

    impl Rng {
        pub(crate) fn new(seed: u64) -> Self {
            Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
        }
        pub(crate) fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            let u = (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64;
            lo + (hi - lo) * u
        }
        fn chance(&mut self, p: f64) -> bool {
            self.uniform(0.0, 1.0) < p
        }
    }

    /// A random instance; `degenerate` adds zero and repeated columns and may make it wide.
    pub(crate) struct Instance {
        rows: usize,
        cols: usize,
        m: Vec<f64>,
        b: Vec<f64>,
        lo: Vec<f64>,
        hi: Vec<f64>,
        x0: Vec<f64>,
    }

    impl Instance {
        fn random(seed: u64, cols: usize, extra_rows: usize, degenerate: bool) -> Self {
            let mut rng = Rng::new(seed);
            let rows = if degenerate && rng.chance(0.5) {
                (cols / 2).max(1)
            } else {
                cols + extra_rows
            };
            // Like the corrector: the first rows (the wrench) weighted heavily at times.
            let heavy = if rng.chance(0.5) { 1e5 } else { 1.0 };
            let mut m = vec![0.0; rows * cols];
            for j in 0..cols {
                for i in 0..rows {
                    let w = if i < 6.min(rows) { heavy } else { 1.0 };
                    m[j * rows + i] = w * rng.uniform(-1.0, 1.0);
                }
            }
            if degenerate && cols >= 2 {
                let z = (rng.uniform(0.0, cols as f64) as usize).min(cols - 1);
                m[z * rows..(z + 1) * rows].fill(0.0);
                let (src, dst) = (0, cols - 1);
                for i in 0..rows {
                    m[dst * rows + i] = 2.0 * m[src * rows + i];
                }
            }
            let x_target: Vec<f64> = (0..cols).map(|_| rng.uniform(-2.0, 2.0)).collect();
            let mut b = vec![0.0; rows];
            for j in 0..cols {
                for i in 0..rows {
                    b[i] += m[j * rows + i] * x_target[j];
                }
            }
            for (i, bi) in b.iter_mut().enumerate() {
                let w = if i < 6.min(rows) { heavy } else { 1.0 };
                *bi += w * rng.uniform(-0.5, 0.5);
            }
            let mut lo = vec![0.0; cols];
            let mut hi = vec![0.0; cols];
            for j in 0..cols {
                lo[j] = rng.uniform(-1.5, 0.5);
                hi[j] = if rng.chance(0.1) {
                    lo[j]
                } else {
                    lo[j] + rng.uniform(0.1, 2.0)
                };
            }
            let x0 = (0..cols).map(|_| rng.uniform(-3.0, 3.0)).collect();
            Self {
                rows,
                cols,
                m,
                b,
                lo,
                hi,
                x0,
            }
        }

        fn problem(&self) -> LsqProblem<'_> {
            LsqProblem {
                rows: self.rows,
                cols: self.cols,
                m: &self.m,
                b: &self.b,
                lo: &self.lo,
                hi: &self.hi,
            }
        }

        fn residual(&self, x: &[f64]) -> Vec<f64> {
            let mut r: Vec<f64> = self.b.iter().map(|b| -b).collect();
            for j in 0..self.cols {
                for i in 0..self.rows {
                    r[i] += self.m[j * self.rows + i] * x[j];
                }
            }
            r
        }

        fn objective(&self, x: &[f64]) -> f64 {
            self.residual(x).iter().map(|r| r * r).sum()
        }

        fn column(&self, j: usize) -> &[f64] {
            &self.m[j * self.rows..(j + 1) * self.rows]
        }
    }

    /// Checks the KKT conditions of `x` directly from the data, and `gradient` against them.
    fn check_kkt(inst: &Instance, x: &[f64], gradient: &[f64]) -> Result<(), TestCaseError> {
        let r = inst.residual(x);
        let mx: Vec<f64> = r.iter().zip(&inst.b).map(|(r, b)| r + b).collect();
        let scale_rhs = norm(&mx) + norm(&inst.b);
        prop_assert_eq!(gradient.len(), inst.cols);
        for j in 0..inst.cols {
            let (lo, hi, xj) = (inst.lo[j], inst.hi[j], x[j]);
            prop_assert!(
                lo <= xj && xj <= hi,
                "x[{}] = {} outside [{}, {}]",
                j,
                xj,
                lo,
                hi
            );
            let g = dot(inst.column(j), &r);
            let tol = 1e-8 * norm(inst.column(j)) * scale_rhs + 1e-300;
            prop_assert!((g - gradient[j]).abs() <= tol, "gradient[{}]", j);
            if lo == hi {
                continue;
            }
            if xj == lo {
                prop_assert!(g >= -tol, "lower bound {} multiplier {} < 0", j, g);
            } else if xj == hi {
                prop_assert!(g <= tol, "upper bound {} multiplier {} > 0", j, g);
            } else {
                prop_assert!(g.abs() <= tol, "free {} gradient {} (tol {})", j, g, tol);
            }
        }
        Ok(())
    }

    fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    }

    const MAX_ITERATIONS: usize = 200;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// Full column rank: the minimiser is unique, so x itself must match Clarabel.
        #[test]
        fn matches_clarabel_and_kkt(seed in any::<u64>(), cols in 1usize..=16, extra in 0usize..=6) {
            let inst = Instance::random(seed, cols, extra, false);
            let mut lsq = BoxLsq::new(22, 16);
            let mut x = inst.x0.clone();
            let out = lsq.solve(&inst.problem(), &mut x, MAX_ITERATIONS);
            prop_assert!(out.converged, "not converged after {} iterations", out.iterations);
            check_kkt(&inst, &x, lsq.gradient())?;
            let reference = solve_with_clarabel(&inst.problem()).map_err(TestCaseError::fail)?;
            let diff = max_abs_diff(&x, &reference);
            prop_assert!(diff <= 1e-6, "differs from Clarabel by {}", diff);
        }

        /// Zero, repeated columns and wide matrices: the minimiser need not be unique, so
        /// the objective is compared and the KKT conditions certify optimality.
        #[test]
        fn degenerate_columns(seed in any::<u64>(), cols in 1usize..=16, extra in 0usize..=6) {
            let inst = Instance::random(seed, cols, extra, true);
            let mut lsq = BoxLsq::new(22, 16);
            let mut x = inst.x0.clone();
            let out = lsq.solve(&inst.problem(), &mut x, MAX_ITERATIONS);
            prop_assert!(out.converged, "not converged after {} iterations", out.iterations);
            check_kkt(&inst, &x, lsq.gradient())?;
            let reference = solve_with_clarabel(&inst.problem()).map_err(TestCaseError::fail)?;
            let (ours, theirs) = (inst.objective(&x).sqrt(), inst.objective(&reference).sqrt());
            prop_assert!(ours <= theirs + 1e-9 * (1.0 + norm(&inst.b)),
                "residual {} vs Clarabel {}", ours, theirs);
        }

        /// Warm start from the solution of a nearby problem gives the cold-start solution.
        #[test]
        fn warm_equals_cold(seed in any::<u64>(), cols in 1usize..=16, extra in 0usize..=6) {
            let first = Instance::random(seed, cols, extra, false);
            let mut second = Instance::random(seed, cols, extra, false);
            let mut rng = Rng::new(seed ^ 0xABCD);
            for b in second.b.iter_mut() {
                *b *= 1.0 + rng.uniform(-0.05, 0.05);
            }
            let mut warm = BoxLsq::new(22, 16);
            let mut x = first.x0.clone();
            prop_assert!(warm.solve(&first.problem(), &mut x, MAX_ITERATIONS).converged);
            let out_warm = warm.solve(&second.problem(), &mut x, MAX_ITERATIONS);
            let mut cold = BoxLsq::new(22, 16);
            let mut y = vec![0.0; cols];
            let out_cold = cold.solve(&second.problem(), &mut y, MAX_ITERATIONS);
            prop_assert!(out_warm.converged && out_cold.converged);
            let diff = max_abs_diff(&x, &y);
            prop_assert!(diff <= 1e-9, "warm and cold differ by {}", diff);
        }

        /// Stopped early, the point is feasible and no worse than the projected start.
        #[test]
        fn early_stop_is_feasible_and_no_worse(seed in any::<u64>(), cols in 1usize..=16, limit in 0usize..4) {
            let inst = Instance::random(seed, cols, 3, true);
            let start: Vec<f64> = (0..cols).map(|j| inst.x0[j].clamp(inst.lo[j], inst.hi[j])).collect();
            let mut lsq = BoxLsq::new(22, 16);
            let mut x = inst.x0.clone();
            let out = lsq.solve(&inst.problem(), &mut x, limit);
            prop_assert!(out.iterations <= limit);
            for j in 0..cols {
                prop_assert!(inst.lo[j] <= x[j] && x[j] <= inst.hi[j]);
            }
            let (f, f0) = (inst.objective(&x), inst.objective(&start));
            prop_assert!(f <= f0 * (1.0 + 1e-12) + 1e-12, "objective rose from {} to {}", f0, f);
        }
    }

    /// Iterations a cold and a warm solve need, over many random instances. Prints the
    /// maxima (`cargo test -p rauv-allocator iteration -- --nocapture`).
    #[test]
    fn iteration_count_is_bounded() {
        let (mut cold_max, mut near_max, mut near_sum) = (0, 0, 0);
        for seed in 0..300u64 {
            let cols = 1 + (seed % 16) as usize;
            let inst = Instance::random(seed, cols, (seed % 7) as usize, seed % 3 == 0);
            let mut lsq = BoxLsq::new(22, 16);
            let mut x = vec![0.0; cols];
            let out = lsq.solve(&inst.problem(), &mut x, MAX_ITERATIONS);
            assert!(out.converged);
            // A cold solve from 0 needs at least one subproblem per bound it ends on, and
            // far fewer than the 2^cols working sets.
            assert!(
                out.iterations <= 3 * cols + 2,
                "{} iterations for {} cols",
                out.iterations,
                cols
            );
            cold_max = cold_max.max(out.iterations);
            let again = lsq.solve(&inst.problem(), &mut x, MAX_ITERATIONS);
            assert!(again.converged);
            assert_eq!(
                again.iterations, 1,
                "re-solving from the solution takes one check"
            );
            // A nearby problem (b moved by up to 5 %) from the previous solution.
            let mut nearby = inst;
            let mut rng = Rng::new(seed ^ 0x5EED);
            for b in nearby.b.iter_mut() {
                *b *= 1.0 + rng.uniform(-0.05, 0.05);
            }
            let near = lsq.solve(&nearby.problem(), &mut x, MAX_ITERATIONS);
            assert!(near.converged);
            near_max = near_max.max(near.iterations);
            near_sum += near.iterations;
        }
        eprintln!(
            "max iterations over 300 instances: cold {cold_max}, warm on a nearby problem \
             {near_max} (mean {:.2}), warm on the same problem 1",
            near_sum as f64 / 300.0
        );
    }

    /// M = I: the solution is b clamped to the box (closed form).
    #[test]
    fn identity_gives_clamped_rhs() {
        let n = 5;
        let mut m = vec![0.0; n * n];
        for j in 0..n {
            m[j * n + j] = 1.0;
        }
        let b = [3.0, -3.0, 0.5, 1.0, -0.25];
        let lo = [-1.0, -1.0, -1.0, 1.0, -2.0];
        let hi = [1.0, 1.0, 1.0, 1.0, 2.0];
        let p = LsqProblem {
            rows: n,
            cols: n,
            m: &m,
            b: &b,
            lo: &lo,
            hi: &hi,
        };
        let mut lsq = BoxLsq::new(n, n);
        let mut x = [0.0; 5];
        assert!(lsq.solve(&p, &mut x, 20).converged);
        // Bounds are hit exactly; free values up to rounding of the reflections.
        let expected = [1.0, -1.0, 0.5, 1.0, -0.25];
        assert!(max_abs_diff(&x, &expected) <= 1e-15, "{x:?}");
        assert_eq!((x[0], x[1], x[3]), (1.0, -1.0, 1.0));
        let g = lsq.gradient();
        assert!(g[0] < 0.0 && g[1] > 0.0 && g[2].abs() < 1e-15);
    }

    /// Degenerate shapes: everything pinned, a zero matrix, a start outside the box.
    #[test]
    fn degenerate_shapes() {
        let mut lsq = BoxLsq::new(3, 3);
        let m = [0.0; 9];
        let b = [1.0, 2.0, 3.0];
        let pinned = LsqProblem {
            rows: 3,
            cols: 3,
            m: &m,
            b: &b,
            lo: &[1.0; 3],
            hi: &[1.0; 3],
        };
        let mut x = [5.0, -5.0, f64::MAX];
        let out = lsq.solve(&pinned, &mut x, 10);
        assert!(out.converged);
        assert_eq!(x, [1.0; 3]);
        // Zero matrix: every feasible point is optimal, the (projected) start is kept.
        let free = LsqProblem {
            rows: 3,
            cols: 3,
            m: &m,
            b: &b,
            lo: &[-1.0; 3],
            hi: &[1.0; 3],
        };
        let mut x = [0.5, 7.0, -7.0];
        assert!(lsq.solve(&free, &mut x, 10).converged);
        assert_eq!(x, [0.5, 1.0, -1.0]);
        // No rows at all.
        let empty = LsqProblem {
            rows: 0,
            cols: 2,
            m: &[],
            b: &[],
            lo: &[0.0; 2],
            hi: &[1.0; 2],
        };
        let mut x = [2.0, 0.5];
        assert!(lsq.solve(&empty, &mut x, 10).converged);
        assert_eq!(x, [1.0, 0.5]);
    }

    /// NaN in the data must not hang or panic (the caller is responsible for finiteness).
    #[test]
    fn nan_input_terminates() {
        let mut lsq = BoxLsq::new(2, 2);
        let m = [1.0, f64::NAN, 0.0, 1.0];
        let p = LsqProblem {
            rows: 2,
            cols: 2,
            m: &m,
            b: &[1.0, f64::NAN],
            lo: &[-1.0; 2],
            hi: &[1.0; 2],
        };
        let mut x = [0.0, f64::NAN];
        let out = lsq.solve(&p, &mut x, 10);
        assert!(out.iterations <= 10);
    }

    #[test]
    fn settings_validate() {
        assert!(LsqSettings::default().validate().is_ok());
        let bad = LsqSettings {
            rank_tolerance: f64::NAN,
            ..LsqSettings::default()
        };
        assert!(BoxLsq::with_settings(2, 2, bad).is_err());
        let bad = LsqSettings {
            multiplier_tolerance: 1.0,
            ..LsqSettings::default()
        };
        assert!(bad.validate().is_err());
    }
}
