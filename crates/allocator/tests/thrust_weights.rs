//! Per-thruster thrust weights W_F (`Settings::thrust_weights_by_name`): the allocation is
//! the weighted optimum (a two-thruster hand check and a brute force on a vectored ROV),
//! the angles the predictor settles at are a minimum of the weighted problem over the
//! joints (an independent compass search), and bad names and values are refused with
//! errors naming the key.

mod common;

use common::reduced_optimum;
use nalgebra::{Vector3, Vector6};
use rauv_allocator::corrector::Corrector;
use rauv_allocator::{Allocator, ConfigError, Mode, RunContext, Settings};
use rauv_geometry::{Mount, Robot, ThrusterModel};

fn run(mode: Mode) -> RunContext {
    RunContext {
        mode,
        ..RunContext::default()
    }
}

fn weighted(by_name: &[(&str, f64)]) -> Settings {
    Settings {
        thrust_weights_by_name: by_name.iter().map(|&(n, w)| (n.to_string(), w)).collect(),
        ..Settings::default()
    }
}

/// Two thrusters at the origin, both pushing +x, `b` with W_F = 2: `min F_a^2 + 4 F_b^2`
/// with `F_a + F_b = 10` is `F_a = 10 * 4 / 5 = 8`, `F_b = 2` (each inversely as its
/// weight squared), in `fixed` (eq. (15)) and `pinv` (the weighted pseudo-inverse) alike;
/// with equal weights 5 and 5.
#[test]
fn a_heavier_thruster_takes_less_of_the_demand() {
    let model = ThrusterModel::limits(-40.0, 40.0).unwrap();
    let mount = |name| Mount::fixed(name, Vector3::zeros(), Vector3::x()).unwrap();
    let robot = Robot::new("pair", vec![], vec![mount("a"), mount("b")], vec![model; 2]).unwrap();
    let surge = Vector6::new(10.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for mode in Mode::ALL {
        for (settings, expected) in [
            (weighted(&[("b", 2.0)]), [8.0, 2.0]),
            (weighted(&[]), [5.0, 5.0]),
            (weighted(&[("a", 3.0), ("b", 3.0)]), [5.0, 5.0]),
        ] {
            let mut allocator = Allocator::new(robot.clone(), run(mode), settings).unwrap();
            let out = allocator.step(&surge).unwrap();
            for (f, e) in out.forces_n.iter().zip(expected) {
                assert!(
                    (f - e).abs() < 1e-6,
                    "{mode}: {:?}, expected {expected:?}",
                    out.forces_n
                );
            }
        }
    }
}

/// On bluerov2-heavy's layout with uneven weights, `fixed` gives eq. (15)'s optimum with
/// those weights (brute force over each thruster's lower/upper/free state), which differs
/// from the equal-weight one.
#[test]
fn uneven_weights_give_the_weighted_brute_force_optimum() {
    let robot = common::shipped_robot("bluerov2-heavy");
    let names: Vec<String> = robot
        .mounts()
        .iter()
        .map(|m| m.name().to_string())
        .collect();
    let weights: Vec<f64> = (0..names.len()).map(|i| 1.0 + 0.5 * i as f64).collect();
    let settings = Settings {
        thrust_weights_by_name: names.iter().cloned().zip(weights.iter().copied()).collect(),
        ..Settings::default()
    };
    assert_eq!(settings.thrust_weights(&robot).unwrap(), weights);
    let n = robot.thruster_count();
    let (lo, hi) = robot.thrust_limits_n();
    let mut allocator = Allocator::new(robot.clone(), run(Mode::Fixed), settings).unwrap();
    for w in [
        [20.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [10.0, -8.0, 15.0, 0.0, 0.0, -1.0],
    ] {
        let w = Vector6::from(w);
        let out = allocator.step(&w).unwrap();
        let keep = vec![true; n];
        let reference = reduced_optimum(&robot, &[], &w, &weights, &keep, &lo, &hi);
        let uniform = reduced_optimum(&robot, &[], &w, &vec![1.0; n], &keep, &lo, &hi);
        let gap = |x: &[f64]| {
            out.forces_n
                .iter()
                .zip(x)
                .map(|(f, r)| (f - r).abs())
                .fold(0.0, f64::max)
        };
        assert!(
            gap(&reference) < 1e-6,
            "{w:?}: {:?} vs {reference:?}",
            out.forces_n
        );
        assert!(gap(&uniform) > 0.1, "{w:?}: the weights changed nothing");
    }
}

#[test]
fn bad_thrust_weights_are_refused_naming_the_key() {
    let robot = common::shipped_robot("bluerov2-heavy");
    let key_of = |e: ConfigError| match e {
        ConfigError::ThrustWeight { key, reason } => (key, reason),
        other => panic!("{other:?}"),
    };
    let fails = |settings: Settings, mode| {
        key_of(Allocator::new(robot.clone(), run(mode), settings).unwrap_err())
    };
    let (key, reason) = fails(weighted(&[("stern", 2.0)]), Mode::Fixed);
    assert_eq!(key, "thrust_weights_by_name.stern");
    assert!(reason.contains("front-starboard"), "{reason}");
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, 1e-9] {
        let (key, _) = fails(weighted(&[("aft-port", bad)]), Mode::Fixed);
        assert_eq!(key, "thrust_weights_by_name.aft-port", "{bad}");
    }
    // Every mode takes them, the predictor's too.
    for mode in Mode::ALL {
        assert!(Allocator::new(robot.clone(), run(mode), weighted(&[("aft-port", 2.0)])).is_ok());
    }
}

/// Eq. (15)'s optimal objective at the angles `alpha` with the weights of `settings`
/// (`W_F` per thruster), by the corrector alone: the problem the joints should minimise.
fn weighted_objective(robot: &Robot, settings: &Settings, w: &Vector6<f64>, alpha: &[f64]) -> f64 {
    let weights = settings.thrust_weights(robot).expect("valid weights");
    let n = robot.thruster_count();
    let mut corrector = Corrector::new(n, &weights, &settings.wrench_weights);
    let (lo, hi) = robot.thrust_limits_n();
    let mut forces = vec![0.0; n];
    let a = robot.configuration_matrix(alpha);
    let outcome = corrector.solve(a.as_slice(), &(*w).into(), &lo, &hi, &mut forces, 100);
    assert!(outcome.converged);
    corrector.objective(&forces)
}

/// The smallest weighted objective a compass search over the joints finds from `start`
/// (steps of 2 deg along each joint, clamped to its limits, halved when none improves,
/// down to 1e-5 deg).
fn compass_minimum(robot: &Robot, settings: &Settings, w: &Vector6<f64>, start: &[f64]) -> f64 {
    let mut alpha = start.to_vec();
    let mut best = weighted_objective(robot, settings, w, &alpha);
    let mut step = 2f64.to_radians();
    while step > 1e-5f64.to_radians() {
        let mut improved = false;
        for j in 0..alpha.len() {
            for sign in [-1.0, 1.0] {
                let joint = &robot.joints()[j];
                let mut trial = alpha.clone();
                trial[j] = (alpha[j] + sign * step).clamp(joint.min_rad, joint.max_rad);
                let value = weighted_objective(robot, settings, w, &trial);
                if value < best {
                    (best, alpha, improved) = (value, trial, true);
                }
            }
        }
        if !improved {
            step /= 2.0;
        }
    }
    best
}

/// Karst (without its dead zone) with uneven weights: after a held demand, `converged` and
/// `dynamic` settle where no compass step over the joints lowers the weighted objective
/// (to 1e-6), and the weights move them (from where equal weights settle).
#[test]
fn the_predictor_settles_at_a_minimum_of_the_weighted_problem() {
    let robot = common::without_dead_zone(&common::karst());
    let uneven = weighted(&[("1", 3.0), ("4", 0.5), ("6", 2.0)]);
    let w = Vector6::new(15.0, 4.0, -3.0, 0.4, 0.6, -0.8);
    let start = [60f64.to_radians(); 2];
    let mut checked = 0;
    for mode in [Mode::Converged, Mode::Dynamic] {
        let settle =
            |settings: &Settings| common::hold(&robot, run(mode), settings, &start, &w, 300);
        let out = settle(&uneven);
        let at = weighted_objective(&robot, &uneven, &w, &out.alpha_rad);
        let found = compass_minimum(&robot, &uneven, &w, &out.alpha_rad);
        assert!(
            at <= found * (1.0 + 1e-6),
            "{mode}: {at} at {:?}, compass {found}",
            out.alpha_rad
        );
        let equal = settle(&Settings::default());
        let moved = out
            .alpha_rad
            .iter()
            .zip(&equal.alpha_rad)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            moved > 0.5f64.to_radians(),
            "{mode}: the weights moved the joints {moved} rad"
        );
        checked += 1;
    }
    assert_eq!(checked, 2);
}
