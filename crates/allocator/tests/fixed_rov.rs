//! Vehicles without joints. A fixed 8-thruster vectored ROV (the shipped
//! `bluerov2-heavy.toml`): within the thrust limits the allocation is the minimum-norm exact
//! one, `A^+ w` (an SVD pseudo-inverse, independent of the allocator's solvers), for thruster
//! models with and without a dead zone. Forward-only thrusters in opposed pairs: only the
//! thruster pushing the demanded way runs, with the demand.

mod common;

use nalgebra::{DVector, Vector3, Vector6};
use rauv_allocator::{Allocator, DeadZoneSearch, Mode, RunContext, Settings};
use rauv_geometry::thruster::TableRow;
use rauv_geometry::{DeadZone, Mount, Robot, ThrusterModel};

/// Largest distance between a thrust and the pseudo-inverse's (N).
const THRUST_TOLERANCE_N: f64 = 1e-6;

/// Wrenches well inside what the ROV can make, every one needing several thrusters and
/// none a thrust inside the T200's dead zone (0.39 N).
const WRENCHES: [[f64; 6]; 4] = [
    [20.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.0, 0.0, 2.0],
    [10.0, -8.0, 15.0, 0.0, 0.0, -1.0],
    [-12.0, 3.0, -20.0, 0.5, -1.0, 1.5],
];

fn assert_minimum_norm(robot: Robot) {
    assert_minimum_norm_with(robot, Settings::default());
}

/// [`assert_minimum_norm`] with `settings`.
fn assert_minimum_norm_with(robot: Robot, settings: Settings) {
    let pinv = robot
        .configuration_matrix(&[])
        .pseudo_inverse(1e-12)
        .expect("the SVD converges");
    let fixed = RunContext {
        mode: Mode::Fixed,
        ..RunContext::default()
    };
    let mut allocator = Allocator::new(robot, fixed, settings).unwrap();
    for w in WRENCHES {
        let w = Vector6::from(w);
        let expected = &pinv * DVector::from_column_slice(w.as_slice());
        let out = allocator.step(&w).unwrap();
        for (i, (f, e)) in out.forces_n.iter().zip(expected.iter()).enumerate() {
            assert!(
                (f - e).abs() < THRUST_TOLERANCE_N,
                "wrench {w:?}, thruster {i}: {f} N, A^+ w gives {e} N"
            );
        }
    }
}

#[test]
fn the_t200_rov_allocates_the_minimum_norm_thrusts() {
    assert_minimum_norm(common::shipped_robot("bluerov2-heavy"));
}

/// Regression: a thruster table of limits only (-40 N at 1100 us, +40 N at 1900 us, no dead
/// band) made its 40 N the dead zone, and every allocation came out zero without an error or
/// a status flag.
#[test]
fn regression_a_limits_only_thruster_allocates() {
    let row = |pwm_us, thrust_n| TableRow {
        pwm_us,
        thrust_n,
        power_w: 400.0,
    };
    let limits = vec![row(1100.0, -40.0), row(1900.0, 40.0)];
    let model =
        ThrusterModel::new(limits, [1500.0, 1500.0], 1500.0, DeadZone::RoundToZero).unwrap();
    let shipped = common::shipped_robot("bluerov2-heavy");
    let models = vec![model; shipped.thruster_count()];
    let robot = Robot::new("limits-only", vec![], shipped.mounts().to_vec(), models).unwrap();
    assert_minimum_norm(robot);
}

/// The same vehicle with thrusters known by their limits only (no table, no dead zone):
/// the allocation is the minimum-norm exact one with either dead-zone search, and no
/// thruster has a PWM.
#[test]
fn a_robot_of_limits_only_allocates_the_minimum_norm_thrusts() {
    let shipped = common::shipped_robot("bluerov2-heavy");
    let model = ThrusterModel::limits(-40.0, 40.0).unwrap();
    let models = vec![model; shipped.thruster_count()];
    let robot = Robot::new("limits", vec![], shipped.mounts().to_vec(), models).unwrap();
    assert_minimum_norm(robot.clone());
    let exact = Settings {
        dead_zone_search: DeadZoneSearch::Exact,
        ..Settings::default()
    };
    assert_minimum_norm_with(robot.clone(), exact);
    let mut allocator = Allocator::new(robot, RunContext::default(), Settings::default()).unwrap();
    let out = allocator.step(&Vector6::from(WRENCHES[0])).unwrap();
    assert!(
        out.forces_n.iter().any(|f| f.abs() > 1.0),
        "{:?}",
        out.forces_n
    );
    assert!(out.pwm_us.iter().all(Option::is_none));
}

/// Six forward-only thrusters at the centre, one along each of +-x, +-y, +-z: a force is
/// made by the three thrusters pushing its way, and the others stay at zero (their lower
/// limit), with each search of the dead zone.
#[test]
fn forward_only_thrusters_in_opposed_pairs() {
    let row = |pwm_us, thrust_n, power_w| TableRow {
        pwm_us,
        thrust_n,
        power_w,
    };
    let rows = vec![
        row(1000.0, 0.0, 0.0),
        row(1100.0, 0.0, 0.0),
        row(2000.0, 40.0, 300.0),
    ];
    let model = ThrusterModel::new(rows, [1000.0, 1100.0], 1000.0, DeadZone::RoundToZero).unwrap();
    let axes = [
        Vector3::x(),
        -Vector3::x(),
        Vector3::y(),
        -Vector3::y(),
        Vector3::z(),
        -Vector3::z(),
    ];
    let mounts = axes
        .iter()
        .enumerate()
        .map(|(i, &u)| Mount::fixed(format!("t{i}"), Vector3::zeros(), u).unwrap())
        .collect();
    let robot = Robot::new("forward-only", vec![], mounts, vec![model; axes.len()]).unwrap();
    for search in [DeadZoneSearch::Candidates, DeadZoneSearch::Exact] {
        let settings = Settings {
            dead_zone_search: search,
            ..Settings::default()
        };
        let fixed = RunContext {
            mode: Mode::Fixed,
            ..RunContext::default()
        };
        let mut allocator = Allocator::new(robot.clone(), fixed, settings).unwrap();
        let out = allocator
            .step(&Vector6::new(10.0, -5.0, 3.0, 0.0, 0.0, 0.0))
            .unwrap();
        let expected = [10.0, 0.0, 0.0, 5.0, 3.0, 0.0];
        for (i, (f, e)) in out.forces_n.iter().zip(expected).enumerate() {
            assert!(
                (f - e).abs() < THRUST_TOLERANCE_N,
                "{search:?}, thruster {i}: {f} N, want {e} N"
            );
        }
    }
}
