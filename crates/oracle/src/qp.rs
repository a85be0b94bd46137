//! One iteration's convex subproblem: the mission QP linearised around a trajectory,
//! over all samples at once, solved by Clarabel.
//!
//! Around angles `a^i_k` and thrusts `F^i_k`, `A(a) F ~ A(a^i) F + J_k (a - a^i)` with
//! `J_k = [dA/da_j F^i_k]_j` (exact at the linearisation point). Per sample `k` the
//! variables are `(F_k, a_k, y_k)`, `y = W_B s` the weighted slack, and the QP is
//!
//! ```text
//! min  sum_k  W_F^2 ||F_k||^2 + ||y_k||^2
//! s.t. A(a^i_k) F_k + J_k a_k - W_B^-1 y_k = w_k + J_k a^i_k      (zero cone)
//!      F_min <= F_k <= F_max
//!      max(a_min, a^i_k - r) <= a_k <= min(a_max, a^i_k + r)    (joint box, trust region r)
//!      |a_{k+1} - a_k| <= rate_max dt                            (joint rate)
//! ```
//!
//! plus the second-order term of the Lagrangian in the angles (sequential quadratic
//! programming): with the multipliers `lambda_k = 2 W_B^2 (A F^i_k - w_k)` of the
//! thrusts solved exactly at `a^i`, `1/2 da^T H_aa da + da^T H_aF dF` where
//! `H_aF[j, i] = lambda^T dA_i/da_j` and `H_aa[j, j] = lambda^T sum_i d2A_i/da_j^2 F^i_i`
//! (thrusters `i` on joint `j`; each joint moves only its own columns, so `H_aa` is
//! diagonal). It is convexified as the allocator's predictor is: the Schur complement
//! `S_jj = H_aa[j, j] - ||H_aF[j, :]||^2 / (2 W_F^2)` is raised to at least
//! `min_curvature`, which keeps Clarabel's problem convex.
//!
//! The variables are the steps from the current point (where the model equals the exact
//! objective), so Clarabel's relative accuracy applies to the predicted decrease, not to
//! the objective: where demand is unattainable the objective can be 1e12 N^2 s while a
//! step saves a few N^2 s. Sample-major variables make the KKT matrix banded.

use clarabel::algebra::CscMatrix;
use clarabel::solver::SupportedConeT;
use rauv_allocator::reference::solve_conic;
use rauv_geometry::Robot;

use crate::stage::{column_buffer, WRENCH};

/// Clarabel's tolerances, tightest first (a tight one can stall on a nearly degenerate
/// problem; then the next is tried).
const TOLERANCES: [f64; 3] = [1e-9, 1e-8, 1e-7];
/// Clarabel's iteration limit.
const MAX_ITERATIONS: u32 = 200;

/// What the subproblem needs besides the trajectory.
pub(crate) struct Bounds<'a> {
    pub robot: &'a Robot,
    /// `W_F`.
    pub thrust_weight: f64,
    /// `W_B`, every one positive.
    pub wrench_weights: [f64; WRENCH],
    /// Most a joint moves in one sample (rad), per joint.
    pub rate_step: &'a [f64],
    /// Smallest curvature (N^2/rad^2) of the model in each angle (see the module).
    pub min_curvature: f64,
}

/// The subproblem's solution.
pub(crate) struct Step {
    /// New angles, `samples x joints` (rad), as Clarabel returned them (within its
    /// tolerance of the constraints).
    pub alpha: Vec<f64>,
    /// The decrease of the objective the model predicts (same units as
    /// [`crate::stage::Priced::total`]).
    pub decrease: f64,
}

/// Solves the QP linearised around `alpha`, `forces` with trust-region radius `radius`
/// (rad). The error is Clarabel's.
pub(crate) fn solve(
    b: &Bounds,
    demands: &[[f64; WRENCH]],
    alpha: &[f64],
    forces: &[f64],
    radius: f64,
) -> Result<Step, String> {
    let robot = b.robot;
    let (n, nj, samples) = (robot.thruster_count(), robot.joint_count(), demands.len());
    let block = n + nj + WRENCH;
    let vars = samples * block;
    let wf2 = b.thrust_weight.powi(2);

    let mut columns = column_buffer(n);
    let mut p = (Vec::new(), Vec::new(), Vec::new());
    let mut q = vec![0.0; vars];
    let mut a = (Vec::new(), Vec::new(), Vec::new());
    let mut rhs = Vec::new();
    // Per sample: J_k (column-major 6 x joints), H_aa (diagonal), H_aF (one per thruster:
    // its row is its joint's).
    let mut jac = vec![0.0; WRENCH * nj];
    let mut h_aa = vec![0.0; nj];
    let mut schur = vec![0.0; nj];
    let mut h_af = vec![0.0; n];
    for (k, w) in demands.iter().enumerate() {
        let angles = &alpha[k * nj..(k + 1) * nj];
        robot.columns_into(angles, &mut columns);
        let f = &forces[k * n..(k + 1) * n];
        // The weighted slack y = W_B (A F - w) and the multipliers 2 W_B y.
        let mut y = [0.0; WRENCH];
        for (r, y) in y.iter_mut().enumerate() {
            let made: f64 = columns.iter().zip(f).map(|(c, fi)| c.column[r] * fi).sum();
            *y = b.wrench_weights[r] * (made - w[r]);
        }
        let lambda: [f64; WRENCH] = std::array::from_fn(|r| 2.0 * b.wrench_weights[r] * y[r]);
        let dot = |v: &nalgebra::Vector6<f64>| v.iter().zip(&lambda).map(|(x, l)| x * l).sum();
        jac.fill(0.0);
        h_aa.fill(0.0);
        schur.fill(0.0);
        for (i, (c, m)) in columns.iter().zip(robot.mounts()).enumerate() {
            h_af[i] = 0.0;
            if let Some(j) = m.joint() {
                for r in 0..WRENCH {
                    jac[j * WRENCH + r] += c.first[r] * f[i];
                }
                h_af[i] = dot(&c.first);
                h_aa[j] += dot(&c.second) * f[i];
                schur[j] += h_af[i].powi(2) / (2.0 * wf2);
            }
        }
        for j in 0..nj {
            h_aa[j] = h_aa[j].max(b.min_curvature + schur[j]);
        }

        // Objective in the steps d = x - x^i: 1/2 d^T P d + q^T d with the gradient
        // q = (2 W_F^2 F^i, 0, 2 y^i) and P = (2 W_F^2 I, H_aa, 2 I) coupled by H_aF
        // (upper triangular: F before the angles in each block).
        let base = k * block;
        for v in 0..n {
            push(&mut p, base + v, base + v, 2.0 * wf2);
            q[base + v] = 2.0 * wf2 * f[v];
        }
        for (j, h) in h_aa.iter().enumerate() {
            push(&mut p, base + n + j, base + n + j, *h);
        }
        for (i, m) in robot.mounts().iter().enumerate() {
            if let Some(j) = m.joint() {
                push(&mut p, base + i, base + n + j, h_af[i]);
            }
        }
        for (r, y) in y.iter().enumerate() {
            let v = base + n + nj + r;
            push(&mut p, v, v, 2.0);
            q[v] = 2.0 * y;
        }

        // Zero cone: the linearised wrench equality, which the current point meets.
        for r in 0..WRENCH {
            let row = rhs.len();
            for (i, c) in columns.iter().enumerate() {
                push(&mut a, row, base + i, c.column[r]);
            }
            for j in 0..nj {
                push(&mut a, row, base + n + j, jac[j * WRENCH + r]);
            }
            push(&mut a, row, base + n + nj + r, -1.0 / b.wrench_weights[r]);
            rhs.push(0.0);
        }
    }
    let p = CscMatrix::new_from_triplets(vars, vars, p.0, p.1, p.2);
    let n_zero = rhs.len();
    // Nonnegative cone, `row . d <= rhs`: thrust box, joint box with trust region, rate.
    let mut upper = |a: &mut (Vec<usize>, Vec<usize>, Vec<f64>), terms: &[(usize, f64)], bound| {
        let row = rhs.len();
        for &(v, c) in terms {
            push(a, row, v, c);
        }
        rhs.push(bound);
    };
    for k in 0..samples {
        for (i, v) in (k * block..k * block + n).enumerate() {
            let (f, model) = (forces[k * n + i], robot.thruster_model(i));
            upper(&mut a, &[(v, 1.0)], model.max_thrust_n() - f);
            upper(&mut a, &[(v, -1.0)], f - model.min_thrust_n());
        }
        for (j, joint) in robot.joints().iter().enumerate() {
            let (v, now) = (k * block + n + j, alpha[k * nj + j]);
            upper(
                &mut a,
                &[(v, 1.0)],
                (joint.max_rad - now).min(radius).max(0.0),
            );
            upper(
                &mut a,
                &[(v, -1.0)],
                (now - joint.min_rad).min(radius).max(0.0),
            );
            if k + 1 < samples {
                let (next, change) = (v + block, alpha[(k + 1) * nj + j] - now);
                upper(&mut a, &[(next, 1.0), (v, -1.0)], b.rate_step[j] - change);
                upper(&mut a, &[(v, 1.0), (next, -1.0)], b.rate_step[j] + change);
            }
        }
    }
    let n_nonneg = rhs.len() - n_zero;
    let a = CscMatrix::new_from_triplets(rhs.len(), vars, a.0, a.1, a.2);
    let cones = [
        SupportedConeT::ZeroConeT(n_zero),
        SupportedConeT::NonnegativeConeT(n_nonneg),
    ];
    let d = solve_conic(&p, &q, &a, &rhs, &cones, &TOLERANCES, MAX_ITERATIONS)?;
    // The model's change 1/2 d^T P d + q^T d, with P's upper triangle counted twice off
    // the diagonal.
    let mut change: f64 = q.iter().zip(&d).map(|(q, d)| q * d).sum();
    for col in 0..vars {
        for idx in p.colptr[col]..p.colptr[col + 1] {
            let (row, v) = (p.rowval[idx], p.nzval[idx]);
            let both = if row == col { 0.5 } else { 1.0 };
            change += both * v * d[row] * d[col];
        }
    }
    let mut step_alpha = Vec::with_capacity(samples * nj);
    for k in 0..samples {
        let base = k * block + n;
        step_alpha.extend((0..nj).map(|j| alpha[k * nj + j] + d[base + j]));
    }
    Ok(Step {
        alpha: step_alpha,
        decrease: -change,
    })
}

/// Appends one triplet.
fn push(t: &mut (Vec<usize>, Vec<usize>, Vec<f64>), row: usize, col: usize, value: f64) {
    t.0.push(row);
    t.1.push(col);
    t.2.push(value);
}
