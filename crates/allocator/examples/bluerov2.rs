//! The allocator on a BlueROV2-Heavy-style vectored ROV built in code: eight fixed T200
//! thrusters, four horizontal ones in the corners yawed +-45 deg (0.085 m below the centre)
//! and four vertical ones (the layout of the project's `bluerov2-heavy.toml`).
//!
//! It allocates a pure surge and a pure yaw and prints each thrust beside the value worked
//! out by hand from the layout:
//!
//! - surge `X`: each horizontal thruster gives `X / (4 cos 45 deg)`; being 0.085 m below the
//!   centre they pitch the vehicle by `0.085 X`, which the vertical ones cancel with
//!   `-+0.085 X / (4 * 0.120)` (front / aft);
//! - yaw `N`: each horizontal thruster gives `+-N / (4 (0.156 + 0.111) sin 45 deg)`, the
//!   vertical ones nothing.
//!
//! Run with `cargo run -p rauv-allocator --example bluerov2`.

use rauv_allocator::nalgebra::{Vector3, Vector6};
use rauv_allocator::rauv_geometry::{DeadZone, GeometryError, Mount, Robot, ThrusterModel};
use rauv_allocator::{Allocator, Mode, RunContext, Settings};

/// Horizontal thrusters: half the frame length and width between them (m), depth (m).
const HORIZONTAL_XYZ_M: [f64; 3] = [0.156, 0.111, 0.085];
/// Vertical thrusters: half the frame length and width between them (m).
const VERTICAL_XY_M: [f64; 2] = [0.120, 0.218];
/// The demands: surge (N) and yaw (N m).
const SURGE_N: f64 = 20.0;
const YAW_N_M: f64 = 2.0;

/// The ROV: horizontal thrusters first (front-starboard, front-port, aft-starboard,
/// aft-port), then the vertical ones in the same order, pushing up (-z, body z is down).
fn bluerov2() -> Result<Robot, GeometryError> {
    let [hx, hy, hz] = HORIZONTAL_XYZ_M;
    let [vx, vy] = VERTICAL_XY_M;
    // (name, x sign, y sign): starboard is +y.
    let corners = [
        ("front-starboard", 1.0, 1.0),
        ("front-port", 1.0, -1.0),
        ("aft-starboard", -1.0, 1.0),
        ("aft-port", -1.0, -1.0),
    ];
    let mut mounts = Vec::new();
    for (name, sx, sy) in corners {
        // Yawed 45 deg, pointing forward and inwards at the front, outwards at the back.
        let direction = Vector3::new(1.0, -sx * sy, 0.0);
        let position = Vector3::new(sx * hx, sy * hy, hz);
        mounts.push(Mount::fixed(name, position, direction)?);
    }
    for (name, sx, sy) in corners {
        let position = Vector3::new(sx * vx, sy * vy, 0.0);
        mounts.push(Mount::fixed(
            format!("vertical-{name}"),
            position,
            -Vector3::z(),
        )?);
    }
    let t200 = ThrusterModel::t200_16v(DeadZone::RoundToZero);
    let models = vec![t200; mounts.len()];
    Robot::new("bluerov2-style", vec![], mounts, models)
}

fn print(title: &str, got: &[f64], by_hand: &[f64]) {
    println!("{title}");
    for (i, (g, h)) in got.iter().zip(by_hand).enumerate() {
        println!("  thruster {i}: {g:8.4} N   (by hand {h:8.4} N)");
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let robot = bluerov2()?;
    // No joints: `fixed` is the corrector alone, as every mode would be.
    let run = RunContext {
        mode: Mode::Fixed,
        ..RunContext::default()
    };
    let mut allocator = Allocator::new(robot, run, Settings::default())?;
    let [hx, hy, hz] = HORIZONTAL_XYZ_M;
    let sin45 = std::f64::consts::FRAC_1_SQRT_2;

    let out = allocator.step(&Vector6::new(SURGE_N, 0.0, 0.0, 0.0, 0.0, 0.0))?;
    let h = SURGE_N / (4.0 * sin45);
    let v = hz * SURGE_N / (4.0 * VERTICAL_XY_M[0]);
    print(
        &format!("surge {SURGE_N} N:"),
        &out.forces_n,
        &[h, h, h, h, -v, -v, v, v],
    );

    let out = allocator.step(&Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, YAW_N_M))?;
    let h = YAW_N_M / (4.0 * (hx + hy) * sin45);
    print(
        &format!("yaw {YAW_N_M} N m:"),
        &out.forces_n,
        &[-h, h, -h, h, 0.0, 0.0, 0.0, 0.0],
    );
    println!("  |residual| {:.1e}", out.residual.norm());
    Ok(())
}
