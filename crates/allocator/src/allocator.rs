//! The allocator: predictor (SQP step on the angles), corrector (eq. 15 for the thrusts),
//! dead-zone compensation and PWM, one sample per [`Allocator::step`].

use nalgebra::{Cholesky, Vector6, U6};
use rauv_geometry::{ColumnDerivatives, DeadZone, Robot, ThrusterModel};

use crate::basin_search::{BasinSearch, Progress};
use crate::corrector::Corrector;
use crate::error::{AllocError, ConfigError};
use crate::faults::{Faults, Health};
use crate::lsq::LsqOutcome;
use crate::predictor::{Linearisation, Predictor, ThrustScaling};
use crate::settings::{DeadZoneSearch, Mode, Objective, RunContext, Settings};
use crate::supervisor::{fill_matrix, regularised_gram, travel_step, Plan, SearchGate, Supervisor};
use crate::thrust_cost::{BranchAndBound, PowerModel, SearchOutcome};

/// Rows of a wrench.
const WRENCH: usize = 6;

/// What the solvers did during one step. Non-exhaustive: new counts are added without a
/// breaking change (read its fields; only the crate builds it).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
#[non_exhaustive]
pub struct Status {
    /// Active-set iterations spent on predictor QPs (summed over the SQP iterations in
    /// `converged` mode; 0 in `fixed` and `pinv`).
    pub predictor_iterations: usize,
    /// Active-set iterations of the corrector, including the re-solves of the dead zone
    /// (candidates or branch-and-bound nodes) and of the electrical objective (0 in
    /// `pinv`).
    pub corrector_iterations: usize,
    /// The QP with the exact Hessian was not convex enough (its Schur complement had an
    /// eigenvalue below [`Settings::hessian_min_eigenvalue`]) and the Hessian's angle block
    /// was raised, in some SQP iteration.
    pub convexified: bool,
    /// The predictor's slack exceeded [`Settings::slack_active_threshold`] in the last SQP
    /// iteration: the linearised wrench equality could not be met within the step box.
    pub slack_active: bool,
    /// An iteration cap was reached (a QP solve, or the SQP loop of `converged` mode); the
    /// outputs still satisfy every bound.
    pub iteration_limit_hit: bool,
    /// `dynamic` mode: the joints are travelling to the supervisor's target at their rate
    /// limits (the predictor rests).
    pub travelling: bool,
    /// `dynamic` mode: the supervisor moved its target this sample.
    pub target_moved: bool,
    /// `dynamic` mode: the supervisor held the joints where they are (the predictor
    /// rests): with the `electrical` objective in a long regime, or at a basin search's
    /// end with redundant thrusters, while the demand is met.
    pub joints_held: bool,
    /// `dynamic` mode, while travelling: meeting the demand would have cost more than the
    /// multiplier limit per unit of wrench (near a singular configuration), so the part
    /// priced above it was left in the residual.
    pub price_capped: bool,
    /// `exact` dead-zone search: box least-squares problems solved by the branch and
    /// bound, over every search of the sample (the `electrical` objective runs several).
    pub dead_zone_nodes: usize,
    /// `exact` dead-zone search: a search reached [`Settings::dead_zone_max_nodes`] and
    /// kept the best allocation it had found, which may not be the exact optimum.
    pub node_limit_hit: bool,
    /// `dynamic` mode with the `electrical` objective: configurations the supervisor's
    /// electrical pass priced this sample, each by one exact electrical allocation (at
    /// most [`crate::SupervisorSettings::electrical_points_per_step`]).
    pub configurations_priced: usize,
    /// `dynamic` mode: local steps the supervisor's basin search took this sample, the
    /// valuation of the current angles that ends a search counted as one (at most
    /// [`crate::SupervisorSettings::search_steps_per_sample`]).
    pub search_steps: usize,
    /// Thrusters out of the allocation ([`Health::Failed`], or degraded to no thrust);
    /// which ones: [`Allocator::thruster_health`].
    pub thrusters_out: usize,
    /// Joints stuck ([`Allocator::set_joint_stuck`]).
    pub joints_stuck: usize,
}

impl Status {
    /// Adds one corrector solve's iterations and iteration-cap flag.
    fn count_corrector(&mut self, outcome: LsqOutcome) {
        self.corrector_iterations += outcome.iterations;
        self.iteration_limit_hit |= !outcome.converged;
    }
}

/// The result of one step. Its vectors are allocated in [`Allocator::new`] and overwritten
/// by each step. Non-exhaustive, as [`Status`].
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub struct Allocation {
    /// Joint angles reached this sample (rad), after the rate limit.
    pub alpha_rad: Vec<f64>,
    /// Thrusts commanded (N), after dead-zone compensation.
    pub forces_n: Vec<f64>,
    /// PWM of each thruster (us); `None` for a thruster whose model has limits only (no
    /// bench table).
    pub pwm_us: Vec<Option<f64>>,
    /// The desired wrench of this step. The rows of the degrees of freedom not controlled
    /// ([`Settings::controlled_dofs`]) are no part of the allocation: they read 0 here and
    /// in every wrench below.
    pub wrench_desired: Vector6<f64>,
    /// `A(alpha) F` with the commanded thrusts.
    pub wrench_achieved: Vector6<f64>,
    /// `wrench_desired - wrench_achieved`: the unallocated wrench.
    pub residual: Vector6<f64>,
    /// The part of the demand the thrusters left cannot make within their limits at these
    /// angles: `wrench_desired - A F*` for the corrector's optimum `F*` before dead-zone
    /// rounding (the residual adds the rounding). Near zero while the demand is attainable;
    /// in a price-capped travel sample ([`Status::price_capped`]) it includes the part left
    /// out on purpose.
    pub unattainable: Vector6<f64>,
    /// `||F||^2` of the commanded thrusts (N^2): the paper's energy-like criterion (their
    /// electrical power is `Robot::power_sum_w`, not computed here: it costs a table
    /// look-up per thruster).
    pub energy: f64,
    /// Per thruster that can thrust: the commanded thrust is at its lower or upper limit
    /// (of its current box: [`Health::Degraded`] scales it). A thruster out is never
    /// saturated.
    pub saturated: Vec<bool>,
    /// What the solvers did.
    pub status: Status,
}

impl Allocation {
    /// `||residual||`, computed on the residual scaled by its largest component, so that it
    /// stays finite for every finite demand (the plain sum of squares overflows from about
    /// 1e154).
    pub fn residual_norm(&self) -> f64 {
        let largest = self.residual.amax();
        if largest == 0.0 {
            0.0
        } else {
            largest * (self.residual / largest).norm()
        }
    }
}

/// Energy-efficient configuration and control allocation for one robot.
///
/// The state carried from sample to sample is the primal-dual point `(alpha, F, lambda)`
/// and the active sets of the predictor's and corrector's solvers. The `F` carried is the
/// corrector's solution before dead-zone compensation: it is the exact optimum of eq. (15)
/// at the angles reached, so the next linearisation starts from thrusts that meet the
/// wrench (the predictor's own `F` is only a first-order guess, e.g. poor at 45/45 where
/// A has rank 3), and it is smooth in the input (the dead-zone rounding is not).
///
/// # Memory
/// [`Allocator::new`] allocates every buffer (the solvers' workspaces, the matrices, the
/// output [`Allocation`]); [`Allocator::step`], [`Allocator::reset`] and
/// [`Allocator::set_target_angles`] allocate nothing (tested with a counting global
/// allocator). `Allocator::step_with_clarabel_predictor` (with the `reference` feature)
/// allocates.
#[derive(Clone, Debug)]
pub struct Allocator {
    robot: Robot,
    settings: Settings,
    run: RunContext,
    /// `Settings::multiplier_limit`, or the limit derived from the robot.
    multiplier_limit: f64,
    /// Thruster health and thrust boxes, stuck joints.
    faults: Faults,
    /// Current angles, linearisation thrusts and multipliers.
    alpha: Vec<f64>,
    forces: Vec<f64>,
    lambda: Vector6<f64>,
    /// The last corrector solution met its demand (before dead-zone rounding) to
    /// `slack_active_threshold` on every axis.
    demand_met: bool,
    /// Target angles of `fixed` and `pinv` modes.
    target: Vec<f64>,
    predictor: Predictor,
    /// The thrust weights as the predictor takes them (a change of variables).
    scaling: ThrustScaling,
    /// `dynamic` mode's configuration supervisor (`None` in the other modes).
    supervisor: Option<Supervisor>,
    /// `dynamic` mode's basin search, with the `effort` objective (see `basin_search`).
    basins: Option<BasinSearch>,
    /// The thrusts commanded go through the dead zone (and the `electrical` objective's
    /// solves); off in the basin search's shadow, which values the corrector's thrusts.
    thrust_level_cost: bool,
    /// Columns of A and their derivatives at `alpha` (for the next predictor step) and at
    /// `alpha_new` (for this step's corrector); swapped when the step is committed.
    columns: Vec<ColumnDerivatives>,
    columns_new: Vec<ColumnDerivatives>,
    corrector: Corrector,
    /// A second corrector for the re-solve with pinned thrusts, so the main one's active
    /// set stays the warm start of the next sample.
    pinned: Corrector,
    // Scratch.
    alpha_new: Vec<f64>,
    /// Angles the supervisor's electrical pass prices.
    probe_alpha: Vec<f64>,
    lambda_new: Vector6<f64>,
    iterate_forces: Vec<f64>,
    dalpha_lo: Vec<f64>,
    dalpha_hi: Vec<f64>,
    a: Vec<f64>,
    pin_lo: Vec<f64>,
    pin_hi: Vec<f64>,
    corrected: Vec<f64>,
    /// A re-solve with pinned thrusts, before it is kept as the output.
    candidate: Vec<f64>,
    /// The thruster-level cost: the exact dead-zone search, the electrical power model and
    /// the current thrust weights of the `pinned` corrector.
    search: BranchAndBound,
    /// Per thruster, for the `electrical` objective (empty for the others).
    power: Vec<PowerModel>,
    weights: Vec<f64>,
    /// W_F of each thruster, from the settings.
    thrust_weights: Vec<f64>,
    /// Bounds of the dead-zone step (the thrust box, or one thruster pinned off).
    base_lo: Vec<f64>,
    base_hi: Vec<f64>,
    /// The continuous optimum the dead-zone step starts from, its result, and the best
    /// switch-off candidate of the electrical objective.
    continuous: Vec<f64>,
    dead_zone_best: Vec<f64>,
    switched_off: Vec<f64>,
    out: Allocation,
}

/// `A F` for the column-major 6 x n matrix `a` and the thrusts `forces`.
fn wrench_made(a: &[f64], forces: &[f64]) -> Vector6<f64> {
    a.chunks_exact(WRENCH)
        .zip(forces)
        .map(|(c, f)| Vector6::from_column_slice(c) * *f)
        .sum()
}

/// The least-squares estimate of the NLP's multipliers from the stationarity of its
/// Lagrangian, `A^T lambda = 2 W_F^2 F`, at thrusts `forces` (`a` column-major 6 x n):
/// `lambda = 2 (A W_F^-2 A^T + W_B^-2)^-1 A F`, regularised like eq. (15) so that it is
/// defined at a singular configuration. (The residual form `2 W_B^2 (w - A F)` of eq.
/// (15)'s optimum is too sensitive to rounding to use: `W_B^2` is 1e10 by default.)
/// `gram` is [`multiplier_gram`] of `a`.
fn multiplier_estimate(
    gram: Option<&Cholesky<f64, U6>>,
    a: &[f64],
    forces: &[f64],
) -> Vector6<f64> {
    gram.map_or_else(Vector6::zeros, |c| 2.0 * c.solve(&wrench_made(a, forces)))
}

/// The Cholesky factor of `A W_F^-2 A^T + W_B^-2` for [`multiplier_estimate`]: positive
/// definite, at least `W_B^-2 > 0` (validated); only non-finite input fails.
fn multiplier_gram(
    a: &[f64],
    thrust_weights: &[f64],
    settings: &Settings,
) -> Option<Cholesky<f64, U6>> {
    let columns = a.chunks_exact(WRENCH).map(Vector6::from_column_slice);
    let inv_wrench_sq = settings.wrench_weights.map(|w| w.powi(-2));
    let inv_thrust_sq = thrust_weights.iter().map(|w| w.powi(-2));
    regularised_gram(columns, inv_thrust_sq, &inv_wrench_sq).cholesky()
}

/// `pinv`: thrusts below this fraction of the largest one are taken as zero: the damping
/// `delta` moves a thrust that is zero in exact arithmetic by about `delta / s^2` relative
/// (1e-11 of 10 N on the supply vessel at the default 1e-12), and no thruster resolves a
/// billionth of another's thrust.
const PINV_ROUNDING: f64 = 1e-9;

/// Cap on the iterations of the 6 x 6 symmetric eigen-solver (it converges in well under
/// 30 for any 6 x 6 matrix; the cap only bounds the work).
pub(crate) const EIGEN_MAX_ITERATIONS: usize = 100;

/// The part of `wrench` whose price stays within `limit`: along each eigenvector `u_k` of
/// `A W_F^-2 A^T` (eigenvalue `s_k^2`), making the component `d_k = u_k . w` costs
/// `d_k^2 / s_k^2` of `||W_F F||^2`, so its price is `2 d_k / s_k^2`; components are clipped
/// to `|d_k| <= limit s_k^2 / 2` (the exact penalty `limit ||A F - w||` per direction).
/// `None` when the eigen-solver does not converge within its cap.
fn affordable_demand(
    a: &[f64],
    thrust_weights: &[f64],
    wrench: &Vector6<f64>,
    limit: f64,
) -> Option<Vector6<f64>> {
    let columns = a.chunks_exact(WRENCH).map(Vector6::from_column_slice);
    let inv_thrust_sq = thrust_weights.iter().map(|w| w.powi(-2));
    let gram = regularised_gram(columns, inv_thrust_sq, &[0.0; WRENCH]);
    let eigen = gram.try_symmetric_eigen(f64::EPSILON, EIGEN_MAX_ITERATIONS)?;
    let mut shaped = Vector6::zeros();
    for (k, &s2) in eigen.eigenvalues.iter().enumerate() {
        let u = eigen.eigenvectors.column(k);
        let reach = 0.5 * limit * s2.max(0.0);
        shaped += u * u.dot(wrench).clamp(-reach, reach);
    }
    Some(shaped)
}

/// Which angles `fixed`, `pinv` and a `dynamic` transfer move toward.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Target {
    /// [`Allocator::set_target_angles`].
    Set,
    /// The supervisor's.
    Supervisor,
}

/// Where the thrusts of a sample are allocated.
#[derive(Clone, Copy, PartialEq, Eq)]
enum ThrustsAt {
    /// At the angles commanded this sample ([`Allocator::step`]).
    Command,
    /// At the measured angles the sample started from ([`Allocator::step_measured`]).
    Measured,
}

/// [`AllocError::NonFiniteWrench`] for the first NaN or infinite component.
fn check_wrench(wrench: &Vector6<f64>) -> Result<(), AllocError> {
    match wrench.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        Some((axis, &value)) => Err(AllocError::NonFiniteWrench { axis, value }),
        None => Ok(()),
    }
}

/// Which solver the predictor QP goes to.
#[derive(Clone, Copy, PartialEq, Eq)]
enum QpSolver {
    Dense,
    #[cfg(feature = "reference")]
    Clarabel,
}

impl Allocator {
    /// Validates `settings`, allocates every buffer and starts with each joint at its
    /// reference angle ([`rauv_geometry::Joint::reference_rad`]: 45/45 on karst, the
    /// paper's initial guess; 0 for an azimuth pointing forward), `F = 0`,
    /// `lambda = 0`. [`Allocator::reset`] starts anywhere else.
    ///
    /// # Errors
    /// [`ConfigError`] for an invalid setting, [`ConfigError::NotInMode`] for an objective
    /// or dead-zone search other than the default in `pinv` mode, or
    /// [`ConfigError::NoPowerTable`] for the `electrical` objective on a robot with a
    /// thruster of limits only.
    pub fn new(robot: Robot, run: RunContext, settings: Settings) -> Result<Self, ConfigError> {
        settings.validate(run.dt_s)?;
        settings.check_mode(run.mode)?;
        let models = robot.thruster_models();
        // Only the electrical objective reads power; the others run on limits alone.
        let power = if settings.objective == Objective::Electrical {
            let power: Option<Vec<PowerModel>> = models.iter().map(PowerModel::new).collect();
            power.ok_or_else(|| ConfigError::NoPowerTable {
                thruster: robot
                    .thruster_without_table()
                    .map_or_else(String::new, |i| robot.mounts()[i].name().to_string()),
            })?
        } else {
            Vec::new()
        };
        let (min_n, max_n) = robot.thrust_limits_n();
        let (nj, n) = (robot.joint_count(), robot.thruster_count());
        let alpha: Vec<f64> = robot.joints().iter().map(|j| j.reference_rad).collect();
        let thrust_weights = settings.thrust_weights(&robot)?;
        let corrector = Corrector::new(n, &thrust_weights, &settings.wrench_weights);
        // Through the faults, as every column the step sees (the rows not controlled).
        let faults = Faults::new(&robot, settings.controlled_dofs);
        let mut columns = vec![robot.column(0, &alpha); n];
        faults.columns_into(&robot, &alpha, &mut columns);
        // `2 W_F^2 max|F|`, the largest over the thrusters of each one's own.
        let slope = |i: usize| 2.0 * thrust_weights[i].powi(2) * min_n[i].abs().max(max_n[i]);
        let derived = (0..n).map(slope).fold(0.0, f64::max);
        let multiplier_limit = settings.multiplier_limit.unwrap_or(derived);
        // The `electrical` objective searches by its own passes (see `supervisor`).
        let basins = if run.mode == Mode::Dynamic && settings.objective == Objective::Effort {
            BasinSearch::new(&robot, &settings, run.dt_s)?
        } else {
            None
        };
        Ok(Self {
            basins,
            thrust_level_cost: true,
            multiplier_limit,
            demand_met: false,
            supervisor: (run.mode == Mode::Dynamic)
                .then(|| {
                    Supervisor::new(
                        &robot,
                        &settings,
                        &thrust_weights,
                        run.dt_s,
                        multiplier_limit,
                        &alpha,
                    )
                })
                .transpose()?,
            columns_new: columns.clone(),
            columns,
            predictor: Predictor::new(&robot),
            scaling: ThrustScaling::new(&thrust_weights),
            pinned: corrector.clone(),
            corrector,
            faults,
            target: alpha.clone(),
            alpha_new: alpha.clone(),
            probe_alpha: alpha.clone(),
            out: Allocation {
                alpha_rad: alpha.clone(),
                forces_n: vec![0.0; n],
                pwm_us: models.iter().map(|m| m.pwm_us(0.0)).collect(),
                wrench_desired: Vector6::zeros(),
                wrench_achieved: Vector6::zeros(),
                residual: Vector6::zeros(),
                unattainable: Vector6::zeros(),
                energy: 0.0,
                saturated: vec![false; n],
                status: Status::default(),
            },
            alpha,
            forces: vec![0.0; n],
            lambda: Vector6::zeros(),
            lambda_new: Vector6::zeros(),
            iterate_forces: vec![0.0; n],
            dalpha_lo: vec![0.0; nj],
            dalpha_hi: vec![0.0; nj],
            a: vec![0.0; WRENCH * n],
            pin_lo: min_n.clone(),
            pin_hi: max_n.clone(),
            corrected: vec![0.0; n],
            candidate: vec![0.0; n],
            search: BranchAndBound::new(models),
            power,
            weights: thrust_weights.clone(),
            thrust_weights,
            base_lo: min_n,
            base_hi: max_n,
            continuous: vec![0.0; n],
            dead_zone_best: vec![0.0; n],
            switched_off: vec![0.0; n],
            robot,
            settings,
            run,
        })
    }

    /// Restarts at the angles `alpha_rad` (also the new target of `fixed`/`pinv`) with
    /// `F = 0`, `lambda = 0` and cold active sets.
    ///
    /// # Errors
    /// [`AllocError::Angles`] if the angles are of the wrong count, not finite or out of
    /// their limits; the state is then unchanged.
    pub fn reset(&mut self, alpha_rad: &[f64]) -> Result<(), AllocError> {
        self.robot.check_angles(alpha_rad)?;
        self.alpha.copy_from_slice(alpha_rad);
        self.faults.pin_stuck(&mut self.alpha);
        self.target.copy_from_slice(&self.alpha);
        self.faults
            .columns_into(&self.robot, &self.alpha, &mut self.columns);
        self.forces.fill(0.0);
        self.lambda = Vector6::zeros();
        self.demand_met = false;
        self.forget_active_sets();
        if let Some(supervisor) = &mut self.supervisor {
            supervisor.reset(&self.alpha);
        }
        if let Some(basins) = &mut self.basins {
            basins.abort();
        }
        Ok(())
    }

    /// Sets the angles that `fixed` and `pinv` modes move toward, at most the joint rate
    /// limit per step (ignored by `dynamic` and `converged`, which choose their angles).
    ///
    /// # Errors
    /// [`AllocError::Angles`] as for [`Allocator::reset`]; the target is then unchanged.
    pub fn set_target_angles(&mut self, alpha_rad: &[f64]) -> Result<(), AllocError> {
        self.robot.check_angles(alpha_rad)?;
        self.target.copy_from_slice(alpha_rad);
        Ok(())
    }

    /// Sets thruster `i`'s health from the next step on: a [`Health::Failed`] thruster is
    /// left out of the allocation (no thrust, its column out), a [`Health::Degraded`] one
    /// gets scaled limits. The warm start is kept where it is still valid (thrusts clamped
    /// into the new box, the active sets' consistent part), and `dynamic` mode's supervisor
    /// re-prices its map for the thrusters left (one pass over the map, about 0.1 ms on
    /// karst) and re-chooses the configuration at the next step. Allocates nothing.
    ///
    /// # Errors
    /// [`AllocError::ThrusterIndex`] for an index out of range,
    /// [`AllocError::DegradedFraction`] for a fraction outside `[0, 1]`,
    /// [`AllocError::ReducedMap`] when the supervisor's map cannot be priced for the
    /// thrusters left; the faults are then unchanged (after `ReducedMap` the supervisor
    /// restarts its sweep at the current angles).
    pub fn set_thruster_health(&mut self, i: usize, health: Health) -> Result<(), AllocError> {
        let count = self.robot.thruster_count();
        if i >= count {
            return Err(AllocError::ThrusterIndex { index: i, count });
        }
        if let Health::Degraded { max_fraction } = health {
            if !(0.0..=1.0).contains(&max_fraction) {
                return Err(AllocError::DegradedFraction {
                    thruster: self.robot.mounts()[i].name().to_string(),
                    value: max_fraction,
                });
            }
        }
        let previous = self.faults.health[i];
        self.faults
            .set_health(i, health, self.robot.thruster_model(i));
        if let Err(error) = self.refit() {
            self.faults
                .set_health(i, previous, self.robot.thruster_model(i));
            // The previous faults priced before: the map is restored.
            let _ = self.refit();
            return Err(error);
        }
        let (lo, hi) = (self.faults.thrust_lo[i], self.faults.thrust_hi[i]);
        self.forces[i] = self.forces[i].clamp(lo, hi);
        Ok(())
    }

    /// The health of thruster `i` (`None` out of range).
    pub fn thruster_health(&self, i: usize) -> Option<Health> {
        self.faults.health.get(i).copied()
    }

    /// Joint `j` is stuck at `angle_rad` from now on (the joint is taken to be there): it
    /// no longer moves in any mode and its thrusters stay in use at that angle; the
    /// supervisor re-chooses among the configurations left. Allocates nothing.
    ///
    /// # Errors
    /// [`AllocError::JointIndex`] for an index out of range, [`AllocError::Angles`] for an
    /// angle that is not finite or outside the joint's limits, [`AllocError::ReducedMap`]
    /// as for [`Allocator::set_thruster_health`]; the faults are then unchanged.
    pub fn set_joint_stuck(&mut self, j: usize, angle_rad: f64) -> Result<(), AllocError> {
        self.set_stuck(j, Some(angle_rad))
    }

    /// Joint `j` moves again (the undo of [`Allocator::set_joint_stuck`]).
    ///
    /// # Errors
    /// As [`Allocator::set_joint_stuck`].
    pub fn free_joint(&mut self, j: usize) -> Result<(), AllocError> {
        self.set_stuck(j, None)
    }

    /// The angle joint `j` is stuck at (rad), if it is.
    pub fn joint_stuck(&self, j: usize) -> Option<f64> {
        self.faults.stuck.get(j).copied().flatten()
    }

    fn set_stuck(&mut self, j: usize, angle_rad: Option<f64>) -> Result<(), AllocError> {
        let count = self.robot.joint_count();
        if j >= count {
            return Err(AllocError::JointIndex { index: j, count });
        }
        self.alpha_new.copy_from_slice(&self.alpha);
        self.alpha_new[j] = angle_rad.unwrap_or(self.alpha[j]);
        self.robot.check_angles(&self.alpha_new)?;
        let previous = (self.faults.stuck[j], self.alpha[j]);
        self.faults.set_stuck(j, angle_rad);
        self.alpha[j] = self.alpha_new[j];
        if let Err(error) = self.refit() {
            self.faults.set_stuck(j, previous.0);
            self.alpha[j] = previous.1;
            // The previous faults priced before: the map is restored.
            let _ = self.refit();
            return Err(error);
        }
        self.target[j] = self.alpha[j];
        Ok(())
    }

    /// After a fault changed: the columns at the current angles with the thrusters out
    /// left out, the supervisor's map re-priced, and the demand taken as unmet (the last
    /// allocation was for other thrusters or joints).
    fn refit(&mut self) -> Result<(), AllocError> {
        self.faults
            .columns_into(&self.robot, &self.alpha, &mut self.columns);
        self.demand_met = false;
        if let Some(supervisor) = &mut self.supervisor {
            if !supervisor.refit(&self.robot, &self.faults, &self.alpha) {
                return Err(AllocError::ReducedMap);
            }
        }
        if let Some(basins) = &mut self.basins {
            basins.refit(&self.faults);
        }
        Ok(())
    }

    /// The thrusts commanded are the corrector's, without the dead zone: for the basin
    /// search's shadow, whose runs are valued before it.
    pub(crate) fn skip_thrust_level_cost(&mut self) {
        self.thrust_level_cost = false;
    }

    /// Takes the faults of another allocator of the same robot (the basin search's shadow).
    pub(crate) fn take_faults(&mut self, faults: &Faults) {
        self.faults.copy_from(faults);
        self.faults.pin_stuck(&mut self.alpha);
        // A shadow has no supervisor: this cannot fail.
        let refitted = self.refit();
        debug_assert!(refitted.is_ok());
    }

    /// The allocation of `wrench` at the fixed angles `alpha_rad` from a cold start, valued
    /// as [`Allocator::objective_value`]: the basin search's price of staying.
    pub(crate) fn value_at(
        &mut self,
        alpha_rad: &[f64],
        wrench: &Vector6<f64>,
    ) -> Result<f64, AllocError> {
        let mode = self.run.mode;
        self.run.mode = Mode::Fixed;
        let value = self
            .reset(alpha_rad)
            .and_then(|()| self.step(wrench).map(|_| ()));
        self.run.mode = mode;
        value.map(|()| self.objective_value())
    }

    /// Eq. (15)'s objective `||W_F F||^2 + ||W_B (w - A F)||^2` at the last corrector
    /// solution before the dead zone (the thrusts the next step linearises at): the cost
    /// the predictor descends, so that a basin search's end is where the predictor settles
    /// too.
    pub(crate) fn objective_value(&self) -> f64 {
        // The main corrector's last problem is this sample's (no price cap outside travel).
        self.corrector.objective(&self.forces)
    }

    /// [`Allocator::step`] for a robot that measures its joint angles: the sample starts
    /// from `measured_alpha_rad` instead of the angles last commanded, and the thrusts are
    /// allocated at those angles (exactly, where the demand is attainable there), so a
    /// joint that lags behind its command is allocated for where it is. The returned
    /// angles are the new command, from the measured angles within the rate limits. The
    /// warm start is kept. A stuck joint keeps its stuck angle whatever is measured.
    /// Allocates no memory.
    ///
    /// # Errors
    /// As [`Allocator::step`], and [`AllocError::Angles`] for measured angles of the wrong
    /// count, not finite or outside the joint limits; in both cases before the measured
    /// angles are taken in, with the state unchanged. (After a
    /// [`AllocError::NonFiniteComputation`] the measured angles are kept.)
    pub fn step_measured(
        &mut self,
        wrench: &Vector6<f64>,
        measured_alpha_rad: &[f64],
    ) -> Result<&Allocation, AllocError> {
        check_wrench(wrench)?;
        self.robot.check_angles(measured_alpha_rad)?;
        self.alpha.copy_from_slice(measured_alpha_rad);
        self.faults.pin_stuck(&mut self.alpha);
        self.faults
            .columns_into(&self.robot, &self.alpha, &mut self.columns);
        if let Some(supervisor) = &mut self.supervisor {
            supervisor.angles_moved();
        }
        self.step_inner(wrench, QpSolver::Dense, ThrustsAt::Measured)
    }

    /// Allocates one sample for the desired body wrench `(Fx, Fy, Fz, Tx, Ty, Tz)` (N, N m).
    /// Allocates no memory. Reaching an iteration cap is reported in the status, not as an
    /// error.
    ///
    /// # Errors
    /// [`AllocError::NonFiniteWrench`] for a NaN or infinite component, and
    /// [`AllocError::NonFiniteComputation`] if a finite but absurdly large wrench
    /// overflows; in both cases the state is unchanged.
    pub fn step(&mut self, wrench: &Vector6<f64>) -> Result<&Allocation, AllocError> {
        self.step_inner(wrench, QpSolver::Dense, ThrustsAt::Command)
    }

    /// (With the `reference` feature.)
    /// As [`Allocator::step`], with the predictor QP solved by Clarabel in its original
    /// form (see [`Predictor::solve_with_clarabel`]): the reference path for tests and the
    /// `dynamic-clarabel` benchmark. Allocates. In `fixed` and `pinv` modes it is `step`.
    ///
    /// # Errors
    /// As [`Allocator::step`], and [`AllocError::ReferenceSolver`] when Clarabel fails.
    #[cfg(feature = "reference")]
    pub fn step_with_clarabel_predictor(
        &mut self,
        wrench: &Vector6<f64>,
    ) -> Result<&Allocation, AllocError> {
        self.step_inner(wrench, QpSolver::Clarabel, ThrustsAt::Command)
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The settings.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// The run's mode and sample time.
    pub fn run(&self) -> RunContext {
        self.run
    }

    /// The multiplier limit in use (N scale): [`Settings::multiplier_limit`], or the one
    /// derived from the robot's thrust limits when that is `None`.
    pub fn multiplier_limit(&self) -> f64 {
        self.multiplier_limit
    }

    /// The current joint angles (rad).
    pub fn alpha_rad(&self) -> &[f64] {
        &self.alpha
    }

    /// The thrusts the next predictor step linearises at (N): the last corrector solution
    /// before dead-zone compensation.
    pub fn linearisation_forces_n(&self) -> &[f64] {
        &self.forces
    }

    /// The multipliers `lambda` of `A F = w` carried to the next step (the sign convention
    /// is in the `predictor` module's docs, feature `internals`, and `docs/allocator.md`).
    pub fn multipliers(&self) -> &Vector6<f64> {
        &self.lambda
    }

    fn forget_active_sets(&mut self) {
        self.predictor.forget_active_set();
        self.corrector.forget_active_set();
        self.pinned.forget_active_set();
    }

    fn step_inner(
        &mut self,
        wrench: &Vector6<f64>,
        solver: QpSolver,
        thrusts_at: ThrustsAt,
    ) -> Result<&Allocation, AllocError> {
        check_wrench(wrench)?;
        // The rows not controlled are no part of the problem: left out of the demand here
        // as they are of every column of A.
        let wrench = &self.faults.controlled_part(wrench);
        if let Err(error) = self.sample(wrench, solver, thrusts_at) {
            // The supervisor took this sample's demand in: restart it where the joints are,
            // so that a failed sample leaves no trace in its statistics.
            if let Some(supervisor) = &mut self.supervisor {
                supervisor.reset(&self.alpha);
            }
            if let Some(basins) = &mut self.basins {
                basins.abort();
            }
            return Err(error);
        }
        Ok(&self.out)
    }

    /// One sample for a finite wrench; the state is committed only if it returns `Ok`.
    fn sample(
        &mut self,
        wrench: &Vector6<f64>,
        solver: QpSolver,
        thrusts_at: ThrustsAt,
    ) -> Result<(), AllocError> {
        let mut status = Status::default();
        self.lambda_new = self.lambda;
        let plan = self.supervisor.as_mut().map(|supervisor| {
            supervisor.plan(
                &self.robot,
                wrench,
                self.demand_met,
                &self.alpha,
                &self.columns,
            )
        });
        status.configurations_priced = self.price_electrical_probes();
        let plan = if self.search_basins(&mut status) {
            Some((Plan::Travel, true))
        } else {
            plan
        };
        // The supervisor holds the joints for the `electrical` objective's measurements, and
        // at a basin search's end.
        let holding = matches!(plan, Some((Plan::Hold, _)));
        status.joints_held = holding;
        let mut held = holding;
        match (self.run.mode, plan) {
            (Mode::Dynamic, Some((plan, moved))) => {
                status.target_moved = moved;
                match plan {
                    Plan::Travel => {
                        status.travelling = true;
                        self.move_toward(Target::Supervisor);
                    }
                    Plan::Refine => self.predict(wrench, solver, 1, true, &mut status)?,
                    Plan::Hold => self.alpha_new.copy_from_slice(&self.alpha),
                }
            }
            (Mode::Dynamic | Mode::Local, _) => {
                self.predict(wrench, solver, 1, false, &mut status)?;
            }
            (Mode::Converged, _) => {
                let cap = self.settings.converged_max_iterations;
                self.predict(wrench, solver, cap, false, &mut status)?;
            }
            (Mode::Fixed | Mode::Pinv, _) => self.move_toward(Target::Set),
        }
        self.faults
            .columns_into(&self.robot, &self.alpha_new, &mut self.columns_new);
        // The filter holds the angles only once the corrector meets the demand: while it
        // does not, the predictor's step is how the angles find where it can be made.
        // (While travelling, `plan` has already forgotten its factor at the current angles.)
        match &mut self.supervisor {
            Some(_) if holding => {}
            Some(supervisor) if !status.travelling && self.demand_met => {
                held = !supervisor.accepts(&self.columns, &self.columns_new);
                if held {
                    self.alpha_new.copy_from_slice(&self.alpha);
                    self.columns_new.copy_from_slice(&self.columns);
                }
            }
            Some(supervisor) if !status.travelling => supervisor.angles_moved(),
            _ => {}
        }
        match thrusts_at {
            ThrustsAt::Command => fill_matrix(&self.columns_new, &mut self.a),
            ThrustsAt::Measured => fill_matrix(&self.columns, &mut self.a),
        }
        if self.run.mode == Mode::Pinv {
            self.pseudo_inverse(wrench);
        } else {
            self.correct(wrench, &mut status);
        }
        if holding && self.settings.objective == Objective::Electrical {
            let value = self.electrical_value(&self.out.forces_n, &(*wrench).into());
            if let Some(supervisor) = &mut self.supervisor {
                supervisor.record_held(value);
            }
        }
        // Where the predictor's step was not taken, its multipliers are not those of the
        // angles kept: estimated from the corrector's thrusts instead (while travelling,
        // already by `correct`).
        if held {
            self.estimate_multipliers();
        } else if status.travelling {
            self.project_multipliers();
        }
        self.finish(wrench, status)
    }

    /// `dynamic` mode: this sample's share of the basin search (see `basin_search`), as the
    /// supervisor allows it. Returns whether the supervisor moved its target to what the
    /// search found.
    fn search_basins(&mut self, status: &mut Status) -> bool {
        let (Some(basins), Some(supervisor)) = (&mut self.basins, &mut self.supervisor) else {
            return false;
        };
        match supervisor.search_gate() {
            SearchGate::Stop => {
                basins.abort();
                return false;
            }
            SearchGate::Wait => return false,
            SearchGate::Go(demand) => basins.begin(demand),
        }
        let (progress, steps) = basins.advance(&self.alpha);
        status.search_steps = steps;
        match progress {
            Progress::Running => false,
            Progress::Failed => {
                supervisor.search_failed();
                false
            }
            Progress::Done { here } => {
                let ends = basins.ends();
                supervisor.decide_search(&self.robot, ends, here, &self.alpha, &self.columns)
            }
        }
    }

    /// The angles move toward a target by at most the rate limit.
    fn move_toward(&mut self, target: Target) {
        let target = match (target, &self.supervisor) {
            (Target::Supervisor, Some(supervisor)) => supervisor.target(),
            _ => &self.target,
        };
        for (j, joint) in self.robot.joints().iter().enumerate() {
            let limit = joint.rate_max_rad_s * self.run.dt_s;
            let joint_box = self.faults.joint_box(j, joint);
            self.alpha_new[j] = travel_step(self.alpha[j], target[j], limit, joint_box);
        }
    }

    /// While the predictor rests, the multipliers it will start from: the estimate of
    /// [`multiplier_estimate`] at the corrector's thrusts, projected as the predictor's are.
    fn estimate_multipliers(&mut self) {
        let gram = multiplier_gram(&self.a, &self.thrust_weights, &self.settings);
        self.lambda_new = multiplier_estimate(gram.as_ref(), &self.a, &self.corrected);
        self.project_multipliers();
    }

    /// Projects the multipliers to be carried onto `||lambda|| <= lambda_max`: see
    /// [`Settings::multiplier_limit`].
    fn project_multipliers(&mut self) {
        let norm = self.lambda_new.norm();
        if norm > self.multiplier_limit {
            self.lambda_new *= self.multiplier_limit / norm;
        }
    }

    /// SQP iterations from `(alpha, F, lambda)`: one in `dynamic` and `local` modes, until
    /// the step is small or `cap` in `converged` mode; with `in_basin` within the
    /// supervisor's basin around its target. Leaves the angles in `alpha_new` and the
    /// multipliers in `lambda_new`.
    fn predict(
        &mut self,
        wrench: &Vector6<f64>,
        solver: QpSolver,
        cap: usize,
        in_basin: bool,
        status: &mut Status,
    ) -> Result<(), AllocError> {
        let s = &self.settings;
        self.alpha_new.copy_from_slice(&self.alpha);
        self.iterate_forces.copy_from_slice(&self.forces);
        let mut small_step = false;
        // The slack weight is chosen at the sample's first linearisation and then held, so
        // that the SQP iterations of `converged` mode solve one fixed problem.
        let (mut rho, mut limit) = (s.slack_weight, self.multiplier_limit);
        for iteration in 0..cap {
            // The angle box intersected with the rate box around this sample's start angle.
            for (j, joint) in self.robot.joints().iter().enumerate() {
                let limit = joint.rate_max_rad_s * self.run.dt_s;
                let [joint_lo, joint_hi] = self.faults.joint_box(j, joint);
                let mut lo = joint_lo.max(self.alpha[j] - limit);
                let mut hi = joint_hi.min(self.alpha[j] + limit);
                if let (true, Some(supervisor)) = (in_basin, &self.supervisor) {
                    let [basin_lo, basin_hi] = supervisor.basin(j);
                    (lo, hi) = (lo.max(basin_lo), hi.min(basin_hi));
                }
                self.dalpha_lo[j] = (lo - self.alpha_new[j]).min(0.0);
                self.dalpha_hi[j] = (hi - self.alpha_new[j]).max(0.0);
            }
            let columns = if iteration == 0 {
                &self.columns
            } else {
                // Through the faults, as every column the step sees (thrusters out, rows
                // not controlled); `columns_new` is scratch until the step's end.
                self.faults
                    .columns_into(&self.robot, &self.alpha_new, &mut self.columns_new);
                &self.columns_new
            };
            // In the thrusts scaled by their weights (see `predictor::weights`).
            let scaled = self.scaling.scale(
                columns,
                &self.iterate_forces,
                &self.faults.thrust_lo,
                &self.faults.thrust_hi,
            );
            let at = Linearisation {
                alpha_rad: &self.alpha_new,
                forces_n: scaled.forces_n,
                multipliers: &self.lambda_new,
                wrench,
                dalpha_lo: &self.dalpha_lo,
                dalpha_hi: &self.dalpha_hi,
                thrust_lo_n: scaled.thrust_lo_n,
                thrust_hi_n: scaled.thrust_hi_n,
                slack_weight: rho,
                min_eigenvalue: s.hessian_min_eigenvalue,
                multiplier_limit: limit,
            };
            self.predictor.build_with_columns(scaled.columns, &at);
            status.convexified |= self.predictor.convexified();
            match solver {
                QpSolver::Dense => {
                    let LsqOutcome {
                        iterations,
                        converged,
                    } = self.predictor.solve(s.predictor_max_iterations);
                    status.predictor_iterations += iterations;
                    status.iteration_limit_hit |= !converged;
                }
                #[cfg(feature = "reference")]
                QpSolver::Clarabel => self
                    .predictor
                    .solve_with_clarabel()
                    .map_err(|message| AllocError::ReferenceSolver { message })?,
            }
            let (nj, step) = (self.robot.joint_count(), self.predictor.step());
            for (j, joint) in self.robot.joints().iter().enumerate() {
                let limit = joint.rate_max_rad_s * self.run.dt_s;
                // Clamp away rounding: the rate and angle bounds hold exactly.
                let [lo, hi] = self.faults.joint_box(j, joint);
                self.alpha_new[j] = (self.alpha_new[j] + step[j])
                    .clamp(self.alpha[j] - limit, self.alpha[j] + limit)
                    .clamp(lo, hi);
            }
            let (lo, hi) = (&self.faults.thrust_lo, &self.faults.thrust_hi);
            let tolerance = s.converged_step_tolerance;
            small_step = step[..nj].iter().all(|d| d.abs() < tolerance);
            for (i, (f, d)) in self.iterate_forces.iter_mut().zip(&step[nj..]).enumerate() {
                let d = self.scaling.thrust_step(i, *d);
                small_step &= d.abs() < tolerance;
                *f = (*f + d).clamp(lo[i], hi[i]);
            }
            self.lambda_new = *self.predictor.multipliers();
            if iteration == 0 {
                rho = self.predictor.slack_weight_used();
                limit = f64::INFINITY;
            }
            if small_step {
                break;
            }
        }
        if cap > 1 && !small_step {
            status.iteration_limit_hit = true;
        }
        let threshold = s.slack_active_threshold;
        status.slack_active = self.predictor.slack().iter().any(|v| v.abs() > threshold);
        self.project_multipliers();
        Ok(())
    }

    /// Corrector at `A(alpha_new)`, then the dead zone (see [`Allocator::dead_zone`]) and,
    /// with the `electrical` objective, the re-weighted solves.
    fn correct(&mut self, wrench: &Vector6<f64>, status: &mut Status) {
        let mut w: [f64; WRENCH] = (*wrench).into();
        self.corrected.copy_from_slice(&self.forces);
        status.corrector_iterations = 0;
        self.solve_main(&w, status);
        // While the joints travel to a new basin they pass through configurations where
        // meeting the demand can cost far more than it does at either end (near a singular
        // configuration thrusters fight each other for a tiny torque). There the part of
        // the demand priced above the multiplier limit per unit (dJ/dw = lambda) is left to
        // the residual for those samples and the rest is met exactly.
        // The estimate is also the travel's multipliers (unless re-solved below).
        let gram = status
            .travelling
            .then(|| multiplier_gram(&self.a, &self.thrust_weights, &self.settings));
        let price = if let Some(gram) = &gram {
            self.lambda_new = multiplier_estimate(gram.as_ref(), &self.a, &self.corrected);
            self.lambda_new.norm()
        } else {
            0.0
        };
        if price > self.multiplier_limit {
            let weights = &self.thrust_weights;
            let shaped = affordable_demand(&self.a, weights, wrench, self.multiplier_limit)
                .filter(|shaped| shaped != wrench);
            if let Some(shaped) = shaped {
                w = shaped.into();
                self.solve_main(&w, status);
                status.price_capped = true;
                let gram = gram.as_ref().and_then(Option::as_ref);
                self.lambda_new = multiplier_estimate(gram, &self.a, &self.corrected);
            }
        }
        self.unpin_thrusts();
        self.continuous.copy_from_slice(&self.corrected);
        if self.thrust_level_cost {
            self.thrust_level(&w, status);
        } else {
            self.out.forces_n.copy_from_slice(&self.continuous);
        }
    }

    /// The `pinned` corrector at the thrust weights, on the whole thrust box.
    fn unpin_thrusts(&mut self) {
        self.weights.copy_from_slice(&self.thrust_weights);
        self.pinned.set_thrust_weights(&self.weights);
        self.base_lo.copy_from_slice(&self.faults.thrust_lo);
        self.base_hi.copy_from_slice(&self.faults.thrust_hi);
    }

    /// From the continuous optimum in `continuous` (at the matrix in `a`): the dead zone,
    /// and with the `electrical` objective the re-weighted solves, into `out.forces_n`.
    fn thrust_level(&mut self, w: &[f64; WRENCH], status: &mut Status) {
        self.dead_zone(w, status);
        self.out.forces_n.copy_from_slice(&self.dead_zone_best);
        if self.settings.objective == Objective::Electrical {
            self.electrical(w, status);
        }
    }

    /// With the `electrical` objective in `dynamic` mode: prices this sample's share of
    /// the supervisor's pass ([`Supervisor::electrical_probe`]), at most
    /// `electrical_points_per_step` configurations. Runs before this sample's own
    /// allocation, whose buffers it uses: every one of them is written afresh after it.
    /// Returns how many it priced.
    fn price_electrical_probes(&mut self) -> usize {
        let budget = self.settings.supervisor.electrical_points_per_step;
        for priced in 0..budget {
            let Some(supervisor) = &mut self.supervisor else {
                return priced;
            };
            let Some(demand) = supervisor.electrical_probe(&self.alpha, &mut self.probe_alpha)
            else {
                return priced;
            };
            let value = self.electrical_value_at_probe(&demand);
            if let Some(supervisor) = &mut self.supervisor {
                supervisor.record_electrical(value);
            }
        }
        budget
    }

    /// The exact electrical allocation's value (table power plus wrench error, W) of
    /// `demand` at the angles `probe_alpha`, from zero thrust.
    fn electrical_value_at_probe(&mut self, demand: &Vector6<f64>) -> f64 {
        self.faults
            .columns_into(&self.robot, &self.probe_alpha, &mut self.columns_new);
        fill_matrix(&self.columns_new, &mut self.a);
        let w: [f64; WRENCH] = (*demand).into();
        let mut status = Status::default();
        self.unpin_thrusts();
        self.corrected.fill(0.0);
        self.solve_continuous(&w, &mut status);
        self.thrust_level(&w, &mut status);
        self.electrical_value(&self.out.forces_n, &w)
    }

    /// The dead zone, from `continuous` (the optimum within `base_lo..base_hi` at the
    /// `pinned` corrector's weights) into `dead_zone_best`.
    ///
    /// `exact`: the branch and bound of [`crate::thrust_cost`]. `candidates`: every
    /// thrust that `ThrusterModel::compensate` changes is pinned at its rounded value and
    /// the corrector is solved once more, so the other thrusters make up the difference;
    /// with `round-to-min` also with them pinned at zero; and no thrust at all. The
    /// cheapest candidate is kept.
    fn dead_zone(&mut self, w: &[f64; WRENCH], status: &mut Status) {
        let models = self.robot.thruster_models();
        // Without a thrust inside the dead zone, the continuous optimum is the exact one.
        let kept = |(m, &f): (&ThrusterModel, &f64)| m.compensate(f) == f;
        if models.iter().zip(&self.continuous).all(kept) {
            self.dead_zone_best.copy_from_slice(&self.continuous);
            return;
        }
        if self.settings.dead_zone_search == DeadZoneSearch::Exact {
            let SearchOutcome {
                nodes,
                iterations,
                node_limit_hit,
                iteration_limit_hit,
            } = self.search.solve(
                &mut self.pinned,
                &self.a,
                w,
                [&self.base_lo, &self.base_hi],
                &self.continuous,
                self.settings.corrector_max_iterations,
                self.settings.dead_zone_max_nodes,
                &mut self.dead_zone_best,
            );
            status.dead_zone_nodes += nodes;
            status.corrector_iterations += iterations;
            status.node_limit_hit |= node_limit_hit;
            status.iteration_limit_hit |= iteration_limit_hit;
            return;
        }
        for (i, model) in models.iter().enumerate() {
            let f = self.continuous[i];
            let commanded = model.compensate(f);
            if commanded != f {
                self.pin_lo[i] = commanded;
                self.pin_hi[i] = commanded;
            } else {
                self.pin_lo[i] = self.base_lo[i];
                self.pin_hi[i] = self.base_hi[i];
            }
        }
        self.resolve_pinned(w, status);
        std::mem::swap(&mut self.dead_zone_best, &mut self.candidate);
        let round_to_min = |m: &ThrusterModel| m.dead_zone() == DeadZone::RoundToMin;
        if self.robot.thruster_models().iter().any(round_to_min) {
            // Rounding every small thrust up can overshoot a small demand by more than the
            // demand itself (seven thrusters at their smallest thrust for a 0.5 N surge), so
            // the same thrusts pinned at zero are tried too; of the candidates, the one with
            // the lowest eq. (15) objective at the thrusts the thrusters make is kept.
            for (lo, hi) in self.pin_lo.iter_mut().zip(&mut self.pin_hi) {
                if lo == hi {
                    (*lo, *hi) = (0.0, 0.0);
                }
            }
            self.resolve_pinned(w, status);
            self.keep_cheaper_candidate();
        }
        // A re-solve can push other thrusts into the dead zone, and their rounding can
        // unbalance the rest (near a singular configuration, where they fight each other):
        // no thrust at all is the last candidate.
        self.candidate.fill(0.0);
        self.keep_cheaper_candidate();
    }

    /// The `electrical` objective from the effort allocation in `out.forces_n`: up to
    /// `electrical_iterations` re-weighted solves (thrust weights from the power model at
    /// the best allocation so far, then the dead zone), each kept only if the electrical
    /// value (table power plus the wrench error) falls; then each working thruster pinned
    /// off in turn, the best kept if it lowers the value.
    fn electrical(&mut self, w: &[f64; WRENCH], status: &mut Status) {
        let mut best = self.electrical_value(&self.out.forces_n, w);
        for _ in 0..self.settings.electrical_iterations {
            self.reweight();
            self.solve_continuous(w, status);
            self.dead_zone(w, status);
            let value = self.electrical_value(&self.dead_zone_best, w);
            if value >= best {
                break;
            }
            best = value;
            std::mem::swap(&mut self.out.forces_n, &mut self.dead_zone_best);
        }
        self.reweight();
        let mut switched = false;
        for i in 0..self.out.forces_n.len() {
            if self.out.forces_n[i] == 0.0 {
                continue;
            }
            self.base_lo.copy_from_slice(&self.faults.thrust_lo);
            self.base_hi.copy_from_slice(&self.faults.thrust_hi);
            (self.base_lo[i], self.base_hi[i]) = (0.0, 0.0);
            self.solve_continuous(w, status);
            self.dead_zone(w, status);
            let value = self.electrical_value(&self.dead_zone_best, w);
            if value < best {
                best = value;
                switched = true;
                std::mem::swap(&mut self.switched_off, &mut self.dead_zone_best);
            }
        }
        if switched {
            self.out.forces_n.copy_from_slice(&self.switched_off);
        }
    }

    /// The `pinned` corrector's thrust weights from the power model at `out.forces_n`.
    fn reweight(&mut self) {
        let each = self.weights.iter_mut().zip(&self.power);
        for ((weight, power), &f) in each.zip(&self.out.forces_n) {
            *weight = power.weight(f).sqrt();
        }
        self.pinned.set_thrust_weights(&self.weights);
    }

    /// The `pinned` corrector within `base_lo..base_hi` from `corrected`, into
    /// `continuous`.
    fn solve_continuous(&mut self, w: &[f64; WRENCH], status: &mut Status) {
        self.continuous.copy_from_slice(&self.corrected);
        let outcome = self.pinned.solve(
            &self.a,
            w,
            &self.base_lo,
            &self.base_hi,
            &mut self.continuous,
            self.settings.corrector_max_iterations,
        );
        status.count_corrector(outcome);
    }

    /// Table power of `forces` (W) plus the wrench error `||W_B (A F - w)||^2`.
    fn electrical_value(&self, forces: &[f64], w: &[f64; WRENCH]) -> f64 {
        // Every thruster has a table: `new` refuses `electrical` otherwise.
        let power = self.robot.power_sum_w(forces).unwrap_or(f64::INFINITY);
        let made = wrench_made(&self.a, forces);
        let error: f64 = (0..WRENCH)
            .map(|k| (self.settings.wrench_weights[k] * (made[k] - w[k])).powi(2))
            .sum();
        power + error
    }

    /// The main corrector at `A(alpha_new)` for the demand `w`, from `corrected` (the warm
    /// start) into `corrected`.
    fn solve_main(&mut self, w: &[f64; WRENCH], status: &mut Status) {
        let outcome = self.corrector.solve(
            &self.a,
            w,
            &self.faults.thrust_lo,
            &self.faults.thrust_hi,
            &mut self.corrected,
            self.settings.corrector_max_iterations,
        );
        status.count_corrector(outcome);
    }

    /// Keeps `candidate` as the dead zone's result if eq. (15)'s objective is lower there.
    fn keep_cheaper_candidate(&mut self) {
        if self.pinned.objective(&self.candidate) < self.pinned.objective(&self.dead_zone_best) {
            std::mem::swap(&mut self.dead_zone_best, &mut self.candidate);
        }
    }

    /// The corrector re-solved from the continuous optimum with the thrusts pinned in
    /// `pin_lo`/`pin_hi`, compensated, in `candidate`.
    fn resolve_pinned(&mut self, w: &[f64; WRENCH], status: &mut Status) {
        self.candidate.copy_from_slice(&self.continuous);
        let outcome = self.pinned.solve(
            &self.a,
            w,
            &self.pin_lo,
            &self.pin_hi,
            &mut self.candidate,
            self.settings.corrector_max_iterations,
        );
        status.count_corrector(outcome);
        for (f, model) in self.candidate.iter_mut().zip(self.robot.thruster_models()) {
            *f = model.compensate(*f);
        }
    }

    /// `pinv`: `F = W_F^-2 A^T (A W_F^-2 A^T + delta I)^-1 w` (the minimum of `||W_F F||` that
    /// makes `w`, damped), clipped to the box, then compensated.
    fn pseudo_inverse(&mut self, wrench: &Vector6<f64>) {
        let mut gram = nalgebra::Matrix6::identity() * self.settings.pinv_damping;
        for i in 0..self.robot.thruster_count() {
            let col = Vector6::from_column_slice(&self.a[i * WRENCH..(i + 1) * WRENCH]);
            gram += col * self.thrust_weights[i].powi(-2) * col.transpose();
        }
        // Positive definite: gram >= delta I with delta > 0 (validated).
        let y = gram
            .cholesky()
            .map_or_else(Vector6::zeros, |c| c.solve(wrench));
        for i in 0..self.robot.thruster_count() {
            let col = Vector6::from_column_slice(&self.a[i * WRENCH..(i + 1) * WRENCH]);
            self.corrected[i] = self.thrust_weights[i].powi(-2) * col.dot(&y);
        }
        // A thrust that is zero in exact arithmetic comes out as a trace of the damping,
        // which the dead zone's `round-to-min` would turn into the smallest thrust (0.39 N
        // on a T200 that should be idle).
        let largest = self.corrected.iter().fold(0.0, |m: f64, f| m.max(f.abs()));
        let (lo, hi) = (&self.faults.thrust_lo, &self.faults.thrust_hi);
        for (i, f) in self.corrected.iter_mut().enumerate() {
            let exact = if f.abs() <= PINV_ROUNDING * largest {
                0.0
            } else {
                *f
            };
            *f = exact.clamp(lo[i], hi[i]);
            self.out.forces_n[i] = self.robot.thruster_model(i).compensate(*f);
        }
    }

    /// Checks the outputs are finite, commits the state and fills the rest of the output.
    fn finish(&mut self, wrench: &Vector6<f64>, status: Status) -> Result<(), AllocError> {
        let finite = self.out.forces_n.iter().all(|f| f.is_finite())
            && self.corrected.iter().all(|f| f.is_finite())
            && self.alpha_new.iter().all(|a| a.is_finite())
            && self.lambda_new.iter().all(|l| l.is_finite());
        if !finite {
            self.forget_active_sets();
            return Err(AllocError::NonFiniteComputation);
        }
        self.alpha.copy_from_slice(&self.alpha_new);
        std::mem::swap(&mut self.columns, &mut self.columns_new);
        self.forces.copy_from_slice(&self.corrected);
        self.lambda = self.lambda_new;
        let unmet = wrench - wrench_made(&self.a, &self.corrected);
        // Met to what the weights aim at: eq. (15) leaves about |lambda| / (2 W_B^2) on an
        // axis on purpose (0.5 N at W_B = 10), so a low weight does not read as "unmet".
        let (threshold, limit) = (self.settings.slack_active_threshold, self.multiplier_limit);
        self.demand_met = unmet
            .iter()
            .zip(&self.settings.wrench_weights)
            .all(|(r, w)| r.abs() <= threshold.max(limit / (2.0 * w * w)));

        let out = &mut self.out;
        let faults = &self.faults;
        out.alpha_rad.copy_from_slice(&self.alpha);
        let achieved = wrench_made(&self.a, &out.forces_n);
        for (i, &f) in out.forces_n.iter().enumerate() {
            out.pwm_us[i] = self.robot.thruster_model(i).pwm_us(f);
            out.saturated[i] =
                !faults.out[i] && (f <= faults.thrust_lo[i] || f >= faults.thrust_hi[i]);
        }
        out.wrench_desired = *wrench;
        out.wrench_achieved = achieved;
        out.residual = wrench - achieved;
        out.unattainable = unmet;
        out.energy = out.forces_n.iter().map(|f| f * f).sum();
        out.status = status;
        (out.status.thrusters_out, out.status.joints_stuck) = faults.counts;
        Ok(())
    }
}
