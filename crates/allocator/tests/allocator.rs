//! The allocator's contract: bounds on every output for any finite input, exact allocation
//! when attainable, errors that leave the state unchanged, settling at a KKT point, and
//! energy against the fixed configuration.

mod common;

use common::{allocator, corrector_objective, jalpha_fd, karst, with_thruster_model, wrench_of};
use nalgebra::{DMatrix, DVector, Vector6};
use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;
use rauv_allocator::Mode;
use rauv_geometry::{DeadZone, Robot};

fn mode_strategy() -> impl Strategy<Value = Mode> {
    prop::sample::select(Mode::ALL.to_vec())
}

/// A point of the joint box from fractions in [0, 1] (the bounds themselves included).
fn angles(robot: &Robot, fractions: &[f64]) -> Vec<f64> {
    robot
        .joints()
        .iter()
        .zip(fractions)
        .map(|(j, t)| j.min_rad + t * (j.max_rad - j.min_rad))
        .collect()
}

fn fraction() -> impl Strategy<Value = f64> {
    prop_oneof![Just(0.0), Just(1.0), 0.0f64..1.0]
}

/// Wrenches up to about twice what karst can produce (7 x 51 N of surge at most).
fn wrench() -> impl Strategy<Value = Vector6<f64>> {
    prop::array::uniform6(-1.0f64..1.0).prop_map(|u| {
        Vector6::new(
            700.0 * u[0],
            200.0 * u[1],
            200.0 * u[2],
            30.0 * u[3],
            60.0 * u[4],
            60.0 * u[5],
        )
    })
}

fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource(
            "proptest-regressions",
        ))),
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config(48))]

    /// For any finite wrench from any reachable state, in every mode: thrusts and angles in
    /// their boxes, the joint rate limit, finite outputs, consistent derived fields.
    #[test]
    fn outputs_respect_every_bound(
        mode in mode_strategy(),
        start in prop::array::uniform2(fraction()),
        target in prop::array::uniform2(fraction()),
        history in prop::collection::vec(wrench(), 0..4),
        w in wrench(),
    ) {
        let robot = karst();
        let mut alloc = allocator(&robot, mode);
        alloc.reset(&angles(&robot, &start)).unwrap();
        alloc.set_target_angles(&angles(&robot, &target)).unwrap();
        for h in &history {
            alloc.step(h).unwrap();
        }
        let before = alloc.alpha_rad().to_vec();
        let out = alloc.step(&w).unwrap().clone();
        let (f_min, f_max) = (robot.thruster_model(0).min_thrust_n(), robot.thruster_model(0).max_thrust_n());
        let [pwm_lo, pwm_hi] = robot.thruster_model(0).pwm_range_us().expect("a table");
        for (i, &f) in out.forces_n.iter().enumerate() {
            prop_assert!(f.is_finite() && f >= f_min && f <= f_max, "thrust {i} = {f}");
            prop_assert_eq!(out.saturated[i], f <= f_min || f >= f_max);
            let pwm = out.pwm_us[i].expect("karst has tables");
            prop_assert!(pwm >= pwm_lo && pwm <= pwm_hi);
            // A commanded thrust is one the thruster can produce (dead-zone compensated).
            prop_assert_eq!(robot.thruster_model(0).compensate(f), f);
        }
        for (j, joint) in robot.joints().iter().enumerate() {
            let a = out.alpha_rad[j];
            prop_assert!(a.is_finite() && a >= joint.min_rad && a <= joint.max_rad);
            let limit = joint.rate_max_rad_s * alloc.run().dt_s;
            prop_assert!((a - before[j]).abs() <= limit + 1e-12, "joint {j} moved too fast");
        }
        let achieved = wrench_of(&robot, &out.alpha_rad, &out.forces_n);
        prop_assert!((achieved - out.wrench_achieved).norm() < 1e-9 * (1.0 + achieved.norm()));
        prop_assert!((out.residual - (w - achieved)).norm() < 1e-9 * (1.0 + w.norm()));
        let energy: f64 = out.forces_n.iter().map(|f| f * f).sum();
        prop_assert!((out.energy - energy).abs() <= 1e-12 * (1.0 + energy));
        prop_assert_eq!(out.wrench_desired, w);
    }

    /// NaN or infinite input is an error and leaves the state unchanged: the next step
    /// equals that of an allocator that never saw the bad input.
    #[test]
    fn non_finite_input_is_refused_without_side_effects(
        mode in mode_strategy(),
        history in prop::collection::vec(wrench(), 0..4),
        axis in 0usize..6,
        bad in prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY)],
        w in wrench(),
    ) {
        let robot = karst();
        let mut alloc = allocator(&robot, mode);
        for h in &history {
            alloc.step(h).unwrap();
        }
        let mut twin = alloc.clone();
        let mut input = w;
        input[axis] = bad;
        prop_assert!(alloc.step(&input).is_err());
        prop_assert!(alloc.reset(&[bad, 1.0]).is_err());
        prop_assert!(alloc.set_target_angles(&[1.0, bad]).is_err());
        prop_assert!(alloc.reset(&[1.0]).is_err());
        let a = alloc.step(&w).unwrap().clone();
        let b = twin.step(&w).unwrap().clone();
        prop_assert_eq!(a, b);
    }
}

/// The conditioning margin of the attainable test: the smallest singular value of A over
/// the angles it draws. Near 45/45 A loses rank (3 at 45/45) and the corrector's residual,
/// about |lambda| / (2 W_B^2), grows with 1 / sigma_min^2.
const ATTAINABLE_MIN_DEG: f64 = 50.0;

proptest! {
    #![proptest_config(config(48))]

    /// A wrench attainable with margin at the current angles (w = A F0, F0 well inside the
    /// box and outside the dead zone) is met to 1e-6, unless the dead zone rounded more
    /// thrusts than the redundancy (7 - 6 = 1 on karst) can make up for (none for `pinv`,
    /// which does not re-solve after rounding). `converged` and `dynamic` are not
    /// included: they may move the angles within the sample (the supervisor may start a
    /// travel to another basin), so attainability at the start says nothing. `local` starts
    /// from `F = 0, lambda = 0`, where its angle step is zero.
    #[test]
    fn attainable_wrench_is_met(
        mode in prop::sample::select(vec![Mode::Local, Mode::Fixed, Mode::Pinv]),
        start in prop::array::uniform2(0.0f64..1.0),
        magnitude in prop::array::uniform7(1.0f64..15.0),
        sign in prop::array::uniform7(any::<bool>()),
    ) {
        let robot = karst();
        let alpha: Vec<f64> = start
            .iter()
            .map(|t| (ATTAINABLE_MIN_DEG + t * (90.0 - ATTAINABLE_MIN_DEG)).to_radians())
            .collect();
        // ||F0|| <= sqrt(7) * 15 < 40 N: even the minimum-norm (pinv) solution stays inside.
        let f0: Vec<f64> = magnitude
            .iter()
            .zip(sign)
            .map(|(m, s)| if s { *m } else { -m })
            .collect();
        let w = wrench_of(&robot, &alpha, &f0);
        let mut alloc = allocator(&robot, mode);
        alloc.reset(&alpha).unwrap();
        let out = alloc.step(&w).unwrap();
        let [reverse, forward] = robot.thruster_model(0).smallest_thrust_n();
        let rounded = out
            .forces_n
            .iter()
            .filter(|&&f| f == 0.0 || f == reverse || f == forward)
            .count();
        // pinv rounds without making up for it (the classic mixer): no rounding allowed.
        let allowed = if mode == Mode::Pinv { 0 } else { robot.thruster_count() - 6 };
        if rounded <= allowed {
            prop_assert!(out.residual.norm() <= 1e-6, "residual {:e}", out.residual.norm());
        }
    }
}

/// The KKT conditions of min ||F||^2 s.t. A(alpha) F = w, box, at (alpha, F): returns the
/// stationarity residuals in F and in alpha (sign-corrected at active bounds), relative.
fn kkt_residuals(robot: &Robot, alpha: &[f64], forces: &[f64], w: &Vector6<f64>) -> (f64, f64) {
    let (f_min, f_max) = (
        robot.thruster_model(0).min_thrust_n(),
        robot.thruster_model(0).max_thrust_n(),
    );
    let a = robot.configuration_matrix(alpha);
    let free: Vec<usize> = (0..forces.len())
        .filter(|&i| forces[i] > f_min && forces[i] < f_max)
        .collect();
    // Least-squares multipliers from the free thrusts: 2 F_free = A_free^T lambda.
    let a_free = DMatrix::from_fn(6, free.len(), |r, c| a[(r, free[c])]);
    let two_f = DVector::from_iterator(free.len(), free.iter().map(|&i| 2.0 * forces[i]));
    let svd = a_free.transpose().svd(true, true);
    let lambda = svd.solve(&two_f, 1e-12).unwrap();
    let f_residual = (a_free.transpose() * &lambda - &two_f).norm() / (1.0 + two_f.norm());
    // dL/dalpha = -lambda^T d(A F)/dalpha: zero inside, of the right sign at a bound.
    let jalpha = jalpha_fd(robot, alpha, forces);
    let grad = -(jalpha.transpose() * &lambda);
    let scale = 1.0 + lambda.norm() * jalpha.norm();
    let mut a_residual: f64 = 0.0;
    for (j, joint) in robot.joints().iter().enumerate() {
        let g = grad[j];
        let violation = if alpha[j] <= joint.min_rad {
            (-g).max(0.0)
        } else if alpha[j] >= joint.max_rad {
            g.max(0.0)
        } else {
            g.abs()
        };
        a_residual = a_residual.max(violation / scale);
    }
    assert!((wrench_of(robot, alpha, forces) - w).norm() < 1e-6);
    (f_residual, a_residual)
}

/// Held at a constant attainable wrench, the dynamic mode settles (the angles stop moving)
/// at a KKT point of the NLP, and once the wrench is met its energy does not rise.
#[test]
fn dynamic_settles_at_a_kkt_point() {
    let robot = karst();
    for w in [
        Vector6::new(20.0, 0.0, 3.0, 0.0, 0.0, 0.5),
        Vector6::new(15.0, 4.0, -6.0, 0.2, 0.5, -0.4),
    ] {
        let mut alloc = allocator(&robot, Mode::Dynamic);
        let mut energies = Vec::new();
        let mut last = alloc.alpha_rad().to_vec();
        let mut still = 0;
        for _ in 0..400 {
            let out = alloc.step(&w).unwrap().clone();
            let moved = out
                .alpha_rad
                .iter()
                .zip(&last)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            last.copy_from_slice(&out.alpha_rad);
            still = if moved < 1e-12 { still + 1 } else { 0 };
            if out.residual.norm() < 1e-6 {
                // The NLP's energy: the corrector's thrusts before dead-zone rounding (the
                // commanded energy jumps when a small thrust crosses the dead zone).
                let f = alloc.linearisation_forces_n();
                energies.push(f.iter().map(|f| f * f).sum::<f64>());
            }
        }
        assert!(still >= 20, "the angles still move at {last:?}");
        let (f_res, a_res) = kkt_residuals(&robot, &last, alloc.linearisation_forces_n(), &w);
        // The settled point is a fixed point of predictor (penalty rho = 1e6) + corrector
        // (W_B^2 = 1e10): their thrusts differ by about |lambda| / (rho sigma_min(A)), which
        // shows in the angle stationarity at about 1e-5 relative.
        assert!(
            f_res < 1e-9 && a_res < 1e-4,
            "KKT residuals {f_res:e} {a_res:e}"
        );
        assert!(!energies.is_empty());
        for pair in energies.windows(2) {
            assert!(pair[1] <= pair[0] * (1.0 + 1e-9), "energy rose: {pair:?}");
        }
    }
}

/// For a surge-heavy wrench the dynamic and local modes settle at an energy below the fixed
/// 90/90 configuration's, the converged mode reaches the local mode's point, and the
/// supervisor's basin is as good to 2 %.
#[test]
fn dynamic_beats_fixed_90_90_on_surge() {
    let robot = karst();
    let w = Vector6::new(30.0, 0.0, 2.0, 0.0, 0.0, 0.3);
    let settle = |mode: Mode, start_deg: f64| {
        let mut alloc = allocator(&robot, mode);
        alloc.reset(&[start_deg.to_radians(); 2]).unwrap();
        let mut out = alloc.step(&w).unwrap().clone();
        for _ in 0..200 {
            out = alloc.step(&w).unwrap().clone();
        }
        out
    };
    let fixed = settle(Mode::Fixed, 90.0);
    let local = settle(Mode::Local, 45.0);
    let dynamic = settle(Mode::Dynamic, 45.0);
    let converged = settle(Mode::Converged, 45.0);
    for out in [&fixed, &local, &dynamic] {
        assert!(out.residual.norm() < 1e-6, "{out:?}");
    }
    assert!(
        local.energy < fixed.energy,
        "local {} vs fixed 90/90 {}",
        local.energy,
        fixed.energy
    );
    assert!(!converged.status.iteration_limit_hit);
    assert!((converged.energy - local.energy).abs() < 1e-6 * local.energy);
    // Within 2 % (seen 1.3 %): the supervisor prices every direction a little
    // (`direction_floor`), which keeps it slightly further from the rank-deficient corner
    // than the local optimum.
    assert!(
        dynamic.energy <= local.energy * 1.02,
        "dynamic {} vs local {}",
        dynamic.energy,
        local.energy
    );
}

/// A new allocator starts at the joints' reference angles, not at their lower limits:
/// karst's 45/45 (both at once), tilt3's 0/0/0 (limits -90 deg), in every mode; the first
/// step of `fixed` mode (no target set) stays there.
#[test]
fn a_new_allocator_starts_at_the_reference_angles() {
    // On tilt3 the reference is not the lower limit, so the test tells them apart.
    assert!(common::tilt3()
        .joints()
        .iter()
        .all(|j| j.reference_rad > j.min_rad));
    for robot in [karst(), common::tilt3()] {
        let reference: Vec<f64> = robot.joints().iter().map(|j| j.reference_rad).collect();
        for mode in Mode::ALL {
            let alloc = allocator(&robot, mode);
            assert_eq!(
                alloc.alpha_rad(),
                reference.as_slice(),
                "{} {mode}",
                robot.name()
            );
        }
        let mut fixed = allocator(&robot, Mode::Fixed);
        let w = Vector6::new(1.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        assert_eq!(
            fixed.step(&w).unwrap().alpha_rad,
            reference,
            "{}",
            robot.name()
        );
    }
}

/// `pinv` has no corrector: it refuses an objective or a dead-zone search it cannot honour,
/// naming the setting, the value and the mode, and every mode with a corrector takes both.
#[test]
fn pinv_refuses_what_it_cannot_honour() {
    use rauv_allocator::{Allocator, ConfigError, DeadZoneSearch, Objective, RunContext, Settings};
    let given = [
        (
            Settings {
                objective: Objective::Electrical,
                ..Settings::default()
            },
            ("objective", "electrical"),
        ),
        (
            Settings {
                dead_zone_search: DeadZoneSearch::Exact,
                ..Settings::default()
            },
            ("dead_zone_search", "exact"),
        ),
    ];
    let mut refused = 0;
    for (settings, (setting, value)) in given {
        for mode in Mode::ALL {
            let run = RunContext {
                mode,
                ..RunContext::default()
            };
            match Allocator::new(karst(), run, settings.clone()) {
                Ok(_) => assert!(mode.uses_corrector(), "{mode} took {setting}"),
                Err(e) => {
                    assert!(!mode.uses_corrector(), "{mode}: {e}");
                    let expected = ConfigError::NotInMode {
                        mode,
                        setting,
                        value,
                    };
                    assert_eq!(e, expected);
                    let text = e.to_string();
                    assert!(
                        text.contains(setting) && text.contains(value) && text.contains("pinv")
                    );
                    refused += 1;
                }
            }
        }
    }
    assert_eq!(refused, 2);
    // At the defaults pinv is built as before.
    let run = RunContext {
        mode: Mode::Pinv,
        ..RunContext::default()
    };
    assert!(Allocator::new(karst(), run, Settings::default()).is_ok());
}

/// Fixed mode moves toward a scheduled target at exactly the rate limit, then holds it.
#[test]
fn fixed_mode_follows_its_target_at_the_rate_limit() {
    let robot = karst();
    let mut alloc = allocator(&robot, Mode::Fixed);
    let limit = robot.joints()[0].rate_max_rad_s * alloc.run().dt_s;
    let target = [70f64.to_radians(), 50f64.to_radians()];
    alloc.set_target_angles(&target).unwrap();
    let w = Vector6::new(10.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let first = alloc.step(&w).unwrap().alpha_rad.clone();
    assert!((first[0] - (45f64.to_radians() + limit)).abs() < 1e-12);
    assert!((first[1] - (45f64.to_radians() + limit)).abs() < 1e-12);
    for _ in 0..20 {
        alloc.step(&w).unwrap();
    }
    assert_eq!(alloc.alpha_rad(), &target);
}

/// An unattainable wrench saturates thrusters, flags them, and reports what is missing.
#[test]
fn saturation_and_residual_are_reported() {
    let robot = karst();
    let mut alloc = allocator(&robot, Mode::Fixed);
    alloc.reset(&[90f64.to_radians(); 2]).unwrap();
    let out = alloc
        .step(&Vector6::new(1000.0, 0.0, 0.0, 0.0, 0.0, 0.0))
        .unwrap();
    assert!(out.saturated.iter().any(|&s| s));
    assert!(out.residual[0] > 500.0);
}

proptest! {
    #![proptest_config(config(96))]

    /// Small demands, where thrusts fall in the dead zone or near it, are never served
    /// worse in the corrector's objective than by commanding no thrust at all, in either
    /// dead-zone mode: rounding every small thrust up to the smallest one the thruster
    /// makes can overshoot by more than the demand, and rounding thrusts that cancel each
    /// other (near a singular configuration) can unbalance the rest.
    #[test]
    fn dead_zone_compensation_never_does_worse_than_no_thrust(
        start in prop::array::uniform2(fraction()),
        u in prop::array::uniform6(-1.0f64..1.0),
        scale in 0.0f64..3.0,
        round_to_min in any::<bool>(),
    ) {
        let model = karst().thruster_model(0).clone().with_dead_zone(if round_to_min {
            DeadZone::RoundToMin
        } else {
            DeadZone::RoundToZero
        });
        let robot = with_thruster_model(&karst(), model);
        let alpha = angles(&robot, &start);
        let w = Vector6::from(u) * scale;
        let mut alloc = allocator(&robot, Mode::Fixed);
        alloc.reset(&alpha).unwrap();
        let out = alloc.step(&w).unwrap();
        let served = corrector_objective(&robot, &alpha, &out.forces_n, &w);
        let nothing = corrector_objective(&robot, &alpha, &[0.0; 7], &w);
        prop_assert!(served <= nothing * (1.0 + 1e-12), "{served} > {nothing}");
    }
}

/// Regression: a 0.5 N surge demand at 70/70 put all seven thrusters at their smallest
/// thrust (0.39 N), making 2.49 N: a residual of 1.99 N, four times the demand.
#[test]
fn regression_small_surge_is_not_overshot() {
    let robot = karst();
    let alpha = [70f64.to_radians(); 2];
    for surge in [1e-9, 0.1, 0.5, 1.0, 1.5, 2.0] {
        let mut alloc = allocator(&robot, Mode::Fixed);
        alloc.reset(&alpha).unwrap();
        let out = alloc
            .step(&Vector6::new(surge, 0.0, 0.0, 0.0, 0.0, 0.0))
            .unwrap();
        assert!(
            out.residual.norm() <= surge * (1.0 + 1e-12),
            "surge {surge} N: residual {}",
            out.residual.norm()
        );
    }
}
