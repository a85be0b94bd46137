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
//! The subproblems are solved from one QR factorisation per call (the last call's, when
//! `M` and the start working set are unchanged), never through the normal equations: with
//! a residual weight of `1e5` the normal matrix would have a condition number near `1e10`
//! or more, QR works with the square root of it.
//! - At the start, Householder QR of all columns of `M`, permuted so that the free ones
//!   come first: `M P = Q R`, with `Q^T b` formed alongside. `Q` itself is never stored:
//!   every quantity the method needs is in `R`, `Q^T b` and `u = Q^T (b - M x) =
//!   Q^T b - R P^T x`. Zero trailing rows of a column are skipped (the corrector's `M`
//!   has a diagonal lower block).
//! - The leading (basic) columns are free and `R11`, their triangle, is non-singular; the
//!   subproblem step solves `R11 step = u[..n_basic]` by back-substitution.
//! - The multipliers are `M^T (M x - b) = -P R^T u`, one short dot product each.
//! - Adding or releasing a bound moves one column between the basic block and the held
//!   columns behind it: adjacent column swaps, each followed by a Givens rotation of two
//!   rows of `R`, `Q^T b` and `u` that restores the triangle. That is `O(cols)` work per
//!   swap instead of a refactorisation.
//!
//! Rank-deficient free columns (e.g. a thruster with no thrust penalty whose column is a
//! combination of others) are handled by a greedy rank decision: a free column whose part
//! orthogonal to the basic columns is negligible (see [`LsqSettings::rank_tolerance`])
//! stays behind them, held at its current value in that subproblem; it joins the basic
//! block when a blocking bound removes a column it depended on. That still gives a
//! minimiser of each subproblem, so optimality and finiteness are unaffected.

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
    /// A free column counts as linearly dependent on the basic (independent) free columns
    /// when its component orthogonal to them is at most this fraction of its norm
    /// (dimensionless, in `[0, 1)`). Default `1e-10`.
    pub rank_tolerance: f64,
    /// A bound is released only when its multiplier has the wrong sign by more than this
    /// fraction of `||column|| * (||M x|| + ||b||)`, the scale of its rounding error
    /// (dimensionless, in `[0, 1)`). Default `1e-13`: the rounding error measured on the
    /// test instances stays below `2e-15` of that scale, and a looser tolerance accepts
    /// points measurably worse than the optimum when heavy rows (weight `1e5`) dwarf the
    /// light ones.
    pub multiplier_tolerance: f64,
}

impl Default for LsqSettings {
    fn default() -> Self {
        Self {
            rank_tolerance: 1e-10,
            multiplier_tolerance: 1e-13,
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
pub(crate) const FREE: i8 = 0;
pub(crate) const AT_LO: i8 = -1;
pub(crate) const AT_HI: i8 = 1;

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
    /// Variable in each column position of `r`: the `n_basic` basic variables first, then
    /// the held ones (at a bound, or free but dependent on the basic columns).
    perm: Vec<usize>,
    n_basic: usize,
    /// `R` of `M P = Q R`, column-major with leading dimension `rows`: upper trapezoidal,
    /// only the first `min(rows, cols)` rows are used.
    r: Vec<f64>,
    /// `Q^T b`.
    qtb: Vec<f64>,
    /// `Q^T (b - M x) = Q^T b - R P^T x`, first `min(rows, cols)` entries.
    u: Vec<f64>,
    /// Norm of each column of `M`, per variable.
    colnorm: Vec<f64>,
    /// During [`BoxLsq::factor`], per column position: one past its last non-zero row.
    extent: Vec<usize>,
    /// Subproblem step, per basic position.
    step: Vec<f64>,
    /// Reciprocal of each basic diagonal entry of `R` (scratch of the step).
    diag_inv: Vec<f64>,
    /// `M^T (M x - b)` at the last solution; `grad_len` entries valid.
    grad: Vec<f64>,
    grad_len: usize,
    /// The last factorisation, reused when the next one has the same input.
    last: Factorisation,
}

/// What [`BoxLsq::factor`] made from its input, `M` (bit for bit) and the column order
/// `perm` with `n_free` free columns: `R` before any active-set update, the column order
/// and basic count after the rank decisions, the column norms, and the Householder
/// reflectors that make `Q^T b` from any `b`. The same input gives the same output, so a
/// solve with an unchanged `M` and start working set (a re-solve at the same angles: the
/// travel's price cap, the dead zone's candidates, held angles) skips the QR.
#[derive(Clone, Debug)]
struct Factorisation {
    /// `(rows, cols)` of the input; `(0, 0)` when there is none.
    shape: (usize, usize),
    m: Vec<f64>,
    perm_in: Vec<usize>,
    n_free: usize,
    r: Vec<f64>,
    perm: Vec<usize>,
    n_basic: usize,
    colnorm: Vec<f64>,
    /// Reflector of column position `k`, `I - tau v v^T` on rows `k..end` (`v` stored at
    /// rows `k..end` of column `k`), or `None` for a zero column.
    reflectors: Vec<Option<(f64, usize)>>,
    v: Vec<f64>,
}

impl Factorisation {
    fn new(max_rows: usize, max_cols: usize) -> Self {
        Self {
            shape: (0, 0),
            m: vec![0.0; max_rows * max_cols],
            perm_in: vec![0; max_cols],
            n_free: 0,
            r: vec![0.0; max_rows * max_cols],
            perm: vec![0; max_cols],
            n_basic: 0,
            colnorm: vec![0.0; max_cols],
            reflectors: vec![None; max_cols],
            v: vec![0.0; max_rows * max_cols],
        }
    }

    /// Whether `m`, `perm` and `n_free` are, bit for bit, the input of this factorisation.
    fn made_from(&self, p: &LsqProblem, perm: &[usize], n_free: usize) -> bool {
        let size = p.rows * p.cols;
        self.shape == (p.rows, p.cols)
            && self.n_free == n_free
            && self.perm_in[..p.cols] == *perm
            && self.m[..size]
                .iter()
                .zip(p.m)
                .all(|(a, b)| a.to_bits() == b.to_bits())
    }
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
            perm: vec![0; max_cols],
            n_basic: 0,
            r: vec![0.0; max_rows * max_cols],
            qtb: vec![0.0; max_rows],
            u: vec![0.0; max_rows],
            colnorm: vec![0.0; max_cols],
            extent: vec![0; max_cols],
            step: vec![0.0; max_cols],
            diag_inv: vec![0.0; max_cols],
            grad: vec![0.0; max_cols],
            grad_len: 0,
            last: Factorisation::new(max_rows, max_cols),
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

        project_start(&mut self.state[..cols], x, p.lo, p.hi);
        self.state_cols = cols;

        let bnorm = norm(p.b);
        // Free variables first, then the held ones.
        let mut n_free = 0;
        for i in 0..cols {
            if self.state[i] == FREE {
                self.perm[n_free] = i;
                n_free += 1;
            }
        }
        let mut next = n_free;
        for i in 0..cols {
            if self.state[i] != FREE {
                self.perm[next] = i;
                next += 1;
            }
        }
        self.factor(p, n_free);
        self.update_u(rows, cols, x);

        let mut iterations = 0;
        let mut converged = false;
        while iterations < max_iterations {
            iterations += 1;
            self.subproblem_step(rows);

            let basic = (0..self.n_basic).map(|q| (q, self.perm[q], self.step[q]));
            let (alpha, blocking) = longest_step(basic, x, p.lo, p.hi);
            for q in 0..self.n_basic {
                let i = self.perm[q];
                x[i] = clamp(x[i] + alpha * self.step[q], p.lo[i], p.hi[i]);
            }

            if let Some((q, side)) = blocking {
                let i = self.perm[q];
                x[i] = if side == AT_LO { p.lo[i] } else { p.hi[i] };
                self.state[i] = side;
                self.update_u(rows, cols, x);
                self.move_to_held(rows, cols, q);
                // Free columns that depended on the blocked one may now be independent.
                for q in self.n_basic..cols {
                    if self.state[self.perm[q]] == FREE && self.independent(rows, cols, q) {
                        self.move_to_basic(rows, cols, q);
                    }
                }
                continue;
            }

            // At the subproblem minimiser: check the multipliers of the held bounds.
            self.update_u(rows, cols, x);
            let kr = rows.min(cols);
            let mxnorm = self.qtb[..kr]
                .iter()
                .zip(&self.u[..kr])
                .map(|(c, u)| (c - u) * (c - u))
                .sum::<f64>()
                .sqrt();
            let mut worst = None;
            let mut worst_violation = 0.0;
            for q in self.n_basic..cols {
                let i = self.perm[q];
                let side = self.state[i];
                if side == FREE || p.lo[i] == p.hi[i] {
                    continue;
                }
                // violation > 0 is a multiplier of the wrong sign.
                let g = self.gradient_at(rows, cols, q);
                let violation = if side == AT_LO { -g } else { g };
                let tolerance =
                    self.settings.multiplier_tolerance * self.colnorm[i] * (mxnorm + bnorm);
                if violation > tolerance && violation > worst_violation {
                    worst_violation = violation;
                    worst = Some(q);
                }
            }
            match worst {
                None => {
                    converged = true;
                    break;
                }
                Some(q) => {
                    // A released column that depends on the basic ones stays held (free,
                    // at its current value) until a blocking frees its span.
                    self.state[self.perm[q]] = FREE;
                    if self.independent(rows, cols, q) {
                        self.move_to_basic(rows, cols, q);
                    }
                }
            }
        }

        for q in 0..cols {
            self.grad[self.perm[q]] = self.gradient_at(rows, cols, q);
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

    /// Column `q` of `R`, its first `min(q + 1, rows, cols)` entries (the rest are zero).
    fn r_col(&self, rows: usize, cols: usize, q: usize) -> &[f64] {
        &self.r[q * rows..q * rows + (q + 1).min(rows.min(cols))]
    }

    /// Householder QR of the columns of `M` in the order `perm`, with `Q^T b`. The first
    /// `n_free` columns are free; each of them whose part orthogonal to the basic columns
    /// before it is negligible is moved behind the free ones (it is held), so the basic
    /// columns come first with a non-singular triangle. The QR of the last call is reused
    /// when its input was the same (see [`Factorisation`]).
    fn factor(&mut self, p: &LsqProblem, n_free: usize) {
        let (rows, cols) = (p.rows, p.cols);
        let size = rows * cols;
        if self.last.made_from(p, &self.perm[..cols], n_free) {
            self.r[..size].copy_from_slice(&self.last.r[..size]);
            self.perm[..cols].copy_from_slice(&self.last.perm[..cols]);
            self.colnorm[..cols].copy_from_slice(&self.last.colnorm[..cols]);
            self.n_basic = self.last.n_basic;
        } else {
            let last = &mut self.last;
            last.shape = (rows, cols);
            last.m[..size].copy_from_slice(p.m);
            last.perm_in[..cols].copy_from_slice(&self.perm[..cols]);
            last.n_free = n_free;
            self.factor_columns(p, n_free);
            let last = &mut self.last;
            last.r[..size].copy_from_slice(&self.r[..size]);
            last.perm[..cols].copy_from_slice(&self.perm[..cols]);
            last.colnorm[..cols].copy_from_slice(&self.colnorm[..cols]);
            last.n_basic = self.n_basic;
        }
        // `Q^T b`: the reflectors in their order, as if applied alongside the columns.
        self.qtb[..rows].copy_from_slice(p.b);
        for (k, reflector) in self.last.reflectors[..rows.min(cols)].iter().enumerate() {
            if let Some((tau, end)) = *reflector {
                let v = &self.last.v[k * rows + k..k * rows + end];
                reflect(v, tau, &mut self.qtb[k..end]);
            }
        }
    }

    /// The QR of [`BoxLsq::factor`], without `Q^T b`: `R`, the column order and the
    /// reflectors (into `last`).
    fn factor_columns(&mut self, p: &LsqProblem, n_free: usize) {
        let (rows, cols) = (p.rows, p.cols);
        for q in 0..cols {
            let var = self.perm[q];
            let col = &p.m[var * rows..(var + 1) * rows];
            self.r[q * rows..(q + 1) * rows].copy_from_slice(col);
            self.extent[q] = col
                .iter()
                .rposition(|&v| v != 0.0)
                .map_or(0, |last| last + 1);
            self.colnorm[var] = norm(&col[..self.extent[q]]);
        }
        let mut undecided_end = n_free;
        self.n_basic = 0;
        let mut k = 0;
        while k < rows.min(cols) {
            let end = self.extent[k].max(k);
            let s = norm(&self.r[k * rows + k..k * rows + end]);
            if k < undecided_end {
                if s > self.settings.rank_tolerance * self.colnorm[self.perm[k]] {
                    self.n_basic = k + 1;
                } else {
                    undecided_end -= 1;
                    self.swap_columns(rows, rows, k, undecided_end);
                    self.extent.swap(k, undecided_end);
                    continue;
                }
            }
            self.householder(rows, cols, k, end, s);
            k += 1;
        }
    }

    /// Reflects column `k` (rows `k..end`, norm `s`; zero below `end`) onto `R[k, k]`
    /// and applies the same reflection to the columns after it; the reflector is kept in
    /// `last` for `Q^T b`. The reflection touches rows `k..end` only, so a column's extent
    /// grows to at most `end`.
    fn householder(&mut self, rows: usize, cols: usize, k: usize, end: usize, s: f64) {
        if s == 0.0 {
            self.last.reflectors[k] = None;
            return;
        }
        let (head, tail) = self.r.split_at_mut((k + 1) * rows);
        let v = &mut head[k * rows + k..k * rows + end];
        let alpha = if v[0] > 0.0 { -s } else { s };
        // v = x - alpha e_1 and v^T v = 2 s (s + |x_1|) = -2 alpha v_1.
        v[0] -= alpha;
        let tau = -1.0 / (alpha * v[0]);
        for (col, extent) in tail[..(cols - k - 1) * rows]
            .chunks_exact_mut(rows)
            .zip(&mut self.extent[k + 1..cols])
        {
            reflect(v, tau, &mut col[k..end]);
            *extent = (*extent).max(end);
        }
        self.last.reflectors[k] = Some((tau, end));
        self.last.v[k * rows + k..k * rows + end].copy_from_slice(v);
        v[0] = alpha;
        v[1..].fill(0.0);
    }

    /// Moves basic column `q` to the last basic position and out of the basic set,
    /// keeping `R` triangular: adjacent swaps, each followed by one Givens rotation.
    fn move_to_held(&mut self, rows: usize, cols: usize, q: usize) {
        let kr = rows.min(cols);
        for i in q..self.n_basic - 1 {
            self.swap_columns(rows, kr, i, i + 1);
            self.rotate(rows, cols, i);
        }
        self.n_basic -= 1;
    }

    /// Moves held column `q` to the first held position and into the basic set, keeping
    /// `R` triangular. The caller has checked that it is independent of the basic columns.
    fn move_to_basic(&mut self, rows: usize, cols: usize, q: usize) {
        let kr = rows.min(cols);
        for i in (self.n_basic..q).rev() {
            self.swap_columns(rows, kr, i, i + 1);
            if i + 1 < kr {
                self.rotate(rows, cols, i);
            }
        }
        self.n_basic += 1;
    }

    /// Whether held column `q` has a non-negligible part orthogonal to the basic columns.
    fn independent(&self, rows: usize, cols: usize, q: usize) -> bool {
        let col = self.r_col(rows, cols, q);
        let s = norm(col.get(self.n_basic..).unwrap_or(&[]));
        s > self.settings.rank_tolerance * self.colnorm[self.perm[q]]
    }

    /// Swaps column positions `a` and `b` (their first `len` rows) of `R` and of `perm`.
    fn swap_columns(&mut self, rows: usize, len: usize, a: usize, b: usize) {
        for i in 0..len {
            self.r.swap(a * rows + i, b * rows + i);
        }
        self.perm.swap(a, b);
    }

    /// Givens rotation of rows `i` and `i + 1` of `R` (columns `i..cols`), `Q^T b` and `u`
    /// that zeroes `R[i + 1, i]`.
    fn rotate(&mut self, rows: usize, cols: usize, i: usize) {
        let (a, b) = (self.r[i * rows + i], self.r[i * rows + i + 1]);
        // Entries are well inside the f64 range (module docs), so no scaled hypot.
        let h = (a * a + b * b).sqrt();
        if h == 0.0 {
            return;
        }
        let inv = 1.0 / h;
        let (c, s) = (a * inv, b * inv);
        self.r[i * rows + i] = h;
        self.r[i * rows + i + 1] = 0.0;
        for q in i + 1..cols {
            let (y0, y1) = (self.r[q * rows + i], self.r[q * rows + i + 1]);
            self.r[q * rows + i] = c * y0 + s * y1;
            self.r[q * rows + i + 1] = c * y1 - s * y0;
        }
        for y in [&mut self.qtb, &mut self.u] {
            let (y0, y1) = (y[i], y[i + 1]);
            y[i] = c * y0 + s * y1;
            y[i + 1] = c * y1 - s * y0;
        }
    }

    /// `u = Q^T b - R P^T x` (the residual `b - M x` in the rotated frame).
    fn update_u(&mut self, rows: usize, cols: usize, x: &[f64]) {
        let kr = rows.min(cols);
        self.u[..kr].copy_from_slice(&self.qtb[..kr]);
        for q in 0..cols {
            let xq = x[self.perm[q]];
            if xq != 0.0 {
                let col = &self.r[q * rows..q * rows + (q + 1).min(kr)];
                for (u, r) in self.u.iter_mut().zip(col) {
                    *u -= r * xq;
                }
            }
        }
    }

    /// `M^T (M x - b)` of the variable in position `q`: `-(R^T u)[q]`.
    fn gradient_at(&self, rows: usize, cols: usize, q: usize) -> f64 {
        -dot(self.r_col(rows, cols, q), &self.u)
    }

    /// Step of the free subproblem: `R11 step = u[..n_basic]` (back-substitution by
    /// columns, so `R` is read contiguously). The reciprocals of the diagonal are taken
    /// first, so that the divisions do not sit on the substitution's chain of dependencies.
    fn subproblem_step(&mut self, rows: usize) {
        let nb = self.n_basic;
        for j in 0..nb {
            self.diag_inv[j] = 1.0 / self.r[j * rows + j];
        }
        self.step[..nb].copy_from_slice(&self.u[..nb]);
        for j in (0..nb).rev() {
            let col = &self.r[j * rows..j * rows + j + 1];
            let sj = self.step[j] * self.diag_inv[j];
            self.step[j] = sj;
            for (s, r) in self.step[..j].iter_mut().zip(col) {
                *s -= r * sj;
            }
        }
    }
}

/// Applies the reflector `I - tau v v^T` to `y` (same length as `v`). Reflectors of
/// [`SHORT_REFLECTOR`] rows take the same arithmetic with the length known at compile
/// time, which the compiler unrolls: those are the corrector's (each step of its QR
/// reaches the six wrench rows and the one thrust-weight row below them).
fn reflect(v: &[f64], tau: f64, y: &mut [f64]) {
    match (
        <&[f64; SHORT_REFLECTOR]>::try_from(v),
        <&mut [f64; SHORT_REFLECTOR]>::try_from(&mut *y),
    ) {
        (Ok(v), Ok(y)) => reflect_any(v, tau, y),
        _ => reflect_any(v, tau, y),
    }
}

/// Rows of the reflectors [`reflect`] unrolls.
const SHORT_REFLECTOR: usize = 7;

#[inline(always)]
fn reflect_any(v: &[f64], tau: f64, y: &mut [f64]) {
    let s = tau * dot(v, y);
    for (yi, vi) in y.iter_mut().zip(v) {
        *yi -= s * vi;
    }
}

/// `a . b` over the shorter length, with four partial sums so that the additions do not
/// wait on each other (the vectors here are 6..22 long; this is the solver's inner loop).
#[inline(always)]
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

pub(crate) fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// Projects the start `x` onto the box and keeps only the consistent part of the warm
/// working set `state` (a member whose value is not at its bound is dropped; a pinned
/// variable, `lo == hi`, is held at its lower bound).
pub(crate) fn project_start(state: &mut [i8], x: &mut [f64], lo: &[f64], hi: &[f64]) {
    for (i, xi) in x.iter_mut().enumerate() {
        let (lo, hi) = (lo[i], hi[i]);
        *xi = clamp(*xi, lo, hi);
        state[i] = if lo == hi {
            *xi = lo;
            AT_LO
        } else {
            match state[i] {
                AT_LO if *xi == lo => AT_LO,
                AT_HI if *xi == hi => AT_HI,
                _ => FREE,
            }
        };
    }
}

/// Longest step `alpha <= 1` along `steps` (items `(position, variable, step)`) from `x`
/// that stays in the box, and the first blocking `(position, bound side)` if any.
pub(crate) fn longest_step(
    steps: impl Iterator<Item = (usize, usize, f64)>,
    x: &[f64],
    lo: &[f64],
    hi: &[f64],
) -> (f64, Option<(usize, i8)>) {
    let mut alpha = 1.0;
    let mut blocking = None;
    for (q, i, s) in steps {
        let target = x[i] + s;
        if s < 0.0 && target < lo[i] {
            let t = (lo[i] - x[i]) / s;
            if t < alpha {
                alpha = t;
                blocking = Some((q, AT_LO));
            }
        } else if s > 0.0 && target > hi[i] {
            let t = (hi[i] - x[i]) / s;
            if t < alpha {
                alpha = t;
                blocking = Some((q, AT_HI));
            }
        }
    }
    (alpha, blocking)
}

/// `x` clamped to `[lo, hi]`; NaN stays NaN.
/// Moves the free variables of `x` (by `state`) along `step` (one entry per variable) as
/// far as the box allows, at most the whole step; the first variable to reach a bound is
/// set on it and held. Returns that variable, if any.
pub(crate) fn step_free_variables(
    state: &mut [i8],
    step: &[f64],
    x: &mut [f64],
    lo: &[f64],
    hi: &[f64],
) -> Option<usize> {
    let free = (0..x.len())
        .filter(|&i| state[i] == FREE)
        .map(|i| (i, i, step[i]));
    let (alpha, blocking) = longest_step(free, x, lo, hi);
    for i in (0..x.len()).filter(|&i| state[i] == FREE) {
        x[i] = clamp(x[i] + alpha * step[i], lo[i], hi[i]);
    }
    let (i, side) = blocking?;
    x[i] = if side == AT_LO { lo[i] } else { hi[i] };
    state[i] = side;
    Some(i)
}

pub(crate) fn clamp(x: f64, lo: f64, hi: f64) -> f64 {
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
            // Where the two differ, Clarabel's point must be the worse one: on a badly
            // scaled instance its tolerance, not ours, sets the gap (seen: 4.6e-6 apart
            // with objectives 2.162437485268e11 here against ...2889e11 there). A gross
            // gap fails either way.
            let diff = max_abs_diff(&x, &reference);
            prop_assert!(
                diff <= 1e-6 || diff <= 1e-3 && inst.objective(&x) <= inst.objective(&reference),
                "differs from Clarabel by {} with objective {} against {}",
                diff,
                inst.objective(&x),
                inst.objective(&reference)
            );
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
            // The KKT check above already certifies our point. Clarabel itself fails on about
            // one degenerate instance in 3000 (AlmostSolved, InsufficientProgress); there is
            // then nothing to compare against.
            let Ok(reference) = solve_with_clarabel(&inst.problem()) else {
                return Ok(());
            };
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
        /// Re-solving with the same `M` (new right-hand sides, the warm working set
        /// carried) gives, bit for bit, what a solver that factors every time gives, and the
        /// last QR is reused when the start working set repeats.
        #[test]
        fn reused_factorisation_changes_no_bit(
            seed in any::<u64>(),
            cols in 1usize..=16,
            extra in 0usize..=6,
            degenerate in any::<bool>(),
        ) {
            let bits = |v: &[f64]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
            let mut inst = Instance::random(seed, cols, extra, degenerate);
            let mut rng = Rng::new(seed ^ 0x5EED);
            let mut reusing = BoxLsq::new(22, 16);
            let mut factoring = BoxLsq::new(22, 16);
            let (mut x, mut y) = (inst.x0.clone(), inst.x0.clone());
            for _ in 0..6 {
                for b in inst.b.iter_mut() {
                    *b *= 1.0 + rng.uniform(-0.2, 0.2);
                }
                factoring.last.shape = (0, 0);
                let p = inst.problem();
                let out = (reusing.solve(&p, &mut x, MAX_ITERATIONS), factoring.solve(&p, &mut y, MAX_ITERATIONS));
                prop_assert_eq!(out.0, out.1);
                prop_assert_eq!(bits(&x), bits(&y));
                prop_assert_eq!(bits(reusing.gradient()), bits(factoring.gradient()));
            }
            // A cold start at unchanged bounds starts from the same working set: the QR of
            // the last cold solve is the one needed.
            reusing.forget_active_set();
            let mut x = inst.x0.clone();
            reusing.solve(&inst.problem(), &mut x, MAX_ITERATIONS);
            reusing.forget_active_set();
            let pinned = |i: &usize| inst.lo[*i] == inst.hi[*i];
            let perm: Vec<usize> = (0..cols).filter(|i| !pinned(i)).chain((0..cols).filter(pinned)).collect();
            let n_free = perm.iter().filter(|i| !pinned(i)).count();
            prop_assert!(reusing.last.made_from(&inst.problem(), &perm, n_free));
            factoring.forget_active_set();
            factoring.last.shape = (0, 0);
            let (mut x, mut y) = (inst.x0.clone(), inst.x0.clone());
            let p = inst.problem();
            let out = (reusing.solve(&p, &mut x, MAX_ITERATIONS), factoring.solve(&p, &mut y, MAX_ITERATIONS));
            prop_assert_eq!(out.0, out.1);
            prop_assert_eq!(bits(&x), bits(&y));
        }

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
