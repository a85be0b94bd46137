//! The allocator on a supply vessel built in code: two azimuth thrusters aft and a bow
//! tunnel thruster, the thruster layout of the supply vessel of Fossen's MSS toolbox
//! (`supply.m`: L = 76.2 m, 6000 t; tunnel thruster at x = 30 m, main propellers at
//! x = -L/2, y = +-8 m), with the mains made azimuths turning +-90 deg from forward.
//! The thrusters sit 4 m below the origin, so they also make roll and pitch moments (the
//! hull's hydrostatics take them); the allocator controls surge, sway and yaw only
//! (`Settings::controlled_dofs`), which leaves those rows out of the problem.
//!
//! It holds a pure surge and a pure sway and prints the settled azimuth angles and
//! thrusts beside the values worked out by hand:
//!
//! - surge `X`: both azimuths forward (0 deg), `X / 2` each, the tunnel idle;
//! - sway `Y`: with the azimuths' thrusts as free plane vectors (+-90 deg with reversible
//!   thrust reach every line), the least `||F||^2` is the minimum-norm solution
//!   `F = A^T (A A^T)^-1 w` over (port x, port y, starboard x, starboard y, tunnel). Its
//!   surge and sway rows are orthogonal to yaw's but for `c = 2 x_a + x_t` (sway-yaw),
//!   so `lambda_N = -c lambda_Y / n` and `lambda_Y = Y / (3 - c^2 / n)` with
//!   `n = 2 y_a^2 + 2 x_a^2 + x_t^2`; the port azimuth pushes `(y_a, x_a) lambda_N +
//!   (0, lambda_Y)`, the starboard one the mirror in x (outside +-90 deg, so it points
//!   the other way and pushes backwards), the tunnel `lambda_Y + x_t lambda_N`.
//!
//! Run with `cargo run -p rauv-allocator --example supply_vessel`.

use rauv_allocator::nalgebra::{Vector3, Vector6};
use rauv_allocator::rauv_geometry::{GeometryError, Joint, Mount, Robot, ThrusterModel};
use rauv_allocator::{Allocator, ControlledDofs, Dof, RunContext, Settings};

/// The azimuths (m): aft perpendicular (-L/2 of 76.2 m), 8 m to each side (MSS).
const AZIMUTH_X_M: f64 = -38.1;
const AZIMUTH_Y_M: f64 = 8.0;
/// Depth of every thruster below the origin (m): chosen (MSS gives none), about the keel
/// of a vessel of 6 m draught with its centre of gravity near the waterline.
const THRUSTER_DEPTH_M: f64 = 4.0;
/// The bow tunnel thruster on the centre line (m, MSS).
const TUNNEL_X_M: f64 = 30.0;
/// Thrust limits (N, both ways) from MSS: the mains (made azimuths here) 799 kN, the
/// tunnel thruster 200 kN. Limits only, no PWM table: none of these demands is near them.
const AZIMUTH_MAX_THRUST_N: f64 = 799e3;
const TUNNEL_MAX_THRUST_N: f64 = 200e3;
/// Azimuth range (deg) from pointing forward and slew rate (deg/s, 2 rpm, a common
/// azimuth figure).
const AZIMUTH_LIMIT_DEG: f64 = 90.0;
const AZIMUTH_RATE_DEG_S: f64 = 12.0;
/// The demands (N): full surge, half a tunnel thruster's worth of sway.
const SURGE_N: f64 = 200e3;
const SWAY_N: f64 = 100e3;
/// Samples each demand is held (0.1 s each): the azimuths can turn 360 deg meanwhile.
const HOLD_SAMPLES: usize = 300;

/// Port azimuth (joint 0), starboard azimuth (joint 1), bow tunnel thruster pushing to
/// starboard (+y). A positive azimuth angle turns the thrust from forward to starboard.
fn vessel() -> Result<Robot, GeometryError> {
    let limit = AZIMUTH_LIMIT_DEG.to_radians();
    let rate = AZIMUTH_RATE_DEG_S.to_radians();
    let mut joints = Vec::new();
    let mut mounts = Vec::new();
    for (j, (name, y)) in [("port", -AZIMUTH_Y_M), ("starboard", AZIMUTH_Y_M)]
        .into_iter()
        .enumerate()
    {
        joints.push(Joint::new(name, [-limit, limit], rate, 0.0)?);
        let at = Vector3::new(AZIMUTH_X_M, y, THRUSTER_DEPTH_M);
        mounts.push(Mount::on_joint(
            name,
            j,
            at,
            Vector3::z(),
            at,
            Vector3::x(),
        )?);
    }
    let tunnel = Vector3::new(TUNNEL_X_M, 0.0, THRUSTER_DEPTH_M);
    mounts.push(Mount::fixed("tunnel", tunnel, Vector3::y())?);
    let models = vec![
        ThrusterModel::limits(-AZIMUTH_MAX_THRUST_N, AZIMUTH_MAX_THRUST_N)?,
        ThrusterModel::limits(-AZIMUTH_MAX_THRUST_N, AZIMUTH_MAX_THRUST_N)?,
        ThrusterModel::limits(-TUNNEL_MAX_THRUST_N, TUNNEL_MAX_THRUST_N)?,
    ];
    Robot::new("supply-vessel", joints, mounts, models)
}

/// Holds `w` from both azimuths forward and prints the settled angles and thrusts beside
/// the hand-worked ones.
fn hold_and_print(
    robot: &Robot,
    title: &str,
    w: Vector6<f64>,
    angles_deg: [f64; 2],
    thrusts_n: [f64; 3],
) -> Result<(), Box<dyn std::error::Error>> {
    let settings = Settings {
        controlled_dofs: ControlledDofs::new(&[Dof::Surge, Dof::Sway, Dof::Yaw])?,
        ..Settings::default()
    };
    let mut allocator = Allocator::new(robot.clone(), RunContext::default(), settings)?;
    for _ in 1..HOLD_SAMPLES {
        allocator.step(&w)?;
    }
    let out = allocator.step(&w)?;
    println!("{title}:");
    for (j, by_hand) in angles_deg.iter().enumerate() {
        let name = &robot.joints()[j].name;
        let got = out.alpha_rad[j].to_degrees();
        println!("  {name:9} azimuth {got:8.2} deg   (by hand {by_hand:8.2} deg)");
    }
    for (i, by_hand) in thrusts_n.iter().enumerate() {
        let name = robot.mounts()[i].name();
        let got = out.forces_n[i] / 1e3;
        println!(
            "  {name:9} thrust  {got:8.2} kN    (by hand {:8.2} kN)",
            by_hand / 1e3
        );
    }
    println!("  |residual| {:.1e} N", out.residual.norm());
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let robot = vessel()?;
    let half = SURGE_N / 2.0;
    hold_and_print(
        &robot,
        &format!("surge {} kN", SURGE_N / 1e3),
        Vector6::new(SURGE_N, 0.0, 0.0, 0.0, 0.0, 0.0),
        [0.0, 0.0],
        [half, half, 0.0],
    )?;

    let (xa, ya, xt) = (AZIMUTH_X_M, AZIMUTH_Y_M, TUNNEL_X_M);
    let n = 2.0 * ya * ya + 2.0 * xa * xa + xt * xt;
    let c = 2.0 * xa + xt;
    let lambda_y = SWAY_N / (3.0 - c * c / n);
    let lambda_n = -c * lambda_y / n;
    let (fx, fy) = (ya * lambda_n, lambda_y + xa * lambda_n);
    // Port pushes (fx, fy); starboard (-fx, fy), reached pointing at (fx, -fy) backwards.
    let angle = fy.atan2(fx).to_degrees();
    let size = fx.hypot(fy);
    hold_and_print(
        &robot,
        &format!("sway {} kN", SWAY_N / 1e3),
        Vector6::new(0.0, SWAY_N, 0.0, 0.0, 0.0, 0.0),
        [angle, -angle],
        [size, -size, lambda_y + xt * lambda_n],
    )
}
