//! The allocator on a robot built in code, without any file: a small ROV with four fixed
//! vertical thrusters and two aft thrusters on one vectoring joint (turning about the body
//! z axis), so that sway and yaw need the joint to turn.
//!
//! Run with `cargo run -p rauv-allocator --example custom_robot`.

use rauv_allocator::nalgebra::{Vector3, Vector6};
use rauv_allocator::rauv_geometry::thruster::TableRow;
use rauv_allocator::rauv_geometry::{DeadZone, Joint, Mount, Robot, ThrusterModel};
use rauv_allocator::{Allocator, Mode, RunContext, Settings};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // A made-up thruster: 30 N each way, an ESC dead band of +-20 us around 1500 us, and a
    // stall measured up to +-25 us (zero-thrust rows beyond the band): thrusts below the
    // first spinning rows' 0.5 N are its dead zone.
    let row = |pwm_us, thrust_n, power_w| TableRow {
        pwm_us,
        thrust_n,
        power_w,
    };
    let thruster = ThrusterModel::new(
        vec![
            row(1100.0, -30.0, 300.0),
            row(1300.0, -10.0, 60.0),
            row(1460.0, -0.5, 2.0),
            row(1475.0, 0.0, 0.0),
            row(1525.0, 0.0, 0.0),
            row(1540.0, 0.5, 2.0),
            row(1700.0, 10.0, 60.0),
            row(1900.0, 30.0, 300.0),
        ],
        [1480.0, 1520.0],
        1500.0,
        DeadZone::RoundToMin,
    )?;
    let joint = Joint::new(
        "vector",
        [-45f64.to_radians(), 45f64.to_radians()],
        60f64.to_radians(),
        0.0,
    )?;
    let z_axis = Vector3::z();
    let aft = |y: f64| {
        let hinge = Vector3::new(-0.3, 0.0, 0.0);
        let position = Vector3::new(-0.35, y, 0.0);
        Mount::on_joint(
            format!("aft {y:+}"),
            0,
            hinge,
            z_axis,
            position,
            Vector3::x(),
        )
    };
    let vertical = |x: f64, y: f64| {
        Mount::fixed(
            format!("vertical {x:+} {y:+}"),
            Vector3::new(x, y, 0.0),
            z_axis,
        )
    };
    let robot = Robot::new(
        "vectored-rov",
        vec![joint],
        vec![
            aft(0.15)?,
            aft(-0.15)?,
            vertical(0.2, 0.15)?,
            vertical(0.2, -0.15)?,
            vertical(-0.2, 0.15)?,
            vertical(-0.2, -0.15)?,
        ],
        vec![thruster; 6],
    )?;

    // Surge, sway, heave and yaw: the sway needs the aft thrusters turned.
    let wrench = Vector6::new(12.0, 4.0, -6.0, 0.0, 0.0, 1.0);
    let mut allocator = Allocator::new(robot, RunContext::default(), Settings::default())?;
    allocator.reset(&[0.0])?;
    for k in 0..30 {
        let out = allocator.step(&wrench)?;
        if k % 5 == 0 || k == 29 {
            println!(
                "sample {k:2}: angle {:6.2} deg, |residual| {:.2e}, energy {:7.2} N^2, thrusts {:.2?}",
                out.alpha_rad[0].to_degrees(),
                out.residual.norm(),
                out.energy,
                out.forces_n
            );
        }
    }

    // The same wrench with the joint held at zero (corrector only) cannot produce sway.
    let held = RunContext {
        mode: Mode::Fixed,
        ..RunContext::default()
    };
    let mut fixed = Allocator::new(allocator.robot().clone(), held, Settings::default())?;
    fixed.reset(&[0.0])?;
    let out = fixed.step(&wrench)?;
    println!(
        "fixed at 0 deg: |residual| {:.2} (sway {:.2} N missing)",
        out.residual.norm(),
        out.residual[1]
    );
    Ok(())
}
