//! Robots built in code: the checked constructors (`Joint::new`, `Mount::fixed`,
//! `Mount::on_joint`: NaN positions, zero or NaN directions and hinge axes), the embedded
//! T200 model, and `Robot::new` refusing a joint that bypasses its constructor (a reference
//! angle outside the joint limits), with errors naming the thruster or joint.

use nalgebra::Vector3;
use rauv_geometry::{DeadZone, GeometryError, Joint, Mount, Robot, ThrusterModel};

fn t200() -> ThrusterModel {
    ThrusterModel::t200_16v(DeadZone::RoundToZero)
}

fn bad_vector(thruster: &str, key: &str) -> GeometryError {
    GeometryError::BadVector {
        thruster: thruster.into(),
        key: key.into(),
    }
}

fn joint() -> Joint {
    Joint::new("tilt", [-1.0, 1.0], 1.0, 0.0).unwrap()
}

fn tilted() -> Mount {
    let (z, x) = (Vector3::z(), Vector3::x());
    Mount::on_joint("tilted", 0, Vector3::zeros(), z, x, x).unwrap()
}

/// A robot of one joint and `mount` beside a good tilted thruster.
fn with(mount: Mount) -> Result<Robot, GeometryError> {
    Robot::new("r", vec![joint()], vec![tilted(), mount], vec![t200(); 2])
}

/// The embedded table is the project's CSV file, unchanged.
#[test]
fn the_embedded_t200_is_the_scenario_table() {
    let file = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/robots/bluerov2-heavy.toml"
    );
    let from_file = Robot::from_file(file).unwrap();
    assert_eq!(from_file.thruster_model(0), &t200());
    assert_eq!(t200().max_thrust_n(), 5.25 * 9.80665);
}

/// The constructors normalise directions and axes and give the same robot as a file.
#[test]
fn constructors_normalise_and_match_the_file() {
    let m = Mount::fixed(
        "f",
        Vector3::new(1.0, 2.0, 3.0),
        Vector3::new(0.0, 0.0, -2.0),
    )
    .unwrap();
    assert_eq!(m.direction().into_inner(), -Vector3::z());
    assert_eq!(m.joint(), None);
    let robot = with(m).unwrap();
    let a = robot.configuration_matrix(&[0.5]);
    // The fixed thruster pushes up at (1, 2, 3): torque r x u = (-2, 1, 0).
    let expected = [0.0, 0.0, -1.0, -2.0, 1.0, 0.0];
    for (k, e) in expected.iter().enumerate() {
        assert!((a[(k, 1)] - e).abs() < 1e-15, "row {k}");
    }
    // The tilted one turned 0.5 rad about z from +x.
    assert!((a[(0, 0)] - 0.5f64.cos()).abs() < 1e-15 && (a[(1, 0)] - 0.5f64.sin()).abs() < 1e-15);
}

#[test]
fn constructors_refuse_bad_vectors_naming_the_key() {
    let (o, x) = (Vector3::zeros(), Vector3::x());
    let nan = Vector3::new(f64::NAN, 0.0, 0.0);
    assert_eq!(
        Mount::fixed("f", nan, x),
        Err(bad_vector("f", "position_m"))
    );
    assert_eq!(Mount::fixed("f", o, o), Err(bad_vector("f", "direction")));
    assert_eq!(Mount::fixed("f", o, nan), Err(bad_vector("f", "direction")));
    let on = |point, axis| Mount::on_joint("j", 0, point, axis, o, x);
    assert_eq!(on(nan, x), Err(bad_vector("j", "hinge_point_m")));
    assert_eq!(on(o, o), Err(bad_vector("j", "hinge_axis")));
    assert_eq!(on(o, nan), Err(bad_vector("j", "hinge_axis")));
}

#[test]
fn joint_new_refuses_bad_limits_and_a_reference_outside_them() {
    assert!(matches!(
        Joint::new("j", [1.0, -1.0], 1.0, 0.0),
        Err(GeometryError::InvalidJoint { joint, .. }) if joint == "j"
    ));
    assert!(matches!(
        Joint::new("j", [-1.0, 1.0], 0.0, 0.0),
        Err(GeometryError::InvalidJoint { .. })
    ));
    let e = Joint::new("j", [0.0, 1.0], 1.0, 2.0).unwrap_err();
    assert!(
        matches!(&e, GeometryError::ReferenceOutOfRange { joint, .. } if joint == "j"),
        "{e:?}"
    );
    assert!(e.to_string().contains("joint `j`: reference angle"), "{e}");
}

/// Regression: `Robot::new` accepted a joint built without its constructor (public fields),
/// and the first allocation step then failed with "the allocation overflowed", which named
/// the wrong cause. (A mount's fields are private: only its constructors build one.)
#[test]
fn regression_robot_new_refuses_what_the_constructors_refuse() {
    let outside = Joint {
        reference_rad: 2.0,
        ..joint()
    };
    let e = Robot::new("r", vec![outside], vec![tilted()], vec![t200()]).unwrap_err();
    assert!(
        matches!(&e, GeometryError::ReferenceOutOfRange { joint, .. } if joint == "tilt"),
        "{e:?}"
    );
}

/// A bad joint value is named in its error, as the robot file's key; a joint without
/// limits takes angles within +-1e6 rad and refuses absurd ones (at 1e300 rad a sample's
/// move rounds away and the joint would never move).
#[test]
fn joint_errors_name_the_value() {
    let rate = 0.5;
    let cases = [
        (Joint::new("a", [1.0, 0.0], rate, 0.5), "min_deg = 57.29"),
        (Joint::new("a", [f64::NAN, 1.0], rate, 0.5), "min_deg = NaN"),
        (
            Joint::new("a", [0.0, 1.0], -rate, 0.5),
            "rate_max_deg_s = -28.6",
        ),
        (
            Joint::continuous("a", rate, f64::NAN),
            "reference_deg = NaN",
        ),
        (Joint::continuous("a", rate, 1e300), "reference_deg = "),
    ];
    for (result, says) in cases {
        let error = result.expect_err(says).to_string();
        assert!(
            error.contains(says) && error.contains("`a`"),
            "{says}: {error}"
        );
    }
    let free = Joint::continuous("free", rate, 0.0).expect("a valid joint");
    assert!(free.is_continuous());
    let turn = std::f64::consts::TAU;
    assert_eq!(free.span_rad(), [-turn / 2.0, turn / 2.0]);
    let mount = Mount::on_joint(
        "t",
        0,
        Vector3::zeros(),
        Vector3::z(),
        Vector3::zeros(),
        Vector3::x(),
    )
    .expect("a valid mount");
    let robot = Robot::new(
        "r",
        vec![free],
        vec![mount],
        vec![ThrusterModel::t200_16v(DeadZone::RoundToZero)],
    )
    .expect("a valid robot");
    robot.check_angles(&[5.0 * turn]).expect("five turns");
    let error = robot
        .check_angles(&[1e300])
        .expect_err("absurd")
        .to_string();
    assert!(error.contains("free"), "{error}");
}
