//! The configuration space of a jointed robot: what each joint configuration can do, over a
//! grid of joint angles (Dang et al. 2023, Figure 13, made quantitative).
//!
//! Each joint runs from its lower to its upper limit in steps of `step_deg` (the upper limit
//! is always a grid value, so the last step may be shorter). At every grid point, for each
//! of the twelve signed body axes `d` (force along +-x, +-y, +-z; torque about +-x, +-y,
//! +-z), with thrust limits `F_min <= F <= F_max` from the robot's thruster model:
//!
//! - **largest wrench along `d` alone**: the linear program
//!   `max t  s.t.  A(alpha) F = t d,  F_min <= F <= F_max` (N or N m), solved by Clarabel.
//!   It is exactly 0 when `d` is outside the range of A (then `A F = t d` forces `t = 0`).
//! - **effort of a unit demand** (1 N or 1 N m along `d`): `min ||F||^2  s.t.  A F = d,
//!   F_min <= F <= F_max` (N^2). The minimum-norm solution `A^+ d` gives
//!   `d^T (A A^T)^+ d` when it lies within the limits; otherwise the QP is solved by
//!   Clarabel. `None` when the demand cannot be met: the largest wrench along `d` is
//!   below 1 (0 when `d` is outside the range of A).
//!
//! **Priority regions** (the paper's Figure 13 names three: surge, sway/heave, rotation).
//! The classes are surge (force +-x), sway/heave (force +-y, +-z) and rotation (torque +-x,
//! +-y, +-z). A class's **score** at a point is the mean over its axes of the axis's
//! unit-demand effort divided by that axis's smallest effort on the grid: 1 where every
//! axis of the class is at its best, 2 where they cost twice their best on average; `None`
//! if one of its axes is unattainable there. Dividing per axis keeps one expensive axis
//! (roll, on karst) from outweighing the others. Then:
//! - a class's **priority region** is the set of points whose score is at most
//!   `region_factor` (regions may overlap, or leave points in none);
//! - a point's **relatively best** class is the one with the smallest score (ties go to the
//!   first class in the order above).
//!
//! See docs/map.md for the outputs and what the map of karst shows.

use clarabel::algebra::CscMatrix;
use clarabel::solver::SupportedConeT;
use nalgebra::{DMatrix, Vector6};
pub use rauv_allocator::ControlledDofs;
use rauv_geometry::Robot;

use crate::error::SimError;

mod output;
pub use output::{Axes, Best, BestValues, ClassSummary, Classes, JointSummary, MapSummary};

/// Default grid step for robots with at most two joints (deg): 46 values per joint on
/// karst's 45-90 deg range, finer than a joint moves in one 0.1 s sample (3 deg).
pub const DEFAULT_STEP_DEG: f64 = 1.0;
/// Largest grid accepted (points). Each point costs twelve small LPs (about 1 ms in all);
/// this bounds a run to a few minutes on two cores and map.json to some tens of MB.
pub const MAX_GRID_POINTS: usize = 100_000;
/// Default `region_factor`: a class's region holds the points that need at most 25 % more
/// effort than its best point.
pub const DEFAULT_REGION_FACTOR: f64 = 1.25;

/// Names of the signed axes, in the order of every per-axis array: forces along (N), then
/// torques about (N m), each axis positive then negative.
pub const AXIS_NAMES: [&str; 12] = [
    "force +x",
    "force -x",
    "force +y",
    "force -y",
    "force +z",
    "force -z",
    "torque +x",
    "torque -x",
    "torque +y",
    "torque -y",
    "torque +z",
    "torque -z",
];

/// Grid angles are rounded to 1 / this (deg): they then differ from a file's degrees by
/// no degree -> radian -> degree round trip (an ulp), so 45 stays 45 and 45 + 7 x 0.1 is
/// 45.7.
const DEGREE_SCALE: f64 = 1e9;
/// Singular values of A below this fraction of the largest are rounding of exact zeros
/// (at karst's 45/45 they are below 1e-15; the smallest real one on its 1 deg grid is ~1e-3).
const RANK_TOLERANCE: f64 = 1e-9;
/// A demand is in the range of A when its part outside the range is at most this (in the
/// demand's unit; demands here are unit vectors).
const RANGE_TOLERANCE: f64 = 1e-9;
/// Clarabel's tolerances, tightest first; when one stalls (degenerate LPs), the next.
const TOLERANCES: [f64; 3] = [1e-10, 1e-9, 1e-8];
/// Clarabel's iteration limit.
const MAX_ITERATIONS: u32 = 200;

/// A demand class of the priority regions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DemandClass {
    /// Force along +-x.
    Surge,
    /// Force along +-y and +-z.
    SwayHeave,
    /// Torque about +-x, +-y, +-z.
    Rotation,
}

impl DemandClass {
    /// The classes, in the order of every per-class array (and of tie-breaking).
    pub const ALL: [DemandClass; 3] = [Self::Surge, Self::SwayHeave, Self::Rotation];

    /// Name in files and tables.
    pub fn name(self) -> &'static str {
        match self {
            Self::Surge => "surge",
            Self::SwayHeave => "sway_heave",
            Self::Rotation => "rotation",
        }
    }

    /// Indices into [`AXIS_NAMES`] of its signed axes.
    pub fn axes(self) -> std::ops::Range<usize> {
        match self {
            Self::Surge => 0..2,
            Self::SwayHeave => 2..6,
            Self::Rotation => 6..12,
        }
    }
}

/// One joint's grid values.
#[derive(Clone, Debug, PartialEq)]
pub struct GridAxis {
    /// Joint name.
    pub name: String,
    /// Grid angles (deg), increasing from the lower to the upper limit, both included.
    pub values_deg: Vec<f64>,
}

/// The grid of joint angles: every combination of the joints' values, the last joint
/// varying fastest (point `k` of a two-joint grid is `(k / n_1, k % n_1)`).
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    /// One axis per joint, in the robot's joint order.
    pub axes: Vec<GridAxis>,
    /// The step asked for (deg).
    pub step_deg: f64,
}

fn round_deg(value: f64) -> f64 {
    (value * DEGREE_SCALE).round() / DEGREE_SCALE
}

/// Number of values of a joint range at this step (a float: it may be huge).
fn values_in_range(min_deg: f64, max_deg: f64, step_deg: f64) -> f64 {
    let span = max_deg - min_deg;
    let whole = (span / step_deg + 1.0 / DEGREE_SCALE).floor();
    // The upper limit is a value of its own when the steps do not land on it.
    let lands = (span - whole * step_deg).abs() <= 1.0 / DEGREE_SCALE;
    whole + if lands { 1.0 } else { 2.0 }
}

impl Grid {
    /// The grid of `robot`'s joints at `step_deg`.
    ///
    /// # Errors
    /// [`SimError::MapStep`] when the step is not a finite number > 0;
    /// [`SimError::MapTooLarge`] when the grid would exceed `max_points`.
    pub fn new(robot: &Robot, step_deg: f64, max_points: usize) -> Result<Self, SimError> {
        if !(step_deg.is_finite() && step_deg > 0.0) {
            return Err(SimError::MapStep { step_deg });
        }
        let limits: Vec<(f64, f64)> = robot
            .joints()
            .iter()
            .map(|j| {
                let [lo, hi] = j.span_rad();
                (round_deg(lo.to_degrees()), round_deg(hi.to_degrees()))
            })
            .collect();
        let points: f64 = limits
            .iter()
            .map(|&(lo, hi)| values_in_range(lo, hi, step_deg))
            .product();
        if points > max_points as f64 {
            return Err(SimError::MapTooLarge {
                points,
                max_points,
                step_deg,
            });
        }
        let axes = robot
            .joints()
            .iter()
            .zip(&limits)
            .map(|(joint, &(lo, hi))| {
                let count = values_in_range(lo, hi, step_deg) as usize;
                let values_deg = (0..count)
                    .map(|k| round_deg(lo + k as f64 * step_deg).min(hi))
                    .collect();
                GridAxis {
                    name: joint.name.clone(),
                    values_deg,
                }
            })
            .collect();
        Ok(Self { axes, step_deg })
    }

    /// The smallest whole-degree step (at least [`DEFAULT_STEP_DEG`]) whose grid has at most
    /// `max_points` points: [`DEFAULT_STEP_DEG`] for robots with at most two joints on
    /// ranges up to 315 deg.
    pub fn default_step_deg(robot: &Robot, max_points: usize) -> f64 {
        let spans: Vec<f64> = robot
            .joints()
            .iter()
            .map(|j| {
                let [lo, hi] = j.span_rad();
                (hi - lo).to_degrees()
            })
            .collect();
        let mut step = DEFAULT_STEP_DEG;
        // Every joint has at most two values once the step exceeds the widest span.
        let widest = spans.iter().copied().fold(DEFAULT_STEP_DEG, f64::max);
        while step < widest {
            let points: f64 = spans
                .iter()
                .map(|&s| values_in_range(0.0, s, step))
                .product();
            if points <= max_points as f64 {
                break;
            }
            step += 1.0;
        }
        step
    }

    /// Number of points (1 for a robot without joints).
    pub fn len(&self) -> usize {
        self.axes.iter().map(|a| a.values_deg.len()).product()
    }

    /// `false`: a grid has at least one point.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Per-joint value indices of point `k`.
    pub fn indices(&self, k: usize) -> Vec<usize> {
        let mut rest = k;
        let mut out = vec![0; self.axes.len()];
        for (j, axis) in self.axes.iter().enumerate().rev() {
            let n = axis.values_deg.len();
            out[j] = rest % n;
            rest /= n;
        }
        out
    }

    /// The joint angles of point `k` (deg).
    pub fn alpha_deg(&self, k: usize) -> Vec<f64> {
        self.indices(k)
            .iter()
            .zip(&self.axes)
            .map(|(&i, axis)| axis.values_deg[i])
            .collect()
    }
}

/// What one configuration can do.
#[derive(Clone, Debug, PartialEq)]
pub struct PointValues {
    /// Smallest singular value of A (force rows dimensionless, torque rows in m): 0 where A
    /// loses rank.
    pub min_singular_value: f64,
    /// Largest force (N) or torque (N m) along each signed axis, others zero.
    pub max: [f64; 12],
    /// Effort `||F||^2` (N^2) of a unit demand along each signed axis; `None` when it cannot
    /// be met within the thrust limits.
    pub effort_n2: [Option<f64>; 12],
}

/// Signed axis `s` as a unit wrench.
fn axis_vector(s: usize) -> Vector6<f64> {
    let mut d = Vector6::zeros();
    d[s / 2] = if s.is_multiple_of(2) { 1.0 } else { -1.0 };
    d
}

/// Solves a conic program with Clarabel, relaxing the tolerance when it stalls.
fn clarabel(
    p: &CscMatrix<f64>,
    q: &[f64],
    a: &CscMatrix<f64>,
    b: &[f64],
    cones: &[SupportedConeT<f64>],
) -> Result<Vec<f64>, String> {
    rauv_allocator::reference::solve_conic(p, q, a, b, cones, &TOLERANCES, MAX_ITERATIONS)
}

/// Constraint rows `[A, extra] x = rhs` (zero cone; rows that are zero in every variable
/// constrain nothing and are dropped) and the bounds `lo <= x_j <= hi` of the first
/// `lo.len()` variables (nonnegative cone), as Clarabel's `A x + s = b`.
fn constraints(
    a: &DMatrix<f64>,
    extra: Option<&Vector6<f64>>,
    rhs: &Vector6<f64>,
    lo: &[f64],
    hi: &[f64],
) -> (CscMatrix<f64>, Vec<f64>, Vec<SupportedConeT<f64>>) {
    let n = a.ncols();
    let vars = n + usize::from(extra.is_some());
    let (mut ri, mut ci, mut vals, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut entry = |row: usize, col: usize, value: f64| {
        ri.push(row);
        ci.push(col);
        vals.push(value);
    };
    for i in 0..6 {
        let row = b.len();
        let mut any = false;
        for j in (0..n).filter(|&j| a[(i, j)] != 0.0) {
            entry(row, j, a[(i, j)]);
            any = true;
        }
        if let Some(e) = extra.filter(|e| e[i] != 0.0) {
            entry(row, n, e[i]);
            any = true;
        }
        // A row that is zero in every variable reads 0 = rhs[i]; callers pass rhs in the
        // range of A, so it constrains nothing.
        if any {
            b.push(rhs[i]);
        }
    }
    let zero_rows = b.len();
    for j in 0..n {
        for (sign, bound) in [(1.0, hi[j]), (-1.0, -lo[j])] {
            entry(b.len(), j, sign);
            b.push(bound);
        }
    }
    let cones = vec![
        SupportedConeT::ZeroConeT(zero_rows),
        SupportedConeT::NonnegativeConeT(2 * n),
    ];
    (
        CscMatrix::new_from_triplets(b.len(), vars, ri, ci, vals),
        b,
        cones,
    )
}

/// The largest wrench along the direction `d` alone within the thrust limits: the linear
/// program `max t  s.t.  A F = t d,  lo <= F <= hi`, by Clarabel. Returns `(t, F)`; `t >= 0`
/// since `F = 0` is feasible. `lo <= 0 <= hi` is assumed.
///
/// # Errors
/// Clarabel's statuses when it does not solve the program.
///
/// # Panics
/// If `lo` or `hi` is not one bound per column of `a`, or `a` does not have six rows.
pub fn max_along(
    a: &DMatrix<f64>,
    lo: &[f64],
    hi: &[f64],
    d: &Vector6<f64>,
) -> Result<(f64, Vec<f64>), String> {
    let n = a.ncols();
    assert!(
        a.nrows() == 6 && lo.len() == n && hi.len() == n,
        "6 x n, n bounds"
    );
    let (constraint, b, cones) = constraints(a, Some(&-d), &Vector6::zeros(), lo, hi);
    let p = CscMatrix::zeros((n + 1, n + 1));
    let mut q = vec![0.0; n + 1];
    q[n] = -1.0;
    let x = clarabel(&p, &q, &constraint, &b, &cones)?;
    // An interior-point solution sits on the bounds only up to its tolerance.
    let forces = (0..n).map(|j| x[j].clamp(lo[j], hi[j])).collect();
    Ok((x[n].max(0.0), forces))
}

/// `min ||F||^2  s.t.  A F = w,  lo <= F <= hi`, by Clarabel, for a `w` known to be
/// attainable. Returns `F`.
fn min_effort_qp(
    a: &DMatrix<f64>,
    lo: &[f64],
    hi: &[f64],
    w: &Vector6<f64>,
) -> Result<Vec<f64>, String> {
    let n = a.ncols();
    let (constraint, b, cones) = constraints(a, None, w, lo, hi);
    let p = CscMatrix::identity(n);
    let x = clarabel(&p, &vec![0.0; n], &constraint, &b, &cones)?;
    Ok((0..n).map(|j| x[j].clamp(lo[j], hi[j])).collect())
}

/// The values of one configuration with matrix `a` (6 x n) and thrust limits `lo`, `hi`
/// (N, one per column, `lo <= 0 <= hi`).
///
/// # Errors
/// Clarabel's message when it fails on one of the programs.
pub fn point_values(
    a: &DMatrix<f64>,
    lo: &[f64],
    hi: &[f64],
    controlled: usize,
) -> Result<PointValues, String> {
    let svd = a.clone().svd(true, true);
    let (Some(u), Some(v_t)) = (&svd.u, &svd.v_t) else {
        return Err("the SVD of A did not converge".into());
    };
    let sigma = &svd.singular_values;
    let largest = sigma.iter().copied().fold(0.0, f64::max);
    let kept: Vec<bool> = sigma
        .iter()
        .map(|&s| s > RANK_TOLERANCE * largest)
        .collect();
    // Of the `controlled` rows' (the others are zero): the controlled-th largest. sigma has
    // min(6, n) entries; a robot with fewer thrusters than controlled rows misses the rest.
    let mut sorted: Vec<f64> = sigma.iter().copied().collect();
    sorted.sort_by(|x, y| y.total_cmp(x));
    let min_singular_value = match controlled.checked_sub(1) {
        Some(k) if k < sorted.len() => sorted[k],
        _ => 0.0,
    };
    let mut values = PointValues {
        min_singular_value,
        max: [0.0; 12],
        effort_n2: [None; 12],
    };
    for s in 0..12 {
        let d = axis_vector(s);
        // d = U_kept c + (part outside the range of A).
        let coefficients = u.transpose() * d;
        let mut outside = d;
        for i in (0..sigma.len()).filter(|&i| kept[i]) {
            outside -= u.column(i) * coefficients[i];
        }
        if outside.norm() > RANGE_TOLERANCE {
            continue; // A F = t d forces t = 0: no wrench, no unit demand.
        }
        let (t, _) = max_along(a, lo, hi, &d)?;
        values.max[s] = t;
        // Minimum-norm solution A^+ d = V Sigma^+ U^T d.
        let mut f0 = nalgebra::DVector::zeros(a.ncols());
        for i in (0..sigma.len()).filter(|&i| kept[i]) {
            f0 += v_t.row(i).transpose() * (coefficients[i] / sigma[i]);
        }
        let within = (0..a.ncols()).all(|j| lo[j] <= f0[j] && f0[j] <= hi[j]);
        values.effort_n2[s] = if within {
            Some(f0.norm_squared())
        } else if t < 1.0 {
            None
        } else {
            let forces = min_effort_qp(a, lo, hi, &d)?;
            Some(forces.iter().map(|f| f * f).sum())
        };
    }
    Ok(values)
}

/// The configuration map of a robot: the grid, every point's values and the regions.
#[derive(Clone, Debug)]
pub struct ConfigMap {
    /// Robot name.
    pub robot: String,
    /// The thrusters' limits (N): [the lowest reverse limit (negative), the highest forward
    /// one] (the map holds each thruster to its own).
    pub thrust_range_n: [f64; 2],
    /// The degrees of freedom mapped (the others' rows left out, their axes unattainable).
    pub controlled: ControlledDofs,
    /// The grid.
    pub grid: Grid,
    /// Values per grid point, in grid order.
    pub points: Vec<PointValues>,
    /// Priority regions.
    pub regions: Regions,
}

/// The priority regions of a map (see the module docs for the rule).
#[derive(Clone, Debug, PartialEq)]
pub struct Regions {
    /// A point is within a class's factor when its score is at most this (>= 1).
    pub factor: f64,
    /// Per signed axis: its smallest unit-demand effort on the grid (N^2), `None` if no
    /// point attains it.
    pub axis_best_n2: [Option<f64>; 12],
    /// Per point, per class ([`DemandClass::ALL`]): the mean over the class's axes of the
    /// axis effort over that axis's best (>= 1); `None` if an axis is unattainable there.
    pub score: Vec<[Option<f64>; 3]>,
    /// Per class: its smallest score on the grid and the first point that has it.
    pub best: [Option<(f64, usize)>; 3],
    /// Per point: the class with the smallest score; `None` if no class is attainable.
    pub label: Vec<Option<DemandClass>>,
}

/// Index of the smallest of some optional values (the first of equal ones).
pub fn smallest(values: &[Option<f64>]) -> Option<usize> {
    let mut best: Option<(f64, usize)> = None;
    for (i, v) in values.iter().enumerate() {
        if let Some(v) = *v {
            if best.is_none_or(|(b, _)| v < b) {
                best = Some((v, i));
            }
        }
    }
    best.map(|(_, i)| i)
}

impl Regions {
    /// Regions of these points with this factor.
    pub fn new(points: &[PointValues], factor: f64) -> Self {
        let axis_best_n2: [Option<f64>; 12] = std::array::from_fn(|s| {
            let efforts: Vec<Option<f64>> = points.iter().map(|p| p.effort_n2[s]).collect();
            smallest(&efforts).and_then(|k| efforts[k])
        });
        let score: Vec<[Option<f64>; 3]> = points
            .iter()
            .map(|p| {
                DemandClass::ALL.map(|c| {
                    // Over the class's axes the robot makes somewhere (a vessel's heave,
                    // not controlled, nowhere): none of them, no score.
                    let axes: Vec<usize> =
                        c.axes().filter(|&s| axis_best_n2[s].is_some()).collect();
                    let ratios: Option<Vec<f64>> = axes
                        .iter()
                        .map(|&s| Some(p.effort_n2[s]? / axis_best_n2[s]?))
                        .collect();
                    ratios
                        .filter(|r| !r.is_empty())
                        .map(|r| r.iter().sum::<f64>() / r.len() as f64)
                })
            })
            .collect();
        let best = [0, 1, 2].map(|c| {
            let column: Vec<Option<f64>> = score.iter().map(|s| s[c]).collect();
            smallest(&column).and_then(|k| Some((column[k]?, k)))
        });
        let label = score
            .iter()
            .map(|s| smallest(s).map(|c| DemandClass::ALL[c]))
            .collect();
        Self {
            factor,
            axis_best_n2,
            score,
            best,
            label,
        }
    }

    /// Per class, whether point `k`'s score is within the factor.
    pub fn within_factor(&self, k: usize) -> [bool; 3] {
        self.score[k].map(|r| r.is_some_and(|r| r <= self.factor))
    }
}

/// Checks a region factor: a finite number >= 1.
///
/// # Errors
/// [`SimError::MapRegionFactor`] otherwise.
pub fn check_region_factor(factor: f64) -> Result<(), SimError> {
    if factor.is_finite() && factor >= 1.0 {
        Ok(())
    } else {
        Err(SimError::MapRegionFactor { factor })
    }
}

/// Computes the configuration map of `robot` on `grid` with `threads` threads.
///
/// # Errors
/// [`SimError::MapRegionFactor`] when `region_factor` is not a finite number >= 1;
/// [`SimError::MapSolver`] when Clarabel fails at a point.
///
/// # Panics
/// If `grid` was made for a robot with another joint count, or a worker thread panics.
pub fn compute(
    robot: &Robot,
    grid: Grid,
    region_factor: f64,
    controlled: ControlledDofs,
    threads: usize,
) -> Result<ConfigMap, SimError> {
    check_region_factor(region_factor)?;
    assert_eq!(
        grid.axes.len(),
        robot.joint_count(),
        "one grid axis per joint"
    );
    // Each thruster in its own box.
    let (lo, hi) = robot.thrust_limits_n();
    let count = grid.len();
    let indices: Vec<usize> = (0..count).collect();
    let points = crate::run::parallel_map(&indices, threads, |&k| {
        let alpha_deg = grid.alpha_deg(k);
        let alpha: Vec<f64> = alpha_deg.iter().map(|d| d.to_radians()).collect();
        let mut a = robot.configuration_matrix(&alpha);
        // A row not controlled is no part of the problem (as in the allocator): a force
        // along a controlled axis may make any wrench on it.
        for k in (0..6).filter(|&k| !controlled.controls_row(k)) {
            a.row_mut(k).fill(0.0);
        }
        point_values(&a, &lo, &hi, controlled.count())
            .map_err(|message| SimError::MapSolver { alpha_deg, message })
    })
    .into_iter()
    .collect::<Result<Vec<_>, _>>()?;
    let regions = Regions::new(&points, region_factor);
    Ok(ConfigMap {
        robot: robot.name().to_string(),
        thrust_range_n: [
            lo.iter().fold(0.0, |m: f64, &f| m.min(f)),
            hi.iter().fold(0.0, |m: f64, &f| m.max(f)),
        ],
        controlled,
        grid,
        points,
        regions,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rauv_allocator::lsq::{BoxLsq, LsqProblem};
    use rauv_geometry::Joint;

    fn robot(name: &str) -> Robot {
        let path = format!(
            "{}/../../scenarios/robots/{name}",
            env!("CARGO_MANIFEST_DIR")
        );
        Robot::from_file(path).expect("robot loads")
    }

    /// A(alpha) of karst at (alpha_F, alpha_B) deg and its thrust limits.
    fn karst_at(alpha_deg: [f64; 2]) -> (DMatrix<f64>, Vec<f64>, Vec<f64>) {
        let robot = robot("karst.toml");
        let n = robot.thruster_count();
        let a = robot.configuration_matrix(&alpha_deg.map(f64::to_radians));
        let lo = vec![robot.thruster_model(0).min_thrust_n(); n];
        let hi = vec![robot.thruster_model(0).max_thrust_n(); n];
        (a, lo, hi)
    }

    /// `max t s.t. A F = t d, lo <= F <= hi` by enumerating the vertices of the feasible
    /// polytope (bounded, and holding F = 0): each thruster free or at one of its bounds;
    /// where the equalities then fix the free thrusts and t uniquely and the free thrusts are
    /// within bounds, that is a vertex. The optimum of an LP over a polytope is a vertex.
    fn max_along_by_vertices(a: &DMatrix<f64>, lo: &[f64], hi: &[f64], d: &Vector6<f64>) -> f64 {
        let n = a.ncols();
        let mut best = f64::NEG_INFINITY;
        for pattern in 0..3usize.pow(n as u32) {
            // Digit j of the pattern in base 3: 0 free, 1 at lo, 2 at hi.
            let state: Vec<usize> = (0..n).map(|j| pattern / 3usize.pow(j as u32) % 3).collect();
            let free: Vec<usize> = (0..n).filter(|&j| state[j] == 0).collect();
            if free.len() + 1 > 6 {
                continue; // more unknowns than equations: not unique
            }
            let mut m = DMatrix::zeros(6, free.len() + 1);
            for (c, &j) in free.iter().enumerate() {
                m.set_column(c, &a.column(j));
            }
            m.set_column(free.len(), &-d);
            let mut rhs = Vector6::zeros();
            for j in (0..n).filter(|&j| state[j] != 0) {
                let f = if state[j] == 1 { lo[j] } else { hi[j] };
                rhs -= a.column(j) * f;
            }
            let svd = m.clone().svd(true, true);
            let largest = svd.singular_values.max();
            if svd.singular_values.iter().any(|&s| s <= 1e-10 * largest) {
                continue;
            }
            let rhs = nalgebra::DVector::from_column_slice(rhs.as_slice());
            let z = svd.solve(&rhs, 0.0).expect("full-rank solve");
            if (&m * &z - &rhs).norm() > 1e-9 {
                continue; // inconsistent: the fixed thrusts leave no solution
            }
            let within = free
                .iter()
                .enumerate()
                .all(|(c, &j)| z[c] >= lo[j] - 1e-9 && z[c] <= hi[j] + 1e-9);
            if within {
                best = best.max(z[free.len()]);
            }
        }
        best
    }

    /// Test points: the torpedo corner, the paper's golden (60, 80), the isotropic corner,
    /// one beyond the knee of the surge map and one in the near-singular valley.
    const POINTS: [[f64; 2]; 5] = [
        [45.0, 45.0],
        [60.0, 80.0],
        [90.0, 90.0],
        [80.0, 55.0],
        [57.0, 49.0],
    ];

    #[test]
    fn lp_optimum_equals_vertex_enumeration() {
        for alpha in POINTS {
            let (a, lo, hi) = karst_at(alpha);
            let values = point_values(&a, &lo, &hi, 6).expect("solves");
            for (s, name) in AXIS_NAMES.iter().enumerate() {
                let reference = max_along_by_vertices(&a, &lo, &hi, &axis_vector(s));
                let got = values.max[s];
                assert!(
                    (got - reference).abs() <= 1e-6 * reference.max(1.0),
                    "{alpha:?} {name}: LP {got}, vertices {reference}"
                );
            }
        }
    }

    /// The LP's thrusts make exactly t along the axis within the limits, and no thrusts
    /// make a little more: the box least squares (another solver) cannot reach (t + eps) d,
    /// while it reaches (t - eps) d.
    #[test]
    fn lp_solution_is_feasible_and_not_improvable() {
        for alpha in POINTS {
            let (a, lo, hi) = karst_at(alpha);
            let n = a.ncols();
            let mut lsq = BoxLsq::new(6, n);
            for (s, name) in AXIS_NAMES.iter().enumerate() {
                let d = axis_vector(s);
                let (t, forces) = match max_along(&a, &lo, &hi, &d) {
                    Ok(r) => r,
                    Err(e) => panic!("{alpha:?} {name}: {e}"),
                };
                let f = nalgebra::DVector::from_vec(forces.clone());
                assert!(
                    (&a * &f - d * t).norm() <= 1e-6 * t.max(1.0),
                    "{alpha:?} {s}"
                );
                assert!((0..n).all(|j| lo[j] <= f[j] && f[j] <= hi[j]));
                let eps = 1e-3 * t.max(1.0);
                if t <= eps {
                    continue; // an axis outside the range of A: only t = 0 (enumeration test)
                }
                let residual = |target: f64, lsq: &mut BoxLsq| {
                    let b = d * target;
                    let problem = LsqProblem {
                        rows: 6,
                        cols: n,
                        m: a.as_slice(),
                        b: b.as_slice(),
                        lo: &lo,
                        hi: &hi,
                    };
                    let mut x = vec![0.0; n];
                    lsq.forget_active_set();
                    assert!(lsq.solve(&problem, &mut x, 1000).converged);
                    (&a * nalgebra::DVector::from_vec(x) - b).norm()
                };
                let beyond = residual(t + eps, &mut lsq);
                let within = residual(t - eps, &mut lsq);
                assert!(beyond > 1e-3 * eps, "{alpha:?} {name}: {beyond}");
                assert!(within < 1e-9 * t.max(1.0), "{alpha:?} {name}: {within}");
            }
        }
    }

    /// At 45/45 every thruster points along +x: A has only the surge, pitch and yaw rows, so
    /// sway, heave and roll are outside its range: no force, no unit demand.
    #[test]
    fn torpedo_pose_golden_values() {
        let (a, lo, hi) = karst_at([45.0, 45.0]);
        for row in [1, 2, 3] {
            assert!(
                a.row(row).iter().all(|&x| x == 0.0),
                "row {row} of A is zero"
            );
        }
        let values = point_values(&a, &lo, &hi, 6).expect("solves");
        for s in [2, 3, 4, 5, 6, 7] {
            assert_eq!(values.max[s], 0.0, "{}", AXIS_NAMES[s]);
            assert_eq!(values.effort_n2[s], None, "{}", AXIS_NAMES[s]);
        }
        assert!(values.min_singular_value < 1e-12);
        // All seven at full thrust make 7 F_max of surge, but also a pitch and a yaw torque
        // (the forward branch's hinge offsets do not cancel), so pure surge is less.
        let full = &a * nalgebra::DVector::from_element(7, hi[0]);
        assert!((full[0] - 7.0 * hi[0]).abs() < 1e-9);
        assert!(full[4].abs() > 1.0 && full[5].abs() > 1.0, "{full}");
        assert!(values.max[0] < 7.0 * hi[0] && values.max[0] > 6.0 * hi[0]);
        assert!(values.max[1] < 7.0 * -lo[0] && values.max[1] > 6.0 * -lo[0]);
        // Unit surge on the three non-zero rows: F = C^T (C C^T)^-1 e_1.
        let c = DMatrix::from_rows(&[
            a.row(0).clone_owned(),
            a.row(4).clone_owned(),
            a.row(5).clone_owned(),
        ]);
        let inverse = (&c * c.transpose()).try_inverse().expect("C has rank 3");
        let effort = inverse[(0, 0)];
        for s in [0, 1] {
            let got = values.effort_n2[s].expect("surge is attainable");
            assert!((got - effort).abs() < 1e-12 * effort, "{got} vs {effort}");
        }
        assert!(effort > 1.0 / 7.0, "the torque rows cost a little over 1/7");
    }

    /// Within the limits, the effort of a unit demand is w^T (A A^T)^-1 w.
    #[test]
    fn unit_effort_matches_the_closed_form() {
        let (a, lo, hi) = karst_at([60.0, 80.0]);
        let values = point_values(&a, &lo, &hi, 6).expect("solves");
        let inverse = (&a * a.transpose()).try_inverse().expect("rank 6 at 60/80");
        for (s, name) in AXIS_NAMES.iter().enumerate() {
            let w = axis_vector(s);
            let closed = (w.transpose() * &inverse * w)[(0, 0)];
            let got = values.effort_n2[s].expect("attainable at 60/80");
            assert!(
                (got - closed).abs() < 1e-9 * closed,
                "{name}: {got} vs {closed}"
            );
        }
    }

    /// Near the singular valley the minimum-norm thrusts of a unit heave exceed the limits;
    /// then the bounded QP gives a larger effort, which a heavily weighted box least squares
    /// (min ||F||^2 + W^2 ||A F - w||^2, another solver) approaches.
    #[test]
    fn unit_effort_where_the_limits_bind() {
        let (a, lo, hi) = karst_at([45.0, 46.0]);
        let s = 5; // force -z
        let w = axis_vector(s);
        let pinv = a.clone().pseudo_inverse(1e-12).expect("svd");
        let f0 = &pinv * w;
        assert!(
            f0.iter().any(|&f| f < lo[0] || f > hi[0]),
            "the limits bind: {f0}"
        );
        let values = point_values(&a, &lo, &hi, 6).expect("solves");
        let effort = values.effort_n2[s].expect("attainable within the limits");
        assert!(effort > f0.norm_squared() * 1.01);
        let forces = min_effort_qp(&a, &lo, &hi, &w).expect("solves");
        let f = nalgebra::DVector::from_vec(forces);
        assert!((&a * &f - w).norm() < 1e-6);

        const WEIGHT: f64 = 1e6;
        let n = a.ncols();
        let mut m = DMatrix::zeros(6 + n, n);
        m.view_mut((0, 0), (n, n)).fill_with_identity();
        m.view_mut((n, 0), (6, n)).copy_from(&(&a * WEIGHT));
        let mut b = vec![0.0; n + 6];
        b[n..].copy_from_slice((w * WEIGHT).as_slice());
        let mut x = vec![0.0; n];
        let problem = LsqProblem {
            rows: n + 6,
            cols: n,
            m: m.as_slice(),
            b: &b,
            lo: &lo,
            hi: &hi,
        };
        assert!(
            BoxLsq::new(n + 6, n)
                .solve(&problem, &mut x, 1000)
                .converged
        );
        let weighted: f64 = x.iter().map(|f| f * f).sum();
        assert!(
            (weighted - effort).abs() < 1e-4 * effort,
            "{weighted} vs {effort}"
        );
    }

    /// The jointless BlueROV2-style robot: four vertical thrusters along -z, so heave is four
    /// thrusters at a limit and a unit heave costs 4 x (1/4)^2.
    #[test]
    fn jointless_heave_by_hand() {
        let robot = robot("bluerov2-heavy.toml");
        let grid = Grid::new(&robot, DEFAULT_STEP_DEG, MAX_GRID_POINTS).expect("grid");
        assert_eq!(grid.len(), 1);
        let map =
            compute(&robot, grid, DEFAULT_REGION_FACTOR, ControlledDofs::ALL, 1).expect("map");
        let p = &map.points[0];
        let (lo, hi) = (
            robot.thruster_model(0).min_thrust_n(),
            robot.thruster_model(0).max_thrust_n(),
        );
        assert!((p.max[4] - 4.0 * -lo).abs() < 1e-6, "down: {}", p.max[4]);
        assert!((p.max[5] - 4.0 * hi).abs() < 1e-6, "up: {}", p.max[5]);
        for s in [4, 5] {
            assert!((p.effort_n2[s].unwrap() - 0.25).abs() < 1e-12);
        }
    }

    #[test]
    fn grid_values_and_limits() {
        let karst = robot("karst.toml");
        let grid = Grid::new(&karst, 1.0, MAX_GRID_POINTS).expect("grid");
        assert_eq!(grid.len(), 46 * 46);
        assert_eq!(grid.axes[0].values_deg.first(), Some(&45.0));
        assert_eq!(grid.axes[1].values_deg.last(), Some(&90.0));
        // The last joint varies fastest.
        assert_eq!(grid.alpha_deg(1), vec![45.0, 46.0]);
        assert_eq!(grid.alpha_deg(46), vec![46.0, 45.0]);
        assert_eq!(grid.indices(46 * 46 - 1), vec![45, 45]);
        // A step that does not land on the upper limit still ends there.
        let grid = Grid::new(&karst, 10.0, MAX_GRID_POINTS).expect("grid");
        assert_eq!(
            grid.axes[0].values_deg,
            vec![45.0, 55.0, 65.0, 75.0, 85.0, 90.0]
        );
        let grid = Grid::new(&karst, 0.1, 1_000_000).expect("grid");
        assert_eq!(grid.axes[0].values_deg.len(), 451);
        assert_eq!(grid.axes[0].values_deg[7], 45.7);
        assert_eq!(grid.axes[0].values_deg[450], 90.0);
        // A step wider than the range: both limits only.
        let grid = Grid::new(&karst, 100.0, MAX_GRID_POINTS).expect("grid");
        assert_eq!(grid.axes[1].values_deg, vec![45.0, 90.0]);
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(
                matches!(
                    Grid::new(&karst, bad, MAX_GRID_POINTS),
                    Err(SimError::MapStep { .. })
                ),
                "{bad}"
            );
        }
        for tiny in [0.01, 1e-300, f64::MIN_POSITIVE] {
            let e = Grid::new(&karst, tiny, MAX_GRID_POINTS).unwrap_err();
            assert!(matches!(e, SimError::MapTooLarge { .. }), "{tiny}: {e}");
        }
        assert_eq!(
            Grid::default_step_deg(&karst, MAX_GRID_POINTS),
            DEFAULT_STEP_DEG
        );
    }

    /// karst with a third joint carrying thruster 7 (same hinge): 46^3 points at 1 deg fit
    /// a limit of 100000, not of 50000; the default step then grows to 2 deg.
    #[test]
    fn default_step_of_more_joints() {
        let karst = robot("karst.toml");
        let mut joints = karst.joints().to_vec();
        joints.push(Joint {
            name: "alpha_X".into(),
            ..joints[1].clone()
        });
        let mut mounts = karst.mounts().to_vec();
        mounts[6] = mounts[6].with_joint(2).expect("on a joint");
        let three =
            Robot::new("three", joints, mounts, karst.thruster_models().to_vec()).expect("robot");
        assert_eq!(Grid::default_step_deg(&three, 100_000), 1.0);
        assert_eq!(Grid::default_step_deg(&three, 50_000), 2.0);
        assert_eq!(
            Grid::new(&three, 2.0, 50_000).expect("grid").len(),
            24 * 24 * 24
        );
    }

    fn hand_made(efforts: [Option<f64>; 12]) -> PointValues {
        PointValues {
            min_singular_value: 1.0,
            max: [1.0; 12],
            effort_n2: efforts,
        }
    }

    #[test]
    fn regions_follow_the_documented_rule() {
        // Point 0: surge at its best (1), sway/heave 2x worse on every axis, no roll.
        // Point 1: surge 1.5x, sway/heave at its best, rotation at its best.
        let mut e0 = [Some(2.0); 12];
        e0[0] = Some(1.0);
        e0[1] = Some(1.0);
        e0[6] = None;
        let mut e1 = [Some(1.0); 12];
        e1[0] = Some(1.5);
        e1[1] = Some(1.5);
        let regions = Regions::new(&[hand_made(e0), hand_made(e1)], 1.25);
        assert_eq!(regions.axis_best_n2[0], Some(1.0));
        assert_eq!(regions.axis_best_n2[6], Some(1.0));
        assert_eq!(regions.score[0], [Some(1.0), Some(2.0), None]);
        assert_eq!(regions.score[1], [Some(1.5), Some(1.0), Some(1.0)]);
        assert_eq!(regions.within_factor(0), [true, false, false]);
        assert_eq!(regions.within_factor(1), [false, true, true]);
        assert_eq!(regions.best[0], Some((1.0, 0)));
        assert_eq!(regions.best[2], Some((1.0, 1)));
        // Ties go to the first class in order.
        assert_eq!(
            regions.label,
            vec![Some(DemandClass::Surge), Some(DemandClass::SwayHeave)]
        );
        assert!(check_region_factor(0.99).is_err() && check_region_factor(f64::NAN).is_err());
    }
}
