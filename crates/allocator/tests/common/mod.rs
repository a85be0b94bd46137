//! Shared helpers of the allocator's integration tests.
#![allow(dead_code)] // each test file uses a subset

use nalgebra::{DMatrix, DVector, Vector6};
use rauv_geometry::Robot;

/// The shipped karst robot.
pub fn karst() -> Robot {
    Robot::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/robots/karst.toml"
    ))
    .expect("the shipped robot loads")
}

/// `A(alpha) F`, through the geometry crate's dense matrix (independent of the allocator).
pub fn wrench_of(robot: &Robot, alpha: &[f64], forces: &[f64]) -> Vector6<f64> {
    let w = robot.configuration_matrix(alpha) * DVector::from_column_slice(forces);
    Vector6::from_column_slice(w.as_slice())
}

/// `d(A(alpha) F)/d alpha` (6 x J) by central differences of the dense matrix.
pub fn jalpha_fd(robot: &Robot, alpha: &[f64], forces: &[f64]) -> DMatrix<f64> {
    let h = 1e-6;
    let mut j = DMatrix::zeros(6, alpha.len());
    for k in 0..alpha.len() {
        let (mut up, mut down) = (alpha.to_vec(), alpha.to_vec());
        up[k] += h;
        down[k] -= h;
        let d = (wrench_of(robot, &up, forces) - wrench_of(robot, &down, forces)) / (2.0 * h);
        j.set_column(k, &d);
    }
    j
}

/// The Lagrangian `||F||^2 - lambda^T (A(alpha) F - w)` at `x = (alpha, F)`.
pub fn lagrangian(robot: &Robot, x: &[f64], lambda: &Vector6<f64>, w: &Vector6<f64>) -> f64 {
    let nj = robot.joint_count();
    let (alpha, forces) = x.split_at(nj);
    let f2: f64 = forces.iter().map(|f| f * f).sum();
    f2 - lambda.dot(&(wrench_of(robot, alpha, forces) - w))
}

/// Hessian of the Lagrangian in `x = (alpha, F)` by second-order central differences.
pub fn hessian_fd(
    robot: &Robot,
    x: &[f64],
    lambda: &Vector6<f64>,
    w: &Vector6<f64>,
) -> DMatrix<f64> {
    let h = 1e-4;
    let n = x.len();
    let l = |x: &[f64]| lagrangian(robot, x, lambda, w);
    let mut hess = DMatrix::zeros(n, n);
    for a in 0..n {
        for b in 0..n {
            let p = |da: f64, db: f64| {
                let mut y = x.to_vec();
                y[a] += da;
                y[b] += db;
                l(&y)
            };
            hess[(a, b)] = (p(h, h) - p(h, -h) - p(-h, h) + p(-h, -h)) / (4.0 * h * h);
        }
    }
    hess
}

/// Eq. (15)'s objective `||W_F F||^2 + ||W_B (A F - w)||^2` at the thrusts `forces`, with
/// the default weights, written out independently of the corrector.
pub fn corrector_objective(robot: &Robot, alpha: &[f64], forces: &[f64], w: &Vector6<f64>) -> f64 {
    let s = rauv_allocator::Settings::default();
    let wrench_error = wrench_of(robot, alpha, forces) - w;
    let thrust_part: f64 = forces.iter().map(|f| (s.thrust_weight * f).powi(2)).sum();
    let wrench_part: f64 = wrench_error
        .iter()
        .zip(&s.wrench_weights)
        .map(|(e, wb)| (wb * e).powi(2))
        .sum();
    thrust_part + wrench_part
}

/// A tiny deterministic generator (xorshift64) for test data outside proptest.
pub struct Rng(pub u64);

impl Rng {
    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        lo + (hi - lo) * (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

// ---------------------------------------------------------------------------------------
// The global optimum of a held demand: robots without a dead zone, attainable demands and
// the grid reference (the yardstick of tests/global.rs; a benchmark or an oracle can reuse
// `global_optimum`).
// ---------------------------------------------------------------------------------------

use rauv_allocator::corrector::Corrector;
use rauv_allocator::{Allocation, Allocator, Mode, RunContext, Settings};
use rauv_geometry::thruster::{parse_table, TableRow};
use rauv_geometry::{DeadZone, ThrusterModel};

/// A shipped robot file, `scenarios/robots/NAME.toml`.
pub fn shipped_robot(name: &str) -> Robot {
    let path = format!(
        "{}/../../scenarios/robots/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    Robot::from_file(path).expect("the shipped robot loads")
}

/// The shipped three-joint, four-thruster tilt robot.
pub fn tilt3() -> Robot {
    shipped_robot("tilt3")
}

/// The smallest non-zero thrust (N) of [`t200_without_dead_zone`] on each side: the most
/// its `compensate` rounds. That moves the wrench by under 2e-9 (the columns of A have norm
/// below 2 on karst and tilt3) and the energy by under 1e-17 N^2, far below every tolerance
/// of the global tests (1e-4 N of residual, 1e-4 relative energy).
pub const NO_DEAD_ZONE_SMALLEST_N: f64 = 1e-9;

/// The T200 16 V bench table without its dead zone.
///
/// `ThrusterModel::compensate` rounds every non-zero thrust smaller than the table's
/// smallest non-zero thrust on its side (the T200's rows from 1472 to 1528 us have zero
/// thrust, so 0.39 N each way) to zero or to that smallest thrust; that rounding, not the
/// configuration, then decides small demands. Here the zero rows are dropped and the table
/// crosses zero continuously: rows of -/+[`NO_DEAD_ZONE_SMALLEST_N`] at 1499 / 1501 us
/// around a zero row at the neutral 1500 us, with a zero-width dead band there (which
/// `ThrusterModel::new` accepts), so the thrust ramps linearly from the last reverse row
/// (1468 us) to the first forward one (1532 us). The thrust range, i.e. the allocation
/// problem's box, is the T200's.
pub fn t200_without_dead_zone() -> ThrusterModel {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/thrusters/t200-16v.csv"
    );
    let text = std::fs::read_to_string(path).expect("the T200 table is readable");
    let table = parse_table(&text).expect("the T200 table parses");
    let neutral_us = 1500.0;
    let tiny = NO_DEAD_ZONE_SMALLEST_N;
    // The model requires power wherever thrust is non-zero; 1 mW at the ramp rows, below
    // the table's smallest entry (0.8 W), keeps power increasing away from neutral.
    let row = |pwm_us, thrust_n: f64| TableRow {
        pwm_us,
        thrust_n,
        power_w: if thrust_n == 0.0 { 0.0 } else { 1e-3 },
    };
    let side = |forward: bool| {
        table.iter().copied().filter(move |r| {
            if forward {
                r.thrust_n > 0.0 && r.pwm_us > neutral_us
            } else {
                r.thrust_n < 0.0 && r.pwm_us < neutral_us
            }
        })
    };
    let rows: Vec<TableRow> = side(false)
        .chain([
            row(neutral_us - 1.0, -tiny),
            row(neutral_us, 0.0),
            row(neutral_us + 1.0, tiny),
        ])
        .chain(side(true))
        .collect();
    ThrusterModel::new(
        rows,
        [neutral_us, neutral_us],
        neutral_us,
        DeadZone::RoundToZero,
    )
    .expect("the continuous T200 table is valid")
}

/// `robot` with [`t200_without_dead_zone`] thrusters: the same geometry, joints and thrust
/// limits (checked), so the allocation problem is unchanged and only the rounding of small
/// thrusts is gone.
pub fn without_dead_zone(robot: &Robot) -> Robot {
    let thruster = t200_without_dead_zone();
    assert_eq!(
        thruster.min_thrust_n(),
        robot.thruster_model(0).min_thrust_n()
    );
    assert_eq!(
        thruster.max_thrust_n(),
        robot.thruster_model(0).max_thrust_n()
    );
    with_thruster_model(robot, thruster)
}

/// `robot` with every thruster of the model `model`.
pub fn with_thruster_model(robot: &Robot, model: ThrusterModel) -> Robot {
    let (joints, mounts) = (robot.joints().to_vec(), robot.mounts().to_vec());
    let models = vec![model; mounts.len()];
    Robot::new(robot.name(), joints, mounts, models).expect("the same robot with another model")
}

/// Holds the demand `w` for `samples` samples from the angles `start` (F = 0, lambda = 0)
/// and returns the last sample's output.
pub fn hold(
    robot: &Robot,
    run: RunContext,
    settings: &Settings,
    start: &[f64],
    w: &Vector6<f64>,
    samples: usize,
) -> Allocation {
    let mut alloc = Allocator::new(robot.clone(), run, settings.clone()).expect("valid settings");
    alloc
        .reset(start)
        .expect("the start is inside the joint box");
    for _ in 1..samples {
        alloc.step(w).expect("a finite demand");
    }
    alloc.step(w).expect("a finite demand").clone()
}

/// A demand attainable by construction: `w = A(alpha) F` for the angles `alpha_rad` and
/// the thrusts `forces_n` (inside the thrust box).
#[derive(Clone, Debug)]
pub struct AttainableDemand {
    /// The demand (N, N m).
    pub w: Vector6<f64>,
    /// The angles it was made at (rad).
    pub alpha_rad: Vec<f64>,
    /// The thrusts it was made with (N).
    pub forces_n: Vec<f64>,
}

/// The fraction of each thrust limit the random demands' thrusts stay within. A quarter
/// (about +-10 N reverse, +13 N forward on the T200) gives demands of a few to 20 N and a
/// few N m, the size of the reported failures, attainable with margin where they
/// were made.
pub const DEMAND_THRUST_FRACTION: f64 = 0.25;

/// `w = A(alpha) F` from fractions: `alpha_fraction` in [0, 1] per joint (0 = lower limit)
/// and `thrust_fraction` in [-1, 1] per thruster (of [`DEMAND_THRUST_FRACTION`] of the
/// reverse / forward limit).
pub fn attainable_demand(
    robot: &Robot,
    alpha_fraction: &[f64],
    thrust_fraction: &[f64],
) -> AttainableDemand {
    let alpha_rad = angles_from_fractions(robot, alpha_fraction);
    let (f_min, f_max) = (
        robot.thruster_model(0).min_thrust_n(),
        robot.thruster_model(0).max_thrust_n(),
    );
    let forces_n: Vec<f64> = thrust_fraction
        .iter()
        .map(|&t| DEMAND_THRUST_FRACTION * if t < 0.0 { -t * f_min } else { t * f_max })
        .collect();
    AttainableDemand {
        w: wrench_of(robot, &alpha_rad, &forces_n),
        alpha_rad,
        forces_n,
    }
}

/// [`attainable_demand`] with uniform random fractions.
pub fn random_attainable_demand(robot: &Robot, rng: &mut Rng) -> AttainableDemand {
    let alpha: Vec<f64> = (0..robot.joint_count())
        .map(|_| rng.uniform(0.0, 1.0))
        .collect();
    let thrust: Vec<f64> = (0..robot.thruster_count())
        .map(|_| rng.uniform(-1.0, 1.0))
        .collect();
    attainable_demand(robot, &alpha, &thrust)
}

/// The point of the joint box at `fraction` in [0, 1] per joint (0: the lower limit).
pub fn angles_from_fractions(robot: &Robot, fraction: &[f64]) -> Vec<f64> {
    assert_eq!(fraction.len(), robot.joint_count());
    robot
        .joints()
        .iter()
        .zip(fraction)
        .map(|(j, t)| j.min_rad + t * (j.max_rad - j.min_rad))
        .collect()
}

/// An allocator for `robot` in `mode` at 0.1 s with the default settings.
pub fn allocator(robot: &Robot, mode: Mode) -> Allocator {
    let run = RunContext {
        mode,
        ..RunContext::default()
    };
    Allocator::new(robot.clone(), run, Settings::default()).expect("default settings")
}

/// A uniform random point of the joint box (rad).
pub fn random_angles(robot: &Robot, rng: &mut Rng) -> Vec<f64> {
    robot
        .joints()
        .iter()
        .map(|j| rng.uniform(j.min_rad, j.max_rad))
        .collect()
}

/// The fixed-angle problem the reference minimises, eq. (15) with the settings' weights:
/// `min ||W_F F||^2 + ||W_B (A(alpha) F - w)||^2` over the thrust box, solved exactly by
/// the crate's corrector at one angle vector after another, warm-started from the last
/// solution (the corrector's tests show warm and cold starts agree to 1e-9 N).
pub struct FixedAngleProblem<'a> {
    robot: &'a Robot,
    w: Vector6<f64>,
    wrench_weights: Vector6<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    corrector: Corrector,
    forces: Vec<f64>,
    /// Corrector solves so far.
    pub solves: usize,
}

/// Eq. (15)'s optimum at one angle vector.
#[derive(Clone, Debug, PartialEq)]
pub struct FixedAngleOptimum {
    /// The angles (rad).
    pub alpha_rad: Vec<f64>,
    /// The optimal thrusts there (N).
    pub forces_n: Vec<f64>,
    /// Eq. (15)'s objective at them.
    pub objective: f64,
    /// `||F||^2` (N^2).
    pub energy: f64,
    /// `||A(alpha) F - w||` (N, N m), through the geometry crate's matrix.
    pub residual_norm: f64,
    /// The multipliers of `A F = w` in the NLP's convention (`dJ*/dw`): eq. (15)'s
    /// stationarity at a free thrust, `2 W_F^2 F = A^T 2 W_B^2 (w - A F)`, against the
    /// NLP's `2 F = A^T lambda`, makes them `lambda = 2 W_B^2 (w - A F)` for `W_F = 1`.
    pub multipliers: Vector6<f64>,
}

impl<'a> FixedAngleProblem<'a> {
    /// The problem of holding `w` on `robot` with the weights of `settings` (`W_F = 1`
    /// required, see [`FixedAngleOptimum::multipliers`]).
    pub fn new(robot: &'a Robot, settings: &Settings, w: &Vector6<f64>) -> Self {
        assert_eq!(
            settings.thrust_weight, 1.0,
            "the multipliers assume W_F = 1"
        );
        let n = robot.thruster_count();
        // A row not controlled is no part of the problem: here its weight is zero (the
        // allocator instead zeroes its row of A and of the demand).
        let controlled = settings.controlled_dofs;
        let wrench_weights = Vector6::from_fn(|k, _| {
            if controlled.controls_row(k) {
                settings.wrench_weights[k]
            } else {
                0.0
            }
        });
        let (lo, hi) = robot.thrust_limits_n();
        Self {
            robot,
            w: *w,
            wrench_weights,
            lo,
            hi,
            corrector: Corrector::new(n, &vec![1.0; n], wrench_weights.as_slice()),
            forces: vec![0.0; n],
            solves: 0,
        }
    }

    /// Eq. (15)'s optimal objective at `alpha`.
    pub fn objective(&mut self, alpha: &[f64]) -> f64 {
        let a = self.robot.configuration_matrix(alpha);
        // Far more than needed: each iteration changes one bound of one thruster.
        let cap = 100;
        let outcome = self.corrector.solve(
            a.as_slice(),
            &self.w.into(),
            &self.lo,
            &self.hi,
            &mut self.forces,
            cap,
        );
        assert!(outcome.converged, "the corrector converges at {alpha:?}");
        self.solves += 1;
        self.corrector.objective(&self.forces)
    }

    /// The optimum at `alpha`, with its energy, residual and multipliers.
    pub fn optimum(&mut self, alpha: &[f64]) -> FixedAngleOptimum {
        let objective = self.objective(alpha);
        let w2 = self.wrench_weights.component_mul(&self.wrench_weights);
        // On the rows allocated (those of a non-zero weight).
        let residual = (wrench_of(self.robot, alpha, &self.forces) - self.w)
            .zip_map(&w2, |r, w| if w > 0.0 { r } else { 0.0 });
        FixedAngleOptimum {
            alpha_rad: alpha.to_vec(),
            forces_n: self.forces.clone(),
            objective,
            energy: self.forces.iter().map(|f| f * f).sum(),
            residual_norm: residual.norm(),
            multipliers: -2.0 * w2.component_mul(&residual),
        }
    }
}

/// A residual up to this (N, N m) is a wrench the reference meets. Its corrector leaves
/// `|lambda| / (2 W_B^2)`: 5e-8 for multipliers up to 1e3 N and `W_B = 1e5`; an unattained
/// demand leaves at least millinewtons.
pub const REFERENCE_MET_N: f64 = 1e-6;

/// How [`global_optimum`] searches the joint box.
#[derive(Clone, Copy, Debug)]
pub struct GridReference {
    /// Grid spacing (deg) on every joint; each joint's upper limit is a grid value too.
    pub step_deg: f64,
    /// Samples of `converged` mode from each seed. A joint moves at most its rate limit
    /// per sample (3 deg on both robots), so this bounds how far a seed can travel too.
    pub refine_samples: usize,
    /// With `Some(samples)`, also seed from the local minima within each grid plane of each
    /// joint, refined for that many samples. Where the demand is attained only on curves of
    /// angles (tilt3) the grid's objective is the residual's penalty, so its minima of the
    /// box mark where a curve passes near a grid point, not where its energy is least: a
    /// curve crossing a plane leaves a minimum in that plane, and the refinement slides
    /// along the curve from there. The crossings come every step along the curve, so a
    /// few samples from the nearest one reach a minimum of its energy.
    pub plane_minima: Option<usize>,
}

/// The reference optimum of a held demand and how it was found.
#[derive(Clone, Debug)]
pub struct GlobalOptimum {
    /// The best point found: the least eq. (15) objective.
    pub best: FixedAngleOptimum,
    /// The best grid point (a candidate too, so `best` is never worse).
    pub grid_best: FixedAngleOptimum,
    /// The grid's local minima (see [`GridReference::plane_minima`]), each refined.
    pub seeds: usize,
    /// Corrector solves spent on the grid and the candidates.
    pub solves: usize,
}

impl GlobalOptimum {
    /// The reference meets the demand, i.e. the box allows the wrench.
    pub fn attainable(&self) -> bool {
        self.best.residual_norm <= REFERENCE_MET_N
    }
}

/// `converged` mode as the reference's local refinement: the given settings with two
/// changes.
/// - `slack_weight = 2 W_B^2`: the predictor's penalty `rho/2 ||s||^2` then equals the
///   corrector's `W_B^2 ||A F - w||^2`, so the SQP's fixed point is eq. (15)'s optimum at its
///   angles. With the default 1e6, the settled angles miss the wrench by `|lambda| / rho`,
///   which on tilt3 (no thrust redundancy left at the optimum) the corrector cannot make up.
/// - `multiplier_limit = 1e4`: the capped penalty trades a unit of residual for at most
///   `lambda_max` of energy, so the refinement would leave a demand unmet whose optimum
///   has larger multipliers; those of karst's and tilt3's reference optima reach 754 N
///   (tests/global.rs asserts each is below 1e4).
pub fn refinement_settings(settings: &Settings) -> Settings {
    let w_b = settings.wrench_weights[0];
    assert!(
        settings.wrench_weights.iter().all(|&x| x == w_b),
        "one slack weight matches equal wrench weights only"
    );
    Settings {
        slack_weight: 2.0 * w_b * w_b,
        multiplier_limit: Some(REFINEMENT_MULTIPLIER_LIMIT),
        ..settings.clone()
    }
}

/// See [`refinement_settings`].
pub const REFINEMENT_MULTIPLIER_LIMIT: f64 = 1e4;

/// The grid of one joint: `min, min + step, ...` and `max` itself.
fn joint_grid(min: f64, max: f64, step_deg: f64) -> Vec<f64> {
    let step = step_deg.to_radians();
    // A point within a thousandth of a step of `max` is `max` (k * step rounds).
    let count = ((max - min) / step - 1e-3).ceil().max(0.0) as usize;
    let mut values: Vec<f64> = (0..count).map(|k| min + k as f64 * step).collect();
    values.push(max);
    values
}

/// The reference optimum of holding `w` anywhere in the joint box: eq. (15) solved exactly
/// ([`FixedAngleProblem`]) on a grid over the box, then every local minimum of the grid
/// (no point of its 3^J - 1 neighbourhood lower; with [`GridReference::plane_minima`] also
/// those within a grid plane) refined by `converged` mode held from there
/// ([`refinement_settings`]: the exact-Hessian SQP iterated to convergence, within the
/// box), and the candidate with the least objective kept, the best grid point included,
/// then refined for `refine_samples` once more. The grid makes it global, up to basins that
/// no grid point's neighbourhood sees; the refinement makes it exact (to the SQP's
/// tolerance).
///
/// `robot` must have no dead zone (e.g. [`without_dead_zone`]), so that the refinement's
/// corrector solves the continuous problem; the weights are `settings`'.
pub fn global_optimum(
    robot: &Robot,
    settings: &Settings,
    w: &Vector6<f64>,
    how: GridReference,
) -> GlobalOptimum {
    let [reverse, forward] = robot.thruster_model(0).smallest_thrust_n();
    assert!(
        -reverse <= NO_DEAD_ZONE_SMALLEST_N && forward <= NO_DEAD_ZONE_SMALLEST_N,
        "the reference needs a robot without a dead zone"
    );
    let axes: Vec<Vec<f64>> = robot
        .joints()
        .iter()
        .map(|j| joint_grid(j.min_rad, j.max_rad, how.step_deg))
        .collect();
    let dims: Vec<usize> = axes.iter().map(Vec::len).collect();
    // Row-major: the last joint varies fastest.
    let strides: Vec<usize> = (0..dims.len())
        .map(|j| dims[j + 1..].iter().product())
        .collect();
    let total: usize = dims.iter().product();
    let coords = |k: usize| -> Vec<usize> {
        (0..dims.len())
            .map(|j| (k / strides[j]) % dims[j])
            .collect()
    };
    let alpha_at = |k: usize| -> Vec<f64> {
        coords(k)
            .iter()
            .enumerate()
            .map(|(j, &c)| axes[j][c])
            .collect()
    };
    let mut problem = FixedAngleProblem::new(robot, settings, w);
    let values: Vec<f64> = (0..total)
        .map(|k| problem.objective(&alpha_at(k)))
        .collect();
    // No neighbour lower: of all 3^J - 1, or with `plane = Some(j)` of those with k's
    // angle of joint j.
    let is_local_min = |k: usize, plane: Option<usize>| -> bool {
        let at = coords(k);
        (0..3usize.pow(dims.len() as u32)).all(|code| {
            let mut code = code;
            let mut other = 0;
            for j in 0..dims.len() {
                let offset = code % 3;
                code /= 3;
                if plane == Some(j) && offset != 1 {
                    // Off the plane: not a neighbour.
                    return true;
                }
                let c = (at[j] + offset).checked_sub(1);
                match c {
                    Some(c) if c < dims[j] => other += c * strides[j],
                    // Outside the grid: no neighbour there.
                    _ => return true,
                }
            }
            values[other] >= values[k]
        })
    };
    // Each seed with its samples; a minimum of the box is one in every plane through it.
    let minima: Vec<(usize, usize)> = (0..total)
        .filter_map(|k| {
            if is_local_min(k, None) {
                Some((k, how.refine_samples))
            } else {
                let in_a_plane = (0..dims.len()).any(|j| is_local_min(k, Some(j)));
                how.plane_minima.filter(|_| in_a_plane).map(|n| (k, n))
            }
        })
        .collect();
    let best_k = (0..total)
        .min_by(|&a, &b| values[a].total_cmp(&values[b]))
        .expect("a non-empty grid");
    let grid_best = problem.optimum(&alpha_at(best_k));
    let mut best = grid_best.clone();
    let converged = RunContext {
        mode: Mode::Converged,
        ..RunContext::default()
    };
    let mut refiner = Allocator::new(robot.clone(), converged, refinement_settings(settings))
        .expect("valid refinement settings");
    let mut refine = |start: &[f64], samples: usize| -> Vec<f64> {
        refiner.reset(start).expect("the seeds are in the box");
        let mut last = refiner.alpha_rad().to_vec();
        for _ in 0..samples {
            let moved = refiner
                .step(w)
                .expect("a finite demand")
                .alpha_rad
                .iter()
                .zip(&last)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            // Converged within the sample and not moved: the next samples repeat it.
            if moved == 0.0 {
                break;
            }
            last.copy_from_slice(refiner.alpha_rad());
        }
        last
    };
    for &(k, samples) in &minima {
        let candidate = problem.optimum(&refine(&alpha_at(k), samples));
        if candidate.objective < best.objective {
            best = candidate;
        }
    }
    // A plane seed's few samples may stop short of the curve (a residual of 1e-7 N makes
    // multipliers of 2e3 N, not the optimum's): the best is refined to the end.
    let polished = problem.optimum(&refine(&best.alpha_rad, how.refine_samples));
    if polished.objective < best.objective {
        best = polished;
    }
    GlobalOptimum {
        best,
        grid_best,
        seeds: minima.len(),
        solves: problem.solves,
    }
}

/// The minimiser of `||M x - b||^2` within `lo <= x <= hi` by brute force: every
/// assignment of each variable to free, its lower or its upper bound, the free ones by
/// least squares (SVD); of the assignments whose free variables land in the box, the
/// lowest objective. The optimum's own assignment is among them, so this is exact.
pub fn box_lsq_brute_force(m: &DMatrix<f64>, b: &DVector<f64>, lo: &[f64], hi: &[f64]) -> Vec<f64> {
    let n = m.ncols();
    let mut best = (f64::INFINITY, vec![0.0; n]);
    for code in 0..3usize.pow(n as u32) {
        let mut x = DVector::zeros(n);
        let mut free = Vec::new();
        let mut c = code;
        for i in 0..n {
            match c % 3 {
                0 => free.push(i),
                1 => x[i] = lo[i],
                _ => x[i] = hi[i],
            }
            c /= 3;
        }
        if !free.is_empty() {
            let rhs = b - m * &x;
            let solved = m.select_columns(&free).svd(true, true).solve(&rhs, 1e-14);
            let Ok(solution) = solved else { continue };
            for (k, &i) in free.iter().enumerate() {
                x[i] = solution[k];
            }
        }
        let inside = free
            .iter()
            .all(|&i| lo[i] - 1e-12 <= x[i] && x[i] <= hi[i] + 1e-12);
        let value = (m * &x - b).norm_squared();
        if inside && value < best.0 {
            best = (value, x.iter().copied().collect());
        }
    }
    best.1
}

/// Eq. (15) at `alpha` with the default wrench weights and the thrust weights
/// `thrust_weights` (one per thruster) for the thrusters `keep` (the others' columns
/// removed) within `[lo, hi]`, by brute force: the thrusts of every thruster (0 for those
/// not kept).
pub fn reduced_optimum(
    robot: &Robot,
    alpha: &[f64],
    w: &Vector6<f64>,
    thrust_weights: &[f64],
    keep: &[bool],
    lo: &[f64],
    hi: &[f64],
) -> Vec<f64> {
    let settings = Settings::default();
    let a = robot.configuration_matrix(alpha);
    let kept: Vec<usize> = (0..keep.len()).filter(|&i| keep[i]).collect();
    let cols = kept.len();
    let m = DMatrix::from_fn(6 + cols, cols, |r, c| {
        if r < 6 {
            settings.wrench_weights[r] * a[(r, kept[c])]
        } else if r - 6 == c {
            thrust_weights[kept[c]]
        } else {
            0.0
        }
    });
    let b = DVector::from_fn(6 + cols, |r, _| {
        if r < 6 {
            settings.wrench_weights[r] * w[r]
        } else {
            0.0
        }
    });
    let (klo, khi): (Vec<f64>, Vec<f64>) = kept.iter().map(|&i| (lo[i], hi[i])).unzip();
    let solution = box_lsq_brute_force(&m, &b, &klo, &khi);
    let mut forces = vec![0.0; keep.len()];
    for (c, &i) in kept.iter().enumerate() {
        forces[i] = solution[c];
    }
    forces
}

/// One default thrust weight per thruster of `robot`.
pub fn uniform(robot: &Robot) -> Vec<f64> {
    vec![Settings::default().thrust_weight; robot.thruster_count()]
}
