//! Thrusters each with their own model: the allocation keeps every thruster in its own
//! thrust box (checked against a brute-force optimum of eq. (15) over each thruster's
//! lower/upper/free state), rounds in each thruster's own dead zone (a hand check), and the
//! `electrical` objective is refused for a thruster without a power table.

mod common;

use common::{reduced_optimum, uniform};
use nalgebra::{Vector3, Vector6};
use rauv_allocator::{
    Allocator, ConfigError, DeadZoneSearch, Mode, Objective, RunContext, Settings,
};
use rauv_geometry::{DeadZone, Mount, Robot, ThrusterModel};

/// Largest distance between a thrust and the brute-force optimum's, per newton of the
/// largest thrust limit: where a demand is unattainable, eq. (15)'s wrench weight (1e5)
/// leaves the brute force's least squares about 1e-6 N of rounding, as in `faults.rs`.
const THRUST_TOLERANCE_PER_N: f64 = 1e-5;

fn fixed() -> RunContext {
    RunContext {
        mode: Mode::Fixed,
        ..RunContext::default()
    }
}

/// bluerov2-heavy's layout with thruster `i` limited to `[-(4 + 3 i), 3 + 2 i]` N: every
/// thruster its own asymmetric box.
fn uneven_rov() -> Robot {
    let shipped = common::shipped_robot("bluerov2-heavy");
    let models = (0..shipped.thruster_count())
        .map(|i| ThrusterModel::limits(-4.0 - 3.0 * i as f64, 3.0 + 2.0 * i as f64).unwrap())
        .collect();
    Robot::new("uneven", vec![], shipped.mounts().to_vec(), models).unwrap()
}

/// Demands that push some thrusters to their own limits and leave others free.
const DEMANDS: [[f64; 6]; 4] = [
    [30.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [-20.0, 10.0, 40.0, 0.0, 0.0, 0.0],
    [5.0, -5.0, -60.0, 1.0, -2.0, 0.5],
    [0.0, 0.0, 0.0, 0.0, 0.0, 4.0],
];

#[test]
fn each_thruster_keeps_its_own_box_at_the_brute_force_optimum() {
    let robot = uneven_rov();
    let n = robot.thruster_count();
    let (lo, hi) = robot.thrust_limits_n();
    let scale = lo.iter().chain(&hi).fold(0.0, |m: f64, f| m.max(f.abs()));
    let mut at_own_limit = 0;
    for search in [DeadZoneSearch::Candidates, DeadZoneSearch::Exact] {
        let settings = Settings {
            dead_zone_search: search,
            ..Settings::default()
        };
        let mut allocator = Allocator::new(robot.clone(), fixed(), settings).unwrap();
        for w in DEMANDS {
            let w = Vector6::from(w);
            let out = allocator.step(&w).unwrap();
            let reference =
                reduced_optimum(&robot, &[], &w, &uniform(&robot), &vec![true; n], &lo, &hi);
            for i in 0..n {
                let f = out.forces_n[i];
                assert!(lo[i] <= f && f <= hi[i], "{w:?}: thruster {i} at {f} N");
                assert!(
                    (f - reference[i]).abs() < THRUST_TOLERANCE_PER_N * scale,
                    "{search}, {w:?}, thruster {i}: {f} N, the brute force gives {} N",
                    reference[i]
                );
                // A bound that only this thruster has (the boxes all differ).
                if i > 0 && (f == lo[i] || f == hi[i]) {
                    at_own_limit += 1;
                    assert!(out.saturated[i], "thruster {i} at its limit is saturated");
                }
            }
        }
    }
    assert!(
        at_own_limit >= 4,
        "only {at_own_limit} thrusts at their own limits"
    );
}

/// Two thrusters at the origin, both pushing +x: `a` cannot make less than 5 N either way,
/// `b` has no dead zone. A 4 N surge costs least as `b` alone (16 N^2, against 2 + 2 N,
/// which `a` cannot make, and 5 - 1 N at 26 N^2), whatever `a`'s rounding and the search.
#[test]
fn each_thruster_rounds_in_its_own_dead_zone() {
    for rounding in [DeadZone::RoundToZero, DeadZone::RoundToMin] {
        let a = ThrusterModel::limits_with_dead_zone(-40.0, 40.0, [-5.0, 5.0], rounding).unwrap();
        let b = ThrusterModel::limits(-40.0, 40.0).unwrap();
        let mount = |name| Mount::fixed(name, Vector3::zeros(), Vector3::x()).unwrap();
        let robot = Robot::new("pair", vec![], vec![mount("a"), mount("b")], vec![a, b]).unwrap();
        for search in [DeadZoneSearch::Candidates, DeadZoneSearch::Exact] {
            let settings = Settings {
                dead_zone_search: search,
                ..Settings::default()
            };
            let mut allocator = Allocator::new(robot.clone(), fixed(), settings).unwrap();
            let out = allocator
                .step(&Vector6::new(4.0, 0.0, 0.0, 0.0, 0.0, 0.0))
                .unwrap();
            let [fa, fb] = [out.forces_n[0], out.forces_n[1]];
            assert_eq!(fa, 0.0, "{rounding:?}, {search}: a at {fa} N");
            assert!(
                (fb - 4.0).abs() < 1e-6,
                "{rounding:?}, {search}: b at {fb} N"
            );
            // Above `a`'s dead zone both run, equally.
            let out = allocator
                .step(&Vector6::new(12.0, 0.0, 0.0, 0.0, 0.0, 0.0))
                .unwrap();
            for f in &out.forces_n {
                assert!(
                    (f - 6.0).abs() < 1e-6,
                    "{rounding:?}, {search}: {f} N of 12 N"
                );
            }
        }
    }
}

/// `electrical` weighs each thruster's table power: a robot with a thruster of limits only is
/// refused at construction, naming it; `effort` runs, with a PWM for the tabled thrusters
/// only.
#[test]
fn electrical_is_refused_for_a_thruster_without_a_table() {
    let shipped = common::shipped_robot("bluerov2-heavy");
    let mut models = shipped.thruster_models().to_vec();
    models[3] = ThrusterModel::limits(-30.0, 30.0).unwrap();
    let robot = Robot::new("mixed", vec![], shipped.mounts().to_vec(), models).unwrap();
    let electrical = Settings {
        objective: Objective::Electrical,
        ..Settings::default()
    };
    let e = Allocator::new(robot.clone(), fixed(), electrical).unwrap_err();
    let name = shipped.mounts()[3].name();
    assert_eq!(
        e,
        ConfigError::NoPowerTable {
            thruster: name.into()
        }
    );
    assert!(e.to_string().contains(&format!("thruster `{name}`")), "{e}");
    let mut allocator = Allocator::new(robot, fixed(), Settings::default()).unwrap();
    let out = allocator
        .step(&Vector6::new(10.0, 0.0, 5.0, 0.0, 0.0, 0.0))
        .unwrap();
    for (i, pwm) in out.pwm_us.iter().enumerate() {
        assert_eq!(pwm.is_some(), i != 3, "thruster {i}: {pwm:?}");
    }
}
