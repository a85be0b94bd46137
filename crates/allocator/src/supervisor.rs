//! The configuration supervisor: which basin of the joint box the predictor works in.
//!
//! The one-iteration SQP (the predictor) is local: from the singular start or after a change
//! of demand it can stall or settle in a poor basin. The supervisor looks at the whole joint
//! box through a map made once in [`Supervisor::new`]: at every point `g` of a grid over the
//! box, the matrix
//!
//! `P_g = (A_g W_F^-2 A_g^T + W_B^-2)^-1`,
//!
//! for which `w^T P_g w` is the exact optimum of the corrector's eq. (15) at those angles
//! when no thrust is at a limit (`min_F ||W_F F||^2 + ||W_B (A F - w)||^2` is the
//! regularised least-norm problem; it is a lower bound of eq. (15) with limits). It prices
//! the demand *regime* rather than one sample: with `Sigma` an exponentially weighted second
//! moment of the demand (window `demand_window_s`, outliers beyond `outlier_gate` RMS
//! clipped, so a 0.1 s pulse barely moves it), the expected cost per second at `g` is
//! `tr(P_g Sigma)`, 21 multiply-adds per grid point.
//!
//! Each sample scans `scan_points_per_step` grid points (the whole map on the first sample);
//! after a full sweep it compares the best point with the current angles (`P` there from a
//! 6 x 6 Cholesky factorisation). It moves the target when, over `horizon_s`, the saving
//! beats the cost of getting there (the joints travel at their rate limits; the cost along
//! the way is sampled on the map) by more than `hysteresis` of the cost of staying, and the
//! move still pays once both ends are priced by the exact corrector (thrust limits) at the
//! mean demand. While the joints travel, the allocator moves them toward the target at the
//! rate limit; then the predictor refines within `basin_radius_deg` of the target.
//!
//! # The basin search
//! The map's price is a bound, and the best grid point's basin need not hold the best
//! configuration (thrust limits, a basin's optimum between grid points). In a regime held
//! for `demand_window_s` the allocator's basin search (`basin_search`) runs the paper's
//! local scheme from spread starts at the window's mean demand; [`Supervisor::decide_search`]
//! prices each end for the horizon (its exact value plus the limit-free price there of the
//! demand's spread over `search_horizon_s`) and moves the target to the end that saves most
//! over `search_horizon_s` after the travel. Until the regime changes, the map then moves
//! the joints only where the demand is unmet, and every predictor step is taken; with
//! redundant thrusters the joints hold at the end while the demand is met.
//!
//! # The `electrical` objective
//! Watts are not a quadratic form: the T200's power floor (0.8 W per working thruster up to
//! about 1 N) makes the best configuration the one where the fewest thrusters work, which
//! `tr(P_g Sigma)` cannot see. The effort prices above still take the joints out of the
//! singular corner and through changes of regime. Once a regime has held for `horizon_s`
//! the joints hold wherever the demand is met (the predictor's gradient is that of
//! `||F||^2`, not of watts), and once they have not travelled for as long either, the
//! supervisor runs a *pass*: the allocator prices `electrical_points_per_step` map points
//! per sample by the exact electrical allocation (dead zone and table power) of the
//! window's mean demand. With the pass complete and `horizon_s` held, the value measured
//! where the joints stand replaces the price there (if they stand on a map point), and the
//! supervisor moves to the point of least expected value (ties within `hysteresis` go to
//! the lower effort price) when the saving over `horizon_s` pays for the travel; the next
//! pass waits another `horizon_s`. A mean demand can hide samples whose small components
//! fall in a configuration's dead zone: what a move's target turned out to cost beyond its
//! price is learnt and added to every price of the regime, and the measured value stays
//! with that point, so a poor trial is left and not repeated.
//!
//! # Memory
//! [`Supervisor::new`] allocates the map and every buffer; the rest allocates nothing.

use nalgebra::{Matrix6, SymmetricEigen, Vector6, U6};
use rauv_geometry::{ColumnDerivatives, Joint, Robot};

use crate::allocator::EIGEN_MAX_ITERATIONS;
use crate::corrector::Corrector;
use crate::error::ConfigError;
use crate::faults::Faults;
use crate::settings::{Objective, Settings, SupervisorSettings};

/// Rows of a wrench.
const WRENCH: usize = 6;
/// Entries of a packed symmetric 6 x 6 matrix (upper triangle, row by row).
const PACKED: usize = 21;
/// The window's weight after one time constant of samples, `1 - 1/e`.
const WINDOW_FILLED: f64 = 1.0 - 1.0 / std::f64::consts::E;
/// Positions of the diagonal entries in the packed order.
const DIAGONAL: [usize; WRENCH] = [0, 6, 11, 15, 18, 20];
/// `W_B^-2` the map gives a row not controlled (`Settings::controlled_dofs`): its entry of
/// `P = (A W_F^-2 A^T + W_B^-2)^-1` is then 1e-200, so neither its demand (zero) nor the
/// direction floor on it (which keeps `Sigma` positive definite) costs anything: the
/// residual of a row not allocated costs nothing. (With the row's own `W_B^-2`, 1e-10 by
/// default, the floor alone would cost 1e10 per unit at every configuration.)
const UNCONTROLLED_INV_WRENCH_SQ: f64 = 1e200;
/// Fractions of the travel time at which the cost along the way is sampled (with both ends,
/// five samples of a path that takes at most a few seconds).
const PATH_FRACTIONS: [f64; 3] = [0.25, 0.5, 0.75];

/// Map prices this close (relative) are the same configuration's: rounding of the Gram
/// sums leaves twins about 1e-15 apart, real differences are far above it.
const TIE: f64 = 1e-9;

/// A grid over the joint box and `P_g` at every point.
#[derive(Clone, Debug)]
struct ConfigurationMap {
    /// Grid values of each joint (rad), increasing.
    axes: Vec<Vec<f64>>,
    /// Angles of every point, `joints` per point, the last joint varying fastest.
    points: Vec<f64>,
    /// `P_g` of every point, packed, off-diagonal entries doubled so that
    /// `tr(P Sigma)` is a plain dot product with packed `Sigma`.
    prices: Vec<[f64; PACKED]>,
    /// `tr(P_g)` of every point: the price of the direction floor.
    traces: Vec<f64>,
    /// Per joint: it has no limits, so its axis spans one turn and angles a whole turn
    /// apart are the same point.
    continuous: Vec<bool>,
}

impl ConfigurationMap {
    /// Grid value `p` of joint `j` as a target for the joint at `a`: the turn of it nearest
    /// `a` on a joint without limits (the short way), `p` itself otherwise.
    fn target_angle(&self, j: usize, p: f64, a: f64) -> f64 {
        if self.continuous[j] {
            nearest_turn(p, a)
        } else {
            p
        }
    }

    /// The angles `point` as targets for joints at `alpha`
    /// ([`ConfigurationMap::target_angle`]), into `out`.
    fn targets(&self, point: &[f64], alpha: &[f64], out: &mut [f64]) {
        for (j, (o, (&p, &a))) in out.iter_mut().zip(point.iter().zip(alpha)).enumerate() {
            *o = self.target_angle(j, p, a);
        }
    }

    /// Point `k` as targets for joints at `alpha`, into `out`.
    fn target_angles(&self, k: usize, alpha: &[f64], out: &mut [f64]) {
        let nj = alpha.len();
        self.targets(&self.points[k * nj..(k + 1) * nj], alpha, out);
    }

    /// The time (s) joints at `alpha` moving at `rate_rad_s` take to reach point `k` (as
    /// [`ConfigurationMap::target_angle`]).
    fn travel_s(&self, k: usize, alpha: &[f64], rate_rad_s: &[f64]) -> f64 {
        let nj = alpha.len();
        let point = self.points[k * nj..(k + 1) * nj].iter().enumerate();
        let targets = point.map(|(j, &p)| self.target_angle(j, p, alpha[j]));
        travel_time(targets, alpha, rate_rad_s)
    }
}

/// The time (s) joints at `alpha` moving at `rate_rad_s` take to reach `targets`.
fn travel_time(targets: impl Iterator<Item = f64>, alpha: &[f64], rate_rad_s: &[f64]) -> f64 {
    (targets.zip(alpha).zip(rate_rad_s))
        .map(|((t, a), rate)| (t - a).abs() / rate)
        .fold(0.0, f64::max)
}

/// The `(row, column)` of each entry of a packed symmetric 6 x 6 matrix: its upper
/// triangle, row by row.
fn packed_entries() -> impl Iterator<Item = (usize, usize)> {
    (0..WRENCH).flat_map(|i| (i..WRENCH).map(move |j| (i, j)))
}

/// Packs a symmetric matrix, its off-diagonal entries times `off_diagonal` (2 for `P`, so
/// that `tr(P Sigma)` is a plain dot product with `Sigma` packed with 1).
fn pack(m: &Matrix6<f64>, off_diagonal: f64) -> [f64; PACKED] {
    let mut out = [0.0; PACKED];
    for (slot, (i, j)) in out.iter_mut().zip(packed_entries()) {
        *slot = if i == j {
            m[(i, j)]
        } else {
            off_diagonal * m[(i, j)]
        };
    }
    out
}

/// The regime's cost from `tr(P Sigma)` with the direction floor included (`floor` per
/// direction) and `tr(P)`: the floor's part capped at `cap`.
fn capped_floor(with_floor: f64, inverse_trace: f64, floor: f64, cap: f64) -> f64 {
    let floor_cost = floor * inverse_trace;
    with_floor - floor_cost + floor_cost.min(cap)
}

/// The symmetric matrix of a packed (not doubled) upper triangle.
fn unpack(packed: &[f64; PACKED]) -> Matrix6<f64> {
    let mut m = Matrix6::zeros();
    for (&value, (i, j)) in packed.iter().zip(packed_entries()) {
        m[(i, j)] = value;
        m[(j, i)] = value;
    }
    m
}

/// `sum a_k b_k`, in three independent partial sums of seven terms: the map scan is this
/// dot product for every grid point, and a single running sum would wait on each add.
fn dot(a: &[f64; PACKED], b: &[f64; PACKED]) -> f64 {
    let mut partial = [0.0; 3];
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        partial[k % 3] += x * y;
    }
    partial[0] + partial[1] + partial[2]
}

/// The grid values of one joint: `step` apart from `min` to `max`, both included, at most
/// `count` of them (evenly spread when the step would give more); a fixed range gives one.
fn joint_axis(min: f64, max: f64, step: f64, count: usize) -> Vec<f64> {
    // In floating point, and capped before the conversion: a tiny step cannot overflow.
    let by_step = ((max - min) / step).ceil().min(count as f64) as usize + 1;
    let n = by_step.min(count).max(1);
    if n == 1 || max <= min {
        return vec![0.5 * (min + max)];
    }
    // Clamped, and the last point `max` itself: a joint moving toward a grid point is
    // clamped to its limits, and must be able to arrive exactly.
    (0..n)
        .map(|k| {
            if k == n - 1 {
                max
            } else {
                (min + (max - min) * k as f64 / (n - 1) as f64).clamp(min, max)
            }
        })
        .collect()
}

/// The grid values of a joint without limits over the turn from `start` (rad): `step`
/// apart, at most `count` of them, evenly spread over the turn with `start + 2 pi` left
/// out (it is `start` again).
fn periodic_axis(start: f64, step: f64, count: usize) -> Vec<f64> {
    let turn = std::f64::consts::TAU;
    let n = ((turn / step).ceil().min(count as f64) as usize).clamp(1, count.max(1));
    (0..n).map(|k| start + turn * k as f64 / n as f64).collect()
}

/// `angle` moved by whole turns to the copy nearest `near` (rad).
fn nearest_turn(angle: f64, near: f64) -> f64 {
    let turn = std::f64::consts::TAU;
    angle + turn * ((near - angle) / turn).round()
}

/// The direction floor's axis scales from the robot's reach (the most it makes along each
/// axis at any grid point with every thruster at full thrust): forces in N; torques as
/// forces at the robot's arm, its torque reach over its force reach, or at least
/// [`FLOOR_MIN_ARM_M`]. Without an arm the floor's share of the demand's power would be
/// counted in N and N m alike, and the yaw moments of a 76 m vessel (40 m arms) would
/// price each of its force directions as if tens of kN were asked of it (held demands on
/// the MSS supply vessel: 13 % within 1 % of the best configuration, 96 % with its arm).
fn floor_axis_scale(reach: &Vector6<f64>) -> Vector6<f64> {
    let force = reach.fixed_rows::<3>(0).max();
    let torque = reach.fixed_rows::<3>(3).max();
    let arm = if force > 0.0 && torque > 0.0 {
        torque / force
    } else {
        FLOOR_MIN_ARM_M
    };
    let arm = arm.max(FLOOR_MIN_ARM_M);
    Vector6::new(1.0, 1.0, 1.0, arm, arm, arm)
}

/// The shortest arm (m) the direction floor prices torques at. On the shipped robots (arms
/// below a metre) the floor stays in N and N m: pricing karst's torques at its own, shorter
/// arm shrinks their floor, and the ellipse's `dynamic` case then drifts toward the
/// singular corner the floor keeps it from (648 instead of 602 N^2 s, measured).
const FLOOR_MIN_ARM_M: f64 = 1.0;

/// The largest `k` with `k^joints <= cap` (at least 1): grid points per joint.
pub(crate) fn points_per_joint(cap: usize, joints: usize) -> usize {
    if joints == 0 {
        // No joints: the map is one point whatever the cap.
        return 1;
    }
    let fits = |k: usize| {
        (0..joints)
            .try_fold(1usize, |p, _| p.checked_mul(k))
            .is_some_and(|p| p <= cap)
    };
    let mut k = 1;
    while fits(k + 1) {
        k += 1;
    }
    k
}

/// Regularised Gram matrix `A W_F^-2 A^T + W_B^-2` from the columns of A (`inv_wrench_sq`
/// all zero for `A W_F^-2 A^T` alone): its lower triangle and diagonal, the part that
/// nalgebra's Cholesky factorisation and symmetric eigen-solver read; the upper triangle
/// is zero. Each entry gets the terms `(W_F^-2 c_j) c_i` in column order, as
/// `Matrix::ger` adds them; `inv_thrust_sq` is each column's own `W_F^-2`.
pub(crate) fn regularised_gram(
    columns: impl Iterator<Item = Vector6<f64>>,
    inv_thrust_sq: impl Iterator<Item = f64>,
    inv_wrench_sq: &[f64; 6],
) -> Matrix6<f64> {
    let mut g = Matrix6::from_diagonal(&Vector6::from_column_slice(inv_wrench_sq));
    for (c, inv_thrust_sq) in columns.zip(inv_thrust_sq) {
        for j in 0..WRENCH {
            let scaled = inv_thrust_sq * c[j];
            for i in j..WRENCH {
                g[(i, j)] += scaled * c[i];
            }
        }
    }
    g
}

/// [`regularised_gram`] of the columns of a [`ColumnDerivatives`] slice.
fn gram(
    columns: &[ColumnDerivatives],
    inv_thrust_sq: &[f64],
    inv_wrench_sq: &[f64; 6],
) -> Matrix6<f64> {
    regularised_gram(
        columns.iter().map(|c| c.column),
        inv_thrust_sq.iter().copied(),
        inv_wrench_sq,
    )
}

/// `P = gram^-1`, packed and doubled (for the map); `None` if the factorisation fails
/// (only for non-finite input: the Gram matrix is at least `W_B^-2 > 0`).
fn price(gram: Matrix6<f64>) -> Option<[f64; PACKED]> {
    let inverse = gram.cholesky()?.inverse();
    Some(pack(&inverse, 2.0))
}

/// The lower Cholesky factor `L` of the Gram matrix at some angles (`G = L L^T`), and
/// `tr(S G^-1 S) = ||L^-1 S||_F^2` for the axis scales `S` (the price of the direction
/// floor): prices demands there without forming `P = G^-1`.
#[derive(Clone, Copy, Debug)]
struct Factor {
    lower: Matrix6<f64>,
    inverse_trace: f64,
}

impl Factor {
    fn new(gram: Matrix6<f64>, axis_scale: &Vector6<f64>) -> Option<Self> {
        let lower = gram.cholesky()?.unpack();
        let inverse_trace = lower
            .solve_lower_triangular(&Matrix6::from_diagonal(axis_scale))?
            .norm_squared();
        Some(Self {
            lower,
            inverse_trace,
        })
    }

    /// `tr(G^-1 Sigma) = ||L^-1 R||_F^2` for `Sigma = R R^T` (R lower triangular).
    fn expected(&self, sigma_factor: &Matrix6<f64>) -> f64 {
        self.lower
            .solve_lower_triangular(sigma_factor)
            .map_or(f64::INFINITY, |x| x.norm_squared())
    }

    /// `m^T G^-1 m = ||L^-1 m||^2`.
    fn quadratic(&self, m: &Vector6<f64>) -> f64 {
        self.lower
            .solve_lower_triangular(m)
            .map_or(f64::INFINITY, |x| x.norm_squared())
    }
}

/// Exponentially weighted mean and second moment of the demand.
#[derive(Clone, Debug)]
struct DemandWindow {
    /// Weight kept per sample, `exp(-dt / window)`.
    decay: f64,
    /// Demands larger than this many times the RMS so far are scaled down to it.
    gate: f64,
    /// Sum of the weights so far (the estimates are divided by it: unbiased from sample 1).
    weight: f64,
    mean: Vector6<f64>,
    second: Matrix6<f64>,
    /// The sample time (s), and how long the demand has stayed within `steady_tolerance`
    /// of the window's RMS from its mean (s): the age of the regime.
    dt_s: f64,
    steady_tolerance: f64,
    steady_s: f64,
}

impl DemandWindow {
    /// An empty window of time constant `window_s` at sample time `dt_s`.
    fn new(window_s: f64, dt_s: f64, gate: f64, steady_tolerance: f64) -> Self {
        Self {
            decay: (-dt_s / window_s).exp(),
            gate,
            weight: 0.0,
            mean: Vector6::zeros(),
            second: Matrix6::zeros(),
            dt_s,
            steady_tolerance,
            steady_s: 0.0,
        }
    }

    fn clear(&mut self) {
        self.weight = 0.0;
        self.mean = Vector6::zeros();
        self.second = Matrix6::zeros();
        self.steady_s = 0.0;
    }

    fn observe(&mut self, w: &Vector6<f64>) {
        let mut w = *w;
        // Gated against the RMS once the window holds one time constant, and never down to
        // zero: a robot at rest (zero demand) must not close the window for good.
        let rms = self.rms();
        let norm = w.norm();
        let steady = (w - self.mean()).norm() <= self.steady_tolerance * rms;
        self.steady_s = if steady {
            self.steady_s + self.dt_s
        } else {
            0.0
        };
        if self.weight >= WINDOW_FILLED && rms > 0.0 && norm > self.gate * rms {
            w *= self.gate * rms / norm;
        }
        let keep = self.decay;
        self.weight = keep * self.weight + (1.0 - keep);
        self.mean = keep * self.mean + (1.0 - keep) * w;
        self.second.ger(1.0 - keep, &w, &w, keep);
    }

    /// The RMS demand (0 before any).
    fn rms(&self) -> f64 {
        if self.weight > 0.0 {
            (self.second.trace() / self.weight).sqrt()
        } else {
            0.0
        }
    }

    /// The mean demand.
    fn mean(&self) -> Vector6<f64> {
        if self.weight > 0.0 {
            self.mean / self.weight
        } else {
            Vector6::zeros()
        }
    }

    /// The covariance of the demand about its mean.
    fn covariance(&self) -> Matrix6<f64> {
        if self.weight > 0.0 {
            let m = self.mean();
            self.second / self.weight - m * m.transpose()
        } else {
            Matrix6::zeros()
        }
    }

    /// The second moment, packed.
    fn second_packed(&self) -> [f64; PACKED] {
        if self.weight > 0.0 {
            pack(&(self.second / self.weight), 1.0)
        } else {
            [0.0; PACKED]
        }
    }
}

/// What the supervisor decided for this sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Plan {
    /// The joints travel toward [`Supervisor::target`] at their rate limits.
    Travel,
    /// The predictor refines within [`Supervisor::basin`] of the target.
    Refine,
    /// The joints stay where they are while the demand is met: with the `electrical`
    /// objective in a long regime (its prices, not the predictor's effort gradient, choose
    /// the angles then), and at the end of a basin search's move with redundant thrusters
    /// ([`Supervisor::holds_searched_end`]).
    Hold,
}

/// A regime the basin search works for ([`Supervisor::follow_searched_regime`]).
#[derive(Clone, Copy, Debug)]
struct SearchedRegime {
    /// The window's mean when it began: the demand searched for.
    demand: Vector6<f64>,
    /// How long (s) the demand has held, from the start of its steady stretch.
    age_s: f64,
    /// Its age when the search last decided (`None` before the first decision).
    decided_at_s: Option<f64>,
    /// The search moved the joints, and no other move has followed.
    moved: bool,
}

/// Whether the basin search runs this sample ([`Supervisor::search_gate`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum SearchGate {
    /// No search: the regime is new (a search of the last one is forgotten).
    Stop,
    /// The joints travel, or the last decision is recent: the search waits.
    Wait,
    /// Search for this demand.
    Go(Vector6<f64>),
}

/// The `electrical` objective's state (see the module docs).
#[derive(Clone, Debug)]
struct Electrical {
    /// Exact electrical value (table power plus wrench error, W) of map points
    /// `0..priced` at `demand`, the window's mean when the pass began (`None` before).
    values: Vec<f64>,
    priced: usize,
    demand: Option<Vector6<f64>>,
    /// The allocator's value in the samples held ([`Plan::Hold`]) since the joints last
    /// moved: their sum and count.
    held_sum: f64,
    held_samples: usize,
    /// The map point of the last move's target and its price, until the value there is
    /// measured.
    trial: Option<(usize, f64)>,
    /// By how much (W) this regime's prices proved too low: the largest measured minus
    /// priced value of a move's target. It is added to every price of the regime.
    optimism: f64,
    /// The value measured this regime where the joints held, per map point (nearest to
    /// the angles held; NaN where they have not): it replaces the price there.
    measured: Vec<f64>,
    /// Something was learnt this regime (`optimism` or `measured`).
    learnt: bool,
}

impl Electrical {
    /// A new pass: nothing priced.
    fn clear_pass(&mut self) {
        self.priced = 0;
        self.demand = None;
    }

    /// A new regime: no pass, nothing learnt.
    fn clear_regime(&mut self) {
        self.clear_pass();
        self.trial = None;
        if self.learnt {
            self.optimism = 0.0;
            self.measured.fill(f64::NAN);
            self.learnt = false;
        }
    }

    /// What a move to map point `k` is expected to cost there (W).
    fn expected(&self, k: usize) -> f64 {
        let measured = self.measured[k];
        if measured.is_nan() {
            self.values[k] + self.optimism
        } else {
            measured
        }
    }

    /// The joints moved: nothing measured where they are.
    fn clear_held(&mut self) {
        (self.held_sum, self.held_samples) = (0.0, 0);
    }
}

/// The configuration supervisor (see the module docs).
#[derive(Clone, Debug)]
pub(crate) struct Supervisor {
    settings: SupervisorSettings,
    map: ConfigurationMap,
    window: DemandWindow,
    /// The demand over `search_horizon_s`: its spread about the mean is what the basin
    /// search expects of the demand over the horizon it weighs a move over.
    history: DemandWindow,
    /// Second moment of this sample (with the direction floor), packed for the map, and
    /// its lower Cholesky factor (positive definite with a positive floor; the zero matrix
    /// before any demand).
    sigma: [f64; PACKED],
    sigma_factor: Matrix6<f64>,
    /// `sigma_factor` is that of this sample's `sigma`: it is factored only when a cost at
    /// off-grid angles is needed (a refined step, a decision), not in every sample.
    sigma_factored: bool,
    /// The direction floor's demand power per direction in units of the axis scales, and
    /// the most it may cost.
    floor_power: f64,
    floor_cap: f64,
    /// The units the direction floor shares the demand's power in: 1 on the force axes,
    /// the robot's arm on the torque axes ([`floor_axis_scale`]).
    axis_scale: Vector6<f64>,
    /// Next grid point to scan, and the best of the sweep so far (index, cost).
    cursor: usize,
    best: Option<(usize, f64)>,
    /// The whole map is scanned on the first sample after `new`/`reset`.
    first_sweep: bool,
    target: Vec<f64>,
    travelling: bool,
    /// The regime the basin search works for (see `basin_search`), once one has held.
    searched: Option<SearchedRegime>,
    /// How long (s) the joints have not travelled, nor the electrical configuration been
    /// decided: an electrical pass starts once this reaches `horizon_s`.
    still_s: f64,
    /// `P` at the current angles, once computed (kept while the angles only move through
    /// [`Supervisor::accepts`]).
    here: Option<Factor>,
    rate_rad_s: Vec<f64>,
    /// Per joint: the most it moves in one sample (rad) and its limits, as the allocator
    /// moves it while travelling ([`travel_step`]).
    step_limit_rad: Vec<f64>,
    joint_box_rad: Vec<[f64; 2]>,
    /// Per thruster, `W_F^-2`.
    inv_thrust_sq: Vec<f64>,
    inv_wrench_sq: [f64; WRENCH],
    // Exact check at the mean demand.
    corrector: Corrector,
    a: Vec<f64>,
    forces: Vec<f64>,
    /// The faults the map was last priced for (thrusters out, thrust boxes).
    faults: Faults,
    max_iterations: usize,
    /// While travelling the corrector pays at most this per unit of wrench (see
    /// `Allocator`), so the cost along the way is at most it times the RMS demand.
    multiplier_limit: f64,
    // Scratch.
    probe: Vec<f64>,
    candidate: Vec<f64>,
    columns: Vec<ColumnDerivatives>,
    /// With the `electrical` objective (`None` with `effort`).
    electrical: Option<Electrical>,
    /// Tests only: price every sweep, the reference the skipped sweeps are checked against,
    /// and the best point of the last sweep that ended with the joints not travelling.
    #[cfg(test)]
    price_every_sweep: bool,
    #[cfg(test)]
    usable_best: Option<(usize, f64)>,
}

impl Supervisor {
    /// Builds the map over the robot's joint box (validated settings) and starts at `alpha`.
    /// # Errors
    /// [`ConfigError::InvalidSetting`] naming `wrench_weights` when the weights are so
    /// extreme against `thrust_weight` that a grid point's Gram matrix is not positive
    /// definite in floating point (W_B^-2 underflows beside A W_F^-2 A^T).
    pub(crate) fn new(
        robot: &Robot,
        settings: &Settings,
        thrust_weights: &[f64],
        dt_s: f64,
        multiplier_limit: f64,
        alpha: &[f64],
    ) -> Result<Self, ConfigError> {
        let s = settings.supervisor.clone();
        let nj = robot.joint_count();
        let n = robot.thruster_count();
        let per_joint = points_per_joint(s.max_map_points, nj);
        let step = s.map_step_deg.to_radians();
        let axes: Vec<Vec<f64>> = robot
            .joints()
            .iter()
            .map(|j| {
                if j.is_continuous() {
                    periodic_axis(j.span_rad()[0], step, per_joint)
                } else {
                    joint_axis(j.min_rad, j.max_rad, step, per_joint)
                }
            })
            .collect();
        let continuous = robot.joints().iter().map(Joint::is_continuous).collect();
        let count: usize = axes.iter().map(Vec::len).product();
        let inv_thrust_sq: Vec<f64> = thrust_weights.iter().map(|w| w.powi(-2)).collect();
        let rows = settings.controlled_dofs.rows();
        let mut inv_wrench_sq = settings.wrench_weights.map(|w| w.powi(-2));
        for (inv, _) in inv_wrench_sq.iter_mut().zip(rows).filter(|(_, c)| !c) {
            *inv = UNCONTROLLED_INV_WRENCH_SQ;
        }
        let columns: Vec<ColumnDerivatives> = (0..n).map(|i| robot.column(i, alpha)).collect();
        let probe = vec![0.0; nj];
        let faults = Faults::new(robot, settings.controlled_dofs);
        let mut supervisor = Self {
            window: DemandWindow::new(s.demand_window_s, dt_s, s.outlier_gate, s.steady_tolerance),
            // Ungated: with the default horizon the gate would engage only after a day,
            // silently; a pulse in the spread costs its share of a whole mission.
            history: DemandWindow::new(s.search_horizon_s, dt_s, f64::INFINITY, s.steady_tolerance),
            map: ConfigurationMap {
                axes,
                points: vec![0.0; count * nj],
                prices: vec![[0.0; PACKED]; count],
                traces: vec![0.0; count],
                continuous,
            },
            sigma: [0.0; PACKED],
            sigma_factor: Matrix6::zeros(),
            sigma_factored: false,
            floor_power: 0.0,
            floor_cap: 0.0,
            axis_scale: Vector6::repeat(1.0),
            cursor: 0,
            best: None,
            first_sweep: true,
            target: alpha.to_vec(),
            travelling: false,
            searched: None,
            still_s: 0.0,
            here: None,
            rate_rad_s: robot.joints().iter().map(|j| j.rate_max_rad_s).collect(),
            step_limit_rad: robot
                .joints()
                .iter()
                .map(|j| j.rate_max_rad_s * dt_s)
                .collect(),
            joint_box_rad: robot
                .joints()
                .iter()
                .map(|j| [j.min_rad, j.max_rad])
                .collect(),
            inv_thrust_sq,
            inv_wrench_sq,
            corrector: Corrector::new(n, thrust_weights, &settings.wrench_weights),
            a: vec![0.0; WRENCH * n],
            forces: vec![0.0; n],
            faults: faults.clone(),
            max_iterations: settings.corrector_max_iterations,
            multiplier_limit,
            // Without joints there is no configuration to choose.
            electrical: (settings.objective == Objective::Electrical && nj > 0).then(|| {
                Electrical {
                    values: vec![f64::INFINITY; count],
                    priced: 0,
                    demand: None,
                    held_sum: 0.0,
                    held_samples: 0,
                    trial: None,
                    optimism: 0.0,
                    measured: vec![f64::NAN; count],
                    learnt: false,
                }
            }),
            candidate: probe.clone(),
            probe,
            columns,
            settings: s,
            #[cfg(test)]
            price_every_sweep: false,
            #[cfg(test)]
            usable_best: None,
        };
        if !supervisor.refit(robot, &faults, alpha) {
            return Err(ConfigError::InvalidSetting {
                name: "wrench_weights",
                value: settings
                    .wrench_weights
                    .iter()
                    .fold(0.0, |m: f64, w| m.max(*w)),
                reason: "too large against thrust_weight for the supervisor's map \
                         (A W_F^-2 A^T + W_B^-2 is singular in floating point)",
            });
        }
        Ok(supervisor)
    }

    /// Prices the map for the thrusters and joints `faults` leaves (a thruster out has no
    /// column; a stuck joint is at its angle at every grid point, so that a target there
    /// keeps it) and restarts at `alpha` with the demand statistics kept, so that the next
    /// sample's full sweep re-chooses the configuration for the regime. Allocates nothing.
    /// `false` when some grid point's Gram matrix does not factor (the map is then only
    /// partly priced and must be refitted for other faults before use).
    pub(crate) fn refit(&mut self, robot: &Robot, faults: &Faults, alpha: &[f64]) -> bool {
        let nj = alpha.len();
        self.faults.copy_from(faults);
        let mut reach = Vector6::zeros();
        for index in 0..self.map.prices.len() {
            grid_point(&self.map.axes, index, &mut self.probe);
            faults.pin_stuck(&mut self.probe);
            self.map.points[index * nj..(index + 1) * nj].copy_from_slice(&self.probe);
            faults.columns_into(robot, &self.probe, &mut self.columns);
            let Some(p) = price(gram(
                &self.columns,
                &self.inv_thrust_sq,
                &self.inv_wrench_sq,
            )) else {
                return false;
            };
            self.map.prices[index] = p;
            let made: Vector6<f64> = self
                .columns
                .iter()
                .zip(faults.thrust_lo.iter().zip(&faults.thrust_hi))
                .map(|(c, (lo, hi))| c.column.abs() * lo.abs().max(hi.abs()))
                .sum();
            reach = reach.sup(&made);
        }
        self.axis_scale = floor_axis_scale(&reach);
        for (trace, p) in self.map.traces.iter_mut().zip(&self.map.prices) {
            *trace = DIAGONAL
                .iter()
                .zip(self.axis_scale.iter())
                .map(|(&k, s)| s * s * p[k])
                .sum();
        }
        let (window, history) = (self.window.clone(), self.history.clone());
        self.reset(alpha);
        (self.window, self.history) = (window, history);
        true
    }

    /// Restarts at `alpha`: target there, demand statistics cleared, a full sweep next.
    pub(crate) fn reset(&mut self, alpha: &[f64]) {
        self.target.copy_from_slice(alpha);
        self.travelling = false;
        self.searched = None;
        self.still_s = 0.0;
        self.here = None;
        self.window.clear();
        self.history.clear();
        self.cursor = 0;
        self.best = None;
        self.first_sweep = true;
        if let Some(electrical) = &mut self.electrical {
            electrical.clear_regime();
            electrical.clear_held();
        }
        self.forces.fill(0.0);
        self.corrector.forget_active_set();
    }

    /// Number of grid points of the map.
    pub(crate) fn map_len(&self) -> usize {
        self.map.prices.len()
    }

    /// The target angles (rad).
    pub(crate) fn target(&self) -> &[f64] {
        &self.target
    }

    /// The box the predictor refines in around the target for joint `j` (rad): the basin
    /// radius, or the map's spacing on that joint where it is coarser (the map cannot
    /// tell basins apart any closer).
    pub(crate) fn basin(&self, j: usize) -> [f64; 2] {
        let axis = &self.map.axes[j];
        if axis.len() < 2 {
            // A map of one point on this joint tells no basins apart: the whole range.
            return [f64::NEG_INFINITY, f64::INFINITY];
        }
        let r = self
            .settings
            .basin_radius_deg
            .to_radians()
            .max(axis[1] - axis[0]);
        [self.target[j] - r, self.target[j] + r]
    }

    /// The angles moved outside [`Supervisor::accepts`] (a predictor step while the demand
    /// is unmet, a travel): the cached factor at the current angles is stale.
    pub(crate) fn angles_moved(&mut self) {
        self.here = None;
    }

    /// Takes in this sample's demand, scans its share of the map, and after a full sweep
    /// decides whether to move the target. `alpha` and `columns` are the current angles and
    /// the columns of A there. Returns what the joints do this sample; `true` in the second
    /// field when a move started this sample.
    pub(crate) fn plan(
        &mut self,
        robot: &Robot,
        wrench: &Vector6<f64>,
        demand_met: bool,
        alpha: &[f64],
        columns: &[ColumnDerivatives],
    ) -> (Plan, bool) {
        self.window.observe(wrench);
        self.history.observe(wrench);
        self.follow_searched_regime();
        let mut demand_met = demand_met;
        if self.travelling {
            let arrived = alpha.iter().zip(&self.target).all(|(a, t)| a == t);
            if arrived {
                self.travelling = false;
                // The last sample travelled: what it left unmet says nothing of here.
                demand_met = true;
            }
        }
        let len = self.map_len();
        let budget = if self.first_sweep {
            len
        } else {
            self.settings.scan_points_per_step.min(len)
        };
        let end = (self.cursor + budget).min(len);
        // A sweep that ends while the joints still travel is thrown away (no decision is
        // taken while travelling), so its points need not be priced; the cursor moves on
        // as if they were, and `sigma` is used only in samples that do not travel.
        let samples_left = (len - end).div_ceil(budget);
        let wasted = self.travelling && self.travelling_after(alpha, samples_left);
        #[cfg(test)]
        let wasted = wasted && !self.price_every_sweep;
        if !wasted {
            self.update_sigma();
            let (floor, cap) = (self.floor_power, self.floor_cap);
            let points = self.map.prices[self.cursor..end]
                .iter()
                .zip(&self.map.traces[self.cursor..end]);
            for (k, (price, trace)) in (self.cursor..end).zip(points) {
                let cost = capped_floor(dot(price, &self.sigma), *trace, floor, cap);
                let better = match self.best {
                    None => true,
                    // Configurations that differ by a reversible thruster turned half a
                    // turn have the same price (its column only changes sign): of such
                    // twins, the one the joints reach sooner.
                    Some((b, c)) if (cost - c).abs() <= TIE * c => {
                        self.map.travel_s(k, alpha, &self.rate_rad_s)
                            < self.map.travel_s(b, alpha, &self.rate_rad_s)
                    }
                    Some((_, c)) => cost < c,
                };
                if better {
                    self.best = Some((k, cost));
                }
            }
        }
        let swept = end == len;
        self.cursor = if swept { 0 } else { end };
        self.first_sweep = false;
        let mut moved = false;
        if swept {
            #[cfg(test)]
            if !self.travelling {
                self.usable_best = self.best;
            }
            // A move waits until the window holds one time constant of demand (a first
            // sample says little about the regime), unless the demand is not being met
            // here: then the joints must go where it can be.
            // With the `electrical` objective a long regime's configuration is its pass's
            // (`decide_electrical`): the map's effort prices then only take the joints to
            // where an unmet demand can be made.
            let settled = self.window.weight >= WINDOW_FILLED;
            let effort_moves = settled && !self.electrical_regime() && !self.in_searched_basin();
            if let Some((index, _)) = self.best.take() {
                if !self.travelling && (effort_moves || !demand_met) {
                    moved = self.consider(robot, index, alpha, columns);
                }
            }
        }
        self.still_s = if self.travelling {
            0.0
        } else {
            self.still_s + self.window.dt_s
        };
        // A pass decides for the regime it priced, never for the one that replaces it.
        if !moved && !self.travelling && self.electrical_regime() {
            moved = self.decide_electrical(alpha);
        }
        let regime = self.electrical_regime();
        let pricing = self.electrical_pricing();
        if let Some(electrical) = &mut self.electrical {
            if !regime {
                electrical.clear_regime();
            } else if !pricing {
                electrical.clear_pass();
            }
        }
        let plan = if self.travelling {
            // The angles move without `accepts`: price them afresh after the travel.
            self.here = None;
            Plan::Travel
        } else if (regime || self.holds_searched_end()) && demand_met {
            Plan::Hold
        } else {
            Plan::Refine
        };
        if let Some(electrical) = self.electrical.as_mut().filter(|_| plan != Plan::Hold) {
            electrical.clear_held();
        }
        (plan, moved)
    }

    /// With the `electrical` objective, whether the regime has held for `horizon_s`: then
    /// the electrical prices choose the configuration and the joints hold it while the
    /// demand is met.
    fn electrical_regime(&self) -> bool {
        self.electrical.is_some() && self.window.steady_s >= self.settings.horizon_s
    }

    /// Whether the map is priced (electrically) this sample: in a long regime, with the
    /// joints still for `horizon_s` too, so that the window's mean is the demand of the
    /// regime at these angles, not the transient of the last travel.
    fn electrical_pricing(&self) -> bool {
        self.electrical_regime() && self.still_s >= self.settings.horizon_s
    }

    /// With the `electrical` objective: the next map point to price (into `angles`) and the
    /// demand to price it at. `None` when there is none this sample: the regime is not
    /// long or the joints have not been still for `horizon_s` (see
    /// [`Supervisor::electrical_pricing`]), or the pass is complete.
    pub(crate) fn electrical_probe(
        &mut self,
        alpha: &[f64],
        angles: &mut [f64],
    ) -> Option<Vector6<f64>> {
        let pricing = self.electrical_pricing();
        let electrical = self.electrical.as_mut()?;
        if !pricing {
            return None;
        }
        if electrical.priced == electrical.values.len() {
            return None;
        }
        let demand = *electrical.demand.get_or_insert_with(|| self.window.mean());
        self.map.target_angles(electrical.priced, alpha, angles);
        Some(demand)
    }

    /// The value (W) of the map point [`Supervisor::electrical_probe`] gave last.
    pub(crate) fn record_electrical(&mut self, value: f64) {
        if let Some(electrical) = &mut self.electrical {
            electrical.values[electrical.priced] = value;
            electrical.priced += 1;
        }
    }

    /// With the `electrical` objective: the allocator's value (W) in a sample whose plan
    /// was [`Plan::Hold`].
    pub(crate) fn record_held(&mut self, value: f64) {
        if let Some(electrical) = &mut self.electrical {
            electrical.held_sum += value;
            electrical.held_samples += 1;
        }
    }

    /// Once a pass is complete and the joints have held for `horizon_s`: what the last
    /// move's target measured teaches about the prices (`optimism`), then a move to the
    /// cheapest map point if it pays (as [`Supervisor::consider`]) against the value
    /// measured where the joints hold. Starts the next pass. `true` when the target moved.
    fn decide_electrical(&mut self, alpha: &[f64]) -> bool {
        let dt_s = self.window.dt_s;
        let horizon_s = self.settings.horizon_s;
        // A measurement belongs to a map point only where the joints stand on it: the
        // predictor may have held them elsewhere (and its value there, say with a demand
        // left unmet, says nothing of the point's).
        let here = nearest(&self.map, alpha);
        self.map.target_angles(here, alpha, &mut self.probe);
        let on_point = self.probe == alpha;
        let Some(electrical) = &mut self.electrical else {
            return false;
        };
        let held_s = electrical.held_samples as f64 * dt_s;
        if electrical.priced < electrical.values.len() || held_s < horizon_s {
            return false;
        }
        let stay = electrical.held_sum / electrical.held_samples as f64;
        if let Some((target, priced)) = electrical.trial.take() {
            if on_point && target == here {
                electrical.optimism = electrical.optimism.max(stay - priced);
            }
        }
        electrical.clear_pass();
        electrical.clear_held();
        if on_point {
            electrical.measured[here] = stay;
            electrical.learnt = true;
        }
        // Decided: the next pass waits another horizon, priced on the demand then.
        self.still_s = 0.0;
        let Some(electrical) = &self.electrical else {
            return false;
        };
        // Of the points within the hysteresis of the cheapest (the table's power is a
        // staircase: many configurations run the same thrusters at the same steps), the
        // one the effort map prices lowest for the regime, direction floor included: the
        // one that makes the directions the mean demand lacks the most cheaply.
        let len = electrical.values.len();
        let cheapest = (0..len)
            .map(|k| electrical.expected(k))
            .fold(f64::INFINITY, f64::min);
        let within = cheapest + self.settings.hysteresis * cheapest.abs();
        let mut best: Option<(usize, f64)> = None;
        for k in 0..len {
            if electrical.expected(k) > within {
                continue;
            }
            let effort = self.grid_cost(k);
            if best.is_none_or(|(_, c)| effort < c) {
                best = Some((k, effort));
            }
        }
        let Some((index, _)) = best else {
            return false;
        };
        let (priced, there) = (electrical.values[index], electrical.expected(index));
        let travel_s = self.map.travel_s(index, alpha, &self.rate_rad_s);
        let horizon = horizon_s.max(self.window.steady_s);
        if travel_s == 0.0 || travel_s >= horizon {
            return false;
        }
        self.set_candidate(index, alpha);
        let mut along = stay + there;
        for fraction in PATH_FRACTIONS {
            let k = self.path_point(alpha, travel_s, fraction);
            along += self
                .electrical
                .as_ref()
                .map_or(f64::INFINITY, |e| e.expected(k));
        }
        along /= (PATH_FRACTIONS.len() + 2) as f64;
        if !self.pays([stay, along, there], travel_s, horizon) {
            return false;
        }
        if let Some(electrical) = &mut self.electrical {
            electrical.trial = Some((index, priced));
        }
        self.target.copy_from_slice(&self.candidate);
        self.travelling = true;
        true
    }

    /// This sample's second moment with the direction floor, packed, and the floor's power
    /// and cap (see [`Supervisor::plan`]); its factor is left to
    /// [`Supervisor::factor_sigma`].
    fn update_sigma(&mut self) {
        self.sigma = self.window.second_packed();
        // Every direction gets a small share of the demand's power, so that a configuration
        // which cannot make some direction at all is priced for the demands the window has
        // not seen lately (singularity avoidance in the units of the cost). Like any demand
        // while the joints travel, that share is priced at most `multiplier_limit` per unit.
        // In units of the axis scales. (The rows not controlled have no demand and their
        // floor costs nothing.)
        let scale = self.axis_scale;
        let trace: f64 = DIAGONAL
            .iter()
            .zip(scale.iter())
            .map(|(&k, s)| self.sigma[k] / (s * s))
            .sum();
        let directions = self.faults.controlled.count() as f64;
        self.floor_power = self.settings.direction_floor * trace / directions;
        let rows = self.faults.controlled.rows();
        let scale_sum: f64 = scale
            .iter()
            .zip(rows)
            .filter(|(_, c)| *c)
            .map(|(s, _)| s)
            .sum();
        self.floor_cap = scale_sum * self.multiplier_limit * self.floor_power.sqrt();
        for (&k, s) in DIAGONAL.iter().zip(scale.iter()) {
            self.sigma[k] += self.floor_power * s * s;
        }
        self.sigma_factored = false;
    }

    /// The lower Cholesky factor of this sample's `sigma` into `sigma_factor`, once.
    fn factor_sigma(&mut self) {
        if !self.sigma_factored {
            self.sigma_factor = unpack(&self.sigma)
                .cholesky()
                .map_or_else(Matrix6::zeros, |c| c.unpack());
            self.sigma_factored = true;
        }
    }

    /// Whether joints travelling from `alpha` are still short of the target after `samples`
    /// more moves of [`travel_step`] (this sample's included).
    fn travelling_after(&self, alpha: &[f64], samples: usize) -> bool {
        alpha.iter().enumerate().any(|(j, &start)| {
            let reached = (0..samples).fold(start, |a, _| {
                travel_step(
                    a,
                    self.target[j],
                    self.step_limit_rad[j],
                    self.joint_box_rad[j],
                )
            });
            reached != self.target[j]
        })
    }

    /// The regime's cost at grid point `k`.
    fn grid_cost(&self, k: usize) -> f64 {
        capped_floor(
            dot(&self.map.prices[k], &self.sigma),
            self.map.traces[k],
            self.floor_power,
            self.floor_cap,
        )
    }

    /// The regime's cost at the angles of a factor.
    fn factor_cost(&self, factor: &Factor) -> f64 {
        capped_floor(
            factor.expected(&self.sigma_factor),
            factor.inverse_trace,
            self.floor_power,
            self.floor_cap,
        )
    }

    /// The factor at the current angles (columns of A there), from the cache when valid.
    fn factor_here(&mut self, columns: &[ColumnDerivatives]) -> Option<Factor> {
        if self.here.is_none() {
            let gram = gram(columns, &self.inv_thrust_sq, &self.inv_wrench_sq);
            self.here = Factor::new(gram, &self.axis_scale);
        }
        self.here
    }

    /// Whether the predictor may move the angles from `columns` (the current angles) to
    /// `proposed` (the columns of A at its step): the regime's expected cost `tr(P Sigma)`
    /// must not rise. The predictor follows each sample's demand; this keeps it from
    /// trading the regime's cost for one sample's (drifting into a singular corner between
    /// two small roll demands, or swinging with each sample's direction). After a move of
    /// the basin search in a held regime (the predictor runs there only while the demand
    /// is unmet, or without redundant thrusters), every step is taken: the search chose
    /// the basin by the allocation itself, and the direction floor in `tr(P Sigma)` would
    /// hold the joints short of where the demand is made.
    pub(crate) fn accepts(
        &mut self,
        columns: &[ColumnDerivatives],
        proposed: &[ColumnDerivatives],
    ) -> bool {
        if self.in_searched_basin() {
            self.here = None;
            return true;
        }
        self.factor_sigma();
        let Some(here) = self.factor_here(columns) else {
            return false;
        };
        let proposed_gram = gram(proposed, &self.inv_thrust_sq, &self.inv_wrench_sq);
        let Some(there) = Factor::new(proposed_gram, &self.axis_scale) else {
            return false;
        };
        if self.factor_cost(&there) <= self.factor_cost(&here) {
            self.here = Some(there);
            true
        } else {
            false
        }
    }

    /// Moves the target to grid point `index` if that pays (see the module docs).
    fn consider(
        &mut self,
        robot: &Robot,
        index: usize,
        alpha: &[f64],
        columns: &[ColumnDerivatives],
    ) -> bool {
        self.set_candidate(index, alpha);
        let travel_s = self.map.travel_s(index, alpha, &self.rate_rad_s);
        // A regime that has held longer than the horizon is expected to hold as long again.
        let horizon = self.settings.horizon_s.max(self.window.steady_s);
        if travel_s == 0.0 || travel_s >= horizon {
            return false;
        }
        self.factor_sigma();
        let Some(here) = self.factor_here(columns) else {
            return false;
        };
        let stay = self.factor_cost(&here);
        let there = self.grid_cost(index);
        let along = self.along(alpha, travel_s, stay, there);
        if !self.pays([stay, along, there], travel_s, horizon) {
            return false;
        }
        // Thrust limits: price both ends by the exact corrector at the mean demand.
        let mean = self.window.mean();
        fill_matrix(columns, &mut self.a);
        let excess_here = self.limit_excess(&mean, here.quadratic(&mean));
        self.faults
            .columns_into(robot, &self.candidate, &mut self.columns);
        fill_matrix(&self.columns, &mut self.a);
        let bound_there = dot(
            &self.map.prices[index],
            &pack(&(mean * mean.transpose()), 1.0),
        );
        let excess_there = self.limit_excess(&mean, bound_there);
        let (stay, there) = (stay + excess_here, there + excess_there);
        let along = along + 0.5 * (excess_here + excess_there);
        if !self.pays([stay, along, there], travel_s, horizon) {
            return false;
        }
        self.target.copy_from_slice(&self.candidate);
        self.travelling = true;
        // The joints leave the search's end (a demand it could not make there).
        if let Some(regime) = &mut self.searched {
            regime.moved = false;
        }
        true
    }

    /// The mean cost per second on the way from `alpha` to `candidate` (`travel_s` long):
    /// the ends' costs `stay` and `there` and the map's prices along the path, each capped
    /// at what the corrector pays at most while travelling.
    fn along(&mut self, alpha: &[f64], travel_s: f64, stay: f64, there: f64) -> f64 {
        let rows = self.faults.controlled.rows();
        let diagonal_trace: f64 = DIAGONAL
            .iter()
            .zip(rows)
            .filter(|(_, controlled)| *controlled)
            .map(|(&k, _)| self.sigma[k])
            .sum();
        let capped = self.multiplier_limit * diagonal_trace.sqrt();
        let mut along = stay.min(capped) + there.min(capped);
        for fraction in PATH_FRACTIONS {
            let k = self.path_point(alpha, travel_s, fraction);
            along += self.grid_cost(k).min(capped);
        }
        along / (PATH_FRACTIONS.len() + 2) as f64
    }

    /// The regime the basin search works for: it begins once a demand has held for
    /// `demand_window_s` (with the window holding one time constant) and lasts while the
    /// window's mean stays within `steady_tolerance` of the window's RMS from the searched
    /// demand, so that a single sample off the regime does not throw the search away. A
    /// robot at rest has no regime to search (every configuration costs nothing): a
    /// regime begins only where the window's mean is more than `steady_tolerance` of its
    /// RMS (after the robot stops, the mean decays faster than the RMS, and the zero
    /// demand turns steady only once the mean is below that).
    fn follow_searched_regime(&mut self) {
        let w = &self.window;
        let (rms, mean) = (w.rms(), w.mean());
        self.searched = match self.searched.take() {
            Some(mut regime) if (mean - regime.demand).norm() <= w.steady_tolerance * rms => {
                regime.age_s += w.dt_s;
                Some(regime)
            }
            _ if w.weight >= WINDOW_FILLED
                && w.steady_s >= self.settings.demand_window_s
                && mean.norm() > w.steady_tolerance * rms =>
            {
                Some(SearchedRegime {
                    demand: mean,
                    age_s: w.steady_s,
                    decided_at_s: None,
                    moved: false,
                })
            }
            _ => None,
        };
    }

    /// The basin search moved the joints in this regime and they have not left its end for
    /// another target: the map's effort prices then move them only where the demand is
    /// unmet; the joints hold at the end while it is met if the thrusters left are
    /// redundant ([`Supervisor::holds_searched_end`]), and otherwise every predictor step
    /// is taken.
    fn in_searched_basin(&self) -> bool {
        self.searched.as_ref().is_some_and(|r| r.moved)
    }

    /// Whether the joints hold at the end of a basin search's move while the demand is
    /// met: with more working thrusters than rows allocated (a count, not the rank of A
    /// at the end: a near-singular end still holds), the corrector makes a demand
    /// near the search's settled end at the angles held, and a predictor refining about it
    /// only follows each sample's rounding by the dead zone (a limit cycle of 0.2 deg every
    /// 0.4 s on the ellipse at W_B = 30, 436 deg of joint travel against 319 held).
    /// Without redundancy (tilt3: four thrusters; karst with a thruster out) a demand is
    /// made only on a curve of the joint box, which the predictor follows and a settled
    /// end misses by a little (held there, a user trial's tilt3 demands left up to 40
    /// times the energy to the residual).
    fn holds_searched_end(&self) -> bool {
        let working = self.faults.out.len() - self.faults.counts.0;
        self.in_searched_basin() && working > self.faults.controlled.count()
    }

    /// Whether the basin search may run this sample (see `basin_search`): in a searched
    /// regime ([`Supervisor::follow_searched_regime`]), with the joints not travelling,
    /// not yet moved by a search, and after a decision that moved nothing once the
    /// regime's age has doubled since (a regime expected to last longer may pay for a
    /// longer travel).
    pub(crate) fn search_gate(&self) -> SearchGate {
        match &self.searched {
            None => SearchGate::Stop,
            Some(r)
                if self.travelling
                    || r.moved
                    || r.decided_at_s.is_some_and(|at| r.age_s < 2.0 * at) =>
            {
                SearchGate::Wait
            }
            Some(r) => SearchGate::Go(r.demand),
        }
    }

    /// The basin search could not value the current angles: it decides nothing until the
    /// regime's age has doubled.
    pub(crate) fn search_failed(&mut self) {
        if let Some(r) = &mut self.searched {
            r.decided_at_s = Some(r.age_s);
        }
    }

    /// The basin search has run: `ends` are the angles each of its starts reached and
    /// their values at the searched demand, `here` the value at `alpha` (the current
    /// angles, with `columns` the columns of A there). Each is priced for the horizon: its
    /// value plus the price of the demand's spread over `search_horizon_s` there
    /// ([`Supervisor::spread_cost`]), so that an end where the held demand is cheap but the
    /// demands of the mission so far are dear (a singular corner) is not chosen for one
    /// regime, while a demand that has not varied is priced by its value alone. The
    /// target moves to the end that saves most over the horizon after paying for the travel
    /// (the cost along the way as in a map move), if that saving is more than `hysteresis`
    /// of staying. Returns whether it moved.
    pub(crate) fn decide_search<'a>(
        &mut self,
        robot: &Robot,
        ends: impl Iterator<Item = (&'a [f64], f64)>,
        here: f64,
        alpha: &[f64],
        columns: &[ColumnDerivatives],
    ) -> bool {
        let Some(regime) = &mut self.searched else {
            return false;
        };
        regime.decided_at_s = Some(regime.age_s);
        let horizon = self.settings.search_horizon_s.max(regime.age_s);
        // (The rows not controlled have no demand, so their covariance is zero.)
        let covariance = self.history.covariance();
        let Some(spread) = covariance.try_symmetric_eigen(f64::EPSILON, EIGEN_MAX_ITERATIONS)
        else {
            return false;
        };
        let Some(factor) = self.factor_here(columns) else {
            return false;
        };
        let here = here + self.spread_cost(&factor, &spread);
        let mut best: Option<f64> = None;
        for (end, there) in ends {
            self.map.targets(end, alpha, &mut self.candidate);
            self.faults
                .columns_into(robot, &self.candidate, &mut self.columns);
            let gram = gram(&self.columns, &self.inv_thrust_sq, &self.inv_wrench_sq);
            let Some(factor) = Factor::new(gram, &self.axis_scale) else {
                continue;
            };
            let there = there + self.spread_cost(&factor, &spread);
            let travel_s = travel_time(self.candidate.iter().copied(), alpha, &self.rate_rad_s);
            let saving = if travel_s > 0.0 && travel_s < horizon {
                let along = self.along(alpha, travel_s, here, there);
                self.saving([here, along, there], travel_s, horizon)
            } else {
                f64::NEG_INFINITY
            };
            if saving > self.settings.hysteresis * horizon * here && best.is_none_or(|b| saving > b)
            {
                best = Some(saving);
                self.target.copy_from_slice(&self.candidate);
            }
        }
        if best.is_none() {
            return false;
        }
        if let Some(regime) = &mut self.searched {
            regime.moved = true;
        }
        self.travelling = true;
        self.here = None;
        true
    }

    /// The limit-free cost per second, at the angles of `factor`, of a demand that varies
    /// about its mean as `spread` (the covariance's eigenpairs): per direction `u` of
    /// variance `v`, `v u^T P u`, at most `multiplier_limit sqrt(v)` (the most the
    /// corrector pays per unit of a demand it cannot make, as along a travel).
    fn spread_cost(&self, factor: &Factor, spread: &SymmetricEigen<f64, U6>) -> f64 {
        let directions = spread
            .eigenvalues
            .iter()
            .zip(spread.eigenvectors.column_iter());
        directions
            .filter(|(v, _)| **v > 0.0)
            .map(|(v, u)| {
                (v * factor.quadratic(&u.into_owned())).min(self.multiplier_limit * v.sqrt())
            })
            .sum()
    }

    /// Grid point `index` as a target from `alpha`, into `candidate`.
    fn set_candidate(&mut self, index: usize, alpha: &[f64]) {
        self.map.target_angles(index, alpha, &mut self.candidate);
    }

    /// The grid point nearest to where joints moving from `alpha` toward `candidate` at
    /// their rates are after `fraction` of `travel_s`.
    fn path_point(&mut self, alpha: &[f64], travel_s: f64, fraction: f64) -> usize {
        for (((p, a), c), rate) in self
            .probe
            .iter_mut()
            .zip(alpha)
            .zip(&self.candidate)
            .zip(&self.rate_rad_s)
        {
            let reach = rate * travel_s * fraction;
            *p = a + (c - a).clamp(-reach, reach);
        }
        nearest(&self.map, &self.probe)
    }

    /// Whether a move pays over `horizon` (s): the costs per second of staying, along the
    /// way (for `travel_s`) and there; the saving must beat `hysteresis` of staying.
    fn pays(&self, costs: [f64; 3], travel_s: f64, horizon: f64) -> bool {
        self.saving(costs, travel_s, horizon) > self.settings.hysteresis * horizon * costs[0]
    }

    /// What a move saves over `horizon` (s), from the costs per second of staying, along
    /// the way (for `travel_s`) and there.
    fn saving(&self, [stay, along, there]: [f64; 3], travel_s: f64, horizon: f64) -> f64 {
        horizon * stay - (travel_s * along + (horizon - travel_s) * there)
    }

    /// Exact corrector cost at the mean demand for the matrix in `self.a`, minus its
    /// limit-free lower bound `m^T P m` (given).
    fn limit_excess(&mut self, mean: &Vector6<f64>, bound: f64) -> f64 {
        let w: [f64; WRENCH] = (*mean).into();
        self.forces.fill(0.0);
        self.corrector.solve(
            &self.a,
            &w,
            &self.faults.thrust_lo,
            &self.faults.thrust_hi,
            &mut self.forces,
            self.max_iterations,
        );
        (self.corrector.objective(&self.forces) - bound).max(0.0)
    }
}

/// One sample's move of a joint at `alpha` toward `target` at most `limit` (rad), within
/// `[min, max]`: the target itself once within reach (`a + (t - a)` need not round to `t`).
pub(crate) fn travel_step(alpha: f64, target: f64, limit: f64, [min, max]: [f64; 2]) -> f64 {
    let gap = target - alpha;
    let reached = if gap.abs() <= limit {
        target
    } else {
        alpha + limit.copysign(gap)
    };
    reached.clamp(min, max)
}

/// Copies the columns of A into a column-major 6 x n slice.
pub(crate) fn fill_matrix(columns: &[ColumnDerivatives], a: &mut [f64]) {
    for (i, c) in columns.iter().enumerate() {
        a[i * WRENCH..(i + 1) * WRENCH].copy_from_slice(c.column.as_slice());
    }
}

/// Index of the grid point of `map` nearest to `alpha` (a whole turn apart counting as
/// the same angle on a joint without limits).
fn nearest(map: &ConfigurationMap, alpha: &[f64]) -> usize {
    let mut index = 0;
    for (j, (axis, &a)) in map.axes.iter().zip(alpha).enumerate() {
        let distance = |x: f64| (map.target_angle(j, x, a) - a).abs();
        let k = axis
            .iter()
            .enumerate()
            .min_by(|(_, &x), (_, &y)| distance(x).total_cmp(&distance(y)))
            .map_or(0, |(k, _)| k);
        index = index * axis.len() + k;
    }
    index
}

/// The angles of grid point `index` (the last joint varying fastest).
fn grid_point(axes: &[Vec<f64>], mut index: usize, out: &mut [f64]) {
    for (j, axis) in axes.iter().enumerate().rev() {
        out[j] = axis[index % axis.len()];
        index /= axis.len();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::basin_search::tests::shipped;
    use crate::lsq::tests::Rng;
    use nalgebra::Vector3;

    /// The Gram matrix's lower triangle is, bit for bit, the one `Matrix::ger` makes, its
    /// upper triangle zero, and the factorisations that read it give what they give on the
    /// full symmetric matrix.
    #[test]
    fn gram_lower_triangle_is_gers() {
        let mut rng = Rng::new(5);
        for _ in 0..50 {
            let columns: Vec<Vector6<f64>> = (0..7)
                .map(|_| Vector6::from_fn(|_, _| rng.uniform(-1.0, 1.0)))
                .collect();
            let inv_thrust_sq = rng.uniform(0.1, 3.0);
            let inv_wrench_sq = [1e-10, 2e-10, 0.0, 1e-3, 0.5, 1e-10];
            let mut full = Matrix6::from_diagonal(&Vector6::from_column_slice(&inv_wrench_sq));
            for c in &columns {
                full.ger(inv_thrust_sq, c, c, 1.0);
            }
            let each = std::iter::repeat(inv_thrust_sq);
            let lower = regularised_gram(columns.iter().copied(), each, &inv_wrench_sq);
            for i in 0..WRENCH {
                for j in 0..WRENCH {
                    let expected = if i >= j { full[(i, j)] } else { 0.0 };
                    assert_eq!(lower[(i, j)].to_bits(), expected.to_bits(), "({i}, {j})");
                }
            }
            let factor = |m: Matrix6<f64>| m.cholesky().map(|c| c.unpack());
            assert_eq!(factor(lower), factor(full));
            let eigen = |m: Matrix6<f64>| m.try_symmetric_eigen(f64::EPSILON, 100);
            let (a, b) = (eigen(lower).unwrap(), eigen(full).unwrap());
            assert_eq!(
                (a.eigenvalues, a.eigenvectors),
                (b.eigenvalues, b.eigenvectors)
            );
        }
    }

    /// The direction floor's torque scale is the robot's arm (torque reach over force
    /// reach), at least a metre: karst keeps N and N m alike, a 76 m vessel's yaw is priced
    /// at its tens of metres.
    #[test]
    fn the_floor_prices_torques_at_the_robots_arm() {
        let karst = shipped("karst");
        let settings = Settings::default();
        let start = vec![std::f64::consts::FRAC_PI_4; 2];
        let supervisor = Supervisor::new(&karst, &settings, &[1.0; 7], 0.1, 103.0, &start).unwrap();
        assert_eq!(supervisor.axis_scale, Vector6::repeat(1.0));
        let reach = Vector6::new(1.6e6, 1.2e6, 0.0, 0.0, 0.0, 6.4e7);
        let scale = floor_axis_scale(&reach);
        assert_eq!(scale.fixed_rows::<3>(0), Vector3::repeat(1.0));
        assert!((scale[5] - 40.0).abs() < 1e-12, "{scale:?}");
        let short = Vector6::new(360.0, 360.0, 360.0, 100.0, 100.0, 100.0);
        assert_eq!(floor_axis_scale(&short), Vector6::repeat(1.0));
    }

    /// The basin search's spread: the window's covariance is the exponentially weighted
    /// covariance of what it observed, and its price at a factor is `tr(G^-1 C)` while no
    /// direction is capped, `multiplier_limit` times the sum of the square roots of the
    /// variances when all are.
    #[test]
    fn the_spread_is_priced_as_its_covariance() {
        let mut rng = Rng::new(11);
        let (window_s, dt_s) = (50.0, 0.1);
        let mut window = DemandWindow::new(window_s, dt_s, f64::INFINITY, 0.1);
        let demands: Vec<Vector6<f64>> = (0..300)
            .map(|_| Vector6::from_fn(|_, _| rng.uniform(-5.0, 5.0)))
            .collect();
        for w in &demands {
            window.observe(w);
        }
        let keep = (-dt_s / window_s).exp();
        let weights: Vec<f64> = (0..demands.len())
            .map(|k| (1.0 - keep) * keep.powi((demands.len() - 1 - k) as i32))
            .collect();
        let total: f64 = weights.iter().sum();
        let mean = demands
            .iter()
            .zip(&weights)
            .map(|(w, a)| w * *a)
            .sum::<Vector6<f64>>()
            / total;
        let expected = demands
            .iter()
            .zip(&weights)
            .map(|(w, a)| (w - mean) * (w - mean).transpose() * *a)
            .sum::<Matrix6<f64>>()
            / total;
        let covariance = window.covariance();
        assert!((covariance - expected).norm() <= 1e-10 * expected.norm());

        let karst = shipped("karst");
        let start = vec![std::f64::consts::FRAC_PI_4; 2];
        let mut supervisor =
            Supervisor::new(&karst, &Settings::default(), &[1.0; 7], dt_s, 103.0, &start).unwrap();
        let spread = covariance
            .try_symmetric_eigen(f64::EPSILON, EIGEN_MAX_ITERATIONS)
            .unwrap();
        for _ in 0..20 {
            let a = Matrix6::from_fn(|_, _| rng.uniform(-1.0, 1.0));
            let gram = a * a.transpose() + Matrix6::identity() * rng.uniform(0.01, 1.0);
            let factor = Factor::new(gram, &Vector6::repeat(1.0)).unwrap();
            supervisor.multiplier_limit = 1e12;
            let uncapped = (gram.try_inverse().unwrap() * covariance).trace();
            let cost = supervisor.spread_cost(&factor, &spread);
            assert!(
                (cost - uncapped).abs() <= 1e-9 * uncapped,
                "{cost} vs {uncapped}"
            );
            supervisor.multiplier_limit = 1e-9;
            let capped: f64 = spread.eigenvalues.iter().map(|v| 1e-9 * v.sqrt()).sum();
            let cost = supervisor.spread_cost(&factor, &spread);
            assert!((cost - capped).abs() <= 1e-9 * capped, "{cost} vs {capped}");
        }
    }

    /// A joint without limits: its axis covers one turn without repeating its start, and a
    /// grid angle is taken to the turn nearest the joint, never more than half a turn away.
    #[test]
    fn a_turn_is_one_axis_and_the_short_way() {
        let step = 5f64.to_radians();
        let axis = periodic_axis(-std::f64::consts::PI, step, 400);
        assert_eq!(axis.len(), 72);
        assert!((axis[71] + step - std::f64::consts::PI).abs() < 1e-12);
        assert_eq!(periodic_axis(0.0, step, 10).len(), 10);
        let mut rng = Rng::new(3);
        for _ in 0..1000 {
            let (angle, near) = (rng.uniform(-20.0, 20.0), rng.uniform(-20.0, 20.0));
            let moved = nearest_turn(angle, near);
            let turns = (moved - angle) / std::f64::consts::TAU;
            assert!((turns - turns.round()).abs() < 1e-9, "whole turns: {turns}");
            assert!((moved - near).abs() <= std::f64::consts::PI + 1e-9);
        }
    }

    /// Skipping the sweeps that end while the joints travel changes nothing the supervisor
    /// decides: against a supervisor that prices every sweep, through the same demands, with
    /// the joints moved as the allocator moves them (toward the target at the rate limit
    /// while travelling, some step within it otherwise) and restarts at random angles.
    #[test]
    fn skipped_sweeps_change_no_decision() {
        let robot = shipped("karst");
        let settings = Settings::default();
        let dt_s = 0.1;
        let start: Vec<f64> = robot.joints().iter().map(|j| j.min_rad).collect();
        let mut skipping =
            Supervisor::new(&robot, &settings, &[1.0; 7], dt_s, 103.0, &start).unwrap();
        let mut pricing = skipping.clone();
        pricing.price_every_sweep = true;
        let mut rng = Rng::new(11);
        let mut alpha = start.clone();
        let mut columns: Vec<ColumnDerivatives> = (0..robot.thruster_count())
            .map(|i| robot.column(i, &alpha))
            .collect();
        let scale = Vector6::new(40.0, 15.0, 15.0, 1.0, 3.0, 3.0);
        let mut w = Vector6::zeros();
        let (mut skipped, mut moves, mut arrivals) = (0, 0, 0);
        for sample in 0..4000 {
            if sample % 400 == 0 {
                for (a, j) in alpha.iter_mut().zip(robot.joints()) {
                    *a = rng.uniform(j.min_rad, j.max_rad);
                }
                robot.columns_into(&alpha, &mut columns);
                skipping.reset(&alpha);
                pricing.reset(&alpha);
            }
            if sample % 40 == 0 {
                w = Vector6::from_fn(|k, _| scale[k] * rng.uniform(-1.0, 1.0));
            }
            w += Vector6::from_fn(|k, _| 0.05 * scale[k] * rng.uniform(-1.0, 1.0));
            let demand_met = rng.uniform(0.0, 1.0) < 0.7;
            let was_travelling = skipping.travelling;
            let planned = skipping.plan(&robot, &w, demand_met, &alpha, &columns);
            let reference = pricing.plan(&robot, &w, demand_met, &alpha, &columns);
            assert_eq!(planned, reference, "sample {sample}");
            assert_eq!(skipping.target, pricing.target, "sample {sample}");
            assert_eq!(skipping.usable_best, pricing.usable_best, "sample {sample}");
            skipped += usize::from(skipping.best.is_none() && pricing.best.is_some());
            moves += usize::from(planned.1);
            arrivals += usize::from(was_travelling && planned.0 == Plan::Refine);
            for (j, joint) in robot.joints().iter().enumerate() {
                let step = joint.rate_max_rad_s * dt_s;
                let next = match planned.0 {
                    Plan::Travel => {
                        let gap = skipping.target[j] - alpha[j];
                        if gap.abs() <= step {
                            skipping.target[j]
                        } else {
                            alpha[j] + step * gap.signum()
                        }
                    }
                    Plan::Refine => alpha[j] + rng.uniform(-step, step),
                    // Only with the `electrical` objective or after a basin search's move.
                    Plan::Hold => unreachable!("effort settings hold no joint"),
                };
                alpha[j] = next.clamp(joint.min_rad, joint.max_rad);
            }
            if planned.0 == Plan::Refine {
                skipping.angles_moved();
                pricing.angles_moved();
            }
            robot.columns_into(&alpha, &mut columns);
        }
        assert!(skipped > 50, "{skipped} samples skipped");
        assert!(
            moves > 20 && arrivals > 20,
            "{moves} moves, {arrivals} arrivals"
        );
    }
}
