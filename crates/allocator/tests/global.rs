//! Global optimality of held demands: the yardstick of the configuration supervisor
//! (issue 7).
//!
//! A demand `w` held long enough should settle where `min ||F||^2 s.t. A(alpha) F = w`
//! over the thrust box *and the whole joint box* is least, whatever the start. The
//! reference is [`common::global_optimum`]: eq. (15) solved exactly on a grid over the
//! joint box, its local minima (on tilt3 those within each grid plane too) refined by
//! `converged` mode, the best kept; it is checked
//! here against the construction point of every demand, against an independent pattern
//! search and finer grids, and against the issue's numbers.
//!
//! The robots have no dead zone ([`common::without_dead_zone`]), so the comparison is
//! about the configuration, not the rounding of small thrusts: karst (two joints, seven
//! thrusters) and tilt3 (`scenarios/robots/tilt3.toml`: three joints, four thrusters,
//! where most of the wrench space is reachable only by tilting).
//!
//! The property the mode under test must show ([`MODE`]): of held demands from the
//! nominal start and from random starts, at least 95 % settle within 1 % of the reference
//! energy, none above 1.05 times it, and none is left unmet where the reference meets it.
//! The supervised `dynamic` mode, with its basin search (the paper's local scheme run
//! from spread starts once a demand has held, its ends priced by their value and the
//! spread the demand has shown), meets the bounds on all three robots (seen: karst 99.8 %
//! within 1 %, worst 1.024; tilt3 98.7 %, 1.038; the supply vessel 100 %, 1.010; none
//! unmet). Karst's and tilt3's runs also print the numbers without the basin search
//! (karst 94.1 %, worst 1.234; tilt3 28.0 %, 4.32, 109 unmet). Two ignored tests show what
//! the search's starts reach when each is held for the whole hold: the best of the
//! paper's `local` scheme held from a grid of starts ([`best_of_local_starts`]). The other
//! tests check the reference itself, and that no settled point beats it (so a wrong
//! reference would show). Run with `--nocapture` for the measured numbers.

mod common;

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use common::{
    angles_from_fractions, attainable_demand, global_optimum, hold, karst, random_angles,
    random_attainable_demand, shipped_robot, tilt3, without_dead_zone, AttainableDemand,
    FixedAngleProblem, GlobalOptimum, GridReference, Rng, REFINEMENT_MULTIPLIER_LIMIT,
};
use nalgebra::Vector6;
use proptest::prelude::*;
use proptest::test_runner::{FileFailurePersistence, TestRng, TestRunner};
use rauv_allocator::{
    Allocator, ControlledDofs, Dof, Mode, RunContext, Settings, SupervisorSettings,
};
use rauv_geometry::Robot;

/// The mode under test: the supervised configuration (the paper's scheme alone is
/// `Mode::Local`: 76.7 % of karst's cases within 1 %, worst 70.7x, 66 unmet).
const MODE: Mode = Mode::Dynamic;

/// [`MODE`] at the paper's sample time.
fn mode_run() -> RunContext {
    RunContext {
        mode: MODE,
        ..RunContext::default()
    }
}

/// Samples a demand is held (40 s at 0.1 s, as in the issue): a joint crosses its whole
/// range (45 deg on karst, 180 deg on tilt3) in 15 or 60 samples at its rate limit.
const HOLD_SAMPLES: usize = 400;

/// Settled within 1 % of the reference energy...
const WITHIN: f64 = 1.01;
/// ...for at least this fraction of the cases, and none above `WORST_RATIO`: issue 7's
/// target.
const TARGET: Bounds = Bounds {
    settled_fraction: 0.95,
    worst_ratio: 1.05,
};
/// The share of cases within 1 % and the largest ratio a run must show; every run must
/// also meet every demand.
#[derive(Clone, Copy)]
struct Bounds {
    settled_fraction: f64,
    worst_ratio: f64,
}

/// The reference is exact to the SQP's tolerance (the tests below find it within 1e-6 of
/// independent searches); a settled point may sit below it by this relative margin before
/// the reference counts as beaten, plus the first-order effect of its own residual
/// (`|lambda*| ||r||`).
const REFERENCE_MARGIN: f64 = 1e-4;

/// One robot's yardstick.
struct Yardstick {
    name: &'static str,
    /// The robot, without a dead zone.
    robot: Robot,
    /// The allocator's settings (mode [`MODE`]).
    settings: Settings,
    /// The start of the paper's scheme: karst at 45/45, tilt3 at 0/0/0.
    nominal_start: Vec<f64>,
    grid: GridReference,
    /// Random demands of the deterministic test, and random starts besides the nominal
    /// one for each.
    demands: usize,
    random_starts: usize,
    seed: u64,
    /// Other settings whose numbers are printed too, not asserted, and what they are.
    baseline: Option<(&'static str, Settings)>,
}

/// A residual above this (N, N m) is a demand left unmet with `settings`. At a settled
/// point that attains the demand, the predictor's penalty leaves `|lambda| / rho`, with
/// `|lambda|` projected onto `lambda_max` (the corrector removes it where thrust redundancy
/// is left, as on karst, not on tilt3): `lambda_max / rho` is the most an attained demand
/// keeps. 1e-4 on both yardsticks.
fn unmet_above(robot: &Robot, settings: &Settings) -> f64 {
    let allocator =
        Allocator::new(robot.clone(), mode_run(), settings.clone()).expect("valid settings");
    allocator.multiplier_limit() / settings.slack_weight
}

fn karst_yardstick() -> Yardstick {
    Yardstick {
        name: "karst",
        robot: without_dead_zone(&karst()),
        settings: Settings::default(),
        nominal_start: vec![45f64.to_radians(); 2],
        // 46 x 46 points.
        grid: GridReference {
            step_deg: 1.0,
            refine_samples: 60,
            plane_minima: None,
        },
        demands: 600,
        random_starts: 2,
        seed: 0x006b_6172_7374,
        // What the basin search adds.
        baseline: Some((
            "search_starts 0 (no basin search)",
            without_basin_search(Settings::default()),
        )),
    }
}

/// tilt3's settings. Its reference multipliers reach 197 N over the test's demands (about
/// 66 N median, 104 N at the 90th percentile): with four thrusters no redundancy is left
/// at a point that attains a 6-D demand, and the energy it needs rises steeply with it.
/// - `multiplier_limit` 1000: above the default (derived: 103) the capped penalty prefers a residual
///   to the energy such a demand needs, so with the defaults no mode can meet about a tenth
///   of these demands. 1000 is five times the largest reference multiplier
///   (`reference_multipliers_fit_the_settings` asserts each is below it).
/// - `slack_weight` 1e7: the residual a settled point keeps is then `|lambda| / rho <=
///   1e-4`, as on karst with the defaults, although here the corrector cannot remove it (no
///   redundancy). Against 1e6 it changed neither the cases within 1 % nor those unmet on
///   180 cases (measured).
const TILT3_MULTIPLIER_LIMIT: f64 = 1000.0;
const TILT3_SLACK_WEIGHT: f64 = 1e7;

fn tilt3_settings() -> Settings {
    Settings {
        multiplier_limit: Some(TILT3_MULTIPLIER_LIMIT),
        slack_weight: TILT3_SLACK_WEIGHT,
        ..Settings::default()
    }
}

/// `settings` with the basin search off.
fn without_basin_search(settings: Settings) -> Settings {
    Settings {
        supervisor: SupervisorSettings {
            search_starts: 0,
            ..settings.supervisor
        },
        ..settings
    }
}

fn tilt3_yardstick() -> Yardstick {
    Yardstick {
        name: "tilt3",
        robot: without_dead_zone(&tilt3()),
        settings: tilt3_settings(),
        nominal_start: vec![0.0; 3],
        // 1 deg would be 181^3 = 5.9e6 solves per demand. At 6 deg (31^3 = 29791) with
        // every local minimum refined, `tilt3_reference_does_not_depend_on_the_grid` finds
        // the same optima from 4 and 3 deg grids; 10 deg missed the best basin of one
        // demand in 200 (measured against 7.5, 6 and 5 deg, with the box's minima only).
        // The box's minima alone also missed a basin the mode found (the last regression
        // case: 56.96 N^2 at 58.6/-1.7/-3.7 deg, its nearest grid points 1e8, none a
        // minimum of the box), which the plane minima find (about 400 seeds per demand
        // instead of 25); with 4 samples they find it, with 2 not (measured), and the
        // regression case's optimum is the same as with 60.
        grid: GridReference {
            step_deg: 6.0,
            refine_samples: 60,
            plane_minima: Some(4),
        },
        demands: 150,
        random_starts: 2,
        seed: 0x0074_696c_7433,
        // What the basin search adds.
        baseline: Some((
            "search_starts 0 (no basin search)",
            without_basin_search(tilt3_settings()),
        )),
    }
}

/// One held demand from one start, against the reference.
#[derive(Clone, Debug)]
struct Outcome {
    start_deg: Vec<f64>,
    settled_deg: Vec<f64>,
    energy: f64,
    residual: f64,
    reference: GlobalOptimum,
    met: bool,
}

/// Energies are compared above this (N^2, 1 mN on one thruster): the ratio of a zero
/// demand's energies is 1, not 0 / 0.
const ENERGY_FLOOR: f64 = 1e-6;

impl Outcome {
    fn ratio(&self) -> f64 {
        (self.energy + ENERGY_FLOOR) / (self.reference.best.energy + ENERGY_FLOOR)
    }

    fn within(&self) -> bool {
        self.met && self.ratio() <= WITHIN
    }

    /// The settled point is lower than the reference allows.
    fn beats_reference(&self) -> bool {
        let reference = &self.reference.best;
        let allowance =
            REFERENCE_MARGIN * reference.energy + reference.multipliers.norm() * self.residual;
        self.met && self.energy < reference.energy - allowance
    }
}

fn degrees(alpha: &[f64]) -> Vec<f64> {
    alpha.iter().map(|a| a.to_degrees()).collect()
}

fn settle(y: &Yardstick, w: &Vector6<f64>, start: &[f64], reference: &GlobalOptimum) -> Outcome {
    settle_with(y, &y.settings, w, start, reference)
}

fn settle_with(
    y: &Yardstick,
    settings: &Settings,
    w: &Vector6<f64>,
    start: &[f64],
    reference: &GlobalOptimum,
) -> Outcome {
    let out = hold(&y.robot, mode_run(), settings, start, w, HOLD_SAMPLES);
    let residual = out.residual_norm();
    Outcome {
        start_deg: degrees(start),
        settled_deg: degrees(&out.alpha_rad),
        energy: out.energy,
        residual,
        reference: reference.clone(),
        met: residual <= unmet_above(&y.robot, settings),
    }
}

/// The cases of a yardstick: every demand from the nominal and its random starts.
struct Run {
    demands: Vec<AttainableDemand>,
    references: Vec<GlobalOptimum>,
    outcomes: Vec<Outcome>,
    /// With [`Yardstick::baseline`], if any.
    baseline: Vec<Outcome>,
    reference_time: Duration,
    mode_time: Duration,
}

fn run(y: &Yardstick) -> Run {
    let mut rng = Rng(y.seed);
    let (mut reference_time, mut mode_time) = (Duration::ZERO, Duration::ZERO);
    let (mut demands, mut references) = (Vec::new(), Vec::new());
    let (mut outcomes, mut baseline) = (Vec::new(), Vec::new());
    for _ in 0..y.demands {
        let demand = random_attainable_demand(&y.robot, &mut rng);
        let clock = Instant::now();
        let reference = global_optimum(&y.robot, &y.settings, &demand.w, y.grid);
        reference_time += clock.elapsed();
        let clock = Instant::now();
        let mut starts = vec![y.nominal_start.clone()];
        starts.extend((0..y.random_starts).map(|_| random_angles(&y.robot, &mut rng)));
        for start in &starts {
            outcomes.push(settle(y, &demand.w, start, &reference));
        }
        mode_time += clock.elapsed();
        if let Some((_, settings)) = &y.baseline {
            for start in &starts {
                baseline.push(settle_with(y, settings, &demand.w, start, &reference));
            }
        }
        demands.push(demand);
        references.push(reference);
    }
    Run {
        demands,
        references,
        outcomes,
        baseline,
        reference_time,
        mode_time,
    }
}

/// The run of each yardstick, shared by its tests.
/// The supply vessel (`scenarios/robots/supply-vessel.toml`: two azimuths limited to
/// +-90 deg and a bow tunnel thruster, below the body origin) allocating surge, sway and yaw
/// only, as a surface vessel does: another vehicle, another kind of joint (azimuths about
/// z) and the reduced problem of `controlled_dofs`. The reference weighs the rows not
/// controlled by zero, independently of the allocator's masking of them.
fn supply_vessel_yardstick() -> Yardstick {
    Yardstick {
        name: "supply-vessel",
        robot: without_dead_zone(&shipped_robot("supply-vessel")),
        settings: Settings {
            controlled_dofs: ControlledDofs::new(&[Dof::Surge, Dof::Sway, Dof::Yaw])
                .expect("three distinct degrees of freedom"),
            ..Settings::default()
        },
        nominal_start: vec![0.0; 2],
        // 91 x 91 points of a three-thruster problem.
        grid: GridReference {
            step_deg: 2.0,
            refine_samples: 60,
            plane_minima: None,
        },
        demands: 200,
        random_starts: 2,
        seed: 0x0076_6573_7365,
        baseline: None,
    }
}

fn karst_run() -> &'static Run {
    static RUN: OnceLock<Run> = OnceLock::new();
    RUN.get_or_init(|| report(&karst_yardstick(), run(&karst_yardstick())))
}

fn tilt3_run() -> &'static Run {
    static RUN: OnceLock<Run> = OnceLock::new();
    RUN.get_or_init(|| report(&tilt3_yardstick(), run(&tilt3_yardstick())))
}

fn supply_vessel_run() -> &'static Run {
    static RUN: OnceLock<Run> = OnceLock::new();
    RUN.get_or_init(|| report(&supply_vessel_yardstick(), run(&supply_vessel_yardstick())))
}

/// Fraction within 1 %, worst ratio among the met cases, cases left unmet.
struct Summary {
    cases: usize,
    within: usize,
    worst: f64,
    unmet: usize,
}

fn summarise(outcomes: &[Outcome]) -> Summary {
    Summary {
        cases: outcomes.len(),
        within: outcomes.iter().filter(|o| o.within()).count(),
        worst: outcomes
            .iter()
            .filter(|o| o.met)
            .map(Outcome::ratio)
            .fold(0.0, f64::max),
        unmet: outcomes
            .iter()
            .filter(|o| o.reference.attainable() && !o.met)
            .count(),
    }
}

/// Prints the measured numbers (visible with `--nocapture`).
fn report(y: &Yardstick, run: Run) -> Run {
    let s = summarise(&run.outcomes);
    eprintln!(
        "{} ({} mode, no dead zone): {} cases ({} demands x {} starts): {} within 1 % \
         ({:.1} %), worst met ratio {:.3}, {} unmet; reference {:.2} s, mode {:.2} s",
        y.name,
        MODE,
        s.cases,
        run.demands.len(),
        1 + y.random_starts,
        s.within,
        100.0 * s.within as f64 / s.cases as f64,
        s.worst,
        s.unmet,
        run.reference_time.as_secs_f64(),
        run.mode_time.as_secs_f64(),
    );
    if let Some((what, _)) = &y.baseline {
        let b = summarise(&run.baseline);
        eprintln!(
            "  with {what}: {} within 1 % ({:.1} %), worst met ratio {:.3}, {} unmet",
            b.within,
            100.0 * b.within as f64 / b.cases as f64,
            b.worst,
            b.unmet
        );
    }
    let mut worst: Vec<&Outcome> = run.outcomes.iter().filter(|o| !o.within()).collect();
    worst.sort_by(|a, b| b.ratio().total_cmp(&a.ratio()));
    for o in worst.iter().take(5) {
        eprintln!(
            "  from {:.1?}: settled at {:.1?}, energy {:.2} (residual {:.1e}) vs {:.2} at {:.1?}",
            o.start_deg,
            o.settled_deg,
            o.energy,
            o.residual,
            o.reference.best.energy,
            degrees(&o.reference.best.alpha_rad)
        );
    }
    run
}

/// The checks of the reference on a run, which pass whatever the mode does: it meets every
/// demand (each attainable by construction), is no worse than the demand's construction
/// point (a feasible point the grid knows nothing of), and no settled point of the mode
/// beats it.
fn check_reference(y: &Yardstick, run: &Run) {
    let mut problem_checks = 0;
    for (demand, reference) in run.demands.iter().zip(&run.references) {
        assert!(
            reference.attainable(),
            "{}: the reference misses {:?} (residual {:e}), made at {:.1?}",
            y.name,
            demand.w.as_slice(),
            reference.best.residual_norm,
            degrees(&demand.alpha_rad)
        );
        let mut problem = FixedAngleProblem::new(&y.robot, &y.settings, &demand.w);
        let made_at = problem.optimum(&demand.alpha_rad);
        assert!(
            reference.best.objective <= made_at.objective * (1.0 + 1e-9),
            "{}: the reference {} is above the construction point's {}",
            y.name,
            reference.best.objective,
            made_at.objective
        );
        problem_checks += 1;
    }
    assert_eq!(problem_checks, y.demands);
    let mut beaten_checks = 0;
    for o in &run.outcomes {
        if o.met {
            beaten_checks += 1;
            assert!(
                !o.beats_reference(),
                "{}: from {:.1?} the mode settled at {:.1?} with {} below the reference {} \
                 at {:.1?}",
                y.name,
                o.start_deg,
                o.settled_deg,
                o.energy,
                o.reference.best.energy,
                degrees(&o.reference.best.alpha_rad)
            );
        }
    }
    // The comparison must have run on many cases to mean anything; today's scheme meets
    // 96 % of the cases on karst and 82 % on tilt3.
    assert!(
        4 * beaten_checks >= run.outcomes.len(),
        "{}: only {beaten_checks} of {} cases met",
        y.name,
        run.outcomes.len()
    );
}

/// The property on a run, to `bounds`.
fn check_global(y: &Yardstick, outcomes: &[Outcome], bounds: Bounds) {
    let s = summarise(outcomes);
    assert!(
        s.within as f64 >= bounds.settled_fraction * s.cases as f64,
        "{}: {} of {} within 1 %",
        y.name,
        s.within,
        s.cases
    );
    assert!(
        s.worst <= bounds.worst_ratio,
        "{}: worst ratio {}",
        y.name,
        s.worst
    );
    assert_eq!(s.unmet, 0, "{}: demands left unmet", y.name);
}

/// The best settled point (met before not, then least energy) of the paper's `local` scheme
/// held from each of `per_joint^joints` starts, the centres of as many equal cells of each
/// joint's range: what a search over local runs reaches on these demands.
fn best_of_local_starts(
    y: &Yardstick,
    w: &Vector6<f64>,
    reference: &GlobalOptimum,
    per_joint: usize,
) -> Outcome {
    let joints = y.robot.joint_count();
    let local = RunContext {
        mode: Mode::Local,
        ..RunContext::default()
    };
    let settled = (0..per_joint.pow(joints as u32)).map(|cell| {
        let fractions: Vec<f64> = (0..joints)
            .map(|j| ((cell / per_joint.pow(j as u32)) % per_joint) as f64 + 0.5)
            .map(|c| c / per_joint as f64)
            .collect();
        let start = angles_from_fractions(&y.robot, &fractions);
        let out = hold(&y.robot, local, &y.settings, &start, w, HOLD_SAMPLES);
        let residual = out.residual_norm();
        Outcome {
            start_deg: degrees(&start),
            settled_deg: degrees(&out.alpha_rad),
            energy: out.energy,
            residual,
            reference: reference.clone(),
            met: residual <= unmet_above(&y.robot, &y.settings),
        }
    });
    settled
        .min_by(|a, b| b.met.cmp(&a.met).then(a.energy.total_cmp(&b.energy)))
        .expect("at least one start")
}

/// The issue's bounds, reached by a search: the best of the paper's local scheme from a
/// grid of starts meets them on both robots (seen: karst 599 of 600 demands within 1 %,
/// worst 1.020, with 5 x 5 starts, 591 and 1.205 with 3 x 3; tilt3 150 of 150, worst 1.000,
/// with 3 x 3 x 3, 143 and 1.439 with 2 x 2 x 2), while from each start the supervisor
/// takes every run to the basin its map prices best (tilt3 3 x 3 x 3 in `dynamic`: 43 of
/// 150). So the supervisor holds a basin well once there and what it lacks is the search.
/// Ignored: 25 and 27 held runs per demand (a few seconds in release, minutes in debug).
fn check_best_of_local_starts(y: &Yardstick, run: &Run, per_joint: usize) {
    let best: Vec<Outcome> = run
        .demands
        .iter()
        .zip(&run.references)
        .map(|(d, reference)| best_of_local_starts(y, &d.w, reference, per_joint))
        .collect();
    let s = summarise(&best);
    eprintln!(
        "{}: best of {per_joint}^{} local starts: {} of {} within 1 %, worst met ratio {:.3}, \
         {} unmet",
        y.name,
        y.robot.joint_count(),
        s.within,
        s.cases,
        s.worst,
        s.unmet
    );
    check_global(y, &best, TARGET);
}

#[test]
#[ignore = "evidence for docs/results.md: 25 held runs per demand"]
fn karst_best_of_local_starts_settles_at_the_global_optimum() {
    check_best_of_local_starts(&karst_yardstick(), karst_run(), 5);
}

#[test]
#[ignore = "evidence for docs/results.md: 27 held runs per demand"]
fn tilt3_best_of_local_starts_settles_at_the_global_optimum() {
    check_best_of_local_starts(&tilt3_yardstick(), tilt3_run(), 3);
}

#[test]
fn karst_reference_bounds_every_settled_point() {
    check_reference(&karst_yardstick(), karst_run());
}

#[test]
fn karst_held_demands_settle_at_the_global_optimum() {
    check_global(&karst_yardstick(), &karst_run().outcomes, TARGET);
}

#[test]
fn tilt3_reference_bounds_every_settled_point() {
    check_reference(&tilt3_yardstick(), tilt3_run());
}

#[test]
fn tilt3_held_demands_settle_at_the_global_optimum() {
    check_global(&tilt3_yardstick(), &tilt3_run().outcomes, TARGET);
}

#[test]
fn supply_vessel_reference_bounds_every_settled_point() {
    check_reference(&supply_vessel_yardstick(), supply_vessel_run());
}

/// Issue 9's target for the supply vessel, the same as issue 7's: its 3 x 3 matrix is
/// singular on the curve `0.85 sin(a_S - a_P) + 0.2 cos a_P cos a_S = 0`, which splits the
/// joint box in two, and the basin search's starts on both sides find demands whose best
/// configuration lies across it (95.5 % within 1 %, worst 1.139 when the search priced its
/// ends with the map's direction floor; 90.0 %, 1.731 before the search).
#[test]
fn supply_vessel_held_demands_settle_at_the_global_optimum() {
    check_global(
        &supply_vessel_yardstick(),
        &supply_vessel_run().outcomes,
        TARGET,
    );
}

/// Every reference optimum's multipliers are below the refinement's `multiplier_limit`
/// (so its capped penalty never bound at the optimum), and on tilt3 below the yardstick's
/// own (otherwise the demand is unmeetable with those settings, see
/// [`TILT3_MULTIPLIER_LIMIT`]). Karst's are recorded, not bounded by its default limit of
/// 100: there the corrector meets the demand at any angles of rank 6.
#[test]
fn reference_multipliers_fit_the_settings() {
    let mut bounded_checks = 0;
    for (y, run, bounded) in [
        (karst_yardstick(), karst_run(), false),
        (tilt3_yardstick(), tilt3_run(), true),
    ] {
        let largest = run
            .references
            .iter()
            .map(|r| r.best.multipliers.norm())
            .fold(0.0, f64::max);
        eprintln!("{}: largest reference multiplier {largest:.1} N", y.name);
        assert!(
            largest < REFINEMENT_MULTIPLIER_LIMIT,
            "{}: {largest}",
            y.name
        );
        if bounded {
            bounded_checks += 1;
            assert!(
                largest < y.settings.multiplier_limit.expect("tilt3 sets it"),
                "{}: {largest}",
                y.name
            );
        }
    }
    assert_eq!(bounded_checks, 1);
}

/// A compass search on eq. (15)'s optimal objective over the angles (independent of the
/// predictor): from `start`, steps of `step_deg` along each joint (clamped to the box),
/// halved whenever no step improves, down to 1e-6 deg.
fn compass_search(
    problem: &mut FixedAngleProblem,
    robot: &Robot,
    start: &[f64],
    step_deg: f64,
) -> common::FixedAngleOptimum {
    let mut x = start.to_vec();
    let mut fx = problem.objective(&x);
    let mut step = step_deg.to_radians();
    while step > 1e-6f64.to_radians() {
        let mut improved = false;
        for (j, joint) in robot.joints().iter().enumerate() {
            for sign in [1.0, -1.0] {
                let mut y = x.clone();
                y[j] = (x[j] + sign * step).clamp(joint.min_rad, joint.max_rad);
                let fy = problem.objective(&y);
                if fy < fx {
                    (x, fx) = (y, fy);
                    improved = true;
                }
            }
        }
        if !improved {
            step /= 2.0;
        }
    }
    problem.optimum(&x)
}

/// On karst (where the optimal objective is smooth in the angles wherever the demand is
/// attainable) a compass search from the best grid point never finds less than the
/// reference, and where it ends at the reference's angles (0.01 deg) it agrees to 1e-6 in
/// energy: the SQP refinement is exact, far below the 1 % the yardstick resolves. The
/// refinement also gains over the 1 deg grid (recorded).
#[test]
fn karst_reference_agrees_with_a_compass_search() {
    let y = karst_yardstick();
    let mut rng = Rng(0x636f_6d70);
    let (mut same_basin, mut largest_gain) = (0, 0.0f64);
    let demands = 40;
    for _ in 0..demands {
        let demand = random_attainable_demand(&y.robot, &mut rng);
        let reference = global_optimum(&y.robot, &y.settings, &demand.w, y.grid);
        let mut problem = FixedAngleProblem::new(&y.robot, &y.settings, &demand.w);
        let searched = compass_search(
            &mut problem,
            &y.robot,
            &reference.grid_best.alpha_rad,
            y.grid.step_deg,
        );
        let best = &reference.best;
        assert!(
            best.objective <= searched.objective * (1.0 + 1e-9),
            "compass search {} below the reference {}",
            searched.objective,
            best.objective
        );
        let apart = best
            .alpha_rad
            .iter()
            .zip(&searched.alpha_rad)
            .map(|(a, b)| (a - b).abs().to_degrees())
            .fold(0.0, f64::max);
        if apart < 0.01 {
            same_basin += 1;
            let gap = (searched.energy - best.energy).abs() / best.energy;
            assert!(gap < 1e-6, "energy {} vs {}", searched.energy, best.energy);
        }
        largest_gain = largest_gain.max(reference.grid_best.energy / best.energy - 1.0);
    }
    eprintln!(
        "karst: compass search at the reference in {same_basin} of {demands}; refinement \
         gains up to {:.3} % over the 1 deg grid",
        100.0 * largest_gain
    );
    // Most searches start in the reference's basin (the grid is fine); the rest started in
    // a basin the refinement of another grid minimum improved on.
    assert!(same_basin * 4 >= demands * 3, "{same_basin} of {demands}");
}

/// tilt3's attaining angles form curves (six conditions on four thrusts and three
/// angles), so its grid never meets a demand and only the refinement does; finer grids
/// (4 deg, 3.3 times the points, and for the first few demands 3 deg, 7.6 times) find the
/// same optima.
#[test]
fn tilt3_reference_does_not_depend_on_the_grid() {
    let y = tilt3_yardstick();
    let mut rng = Rng(0x6772_6964);
    let (demands, finest) = (6, 2);
    let mut compared = 0;
    for k in 0..demands {
        let demand = random_attainable_demand(&y.robot, &mut rng);
        let coarse = global_optimum(&y.robot, &y.settings, &demand.w, y.grid);
        assert!(coarse.attainable());
        assert!(
            coarse.grid_best.residual_norm > 1e-3,
            "a grid point meets the demand"
        );
        let steps: &[f64] = if k < finest { &[4.0, 3.0] } else { &[4.0] };
        for &step_deg in steps {
            let fine = GridReference { step_deg, ..y.grid };
            let fine = global_optimum(&y.robot, &y.settings, &demand.w, fine);
            let gap = (coarse.best.energy - fine.best.energy).abs() / fine.best.energy;
            assert!(
                gap < 1e-6,
                "{step_deg} deg grid: {} at {:.2?}, {} deg: {} at {:.2?}",
                fine.best.energy,
                degrees(&fine.best.alpha_rad),
                y.grid.step_deg,
                coarse.best.energy,
                degrees(&coarse.best.alpha_rad)
            );
            compared += 1;
        }
    }
    assert_eq!(compared, demands + finest);
}

/// The regression case that showed the box's minima alone miss a basin on tilt3: its
/// demand is attained near 58.6/-1.7/-3.7 deg at 56.96 N^2, where no grid point is a
/// minimum of the box (each is 1e8 off the curve), so those alone give 65.90 at
/// 70.9/90/-3.5; the plane minima find the basin.
#[test]
fn tilt3_plane_minima_find_a_basin_between_grid_points() {
    let y = tilt3_yardstick();
    let demand = attainable_demand(
        &y.robot,
        &[0.894_153_046_756_431_5, 0.0, 0.480_569_460_432_420_9],
        &[
            0.432_637_082_558_772_8,
            0.0,
            0.456_669_443_560_125_6,
            -0.058_308_455_089_995_38,
        ],
    );
    let reference = |grid| global_optimum(&y.robot, &y.settings, &demand.w, grid).best;
    let box_only = reference(GridReference {
        plane_minima: None,
        ..y.grid
    });
    let planes = reference(y.grid);
    assert!(
        (box_only.energy - 65.897).abs() < 1e-3,
        "{}",
        box_only.energy
    );
    assert!((planes.energy - 56.960).abs() < 1e-3, "{}", planes.energy);
    for (a, b) in degrees(&planes.alpha_rad).iter().zip([58.6, -1.7, -3.7]) {
        assert!((a - b).abs() < 0.05, "{a} vs {b}");
    }
}

/// The issue's reported failures of today's scheme on karst, each held from 45/45.
struct IssueCase {
    name: &'static str,
    w: [f64; 6],
    /// Where today's scheme ends from 45/45 (deg), and the energy there or the residual
    /// it leaves, each with half a unit of the issue's last digit.
    ends_at_deg: [f64; 2],
    ends_energy: Option<(f64, f64)>,
    ends_residual: Option<(f64, f64)>,
    /// The issue's global optimum: energy (N^2) and angles (deg), to one decimal.
    global: Option<(f64, [f64; 2])>,
}

const ISSUE_CASES: [IssueCase; 4] = [
    // From 46/46 the issue saw it reach 57.7/90.
    IssueCase {
        name: "surge-back stays torpedo",
        w: [-13.37, -1.10, -0.79, -0.34, -1.10, 0.56],
        ends_at_deg: [45.0, 45.0],
        ends_energy: None,
        ends_residual: Some((1.4, 0.05)),
        global: None,
    },
    IssueCase {
        name: "surge-sway-yaw stays torpedo",
        w: [11.65, 5.35, 0.64, -0.41, 0.18, -2.40],
        ends_at_deg: [45.0, 45.0],
        ends_energy: None,
        ends_residual: Some((5.4, 0.05)),
        global: None,
    },
    IssueCase {
        name: "small reverse ends at 90/45",
        w: [-4.45, -1.87, -0.76, -0.30, -0.40, 0.15],
        ends_at_deg: [90.0, 45.0],
        ends_energy: Some((624.0, 0.5)),
        ends_residual: None,
        global: Some((30.7, [52.7, 90.0])),
    },
    IssueCase {
        name: "small surge ends at 90/45",
        w: [3.07, 0.11, -0.69, -0.04, -0.14, -0.15],
        ends_at_deg: [90.0, 45.0],
        ends_energy: Some((21.6, 0.05)),
        ends_residual: None,
        global: Some((3.1, [61.7, 90.0])),
    },
];

/// The issue's numbers, to the digits it gives, from the reference and the fixed-angle
/// problem: each demand is attainable; where it says today's scheme ends (45/45: the
/// residual left; 90/45: the energy) the fixed-angle optimum there matches; its global
/// optima are the reference's. The reference is also at least 2x better than where today's
/// scheme ends, so each case is a real failure of the local scheme.
#[test]
fn issue_cases_reference_matches_the_issue() {
    let y = karst_yardstick();
    let (mut residuals, mut energies, mut globals) = (0, 0, 0);
    for case in &ISSUE_CASES {
        let w = Vector6::from(case.w);
        let reference = global_optimum(&y.robot, &y.settings, &w, y.grid);
        assert!(reference.attainable(), "{}", case.name);
        let mut problem = FixedAngleProblem::new(&y.robot, &y.settings, &w);
        let ends = problem.optimum(&case.ends_at_deg.map(f64::to_radians));
        if let Some((r, half_unit)) = case.ends_residual {
            assert!(
                (ends.residual_norm - r).abs() <= half_unit,
                "{}: {}",
                case.name,
                ends.residual_norm
            );
            residuals += 1;
        }
        if let Some((e, half_unit)) = case.ends_energy {
            assert!(
                (ends.energy - e).abs() <= half_unit,
                "{}: {}",
                case.name,
                ends.energy
            );
            assert!(ends.energy > 2.0 * reference.best.energy, "{}", case.name);
            energies += 1;
        }
        // One decimal: half a unit is 0.05.
        if let Some((e, alpha)) = case.global {
            let energy = reference.best.energy;
            assert!((energy - e).abs() <= 0.05, "{}: {energy}", case.name);
            for (a, b) in degrees(&reference.best.alpha_rad).iter().zip(alpha) {
                assert!((a - b).abs() <= 0.05, "{}: {a} vs {b}", case.name);
            }
            globals += 1;
        }
    }
    assert_eq!((residuals, energies, globals), (2, 2, 2));
}

/// The issue's cases held from 45/45 (and 46/46) settle within 1 % of the global optimum.
#[test]
fn issue_cases_settle_at_the_global_optimum() {
    let y = karst_yardstick();
    let mut failures = Vec::new();
    for case in &ISSUE_CASES {
        let w = Vector6::from(case.w);
        let reference = global_optimum(&y.robot, &y.settings, &w, y.grid);
        for start_deg in [45.0, 46.0] {
            let o = settle(&y, &w, &[f64::to_radians(start_deg); 2], &reference);
            if !o.within() {
                failures.push(format!(
                    "{} from {start_deg}: {:.2} (residual {:.1e}) at {:.1?} vs {:.2}",
                    case.name, o.energy, o.residual, o.settled_deg, reference.best.energy
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// A tilt3 demand of the yardstick's, written out.
fn tilt3_poor_basin_demand() -> Vector6<f64> {
    Vector6::new(
        -7.052102606179473,
        0.04876370758788484,
        -3.76241633126548,
        -0.2987607976960655,
        2.9477105308331946,
        1.189178625063214,
    )
}

/// A tilt3 demand (one of the yardstick's, written out) that the supervisor's map alone
/// leaves in a poor basin from the nominal start: without the basin search the joints end
/// at 90/-28.5/90 deg with 0.19 N of it unmet, where the optimum is 82.3 N^2 at
/// -55.8/-35.0/68.0; with it, within 1 % of the optimum.
#[test]
fn tilt3_basin_search_leaves_a_poor_basin() {
    let y = tilt3_yardstick();
    let w = tilt3_poor_basin_demand();
    let reference = global_optimum(&y.robot, &y.settings, &w, y.grid);
    let searched = settle(&y, &w, &y.nominal_start, &reference);
    let (_, without_search) = y.baseline.as_ref().expect("tilt3's baseline");
    let unsearched = settle_with(&y, without_search, &w, &y.nominal_start, &reference);
    assert!(searched.within(), "with the search: {searched:?}");
    assert!(!unsearched.met, "without the search: {unsearched:?}");
}

/// [`tilt3_poor_basin_demand`] with a sample one and a half times as large every 12 s: a
/// sample off the regime does not throw the search away (the regime lasts while the
/// window's mean stays near the searched demand), and the joints still end within 1 % of
/// the optimum.
#[test]
fn tilt3_basin_search_survives_single_samples_off_the_regime() {
    let y = tilt3_yardstick();
    let w = tilt3_poor_basin_demand();
    let reference = global_optimum(&y.robot, &y.settings, &w, y.grid);
    let mut allocator =
        Allocator::new(y.robot.clone(), mode_run(), y.settings.clone()).expect("valid");
    allocator.reset(&y.nominal_start).expect("inside the box");
    let mut searched = 0;
    for k in 1..=HOLD_SAMPLES {
        let demand = if k % 120 == 0 { 1.5 * w } else { w };
        searched += allocator.step(&demand).expect("finite").status.search_steps;
    }
    let out = allocator.step(&w).expect("finite");
    let outcome = Outcome {
        start_deg: degrees(&y.nominal_start),
        settled_deg: degrees(&out.alpha_rad),
        energy: out.energy,
        residual: out.residual_norm(),
        reference,
        met: out.residual_norm() <= unmet_above(&y.robot, &y.settings),
    };
    // Begun again after each sample off the regime, a search of tilt3's 27 starts (about
    // 19 s) would never end, and the joints would stay where the demand is unmet.
    assert!(
        outcome.within(),
        "{outcome:?} after {searched} search steps"
    );
}

/// `without_dead_zone` rounds no thrust, where the shipped T200 model
/// rounds every thrust between zero and 0.39 N; the thrust range is the same.
#[test]
fn the_robots_have_no_dead_zone() {
    let (shipped_robot, variant) = (karst(), without_dead_zone(&karst()));
    let shipped = shipped_robot.thruster_model(0);
    let continuous = variant.thruster_model(0);
    let (mut kept, mut rounded) = (0, 0);
    for k in 1..=4000 {
        // 1e-8 N to 40 N, logarithmically, both signs.
        let magnitude = 1e-8 * 10f64.powf(f64::from(k) * 9.6 / 4000.0);
        for t in [magnitude, -magnitude] {
            let t = t.clamp(continuous.min_thrust_n(), continuous.max_thrust_n());
            assert_eq!(continuous.compensate(t), t);
            kept += 1;
            if shipped.compensate(t) != t {
                rounded += 1;
            }
        }
    }
    assert_eq!(kept, 8000);
    // About 7.6 of the 9.6 decades lie below 0.39 N.
    assert!(rounded > 5000, "the shipped model rounded only {rounded}");
    for robot in [karst(), tilt3()] {
        let variant = without_dead_zone(&robot);
        // Its zero row lies at the zero-width dead band, not beyond it: no stall is
        // tabulated, so no thrust is too small to produce (the ramp rows are 1e-9 N).
        assert_eq!(variant.thruster_model(0).smallest_thrust_n(), [0.0, 0.0]);
        assert_eq!(variant.joints(), robot.joints());
        assert_eq!(variant.mounts(), robot.mounts());
    }
}

/// Cases of each proptest: a held demand costs a reference (6 ms on karst, about 120 ms on
/// tilt3 in a debug build) and 400 samples; 32 keep each proptest near a second on karst.
const PROPTEST_CASES: u32 = 32;

/// A random attainable demand of a yardstick (joint and thrust fractions, see
/// [`attainable_demand`]) and a start: the nominal one or a point of the box.
fn case_strategy(y: &Yardstick) -> impl Strategy<Value = (Vec<f64>, Vec<f64>, Option<Vec<f64>>)> {
    let (joints, thrusters) = (y.robot.joint_count(), y.robot.thruster_count());
    (
        prop::collection::vec(0.0f64..1.0, joints),
        prop::collection::vec(-1.0f64..1.0, thrusters),
        prop_oneof![
            Just(None),
            prop::collection::vec(0.0f64..1.0, joints).prop_map(Some)
        ],
    )
}

/// Runs `check` on [`PROPTEST_CASES`] random cases of `y` (failures persisted beside this
/// file) and returns how many of them the mode met.
fn proptest_cases(
    y: &Yardstick,
    check: impl Fn(&AttainableDemand, &Outcome) -> Result<(), TestCaseError>,
) -> usize {
    let config = ProptestConfig {
        cases: PROPTEST_CASES,
        source_file: Some(file!()),
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource(
            "proptest-regressions",
        ))),
        ..ProptestConfig::default()
    };
    let met = AtomicUsize::new(0);
    // The same cases in every run (the bounds are what the mode reaches, close to what it
    // was seen to): a failure is the code's, not the seed's.
    let rng = TestRng::deterministic_rng(config.rng_algorithm);
    let mut runner = TestRunner::new_with_rng(config, rng);
    let result = runner.run(&case_strategy(y), |(alpha, thrust, start)| {
        let demand = attainable_demand(&y.robot, &alpha, &thrust);
        let reference = global_optimum(&y.robot, &y.settings, &demand.w, y.grid);
        let start = match start {
            None => y.nominal_start.clone(),
            Some(t) => angles_from_fractions(&y.robot, &t),
        };
        let outcome = settle(y, &demand.w, &start, &reference);
        check(&demand, &outcome)?;
        if outcome.met {
            met.fetch_add(1, Ordering::Relaxed);
        }
        Ok(())
    });
    if let Err(e) = result {
        panic!("{}: {e}", y.name);
    }
    met.into_inner()
}

/// What holds today: the reference meets the demand, is no worse than its construction
/// point, and the mode does not beat it.
fn reference_bounds(
    y: &Yardstick,
    demand: &AttainableDemand,
    outcome: &Outcome,
) -> Result<(), TestCaseError> {
    let reference = &outcome.reference;
    prop_assert!(
        reference.attainable(),
        "residual {:e}",
        reference.best.residual_norm
    );
    let made_at =
        FixedAngleProblem::new(&y.robot, &y.settings, &demand.w).optimum(&demand.alpha_rad);
    prop_assert!(reference.best.objective <= made_at.objective * (1.0 + 1e-9));
    prop_assert!(
        !outcome.beats_reference(),
        "{} at {:.1?} below {} at {:.1?}",
        outcome.energy,
        outcome.settled_deg,
        reference.best.energy,
        degrees(&reference.best.alpha_rad)
    );
    Ok(())
}

/// The per-case property: the demand met (the reference meets every constructed demand)
/// at no more than `worst_ratio` times the reference energy.
fn settles_near_the_optimum(outcome: &Outcome, worst_ratio: f64) -> Result<(), TestCaseError> {
    prop_assert!(outcome.reference.attainable());
    prop_assert!(
        outcome.met,
        "unmet from {:.1?}: residual {:e} at {:.1?}",
        outcome.start_deg,
        outcome.residual,
        outcome.settled_deg
    );
    prop_assert!(
        outcome.ratio() <= worst_ratio,
        "from {:.1?}: {} at {:.1?} vs {} at {:.1?}",
        outcome.start_deg,
        outcome.energy,
        outcome.settled_deg,
        outcome.reference.best.energy,
        degrees(&outcome.reference.best.alpha_rad)
    );
    Ok(())
}

/// The reference checks on random cases; the comparison with the mode runs only where it
/// met the demand, so that must be a good share of the cases (today most are).
fn reference_bounds_random_cases(y: &Yardstick) {
    let met = proptest_cases(y, |demand, outcome| reference_bounds(y, demand, outcome));
    let cases = PROPTEST_CASES as usize;
    assert!(4 * met >= cases, "{}: only {met} of {cases} met", y.name);
}

#[test]
fn karst_reference_bounds_random_held_demands() {
    reference_bounds_random_cases(&karst_yardstick());
}

#[test]
fn tilt3_reference_bounds_random_held_demands() {
    reference_bounds_random_cases(&tilt3_yardstick());
}

#[test]
fn karst_random_held_demands_settle_near_the_global_optimum() {
    proptest_cases(&karst_yardstick(), |_, outcome| {
        settles_near_the_optimum(outcome, TARGET.worst_ratio)
    });
}

#[test]
fn tilt3_random_held_demands_settle_near_the_global_optimum() {
    proptest_cases(&tilt3_yardstick(), |_, outcome| {
        settles_near_the_optimum(outcome, TARGET.worst_ratio)
    });
}
