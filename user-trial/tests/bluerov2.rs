//! The BlueROV2-style ROV (8 fixed thrusters, from a robot file's TOML text): every
//! allocation equals the exact box QP of the corrector's problem, solved here by brute
//! force over the 3^8 active sets.

use rauv_allocator::{Allocator, Mode, RunContext, Settings};
use rauv_user_trial::reference::{box_qp, objective, Weights};
use rauv_user_trial::{largest_thrust_error, vehicles, wrench_of, Rng, SAMPLE_TIME_S, TOLERANCE};

/// Random demands.
const DEMANDS: usize = 150;
/// Their thrusts span one of these multiples of the thrust limits in turn: within half of
/// them the optimum is mostly interior; beyond 1 some demands are out of reach, so that
/// thrusts saturate and the residual term of the objective counts.
const THRUST_SPANS: [f64; 2] = [0.5, 1.6];
/// At least this many demands must have a thrust at a bound in the exact solution, and
/// this many none, so that both branches of the check run (seen: 64 and 86 of 150).
const MIN_SATURATED: usize = 30;
const MIN_INTERIOR: usize = 30;
const SEED: u64 = 0x0b10_e202;

#[test]
fn every_allocation_is_the_exact_box_qp() {
    let robot = vehicles::bluerov2().expect("the ROV's TOML is valid");
    assert_eq!(robot.thruster_count(), 8);
    let settings = Settings::default();
    let weights = Weights::of(&settings);
    let run = RunContext::new(Mode::Fixed, SAMPLE_TIME_S);
    let mut allocator = Allocator::new(robot.clone(), run, settings).expect("valid settings");
    let a = robot.configuration_matrix(&[]);
    let n = robot.thruster_count();
    let (lo, hi) = robot.thrust_limits_n();
    let limit = hi.iter().copied().fold(0.0, f64::max);
    let mut rng = Rng::new(SEED);
    let (mut saturated, mut interior) = (0, 0);
    let mut worst = (0.0f64, 0.0f64);
    for k in 0..DEMANDS {
        let forces: Vec<f64> = (0..n)
            .map(|_| THRUST_SPANS[k % 2] * limit * rng.uniform(-1.0, 1.0))
            .collect();
        let w = wrench_of(&a, &forces);
        let exact = box_qp(&a, &w, &weights, &lo, &hi);
        let out = allocator.step(&w).expect("a finite demand");
        let thrust_error = largest_thrust_error(&out.forces_n, &exact.forces_n, limit);
        let got = objective(&a, &w, &weights, &out.forces_n);
        let objective_error =
            (got - exact.objective).abs() / exact.objective.max(f64::MIN_POSITIVE);
        assert!(
            thrust_error <= TOLERANCE && objective_error <= TOLERANCE,
            "demand {k} {w:?}: thrusts {:?}, exact {:?} (error {thrust_error:.1e}), \
             objective {got} against {} ({objective_error:.1e})",
            out.forces_n,
            exact.forces_n,
            exact.objective
        );
        worst = (worst.0.max(thrust_error), worst.1.max(objective_error));
        if exact.at_bound > 0 {
            saturated += 1;
        } else {
            interior += 1;
        }
    }
    println!(
        "bluerov2: {DEMANDS} demands, {saturated} with a thrust at a bound, {interior} without; \
         worst thrust error {:.1e} of the limit, objective {:.1e}",
        worst.0, worst.1
    );
    assert!(
        saturated >= MIN_SATURATED,
        "only {saturated} saturated demands"
    );
    assert!(interior >= MIN_INTERIOR, "only {interior} interior demands");
}
