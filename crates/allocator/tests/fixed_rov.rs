//! A fixed 8-thruster vectored ROV (the shipped `bluerov2-heavy.toml`): within the thrust
//! limits the allocation is the minimum-norm exact one, `A^+ w` (an SVD pseudo-inverse,
//! independent of the allocator's solvers), for thruster models with and without a dead zone.

mod common;

use nalgebra::{DVector, Vector6};
use rauv_allocator::{Allocator, Mode, RunContext, Settings};
use rauv_geometry::thruster::TableRow;
use rauv_geometry::{DeadZone, Robot, ThrusterModel};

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
    let pinv = robot
        .configuration_matrix(&[])
        .pseudo_inverse(1e-12)
        .expect("the SVD converges");
    let fixed = RunContext {
        mode: Mode::Fixed,
        ..RunContext::default()
    };
    let mut allocator = Allocator::new(robot, fixed, Settings::default()).unwrap();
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
    let robot = Robot::new("limits-only", vec![], shipped.mounts, model).unwrap();
    assert_minimum_norm(robot);
}
