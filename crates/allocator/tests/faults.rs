//! Faults at run time: a failed or degraded thruster, a stuck joint, measured angles.
//! Each allocation is checked against eq. (15) of the problem the fault leaves, written
//! out here with the failed thruster's column removed and solved by brute force over the
//! active sets. (Clarabel, the crate's reference, reports some of these box least-squares
//! problems with the 1e5 wrench weight as primal infeasible.)

mod common;

use common::{
    allocator, angles_from_fractions as angles, karst, reduced_optimum, uniform, without_dead_zone,
    wrench_of,
};
use nalgebra::Vector6;
use proptest::prelude::*;
use std::cell::Cell;

use proptest::test_runner::{TestCaseResult, TestRng, TestRunner};
use rauv_allocator::{AllocError, Health, Mode, Settings};
use rauv_geometry::Robot;

fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        // A manual runner has no source file to keep regressions next to.
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

/// Wrenches up to about twice what karst can produce, so that bounds are active.
fn wrench() -> impl Strategy<Value = Vector6<f64>> {
    prop::array::uniform6(-1.0f64..1.0).prop_map(|u| {
        Vector6::new(
            80.0 * u[0],
            40.0 * u[1],
            40.0 * u[2],
            6.0 * u[3],
            10.0 * u[4],
            10.0 * u[5],
        )
    })
}

fn health() -> impl Strategy<Value = Health> {
    prop_oneof![
        Just(Health::Failed),
        (0.0f64..=1.0).prop_map(|max_fraction| Health::Degraded { max_fraction }),
    ]
}

/// The largest thrust of the robot's model (N): the scale of the tolerances.
fn thrust_scale(robot: &Robot) -> f64 {
    robot
        .thruster_model(0)
        .max_thrust_n()
        .max(-robot.thruster_model(0).min_thrust_n())
}

/// The thrust box of `health` written out from the definition: the limits scaled,
/// a side that then cannot leave the dead zone closed.
fn expected_box(robot: &Robot, health: Health) -> [f64; 2] {
    let (min_n, max_n) = (
        robot.thruster_model(0).min_thrust_n(),
        robot.thruster_model(0).max_thrust_n(),
    );
    let [reverse, forward] = robot.thruster_model(0).smallest_thrust_n();
    match health {
        Health::Healthy => [min_n, max_n],
        Health::Failed => [0.0, 0.0],
        Health::Degraded { max_fraction } => {
            let (lo, hi) = (max_fraction * min_n, max_fraction * max_n);
            [
                if lo <= reverse { lo } else { 0.0 },
                if hi >= forward { hi } else { 0.0 },
            ]
        }
    }
}

/// Runs `test` on `cases` values of `strategy` (seeded: the same cases every run, so that
/// the counts below are reproducible); returns how many checks `test` counted.
fn run<S: Strategy>(
    cases: u32,
    strategy: S,
    test: impl Fn(S::Value, &Cell<usize>) -> TestCaseResult,
) -> usize {
    let checked = Cell::new(0);
    let config = config(cases);
    let rng = TestRng::deterministic_rng(config.rng_algorithm);
    TestRunner::new_with_rng(config, rng)
        .run(&strategy, |value| test(value, &checked))
        .unwrap();
    checked.get()
}

/// With one thruster failed or degraded, in every mode: no thrust on a failed one,
/// every thrust in its (changed) box, and, except in `pinv` and in a travel sample whose
/// demand was price-capped, the thrusts are the optimum of eq. (15) of the reduced problem
/// at the angles reached (checked by brute force; the checks counted). On karst without the
/// dead zone, so that the optimum is the continuous one.
#[test]
fn a_faulty_thruster_is_allocated_around() {
    const CASES: u32 = 40;
    let strategy = (
        prop::sample::select(Mode::ALL.to_vec()),
        prop::array::uniform2(0.0f64..=1.0),
        0usize..7,
        health(),
        prop::collection::vec(wrench(), 1..4),
        prop::collection::vec(wrench(), 1..4),
    );
    let checked = run(
        CASES,
        strategy,
        |(mode, start, thruster, health, before, after), checked| {
            let robot = without_dead_zone(&karst());
            let mut alloc = allocator(&robot, mode);
            alloc.reset(&angles(&robot, &start)).unwrap();
            for w in &before {
                alloc.step(w).unwrap();
            }
            alloc.set_thruster_health(thruster, health).unwrap();
            prop_assert_eq!(alloc.thruster_health(thruster), Some(health));
            let n = robot.thruster_count();
            let [f_min, f_max] = expected_box(&robot, Health::Healthy);
            let (mut lo, mut hi) = (vec![f_min; n], vec![f_max; n]);
            [lo[thruster], hi[thruster]] = expected_box(&robot, health);
            let keep: Vec<bool> = (0..n).map(|i| hi[i] > lo[i]).collect();
            for w in &after {
                let out = alloc.step(w).unwrap().clone();
                for (i, &f) in out.forces_n.iter().enumerate() {
                    prop_assert!(
                        lo[i] <= f && f <= hi[i],
                        "thrust {} = {} outside [{}, {}]",
                        i,
                        f,
                        lo[i],
                        hi[i]
                    );
                }
                prop_assert_eq!(out.status.thrusters_out, usize::from(!keep[thruster]));
                if mode == Mode::Pinv || out.status.price_capped {
                    continue;
                }
                let reference =
                    reduced_optimum(&robot, &out.alpha_rad, w, &uniform(&robot), &keep, &lo, &hi);
                let diff = max_diff(&out.forces_n, &reference);
                prop_assert!(
                    diff <= 1e-5 * thrust_scale(&robot),
                    "differs from the reduced optimum by {:e} N",
                    diff
                );
                checked.set(checked.get() + 1);
            }
            Ok(())
        },
    );
    eprintln!("reduced-problem checks: {checked}");
    // At least one sample of most cases (not `pinv`, one mode in six) is checked.
    assert!(
        checked >= CASES as usize / 2,
        "only {checked} samples checked"
    );
}

/// A stuck joint never moves, in every mode, through steps, measured steps (whatever is
/// measured for it) and resets; the other joint keeps its limits.
#[test]
fn a_stuck_joint_never_moves() {
    let strategy = (
        prop::sample::select(Mode::ALL.to_vec()),
        prop::array::uniform2(0.0f64..=1.0),
        0usize..2,
        0.0f64..=1.0,
        prop::array::uniform2(0.0f64..=1.0),
        prop::collection::vec(wrench(), 1..6),
    );
    run(
        40,
        strategy,
        |(mode, start, joint, stuck, measured, demands), _| {
            let robot = karst();
            let mut alloc = allocator(&robot, mode);
            alloc.reset(&angles(&robot, &start)).unwrap();
            let j = &robot.joints()[joint];
            let angle = j.min_rad + stuck * (j.max_rad - j.min_rad);
            alloc.set_joint_stuck(joint, angle).unwrap();
            prop_assert_eq!(alloc.joint_stuck(joint), Some(angle));
            for (k, w) in demands.iter().enumerate() {
                let out = match k % 3 {
                    0 => alloc.step(w).unwrap().clone(),
                    1 => alloc
                        .step_measured(w, &angles(&robot, &measured))
                        .unwrap()
                        .clone(),
                    _ => {
                        alloc.reset(&angles(&robot, &measured)).unwrap();
                        alloc.step(w).unwrap().clone()
                    }
                };
                prop_assert_eq!(out.alpha_rad[joint], angle);
                prop_assert_eq!(out.status.joints_stuck, 1);
                for (a, jt) in out.alpha_rad.iter().zip(robot.joints()) {
                    prop_assert!(jt.min_rad <= *a && *a <= jt.max_rad);
                }
            }
            Ok(())
        },
    );
}

/// With measured angles the thrusts are allocated at those angles: the optimum of eq. (15)
/// there (brute force), which meets a demand attainable there, in every mode but `pinv`
/// (samples of a `dynamic` travel whose demand was price-capped excepted, a quarter of
/// these: the torque demands are dear; the checks counted). Angles from 50 deg, as in
/// `attainable_wrench_is_met` (near 45/45 A loses rank).
#[test]
fn measured_angles_are_allocated_at() {
    const CASES: u32 = 40;
    let strategy = (
        prop::sample::select(vec![
            Mode::Dynamic,
            Mode::Local,
            Mode::Fixed,
            Mode::Converged,
        ]),
        prop::array::uniform2(0.0f64..=1.0),
        prop::array::uniform2(0.0f64..=1.0),
        prop::array::uniform7(-8.0f64..8.0),
        prop::collection::vec(wrench(), 0..3),
    );
    let checked = run(
        CASES,
        strategy,
        |(mode, commanded, measured, thrusts, before), checked| {
            let robot = without_dead_zone(&karst());
            let mut alloc = allocator(&robot, mode);
            alloc.reset(&angles(&robot, &commanded)).unwrap();
            for w in &before {
                alloc.step(w).unwrap();
            }
            let alpha: Vec<f64> = measured
                .iter()
                .map(|t| (50.0 + 40.0 * t).to_radians())
                .collect();
            let w = wrench_of(&robot, &alpha, &thrusts);
            let out = alloc.step_measured(&w, &alpha).unwrap().clone();
            if out.status.price_capped {
                return Ok(());
            }
            let n = robot.thruster_count();
            let [f_min, f_max] = expected_box(&robot, Health::Healthy);
            let reference = reduced_optimum(
                &robot,
                &alpha,
                &w,
                &uniform(&robot),
                &vec![true; n],
                &vec![f_min; n],
                &vec![f_max; n],
            );
            let diff = max_diff(&out.forces_n, &reference);
            prop_assert!(
                diff <= 1e-5 * thrust_scale(&robot),
                "differs from the optimum at the measured angles by {:e} N",
                diff
            );
            let made = wrench_of(&robot, &alpha, &out.forces_n);
            prop_assert!(
                (made - w).norm() <= 1e-4,
                "misses the demand by {:e}",
                (made - w).norm()
            );
            prop_assert!(out.unattainable.norm() <= 1e-4);
            checked.set(checked.get() + 1);
            Ok(())
        },
    );
    eprintln!("measured-angle checks: {checked}");
    assert!(
        checked >= CASES as usize / 2,
        "only {checked} cases checked"
    );
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Bad fault input is refused with an error naming it, and leaves the state unchanged.
#[test]
fn bad_fault_input_is_refused() {
    let robot = karst();
    let mut alloc = allocator(&robot, Mode::Dynamic);
    let w = Vector6::new(10.0, 0.0, 2.0, 0.0, 0.0, 0.3);
    alloc.step(&w).unwrap();
    let mut twin = alloc.clone();
    let errors = [
        alloc.set_thruster_health(7, Health::Failed).unwrap_err(),
        alloc
            .set_thruster_health(
                2,
                Health::Degraded {
                    max_fraction: f64::NAN,
                },
            )
            .unwrap_err(),
        alloc
            .set_thruster_health(2, Health::Degraded { max_fraction: 1.5 })
            .unwrap_err(),
        alloc.set_joint_stuck(2, 1.0).unwrap_err(),
        alloc.set_joint_stuck(1, 3.0).unwrap_err(),
        alloc.set_joint_stuck(1, f64::NAN).unwrap_err(),
        alloc.free_joint(5).unwrap_err(),
        alloc.step_measured(&w, &[1.0]).unwrap_err(),
        alloc.step_measured(&w, &[1.0, 0.1]).unwrap_err(),
    ];
    let messages: Vec<String> = errors.iter().map(ToString::to_string).collect();
    for (message, needle) in messages.iter().zip([
        "thruster index 7",
        "thruster `3`: degraded max_fraction NaN",
        "max_fraction 1.5",
        "joint index 2",
        "alpha_B",
        "alpha_B",
        "joint index 5",
        "expected 2",
        "alpha_B",
    ]) {
        assert!(message.contains(needle), "`{message}` lacks `{needle}`");
    }
    assert!(matches!(errors[0], AllocError::ThrusterIndex { .. }));
    assert_eq!(
        alloc.step(&w).unwrap().clone(),
        twin.step(&w).unwrap().clone()
    );
}

/// A thruster repaired (`Healthy` again) allocates as before the fault: the same thrusts
/// as an allocator that never had one, once both have settled on a held demand.
#[test]
fn a_repaired_thruster_is_used_again() {
    let robot = karst();
    let w = Vector6::new(20.0, 0.0, 3.0, 0.0, 0.0, 0.5);
    let mut faulty = allocator(&robot, Mode::Fixed);
    let mut healthy = allocator(&robot, Mode::Fixed);
    for alloc in [&mut faulty, &mut healthy] {
        alloc.reset(&[70f64.to_radians(); 2]).unwrap();
    }
    faulty.set_thruster_health(1, Health::Failed).unwrap();
    let out = faulty.step(&w).unwrap();
    assert_eq!(out.forces_n[1], 0.0);
    assert_eq!(out.status.thrusters_out, 1);
    faulty.set_thruster_health(1, Health::Healthy).unwrap();
    for _ in 0..3 {
        faulty.step(&w).unwrap();
        healthy.step(&w).unwrap();
    }
    let (a, b) = (faulty.step(&w).unwrap().clone(), healthy.step(&w).unwrap());
    let diff = max_diff(&a.forces_n, &b.forces_n);
    assert!(diff <= 1e-9, "repaired thrusts differ by {diff:e} N");
    assert_eq!(a.status.thrusters_out, 0);
}

/// Of held demands, how the supervisor re-chooses the configuration after a thruster
/// fails: each demand (attainable by the six thrusters left, made at random angles) is
/// held 200 samples on the whole robot from the nominal start, then the thruster fails
/// and it is held 400 more. The energy reached is compared with the global optimum of the
/// reduced robot (the failed thruster's mount removed: an independent problem), from
/// `common::global_optimum`, and with the optimum at the angles held when it failed (what
/// staying put would cost). Karst without the dead zone; every thruster fails in turn.
#[test]
fn after_a_failure_the_supervisor_rechooses_the_configuration() {
    use common::{global_optimum, random_attainable_demand, FixedAngleProblem, GridReference, Rng};
    let full = without_dead_zone(&karst());
    let settings = Settings::default();
    let grid = GridReference {
        step_deg: 5.0,
        refine_samples: 400,
        plane_minima: None,
    };
    let mut rng = Rng(11);
    let (mut cases, mut within, mut unmet, mut worst, mut stay_worse) = (0, 0, 0, 1.0f64, 0);
    for failed in 0..full.thruster_count() {
        let (mut mounts, mut models) = (full.mounts().to_vec(), full.thruster_models().to_vec());
        mounts.remove(failed);
        models.remove(failed);
        let reduced = Robot::new(full.name(), full.joints().to_vec(), mounts, models).unwrap();
        for _ in 0..6 {
            let demand = random_attainable_demand(&reduced, &mut rng);
            let reference = global_optimum(&reduced, &settings, &demand.w, grid);
            assert!(reference.attainable());
            let mut alloc = allocator(&full, Mode::Dynamic);
            for _ in 0..200 {
                alloc.step(&demand.w).unwrap();
            }
            let held = alloc.alpha_rad().to_vec();
            alloc.set_thruster_health(failed, Health::Failed).unwrap();
            let mut out = alloc.step(&demand.w).unwrap().clone();
            for _ in 1..400 {
                out = alloc.step(&demand.w).unwrap().clone();
            }
            assert_eq!(out.forces_n[failed], 0.0);
            let stay = FixedAngleProblem::new(&reduced, &settings, &demand.w).optimum(&held);
            cases += 1;
            if out.residual_norm() > 1e-4 {
                unmet += 1;
                continue;
            }
            let ratio = out.energy / reference.best.energy;
            worst = worst.max(ratio);
            within += usize::from(ratio <= 1.01);
            stay_worse += usize::from(stay.energy > 1.01 * out.energy);
        }
    }
    eprintln!(
        "after a failure: {within} of {cases} within 1 % of the reduced optimum, worst \
         {worst:.3}, {unmet} unmet; staying at the angles held would cost > 1 % more in \
         {stay_worse}"
    );
    assert!(unmet == 0 && within * 10 >= cases * 9 && worst <= 1.25);
}
