//! The predictor's two paths on the same QPs: where the low-rank one overtakes the dense
//! one ([`LOW_RANK_MIN_THRUSTERS`] and [`LOW_RANK_THRUSTERS_PER_JOINT`] are set from this
//! bench).
//!
//! Problems: modular robots (`ModularSpec::new(n, j)`, karst's thruster model), a sequence
//! of 50 random linearisation points (angles in the joint box, thrusts in half the thrust
//! box, multipliers and demands scaled to the robot's size, a rate box of 0.05 rad), each
//! built and solved in order with warm starts as the control loop does. Criterion's time is
//! for the 50 points.

use std::hint::black_box;

use criterion::Criterion;
use nalgebra::Vector6;
use rauv_allocator::predictor::{
    Linearisation, Predictor, PredictorPath, LOW_RANK_MIN_THRUSTERS, LOW_RANK_THRUSTERS_PER_JOINT,
};
use rauv_geometry::{ModularSpec, Robot};

const POINTS: usize = 50;
const SIZES: [usize; 8] = [4, 7, 8, 16, 24, 32, 64, 128];
const JOINTS: [usize; 3] = [2, 8, 16];
const RATE_RAD: f64 = 0.05;
const SLACK_WEIGHT: f64 = 1e6;
const MIN_EIGENVALUE: f64 = 1e-3;
const MULTIPLIER_LIMIT: f64 = 1e4;

/// Deterministic uniform numbers in `[-1, 1)` (xorshift), so both paths see one sequence.
fn uniform(state: &mut u64) -> f64 {
    *state ^= *state << 13;
    *state ^= *state >> 7;
    *state ^= *state << 17;
    (*state >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

/// A linearisation point: angles, thrusts, multipliers, demand.
struct Point {
    alpha: Vec<f64>,
    forces: Vec<f64>,
    lambda: Vector6<f64>,
    wrench: Vector6<f64>,
}

fn points(robot: &Robot) -> Vec<Point> {
    let n = robot.thruster_count() as f64;
    let hi = robot.thruster_model(0).max_thrust_n();
    let mut state = 0x9e37_79b9_7f4a_7c15;
    (0..POINTS)
        .map(|_| Point {
            alpha: robot
                .joints()
                .iter()
                .map(|j| j.min_rad + 0.5 * (1.0 + uniform(&mut state)) * (j.max_rad - j.min_rad))
                .collect(),
            forces: (0..robot.thruster_count())
                .map(|_| 0.5 * hi * uniform(&mut state))
                .collect(),
            lambda: Vector6::from_fn(|_, _| 10.0 * uniform(&mut state)),
            wrench: Vector6::from_fn(|_, _| n * hi * 0.3 * uniform(&mut state)),
        })
        .collect()
}

fn main() {
    let mut c = Criterion::default().configure_from_args();
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/robots/karst.toml"
    );
    let karst = Robot::from_file(path).expect("karst robot loads");
    for joints in JOINTS {
        for n in SIZES.into_iter().filter(|&n| n >= joints) {
            let robot = ModularSpec::new(n, joints)
                .build(karst.thruster_model(0).clone())
                .expect("modular robot builds");
            let points = points(&robot);
            let (lo, hi) = (vec![-RATE_RAD; joints], vec![RATE_RAD; joints]);
            let n = robot.thruster_count();
            let thrust_lo = vec![robot.thruster_model(0).min_thrust_n(); n];
            let thrust_hi = vec![robot.thruster_model(0).max_thrust_n(); n];
            for (name, path) in [
                ("dense", PredictorPath::Dense),
                ("low-rank", PredictorPath::LowRank),
            ] {
                let mut predictor = Predictor::with_path(&robot, path);
                c.bench_function(&format!("predictor-path/{name}/{n}x{joints}"), |b| {
                    b.iter(|| {
                        for p in &points {
                            let at = Linearisation {
                                alpha_rad: &p.alpha,
                                forces_n: &p.forces,
                                multipliers: &p.lambda,
                                wrench: &p.wrench,
                                dalpha_lo: &lo,
                                dalpha_hi: &hi,
                                thrust_lo_n: &thrust_lo,
                                thrust_hi_n: &thrust_hi,
                                slack_weight: SLACK_WEIGHT,
                                min_eigenvalue: MIN_EIGENVALUE,
                                multiplier_limit: MULTIPLIER_LIMIT,
                            };
                            predictor.build(&robot, &at);
                            black_box(predictor.solve(10 * n));
                        }
                    })
                });
            }
        }
    }
    eprintln!(
        "low-rank path from {LOW_RANK_MIN_THRUSTERS} thrusters, \
         {LOW_RANK_THRUSTERS_PER_JOINT} per joint"
    );
    c.final_summary();
}
