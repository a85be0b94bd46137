//! Fewer degrees of freedom (`Settings::controlled_dofs`): the rows not controlled are no
//! part of the problem, in every mode and in the angle step.
//!
//! The vehicle is the shipped supply vessel (two azimuths and a bow tunnel thruster, all
//! below the body origin, so that they make roll and pitch moments) allocating surge,
//! sway and yaw. Three independent checks:
//! - the same vessel with its thrusters moved up to the origin's plane has those rows of
//!   A zero by geometry: with all six rows controlled it must allocate bit for bit as the
//!   original does with three (every mode but `dynamic`, whose supervisor prices a row it
//!   is asked to control even where no thruster acts on it);
//! - at fixed angles the thrusts equal eq. (15) with the other rows weighted zero (the
//!   test's reference, through the corrector with zero weights instead of zeroed rows);
//! - whatever the demand asks of the rows not controlled changes nothing, in every mode.

mod common;

use std::path::Path;

use common::{hold, random_attainable_demand, shipped_robot, FixedAngleProblem, Rng};
use nalgebra::Vector6;
use rauv_allocator::predictor::{Linearisation, Predictor};
use rauv_allocator::{Allocator, ControlledDofs, Dof, Mode, RunContext, Settings};
use rauv_geometry::Robot;

/// Samples a demand is held: long enough for the joints to cross their range (180 deg at
/// 3 deg per sample) and settle.
const HOLD_SAMPLES: usize = 120;
/// Demands per check.
const DEMANDS: usize = 40;

fn three_dof() -> Settings {
    Settings {
        controlled_dofs: ControlledDofs::new(&[Dof::Surge, Dof::Sway, Dof::Yaw])
            .expect("three distinct degrees of freedom"),
        ..Settings::default()
    }
}

fn run(mode: Mode) -> RunContext {
    RunContext {
        mode,
        ..RunContext::default()
    }
}

/// The supply vessel with every thruster's z (position and hinge point) set to 0: the
/// same surge, sway and yaw rows of A, and zero heave, roll and pitch rows.
fn vessel_in_plane() -> Robot {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/robots");
    let text = std::fs::read_to_string(Path::new(dir).join("supply-vessel.toml"))
        .expect("the shipped vessel is readable");
    let flat = text.replace("0.06]", "0.0]").replace("0.04]", "0.0]");
    assert_ne!(flat, text, "the vessel's thrusters sit below the origin");
    Robot::from_toml_str(&flat, Path::new(dir)).expect("the flattened vessel loads")
}

/// The demand with its heave, roll and pitch replaced.
fn with_other_rows(w: &Vector6<f64>, other: [f64; 3]) -> Vector6<f64> {
    Vector6::new(w[0], w[1], other[0], other[1], other[2], w[5])
}

#[test]
fn rows_not_controlled_are_as_if_no_thruster_acted_on_them() {
    let vessel = shipped_robot("supply-vessel");
    let flat = vessel_in_plane();
    let mut rng = Rng(0x646f_6673);
    let mut compared = 0;
    for mode in [Mode::Local, Mode::Converged, Mode::Fixed, Mode::Pinv] {
        for _ in 0..DEMANDS {
            let demand = random_attainable_demand(&vessel, &mut rng);
            let start: Vec<f64> = vec![rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)];
            let reduced = hold(
                &vessel,
                run(mode),
                &three_dof(),
                &start,
                &demand.w,
                HOLD_SAMPLES,
            );
            let planar = with_other_rows(&demand.w, [0.0; 3]);
            let full = hold(
                &flat,
                run(mode),
                &Settings::default(),
                &start,
                &planar,
                HOLD_SAMPLES,
            );
            assert_eq!(reduced.alpha_rad, full.alpha_rad, "{mode}: angles");
            assert_eq!(reduced.forces_n, full.forces_n, "{mode}: thrusts");
            assert_eq!(reduced.residual, full.residual, "{mode}: residual");
            compared += 1;
        }
    }
    assert_eq!(compared, 4 * DEMANDS);
}

#[test]
fn fixed_angle_thrusts_are_the_reduced_optimum() {
    let vessel = shipped_robot("supply-vessel");
    let settings = three_dof();
    let mut rng = Rng(0x7265_6475);
    let (mut checked, mut at_a_limit) = (0, 0);
    for _ in 0..DEMANDS {
        // Some demands beyond reach, so that thrust limits are active too.
        let demand = random_attainable_demand(&vessel, &mut rng);
        let w = demand.w * rng.uniform(0.5, 6.0);
        let alpha = vec![rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5)];
        let mut allocator = Allocator::new(vessel.clone(), run(Mode::Fixed), settings.clone())
            .expect("valid settings");
        allocator.reset(&alpha).expect("angles in the box");
        let out = allocator.step(&w).expect("a finite demand").clone();
        let optimum = FixedAngleProblem::new(&vessel, &settings, &w).optimum(&alpha);
        // The T200's dead zone rounds small thrusts: compare where none is inside it.
        let in_dead_zone = optimum.forces_n.iter().enumerate().any(|(i, &f)| {
            let [reverse, forward] = vessel.thruster_model(i).smallest_thrust_n();
            f != 0.0 && f > reverse && f < forward
        });
        if in_dead_zone {
            continue;
        }
        for (f, g) in out.forces_n.iter().zip(&optimum.forces_n) {
            assert!(
                (f - g).abs() <= 1e-9 * (1.0 + g.abs()),
                "{f} vs {g} at {alpha:?}"
            );
        }
        for k in [2, 3, 4] {
            assert_eq!(out.residual[k], 0.0, "row {k} is not allocated");
        }
        at_a_limit += usize::from(out.saturated.iter().any(|&s| s));
        checked += 1;
    }
    assert!(checked >= DEMANDS / 2, "{checked} demands compared");
    assert!(
        at_a_limit >= 5,
        "{at_a_limit} demands with a thrust at a limit"
    );
}

#[test]
fn what_the_demand_asks_of_other_rows_changes_nothing() {
    let vessel = shipped_robot("supply-vessel");
    let mut rng = Rng(0x6f74_6865);
    let mut compared = 0;
    for mode in Mode::ALL {
        for _ in 0..DEMANDS / 2 {
            let demand = random_attainable_demand(&vessel, &mut rng);
            let start: Vec<f64> = vec![rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5)];
            let other = [
                rng.uniform(-50.0, 50.0),
                rng.uniform(-5.0, 5.0),
                rng.uniform(-5.0, 5.0),
            ];
            let asked = with_other_rows(&demand.w, other);
            let zeroed = with_other_rows(&demand.w, [0.0; 3]);
            let a = hold(
                &vessel,
                run(mode),
                &three_dof(),
                &start,
                &asked,
                HOLD_SAMPLES,
            );
            let b = hold(
                &vessel,
                run(mode),
                &three_dof(),
                &start,
                &zeroed,
                HOLD_SAMPLES,
            );
            assert_eq!(a.alpha_rad, b.alpha_rad, "{mode}: angles");
            assert_eq!(a.forces_n, b.forces_n, "{mode}: thrusts");
            assert_eq!(
                a.wrench_desired, zeroed,
                "{mode}: the rows not allocated read 0"
            );
            compared += 1;
        }
    }
    assert_eq!(compared, Mode::ALL.len() * DEMANDS / 2);
}

#[test]
fn the_set_is_parsed_from_names() {
    let parse = |text: &str| toml::from_str::<Settings>(text).map(|s| s.controlled_dofs);
    let set = parse(r#"controlled_dofs = ["surge", "yaw", "sway"]"#).expect("three names");
    assert_eq!(set.rows(), [true, true, false, false, false, true]);
    assert_eq!(set.count(), 3);
    assert_eq!(parse("").expect("the default"), ControlledDofs::ALL);
    for (text, says) in [
        ("controlled_dofs = []", "empty"),
        (
            r#"controlled_dofs = ["yaw", "yaw"]"#,
            "`yaw` is listed twice",
        ),
        (r#"controlled_dofs = ["drift"]"#, "drift"),
    ] {
        let error = parse(text).expect_err(text).to_string();
        assert!(error.contains(says), "{text}: {error}");
    }
}

/// The first step after `Allocator::new` (no `reset`) leaves the rows out too: it carries
/// no multiplier on them (it did, from columns made before the masking, and the next step
/// of a kilonewton vessel then overflowed).
#[test]
fn the_first_step_after_new_carries_nothing_on_rows_left_out() {
    let vessel = shipped_robot("supply-vessel");
    let mut rng = Rng(0x6e65_7721);
    let mut checked = 0;
    for mode in [Mode::Dynamic, Mode::Local, Mode::Converged] {
        for _ in 0..DEMANDS / 4 {
            let w = random_attainable_demand(&vessel, &mut rng).w * 3.0;
            let mut allocator =
                Allocator::new(vessel.clone(), run(mode), three_dof()).expect("valid settings");
            allocator.step(&w).expect("a finite demand");
            let lambda = allocator.multipliers();
            assert_eq!(
                [lambda[2], lambda[3], lambda[4]],
                [0.0; 3],
                "{mode}: {lambda:?}"
            );
            checked += 1;
        }
    }
    assert_eq!(checked, 3 * (DEMANDS / 4));
}

/// The MSS supply vessel's layout and limits (799 kN azimuths, a 200 kN tunnel thruster,
/// 4 m below the origin), as a robot file.
const MSS_VESSEL: &str = r#"
name = "mss-supply"
[thruster_model]
thrust_range_n = [-799e3, 799e3]
[[joints]]
name = "port"
min_deg = -90.0
max_deg = 90.0
rate_max_deg_s = 12.0
reference_deg = 0.0
[[joints]]
name = "starboard"
min_deg = -90.0
max_deg = 90.0
rate_max_deg_s = 12.0
reference_deg = 0.0
[[thrusters]]
name = "port"
joint = "port"
hinge_point_m = [-38.1, -8.0, 4.0]
hinge_axis = [0.0, 0.0, 1.0]
position_m = [-38.1, -8.0, 4.0]
direction = [1.0, 0.0, 0.0]
[[thrusters]]
name = "starboard"
joint = "starboard"
hinge_point_m = [-38.1, 8.0, 4.0]
hinge_axis = [0.0, 0.0, 1.0]
position_m = [-38.1, 8.0, 4.0]
direction = [1.0, 0.0, 0.0]
[[thrusters]]
name = "tunnel"
position_m = [30.0, 0.0, 4.0]
direction = [0.0, 1.0, 0.0]
thrust_range_n = [-200e3, 200e3]
"#;

/// The angle step of a vessel of kilonewtons is finite where its Schur complement's
/// entries reach 1e13 N^2/rad^2 and it is nearly singular (the second sample of a demand
/// beyond reach, as the allocator linearised it): convexified to an absolute 1e-3 the
/// matrix had a condition number of 1e16 and its factorisation gave NaN.
#[test]
fn the_angle_step_of_a_vessel_of_kilonewtons_is_finite() {
    let vessel = Robot::from_toml_str(MSS_VESSEL, Path::new(".")).expect("the vessel loads");
    let settings = three_dof();
    let allocator =
        Allocator::new(vessel.clone(), run(Mode::Local), settings.clone()).expect("valid settings");
    // The allocator's state after the first sample (its bits: the matrix is so nearly
    // singular that rounding the inputs moves it off the failing case).
    let alpha = [-4.062_453_708_008_53e-9, 3.555_075_050_791_374_6e-9];
    let forces = [-799e3, 604_606.233_684_835_4, 15_983.257_986_996_468];
    let lambda = Vector6::new(
        -31_555.140_077_971_442,
        59_720.614_784_811_31,
        0.0,
        0.0,
        0.0,
        -67_231.982_953_202_52,
    );
    let w = Vector6::new(
        -244_033.474_596_536_5,
        202_132.164_032_442_73,
        0.0,
        0.0,
        0.0,
        -10_755_557.298_785_474,
    );
    // The columns as the allocator sees them: heave, roll and pitch left out.
    let mut columns: Vec<_> = (0..3).map(|i| vessel.column(i, &alpha)).collect();
    for c in &mut columns {
        for k in [2, 3, 4] {
            (c.column[k], c.first[k], c.second[k]) = (0.0, 0.0, 0.0);
        }
    }
    let (lo, hi) = vessel.thrust_limits_n();
    let reach = 1.2f64.to_radians();
    let at = Linearisation {
        alpha_rad: &alpha,
        forces_n: &forces,
        multipliers: &lambda,
        wrench: &w,
        dalpha_lo: &[-reach; 2],
        dalpha_hi: &[reach; 2],
        thrust_lo_n: &lo,
        thrust_hi_n: &hi,
        slack_weight: settings.slack_weight,
        min_eigenvalue: settings.hessian_min_eigenvalue,
        multiplier_limit: allocator.multiplier_limit(),
    };
    let mut predictor = Predictor::new(&vessel);
    predictor.build_with_columns(&columns, &at);
    let largest = predictor
        .schur_complement()
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(largest > 1e12, "the regime of the bug: {largest}");
    predictor.solve(settings.predictor_max_iterations);
    assert!(
        predictor.step().iter().all(|d| d.is_finite()),
        "{:?}",
        predictor.step()
    );
    assert!(predictor.multipliers().iter().all(|l| l.is_finite()));
}

/// The same vessel holds demands up to beyond its reach in every mode without
/// overflowing.
#[test]
fn a_vessel_of_kilonewtons_never_overflows() {
    let vessel = Robot::from_toml_str(MSS_VESSEL, Path::new(".")).expect("the vessel loads");
    let mut rng = Rng(0x6d73_7321);
    let mut held = 0;
    for mode in Mode::ALL {
        for _ in 0..DEMANDS / 4 {
            let made = random_attainable_demand(&vessel, &mut rng).w;
            let w = made * rng.uniform(1.0, 6.0);
            let start = [rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5)];
            let out = hold(&vessel, run(mode), &three_dof(), &start, &w, HOLD_SAMPLES);
            assert!(out.forces_n.iter().all(|f| f.is_finite()), "{mode}");
            held += 1;
        }
    }
    assert_eq!(held, Mode::ALL.len() * (DEMANDS / 4));
}

/// `pinv` leaves idle a thruster whose exact thrust is zero: pure yaw at 0/0 is the two
/// azimuths' +-10 N (their 0.10 m offsets) with the tunnel thruster idle, since any tunnel
/// thrust would make sway nothing else cancels. The damping's trace on it (1e-11 N) was
/// rounded up to the T200's smallest thrust, 0.39 N of sway that was not asked for.
#[test]
fn pinv_leaves_an_idle_thruster_idle() {
    let vessel = shipped_robot("supply-vessel");
    let mut allocator =
        Allocator::new(vessel, run(Mode::Pinv), three_dof()).expect("valid settings");
    allocator.reset(&[0.0, 0.0]).expect("angles in the box");
    let yaw_n_m = 2.0;
    let out = allocator
        .step(&Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, yaw_n_m))
        .expect("a finite demand");
    let azimuth_y_m = 0.10;
    let each = yaw_n_m / (2.0 * azimuth_y_m);
    assert!((out.forces_n[0] - each).abs() < 1e-6, "{:?}", out.forces_n);
    assert!((out.forces_n[1] + each).abs() < 1e-6, "{:?}", out.forces_n);
    assert_eq!(out.forces_n[2], 0.0, "{:?}", out.forces_n);
}
