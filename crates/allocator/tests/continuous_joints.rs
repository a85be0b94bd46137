//! Joints without limits (`continuous = true`, slip-ring azimuths): the angle counts turns,
//! the supervisor's map spans one turn, and the joints go the short way through +-180 deg.

mod common;

use std::path::Path;

use nalgebra::Vector6;
use rauv_allocator::{Allocator, ControlledDofs, Dof, Mode, RunContext, Settings};
use rauv_geometry::Robot;

/// The shipped supply vessel with its azimuths turning freely.
fn free_azimuth_vessel() -> Robot {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/robots");
    let text = std::fs::read_to_string(Path::new(dir).join("supply-vessel.toml"))
        .expect("the shipped vessel is readable");
    let limits = "min_deg = -90.0\nmax_deg = 90.0";
    assert_eq!(text.matches(limits).count(), 2, "both azimuths are limited");
    let free = text.replace(limits, "continuous = true");
    Robot::from_toml_str(&free, Path::new(dir)).expect("the free-azimuth vessel loads")
}

fn three_dof() -> Settings {
    Settings {
        controlled_dofs: ControlledDofs::new(&[Dof::Surge, Dof::Sway, Dof::Yaw])
            .expect("three distinct degrees of freedom"),
        ..Settings::default()
    }
}

/// Thrust (N) each azimuth gives the demand below, well inside its limits.
const AZIMUTH_THRUST_N: f64 = 10.0;
/// The direction both azimuths push in for the demand, and where they start (deg): 10 deg
/// apart through 180 deg, 350 deg the other way.
const DEMAND_HEADING_DEG: f64 = 175.0;
const START_DEG: f64 = -175.0;

/// Started at -175 deg, with a demand both azimuths make best pushing towards 175 deg,
/// they turn through -180 deg (a limit there would stop them) to near -185 deg (which is
/// 175 deg), under 60 deg of travel against 350 the other way (the supervisor's target is
/// a map point, 18 deg apart on this map, and the predictor refines from there), and the
/// demand is met. The configuration with both azimuths turned half a turn is the same
/// with reversed thrust and priced alike: the supervisor takes the twin the joints reach
/// sooner (without that it travelled 169 deg here).
#[test]
fn azimuths_go_the_short_way_through_180_degrees() {
    // Without the T200's dead zone, whose rounding of the idle tunnel thruster would leave
    // a residual of centinewtons.
    let robot = common::without_dead_zone(&free_azimuth_vessel());
    assert!(robot.joints().iter().all(|j| j.is_continuous()));
    let heading = DEMAND_HEADING_DEG.to_radians();
    let (c, s) = (heading.cos(), heading.sin());
    // Both azimuths at `heading` with AZIMUTH_THRUST_N each (positions from the robot
    // file: 0.45 m aft, 0.10 m to each side, so their yaw moments are -0.45 s F each plus
    // -+0.10 c F, which cancel).
    let f = AZIMUTH_THRUST_N;
    let w = Vector6::new(2.0 * f * c, 2.0 * f * s, 0.0, 0.0, 0.0, -0.9 * s * f);
    let run = RunContext {
        mode: Mode::Dynamic,
        ..RunContext::default()
    };
    let mut allocator = Allocator::new(robot, run, three_dof()).expect("valid settings");
    let start = [START_DEG.to_radians(); 2];
    allocator.reset(&start).expect("any finite angle");
    let mut travel = [0.0f64; 2];
    let mut last = start;
    let mut out = None;
    for _ in 0..300 {
        let o = allocator.step(&w).expect("a finite demand");
        for ((t, l), a) in travel.iter_mut().zip(&mut last).zip(&o.alpha_rad) {
            *t += (a - *l).abs();
            *l = *a;
        }
        out = Some(o.clone());
    }
    let out = out.expect("300 samples");
    let heading_below = DEMAND_HEADING_DEG - 360.0;
    for (j, &a) in out.alpha_rad.iter().enumerate() {
        let degrees = a.to_degrees();
        assert!(
            (degrees - heading_below).abs() < 3.0,
            "azimuth {j} ended at {degrees} deg"
        );
        assert!(
            travel[j].to_degrees() < 60.0,
            "azimuth {j} travelled {} deg",
            travel[j].to_degrees()
        );
    }
    assert!(out.residual_norm() < 1e-4, "{:?}", out.residual);
}

/// A robot file's joint is limited or `continuous`, never both or neither.
#[test]
fn a_joint_is_limited_or_continuous() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/robots");
    let text = std::fs::read_to_string(Path::new(dir).join("supply-vessel.toml"))
        .expect("the shipped vessel is readable");
    for (from, to, says) in [
        (
            "min_deg = -90.0",
            "continuous = true\nmin_deg = -90.0",
            "remove min_deg",
        ),
        ("min_deg = -90.0\n", "", "give both min_deg and max_deg"),
    ] {
        let spoiled = text.replacen(from, to, 1);
        let error = Robot::from_toml_str(&spoiled, Path::new(dir))
            .expect_err(says)
            .to_string();
        assert!(
            error.contains(says) && error.contains("azimuth_P"),
            "{error}"
        );
    }
}
