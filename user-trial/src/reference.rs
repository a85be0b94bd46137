//! Independent references, written here without the allocator's solvers: the exact box QP
//! of the corrector (brute force over the active sets) and the best joint angles over a
//! grid, refined locally.

use rauv_allocator::nalgebra::{DMatrix, DVector, Matrix3, Vector3, Vector6};
use rauv_allocator::rauv_geometry::Robot;
use rauv_allocator::Settings;

/// The weights of the corrector's problem (the paper's eq. 15), as [`Settings`] holds them.
#[derive(Clone, Copy, Debug)]
pub struct Weights {
    /// W_F, every thruster.
    pub thrust: f64,
    /// W_B per wrench axis (Fx, Fy, Fz, Tx, Ty, Tz).
    pub wrench: [f64; 6],
}

impl Weights {
    /// The weights the allocator uses with `settings`; a wrench row it does not control
    /// (`controlled_dofs`) weighs nothing.
    pub fn of(settings: &Settings) -> Self {
        let mut wrench = settings.wrench_weights;
        for (k, w) in wrench.iter_mut().enumerate() {
            if !settings.controlled_dofs.controls_row(k) {
                *w = 0.0;
            }
        }
        Self {
            thrust: settings.thrust_weight,
            wrench,
        }
    }
}

/// `||W_F F||^2 + ||W_B (A F - w)||^2`.
pub fn objective(a: &DMatrix<f64>, w: &Vector6<f64>, weights: &Weights, forces: &[f64]) -> f64 {
    let residual = a * DVector::from_column_slice(forces) - w;
    let effort: f64 = forces.iter().map(|f| (weights.thrust * f).powi(2)).sum();
    let error: f64 = residual
        .iter()
        .zip(&weights.wrench)
        .map(|(r, wb)| (wb * r).powi(2))
        .sum();
    effort + error
}

/// The exact solution of `min ||W_F F||^2 + ||W_B (A F - w)||^2, lo <= F <= hi`.
#[derive(Clone, Debug)]
pub struct BoxQpSolution {
    /// The optimal thrusts (N).
    pub forces_n: Vec<f64>,
    /// The optimal objective.
    pub objective: f64,
    /// How many thrusts are at a bound.
    pub at_bound: usize,
}

/// A free thrust may stray outside its box by this fraction of the box's width and count
/// as inside (then clamped): rounding of the free subproblem's solution.
const FREE_SLACK: f64 = 1e-10;

/// Which bound each thruster is held at in one active-set pattern.
#[derive(Clone, Copy, PartialEq)]
enum Held {
    Lower,
    Upper,
    Free,
}

/// The box QP solved exactly: every pattern of thrusters held at their lower bound, at
/// their upper bound or free (`3^n` of them); for each, the free thrusts minimise the
/// objective with the others held (a linear least-squares problem, by QR of the stacked
/// weighted matrix: the normal equations square its condition, up to 1e10 with the
/// default W_B / W_F = 1e5 and more free thrusters than wrench axes); the cheapest
/// pattern whose free thrusts are inside the box is the optimum (every such pattern is a
/// feasible point and the optimum is one of them). The problem is strictly convex
/// (W_F > 0), so when every thrust is free and inside, that pattern alone is the answer.
/// (No gradient check of the result: W_B^2 = 1e10 turns the free subproblem's rounding
/// into gradients of tens, the size of the multipliers themselves.)
pub fn box_qp(
    a: &DMatrix<f64>,
    w: &Vector6<f64>,
    weights: &Weights,
    lo: &[f64],
    hi: &[f64],
) -> BoxQpSolution {
    let n = a.ncols();
    let mut held = vec![Held::Free; n];
    let mut best = match solve_pattern(a, w, weights, lo, hi, &held) {
        Some(free_inside) => free_inside,
        None => {
            let mut best: Option<BoxQpSolution> = None;
            let patterns = 3usize.pow(n as u32);
            for code in 0..patterns {
                let mut c = code;
                for h in held.iter_mut() {
                    *h = [Held::Lower, Held::Upper, Held::Free][c % 3];
                    c /= 3;
                }
                if let Some(s) = solve_pattern(a, w, weights, lo, hi, &held) {
                    if best.as_ref().is_none_or(|b| s.objective < b.objective) {
                        best = Some(s);
                    }
                }
            }
            best.expect("the pattern with every thrust held at a bound is always feasible")
        }
    };
    best.at_bound = best
        .forces_n
        .iter()
        .zip(lo.iter().zip(hi))
        .filter(|(f, (l, h))| *f == *l || *f == *h)
        .count();
    best
}

/// One pattern's thrusts, if its free thrusts are inside the box.
fn solve_pattern(
    a: &DMatrix<f64>,
    w: &Vector6<f64>,
    weights: &Weights,
    lo: &[f64],
    hi: &[f64],
    held: &[Held],
) -> Option<BoxQpSolution> {
    let n = a.ncols();
    let mut forces: Vec<f64> = (0..n)
        .map(|i| match held[i] {
            Held::Lower => lo[i],
            Held::Upper => hi[i],
            Held::Free => 0.0,
        })
        .collect();
    let free: Vec<usize> = (0..n).filter(|&i| held[i] == Held::Free).collect();
    if !free.is_empty() {
        // What the free thrusts must make: w less the held thrusts' wrench.
        let target = w - a * DVector::from_column_slice(&forces);
        let k = free.len();
        // [W_F I; W_B A_free] F_free ~ [0; W_B target].
        let mut m = DMatrix::zeros(k + 6, k);
        let mut rhs = DVector::zeros(k + 6);
        for (col, &i) in free.iter().enumerate() {
            m[(col, col)] = weights.thrust;
            for r in 0..6 {
                m[(k + r, col)] = weights.wrench[r] * a[(r, i)];
            }
        }
        for r in 0..6 {
            rhs[k + r] = weights.wrench[r] * target[r];
        }
        let (q, r) = m.qr().unpack();
        let x = r.solve_upper_triangular(&(q.transpose() * rhs))?;
        for (col, &i) in free.iter().enumerate() {
            let slack = FREE_SLACK * (hi[i] - lo[i]);
            if !(x[col] >= lo[i] - slack && x[col] <= hi[i] + slack) {
                return None;
            }
            forces[i] = x[col].clamp(lo[i], hi[i]);
        }
    }
    Some(BoxQpSolution {
        objective: objective(a, w, weights, &forces),
        forces_n: forces,
        at_bound: 0,
    })
}

/// The corrector's optimum for `robot` at the angles `alpha_rad`.
pub fn box_qp_at(
    robot: &Robot,
    alpha_rad: &[f64],
    w: &Vector6<f64>,
    weights: &Weights,
) -> BoxQpSolution {
    let (lo, hi) = robot.thrust_limits_n();
    box_qp(&robot.configuration_matrix(alpha_rad), w, weights, &lo, &hi)
}

/// The best joint angles found for a demand, and their fixed-angle optimum.
#[derive(Clone, Debug)]
pub struct AngleOptimum {
    /// The angles (rad).
    pub alpha_rad: Vec<f64>,
    /// The corrector's optimal objective there.
    pub objective: f64,
}

/// How the joint box is searched.
#[derive(Clone, Copy, Debug)]
pub struct GridSearch {
    /// Grid spacing per joint (deg).
    pub step_deg: f64,
    /// How many of the grid's local minima (the cheapest first) are refined.
    pub seeds: usize,
}

/// Central-difference step of the refinement's derivatives (rad). Off the valley floor of
/// an attained demand the objective rises by about `W_B^2 (F r h)^2`: at 1e-6 rad, 10 N
/// and 0.3 m about 0.1 N^2, far above its rounding and within the quadratic region.
const DIFFERENCE_STEP_RAD: f64 = 1e-6;
/// The refinement stops after this many Newton steps or when a step gains less than
/// [`REFINE_GAIN`] of the objective.
const REFINE_STEPS: usize = 60;
const REFINE_GAIN: f64 = 1e-12;
/// Backtracking halvings of one Newton step.
const LINE_SEARCH_HALVINGS: usize = 30;

/// Only up to three joints: the refinement's Newton step is a 3 x 3 solve.
const MAX_JOINTS: usize = 3;

/// The best angles of the joint box for `w`: the fixed-angle optimum ([`box_qp_at`]) at
/// every point of a grid, then the cheapest grid-local minima refined by damped Newton
/// steps on that optimum as a function of the angles (finite differences), projected
/// onto the box. Not coordinate search: an attainable demand on a robot with few
/// thrusters is met only along curves of angles, and with W_B = 1e5 the objective is a
/// valley a micro-radian wide there, along which no axis step can move.
///
/// # Panics
/// For a robot without joints or with more than three.
pub fn grid_optimum(
    robot: &Robot,
    w: &Vector6<f64>,
    weights: &Weights,
    search: GridSearch,
) -> AngleOptimum {
    let joints = robot.joint_count();
    assert!((1..=MAX_JOINTS).contains(&joints), "1 to 3 joints");
    let axes: Vec<Vec<f64>> = robot
        .joints()
        .iter()
        .map(|j| {
            let intervals = ((j.max_rad - j.min_rad).to_degrees() / search.step_deg).ceil();
            let intervals = (intervals as usize).max(1);
            (0..=intervals)
                .map(|k| j.min_rad + (j.max_rad - j.min_rad) * k as f64 / intervals as f64)
                .collect()
        })
        .collect();
    let sizes: Vec<usize> = axes.iter().map(Vec::len).collect();
    let count: usize = sizes.iter().product();
    let cost = |alpha: &[f64]| box_qp_at(robot, alpha, w, weights).objective;
    let point = |index: usize| -> Vec<usize> {
        let mut rest = index;
        sizes
            .iter()
            .map(|s| {
                let k = rest % s;
                rest /= s;
                k
            })
            .collect()
    };
    let angles = |k: &[usize]| -> Vec<f64> { k.iter().zip(&axes).map(|(&i, a)| a[i]).collect() };
    let costs: Vec<f64> = (0..count).map(|p| cost(&angles(&point(p)))).collect();
    // Local minima over the grid neighbours (every offset in {-1, 0, 1}^joints).
    let mut minima: Vec<usize> = (0..count)
        .filter(|&p| {
            let k = point(p);
            (0..3usize.pow(joints as u32)).all(|code| {
                let mut c = code;
                let mut index = 0;
                let mut stride = 1;
                for (j, &s) in sizes.iter().enumerate() {
                    let shifted = k[j] as i64 + (c % 3) as i64 - 1;
                    c /= 3;
                    if shifted < 0 || shifted >= s as i64 {
                        return true;
                    }
                    index += shifted as usize * stride;
                    stride *= s;
                }
                costs[index] >= costs[p]
            })
        })
        .collect();
    minima.sort_by(|&x, &y| costs[x].total_cmp(&costs[y]));
    let mut best = AngleOptimum {
        alpha_rad: angles(&point(minima[0])),
        objective: costs[minima[0]],
    };
    for &p in minima.iter().take(search.seeds) {
        let refined = refine(robot, &angles(&point(p)), costs[p], &cost);
        if refined.objective < best.objective {
            best = refined;
        }
    }
    best
}

/// Damped Newton steps from `start` on `cost`, projected onto the joint box.
fn refine(
    robot: &Robot,
    start: &[f64],
    start_cost: f64,
    cost: &dyn Fn(&[f64]) -> f64,
) -> AngleOptimum {
    let joints = start.len();
    let clamp = |alpha: &mut [f64]| {
        for (a, j) in alpha.iter_mut().zip(robot.joints()) {
            *a = a.clamp(j.min_rad, j.max_rad);
        }
    };
    let mut alpha = start.to_vec();
    let mut value = start_cost;
    let h = DIFFERENCE_STEP_RAD;
    for _ in 0..REFINE_STEPS {
        // Gradient and Hessian by central differences, padded to 3 x 3 with an identity.
        let mut gradient = Vector3::zeros();
        let mut hessian = Matrix3::identity();
        let shifted = |steps: &[(usize, f64)]| {
            let mut x = alpha.clone();
            for &(j, s) in steps {
                x[j] += s;
            }
            cost(&x)
        };
        for i in 0..joints {
            let (plus, minus) = (shifted(&[(i, h)]), shifted(&[(i, -h)]));
            gradient[i] = (plus - minus) / (2.0 * h);
            hessian[(i, i)] = (plus - 2.0 * value + minus) / (h * h);
            for k in 0..i {
                let cross = (shifted(&[(i, h), (k, h)])
                    - shifted(&[(i, h), (k, -h)])
                    - shifted(&[(i, -h), (k, h)])
                    + shifted(&[(i, -h), (k, -h)]))
                    / (4.0 * h * h);
                hessian[(i, k)] = cross;
                hessian[(k, i)] = cross;
            }
        }
        // Damped until positive definite: a Newton step that descends.
        let scale = hessian.diagonal().abs().max().max(1.0);
        let mut damping = 0.0;
        let step = loop {
            let damped = hessian + Matrix3::identity() * damping;
            if let Some(chol) = damped.cholesky() {
                break -chol.solve(&gradient);
            }
            damping = if damping == 0.0 {
                1e-9 * scale
            } else {
                damping * 10.0
            };
        };
        let mut t = 1.0;
        let mut moved = false;
        for _ in 0..LINE_SEARCH_HALVINGS {
            let mut trial = alpha.clone();
            for j in 0..joints {
                trial[j] += t * step[j];
            }
            clamp(&mut trial);
            let trial_value = cost(&trial);
            if trial_value < value {
                let gain = value - trial_value;
                alpha = trial;
                value = trial_value;
                moved = gain > REFINE_GAIN * value;
                break;
            }
            t *= 0.5;
        }
        if !moved {
            break;
        }
    }
    AngleOptimum {
        alpha_rad: alpha,
        objective: value,
    }
}
