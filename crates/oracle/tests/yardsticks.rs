//! The oracle against independent yardsticks on short horizons: a brute-force dynamic
//! programme over a fine angle grid, the pointwise optimum without rate limits, and
//! feasible schedules (constant configurations, the online allocator).

use nalgebra::Vector6;
use rauv_allocator::corrector::Corrector;
use rauv_allocator::{Allocator, Mode, RunContext, Settings};
use rauv_geometry::Robot;
use rauv_oracle::{Oracle, OracleError, OracleSettings, Schedule, Start};

/// The sample time of every test here (s): the paper's.
const DT_S: f64 = 0.1;

/// Grid spacing of the dynamic programme (deg): 3 deg per sample (30 deg/s at 0.1 s) is
/// six grid steps, so rounding a schedule to the grid keeps its rate limits.
const GRID_DEG: f64 = 0.5;

fn robot(name: &str) -> Robot {
    let path = format!(
        "{}/../../scenarios/robots/{name}",
        env!("CARGO_MANIFEST_DIR")
    );
    Robot::from_file(path).expect("robot loads")
}

/// Demands that want different configurations in turn (surge and yaw, then heave and
/// pitch), so the rate limits bind.
fn switching_demands() -> Vec<[f64; 6]> {
    vec![
        [30.0, 0.0, 2.0, 0.0, 0.0, 1.0],
        [30.0, 0.0, 2.0, 0.0, 0.0, 1.0],
        [5.0, 0.0, 25.0, 0.0, 1.0, 0.0],
        [5.0, 0.0, 25.0, 0.0, 1.0, 0.0],
    ]
}

fn oracle(robot: Robot) -> Oracle {
    Oracle::new(robot, &Settings::default(), DT_S, OracleSettings::default()).expect("oracle")
}

/// The exact per-sample cost `||W_F F||^2 + ||W_B (A F - w)||^2` on every grid point, by
/// the allocator's corrector (an exact box QP), sample-major: `[k][a * points + b]`.
fn grid_costs(robot: &Robot, demands: &[[f64; 6]], points: usize) -> Vec<Vec<f64>> {
    let s = Settings::default();
    let n = robot.thruster_count();
    let mut corrector = Corrector::new(n, &vec![s.thrust_weight; n], &s.wrench_weights);
    let (lo, hi) = (
        vec![robot.thruster_model(0).min_thrust_n(); n],
        vec![robot.thruster_model(0).max_thrust_n(); n],
    );
    let angle = |i: usize| robot.joints()[0].min_rad + (i as f64 * GRID_DEG).to_radians();
    demands
        .iter()
        .map(|w| {
            let mut forces = vec![0.0; n];
            (0..points * points)
                .map(|p| {
                    let alpha = [angle(p / points), angle(p % points)];
                    let a = robot.configuration_matrix(&alpha);
                    let outcome = corrector.solve(a.as_slice(), w, &lo, &hi, &mut forces, 100);
                    assert!(outcome.converged);
                    corrector.objective(&forces)
                })
                .collect()
        })
        .collect()
}

/// The dynamic programme over the grid with moves of at most `reach` grid steps per joint
/// and sample: the least total cost (sum of the per-sample costs, not yet times dt).
fn dynamic_programme(costs: &[Vec<f64>], points: usize, reach: usize) -> f64 {
    let mut value = costs[0].clone();
    for stage in &costs[1..] {
        // The best predecessor within the window, one joint at a time (a box window's
        // minimum is separable).
        let window_min = |v: &[f64], stride: usize| -> Vec<f64> {
            (0..points * points)
                .map(|p| {
                    let (i, j) = (p / points, p % points);
                    let (c, other) = if stride == 1 { (j, i) } else { (i, j) };
                    let lo = c.saturating_sub(reach);
                    let hi = (c + reach).min(points - 1);
                    (lo..=hi)
                        .map(|x| {
                            let q = if stride == 1 {
                                other * points + x
                            } else {
                                x * points + other
                            };
                            v[q]
                        })
                        .fold(f64::INFINITY, f64::min)
                })
                .collect()
        };
        let best = window_min(&window_min(&value, 1), points);
        value = best.iter().zip(stage).map(|(b, c)| b + c).collect();
    }
    value.iter().copied().fold(f64::INFINITY, f64::min)
}

/// `schedule`'s angles rounded to the grid.
fn rounded(robot: &Robot, schedule: &Schedule) -> Vec<f64> {
    let min = robot.joints()[0].min_rad;
    let step = GRID_DEG.to_radians();
    schedule
        .alpha_rad
        .iter()
        .map(|a| min + ((a - min) / step).round() * step)
        .collect()
}

/// Checks the joint box and rate limits of a schedule and returns how many steps ride the
/// rate limit.
fn check_feasible(robot: &Robot, schedule: &Schedule) -> usize {
    let dt = DT_S;
    let mut at_rate_limit = 0;
    for k in 0..schedule.samples() {
        for (j, joint) in robot.joints().iter().enumerate() {
            let a = schedule.alpha(k)[j];
            assert!((joint.min_rad..=joint.max_rad).contains(&a), "sample {k}");
            if k > 0 {
                let step = (a - schedule.alpha(k - 1)[j]).abs();
                let limit = joint.rate_max_rad_s * dt;
                assert!(
                    step <= limit * (1.0 + 1e-12),
                    "sample {k}: {step} > {limit}"
                );
                at_rate_limit += usize::from(step > limit * (1.0 - 1e-6));
            }
        }
        for &f in schedule.forces(k) {
            assert!((robot.thruster_model(0).min_thrust_n()
                ..=robot.thruster_model(0).max_thrust_n())
                .contains(&f));
        }
    }
    at_rate_limit
}

/// The dynamic programme's sandwich on `demands`: `oracle <= DP <= cost(rounded oracle)`,
/// the gap below 1 %; returns how many steps of the oracle's schedule ride the rate limit.
fn check_against_the_dynamic_programme(demands: &[[f64; 6]]) -> usize {
    let robot = robot("karst.toml");
    let points = 1 + (45.0 / GRID_DEG).round() as usize;
    let dt = DT_S;
    let reach = (robot.joints()[0].rate_max_rad_s * dt).to_degrees() / GRID_DEG;
    assert!(
        (reach - reach.round()).abs() < 1e-9,
        "the rate step is whole grid steps"
    );
    let costs = grid_costs(&robot, demands, points);
    let dp = dt * dynamic_programme(&costs, points, reach.round() as usize);

    // Searched to a tight tolerance, so that the comparison is sharp.
    let settings = OracleSettings {
        tolerance: 1e-10,
        ..OracleSettings::default()
    };
    let oracle = Oracle::new(robot.clone(), &Settings::default(), DT_S, settings).expect("oracle");
    let solution = oracle.solve(demands, &[]).expect("solves");
    let best = &solution.best;
    let at_rate_limit = check_feasible(&robot, best);
    let rounded_cost = oracle
        .evaluate(demands, &rounded(&robot, best))
        .expect("prices")
        .objective_n2_s;
    assert!(
        best.objective_n2_s <= dp * (1.0 + 1e-9),
        "oracle {} > DP {dp}",
        best.objective_n2_s
    );
    assert!(
        dp <= rounded_cost * (1.0 + 1e-12),
        "DP {dp} > rounded oracle {rounded_cost}"
    );
    // The grid error is small: the two sides of the sandwich agree to 1 %.
    assert!(
        rounded_cost - best.objective_n2_s < 1e-2 * dp,
        "{rounded_cost} vs {}",
        best.objective_n2_s
    );
    at_rate_limit
}

/// On four samples the oracle matches the dynamic programme over a 0.5 deg grid within
/// the grid's error: it is no worse than the grid's best (the grid is a feasible subset),
/// and the grid's best is no worse than the oracle's schedule rounded to the grid (which
/// keeps the rate limits), so `oracle <= DP <= cost(rounded oracle)`.
#[test]
fn equals_the_dynamic_programme_within_the_grid_error() {
    // The demands make the joints move as fast as they can.
    assert!(check_against_the_dynamic_programme(&switching_demands()) > 0);
}

/// The same on 40 samples (4 s) of a demand that turns from surge and yaw through heave and
/// pitch to sway and roll and back, where the oracle's starts must find the DP's basin
/// over a longer horizon (1.5 s: 330 000 grid QPs).
#[test]
fn equals_the_dynamic_programme_on_a_longer_horizon() {
    let demands: Vec<[f64; 6]> = (0..40)
        .map(|k| {
            let phase = std::f64::consts::TAU * k as f64 / 40.0;
            let (s, c) = phase.sin_cos();
            [
                20.0 * c.max(0.0) + 3.0,
                12.0 * (-c).max(0.0),
                18.0 * s.max(0.0),
                0.8 * (-c).max(0.0),
                1.0 * s.max(0.0),
                1.0 * c.max(0.0),
            ]
        })
        .collect();
    // 34 of its 78 joint steps ride the rate limit.
    assert!(check_against_the_dynamic_programme(&demands) > 10);
}

/// The pointwise optimum (each sample on its own, no rate limit: a one-sample oracle,
/// itself checked against the grid's per-sample minimum) is a lower bound; here the rate
/// limits bind, so the oracle pays clearly more.
#[test]
fn never_below_the_pointwise_optimum() {
    let robot = robot("karst.toml");
    let demands = switching_demands();
    let oracle = oracle(robot.clone());
    let points = 1 + (45.0 / GRID_DEG).round() as usize;
    let costs = grid_costs(&robot, &demands, points);
    let dt = DT_S;
    let mut pointwise = 0.0;
    for (w, grid) in demands.iter().zip(&costs) {
        let one = oracle
            .solve(&[*w], &[])
            .expect("solves")
            .best
            .objective_n2_s;
        let grid_min = dt * grid.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(
            one <= grid_min * (1.0 + 1e-9),
            "one sample: {one} > grid {grid_min}"
        );
        pointwise += one;
    }
    let mission = oracle
        .solve(&demands, &[])
        .expect("solves")
        .best
        .objective_n2_s;
    assert!(
        mission >= pointwise * (1.0 - 1e-9),
        "{mission} < pointwise {pointwise}"
    );
    assert!(
        mission > 1.01 * pointwise,
        "the rate limits should cost: {mission} vs {pointwise}"
    );
}

/// `||W_F F||^2 + ||W_B (A F - w)||^2` summed times dt, for given angles and thrusts.
fn objective(robot: &Robot, demands: &[[f64; 6]], alpha: &[Vec<f64>], forces: &[Vec<f64>]) -> f64 {
    let s = Settings::default();
    let mut total = 0.0;
    for ((w, a), f) in demands.iter().zip(alpha).zip(forces) {
        let m = robot.configuration_matrix(a);
        let made = &m * nalgebra::DVector::from_column_slice(f);
        total += f.iter().map(|x| (s.thrust_weight * x).powi(2)).sum::<f64>();
        total += (0..6)
            .map(|r| (s.wrench_weights[r] * (made[r] - w[r])).powi(2))
            .sum::<f64>();
    }
    total * DT_S
}

/// Every feasible schedule costs at least the oracle: each constant configuration of a
/// 5 deg grid, and the online allocator (dynamic and local modes from 45/45) with its own
/// thrusts; the online schedule as an extra start gives no worse an answer.
#[test]
fn never_above_a_feasible_schedule() {
    let robot = robot("karst.toml");
    let demands = switching_demands();
    let oracle = oracle(robot.clone());
    let best = oracle
        .solve(&demands, &[])
        .expect("solves")
        .best
        .objective_n2_s;
    let mut compared = 0;
    for i in 0..=9 {
        for j in 0..=9 {
            let alpha = [45f64 + 5.0 * i as f64, 45.0 + 5.0 * j as f64].map(f64::to_radians);
            let fixed = oracle
                .evaluate(&demands, &alpha.repeat(demands.len()))
                .expect("prices");
            assert!(best <= fixed.objective_n2_s * (1.0 + 1e-9), "{alpha:?}");
            compared += 1;
        }
    }
    for mode in [Mode::Dynamic, Mode::Local] {
        let run = RunContext::new(mode, DT_S);
        let mut allocator =
            Allocator::new(robot.clone(), run, Settings::default()).expect("allocator");
        let (mut alpha, mut forces) = (Vec::new(), Vec::new());
        for w in &demands {
            let out = allocator
                .step(&Vector6::from_column_slice(w))
                .expect("steps");
            alpha.push(out.alpha_rad.clone());
            forces.push(out.forces_n.clone());
        }
        let online = objective(&robot, &demands, &alpha, &forces);
        assert!(
            best <= online * (1.0 + 1e-9),
            "{mode}: oracle {best} > online {online}"
        );
        let start = Start {
            label: mode.to_string(),
            alpha_rad: alpha.concat(),
        };
        let seeded = oracle.solve(&demands, &[start]).expect("solves");
        assert!(seeded.best.objective_n2_s <= best * (1.0 + 1e-9));
        assert_eq!(seeded.starts.len(), 10);
        compared += 1;
    }
    assert_eq!(compared, 102);
}

/// Without joints the problem is convex and separable: the oracle is the sum of the
/// per-sample thrust optima, found without a QP.
#[test]
fn a_robot_without_joints_is_priced_sample_by_sample() {
    let robot = robot("bluerov2-heavy.toml");
    let demands = switching_demands();
    let oracle = oracle(robot.clone());
    let solution = oracle.solve(&demands, &[]).expect("solves");
    assert_eq!(solution.starts.len(), 1);
    assert_eq!(solution.starts[0].iterations, 0);
    let one_by_one: f64 = demands
        .iter()
        .map(|w| oracle.evaluate(&[*w], &[]).expect("prices").objective_n2_s)
        .sum();
    assert!((solution.best.objective_n2_s - one_by_one).abs() <= 1e-12 * one_by_one);
}

/// Bad input is an error naming what is wrong, never a panic.
#[test]
fn bad_input_is_an_error() {
    let oracle = oracle(robot("karst.toml"));
    assert_eq!(
        oracle.solve(&[], &[]).unwrap_err(),
        OracleError::EmptyHorizon
    );
    let mut demands = switching_demands();
    demands[2][4] = f64::NAN;
    let e = oracle.solve(&demands, &[]).unwrap_err().to_string();
    assert!(e.contains("sample 2, component 4"), "{e}");
    let short = Start {
        label: "short".into(),
        alpha_rad: vec![1.0; 3],
    };
    let e = oracle
        .solve(&switching_demands(), &[short])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("start `short`: 3 angles for 4 samples x 2 joints"),
        "{e}"
    );
    let settings = OracleSettings {
        start_grid_points: 0,
        ..OracleSettings::default()
    };
    let e = Oracle::new(robot("karst.toml"), &Settings::default(), DT_S, settings).unwrap_err();
    assert!(e.to_string().contains("start_grid_points"), "{e}");
}
