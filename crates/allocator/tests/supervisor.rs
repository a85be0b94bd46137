//! Regression tests of the configuration supervisor (`dynamic` mode): each is named for
//! what broke.

mod common;

use common::{hold, karst, without_dead_zone};
use nalgebra::Vector6;
use rauv_allocator::{Allocator, Mode, RunContext, Settings};
use rauv_geometry::{Joint, Robot};

/// Samples a demand is held, as in `tests/global.rs`.
const HOLD_SAMPLES: usize = 400;

/// One of the demands: from 45/45 the local scheme ends at 90/45 with 20 times
/// the energy the supervisor reaches (about 30.7 N^2 at 52.7/90).
fn demand() -> Vector6<f64> {
    Vector6::new(-4.45, -1.87, -0.76, -0.30, -0.40, 0.15)
}

/// A run in `mode` at the paper's sample time.
fn run(mode: Mode) -> RunContext {
    RunContext {
        mode,
        ..RunContext::default()
    }
}

fn start() -> Vec<f64> {
    vec![45f64.to_radians(); 2]
}

/// Holds `w` after `before` (samples of other demands) and returns the settled energy and
/// whether the joints are still travelling.
fn settle_after(robot: &Robot, before: &[Vector6<f64>]) -> (f64, bool) {
    let mut alloc = Allocator::new(robot.clone(), run(Mode::Dynamic), Settings::default()).unwrap();
    alloc.reset(&start()).unwrap();
    for w in before {
        let _ = alloc.step(w);
    }
    for _ in 1..HOLD_SAMPLES {
        alloc.step(&demand()).unwrap();
    }
    let out = alloc.step(&demand()).unwrap();
    assert!(out.residual_norm() < 1e-4, "demand unmet: {out:?}");
    (out.energy, out.status.travelling)
}

/// Regression: a first sample of exactly zero demand (a controller at rest) made the
/// window's RMS zero, and every later demand was gated down to zero: the supervisor never
/// moved again (290 against 86 N^2 on a surge demand).
/// Regression: after the robot stops, the window's mean decays faster than its RMS, so
/// the zero demand turned steady and searches ran at rest (229 local steps over 2 min,
/// the first 28 s after stopping), priced by the spread alone.
#[test]
fn a_robot_at_rest_after_moving_searches_nothing() {
    let robot = without_dead_zone(&karst());
    let mut alloc = Allocator::new(robot, run(Mode::Dynamic), Settings::default()).unwrap();
    alloc.reset(&start()).unwrap();
    let moving = Vector6::new(20.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let moved: usize = (0..HOLD_SAMPLES)
        .map(|_| alloc.step(&moving).unwrap().status.search_steps)
        .sum();
    assert!(moved > 0, "the held demand was never searched");
    // The search of the held demand may take one more valuation as the robot stops.
    let stopping = 100;
    let rest = Vector6::zeros();
    for _ in 0..stopping {
        alloc.step(&rest).unwrap();
    }
    let at_rest: usize = (0..3 * HOLD_SAMPLES)
        .map(|_| alloc.step(&rest).unwrap().status.search_steps)
        .sum();
    assert_eq!(at_rest, 0, "searched at rest");
}

#[test]
fn a_zero_first_demand_does_not_close_the_demand_window() {
    let robot = without_dead_zone(&karst());
    let (fresh, _) = settle_after(&robot, &[]);
    let (after_rest, _) = settle_after(&robot, &[Vector6::zeros(); 3]);
    assert!(
        (after_rest - fresh).abs() <= 1e-3 * fresh,
        "{after_rest} after rest vs {fresh}"
    );
}

/// Regression: a failed step (a finite demand that overflows) still entered the demand
/// window, whose second moment became infinite: the supervisor never moved again.
#[test]
fn an_overflowing_demand_leaves_the_supervisor_usable() {
    let robot = without_dead_zone(&karst());
    let huge = Vector6::repeat(1e300);
    let mut probe = Allocator::new(robot.clone(), run(Mode::Dynamic), Settings::default()).unwrap();
    assert!(probe.step(&huge).is_err(), "the demand must overflow");
    let (fresh, _) = settle_after(&robot, &[]);
    let (after_error, _) = settle_after(&robot, &[huge]);
    assert!(
        (after_error - fresh).abs() <= 1e-3 * fresh,
        "{after_error} after an error vs {fresh}"
    );
}

/// Regression: with joint limits whose grid's last point rounded above the upper limit
/// (31-95 deg, 14 points), the joints, clamped to the limit, never reached the target and
/// travelled forever.
#[test]
fn a_travel_arrives_whatever_the_joint_limits() {
    let robot = without_dead_zone(&karst());
    let joints = robot.joints().iter().map(|joint| Joint {
        min_rad: 31f64.to_radians(),
        max_rad: 95f64.to_radians(),
        ..joint.clone()
    });
    let (mounts, models) = (robot.mounts().to_vec(), robot.thruster_models().to_vec());
    let robot = Robot::new(robot.name(), joints.collect(), mounts, models).unwrap();
    let (_, travelling) = settle_after(&robot, &[]);
    assert!(!travelling, "still travelling after {HOLD_SAMPLES} samples");
}

/// Regression: a map of one point per joint (`max_map_points = 1`) pinned the predictor
/// within 10 deg of the middle of the joint range; with no basins to tell apart, it now
/// refines over the whole range and settles where the local scheme does from there.
#[test]
fn a_one_point_map_leaves_the_predictor_the_whole_range() {
    let robot = without_dead_zone(&karst());
    let mut settings = Settings::default();
    settings.supervisor.max_map_points = 1;
    let middle = vec![67.5f64.to_radians(); 2];
    let one_point = hold(
        &robot,
        run(Mode::Dynamic),
        &settings,
        &middle,
        &demand(),
        HOLD_SAMPLES,
    );
    let reference = hold(
        &robot,
        run(Mode::Local),
        &Settings::default(),
        &middle,
        &demand(),
        HOLD_SAMPLES,
    );
    let farthest = one_point
        .alpha_rad
        .iter()
        .map(|a| (a - middle[0]).abs().to_degrees())
        .fold(0.0, f64::max);
    assert!(
        farthest > 10.0,
        "pinned near the middle: {:?}",
        one_point.alpha_rad
    );
    assert!(
        one_point.energy <= reference.energy * 1.01,
        "{} vs local {}",
        one_point.energy,
        reference.energy
    );
}

/// The supervisor exists in `dynamic` mode only: the other modes do not build its map (a
/// setting of it that is valid but expensive does not slow them).
#[test]
fn other_modes_are_not_supervised() {
    let robot = karst();
    for mode in [Mode::Local, Mode::Fixed, Mode::Pinv, Mode::Converged] {
        let mut alloc = Allocator::new(robot.clone(), run(mode), Settings::default()).unwrap();
        for _ in 0..20 {
            let out = alloc.step(&demand()).unwrap();
            assert!(!out.status.travelling && !out.status.target_moved);
        }
    }
}

/// Regression: on a robot without joints (bluerov2-heavy) `dynamic` mode, the default,
/// never returned from `Allocator::new`: the map's points-per-joint search did not end.
#[test]
fn a_robot_without_joints_is_allocated_in_dynamic_mode() {
    let robot = common::shipped_robot("bluerov2-heavy");
    assert_eq!(robot.joint_count(), 0);
    let w = Vector6::new(10.0, 0.0, 2.0, 0.0, 0.0, 0.5);
    let settings = Settings::default();
    let dynamic = hold(&robot, run(Mode::Dynamic), &settings, &[], &w, 20);
    let fixed = hold(&robot, run(Mode::Fixed), &settings, &[], &w, 20);
    assert!(dynamic.residual_norm() < 1e-6, "{dynamic:?}");
    assert!((dynamic.energy - fixed.energy).abs() <= 1e-9 * fixed.energy);
}

/// Regression: wrench weights so large that `W_B^-2` underflows beside `A W_F^-2 A^T`
/// panicked while the map was built; it is a setting error naming them.
#[test]
fn extreme_wrench_weights_are_a_setting_error() {
    let settings = Settings {
        wrench_weights: [1e160; 6],
        ..Settings::default()
    };
    let err = Allocator::new(karst(), run(Mode::Dynamic), settings)
        .unwrap_err()
        .to_string();
    assert!(err.contains("wrench_weights"), "{err}");
}
