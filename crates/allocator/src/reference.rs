//! Reference solution of an [`LsqProblem`] through the Clarabel interior-point solver.
//!
//! Independent of [`crate::lsq`] (another algorithm, another code base), for tests and
//! benchmarks. It allocates and is far slower than [`crate::lsq::BoxLsq`].

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use crate::lsq::LsqProblem;

/// Clarabel's tolerances for the reference, tightest first: far tighter than its defaults
/// (`1e-8`). On degenerate problems (zero or repeated columns) the tightest can stall
/// ("insufficient progress"), then the next is tried.
const TOLERANCES: [f64; 3] = [1e-12, 1e-10, 1e-9];
/// Clarabel's iteration limit for the reference.
const MAX_ITERATIONS: u32 = 500;

/// Solves `min ||M x - b||^2  s.t.  lo <= x <= hi` with Clarabel and returns `x`.
///
/// Formulated to stay well conditioned: variables `(x, y)` with `M x - y = b` as a zero
/// cone, objective `1/2 ||y||^2` (so `M^T M` is never formed), the finite bounds on `x` as
/// a nonnegative cone and pinned variables (`lo == hi`) as equalities. Tolerances are
/// `1e-12`, relaxed to at most `1e-9` when Clarabel stalls.
///
/// # Errors
/// A message with Clarabel's statuses when it does not report `Solved` at any of those
/// tolerances, or when it rejects the problem data.
///
/// # Panics
/// If a slice length does not match `rows`/`cols`.
pub fn solve_with_clarabel(p: &LsqProblem) -> Result<Vec<f64>, String> {
    let (rows, cols) = (p.rows, p.cols);
    assert_eq!(p.m.len(), rows * cols, "m must have rows * cols entries");
    assert_eq!(p.b.len(), rows, "b must have rows entries");
    assert_eq!(p.lo.len(), cols, "lo must have cols entries");
    assert_eq!(p.hi.len(), cols, "hi must have cols entries");
    let n = cols + rows; // z = (x, y)

    // P = blockdiag(0, I): only y is penalised.
    let p_mat = CscMatrix::new_from_triplets(
        n,
        n,
        (cols..n).collect(),
        (cols..n).collect(),
        vec![1.0; rows],
    );
    let q = vec![0.0; n];

    // Constraint rows: A z + s = rhs, s in the cone.
    let (mut ri, mut ci, mut vals, mut rhs) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    // Zero cone: M x - y = b.
    for i in 0..rows {
        for j in 0..cols {
            let mij = p.m[j * rows + i];
            if mij != 0.0 {
                ri.push(i);
                ci.push(j);
                vals.push(mij);
            }
        }
        ri.push(i);
        ci.push(cols + i);
        vals.push(-1.0);
        rhs.push(p.b[i]);
    }
    // Zero cone: pinned variables.
    for j in (0..cols).filter(|&j| p.lo[j] == p.hi[j]) {
        ri.push(rhs.len());
        ci.push(j);
        vals.push(1.0);
        rhs.push(p.lo[j]);
    }
    let n_zero = rhs.len();
    // Nonnegative cone: x <= hi and -x <= -lo where finite.
    for j in (0..cols).filter(|&j| p.lo[j] != p.hi[j]) {
        if p.hi[j].is_finite() {
            ri.push(rhs.len());
            ci.push(j);
            vals.push(1.0);
            rhs.push(p.hi[j]);
        }
        if p.lo[j].is_finite() {
            ri.push(rhs.len());
            ci.push(j);
            vals.push(-1.0);
            rhs.push(-p.lo[j]);
        }
    }
    let n_nonneg = rhs.len() - n_zero;
    let a_mat = CscMatrix::new_from_triplets(rhs.len(), n, ri, ci, vals);
    let mut cones = vec![SupportedConeT::ZeroConeT(n_zero)];
    if n_nonneg > 0 {
        cones.push(SupportedConeT::NonnegativeConeT(n_nonneg));
    }

    let x = solve_conic(
        &p_mat,
        &q,
        &a_mat,
        &rhs,
        &cones,
        &TOLERANCES,
        MAX_ITERATIONS,
    )?;
    Ok(x[..cols].to_vec())
}

/// Solves the conic program `min 1/2 x^T P x + q^T x  s.t.  A x + s = b, s in cones` with
/// Clarabel, at each tolerance of `tolerances` in turn until one solves (a tight tolerance
/// can stall on a nearly degenerate problem). The error lists each attempt's status.
pub fn solve_conic(
    p: &CscMatrix<f64>,
    q: &[f64],
    a: &CscMatrix<f64>,
    b: &[f64],
    cones: &[SupportedConeT<f64>],
    tolerances: &[f64],
    max_iterations: u32,
) -> Result<Vec<f64>, String> {
    let mut statuses = Vec::new();
    for &tolerance in tolerances {
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(max_iterations)
            .tol_gap_abs(tolerance)
            .tol_gap_rel(tolerance)
            .tol_feas(tolerance)
            .tol_ktratio(tolerance)
            .build()
            .map_err(|e| format!("clarabel settings: {e}"))?;
        let mut solver = DefaultSolver::new(p, q, a, b, cones, settings)
            .map_err(|e| format!("clarabel setup: {e}"))?;
        solver.solve();
        match solver.solution.status {
            SolverStatus::Solved => return Ok(solver.solution.x),
            status => statuses.push(format!("{status:?} at tolerance {tolerance:e}")),
        }
    }
    Err(format!("clarabel did not solve: {}", statuses.join(", ")))
}
