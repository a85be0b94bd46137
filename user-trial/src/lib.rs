//! A user's crate: `rauv-allocator` with its default features only (no Clarabel), on three
//! vehicles built from its public API, checked in `tests/` against references written
//! here ([`reference`]).

pub mod reference;
pub mod vehicles;

use rauv_allocator::nalgebra::{DMatrix, DVector, Vector6};
use rauv_allocator::rauv_geometry::Robot;
use rauv_allocator::{Allocation, Allocator, Mode, RunContext, Settings};

use reference::{box_qp_at, grid_optimum, objective, AngleOptimum, GridSearch, Weights};

/// A small deterministic generator (SplitMix64), so that every run sees the same demands.
pub struct Rng(u64);

impl Rng {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        // The top 53 bits: every double of [0, 1) with that spacing.
        (z >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

/// A demand `w = A(alpha) F` made at random angles of the joint box with random thrusts
/// within `fraction` of the thrust limits: attainable by construction.
pub fn attainable_demand(robot: &Robot, fraction: f64, rng: &mut Rng) -> Vector6<f64> {
    let alpha: Vec<f64> = robot
        .joints()
        .iter()
        .map(|j| rng.uniform(j.min_rad, j.max_rad))
        .collect();
    let forces: Vec<f64> = robot
        .thruster_models()
        .iter()
        .map(|m| fraction * m.max_thrust_n().min(-m.min_thrust_n()) * rng.uniform(-1.0, 1.0))
        .collect();
    wrench_of(&robot.configuration_matrix(&alpha), &forces)
}

/// `A F` as a wrench.
pub fn wrench_of(a: &DMatrix<f64>, forces: &[f64]) -> Vector6<f64> {
    let w = a * DVector::from_column_slice(forces);
    Vector6::from_iterator(w.iter().copied())
}

/// Holds `w` for `samples` samples in `dynamic` mode from the joints' reference angles
/// (F = 0) and returns the last output.
pub fn hold(robot: &Robot, settings: &Settings, w: &Vector6<f64>, samples: usize) -> Allocation {
    let run = RunContext::new(Mode::Dynamic, SAMPLE_TIME_S);
    let mut allocator =
        Allocator::new(robot.clone(), run, settings.clone()).expect("valid settings");
    for _ in 1..samples {
        allocator.step(w).expect("a finite demand");
    }
    allocator.step(w).expect("a finite demand").clone()
}

/// The paper's sample time (s), the allocator's default.
pub const SAMPLE_TIME_S: f64 = 0.1;

/// One held demand against the references.
#[derive(Clone, Debug)]
pub struct Settled {
    /// The demand.
    pub w: Vector6<f64>,
    /// The settled angles (deg).
    pub settled_deg: Vec<f64>,
    /// The corrector's objective at the settled thrusts and angles.
    pub objective: f64,
    /// Largest difference between the settled thrusts and the exact box QP at the settled
    /// angles, over the thrust limit.
    pub thrust_error: f64,
    /// Relative difference of their objectives.
    pub objective_error: f64,
    /// Thrusts at a bound in that exact solution.
    pub at_bound: usize,
    /// The best angles over the grid, refined (deg), and their objective.
    pub best_deg: Vec<f64>,
    pub best_objective: f64,
    /// |residual| of the settled allocation (N, N m mixed).
    pub residual: f64,
    /// The last sample was still travelling to the supervisor's target with part of the
    /// demand priced above the multiplier limit: its thrusts are then not eq. (15)'s
    /// optimum (as documented), and check (a) does not apply.
    pub price_capped: bool,
    /// The last sample was travelling to the supervisor's target (the predictor at rest).
    pub travelling: bool,
}

/// Objectives are compared above this floor: a zero demand's ratio is 1, not 0 / 0. In the
/// objective's units (N^2 at W_F = 1): 1 mN on one thruster.
const OBJECTIVE_FLOOR: f64 = 1e-6;

impl Settled {
    /// Settled objective over the best over the grid.
    pub fn ratio(&self) -> f64 {
        (self.objective + OBJECTIVE_FLOOR) / (self.best_objective + OBJECTIVE_FLOOR)
    }
}

/// Holds `w` and compares the result with the exact box QP at the settled angles and with
/// `best`, the best angles found for `w` by [`reference::grid_optimum`] (with the weights of
/// `settings`).
pub fn settle_and_compare(
    robot: &Robot,
    settings: &Settings,
    w: &Vector6<f64>,
    samples: usize,
    best: &AngleOptimum,
) -> Settled {
    let weights = Weights::of(settings);
    let out = hold(robot, settings, w, samples);
    let a = robot.configuration_matrix(&out.alpha_rad);
    let settled_objective = objective(&a, w, &weights, &out.forces_n);
    let exact = box_qp_at(robot, &out.alpha_rad, w, &weights);
    let limit = robot
        .thruster_models()
        .iter()
        .map(|m| m.max_thrust_n().max(-m.min_thrust_n()))
        .fold(0.0, f64::max);
    let thrust_error = largest_thrust_error(&out.forces_n, &exact.forces_n, limit);
    Settled {
        w: *w,
        settled_deg: out.alpha_rad.iter().map(|a| a.to_degrees()).collect(),
        objective: settled_objective,
        thrust_error,
        objective_error: (settled_objective - exact.objective).abs()
            / (exact.objective + OBJECTIVE_FLOOR),
        at_bound: exact.at_bound,
        best_deg: best.alpha_rad.iter().map(|a| a.to_degrees()).collect(),
        best_objective: best.objective,
        residual: out.residual.norm(),
        price_capped: out.status.price_capped,
        travelling: out.status.travelling,
    }
}

/// The share of cases within `within` of the reference, the worst ratio, and how many
/// beat the reference by more than `within` (where the reference, not the allocator, is
/// short).
pub fn summary(cases: &[Settled], within: f64) -> (f64, f64, usize) {
    let inside = cases.iter().filter(|c| c.ratio() <= within).count();
    let worst = cases.iter().map(Settled::ratio).fold(0.0, f64::max);
    let beaten = cases.iter().filter(|c| c.ratio() < 1.0 / within).count();
    (inside as f64 / cases.len() as f64, worst, beaten)
}

/// The largest difference of two thrust vectors over the thrust limit.
pub fn largest_thrust_error(got: &[f64], exact: &[f64], limit: f64) -> f64 {
    got.iter()
        .zip(exact)
        .map(|(f, e)| (f - e).abs() / limit)
        .fold(0.0, f64::max)
}

/// Check (a): thrusts (of the limit) and objective agree with the exact box QP to this.
pub const TOLERANCE: f64 = 1e-6;
/// Check (b): a settled objective within 1 % of the reference counts as found.
pub const WITHIN: f64 = 1.01;

/// Random demands to hold, the same for every settings variant.
#[derive(Clone, Copy, Debug)]
pub struct HeldPlan {
    /// How many demands.
    pub demands: usize,
    /// Demand `k` is made with thrusts within `fractions[k % len]` of the limits.
    pub fractions: &'static [f64],
    /// Samples each demand is held.
    pub hold_samples: usize,
    /// The reference's grid.
    pub grid: GridSearch,
    /// The generator's seed.
    pub seed: u64,
}

/// Every demand of `plan` held with each of `variants` (which must share the corrector's
/// weights, so one reference serves them all), each printed and checked against (a);
/// the cases per variant, in demand order.
///
/// # Panics
/// Where a settled allocation that is not price-capped differs from the exact box QP by
/// more than [`TOLERANCE`].
pub fn held_cases(
    robot: &Robot,
    variants: &[(&str, Settings)],
    plan: &HeldPlan,
) -> Vec<Vec<Settled>> {
    let weights = Weights::of(&variants[0].1);
    let mut rng = Rng::new(plan.seed);
    let mut cases = vec![Vec::new(); variants.len()];
    for k in 0..plan.demands {
        let fraction = plan.fractions[k % plan.fractions.len()];
        let w = attainable_demand(robot, fraction, &mut rng);
        let best = grid_optimum(robot, &w, &weights, plan.grid);
        for ((name, settings), cases) in variants.iter().zip(cases.iter_mut()) {
            let c = settle_and_compare(robot, settings, &w, plan.hold_samples, &best);
            println!(
                "{} {name} {k:3}: ratio {:9.4} settled {:7.2?} deg ({:.4e}) best {:7.2?} deg \
                 ({:.4e}) |r| {:.1e} at bound {}{}{}",
                robot.name(),
                c.ratio(),
                c.settled_deg,
                c.objective,
                c.best_deg,
                c.best_objective,
                c.residual,
                c.at_bound,
                if c.travelling { " travelling" } else { "" },
                if c.price_capped { " price-capped" } else { "" },
            );
            assert!(
                c.price_capped || c.thrust_error <= TOLERANCE && c.objective_error <= TOLERANCE,
                "{name} demand {k}: thrusts off the exact box QP by {:.1e}, objective by {:.1e}",
                c.thrust_error,
                c.objective_error
            );
            cases.push(c);
        }
    }
    cases
}
