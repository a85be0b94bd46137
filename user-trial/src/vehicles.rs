//! The three vehicles, built from the allocator's public API only.

use std::path::Path;

use rauv_allocator::nalgebra::Vector3;
use rauv_allocator::rauv_geometry::{GeometryError, Joint, Mount, Robot, ThrusterModel};
use rauv_allocator::{ControlledDofs, Dof, Settings};

/// A thruster of `max_thrust_n` each way without a dead zone: limits only, no PWM table.
/// The dead zone of a real thruster makes the allocation mixed-integer (a thrust is 0 or
/// beyond its smallest producible one), which no box QP reference checks.
pub fn symmetric_thruster(max_thrust_n: f64) -> ThrusterModel {
    ThrusterModel::limits(-max_thrust_n, max_thrust_n)
        .expect("a range through zero is a valid thruster model")
}

/// The small vehicles' thruster: 40 N each way, about the T200's reverse limit at 16 V
/// (39.9 N; its forward limit is 51.5 N).
pub const SMALL_MAX_THRUST_N: f64 = 40.0;

/// The BlueROV2-Heavy-style layout as a user's robot file, read with
/// [`Robot::from_toml_str`]: four horizontal thrusters in the corners yawed +-45 deg,
/// 0.085 m below the centre, and four vertical ones pushing up (body z is down). The
/// dimensions are the rauv project's plausible values for a 0.46 m x 0.58 m frame, not
/// measurements. Each thruster makes 39.2 N (4 kgf) each way, with no dead zone.
pub const BLUEROV2_TOML: &str = r#"
name = "bluerov2-style"

[thruster_model]
thrust_range_n = [-39.2, 39.2]

[[thrusters]]
name = "front-starboard"
position_m = [0.156, 0.111, 0.085]
direction = [1.0, -1.0, 0.0]

[[thrusters]]
name = "front-port"
position_m = [0.156, -0.111, 0.085]
direction = [1.0, 1.0, 0.0]

[[thrusters]]
name = "aft-starboard"
position_m = [-0.156, 0.111, 0.085]
direction = [1.0, 1.0, 0.0]

[[thrusters]]
name = "aft-port"
position_m = [-0.156, -0.111, 0.085]
direction = [1.0, -1.0, 0.0]

[[thrusters]]
name = "vertical-front-starboard"
position_m = [0.120, 0.218, 0.0]
direction = [0.0, 0.0, -1.0]

[[thrusters]]
name = "vertical-front-port"
position_m = [0.120, -0.218, 0.0]
direction = [0.0, 0.0, -1.0]

[[thrusters]]
name = "vertical-aft-starboard"
position_m = [-0.120, 0.218, 0.0]
direction = [0.0, 0.0, -1.0]

[[thrusters]]
name = "vertical-aft-port"
position_m = [-0.120, -0.218, 0.0]
direction = [0.0, 0.0, -1.0]
"#;

/// The BlueROV2-style ROV from [`BLUEROV2_TOML`] (which names no file: any base folder).
pub fn bluerov2() -> Result<Robot, GeometryError> {
    Robot::from_toml_str(BLUEROV2_TOML, Path::new("."))
}

/// tilt3 (the rauv project's three-joint test vehicle, not a real one): two front pods
/// 0.30 m ahead, 0.20 m to each side and 0.05 m up, each on its own joint tilting about
/// the body y axis; a rear pair 0.30 m aft, 0.15 m to each side and 0.08 m down on one
/// joint, each pod turning about an axis leaning 20 deg outboard from the body z axis.
/// Every pod pivots about its own centre and pushes along +x at angle 0.
const TILT3_FRONT_M: [f64; 3] = [0.30, 0.20, -0.05];
const TILT3_REAR_M: [f64; 3] = [-0.30, 0.15, 0.08];
const TILT3_REAR_LEAN_DEG: f64 = 20.0;
/// Joint limits (deg): straight up to straight down, port to starboard; beyond, a pod only
/// repeats a direction with reversed thrust.
const TILT3_LIMIT_DEG: f64 = 90.0;
/// Joint rate (deg/s), as the paper's karst robot.
const TILT3_RATE_DEG_S: f64 = 30.0;

/// tilt3 with [`linear_thruster`]s of [`SMALL_MAX_THRUST_N`].
pub fn tilt3() -> Result<Robot, GeometryError> {
    let limit = TILT3_LIMIT_DEG.to_radians();
    let joint = |name: &str| Joint::new(name, [-limit, limit], TILT3_RATE_DEG_S.to_radians(), 0.0);
    let joints = vec![joint("tilt_FP")?, joint("tilt_FS")?, joint("tilt_R")?];
    let [fx, fy, fz] = TILT3_FRONT_M;
    let [rx, ry, rz] = TILT3_REAR_M;
    let (lean_sin, lean_cos) = TILT3_REAR_LEAN_DEG.to_radians().sin_cos();
    let pod = |name: &str, joint, at: Vector3<f64>, axis| {
        Mount::on_joint(name, joint, at, axis, at, Vector3::x())
    };
    let mounts = vec![
        pod("front-port", 0, Vector3::new(fx, -fy, fz), Vector3::y())?,
        pod("front-starboard", 1, Vector3::new(fx, fy, fz), Vector3::y())?,
        pod(
            "rear-port",
            2,
            Vector3::new(rx, -ry, rz),
            Vector3::new(0.0, -lean_sin, lean_cos),
        )?,
        pod(
            "rear-starboard",
            2,
            Vector3::new(rx, ry, rz),
            Vector3::new(0.0, lean_sin, lean_cos),
        )?,
    ];
    let models = vec![symmetric_thruster(SMALL_MAX_THRUST_N); mounts.len()];
    Robot::new("tilt3", joints, mounts, models)
}

/// The supply vessel of Fossen's MSS toolbox (`supply.m`, `SIMsupply.m`: L = 76.2 m,
/// 6000 t; a bow tunnel thruster at x = 30 m rated 200 kN, main propellers at x = -L/2,
/// y = +-8 m), with the mains made azimuths. Body x forward, y starboard, z down; the
/// thrusters sit [`THRUSTER_DEPTH_M`] below the origin, so they also make roll and pitch
/// moments (the hull's hydrostatics take them): allocate surge, sway and yaw only
/// ([`three_dof`]).
pub const VESSEL_LENGTH_M: f64 = 76.2;
/// The azimuths' position: aft perpendicular, 8 m to each side (MSS).
pub const AZIMUTH_X_M: f64 = -VESSEL_LENGTH_M / 2.0;
pub const AZIMUTH_Y_M: f64 = 8.0;
/// The bow tunnel thruster's position on the centre line (MSS).
pub const TUNNEL_X_M: f64 = 30.0;
/// Thrust limits (N, each way) from MSS: the mains (made azimuths here) 799 kN, the bow
/// tunnel thruster 200 kN.
pub const AZIMUTH_MAX_THRUST_N: f64 = 799e3;
pub const TUNNEL_MAX_THRUST_N: f64 = 200e3;
/// Depth of every thruster below the origin (m): chosen (MSS gives none), about the keel
/// of a vessel of 6 m draught with its centre of gravity near the waterline.
pub const THRUSTER_DEPTH_M: f64 = 4.0;
/// The azimuths turn +-90 deg from pointing forward.
pub const AZIMUTH_LIMIT_DEG: f64 = 90.0;
/// Slew rate (deg/s): 2 rpm, a common azimuth thruster figure (chosen, not from MSS).
pub const AZIMUTH_RATE_DEG_S: f64 = 12.0;

/// The supply vessel: port azimuth (joint 0), starboard azimuth (joint 1), both pushing
/// forward at angle 0 and turning about their own vertical axis (a positive angle turns
/// the thrust towards starboard), and the bow tunnel thruster pushing to starboard.
pub fn supply_vessel() -> Result<Robot, GeometryError> {
    let limit = AZIMUTH_LIMIT_DEG.to_radians();
    let rate = AZIMUTH_RATE_DEG_S.to_radians();
    let joints = vec![
        Joint::new("azimuth-port", [-limit, limit], rate, 0.0)?,
        Joint::new("azimuth-starboard", [-limit, limit], rate, 0.0)?,
    ];
    let azimuth = |name: &str, joint, y: f64| {
        let at = Vector3::new(AZIMUTH_X_M, y, THRUSTER_DEPTH_M);
        Mount::on_joint(name, joint, at, Vector3::z(), at, Vector3::x())
    };
    let mounts = vec![
        azimuth("azimuth-port", 0, -AZIMUTH_Y_M)?,
        azimuth("azimuth-starboard", 1, AZIMUTH_Y_M)?,
        Mount::fixed(
            "bow-tunnel",
            Vector3::new(TUNNEL_X_M, 0.0, THRUSTER_DEPTH_M),
            Vector3::y(),
        )?,
    ];
    let models = vec![
        symmetric_thruster(AZIMUTH_MAX_THRUST_N),
        symmetric_thruster(AZIMUTH_MAX_THRUST_N),
        symmetric_thruster(TUNNEL_MAX_THRUST_N),
    ];
    Robot::new("supply-vessel", joints, mounts, models)
}

/// The settings of a surface vessel: the defaults, allocating surge, sway and yaw only.
pub fn three_dof() -> Settings {
    Settings {
        controlled_dofs: ControlledDofs::new(&[Dof::Surge, Dof::Sway, Dof::Yaw])
            .expect("three distinct degrees of freedom"),
        ..Settings::default()
    }
}
